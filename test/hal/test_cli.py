"""The calibration tools on the emulators (no ROS graph)."""

import math
import shutil
from pathlib import Path

import pytest

from tiltwing_hal import calibrate_cli, oscillator_cli
from tiltwing_hal.calibration import SensorCalibration

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize('side, direction', [('left', 1), ('right', -1)])
def test_wing_angle_calibrate_emulated(tmp_path, capsys, side, direction):
    out = tmp_path / f'cal_{side}.yaml'
    assert calibrate_cli.main(['--side', side, '--out', str(out), '--duration', '3']) == 0
    text = capsys.readouterr().out
    assert 'angle error before' in text and 'angle error after' in text
    cal = SensorCalibration.load(str(out))
    assert cal.direction == direction
    assert cal.info['after_rms_deg'] < 0.5 < 2.0 < cal.info['before_rms_deg']
    assert math.degrees(cal.zero_offset_rad) == pytest.approx(10.0, abs=0.5)   # held at mid-stroke
    assert 're-run with --bus i2c' in out.read_text()


def test_wing_angle_calibrate_refuses_truth_on_hardware(tmp_path):
    assert calibrate_cli.main(['--side', 'left', '--bus', 'i2c', '--reference', 'truth',
                               '--out', str(tmp_path / 'x.yaml')]) == 2


def test_pca9685_oscillator_emulated_updates_yaml(tmp_path, capsys):
    cfg = tmp_path / 'hal_actuator_output.yaml'
    shutil.copy(ROOT / 'config' / 'hal_actuator_output.yaml', cfg)
    assert oscillator_cli.main(['--bus', 'emulated', '--emulated-oscillator-hz', '25500000',
                                '--update', str(cfg)]) == 0
    assert 'oscillator: 25500000.0 Hz (+2.00 %' in capsys.readouterr().out
    text = cfg.read_text()
    assert 'oscillator_hz: 25500000.0' in text and '# Measured oscillator' in text   # comments kept


def test_pca9685_oscillator_from_measurements(capsys):
    assert oscillator_cli.main(['--measured-frequency-hz', '51.53', '--prescale', '121']) == 0
    assert 'oscillator: 25750159.4 Hz' in capsys.readouterr().out   # 51.53 · 4096 · 122
    assert oscillator_cli.main(['--measured-pulse-us', '1457', '--counts', '300', '--prescale', '121']) == 0
    assert oscillator_cli.main(['--measured-frequency-hz', '80', '--prescale', '121']) == 1   # implausible

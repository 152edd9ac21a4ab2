"""Ellipse calibration of the Hall wing-angle sensor, against the emulator's truth."""

import math

import numpy as np
import pytest

from hal.hal_testutil import angle_diff, run, sensor_rig
from tiltwing_hal.calibration import (CalibrationError, SensorCalibration, calibrate, fit_ellipse,
                                      zero_offset_from_hold, zero_offset_from_stroke)
from tiltwing_hal.tle493d_emulator import flapping, spin

REALISTIC = dict(offset_mT=(3.0, -2.0), scale=(1.08, 0.93), misalignment_rad=math.radians(4.0),
                 noise_mT=0.15, field_mT=60.0, mount_offset_rad=math.radians(10.0))


def record_spin(turns=1.0, duration_s=4.0, direction=1, **emu):
    rate = 2 * math.pi * turns / duration_s
    kw = dict(REALISTIC)
    kw.update(emu)
    clock, em, bus, drv = sensor_rig(spin(rate, phi0=-math.pi), direction=direction,
                                     calibration=SensorCalibration(), **kw)
    drv.start()
    samples = [s for s in run(drv, clock, int(duration_s * 500), period_s=2e-3) if s is not None]
    bx = np.array([s.field_mT[0] for s in samples])
    by = np.array([s.field_mT[1] for s in samples])
    truth = np.array([em.truth_phi(s.t) for s in samples])
    t = np.array([s.t for s in samples])
    return bx, by, truth, t, em


def test_fit_recovers_synthetic_ellipse_exactly():
    th = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    sx, sy, d = 50.0, 42.0, math.radians(6)
    c = np.array([4.0, -3.0])
    bx = c[0] + sx * np.cos(th)
    by = c[1] + sy * np.sin(th + d)
    centre, m = fit_ellipse(bx, by)
    assert centre == pytest.approx(c, abs=1e-9)
    u = m @ np.vstack([bx - centre[0], by - centre[1]])
    assert np.hypot(*u) == pytest.approx(np.ones_like(th), abs=1e-9)
    assert m[0, 1] == 0.0 and m[0, 0] > 0 and m[1, 1] > 0   # lower-triangular, x axis kept
    cal = SensorCalibration(offset_mT=centre, matrix=m)
    fm = cal.field_model()
    assert fm['amplitude_x_mT'] == pytest.approx(sx) and fm['amplitude_y_mT'] == pytest.approx(sy)
    assert fm['misalignment_rad'] == pytest.approx(d)
    err = angle_diff(cal.magnet_angle(bx, by), th)
    assert np.max(np.abs(err)) < 1e-9


def test_calibration_full_turn_before_after_against_truth():
    bx, by, truth, t, em = record_spin()
    res = calibrate(bx, by, direction=1, reference=truth)
    assert res.coverage_deg > 350
    # the misalignment makes the raw atan2 several degrees wrong; the fit removes it
    assert res.before['rms_deg'] > 2.0
    assert res.after['rms_deg'] < 0.5          # target: < 1° RMS
    assert res.after['max_deg'] < 1.5
    fm = res.calibration.field_model()
    assert fm['misalignment_rad'] == pytest.approx(math.radians(4.0), abs=math.radians(0.3))
    assert res.calibration.offset_mT == pytest.approx((3.0, -2.0), abs=0.1)
    assert res.calibration.zero_offset_rad == pytest.approx(math.radians(10.0), abs=math.radians(0.3))
    assert 'angle error before' in res.report()


def test_driver_with_fitted_calibration_flapping_accuracy(tmp_path):
    bx, by, truth, t, em = record_spin()
    res = calibrate(bx, by, direction=1, reference=truth)
    path = tmp_path / 'cal.yaml'
    res.calibration.save(str(path), header='test calibration')
    cal = SensorCalibration.load(str(path))
    assert cal.to_dict()['matrix'] == pytest.approx(np.asarray(res.calibration.matrix))
    assert cal.info['after_rms_deg'] == pytest.approx(res.after['rms_deg'])
    # a new run, flapping, with the loaded calibration
    clock, em2, bus, drv = sensor_rig(flapping(10.0), calibration=cal, **REALISTIC)
    drv.start()
    samples = [s for s in run(drv, clock, 1000) if s is not None]
    err = np.array([angle_diff(s.phi, em2.truth_phi(s.t)) for s in samples])
    assert np.degrees(np.sqrt(np.mean(err ** 2))) < 1.0
    # and uncalibrated (identity, right zero offset) it is clearly worse
    raw = SensorCalibration(zero_offset_rad=math.radians(10.0))
    drv.set_calibration(raw)
    samples = [s for s in run(drv, clock, 1000) if s is not None]
    err_raw = np.array([angle_diff(s.phi, em2.truth_phi(s.t)) for s in samples])
    assert np.degrees(np.sqrt(np.mean(err_raw ** 2))) > 2.0


def test_uniform_reference_without_truth():
    bx, by, truth, t, em = record_spin(turns=2.0, duration_s=6.0)
    res = calibrate(bx, by, direction=1, reference='uniform', t=t)
    assert res.reference == 'uniform'
    assert res.before['rms_deg'] > 2.0 and res.after['rms_deg'] < 0.5


def test_partial_stroke_arc_still_calibrates():
    # the wing on its rack only sweeps ~190°: the fit still works, with less margin
    kw = dict(REALISTIC)
    clock, em, bus, drv = sensor_rig(flapping(1.0, amplitude_rad=math.radians(95)),
                                     calibration=SensorCalibration(), **kw)
    drv.start()
    samples = [s for s in run(drv, clock, 1000, period_s=2e-3) if s is not None]
    bx = np.array([s.field_mT[0] for s in samples])
    by = np.array([s.field_mT[1] for s in samples])
    truth = np.array([em.truth_phi(s.t) for s in samples])
    res = calibrate(bx, by, reference=truth)
    assert 180 < res.coverage_deg < 200
    assert res.after['rms_deg'] < 1.0 < res.before['rms_deg']


def test_too_short_arc_is_refused():
    th = np.linspace(0, math.radians(60), 100)
    with pytest.raises(CalibrationError):
        calibrate(40 * np.cos(th), 40 * np.sin(th))


def test_zero_offset_helpers():
    th = np.radians(np.array([9.0, 10.0, 11.0]))
    assert zero_offset_from_hold(th) == pytest.approx(math.radians(10.0))
    # a stroke from -99° to +89° around the magnet's 0: mid-stroke at -5°
    stroke = np.radians(np.linspace(-99, 89, 50))
    assert zero_offset_from_stroke(stroke) == pytest.approx(math.radians(-5.0))
    # across ±180°
    stroke = np.radians(np.linspace(150, 250, 50))
    assert math.degrees(zero_offset_from_stroke(stroke)) == pytest.approx(-160.0)


def test_calibration_yaml_validation(tmp_path):
    p = tmp_path / 'bad.yaml'
    p.write_text('wing_angle_calibration: {offset_mT: [0, 0]}\n')
    with pytest.raises(ValueError):
        SensorCalibration.load(str(p))
    with pytest.raises(ValueError):
        SensorCalibration(direction=0)
    with pytest.raises(ValueError):
        SensorCalibration(matrix=((1, 0), (0, -1)))


def test_shipped_calibration_files_load():
    import pathlib
    root = pathlib.Path(__file__).resolve().parents[2] / 'config'
    for side, direction in (('left', 1), ('right', -1)):
        cal = SensorCalibration.load(str(root / f'hal_calibration_{side}.yaml'))
        assert cal.direction == direction

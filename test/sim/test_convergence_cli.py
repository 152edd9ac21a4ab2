"""Numerical convergence from the defaults, and the aero_study command line."""
import dataclasses
import json
import math

import numpy as np
import pytest

from tiltwing_sim import aero_study, study
from tiltwing_sim.params import SimParams


def _rel_change(a, b):
    Fa, Fb = a.force(0), b.force(0)
    return np.linalg.norm(Fa - Fb) / np.linalg.norm(Fb)


def test_hover_converges_in_dt_and_elements_from_the_defaults():
    p = SimParams.from_flat({'motor_model': 'ideal'})
    kw = dict(settle_cycles=2, average_cycles=2)
    base = study.run_rig(p, 1.0, **kw)
    half_dt = study.run_rig(dataclasses.replace(p, dt_s=p.dt_s / 2), 1.0, **kw)
    twice_n = study.run_rig(dataclasses.replace(p, wing=dataclasses.replace(p.wing, n_elements=2 * p.wing.n_elements)), 1.0, **kw)
    assert _rel_change(base, half_dt) < 0.005
    assert _rel_change(base, twice_n) < 0.005


def test_dc_drive_converges_at_the_study_step():
    p = SimParams.from_flat({'dt_s': aero_study.DEFAULT_STUDY_DT_S})
    kw = dict(settle_cycles=4, average_cycles=3)
    base = study.run_rig(p, 1.0, **kw)
    half = study.run_rig(dataclasses.replace(p, dt_s=p.dt_s / 2), 1.0, **kw)
    assert _rel_change(base, half) < 0.005
    assert base.frequency_hz[0] == pytest.approx(half.frequency_hz[0], rel=0.002)


@pytest.mark.parametrize('throttle, tilt_deg', [(1.0, 0.0), (0.9, 60.0)])
def test_dc_drive_converges_at_the_plant_default_step(throttle, tilt_deg):
    """The real-time default (1 ms) is accurate too: the DC drive's fast reversal (the pitch
    flips in ~11 steps) is where a second-order joint integrator changed the force by 0.7 %."""
    p = SimParams()
    assert p.dt_s == 1e-3 and p.motor_model == 'dc'
    kw = dict(settle_cycles=4, average_cycles=3)
    base = study.run_rig(p, throttle, math.radians(tilt_deg), **kw)
    half = study.run_rig(dataclasses.replace(p, dt_s=p.dt_s / 2), throttle, math.radians(tilt_deg), **kw)
    assert _rel_change(base, half) < 0.005
    dT = np.linalg.norm(base.torque(0) - half.torque(0)) / np.linalg.norm(half.torque(0))
    assert dT < 0.005
    assert base.frequency_hz[0] == pytest.approx(half.frequency_hz[0], rel=0.001)


def test_cli_json(capsys):
    assert aero_study.main(['--frequency-hz', '10', '--amplitude-deg', '190', '--pitch-limit-deg', '40',
                            '--tilt-deg', '30', '--wind-mps', '0', '--json', '--cycles', '2', '--settle', '2']) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {'frequency_hz', 'mean_force_n', 'mean_torque_nm'}
    assert set(out['mean_force_n']) == set(out['mean_torque_nm']) == {'x', 'y', 'z'}
    assert out['frequency_hz'] == pytest.approx(10.0)
    T = math.hypot(out['mean_force_n']['y'], out['mean_force_n']['z'])
    assert out['mean_force_n']['z'] == pytest.approx(T * math.cos(math.radians(30)), rel=0.03)
    assert out['mean_force_n']['y'] < 0


def test_cli_table_dc_and_errors(capsys):
    aero_study.main(['--motor', 'dc', '--throttle', '0.9', '--terms', '--cycles', '2', '--settle', '3'])
    txt = capsys.readouterr().out
    for word in ('flapping frequency', 'mean force', 'rotational', 'added_mass', 'validity'):
        assert word in txt
    with pytest.raises(SystemExit):
        aero_study.main(['--motor', 'dc', '--frequency-hz', '10'])
    with pytest.raises(SystemExit):
        aero_study.main(['--pitch-limit-deg', '120'])

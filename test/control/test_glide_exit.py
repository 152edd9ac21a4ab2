"""GLIDE -> HOVER on the simulated rig in the cores, with the unit model plant:=sim loads.

The DDS test of the same sequence (test_nodes_ros.py) once failed with this model loaded;
this pins that the mixer model is not what decides the PLL lock after glide.
"""
import math
from pathlib import Path

import pytest
import yaml

from control.sim_harness import MISMATCHED, run_glide_round_trip
from tiltwing_control.mixers import MixerConfig, PolynomialUnitModel

ROOT = Path(__file__).resolve().parents[2]


def sim_unit_model():
    p = yaml.safe_load((ROOT / 'config' / 'control_sim.yaml').read_text())['/**/mode_manager']['ros__parameters']
    return PolynomialUnitModel(tuple(p['unit.thrust_coeffs_n']), p['unit.lift_centre_m'],
                               spanwise_force_per_thrust=p['unit.spanwise_force_per_thrust'])


@pytest.mark.parametrize('hover_s,glide_s', [(1.5, 1.0), (2.0, 1.3)])
def test_glide_to_hover_locks_with_the_rig_fitted_model(hover_s, glide_s):
    r = run_glide_round_trip(MixerConfig(unit=sim_unit_model()), overrides=MISMATCHED,
                             hover_s=hover_s, glide_s=glide_s, noise_rad=math.radians(0.5), seed=3)
    assert not r['aborted'], r['events']
    # HOVER is reported only after the PLL lock, and well inside spin-up + lock timeout (6 s).
    assert r['hover_after_glide_s'] is not None and r['hover_after_glide_s'] < 3.0, r['events']
    assert any('GLIDE -> HOVER complete' in e for _, e in r['events'])

"""The free body's response to the three attitude actuators (bench/identify_free_flight.py).

Spun up on a virtual stand at hover throttle and released with the input stepped at the
release; the half-difference of a +step and a -step run cancels the common release kick.
These pin the identification the hover design rests on (docs/flight_control.md, "Hover
design"): antisymmetric tilt (the mixer's yaw channel) rolls the free body fast and mostly
in roll; the split-cycle differential (its roll channel) at the free-flight phase rolls it
the other way round and only after a dead time; symmetric tilt pitches it without roll/yaw.
"""
import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / 'bench'))

import identify_free_flight as ident  # noqa: E402

SYNC = ident.SyncConfig(roll_actuation='split_cycle', split_cycle_gain=10.0, split_cycle_phase_rad=math.radians(90.0))


def _at(r, key, t):
    return r[key][int(np.argmin(np.abs(r['t'] - t)))]


@pytest.fixture(scope='module')
def tilt_step():
    return ident.half_difference('yaw', math.radians(5.0), SYNC, 'free', after_s=0.2)


@pytest.fixture(scope='module')
def split_step():
    return ident.half_difference('roll', 0.01, SYNC, 'free', after_s=0.3)


def test_antisymmetric_tilt_rolls_the_free_body_fast_and_negative(tilt_step):
    b = math.radians(5.0)
    w = _at(tilt_step, 'w', 0.1) / b                    # cycle-mean body rates per rad of tilt
    assert w[0] < -30.0                                 # roll rate, rad/s per rad (identified ~ -50)
    assert abs(w[2]) < 0.5 * abs(w[0])                  # yaw is the smaller part
    # the instantaneous response (the swing cancels in the half-difference) starts within 40 ms
    assert _at(tilt_step, 'w_inst', 0.04)[0] / b < -30.0


def test_split_cycle_rolls_it_positive_but_only_after_a_dead_time(split_step):
    early = _at(split_step, 'w', 0.06)[0] / 0.01        # cycle-mean roll rate per unit d
    late = _at(split_step, 'w', 0.3)[0] / 0.01
    assert early < 50.0                                 # nothing (or the wrong way) for ~80 ms
    assert late > 200.0                                 # then positive, growing
    assert abs(_at(split_step, 'w', 0.3)[2]) / 0.01 < 0.5 * late   # little yaw


def test_symmetric_tilt_pitches_without_roll_or_yaw():
    r = ident.half_difference('pitch', math.radians(5.0), SYNC, 'free', after_s=0.15)
    w = _at(r, 'w', 0.15) / math.radians(5.0)
    assert w[1] > 10.0
    assert abs(w[0]) < 1e-6 and abs(w[2]) < 1e-6

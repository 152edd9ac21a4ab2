"""The PLL's own detection of simulated wing-angle faults, closed loop on the rig (no ROS).

Bounds, not timings: simulated time, deterministic plant and seed (figures:
`python test/robustness/fault_detection.py`, docs/safety.md).
"""
import pytest

from robustness.fault_detection import run


@pytest.mark.parametrize('fault', ['dropout:left/0.5', 'freeze:left/0.5', 'reset:left:0.5/0.05'])
def test_sensor_fault_unlocks_the_pll_quickly_and_it_relocks(fault):
    r = run(fault)
    assert r['locked_before'], r
    # detected from the samples alone: within the estimator's stale timeout (0.1 s) plus margin
    assert r['unlocked_s'] is not None and r['unlocked_s'] <= 0.15, r
    assert r['relocked_s'] is not None and r['relocked_s'] <= 1.0, r
    assert r['locked_at_end'], r


def test_small_noise_is_ridden_through_locked():
    r = run('noise:left:0.05/0.5')
    assert r['locked_before'] and r['unlocked_s'] is None and r['max_true_error_rad'] < 0.2, r


def test_a_frozen_sensor_is_not_trusted():
    r = run('freeze:left/0.5')
    assert r['invalid_s'] is not None and r['invalid_s'] <= 0.15, r
    assert r['max_true_error_rad'] < 1.57, r

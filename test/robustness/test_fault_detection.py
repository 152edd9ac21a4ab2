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


@pytest.mark.parametrize('fault', ['dropout:left/0.5', 'freeze:left/0.5', 'noise:left:0.5/0.5'])
def test_wing_sync_health_names_the_missing_wing(fault):
    r = run(fault)
    # the health monitor runs at the 50 Hz status rate: one status period after the PLL
    assert r['error_s'] is not None and r['error_s'] <= r['invalid_s'] + 0.03, r


@pytest.mark.parametrize('scale', [0.7, 0.5])
def test_a_weak_motor_is_reported_and_the_trim_holds_what_it_can(scale):
    r = run(f'weak_motor:left:{scale}', after_s=3.0)
    assert r['weak_side'] == 'left' and r['weak_s'] <= 2.0, r
    if scale == 0.7:
        # the learnt mismatch trim compensates a 30 % weaker motor at throttle 0.8: locked again
        assert r['locked_at_end'], r


def test_a_few_per_cent_weaker_motor_is_absorbed_not_reported():
    r = run('weak_motor:left:0.9', after_s=3.0)
    assert r['weak_side'] == '' and r['locked_at_end'], r


def test_the_compensated_weak_motor_leaves_no_roll_moment():
    """Equal flapping frequencies mean equal lift: with the synchroniser's trim the rig's mean
    roll moment stays at the healthy (symmetric) pair's zero, where the untrimmed pair, its
    wings at different frequencies, gets a steady roll moment."""
    from robustness.fault_detection import weak_motor_roll
    trimmed = weak_motor_roll(0.7, synchronise=True)
    untrimmed = weak_motor_roll(0.7, synchronise=False)
    assert trimmed['locked'] and not untrimmed['locked']
    assert untrimmed['frequency_hz'][0] < 0.7 * untrimmed['frequency_hz'][1]
    assert abs(untrimmed['mean_roll_nm']) > 1e-3
    assert abs(trimmed['mean_roll_nm']) < 0.02 * abs(untrimmed['mean_roll_nm']), (trimmed, untrimmed)

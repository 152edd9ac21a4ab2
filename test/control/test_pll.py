"""Phase estimator and synchroniser: synthetic signals and pure logic (no plant)."""
import math

import numpy as np
import pytest

from tiltwing_control.pll import (PhaseEstimate, PhaseEstimator, SyncConfig,
                                  WingSynchroniser)
from tiltwing_control.validation import wrap_pi

D = math.radians
OFFSET, AMP = D(-5.0), D(94.0)      # the prototype's +89 / -99 deg stroke


def synthetic(duration_s, freq_hz, rng, psi0=0.3, noise=D(1.0), drop=0.1, ripple=0.3,
              outliers=0.0, freq_fn=None):
    """Irregularly sampled phi = o + A cos(psi) with intra-cycle speed ripple, noise, drops.

    The ripple is the mechanism's: the crank runs fastest at the stroke reversals (psi = 0, pi)
    where the aerodynamic load through the yoke vanishes, slowest mid-stroke (the sim rig shows
    about +-35 %).
    """
    t, psi, out = 0.0, psi0, []
    while t < duration_s:
        dt = rng.uniform(0.002, 0.0045)           # ~317 Hz on average, jittered
        f = freq_fn(t) if freq_fn else freq_hz
        w = 2 * math.pi * f
        psi += w * dt * (1.0 + ripple * math.cos(2.0 * psi))
        t += dt
        if rng.random() < drop:
            continue
        phi = OFFSET + AMP * math.cos(psi) + rng.normal(0.0, noise)
        if outliers and rng.random() < outliers:
            phi += D(45.0)
        out.append((t, phi, wrap_pi(psi)))
    return out


def run_estimator(samples, est=None):
    est = est or PhaseEstimator()
    errs = []
    for t, phi, psi in samples:
        est.update(t, phi)
        e = est.estimate(t)
        errs.append((t, wrap_pi(e.phase_rad - psi) if e.valid else math.nan, e))
    return est, errs


def test_estimator_tracks_an_asymmetric_noisy_irregular_stroke():
    rng = np.random.default_rng(1)
    est, errs = run_estimator(synthetic(3.0, 10.0, rng))
    late = [(e, s) for t, e, s in errs if t > 1.0]
    ph = np.array([e for e, _ in late])
    assert not np.any(np.isnan(ph))
    assert np.sqrt(np.mean(ph ** 2)) < D(2.5)
    last = late[-1][1]
    # Mean flapping frequency of the rippled phase: f * sqrt(1 - r^2).
    assert last.frequency_hz == pytest.approx(10.0 * math.sqrt(1 - 0.3 ** 2), rel=0.03)
    assert last.offset_rad == pytest.approx(OFFSET, abs=D(1.0))
    assert last.amplitude_rad == pytest.approx(AMP, abs=D(1.5))


def test_estimator_acquires_within_two_cycles_without_a_frequency_hint():
    rng = np.random.default_rng(2)
    for f in (4.0, 8.0, 12.0):      # the mechanism tops out near 11 Hz
        _, errs = run_estimator(synthetic(1.0, f, rng, psi0=rng.uniform(-3, 3)))
        first_valid = next(t for t, e, s in errs if s.valid)
        assert first_valid < 2.0 / f
        late = np.array([e for t, e, s in errs if t > 3.0 / f])
        assert np.mean(np.isfinite(late)) > 0.95
        assert np.sqrt(np.nanmean(late ** 2)) < D(3.0)


def test_estimator_follows_a_spin_up():
    rng = np.random.default_rng(3)
    _, errs = run_estimator(synthetic(2.0, None, rng, freq_fn=lambda t: 5.0 + 5.0 * min(t, 1.0)))
    late = np.array([e for t, e, s in errs if t > 0.6])
    assert np.all(np.isfinite(late))
    assert np.sqrt(np.mean(late ** 2)) < D(3.0) and np.max(np.abs(late)) < D(15.0)


def test_estimator_rejects_outliers():
    rng = np.random.default_rng(4)
    est, errs = run_estimator(synthetic(2.0, 10.0, rng, outliers=0.02))
    late = np.array([e for t, e, s in errs if t > 0.5])
    assert est.rejected_samples > 5
    assert np.sqrt(np.nanmean(late ** 2)) < D(3.0)


def test_estimator_goes_stale_and_recovers_after_a_gap():
    rng = np.random.default_rng(5)
    samples = synthetic(2.0, 10.0, rng)
    first = [s for s in samples if s[0] < 0.8]
    second = [s for s in samples if s[0] > 1.2]
    est, _ = run_estimator(first)
    assert est.estimate(first[-1][0]).valid
    assert not est.estimate(first[-1][0] + 0.3).valid          # stale
    _, errs = run_estimator(second, est)
    assert est.reinitialisations >= 1
    late = np.array([e for t, e, s in errs if t > 1.5])
    assert np.all(np.isfinite(late)) and np.sqrt(np.mean(late ** 2)) < D(3.0)


def test_stopped_wing_is_not_a_valid_estimate():
    est = PhaseEstimator()
    for i in range(500):
        est.update(i * 0.002, D(3.0) + 0.001 * math.sin(i))
    assert not est.estimate().valid


@pytest.mark.parametrize('t,phi,field', [(0.0, math.nan, 'phi_rad'), (0.0, 4.0, 'phi_rad'),
                                         (math.inf, 0.0, 't_s')])
def test_estimator_input_validation(t, phi, field):
    with pytest.raises(ValueError, match=field):
        PhaseEstimator().update(t, phi)


def test_estimator_refuses_time_going_backwards():
    est = PhaseEstimator()
    est.update(1.0, 0.0)
    with pytest.raises(ValueError, match='earlier'):
        est.update(0.5, 0.0)


# ----------------------------------------------------------------------------- synchroniser logic
def est(phase, f=10.0, valid=True, t=0.0):
    return PhaseEstimate(valid, phase, f, 0.0, AMP, 0.01, t)


def test_left_ahead_slows_the_left_wing_and_speeds_the_right():
    s = WingSynchroniser()
    st = s.update(0.0, est(0.3), est(0.0), [0.7, 0.7])
    assert st.motor[0] < 0.7 < st.motor[1]
    assert st.motor[0] + st.motor[1] == pytest.approx(1.4)   # collective unchanged
    assert st.phase_error_rad == pytest.approx(0.3)


def test_trim_is_bounded_and_does_not_wind_up():
    cfg = SyncConfig()
    s = WingSynchroniser(cfg)
    for i in range(200):
        st = s.update(i * 0.005, est(math.pi * 0.9), est(0.0), [0.7, 0.7])
        assert abs(st.trim) <= cfg.trim_max_acquire + 1e-12
    # The error outside the integration zone never integrated; inside, saturation freezes it.
    assert s._integral == 0.0
    for i in range(200, 400):
        s.update(i * 0.005, est(D(10.0)), est(0.0), [0.7, 0.7])
    held = s._integral
    assert held != 0.0
    # Both wings saturated in the direction the integral pushes: it stops growing (anti-windup).
    s2 = WingSynchroniser(SyncConfig(motor_min=0.69, motor_max=0.71))
    for i in range(400):
        st = s2.update(i * 0.005, est(D(10.0)), est(0.0), [0.7, 0.7])
    assert st.motor == (0.69, 0.71)
    assert abs(s2._integral_trim(0.7)) < 0.02        # not wound up to the trim bound


def test_saturation_redistribution_preserves_the_differential():
    s = WingSynchroniser()
    st = s.update(0.0, est(-0.4), est(0.0), [0.98, 0.98])
    d = st.trim
    assert d < 0                        # left behind: speed the left up
    assert st.motor[0] == 1.0
    assert st.motor[0] - st.motor[1] == pytest.approx(-2 * d)


def test_lock_hysteresis_and_dwell():
    cfg = SyncConfig(lock_threshold_rad=D(5), unlock_threshold_rad=D(15), lock_dwell_cycles=2.0)
    s = WingSynchroniser(cfg)
    t = 0.0
    for _ in range(30):                 # 0.15 s < 2 cycles at 10 Hz
        t += 0.005
        assert not s.update(t, est(D(2)), est(0.0), [0.7, 0.7]).locked
    for _ in range(20):
        t += 0.005
        st = s.update(t, est(D(2)), est(0.0), [0.7, 0.7])
    assert st.locked
    # Between the thresholds: stays locked (the lock logic sees the error low-passed over a
    # quarter cycle, so it is fed for a while).
    for _ in range(40):
        t += 0.005
        st = s.update(t, est(D(10)), est(0.0), [0.7, 0.7])
        assert st.locked
    for _ in range(40):
        t += 0.005
        st = s.update(t, est(D(16)), est(0.0), [0.7, 0.7])
    assert not st.locked
    # An invalid estimate drops the lock at once.
    s2 = WingSynchroniser(cfg)
    for i in range(100):
        s2.update(i * 0.005, est(0.0), est(0.0), [0.7, 0.7])
    assert s2.locked
    assert not s2.update(0.6, est(0.0, valid=False), est(0.0), [0.7, 0.7]).locked


def test_roll_demand_has_priority_over_phase_locking():
    cfg = SyncConfig()
    s = WingSynchroniser(cfg)
    for i in range(100):
        s.update(i * 0.005, est(D(1)), est(0.0), [0.7, 0.7])
    assert s.locked
    st = s.update(0.6, est(D(30)), est(0.0), [0.8, 0.6])        # roll: differential 0.1
    assert st.state == 'roll_priority' and not st.locked
    # The roll differential reaches the motors in full (only the learned mismatch trim is kept).
    assert (st.motor[0] - st.motor[1]) == pytest.approx(0.2 - 2 * st.trim)
    assert abs(st.trim) <= cfg.trim_max_locked
    # Hysteresis: a differential between the resume and release levels keeps roll priority ...
    t = 0.6
    for _ in range(40):
        t += 0.005
        st = s.update(t, est(D(30)), est(0.0), [0.715, 0.685])
    assert st.state == 'roll_priority'
    # ... and it resumes after half a cycle below the resume level.
    states = []
    for _ in range(20):
        t += 0.005
        states.append(s.update(t, est(D(30)), est(0.0), [0.702, 0.698]).state)
    assert states[0] == 'roll_priority' and states[-1] == 'acquiring'


def test_zero_mean_roll_corrections_do_not_release_the_lock():
    s = WingSynchroniser()
    t = 0.0
    for i in range(400):
        t += 0.005
        d = 0.03 * math.sin(2 * math.pi * 25.0 * t)      # fast, zero-mean attitude corrections
        st = s.update(t, est(D(1)), est(0.0), [0.7 + d, 0.7 - d])
    assert st.state == 'locked'


def test_disabled_passes_the_demand_through():
    s = WingSynchroniser()
    st = s.update(0.0, est(1.0), est(0.0), [-0.3, 0.4], enabled=False)
    assert st.motor == (-0.3, 0.4) and st.state == 'inactive' and not st.locked


def test_gain_design_places_the_closed_loop_poles():
    cfg = SyncConfig(plant_gain_rad_per_s=60.0, loop_bandwidth_hz=2.0, loop_damping=1.0)
    kp, ki, kd = cfg.gains()
    wn = 2 * math.pi * 2.0
    # s^2 + 2K Kp s + 2K Ki = (s + wn)^2
    assert 2 * 60.0 * kp == pytest.approx(2 * wn)
    assert 2 * 60.0 * ki == pytest.approx(wn * wn)
    assert kd == 0.0


@pytest.mark.parametrize('kw,field', [({'trim_max_locked': 0.5}, 'trim_max_locked'),
                                      ({'unlock_threshold_rad': 0.01}, 'unlock_threshold_rad'),
                                      ({'loop_bandwidth_hz': 20.0}, 'loop_bandwidth_hz'),
                                      ({'integral_mode': 'x'}, 'integral_mode')])
def test_bad_sync_config(kw, field):
    with pytest.raises(ValueError, match=field):
        SyncConfig(**kw)


def test_bad_demand():
    with pytest.raises(ValueError, match=r'demand\[motor_right\]'):
        WingSynchroniser().update(0.0, est(0.0), est(0.0), [0.5, math.nan])
    with pytest.raises(ValueError, match=r'demand\[motor_left\]'):
        WingSynchroniser().update(0.0, est(0.0), est(0.0), [1.5, 0.5])


# ----------------------------------------------------------------------------- split-cycle roll
SPLIT = SyncConfig(roll_actuation='split_cycle')


def test_split_cycle_modulates_in_antiphase_at_twice_the_flapping_phase():
    s = WingSynchroniser(SPLIT)
    for i in range(100):
        s.update(i * 0.005, est(0.0), est(0.0), [0.7, 0.7])
    assert s.locked
    d, psi_l, psi_r = 0.02, D(40.0), D(37.0)
    st = s.update(0.5, est(psi_l), est(psi_r), [0.7 + d, 0.7 - d])
    a = SPLIT.split_cycle_gain * d
    p = SPLIT.split_cycle_phase_rad
    collective_l, collective_r = 0.7 - st.trim, 0.7 + st.trim
    assert st.split_cycle_amplitude == pytest.approx(a)
    assert st.motor[0] == pytest.approx(collective_l + a * math.cos(2 * psi_l + p))
    assert st.motor[1] == pytest.approx(collective_r - a * math.cos(2 * psi_r + p))
    # The phase loop keeps working and the lock is not released for roll.
    assert st.state == 'locked' and st.locked and not st.split_cycle_saturated


def test_split_cycle_holds_the_lock_through_a_sustained_roll_demand():
    s = WingSynchroniser(SPLIT)
    t = 0.0
    states = set()
    for i in range(400):
        t += 0.005
        psi = wrap_pi(2 * math.pi * 10.0 * t)
        st = s.update(t, est(psi), est(psi), [0.78, 0.62])      # differential 0.08 for 2 s
        if t > 0.5:
            states.add(st.state)
    assert states == {'locked'}
    # The mean over whole cycles carries no differential: no frequency difference, no slip.
    m = []
    s2 = WingSynchroniser(SPLIT)
    for i in range(200):
        t = i * 0.0005
        psi = wrap_pi(2 * math.pi * 10.0 * t)
        m.append(s2.update(t, est(psi), est(psi), [0.75, 0.65]).motor)
    m = np.array(m)
    assert np.mean(m[:, 0] - m[:, 1]) == pytest.approx(0.0, abs=1e-3)
    assert np.ptp(m[:, 0] - m[:, 1]) == pytest.approx(4 * min(SPLIT.split_cycle_gain * 0.05, SPLIT.split_cycle_max_amplitude), rel=0.02)


def test_split_cycle_amplitude_is_bounded_and_reported():
    s = WingSynchroniser(SPLIT)
    st = s.update(0.0, est(0.0), est(0.0), [0.9, 0.5])
    assert st.split_cycle_amplitude == pytest.approx(SPLIT.split_cycle_max_amplitude)
    assert st.split_cycle_saturated
    assert all(SPLIT.motor_min <= u <= SPLIT.motor_max for u in st.motor)


def test_split_cycle_without_a_phase_estimate_passes_the_differential():
    s = WingSynchroniser(SPLIT)
    bad = PhaseEstimate(False, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    st = s.update(0.0, bad, bad, [0.75, 0.65])
    assert st.motor == pytest.approx((0.75, 0.65)) and st.split_cycle_amplitude == 0.0


@pytest.mark.parametrize('kw,field', [({'roll_actuation': 'tilt'}, 'roll_actuation'),
                                      ({'split_cycle_gain': -1.0}, 'split_cycle_gain'),
                                      ({'split_cycle_max_amplitude': 2.0}, 'split_cycle_max_amplitude')])
def test_bad_split_cycle_config(kw, field):
    with pytest.raises(ValueError, match=field):
        SyncConfig(**kw)

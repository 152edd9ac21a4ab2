"""Wing synchronisation in closed loop with the simulated plant (two mismatched motors).

Motors deliberately mismatched by a few per cent (KV -4 %, friction +6 %, resistance +3 % on
the right), flapping-angle sensor noise 0.5 deg, samples at ~333 Hz (the sensor polls at
317 Hz), optionally with dropped samples. Phase truth: the sim's crank angles.
"""
import math

import numpy as np
import pytest

from control.sim_harness import MISMATCHED, make_plant, run_sync
from tiltwing_control.pll import PhaseEstimator, SyncConfig, WingSynchroniser
from tiltwing_control.validation import wrap_pi

D = math.radians
NOISY = dict(MISMATCHED, joint_noise_rad=D(0.5))
RATE = 317.0
ENABLE_S = 0.4


def cycles_to_lock(log, t0):
    a = log.arrays()
    t, locked, f = a['t'], a['locked'], a['freq']
    after = t >= t0
    idx = np.flatnonzero(after & locked)
    if idx.size == 0:
        return math.inf, None
    i = idx[0]
    # must stay locked from then on
    assert np.all(locked[i:]), 'lock was lost again after acquisition'
    mean_f = np.mean(f[after & (t <= t[i])])
    return (t[i] - t0) * mean_f, i


def offset_for_start(start_rad):
    """Initial crank offset that makes the phase error start_rad when the sync starts.

    The open-loop drift up to ENABLE_S (spin-up of two mismatched motors) depends a little on
    the offset itself, so it is found by a few short fixed-point iterations.
    """
    offset = -start_rad
    for _ in range(4):
        plant = make_plant(NOISY, crank_rad=(0.0, offset))
        log = run_sync(plant, ENABLE_S, lambda t: (0.8, 0.8), enable_at_s=10.0, sample_rate_hz=RATE)
        miss = wrap_pi(start_rad - log.true_error[-1])
        if abs(miss) < D(5.0):
            break
        offset -= miss
    return offset


@pytest.mark.parametrize('start_deg', [-179, -135, -90, -45, 20, 90, 135, 179])
def test_lock_from_any_initial_phase_within_five_cycles(start_deg):
    plant = make_plant(NOISY, crank_rad=(0.0, offset_for_start(D(start_deg))))
    log = run_sync(plant, 2.0, lambda t: (0.8, 0.8), enable_at_s=ENABLE_S, sample_rate_hz=RATE)
    a = log.arrays()
    start_err = a['true_error'][np.searchsorted(a['t'], ENABLE_S)]
    assert abs(wrap_pi(start_err - D(start_deg))) < D(40.0)   # coverage of the circle is what matters
    n, i = cycles_to_lock(log, ENABLE_S)
    assert n <= 5.0, f'lock took {n:.2f} cycles from {math.degrees(start_err):.0f} deg'
    # When the flag says locked, the true phases agree.
    assert abs(a['true_error'][i]) < D(8.0)


def test_steady_phase_error_rms_and_lock_through_throttle_steps():
    plant = make_plant(NOISY, crank_rad=(0.0, 1.0))

    def demand(t):
        if t < 2.0:
            return (0.75, 0.75)
        if t < 3.5:
            return (0.95, 0.95)      # step up
        return (0.6, 0.6)            # step down

    log = run_sync(plant, 5.0, demand, enable_at_s=0.3, sample_rate_hz=RATE)
    a = log.arrays()
    t, err, locked = a['t'], a['true_error'], a['locked']
    steady = (t > 1.0) & (t < 2.0)
    rms = math.degrees(np.sqrt(np.mean(err[steady] ** 2)))
    assert rms <= 2.0, f'steady RMS phase error {rms:.2f} deg'
    # Locked before the first step, and held through both steps to the end.
    held = t > 1.0
    assert np.all(locked[held]), 'lock lost during a throttle step'
    after = (t > 4.0)
    assert math.degrees(np.sqrt(np.mean(err[after] ** 2))) <= 2.0
    # The trim really compensates the mismatch: the right (slower) motor gets more throttle.
    m = a['motor'][steady]
    assert np.mean(m[:, 1] - m[:, 0]) > 0.0


def test_roll_step_is_honoured_and_the_lock_comes_back():
    plant = make_plant(NOISY, crank_rad=(0.0, 2.0))
    roll = 0.08

    def demand(t):
        if 1.5 <= t < 2.0:
            return (0.8 + roll, 0.8 - roll)
        return (0.8, 0.8)

    sync = WingSynchroniser(SyncConfig())
    log = run_sync(plant, 3.5, demand, sync=sync, enable_at_s=0.3, sample_rate_hz=RATE)
    a = log.arrays()
    t, locked, m = a['t'], a['locked'], a['motor']
    assert np.all(locked[(t > 1.2) & (t < 1.5)])
    during = (t > 1.51) & (t < 2.0)
    # Honoured: the motors carry the demanded differential (minus at most the bounded
    # mismatch trim), and the lock flag is released.
    diff = m[during, 0] - m[during, 1]
    assert np.all(diff > 2 * roll - 2 * SyncConfig().trim_max_locked)
    assert np.mean(diff) == pytest.approx(2 * roll, abs=0.03)
    assert not np.any(locked[during])
    assert np.abs(a['true_error'][during]).max() > D(20.0)      # the phases really slipped
    n, _ = cycles_to_lock(log, 2.0)
    assert n <= 5.0


def test_sync_with_dropped_samples():
    plant = make_plant(NOISY, crank_rad=(0.0, -2.5))
    log = run_sync(plant, 2.5, lambda t: (0.85, 0.85), enable_at_s=ENABLE_S, sample_rate_hz=RATE,
                   drop_prob=0.15, seed=7)
    n, _ = cycles_to_lock(log, ENABLE_S)
    assert n <= 5.0
    a = log.arrays()
    late = a['t'] > 1.5
    assert math.degrees(np.sqrt(np.mean(a['true_error'][late] ** 2))) <= 2.0


def test_split_cycle_roll_keeps_the_lock_and_makes_the_plain_differentials_moment():
    """Roll as a phase-locked 2f modulation (sync.roll_actuation: split_cycle) on the
    mismatched rig: the lock is never released, the phases do not slip, and the mean roll
    moment has the demand's sign and about the plain differential's size (the gain's
    calibration, bench/calibrate_split_cycle.py)."""
    import dataclasses
    cfg = dataclasses.replace(SyncConfig(), roll_actuation='split_cycle')
    plant = make_plant(NOISY, crank_rad=(0.0, 1.0))
    u0, d, t_on, t_off = 0.72, 0.03, 1.5, 2.5
    sync = WingSynchroniser(cfg)
    est = (PhaseEstimator(), PhaseEstimator())
    roll_nm, true_err, locked = [], [], []
    every = round(1.0 / (RATE * plant.dt_s))
    cmd = [u0, u0]
    for i in range(int(round(t_off / plant.dt_s))):
        plant.step(cmd, (0.0, 0.0))
        t = plant.time_s
        out = plant.output(detail=False)
        if t >= t_on:
            roll_nm.append(float(np.sum(out.aero_torque_body_nm[:, 0])))
        if (i + 1) % every:
            continue
        for k in (0, 1):
            est[k].update(t, float(out.flap_measured_rad[k]))
        dem = (u0 + d, u0 - d) if t >= t_on else (u0, u0)
        st = sync.update(t, est[0].estimate(t), est[1].estimate(t), dem, enabled=t >= 0.3)
        cmd = list(st.motor)
        if t >= 1.2:
            locked.append(st.locked)
            true_err.append(wrap_pi(out.crank_rad[0] - out.crank_rad[1]))
    assert all(locked)
    assert math.degrees(np.abs(true_err).max()) < 20.0
    # The plain differential's mean moment, each unit at its own throttle over whole cycles
    # (on the rig the units do not interact).
    per_unit = {}
    for u in (u0 + d, u0 - d):
        p = make_plant(NOISY, crank_rad=(0.0, 0.0))
        p.run(int(round(0.6 / p.dt_s)), (u, u), (0.0, 0.0))
        acc = []
        for _ in range(int(round(0.5 / p.dt_s))):     # five cycles at ~10 Hz
            p.step((u, u), (0.0, 0.0))
            acc.append(p.output(detail=False).aero_torque_body_nm[:, 0])
        per_unit[u] = np.mean(acc, axis=0)
    plain = per_unit[u0 + d][0] + per_unit[u0 - d][1]
    split = np.mean(roll_nm)
    assert plain > 0.0 and split > 0.0
    assert split == pytest.approx(plain, rel=0.4)

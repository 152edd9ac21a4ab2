"""Glide-mode dihedral servo: geometry, the two controllers, and closed loop on the sim's
transmission (static + Coulomb friction, ESC deadband, Scotch-yoke dead points)."""
import math

import numpy as np
import pytest

from control.sim_harness import make_plant, run_servo
from tiltwing_control.dihedral import (DihedralServo, DihedralServoConfig, branch_from_phase,
                                       dihedral_for_flap_angle, flap_angle_for_dihedral)

D = math.radians
GLIDE_TILT = (D(40.0), D(40.0))


# ----------------------------------------------------------------------------- geometry
def test_dihedral_geometry_round_trip_and_signs():
    beta = D(40)
    for gam in np.radians([-35, -10, 0, 5, 20, 38]):
        phi = flap_angle_for_dihedral(gam, beta)
        assert dihedral_for_flap_angle(phi, beta) == pytest.approx(gam, abs=1e-12)
    # Leading edge swept back (phi < 0) in a forward-tilted stroke plane lifts the tip.
    assert dihedral_for_flap_angle(D(-30), beta) > 0
    assert flap_angle_for_dihedral(D(10), beta) < 0
    # No dihedral can be made with an untilted stroke plane; beyond sin(beta) is unreachable.
    assert dihedral_for_flap_angle(D(60), 0.0) == 0.0
    with pytest.raises(ValueError, match='dihedral_rad'):
        flap_angle_for_dihedral(D(45), beta)


def test_branch_from_phase():
    # phi = o + A cos(psi): rising (d phi/d command > 0) for psi in (-pi, 0).
    assert branch_from_phase(-math.pi / 2) == 1
    assert branch_from_phase(math.pi / 2) == -1


# ----------------------------------------------------------------------------- controller logic
def test_paper_controller_is_p_with_a_deadzone():
    s = DihedralServo(DihedralServoConfig(variant='paper', paper_kp_per_rad=1.5))
    assert s.update(0.0, 0.0, D(9.0)).command == 0.0
    out = s.update(0.01, 0.0, D(20.0))
    assert out.command == pytest.approx(1.5 * D(20.0))
    out = s.update(0.02, 0.0, D(-20.0))
    assert out.command == pytest.approx(-1.5 * D(20.0))
    # Mechanism sign: on the other crank half the command flips.
    s.set_branch(-1)
    assert s.update(0.03, 0.0, D(20.0)).command == pytest.approx(-1.5 * D(20.0))


def test_improved_kicks_a_stuck_wing_and_holds_when_settled():
    s = DihedralServo(DihedralServoConfig())
    c = s.config
    t = 0.0
    cmds = []
    for _ in range(30):                 # wing does not move: the kick grows
        t += 0.002
        cmds.append(s.update(t, 0.0, D(3.0)).command)
    assert cmds[-1] > cmds[5] >= c.breakaway_command
    assert max(cmds) <= c.kick_max + c.integral_max + 1e-12
    s2 = DihedralServo(DihedralServoConfig())
    for i in range(30):                 # at the setpoint and still: HOLD, motor off
        out = s2.update(i * 0.002, D(0.2), D(0.0))
    assert out.state == 'hold' and out.command == 0.0


@pytest.mark.parametrize('kw,field', [({'variant': 'pid'}, 'variant'),
                                      ({'settle_band_rad': 0.1}, 'settle_band_rad'),
                                      ({'command_max': 2.0}, 'command_max')])
def test_bad_config(kw, field):
    with pytest.raises(ValueError, match=field):
        DihedralServoConfig(**kw)


def test_bad_inputs():
    s = DihedralServo()
    with pytest.raises(ValueError, match='setpoint_rad'):
        s.update(0.0, 0.0, D(85.0))
    with pytest.raises(ValueError, match='phi_rad'):
        s.update(0.0, math.nan, 0.0)
    with pytest.raises(ValueError, match='branch'):
        s.set_branch(0)


# ----------------------------------------------------------------------------- closed loop on the sim

# Steps in phi (deg) for the left wing; the right wing gets the mirrored sequence. Includes the
# small steps the paper found hard (1-3 deg).
STEPS = [0, 20, 22, -10, -11, 30, 29, -40, -37, 5, 6, 3]
HOLD_S = 1.2


def steps_fn(steps, hold_s):
    def sp(t):
        k = min(int(t / hold_s), len(steps) - 1)
        return (D(steps[k]), D(-steps[k]))
    return sp


def settle_errors(log, steps, hold_s, tail_s=0.3):
    """Final error and motion during the last ``tail_s`` of every hold (deg), per step and wing."""
    a = log.arrays()
    t, phi, sp = a['t'], np.degrees(a['phi']), np.degrees(a['setpoint'])
    final, motion = [], []
    for k in range(1, len(steps)):
        end = (k + 1) * hold_s
        win = (t > end - tail_s) & (t < end - 0.002)
        final.append(sp[win][-1] - phi[win][-1])
        motion.append(np.ptp(phi[win], axis=0))
    return np.array(final), np.array(motion)


WIND_RAMP_S = 0.5


def glide_plant(wind_mps=0.0, crank_rad=(0.0, 0.0), ramp_s=WIND_RAMP_S, rest_s=0.2, seed=0):
    """Both wings at rest in the glide set-up (tilt 40 deg), the head wind brought up from 0 to
    ``wind_mps`` over ``ramp_s`` with the motors off, then ``rest_s`` at full wind, as the paper's
    fan spins up: the flow presses the passive pitch onto its stop while it is still weak.
    (Switched on at once, 6 m/s hits a wing hanging broadside, theta = 0, whose load on the crank
    is ~3x the stopped wing's.) Returns the plant; its clock is not reset (see run_steps)."""
    plant = make_plant({'joint_noise_rad': D(0.2), 'seed': seed}, crank_rad=crank_rad)
    n = int(round(ramp_s / plant.dt_s))
    for i in range(n):
        plant.wind_mps = (-wind_mps * (i + 1) / n, 0.0, 0.0)
        plant.step([0.0, 0.0], GLIDE_TILT)
    plant.wind_mps = (-wind_mps, 0.0, 0.0)
    plant.run(int(round(rest_s / plant.dt_s)), [0.0, 0.0], GLIDE_TILT)
    return plant


def run_steps(plant, servos, steps, hold_s, setpoints=None):
    """The step sequence (``setpoints``: phi setpoints of t, default the phi steps ``steps``) from
    the plant's current time; the log's clock starts at 0 there."""
    t0 = plant.time_s
    fn = setpoints or steps_fn(steps, hold_s)
    log = run_servo(plant, servos, lambda t: fn(t - t0), hold_s * len(steps), GLIDE_TILT)
    log.t = [t - t0 for t in log.t]
    return log


def direction_changes(log, steps, hold_s, tail_s=0.3, still_rad=1e-4):
    """Per step and wing: how often the wing reversed its direction in the hold's last ``tail_s``
    (sample-to-sample moves above ``still_rad`` only). A sustained oscillation reverses again
    and again; a single late correction does not reverse at all."""
    a = log.arrays()
    t, phi = a['t'], a['phi']
    out = []
    for k in range(1, len(steps)):
        end = (k + 1) * hold_s
        d = np.diff(phi[(t > end - tail_s) & (t < end - 0.002)], axis=0)
        row = []
        for w in (0, 1):
            s = np.sign(d[np.abs(d[:, w]) > still_rad, w])
            row.append(int(np.sum(s[1:] != s[:-1])))
        out.append(row)
    return np.array(out)


def test_improved_servo_within_two_degrees_without_oscillation():
    plant = make_plant({'joint_noise_rad': D(0.2)})
    servos = [DihedralServo(DihedralServoConfig()) for _ in range(2)]
    log = run_servo(plant, servos, steps_fn(STEPS, HOLD_S), HOLD_S * len(STEPS), GLIDE_TILT)
    final, motion = settle_errors(log, STEPS, HOLD_S)
    assert np.max(np.abs(final)) <= 2.0, final
    # No sustained oscillation: the wing is still during the last 0.3 s of every hold.
    assert np.max(motion) < 0.05, motion


def test_improved_servo_holds_against_the_wind_load():
    plant = glide_plant(6.0)                    # the paper's 6 m/s fan, head-on
    servos = [DihedralServo(DihedralServoConfig()) for _ in range(2)]
    log = run_steps(plant, servos, STEPS, HOLD_S)
    final, motion = settle_errors(log, STEPS, HOLD_S)
    assert np.max(np.abs(final)) <= 2.0, final
    # No sustained oscillation: still over the last 0.1 s of every hold, and no reversal in the
    # last 0.3 s (one late correction, when the noisy estimate crosses the 1.5 deg hold band
    # after a small step, is a single move, not an oscillation).
    _, still = settle_errors(log, STEPS, HOLD_S, tail_s=0.1)
    assert np.max(still) < 0.05, still
    assert np.max(direction_changes(log, STEPS, HOLD_S)) == 0


@pytest.mark.parametrize('tilt_deg', [25.0, 40.0, 50.0])
def test_paper_controller_holds_zero_dihedral_in_the_wind_with_zero_command(tilt_deg):
    """The paper's glide test (Table II): servo set to 0 deg dihedral, 6 m/s fan, tilt 25-50
    deg: the wing stayed at 1 deg +- 0.2 deg. Inside its deadzone the paper's controller sends
    exactly 0, so only the transmission's static friction can hold the wind's load on the crank
    (which the sim's old load-independent stiction could not: blown back 36-53 deg)."""
    tilt = (D(tilt_deg), D(tilt_deg))
    plant = make_plant({'joint_noise_rad': D(0.2)})
    n = int(round(WIND_RAMP_S / plant.dt_s))
    servos = [DihedralServo(DihedralServoConfig(variant='paper')) for _ in range(2)]
    log = run_servo(plant, servos, lambda t: (0.0, 0.0), WIND_RAMP_S, tilt)   # still air: nothing to do
    for i in range(n):
        plant.wind_mps = (-6.0 * (i + 1) / n, 0.0, 0.0)
        log = run_servo(plant, servos, lambda t: (0.0, 0.0), plant.dt_s, tilt, log=log)
    log = run_servo(plant, servos, lambda t: (0.0, 0.0), 2.0, tilt, log=log)
    a = log.arrays()
    assert np.all(a['command'] == 0.0)
    assert np.max(np.abs(np.degrees(a['phi']))) < 0.2


def test_paper_controller_flap_angle_steps_within_five_degrees_on_average():
    """The paper's P + +-10 deg deadzone on flapping-angle (phi) setpoints of 15 deg or more
    (smaller ones fall inside its deadzone by design), still air, the error in phi: its
    'general accuracy of under 5 deg' as mean and median; single steps can stop up to the
    deadzone edge. The paper's test proper, dihedral commands in the wind, is
    test_paper_controller_reaches_commanded_dihedral_within_five_degrees."""
    steps = [0, 25, -15, 20, 50, 30, -20, -45, -25, 10, 40, 15, -5, 30]
    plant = make_plant({'joint_noise_rad': D(0.2)})
    servos = [DihedralServo(DihedralServoConfig(variant='paper')) for _ in range(2)]
    log = run_servo(plant, servos, steps_fn(steps, 1.0), 1.0 * len(steps), GLIDE_TILT)
    final, motion = settle_errors(log, steps, 1.0)
    err = np.abs(final)
    assert np.mean(err) <= 5.0
    assert np.median(err) <= 5.0
    assert np.max(err) <= 10.5          # it can never stop further out than its deadzone (+noise)
    assert np.max(motion) < 0.05        # no oscillation without load


# Dihedral commands (deg, tip up positive, both wings), as glide/dihedral_command gives them:
# every step >= 10 deg of dihedral (>= 15 deg of phi at 40 deg tilt, outside the deadzone).
DIHEDRAL_STEPS = [0, 20, -10, 15, 35, 20, -15, -30, -15, 5, 25, 10, -5, 20]


def dihedral_steps_fn(gammas_deg, hold_s, tilt_rad=GLIDE_TILT):
    """phi setpoints for dihedral commands, through the node's mapping (flap_angle_for_dihedral
    at each wing's tilt)."""
    phis = [tuple(flap_angle_for_dihedral(D(g), tilt_rad[k]) for k in (0, 1)) for g in gammas_deg]

    def sp(t):
        return phis[min(int(t / hold_s), len(phis) - 1)]
    return sp


def dihedral_settle_errors(log, gammas_deg, hold_s, tilt_rad=GLIDE_TILT):
    """Commanded minus reached dihedral (deg) at the end of every hold, per step and wing."""
    a = log.arrays()
    out = []
    for k in range(1, len(gammas_deg)):
        i = np.searchsorted(a['t'], (k + 1) * hold_s - 0.002) - 1      # the hold's last sample
        out.append([math.degrees(D(gammas_deg[k]) - dihedral_for_flap_angle(float(a['phi'][i, w]), tilt_rad[w]))
                    for w in (0, 1)])
    return np.array(out)


def dihedral_errors(variant, wind_mps, seeds, steps=DIHEDRAL_STEPS, hold_s=HOLD_S):
    """Dihedral errors (deg, (steps x seeds, 2)) of a servo ``variant`` on the glide plant, one
    run per plant noise seed."""
    errs = []
    for seed in seeds:
        plant = glide_plant(wind_mps, seed=seed)
        servos = [DihedralServo(DihedralServoConfig(variant=variant)) for _ in range(2)]
        log = run_steps(plant, servos, steps, hold_s, setpoints=dihedral_steps_fn(steps, hold_s))
        errs.append(dihedral_settle_errors(log, steps, hold_s))
    return np.concatenate(errs)


@pytest.mark.parametrize('wind_mps', [0.0, 6.0])
def test_paper_controller_reaches_commanded_dihedral_within_five_degrees(wind_mps):
    """The paper's test as it reports it: dihedral and anhedral commands, under the 6 m/s wind
    load (and in still air), repeated; 'a general accuracy of under 5 deg of deviation', with
    'performance challenges ... when commanding smaller angle changes'. The error is taken in
    the commanded quantity, the dihedral. Steps of 25 deg and more all end within 5 deg; a
    smaller one can stop anywhere its deadzone allows (+-10 deg of phi is +-6.4 deg of dihedral
    at 40 deg tilt), but not beyond that edge, and most of them end within 5 deg too."""
    err = np.abs(dihedral_errors('paper', wind_mps, seeds=(1, 2)))
    size = np.tile(np.abs(np.diff(DIHEDRAL_STEPS)), 2)
    edge = math.degrees(dihedral_for_flap_angle(-D(10.0), GLIDE_TILT[0]))
    assert np.sum(size >= 25) >= 8
    assert np.all(err[size >= 25] <= 5.0), err[size >= 25]
    assert np.mean(err) <= 5.0, err
    assert np.mean(err <= 5.0) >= 0.8, err          # 'general': most steps, not by chance (~0.5)
    assert np.max(err) <= edge + 0.5, (err, edge)


def test_paper_controller_does_not_move_for_steps_inside_its_deadzone():
    """1-3 deg steps after a settled large step, each keeping the error inside +-10 deg: the
    command stays exactly zero and the wing does not move, whatever error the large step left."""
    plant = make_plant({'joint_noise_rad': D(0.2)})
    servos = [DihedralServo(DihedralServoConfig(variant='paper')) for _ in range(2)]
    big = (D(25.0), D(-25.0))
    log = run_servo(plant, servos, lambda t: big if t >= 0.2 else (0.0, 0.0), 1.2, GLIDE_TILT)
    a = log.arrays()
    phi0 = a['phi'][-1]
    assert np.all(a['command'][a['t'] > 1.0] == 0.0)           # settled, inside the deadzone
    err0 = np.array(big) - phi0
    assert np.all(np.abs(err0) < D(10.0) + 1e-9)
    # Small steps toward the wing (the error shrinks or changes sign but stays below 10 deg).
    deltas = [D(1.0), D(3.0), D(2.0)]
    for dlt in deltas:
        sp = tuple(float(big[k] - np.sign(err0[k]) * dlt) for k in (0, 1))
        t0 = plant.time_s
        log = run_servo(plant, servos, lambda t, sp=sp: sp, 0.6, GLIDE_TILT)
        a = log.arrays()
        assert np.all(a['command'] == 0.0), dlt
        assert np.max(np.abs(a['phi'] - phi0)) < D(0.05), (dlt, t0)


def test_servo_on_the_other_crank_half():
    # Crank at pi: phi = A/2 sin(psi) falls with a positive command (branch -1).
    plant = make_plant({'joint_noise_rad': D(0.2)}, crank_rad=(math.pi, math.pi))
    servos = [DihedralServo(DihedralServoConfig(), branch=-1) for _ in range(2)]
    steps = [0, 15, 12, -20]
    log = run_servo(plant, servos, steps_fn(steps, HOLD_S), HOLD_S * len(steps), GLIDE_TILT)
    final, motion = settle_errors(log, steps, HOLD_S)
    assert np.max(np.abs(final)) <= 2.0 and np.max(motion) < 0.05

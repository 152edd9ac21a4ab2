"""Tilt-servo monitor (servo_monitor.py) and the mixer's pinned allocation, in simulated time.

The loop below is the mode manager's, without ROS: the mixer allocates each demand (with the
monitor's pins), the monitor sees the published command, and a servo model like the
simulator's (rate-limited move toward its setpoint, 10.5 rad/s; tiltwing_sim.faults'
stuck / slow semantics) answers with measured angles, delayed by a transport lag and with
sensor noise.
"""
from collections import deque
import random

import numpy as np
import pytest

from tiltwing_control.mixers import GLIDE, HOVER, PITCH, ROLL, THRUST, YAW, Mixer, flapping_body_wrench
from tiltwing_control.servo_monitor import OK, SLOW, STUCK, ServoMonitorConfig, TiltServoMonitor, TimeWentBack

DT_S = 0.002          # feedback period (the sim's 500 Hz joint states)
CONTROL_EVERY = 5     # one allocation per 5 samples: the mode manager's 100 Hz
SERVO_RATE = 10.5     # the simulated servo's slew, rad/s


class Loop:
    """Mixer + monitor + simulated servos; `fault[k]` is None, 'stuck' or ('slow', rad/s)."""

    def __init__(self, lag_s=0.02, noise_rad=0.0, seed=1, config=None, thrust_n=0.30):
        self.mixer = Mixer()
        self.monitor = TiltServoMonitor(config or ServoMonitorConfig())
        self.lag_steps = int(round(lag_s / DT_S))
        self.noise = noise_rad
        self.rng = random.Random(seed)
        self.n = 0
        self.t = 0.0
        self.servo = [0.0, 0.0]
        self.slow_sp = [None, None]
        self.fault = [None, None]
        self.cmds = deque([(0.0, 0.0)] * (self.lag_steps + 1), maxlen=self.lag_steps + 1)
        self.thrust = thrust_n
        self.alloc = None
        self.cmd = [0.0, 0.0]
        self.log = []          # per allocation: (t, cmd_l, cmd_r, meas_l, meas_r, states, unallocated, pins,
        #                  true body moment [roll, pitch, yaw])
        self.events = []
        self.mixer.reset([0.0, 0.0, 0.0, 0.0], 0.0)

    def step(self, moments=(0.0, 0.0, 0.0), mode=HOVER):
        self.n += 1
        self.t = self.n * DT_S
        t = self.t
        # servos move toward the command they received lag_s ago
        setpoint = list(self.cmds[0])
        for k in range(2):
            f = self.fault[k]
            if f == 'stuck':
                continue
            sp = setpoint[k]
            if f is not None:                       # slow: the setpoint itself is rate-limited
                prev = self.servo[k] if self.slow_sp[k] is None else self.slow_sp[k]
                step = f[1] * DT_S
                sp = self.slow_sp[k] = prev + max(-step, min(step, sp - prev))
            else:
                self.slow_sp[k] = None
            d = SERVO_RATE * DT_S
            self.servo[k] += max(-d, min(d, sp - self.servo[k]))
        meas = [s + (self.rng.gauss(0.0, self.noise) if self.noise else 0.0) for s in self.servo]
        self.events += self.monitor.measure(t, meas)
        if self.n % CONTROL_EVERY == 0:
            pins = self.monitor.pins(t, (0.0, 0.0))
            a = self.alloc = self.mixer.allocate([self.thrust, *moments], t, mode, pinned=pins)
            cmd = list(a.tilt_rad)
            for k, target in self.monitor.probe_targets().items():
                cmd[k] = target
            self.cmd = cmd
            self.monitor.command(t, cmd)
            # what the plant really makes: the servos where they are, the motors as commanded
            true = flapping_body_wrench(self.mixer.config.geometry, self.mixer.config.unit,
                                        [a.motor[0], a.motor[1], self.servo[0], self.servo[1]])
            self.log.append((t, cmd[0], cmd[1], meas[0], meas[1], self.monitor.states,
                             a.unallocated, dict(pins), true[3:]))
        self.cmds.append(tuple(self.cmd) if self.alloc else (0.0, 0.0))
        return self.alloc

    def run(self, duration_s, moments=(0.0, 0.0, 0.0), mode=HOVER):
        a = None
        for _ in range(int(round(duration_s / DT_S))):
            a = self.step(moments, mode)
        return a

    def first(self, pred):
        return next((row for row in self.log if pred(row)), None)


def demand_profile(k):
    """Pitch and yaw steps (N m) that keep the rate limits busy: the mixer's own steps."""
    seq = [(0.0, 2e-3, 0.0), (0.0, -2e-3, 4e-3), (0.0, 0.0, -4e-3), (0.0, 4e-3, 4e-3),
           (0.0, -4e-3, -4e-3), (0.0, 0.5e-3, 0.0), (0.0, 0.0, 0.0), (0.0, -3e-3, 1e-3)]
    return seq[k % len(seq)]


# ---------------------------------------------------------------------------- healthy servos
@pytest.mark.parametrize('lag_s, noise_rad', [(0.0, 0.0), (0.02, 0.0087), (0.08, 0.0087)])
def test_no_false_alarm_on_healthy_servos_following_the_mixers_steps(lag_s, noise_rad):
    loop = Loop(lag_s=lag_s, noise_rad=noise_rad, seed=3)
    for k in range(40):                         # 40 demand steps of 0.25 s: 10 s
        loop.run(0.25, demand_profile(k))
    cmds = np.array([(r[1], r[2]) for r in loop.log])
    swing = float(np.max(cmds) - np.min(cmds))
    assert swing > 1.0, swing                   # the commands did move a lot (rate-limited ramps)
    rate = np.max(np.abs(np.diff(cmds, axis=0))) / (DT_S * CONTROL_EVERY)
    assert rate == pytest.approx(loop.mixer.config.tilt_rate_rad_per_s, rel=0.01)
    assert all(r[5] == (OK, OK) for r in loop.log), loop.events
    assert not loop.events and all(not r[7] for r in loop.log)
    errs = [loop.monitor.status(k).error_rad for k in (0, 1)]
    assert all(e is not None for e in errs)     # the monitor did judge


def test_a_lag_beyond_max_lag_reads_as_a_slow_servo():
    """The limit of the model: feedback 0.15 s late (> max_lag_s 0.1 s) looks like a slow servo."""
    loop = Loop(lag_s=0.15)
    for k in range(8):
        loop.run(0.25, demand_profile(k))
    assert loop.events and all(' slow: ' in e for e in loop.events), loop.events


def test_full_travel_step_at_the_rate_limit_is_not_a_fault():
    """The mixer's rate limit (6 rad/s) below the servo's slew: a healthy servo keeps up."""
    loop = Loop(lag_s=0.05, thrust_n=0.05)     # low thrust: the tilts may use their whole travel
    loop.run(0.5, (0.0, 0.0, 0.0))
    loop.run(1.0, (0.0, 0.0, 0.02))             # yaw demand far past the tilt limits
    loop.run(1.0, (0.0, 0.0, -0.02))
    cmds = [r[1] for r in loop.log]
    assert max(cmds) > 1.2 and min(cmds) < -1.2     # +-70 deg and back at 6 rad/s
    assert not loop.events


# ---------------------------------------------------------------------------- detection
def departure_time(loop, k, held_rad, threshold, after_s):
    """When the command first left the servo's held angle by more than the threshold."""
    row = loop.first(lambda r: r[0] > after_s and abs(r[1 + k] - held_rad) > threshold)
    return row[0]


@pytest.mark.parametrize('lag_s', [0.0, 0.05])
def test_a_stuck_servo_is_detected_within_the_bound_and_pinned(lag_s):
    cfg = ServoMonitorConfig()
    loop = Loop(lag_s=lag_s, noise_rad=0.0087, seed=5)
    loop.run(0.5, (0.0, 1e-3, 0.0))             # some pitch, both tilts forward
    loop.fault[0] = 'stuck'
    held = loop.servo[0]
    t_fault = loop.t
    loop.run(1.0, (0.0, -2e-3, 0.0))            # now a demand the left servo cannot follow
    t_dep = departure_time(loop, 0, held, cfg.error_threshold_rad, t_fault)
    det = loop.first(lambda r: r[5][0] != OK)
    assert det is not None and det[5] == (STUCK, OK), loop.events
    # the bound: the lag the model allows, the persistence time, one command period (the log's
    # resolution), and 3 sigma of noise at the command's 6 rad/s ramp
    bound = cfg.max_lag_s + cfg.detect_time_s + CONTROL_EVERY * DT_S + DT_S + 3 * 0.0087 / 6.0
    delay = det[0] - t_dep
    print(f'\nstuck, lag {lag_s * 1e3:.0f} ms: declared {delay * 1e3:.0f} ms after the command left '
          f'the servo by {cfg.error_threshold_rad} rad (bound {bound * 1e3:.0f} ms)')
    assert t_dep > t_fault and 0.0 < delay <= bound
    assert delay >= cfg.detect_time_s           # not before the persistence time
    # one log line naming the side, the measured and the commanded angle
    assert len(loop.events) == 1
    assert loop.events[0].startswith('tilt servo left stuck: measured ')
    assert 'commanded' in loop.events[0]
    pin = loop.monitor.pins(loop.t)['tilt_left']
    assert pin == pytest.approx(held, abs=0.01)


def test_a_slow_servo_is_detected_and_told_from_a_stuck_one():
    cfg = ServoMonitorConfig()
    loop = Loop(lag_s=0.02, noise_rad=0.0087, seed=7)
    loop.run(0.5)
    loop.fault[1] = ('slow', 0.2)               # tilt_slow:right:0.2
    t_fault, held = loop.t, loop.servo[1]
    loop.run(1.0, (0.0, 3e-3, 0.0))
    det = loop.first(lambda r: r[5][1] != OK)
    assert det is not None and det[5] == (OK, SLOW), loop.events
    t_dep = departure_time(loop, 1, held, cfg.error_threshold_rad, t_fault)
    # the slow servo is itself moving: the error passes the threshold a little later
    assert det[0] - t_dep <= cfg.max_lag_s + cfg.detect_time_s + 0.05
    assert loop.events[0].startswith('tilt servo right slow')


def test_a_small_command_change_within_the_threshold_says_nothing():
    """Detection needs the command to leave the stuck servo by more than the threshold."""
    loop = Loop(lag_s=0.0)
    loop.run(0.5)                               # motors up to the hover trim first
    loop.fault[0] = 'stuck'
    n0 = len(loop.log)
    loop.run(2.0, (0.0, 0.3e-3, 0.0))           # ~0.03 rad of tilt: below the 0.05 rad threshold
    assert 0.02 < max(abs(r[1]) for r in loop.log[n0:]) < 0.05
    assert not loop.events


# ---------------------------------------------------------------------------- handling
def test_with_a_stuck_left_servo_the_pin_holds_and_the_right_one_keeps_pitch():
    cfg = ServoMonitorConfig()
    loop = Loop(lag_s=0.02)
    loop.run(0.5)
    loop.fault[0] = 'stuck'
    loop.run(0.5, (0.0, 2e-3, 0.0))
    det = loop.first(lambda r: r[5][0] == STUCK)
    assert det is not None
    n0 = len(loop.log)
    loop.run(3.0, (0.0, 2e-3, 0.0))
    after = loop.log[n0:]
    pins = {round(r[1], 12) for r in after}
    probe_rows = [r for r in after if abs(r[1]) > 1e-9]
    # the left command is the stuck angle (0), except during the probes (one per period)
    assert pins <= {0.0, round(cfg.probe_step_rad, 12), round(-cfg.probe_step_rad, 12)}, pins
    probing_s = len(probe_rows) * CONTROL_EVERY * DT_S
    assert probing_s <= 3.0 / cfg.probe_period_s * (cfg.probe_settle_s + cfg.detect_time_s) + 0.1
    assert probe_rows                          # (so the rows below include probes)
    # the right tilt alone holds the pitch demand (attitude first), yaw yields, reported
    # unallocated -- also during the probes: the mixer allocates around the measured angle
    r_tilt = np.array([r[2] for r in after])
    assert np.all(r_tilt > 0.3)                 # ~2x the 0.22 rad of the two-servo allocation
    un = np.array([r[6] for r in after])
    assert np.max(np.abs(un[:, PITCH])) < 1e-6 and np.max(np.abs(un[:, ROLL])) < 1e-6
    assert np.all(un[:, YAW] < -1e-3)           # the right tilt's forward tilt yaws +: -yaw unallocated
    # and the plant really makes that pitch and no roll (the servos where they are; the
    # right one trails its command by the 20 ms transport lag)
    true = np.array([r[8] for r in after])
    assert np.max(np.abs(true[:, 1] - 2e-3)) < 1e-5 and np.max(np.abs(true[:, 0])) < 1e-5
    assert loop.monitor.states == (STUCK, OK)


def test_recovery_when_the_servo_follows_again_and_not_before():
    cfg = ServoMonitorConfig()
    loop = Loop(lag_s=0.02, noise_rad=0.0087, seed=11)
    loop.run(0.5)
    loop.fault[0] = 'stuck'
    loop.run(0.5, (0.0, 2e-3, 0.0))
    assert loop.monitor.states[0] == STUCK
    loop.run(3.0, (0.0, 2e-3, 0.0))             # three probes, all failed
    assert loop.monitor.states[0] == STUCK and loop.monitor.status(0).recoveries == 0
    assert loop.monitor.status(0).faults == 1 and len(loop.events) == 1
    loop.fault[0] = None                        # the servo is free again
    t_clear = loop.t
    loop.run(cfg.probe_period_s + cfg.probe_settle_s + cfg.detect_time_s + 0.1, (0.0, 2e-3, 0.0))
    rec = loop.first(lambda r: r[0] > t_clear and r[5][0] == OK)
    assert rec is not None, loop.events
    assert rec[0] - t_clear <= cfg.probe_period_s + cfg.probe_settle_s + cfg.detect_time_s + CONTROL_EVERY * DT_S + DT_S
    assert loop.events[-1].startswith('tilt servo left follows again (was stuck)')
    # released: both tilts share the pitch again, nothing unallocated
    a = loop.run(0.5, (0.0, 2e-3, 0.0))
    assert a.pinned == () and a.tilt_rad[0] == pytest.approx(a.tilt_rad[1], abs=0.01)
    assert max(abs(v) for v in a.unallocated) < 1e-6
    assert loop.monitor.states == (OK, OK)


def test_a_slow_servo_probe_fails_and_it_stays_slow():
    loop = Loop(lag_s=0.02)
    loop.run(0.5)
    loop.fault[0] = ('slow', 0.2)
    loop.run(0.5, (0.0, 0.0, 4e-3))
    assert loop.monitor.states[0] == SLOW
    loop.run(3.0, (0.0, 0.0, 4e-3))
    assert loop.monitor.states[0] == SLOW and loop.monitor.status(0).recoveries == 0


def test_monitor_off_never_pins():
    loop = Loop(config=ServoMonitorConfig(enabled=False))
    loop.fault[0] = 'stuck'
    loop.run(1.0, (0.0, 2e-3, 0.0))
    assert not loop.events and all(not r[7] for r in loop.log)


# ---------------------------------------------------------------------------- validation
@pytest.mark.parametrize('kw, field', [
    ({'servo_rate_rad_per_s': 0.0}, 'servo_rate_rad_per_s'),
    ({'max_lag_s': -0.1}, 'max_lag_s'),
    ({'error_threshold_rad': float('nan')}, 'error_threshold_rad'),
    ({'recover_error_rad': 0.06}, 'recover_error_rad'),       # above the detection threshold
    ({'detect_time_s': 11.0}, 'detect_time_s'),
    ({'probe_period_s': 0.0}, 'probe_period_s'),
    ({'probe_step_rad': 0.01}, 'probe_step_rad'),            # below recover_error_rad
    ({'stuck_motion_rad': 2.0}, 'stuck_motion_rad'),
])
def test_bad_config_names_the_field_and_range(kw, field):
    with pytest.raises(ValueError, match=rf'{field}.*(allowed|finite)'):
        ServoMonitorConfig(**kw)


def test_bad_inputs_name_the_field():
    m = TiltServoMonitor()
    with pytest.raises(ValueError, match=r'tilt_rad\[left\] = 2 outside the allowed range'):
        m.measure(0.0, [2.0, 0.0])
    with pytest.raises(ValueError, match=r'tilt_rad\[right\] must be a finite number'):
        m.command(0.0, [0.0, float('nan')])
    with pytest.raises(ValueError, match='exactly 2 elements'):
        m.command(0.0, [0.0])
    with pytest.raises(ValueError, match=r'tilt_rad\[left\]'):
        m.command(0.0, [None, 0.0])             # a command has both sides
    m.measure(1.0, [0.0, None])
    with pytest.raises(TimeWentBack, match='earlier than the previous time'):
        m.measure(0.5, [0.0, 0.0])
    m.command(1.0, [0.0, 0.0])
    with pytest.raises(TimeWentBack, match='earlier than the previous time'):
        m.command(0.9, [0.0, 0.0])
    with pytest.raises(ValueError, match=r'toward_rad\[right\] = 3'):
        m.pins(1.0, (0.0, 3.0))
    with pytest.raises(ValueError, match='side'):
        m.status(2)


# ---------------------------------------------------------------------------- pinned allocation
def test_pinned_tilt_holds_exactly_and_the_other_actuators_keep_the_priorities():
    m = Mixer()
    m.reset([0.7, 0.7, 0.0, 0.0], 0.0)
    t = 0.0
    for k in range(60):
        t += 0.01
        a = m.allocate([0.30, *demand_profile(k // 6)], t, HOVER, pinned={'tilt_left': 0.12})
        assert a.tilt_rad[0] == 0.12 and a.pinned == ('tilt_left',)
        assert 'tilt_left' not in a.saturated and 'tilt_left' not in a.rate_limited
        # the kept axes are met whenever the demand is; the rest is reported, never hidden
        assert np.allclose(np.array(a.achieved) + np.array(a.unallocated), [0.30, *demand_profile(k // 6)])


@pytest.mark.parametrize('sgn', [1.0, -1.0])
def test_pinned_left_tilt_pitch_goes_to_the_right_tilt_with_the_signs(sgn):
    m = Mixer()
    a = m.allocate([0.30, 0.0, sgn * 2e-3, 0.0], None, HOVER, pinned={'tilt_left': 0.0})
    free = Mixer().allocate([0.30, 0.0, sgn * 2e-3, 0.0], None, HOVER)
    assert sgn * a.tilt_rad[1] > 1.5 * sgn * free.tilt_rad[1] > 0.0    # +pitch: beta > 0
    assert a.achieved[PITCH] == pytest.approx(sgn * 2e-3, abs=1e-7)
    assert abs(a.achieved[ROLL]) < 1e-7 and a.achieved[THRUST] == pytest.approx(0.30, abs=1e-5)
    # the right unit tilted forward yaws +: the yaw the demand did not ask for is unallocated
    assert sgn * a.unallocated[YAW] < -1e-3
    assert a.unallocated[YAW] == pytest.approx(-a.achieved[YAW])


def test_pinned_tilt_yaw_yields_when_only_the_other_tilt_could_make_it():
    a = Mixer().allocate([0.30, 0.0, 0.0, 3e-3], None, HOVER, pinned={'tilt_left': 0.0})
    # yaw would need the right tilt, which would pitch: pitch ranks first, yaw yields
    assert abs(a.tilt_rad[1]) < 1e-6 and a.unallocated[YAW] == pytest.approx(3e-3, abs=1e-7)


def test_pin_overrides_the_rate_limit_and_the_next_step_starts_from_it():
    m = Mixer()
    m.reset([0.7, 0.7, -0.5, 0.0], 0.0)
    a = m.allocate([0.30, 0.0, 0.0, 0.0], 0.01, HOVER, pinned={'tilt_left': 0.4})
    assert a.tilt_rad[0] == 0.4                 # 0.9 rad in 10 ms: a rate limit does not apply
    b = m.allocate([0.30, 0.0, 0.0, 0.0], 0.02, HOVER)
    assert b.tilt_rad[0] == pytest.approx(0.4 - m.config.tilt_rate_rad_per_s * 0.01)


def test_glide_with_a_pinned_tilt_keeps_pitch_and_roll_yields():
    m = Mixer()
    trim = m.mode_model(GLIDE, 0.0).trim[2]
    a = m.allocate([0.0, 0.0, 0.0, 0.0], None, GLIDE, pinned={'tilt_right': trim + 0.1})
    assert a.achieved[PITCH] == pytest.approx(0.0, abs=1e-7)
    assert abs(a.unallocated[ROLL]) > 1e-4      # the right wing's extra lift rolls; not hidden


def test_no_pin_is_the_unpinned_allocation():
    for pin in (None, {}):
        a = Mixer().allocate([0.30, 1e-3, 2e-3, -1e-3], None, HOVER, pinned=pin)
        b = Mixer().allocate([0.30, 1e-3, 2e-3, -1e-3], None, HOVER)
        assert a == b and a.pinned == ()


@pytest.mark.parametrize('pin, field', [({'tilt_middle': 0.0}, r"pinned\['tilt_middle'\]: not an actuator"),
                                        ({'tilt_left': 2.0}, r'pinned\[tilt_left\] = 2 outside'),
                                        ({'motor_right': float('inf')}, r'pinned\[motor_right\] must be')])
def test_bad_pins_are_refused_with_the_field(pin, field):
    with pytest.raises(ValueError, match=field):
        Mixer().allocate([0.30, 0.0, 0.0, 0.0], None, HOVER, pinned=pin)

"""Closed-loop free flight in pure Python: the node graph's cores against tiltwing_sim's Plant.

The same pieces as the ROS graph, at the graph's rates, without DDS:

* the plant (``plant_mode: free``) stepped at its own dt;
* ``wings/joint_states`` at 500 Hz -> two ``PhaseEstimator`` (wing_sync), the synchroniser
  trimming the motor demand on every sample (wing_sync is event-driven) -> motor command;
* ``imu/data`` at 250 Hz and ``sim/odom`` at 100 Hz -> the flight controller's filters;
  ``wing_sync/status`` at 50 Hz -> its averaging window;
* the flight controller at its ``control_rate_hz`` -> wrench demand, mixed by the mode
  manager on arrival (event-driven, docs/control.md) with the mode machine as of its last
  100 Hz tick -> tilt command and motor demand; the unallocated wrench goes back to the
  controller with the next demand. ``mix_on_arrival=False`` and ``sync_rate_hz=250`` instead
  model the graph before it became event-driven (mixing on the mode manager's 100 Hz tick,
  one tick of latency; wing_sync on its 250 Hz timer). ``command_latency_s`` > 0 delays each
  demand's arrival at the mode manager (DDS transport and executor, not modelled otherwise).

Deterministic: the plant's sensor noise is seeded and nothing else is random.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional

import numpy as np

from tiltwing_control.attitude import (DIRECTIONAL, IDLE, AttitudeAverage, CycleAverage, FlightControlConfig, FlightController,
                                       attitude_error, quat_from_euler, quat_to_euler, quat_to_matrix, tilt_of, yaw_of)
from tiltwing_control.mixers import HOVER, Mixer, MixerConfig, PolynomialUnitModel
from tiltwing_control.modes import ModeConfig, ModeInputs, ModeMachine
from tiltwing_control.pll import EstimatorConfig, PhaseEstimator, SyncConfig, WingSynchroniser

from tiltwing_sim.params import SimParams
from tiltwing_sim.plant import Plant

#: Rates of the graph (config/sim.yaml, config/control.yaml).
JOINT_RATE_HZ = 500.0
SYNC_RATE_HZ = 250.0
IMU_RATE_HZ = 250.0
ODOM_RATE_HZ = 100.0
STATUS_RATE_HZ = 50.0
CONTROL_RATE_HZ = 100.0
TRUTH_RATE_HZ = 1000.0     # ground truth sampling of the plant for the evaluation

#: Sensor noise of the simulated robot in these runs: a MEMS gyro, and the wing-angle sensor at
#: twice the angle error the HAL measures on its emulated TLE493D after the ellipse calibration
#: (0.10-0.11 deg RMS, noise included: docs/hal.md), the figure the glide-servo tests use too.
JOINT_NOISE_RAD = math.radians(0.2)
NOISE = {'imu_gyro_noise_rad_s': 0.02, 'joint_noise_rad': JOINT_NOISE_RAD}
#: The stress case: 2.5x that angle noise (the harness default until this figure was derived). The wing
#: synchronisation turns phase-estimate noise into differential flapping, which the roll loop
#: answers with antisymmetric tilt, and that yaws the body: the heading error grows with it.
STRESS_JOINT_NOISE_RAD = math.radians(0.5)


@dataclass
class FlightLog:
    t: List[float] = field(default_factory=list)
    mode: List[int] = field(default_factory=list)
    target: List[int] = field(default_factory=list)
    locked: List[bool] = field(default_factory=list)
    q_true: List[tuple] = field(default_factory=list)        # instantaneous plant attitude
    q_true_avg: List[tuple] = field(default_factory=list)    # true attitude, one-period mean
    q_avg: List[tuple] = field(default_factory=list)         # controller's cycle average
    q_sp: List[tuple] = field(default_factory=list)
    pos: List[tuple] = field(default_factory=list)           # instantaneous plant position
    pos_true_avg: List[tuple] = field(default_factory=list)  # true position, one-period mean
    pos_avg: List[tuple] = field(default_factory=list)
    pos_sp: List[tuple] = field(default_factory=list)
    yaw_sp: List[float] = field(default_factory=list)
    wrench: List[tuple] = field(default_factory=list)
    motor: List[tuple] = field(default_factory=list)
    tilt: List[tuple] = field(default_factory=list)
    unallocated: List[tuple] = field(default_factory=list)
    freq: List[float] = field(default_factory=list)
    state: List[str] = field(default_factory=list)
    pitch_swing: List[float] = field(default_factory=list)   # peak-to-peak true pitch over the last cycle, rad

    def arrays(self) -> Dict[str, np.ndarray]:
        return {k: np.asarray(v) for k, v in self.__dict__.items()}


_FITTED = {}


def fitted_unit_model(dt_s: float = 5e-4, overrides: Optional[dict] = None) -> PolynomialUnitModel:
    """The mixer's unit model fitted to the simulated rig's throttle sweep (docs/control.md:
    "fit it to the rig data before flight"), as test/control/test_mixers_rig.py does: thrust
    quadratic in throttle, lift centre and spanwise force from the same cycle means."""
    key = (dt_s, tuple(sorted((overrides or {}).items())))
    if key not in _FITTED:
        from control.sim_harness import rig_mean_wrench
        u = np.array([0.4, 0.55, 0.7, 0.85, 1.0])
        w = [rig_mean_wrench([v, v], [0.0, 0.0], overrides={'dt_s': dt_s, **(overrides or {})}) for v in u]
        fz = np.array([x[0, 2] for x in w])
        ty = np.array([x[0, 4] for x in w])
        fx = np.array([x[0, 0] for x in w])
        unit = PolynomialUnitModel.fit(u, fz, ty, degree=2)
        _FITTED[key] = PolynomialUnitModel(unit.thrust_coeffs_n, unit.lift_centre_m,
                                            spanwise_force_per_thrust=float(fx @ fz / (fz @ fz)))
    return _FITTED[key]


class HoverSim:
    """Plant + wing_sync + mode manager + flight controller, stepped at the plant dt."""

    def __init__(self, controller_config: Optional[FlightControlConfig] = None,
                 mixer_config: Optional[MixerConfig] = None, mode_config: Optional[ModeConfig] = None,
                 sync_config: Optional[SyncConfig] = None,
                 plant_overrides: Optional[dict] = None, initial_rpy_rad=(0.0, 0.0, 0.0),
                 initial_position_m=(0.0, 0.0, 1.0), seed: int = 1, dt_s: float = 5e-4,
                 crank_rad=(math.pi / 2, math.pi / 2), log_every: int = 1, noise: bool = True,
                 sync_on: bool = True, control_rate_hz: float = CONTROL_RATE_HZ, mix_on_arrival: bool = True,
                 sync_rate_hz: float = JOINT_RATE_HZ, command_latency_s: float = 0.0):
        flat = {'plant_mode': 'free', 'dt_s': dt_s, 'seed': seed, **(NOISE if noise else {}), **(plant_overrides or {})}
        self.plant = Plant(SimParams.from_flat(flat))
        self.plant.reset(position_m=tuple(initial_position_m),
                         orientation_xyzw=tuple(quat_from_euler(*initial_rpy_rad)), crank_rad=crank_rad)
        self.dt = self.plant.dt_s
        self.ctrl = FlightController(controller_config or FlightControlConfig())
        self.est = [PhaseEstimator(EstimatorConfig()), PhaseEstimator(EstimatorConfig())]
        self.sync = WingSynchroniser(sync_config or SyncConfig())
        self.sync_on = sync_on
        drive = {k: v for k, v in (plant_overrides or {}).items() if k.startswith('motor') or k == 'ideal_frequency_hz'}
        self.mixer = Mixer(mixer_config or MixerConfig(unit=fitted_unit_model(self.dt, drive)))
        self.mixer.reset([0.0, 0.0, 0.0, 0.0], 0.0)
        self.modes = ModeMachine(mode_config or ModeConfig(), 0.0)
        self.state = self.modes.update(0.0, ModeInputs(feedback_ok=False))
        self.motor_cmd = [0.0, 0.0]
        self.tilt_cmd = [0.0, 0.0]
        self.demand = [0.0, 0.0]
        self.sync_enabled = False
        self.wrench = [0.0, 0.0, 0.0, 0.0]        # latest published by the controller
        self.out = None
        self.feedback = False
        self.mixer_failures = 0
        self._alloc = None
        self.log = FlightLog()
        self.log_every = max(1, int(log_every))
        self._k = 0
        self._ticks = 0
        self.mix_on_arrival = mix_on_arrival
        # transport delay of control/wrench_command to the mode manager (with mix_on_arrival)
        if not 0.0 <= command_latency_s <= 0.1:
            raise ValueError(f'command_latency_s = {command_latency_s} outside the allowed range [0, 0.1]')
        self.command_latency_s = float(command_latency_s)
        self._in_flight: deque = deque()      # (arrival time, wrench)
        self._every = {name: max(1, round(1.0 / (rate * self.dt))) for name, rate in
                       (('joint', JOINT_RATE_HZ), ('sync', sync_rate_hz),
                        ('imu', IMU_RATE_HZ), ('odom', ODOM_RATE_HZ), ('status', STATUS_RATE_HZ),
                        ('modes', CONTROL_RATE_HZ), ('control', control_rate_hz), ('truth', TRUTH_RATE_HZ))}
        # ground truth for the evaluation: one-period means of the true attitude and position
        # (period from the true crank angles), independent of the controller's own filters
        self.truth_att = AttitudeAverage(0.1, 0.5)
        self.truth_pos = CycleAverage(3, 0.1, 0.5)
        self._crank_hist = deque()
        self._pitch_buf = deque()
        self._pending_requests: List[tuple] = []

    # ------------------------------------------------------------------ commands
    @property
    def t(self) -> float:
        return self.plant.time_s

    def request_mode(self, mode: int):
        """Like a set_mode service call: answered at the next mode-manager tick."""
        self._pending_requests.append(mode)

    def run(self, duration_s: float, on_tick: Optional[Callable[['HoverSim'], None]] = None,
            stop_when: Optional[Callable[['HoverSim'], bool]] = None) -> bool:
        """Advance ``duration_s``; ``on_tick`` after every control tick; returns False if
        ``stop_when`` (checked at the control ticks) ended the run early."""
        n = int(round(duration_s / self.dt))
        for _ in range(n):
            self._step()
            if self._k % self._every['control'] == 0:
                if on_tick is not None:
                    on_tick(self)
                if stop_when is not None and stop_when(self):
                    return False
        return True

    def true_tilt_deg(self) -> float:
        """Tilt of the true cycle-averaged attitude from the vertical, deg."""
        return math.degrees(tilt_of(self.truth_att.value()))

    # ------------------------------------------------------------------ the graph
    def _step(self):
        p = self.plant
        p.step(self.motor_cmd, self.tilt_cmd)
        self._k += 1
        k, t, ev = self._k, p.time_s, self._every
        o = None

        def out():
            nonlocal o
            if o is None:
                o = p.output(detail=False)
            return o
        if k % ev['truth'] == 0:
            # the true flapping period: time of the last full crank revolution (mean of both)
            crank = float(np.mean(p.crank_rad))
            self._crank_hist.append((t, crank))
            while len(self._crank_hist) > 2 and self._crank_hist[1][1] <= crank - 2 * math.pi:
                self._crank_hist.popleft()
            t_old, c_old = self._crank_hist[0]
            win = (t - t_old) if c_old <= crank - 2 * math.pi else 0.1
            win = min(max(win, 0.02), 0.5)
            self.truth_att.window_s = win
            self.truth_pos.window_s = win
            self.truth_att.add(t, out().orientation_xyzw)
            self.truth_pos.add(t, out().position_m)
            self._pitch_buf.append((t, quat_to_euler(out().orientation_xyzw)[1]))
            while self._pitch_buf and self._pitch_buf[0][0] < t - win:
                self._pitch_buf.popleft()
        if k % ev['joint'] == 0:
            for i in (0, 1):
                self.est[i].update(t, float(out().flap_measured_rad[i]))
            self.feedback = True
        if k % ev['sync'] == 0 and self._ticks > 0:
            el, er = self.est[0].estimate(t), self.est[1].estimate(t)
            st = self.sync.update(t, el, er, self.demand, enabled=self.sync_enabled and self.sync_on)
            self.motor_cmd = list(st.motor)
        if k % ev['imu'] == 0:
            self.ctrl.add_imu(t, out().orientation_xyzw, out().imu_angular_velocity_rad_s)
        if k % ev['odom'] == 0:
            self.ctrl.add_odometry(t, out().position_m, out().velocity_world_mps)
        if k % ev['status'] == 0:
            el, er = self.est[0].estimate(t), self.est[1].estimate(t)
            self.ctrl.set_flapping_frequency(t, 0.5 * (el.frequency_hz + er.frequency_hz), el.valid and er.valid)
        while self._in_flight and self._in_flight[0][0] <= t + 1e-12:
            self.wrench = self._in_flight.popleft()[1]
            self._mix(t)
        if k % ev['modes'] == 0:
            self._mode_tick(t)
        if k % ev['control'] == 0:
            self._control(t, out())

    def _mode_tick(self, t):
        # mode manager timer: requests, mode machine (and, without mix_on_arrival, the mixer)
        inputs = ModeInputs(feedback_ok=self.feedback, pll_locked=self.sync.locked and self.sync_enabled,
                            wings_stopped=False)
        for m in self._pending_requests:
            self.modes.request(m, t, inputs)
        self._pending_requests.clear()
        self.state = self.modes.update(t, inputs)
        self.ctrl.set_flight_mode(t, self.state.mode, self.state.target_mode)   # transient-local topic
        if not self.mix_on_arrival:
            self._mix(t)

    def _mix(self, t):
        st = self.state
        try:
            alloc = self.mixer.allocate(self.wrench, t, st.mix_from, st.mix_to, st.sigma)
        except ValueError:             # as mode_manager: refuse, reset the mixer, keep the commands
            self.mixer.reset()
            self.mixer_failures += 1
            return None
        self.tilt_cmd = list(alloc.tilt_rad)
        self.demand = list(alloc.motor) if st.motor_owner == 'mixer' else [0.0, 0.0]
        self.sync_enabled = st.sync_enabled
        self.ctrl.set_unallocated(t, alloc.unallocated)
        self._alloc = alloc
        return alloc

    def _control(self, t, o):
        self._ticks += 1
        st = self.state
        out = self.ctrl.update(t)
        self.out = out
        if self.mix_on_arrival and self.command_latency_s > 0.0:
            self._in_flight.append((t + self.command_latency_s, list(out.wrench)))
        else:
            self.wrench = list(out.wrench)
            if self.mix_on_arrival:
                self._mix(t)
        alloc = self._alloc
        if alloc is None:
            return
        if self._ticks % self.log_every == 0:
            L = self.log
            L.t.append(t)
            L.mode.append(st.mode)
            L.target.append(st.target_mode)
            L.locked.append(bool(self.sync.locked))
            L.q_true.append(tuple(float(x) for x in o.orientation_xyzw))
            L.q_true_avg.append(tuple(self.truth_att.value()))
            L.pos_true_avg.append(tuple(self.truth_pos.value()))
            L.q_avg.append(out.attitude if out.attitude is not None else (0.0, 0.0, 0.0, 1.0))
            L.q_sp.append(out.attitude_setpoint)
            L.pos.append(tuple(float(x) for x in o.position_m))
            L.pos_avg.append(out.position_m if out.position_m is not None else (math.nan,) * 3)
            L.pos_sp.append(out.position_setpoint_m)
            L.yaw_sp.append(out.yaw_setpoint_rad)
            L.wrench.append(out.wrench)
            L.motor.append(tuple(self.motor_cmd))
            L.tilt.append(tuple(self.tilt_cmd))
            L.unallocated.append(tuple(alloc.unallocated))
            L.freq.append(0.5 * (self.est[0].estimate(t).frequency_hz + self.est[1].estimate(t).frequency_hz))
            L.state.append(out.state)
            pb = [x[1] for x in self._pitch_buf]
            L.pitch_swing.append(float(np.ptp(pb)) if pb else 0.0)


@dataclass
class HoverReport:
    takeoff_s: float                 # HOVER reported (spin-up done and PLL locked)
    window_s: tuple                  # evaluated interval (ends early if the flight diverged)
    completed: bool                  # False: the cycle-averaged tilt passed 60 deg (run stopped)
    max_tilt_error_deg: float        # cycle-averaged attitude vs setpoint, tilt part
    max_attitude_error_deg: float    # cycle-averaged, full rotation incl. yaw
    max_yaw_error_deg: float
    max_altitude_error_m: float      # cycle-averaged altitude vs the setpoint
    max_horizontal_error_m: float
    intra_cycle_pitch_pp_deg: float  # median peak-to-peak pitch swing within a cycle
    mean_motor: float                # hover trim throttle (mean command)
    locked_fraction: float           # of the evaluated interval with the PLL locked


def evaluate_hover(sim: HoverSim, t0: float, t1: float, completed: bool = True, yaw_sp_fn=None) -> HoverReport:
    a = sim.log.arrays()
    t = a['t']
    hover = np.flatnonzero((a['mode'] == HOVER) & (a['target'] == HOVER))
    takeoff = float(t[hover[0]]) if hover.size else math.inf
    sel = (t >= t0) & (t <= t1)
    if not np.any(sel):
        nan = math.nan
        return HoverReport(takeoff, (t0, t1), completed, nan, nan, nan, nan, nan, nan, nan, nan)
    qavg, pavg = a['q_true_avg'], a['pos_true_avg']
    tilt_err, att_err, yaw_err = [], [], []
    for i in np.flatnonzero(sel):
        qsp = a['q_sp'][i]
        att_err.append(np.degrees(np.linalg.norm(attitude_error(qavg[i], qsp))))
        r, rs = quat_to_matrix(qavg[i]), quat_to_matrix(qsp)
        tilt_err.append(np.degrees(math.acos(max(-1.0, min(1.0, float(r[:, 2] @ rs[:, 2]))))))
        ysp = a['yaw_sp'][i] if yaw_sp_fn is None else yaw_sp_fn(t[i])
        yaw_err.append(abs(np.degrees(math.remainder(yaw_of(qavg[i]) - ysp, 2 * math.pi))))
    alt = np.abs(pavg[sel, 2] - a['pos_sp'][sel, 2])
    hor = np.linalg.norm(pavg[sel, :2] - a['pos_sp'][sel, :2], axis=1)
    return HoverReport(takeoff, (float(t[sel][0]), float(t[sel][-1])), completed, float(max(tilt_err)),
                       float(max(att_err)), float(max(yaw_err)), float(alt.max()), float(hor.max()),
                       float(np.degrees(np.median(a['pitch_swing'][sel]))), float(a['motor'][sel].mean()),
                       float(a['locked'][sel].mean()))


# ----------------------------------------------------------------------------- the scenario
#: The standard take-off (docs/flight_control.md): the plant's launch cradle 1 m up
#: (``body.launch_cradle``: the body is held level and at rest while the wings spin up from the
#: front stroke reversal, and let go at a stroke reversal once a whole cycle's mean lift
#: exceeds the weight), the mode manager's spin-up 0.5 s, the synchroniser with the
#: split-cycle roll actuation at its free-flight phase (HOVER_SYNC; config/control.yaml
#: needs the same sync.* values), everything else from config/control_attitude.yaml.
INITIAL_RPY_RAD = (0.0, 0.0, 0.0)
SPIN_UP_S = 0.5
CRADLE = {'body.ground_enabled': True, 'body.launch_cradle': True}
#: wing_sync as the identified hover design needs it (bench/identify_free_flight.py): the mixer's
#: roll channel becomes a phase-locked 2f modulation at 90 deg (free-flight phase; the rig's is 210)
HOVER_SYNC = SyncConfig(roll_actuation='split_cycle', split_cycle_gain=10.0,
                        split_cycle_phase_rad=math.radians(90.0))
DIVERGED_DEG = 60.0
SETTLE_S = 2.0


def attitude_yaml() -> dict:
    import yaml
    from pathlib import Path
    path = Path(__file__).resolve().parents[2] / 'config' / 'control_attitude.yaml'
    return yaml.safe_load(path.read_text())['/**/attitude_controller']['ros__parameters']


def controller_config_from_yaml() -> FlightControlConfig:
    from tiltwing_control.attitude import flight_control_config
    return flight_control_config({k: v for k, v in attitude_yaml().items() if '.' in k})


def standard_take_off(seed: int = 1, **kw) -> HoverSim:
    kw.setdefault('controller_config', controller_config_from_yaml())
    kw.setdefault('mode_config', ModeConfig(spin_up_s=SPIN_UP_S))
    kw.setdefault('initial_rpy_rad', INITIAL_RPY_RAD)
    kw.setdefault('sync_config', HOVER_SYNC)
    kw.setdefault('control_rate_hz', float(attitude_yaml()['control_rate_hz']))
    kw['plant_overrides'] = {**CRADLE, **(kw.get('plant_overrides') or {})}
    sim = HoverSim(seed=seed, **kw)
    sim.request_mode(HOVER)
    return sim


def diverged(sim: HoverSim) -> bool:
    return sim.t > 0.1 and sim.true_tilt_deg() > DIVERGED_DEG


def take_off_s(sim: HoverSim) -> float:
    """When the robot is airborne and controlled: HOVER reported and the cradle let go."""
    a = sim.log.arrays()
    hover = np.flatnonzero((a['mode'] == HOVER) & (a['target'] == HOVER))
    t_hover = float(a['t'][hover[0]]) if hover.size else math.inf
    rel = sim.plant.cradle_release_s
    return max(t_hover, rel if rel is not None else 0.0)


def fly_hover(hover_s: float, seed: int = 1, on_tick=None, **kw):
    """Take off and hover ``hover_s`` after take-off (HOVER reported and released from the
    cradle) + SETTLE_S, stopping early if the cycle-averaged tilt passes DIVERGED_DEG.
    Returns (sim, report)."""
    sim = standard_take_off(seed, **kw)

    def airborne(s):
        return s.state.mode == HOVER and not s.plant.held_in_cradle
    sim.run(SPIN_UP_S + 5.0, on_tick, stop_when=lambda s: diverged(s) or airborne(s))
    if not airborne(sim) or diverged(sim):
        return sim, evaluate_hover(sim, sim.t, sim.t, completed=False)
    t0 = sim.t + SETTLE_S
    ok = sim.run(SETTLE_S + hover_s, on_tick, stop_when=diverged)
    return sim, evaluate_hover(sim, t0, sim.t, completed=ok)


# ----------------------------------------------------------------------------- manoeuvres
@dataclass
class ManoeuvreReport:
    completed: bool                  # False: the cycle-averaged tilt passed 60 deg (run stopped)
    t_command_s: float               # when the manoeuvre was commanded
    max_tilt_deg: float              # cycle-averaged tilt from the vertical, from the command on
    max_altitude_error_m: float      # cycle-averaged altitude vs the setpoint, from the command on
    heading_change_deg: float        # cycle-averaged heading at the end minus at the command
    final_heading_error_deg: float   # vs the heading setpoint, at the end
    forward_m: float                 # displacement along the heading at the command
    lateral_m: float                 # displacement across it
    final_speed_mps: float           # horizontal, one-period mean over the last 0.5 s
    final_max_tilt_error_deg: float  # over the last 2 s, vs the setpoint


def _manoeuvre(seed: int, command, duration_s: float, **kw):
    """Take off, settle SETTLE_S + 1 s, then run ``command(sim, t_command)`` after every
    control tick for ``duration_s`` (stopped if the tilt passes DIVERGED_DEG)."""
    sim = standard_take_off(seed, **kw)

    def airborne(s):
        return s.state.mode == HOVER and not s.plant.held_in_cradle
    sim.run(SPIN_UP_S + 5.0, stop_when=lambda s: diverged(s) or airborne(s))
    ok = airborne(sim) and not diverged(sim) and sim.run(SETTLE_S + 1.0, stop_when=diverged)
    t_cmd = sim.t
    if ok:
        ok = sim.run(duration_s, lambda s: command(s, t_cmd), stop_when=diverged)
    return sim, t_cmd, evaluate_manoeuvre(sim, t_cmd, ok)


def evaluate_manoeuvre(sim: HoverSim, t_cmd: float, completed: bool = True) -> ManoeuvreReport:
    a = sim.log.arrays()
    t = a['t']
    sel = t >= t_cmd
    if not np.any(sel):
        nan = math.nan
        return ManoeuvreReport(completed, t_cmd, nan, nan, nan, nan, nan, nan, nan, nan)
    q, p = a['q_true_avg'], a['pos_true_avg']
    i0, i1 = int(np.flatnonzero(sel)[0]), len(t) - 1
    tilt = [math.degrees(tilt_of(x)) for x in q[sel]]
    yaw0 = yaw_of(q[i0])
    dyaw = math.degrees(math.remainder(yaw_of(q[i1]) - yaw0, 2 * math.pi))
    yaw_err = math.degrees(math.remainder(yaw_of(q[i1]) - a['yaw_sp'][i1], 2 * math.pi))
    d = p[i1, :2] - p[i0, :2]
    fwd = float(d @ np.array([math.cos(yaw0), math.sin(yaw0)]))
    lat = float(d @ np.array([-math.sin(yaw0), math.cos(yaw0)]))
    last = t >= t[i1] - 0.5
    speed = float(np.linalg.norm(p[last][-1, :2] - p[last][0, :2]) / max(t[i1] - t[last][0], 1e-6))
    end = t >= t[i1] - 2.0
    tilt_err = []
    for qa, qs in zip(q[end], a['q_sp'][end]):
        r, rs = quat_to_matrix(qa), quat_to_matrix(qs)
        tilt_err.append(math.degrees(math.acos(max(-1.0, min(1.0, float(r[:, 2] @ rs[:, 2]))))))
    return ManoeuvreReport(completed, t_cmd, float(max(tilt)), float(np.abs(p[sel, 2] - a['pos_sp'][sel, 2]).max()),
                           dyaw, yaw_err, fwd, lat, speed, float(max(tilt_err)))


def fly_yaw_turn(turn_rad: float, seed: int = 1, duration_s: float = 12.0, **kw):
    """Hover, then command a heading turn_rad from the current heading setpoint with a level
    attitude setpoint (control/attitude_setpoint with zero tilt: heading only, position hold
    continues). Returns (sim, report)."""
    sent = []

    def command(s, t_cmd):
        if not sent:           # once, like `ros2 topic pub --once`
            sent.append(s.t)
            s.ctrl.set_attitude_setpoint(s.t, quat_from_euler(0.0, 0.0, s.out.yaw_setpoint_rad + turn_rad))
    sim, _, rep = _manoeuvre(seed, command, duration_s, **kw)
    return sim, rep


def fly_dash(speed_mps: float, dash_s: float, seed: int = 1, duration_s: float = 8.0, **kw):
    """Hover, then fly forward (heading frame, control/velocity_setpoint with frame_id
    base_link) at speed_mps, repeated at 10 Hz for dash_s; the setpoint then expires and the
    position reached is held. Returns (sim, report)."""
    def command(s, t_cmd):
        k = int(round((s.t - t_cmd) * CONTROL_RATE_HZ))
        if s.t - t_cmd < dash_s and k % 10 == 0:
            s.ctrl.set_velocity_setpoint(s.t, (speed_mps, 0.0, 0.0), 0.0, frame='heading')
    sim, _, rep = _manoeuvre(seed, command, duration_s, **kw)
    return sim, rep


@dataclass
class LandingReport:
    completed: bool                  # False: the cycle-averaged tilt passed 60 deg (run stopped)
    touchdown_s: float               # when the height threshold was crossed and IDLE requested (nan: never)
    max_tilt_deg: float              # cycle-averaged tilt from the vertical, descent to the end
    final_height_m: float            # the body's (true) height at the end
    final_mode: int
    final_motor: tuple
    max_speed_after_s: float         # largest true speed of the body over the last second, m/s


def fly_landing(sink_mps: float = 0.15, touchdown_height_m: float = 0.08, seed: int = 1,
                duration_s: float = 10.0, **kw):
    """Hover, then land as a person would from the CLI: a downward velocity setpoint
    (control/velocity_setpoint, repeated at 10 Hz) until the odometry's cycle-mean height is
    below ``touchdown_height_m`` (the landing gear rests the centre of mass at
    ``body.gear_height_m`` = 45 mm), then IDLE through the mode manager, which ramps the
    motors down. Returns (sim, report)."""
    state = {'touchdown': math.nan}

    def command(s, t_cmd):
        if not math.isnan(state['touchdown']):
            return
        if s.out.position_m is not None and s.out.position_m[2] < touchdown_height_m:
            state['touchdown'] = s.t
            s.request_mode(IDLE)
            return
        k = int(round((s.t - t_cmd) * CONTROL_RATE_HZ))
        if k % 10 == 0:
            s.ctrl.set_velocity_setpoint(s.t, (0.0, 0.0, -sink_mps), 0.0)
    sim, _, rep = _manoeuvre(seed, command, duration_s, **kw)
    a = sim.log.arrays()
    last = a['t'] >= a['t'][-1] - 1.0
    p = a['pos'][last]
    speed = float(np.max(np.linalg.norm(np.diff(p, axis=0), axis=1) / np.diff(a['t'][last])))
    return sim, LandingReport(rep.completed, state['touchdown'], rep.max_tilt_deg, float(a['pos'][-1, 2]),
                              int(sim.state.mode), tuple(sim.motor_cmd), speed)


@dataclass
class DirectionalReport:
    completed: bool                  # False: the cycle-averaged tilt passed 60 deg (run stopped)
    directional_s: float             # DIRECTIONAL reported (blend done; nan: never)
    back_in_hover_s: float           # HOVER reported again (nan: never)
    max_tilt_deg: float              # cycle-averaged, from the DIRECTIONAL request to the end
    max_altitude_error_m: float      # cycle-averaged altitude vs the setpoint, same interval
    forward_m: float                 # along the heading at the request


def fly_directional_dash(speed_mps: float = 0.5, dash_s: float = 2.0, seed: int = 1, duration_s: float = 9.0):
    """Hover, then HOVER -> DIRECTIONAL with the paper's approach A (body tilted into the
    flight direction, the hover allocation: `mixer.directional_approach` and the controller's
    `modes.directional_approach` both 'A'), a forward dash at speed_mps for dash_s once
    DIRECTIONAL is reported, and HOVER again 2 s after the dash. Returns (sim, report)."""
    cfg = controller_config_from_yaml().replace(**{'modes.directional_approach': 'A'})
    mix = MixerConfig(unit=fitted_unit_model(5e-4), directional_approach='A')
    st = {'directional': math.nan, 'back_req': math.nan, 'back': math.nan, 'requested': False}

    def command(s, t_cmd):
        if not st['requested']:
            s.request_mode(DIRECTIONAL)
            st['requested'] = True
        mode = (s.state.mode, s.state.target_mode)
        if math.isnan(st['directional']) and mode == (DIRECTIONAL, DIRECTIONAL):
            st['directional'] = s.t
        if math.isnan(st['directional']):
            return
        k = int(round((s.t - st['directional']) * CONTROL_RATE_HZ))
        if s.t - st['directional'] < dash_s and k % 10 == 0:
            s.ctrl.set_velocity_setpoint(s.t, (speed_mps, 0.0, 0.0), 0.0, frame='heading')
        if math.isnan(st['back_req']) and s.t > st['directional'] + dash_s + 2.0:
            s.request_mode(HOVER)
            st['back_req'] = s.t
        if not math.isnan(st['back_req']) and math.isnan(st['back']) and mode == (HOVER, HOVER):
            st['back'] = s.t
    sim, t_cmd, rep = _manoeuvre(seed, command, duration_s, controller_config=cfg, mixer_config=mix)
    a = sim.log.arrays()
    sel = a['t'] >= t_cmd
    alt = np.abs(a['pos_true_avg'][sel, 2] - a['pos_sp'][sel, 2])
    return sim, DirectionalReport(rep.completed, st['directional'], st['back'], rep.max_tilt_deg,
                                  float(np.max(alt)), rep.forward_m)

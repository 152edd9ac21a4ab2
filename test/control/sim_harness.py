"""Closed-loop harness: the control cores against tiltwing_sim's Plant (no ROS).

Samples the plant's measured flapping angles like the joint-state publisher would (fixed
rate, optional dropped samples, the plant's own sensor noise), runs the per-wing phase
estimators and the synchroniser (or the dihedral servos) at every sample, and holds the
commands between samples. Deterministic for a given seed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, List, Optional, Sequence

import numpy as np

from tiltwing_control.pll import EstimatorConfig, PhaseEstimator, SyncConfig, WingSynchroniser
from tiltwing_control.validation import wrap_pi

from tiltwing_sim.params import SimParams
from tiltwing_sim.plant import Plant


def make_plant(overrides=None, crank_rad=(0.0, 0.0)):
    params = SimParams.from_flat(dict(overrides or {}))
    plant = Plant(params)
    plant.reset(crank_rad=crank_rad)
    return plant


MISMATCHED = {'motor.kv_scale': [1.0, 0.96], 'motor.friction_scale': [1.0, 1.06],
              'motor.resistance_scale': [1.0, 1.03]}


@dataclass
class SyncLog:
    t: List[float] = field(default_factory=list)
    true_error: List[float] = field(default_factory=list)   # wrap(crank_l - crank_r), rad
    est_error: List[float] = field(default_factory=list)
    locked: List[bool] = field(default_factory=list)
    state: List[str] = field(default_factory=list)
    motor: List[tuple] = field(default_factory=list)
    demand: List[tuple] = field(default_factory=list)
    freq: List[float] = field(default_factory=list)
    est_phase_err_l: List[float] = field(default_factory=list)

    def arrays(self):
        return {k: np.asarray(v) for k, v in self.__dict__.items()}


def run_sync(plant, duration_s: float, demand: Callable[[float], Sequence[float]],
             sync: Optional[WingSynchroniser] = None, est_cfg: Optional[EstimatorConfig] = None,
             sample_rate_hz: float = 500.0, drop_prob: float = 0.0, seed: int = 1,
             enable_at_s: float = 0.0, estimators=None, log: Optional[SyncLog] = None) -> SyncLog:
    """Run the plant with the synchroniser trimming ``demand(t)`` (enabled from ``enable_at_s``)."""
    rng = np.random.default_rng(seed)
    sync = sync or WingSynchroniser(SyncConfig())
    est = estimators or (PhaseEstimator(est_cfg), PhaseEstimator(est_cfg))
    log = log or SyncLog()
    every = max(1, round(1.0 / (sample_rate_hz * plant.dt_s)))
    n = int(round(duration_s / plant.dt_s))
    cmd = list(demand(plant.time_s))
    for i in range(n):
        plant.step(cmd, (0.0, 0.0))
        if (i + 1) % every:
            continue
        t = plant.time_s
        out = plant.output()
        for k in (0, 1):
            if drop_prob > 0.0 and rng.random() < drop_prob:
                continue
            est[k].update(t, float(out.flap_measured_rad[k]))
        el, er = est[0].estimate(t), est[1].estimate(t)
        dem = list(demand(t))
        st = sync.update(t, el, er, dem, enabled=t >= enable_at_s)
        cmd = list(st.motor)
        log.t.append(t)
        log.true_error.append(wrap_pi(out.crank_rad[0] - out.crank_rad[1]))
        log.est_error.append(st.phase_error_rad)
        log.locked.append(st.locked)
        log.state.append(st.state)
        log.motor.append(st.motor)
        log.demand.append(tuple(dem))
        log.freq.append(0.5 * (st.left_frequency_hz + st.right_frequency_hz))
        log.est_phase_err_l.append(wrap_pi(el.phase_rad - (out.crank_rad[0] - math.pi / 2)) if el.valid else math.nan)
    return log


@dataclass
class ServoLog:
    t: List[float] = field(default_factory=list)
    phi: List[tuple] = field(default_factory=list)
    setpoint: List[tuple] = field(default_factory=list)
    command: List[tuple] = field(default_factory=list)
    state: List[tuple] = field(default_factory=list)

    def arrays(self):
        return {k: np.asarray(v) for k, v in self.__dict__.items()}


def run_servo(plant, servos, setpoints: Callable[[float], Sequence[float]], duration_s: float,
              tilt_rad=(0.0, 0.0), sample_rate_hz: float = 500.0, log: Optional[ServoLog] = None) -> ServoLog:
    """Both wings under their dihedral servos (phi setpoints from ``setpoints(t)``)."""
    log = log or ServoLog()
    every = max(1, round(1.0 / (sample_rate_hz * plant.dt_s)))
    n = int(round(duration_s / plant.dt_s))
    cmd = [0.0, 0.0]
    for i in range(n):
        plant.step(cmd, tilt_rad)
        if (i + 1) % every:
            continue
        t = plant.time_s
        out = plant.output()
        sp = list(setpoints(t))
        res = [servos[k].update(t, float(out.flap_measured_rad[k]), sp[k]) for k in (0, 1)]
        cmd = [r.command for r in res]
        log.t.append(t)
        log.phi.append(tuple(float(v) for v in out.flap_rad))
        log.setpoint.append(tuple(sp))
        log.command.append(tuple(cmd))
        log.state.append(tuple(r.state for r in res))
    return log


def rig_mean_wrench(motor, tilt_rad, settle_s: float = 0.4, cycles: int = 4, overrides=None):
    """Cycle-averaged aerodynamic wrench (2, 6) of each unit in its frame S on the simulated rig.

    Each unit is averaged over exactly ``cycles`` of its own crank revolutions after settling.
    """
    plant = make_plant(overrides or {})
    plant.reset(tilt_rad=tuple(tilt_rad))
    for _ in range(int(round(settle_s / plant.dt_s))):
        plant.step(motor, tilt_rad)
    crank = lambda: list(plant.crank_rad)  # noqa: E731
    start = crank()
    acc = np.zeros((2, 6))
    n = np.zeros(2)
    done = [False, False]
    for _ in range(200000):
        plant.step(motor, tilt_rad)
        w = plant.unit_wrench()
        for k in (0, 1):
            if not done[k]:
                acc[k] += w[k]
                n[k] += 1
                if crank()[k] - start[k] >= cycles * 2.0 * math.pi:
                    done[k] = True
        if all(done):
            break
    return acc / n[:, None]


def run_glide_round_trip(mixer_config, overrides=None, hover_s: float = 1.5, glide_s: float = 1.0,
                         noise_rad: float = 0.0, seed: int = 0, thrust_n: float = 0.30,
                         dihedral_rad: float = 0.1, max_s: float = 20.0):
    """The DDS test's sequence in the cores: IDLE -> HOVER -> GLIDE (servo at ``dihedral_rad``)
    -> HOVER on the plant, with the nodes' rates (joint samples and PLL at 500 Hz, mode
    manager and mixer at 100 Hz) and hand-overs (servo branch from the last PLL phases).

    Returns {'hover_after_glide_s': time from the GLIDE -> HOVER request to HOVER (None if it
    never came), 'aborted': went back to GLIDE, 'events': [(t, event)]}.
    """
    from tiltwing_control.dihedral import DihedralServo, branch_from_phase, flap_angle_for_dihedral
    from tiltwing_control.mixers import Mixer
    from tiltwing_control.modes import GLIDE, HOVER, ModeInputs, ModeMachine

    over = dict(overrides or {}, seed=seed)
    if noise_rad:
        over['joint_noise_rad'] = noise_rad
    plant = make_plant(over, crank_rad=(math.pi / 2, math.pi / 2))   # parked at the front reversal
    mixer, modes = Mixer(mixer_config), ModeMachine()
    est = (PhaseEstimator(), PhaseEstimator())
    sync, servo = WingSynchroniser(SyncConfig()), (DihedralServo(), DihedralServo())
    demand, tilt, motor, servo_cmd = [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]
    sync_on = servo_on = locked = False
    phases = (0.0, 0.0)
    plan = [(0.3, HOVER)]
    t_glide = t_back = None
    out = {'hover_after_glide_s': None, 'aborted': False, 'events': []}
    for i in range(int(round(max_s / plant.dt_s))):
        plant.step(motor, tilt)
        if (i + 1) % 2:
            continue
        t = plant.time_s
        o = plant.output()
        for k in (0, 1):
            est[k].update(t, float(o.flap_measured_rad[k]))
        e = [x.estimate(t) for x in est]
        st = sync.update(t, e[0], e[1], demand, enabled=sync_on)
        locked = st.locked
        if e[0].valid and e[1].valid:
            phases = (e[0].phase_rad, e[1].phase_rad)
        if servo_on:
            for k in (0, 1):
                sp = servo[k].clamp_setpoint(flap_angle_for_dihedral(dihedral_rad, float(o.tilt_rad[k])))
                servo_cmd[k] = servo[k].update(t, float(o.flap_measured_rad[k]), sp).command
        motor = list(st.motor)
        if (i + 1) % 10:
            continue
        inputs = ModeInputs(feedback_ok=True, pll_locked=locked,
                            wings_stopped=bool(np.all(np.abs(o.flap_rate_rad_s) <= 0.5)))
        if plan and t >= plan[0][0]:
            ok, why = modes.request(plan.pop(0)[1], t, inputs)
            out['events'].append((t, why))
        s = modes.update(t, inputs)
        out['events'] += [(t, ev) for ev in s.events]
        if s.mode == HOVER and s.phase == 'steady' and not plan and t_glide is None:
            plan.append((t + hover_s, GLIDE))
        if s.mode == GLIDE and s.phase == 'steady' and t_glide is None:
            t_glide = t
            plan.append((t + glide_s, HOVER))
        if t_glide is not None and s.target_mode == HOVER and t_back is None:
            t_back = t
        if t_back is not None and s.mode == HOVER and s.phase == 'steady':
            out['hover_after_glide_s'] = t - t_back
            break
        if t_back is not None and s.mode == GLIDE and s.phase == 'steady':
            out['aborted'] = True
            break
        al = mixer.allocate([thrust_n, 0.0, 0.0, 0.0], t, s.mix_from, s.mix_to, s.sigma)
        tilt = list(al.tilt_rad)
        if s.servo_enabled and not servo_on:
            for k in (0, 1):
                servo[k].reset()
                servo[k].set_branch(branch_from_phase(phases[k]))
        servo_on, sync_on = s.servo_enabled, s.sync_enabled
        demand = {'mixer': list(al.motor), 'servo': list(servo_cmd)}.get(s.motor_owner, [0.0, 0.0])
    return out

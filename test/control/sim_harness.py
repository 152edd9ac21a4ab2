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

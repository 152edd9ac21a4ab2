"""Free 6-DOF body: momentum conservation, rigid-body integration, gravity, frames."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from tiltwing_sim.params import SimParams
from tiltwing_sim.plant import Plant, body_inertia_estimate

OFF = {'plant_mode': 'free', 'aero': False, 'gravity': False}


def test_torque_free_tumbling_matches_euler_equations():
    """Motors off, no aero, no gravity: an asymmetric body tumbles as Euler's equations say."""
    p = SimParams.from_flat({**OFF, 'dt_s': 0.5e-3})
    I = np.array(p.body.inertia_kgm2)
    w0 = np.array([3.0, -2.0, 5.0])
    plant = Plant(p)
    plant.reset(angular_velocity_body_rad_s=w0, velocity_world_mps=(0.2, -0.1, 0.3))
    L0 = plant.output().angular_momentum_world_nms
    E0 = 0.5 * np.sum(I * w0 ** 2)

    def rhs(t, y):
        w, q = y[:3], y[3:]
        dw = (np.cross(I * w, w)) / I
        return np.concatenate([dw, _qdot(q, w)])

    T = 1.0
    ref = solve_ivp(rhs, (0, T), np.concatenate([w0, [0, 0, 0, 1.0]]), rtol=1e-10, atol=1e-12)
    plant.run(int(T / p.dt_s), (0, 0), (0, 0))
    o = plant.output()
    R = Rotation.from_quat(o.orientation_xyzw)
    w = o.angular_velocity_body_rad_s
    # angular momentum from the outputs: R I w, world frame (the wings are still)
    assert np.allclose(R.apply(I * w), L0, rtol=1e-9, atol=1e-15)
    assert 0.5 * np.sum(I * w ** 2) == pytest.approx(E0, rel=5e-3)           # energy: integrator quality
    Rref = Rotation.from_quat(ref.y[3:, -1] / np.linalg.norm(ref.y[3:, -1]))
    assert np.degrees((Rref.inv() * R).magnitude()) < 2.0                   # attitude after 1 s
    assert np.allclose(o.velocity_world_mps, (0.2, -0.1, 0.3))
    assert np.allclose(o.position_m, np.array((0.2, -0.1, 0.3)) * T, atol=1e-3)


def _qdot(q, w):
    x, y, z, s = q
    wx, wy, wz = w
    return 0.5 * np.array([s * wx + y * wz - z * wy, s * wy + z * wx - x * wz, s * wz + x * wy - y * wx,
                           -x * wx - y * wy - z * wz])


def test_flapping_exchanges_momentum_but_conserves_it():
    """Wings flapping against the free body: internal forces move the body, totals stay put."""
    p = SimParams.from_flat({**OFF, 'motor_model': 'ideal'})
    plant = Plant(p)
    P0 = plant.output().linear_momentum_world_ns.copy()
    L0 = plant.output().angular_momentum_world_nms.copy()
    wz, vx = [], []
    for _ in range(600):                       # left wing only: nothing cancels its reaction
        plant.step((1.0, 0.0), (0.0, 0.0))
        o = plant.output()
        wz.append(o.angular_velocity_body_rad_s[2])
        vx.append(o.velocity_world_mps[0])
        assert np.allclose(o.linear_momentum_world_ns, P0, atol=1e-15)
        assert np.allclose(o.angular_momentum_world_nms, L0, atol=1e-15)
    wz, vx = np.array(wz[200:]), np.array(vx[200:])
    # expected body counter-rotation: the wing's flapping angular momentum / I_zz
    w, I = p.wing, p.body.inertia_kgm2
    J = w.mass_kg * (w.root_offset_m ** 2 + w.root_offset_m * w.span_m + w.span_m ** 2 / 3) \
        + w.mass_kg * w.chord_m ** 2 / 3 * math.sin(w.pitch_limit_rad) ** 2
    phidot_max = 0.5 * p.mechanism.amplitude_rad * 2 * math.pi * 10.0
    assert np.abs(wz).max() == pytest.approx(J * phidot_max / I[2], rel=0.25)
    assert abs(wz.mean()) < 0.1 * np.abs(wz).max()          # oscillates, no spin-up
    assert np.abs(vx).max() > 1e-3                          # the body does move


def test_mirror_flapping_cancels_yaw_and_roll():
    p = SimParams.from_flat({**OFF, 'motor_model': 'ideal'})
    plant = Plant(p)
    for _ in range(300):
        plant.step((1.0, 1.0), (0.0, 0.0))
        o = plant.output()
        assert abs(o.angular_velocity_body_rad_s[0]) < 1e-9 and abs(o.angular_velocity_body_rad_s[2]) < 1e-9
        assert abs(o.velocity_world_mps[1]) < 1e-12


def test_free_fall_and_imu_specific_force():
    p = SimParams.from_flat({'plant_mode': 'free', 'aero': False})
    plant = Plant(p)
    plant.run(500, (0, 0), (0, 0))
    o = plant.output()
    g = 9.80665
    assert o.velocity_world_mps[2] == pytest.approx(-g * 0.5, rel=1e-9)
    assert o.position_m[2] == pytest.approx(-0.5 * g * 0.5 ** 2, rel=0.01)
    assert np.allclose(o.imu_specific_force_mps2, 0.0, atol=1e-9)        # free fall: accelerometer reads 0
    # resting on the ground (landing gear, started at its static sag) reads +g up
    plant = Plant(SimParams.from_flat({'plant_mode': 'free', 'aero': False, 'body.ground_enabled': True}))
    plant.run(50, (0, 0), (0, 0))
    assert np.allclose(plant.output().imu_specific_force_mps2, (0, 0, g), atol=1e-9)
    b = plant.params.body
    assert plant.output().position_m[2] == pytest.approx(b.gear_height_m - b.mass_kg * g / (4 * b.gear_stiffness_n_m), abs=1e-12)


def test_lift_acts_along_base_link_z_and_the_wings_mirror():
    # uncontrolled the body is pitch-unstable (it somersaults within ~0.1 s), so look at the
    # body-frame wrench, not at the world trajectory
    # started mid-stroke: the window below was chosen for that start
    p = SimParams.from_flat({'plant_mode': 'free', 'gravity': False, 'mechanism.initial_crank_rad': (0.0, 0.0)})
    plant = Plant(p)
    Fs = []
    for i in range(500):
        plant.step((1.0, 1.0), (0.0, 0.0))
        o = plant.output()
        F = o.aero_force_body_n
        assert np.allclose(F[0, [0, 2]], F[1, [0, 2]], atol=1e-12) and F[0, 1] == pytest.approx(-F[1, 1], abs=1e-12)
        Fs.append(F.sum(axis=0))
    Fm = np.mean(Fs[200:], axis=0)
    assert Fm[2] > 0.25 and abs(Fm[1]) < 1e-9          # net lift up (rig: 2 x 0.25 N; body motion costs some)


def test_inertia_default_is_the_documented_estimate():
    I, parts = body_inertia_estimate()
    assert np.allclose(SimParams().body.inertia_kgm2, I, rtol=0.01)
    assert parts['rest_mass_kg'] == pytest.approx(0.030 - 2 * 0.0055 - 2 * 0.00065)


def test_free_body_momentum_converges_at_the_default_step():
    """Across each pitch-stop impact the body gets the post-impact wrench for the rest of the
    step and the added-mass impulse of the crank kick: at 1 ms the momentum after a 0.2 s
    spin-up is within 2 % (P) and 4 % (L) of the 0.25 ms result (before: 6 % and 19 %)."""
    from tiltwing_sim import study
    rows = {dt: (P, L) for dt, P, L, _, _ in study.free_flight_convergence((1e-3, 2.5e-4))}
    (P1, L1), (P4, L4) = rows[1e-3], rows[2.5e-4]
    assert np.linalg.norm(P1 - P4) / np.linalg.norm(P4) < 0.02
    assert np.linalg.norm(L1 - L4) / np.linalg.norm(L4) < 0.04

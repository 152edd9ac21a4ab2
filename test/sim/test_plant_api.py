"""Plant API the ROS node relies on: commands, servo, determinism, noise, frames and signs."""
import dataclasses
import math

import numpy as np
import pytest

from tiltwing_sim.params import SimParams
from tiltwing_sim.plant import Plant, PlantOutput


def _trace(p, n=300, cmd=(0.9, 0.85), tilt=(0.2, -0.1)):
    plant = Plant(p)
    out = []
    for _ in range(n):
        plant.step(cmd, tilt)
        o = plant.output()
        out.append(np.concatenate([o.flap_measured_rad, o.tilt_measured_rad, o.imu_specific_force_mps2,
                                   o.imu_angular_velocity_rad_s, o.aero_force_unit_n.ravel()]))
    return np.array(out)


def test_deterministic_and_noise_is_seeded():
    noisy = {'plant_mode': 'free', 'imu_accel_noise_mps2': 0.5, 'imu_gyro_noise_rad_s': 0.01, 'joint_noise_rad': 0.002}
    a = _trace(SimParams.from_flat({**noisy, 'seed': 3}))
    b = _trace(SimParams.from_flat({**noisy, 'seed': 3}))
    c = _trace(SimParams.from_flat({**noisy, 'seed': 4}))
    assert np.array_equal(a, b)
    assert not np.array_equal(a[:, :4], c[:, :4])
    clean = _trace(SimParams.from_flat({'plant_mode': 'free'}))
    # noise only on the measurements: the physics (wrench) is identical with and without it
    assert np.array_equal(clean[:, 10:], a[:, 10:])


def test_noise_off_by_default_measurements_are_truth():
    plant = Plant(SimParams())
    plant.run(50, (1.0, 1.0), (0.1, 0.1))
    o = plant.output()
    assert np.array_equal(o.flap_measured_rad, o.flap_rad) and np.array_equal(o.tilt_measured_rad, o.tilt_rad)


def test_commands_are_checked_and_clamped():
    plant = Plant(SimParams())
    with pytest.raises(ValueError):
        plant.step((float('nan'), 0.0), (0.0, 0.0))
    with pytest.raises(ValueError):
        plant.step((0.0, 0.0), (0.0, float('inf')))
    plant.step((5.0, -5.0), (3.0, -3.0))
    assert plant._cmd == [1.0, -1.0] and plant._tilt_cmd == [math.pi / 2, -math.pi / 2]
    with pytest.raises(ValueError):
        plant.wind_mps = (1.0, float('nan'), 0.0)
    plant.wind_mps = (1, 2, 3)
    assert plant.wind_mps == (1.0, 2.0, 3.0)


def test_tilt_servo_is_rate_limited_and_reaches_the_setpoint():
    p = SimParams()
    plant = Plant(p)
    rate = p.servo.rate_limit_rad_s
    plant.step((0, 0), (1.0, -0.5))
    o = plant.output()
    assert o.tilt_rad[0] == pytest.approx(rate * p.dt_s) and o.tilt_rad[1] == pytest.approx(-rate * p.dt_s)
    assert o.tilt_rate_rad_s[0] == pytest.approx(rate)
    plant.run(int(1.0 / rate / p.dt_s) + 5, (0, 0), (1.0, -0.5))
    o = plant.output()
    assert np.allclose(o.tilt_rad, (1.0, -0.5)) and np.allclose(o.tilt_rate_rad_s, 0.0)


def test_time_and_output_fields():
    plant = Plant(SimParams())
    plant.run(250, (1.0, 1.0), (0.0, 0.0))
    assert plant.time_s == pytest.approx(0.25)
    o = plant.output()
    assert isinstance(o, PlantOutput) and o.time_s == plant.time_s
    for f in dataclasses.fields(PlantOutput):
        v = getattr(o, f.name)
        if isinstance(v, np.ndarray):
            assert np.all(np.isfinite(v)), f.name
    assert o.aero_force_unit_n.shape == (2, 3) and o.term_force_unit_n['lift'].shape == (2, 3)
    assert o.term_force_wing_n['drag'].shape == (2, 2)
    assert o.motor_speed_rad_s[0] == pytest.approx(19 * o.crank_rate_rad_s[0])


def test_mirror_synchronised_wings_have_equal_flap_angles_and_mirrored_wrenches():
    plant = Plant(SimParams())
    for _ in range(300):
        plant.step((1.0, 1.0), (0.25, 0.25))
        o = plant.output()
        assert o.flap_rad[0] == o.flap_rad[1]                    # phi positive forward for both wings
        F = o.aero_force_body_n
        assert np.allclose(F[0], F[1] * (1, -1, 1), atol=1e-12)  # mirror image through the x-z plane


def test_positive_tilt_vectors_both_units_forward_and_phi_positive_is_forward():
    """Contract: positive beta tilts that wing's thrust toward +x of base_link; positive phi points the LE forward."""
    plant = Plant(SimParams.from_flat({'motor_model': 'ideal'}))
    plant.reset(tilt_rad=(0.5, 0.5))
    Fb = np.zeros((2, 3))
    n = 400
    for _ in range(n):
        plant.step((1.0, 1.0), (0.5, 0.5))
        Fb += plant.output().aero_force_body_n
    Fb /= n
    assert Fb[0, 0] > 0.05 and Fb[1, 0] > 0.05
    # in each unit frame S: left F_y < 0 (Y_S = -x), right F_y > 0 (Y_S = +x), as the paper's F_y = -T sin(beta) on the left
    plant.reset(crank_rad=(math.pi / 2, math.pi / 2))
    o = plant.output()
    assert o.flap_rad[0] == pytest.approx(math.radians(95))    # crank pi/2: front reversal
    from tiltwing_sim.mechanism import tip_positions_body
    tl, tr = tip_positions_body(o.flap_rad[0], o.flap_rad[1], 0.135, 0.02, 0.03)
    assert tl[0] > 0.1 and tr[0] > 0.1                         # both tips ahead of the body

"""Start pose of the wings, landing-gear ground contact, launch cradle (free mode)."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tiltwing_sim.params import SimParams
from tiltwing_sim.plant import Plant

GROUND = {'plant_mode': 'free', 'body.ground_enabled': True}
CRADLE = {**GROUND, 'body.launch_cradle': True}
G = 9.80665


def _pitch_deg(o):
    return Rotation.from_quat(o.orientation_xyzw).as_euler('yxz', degrees=True)[0]


def _tilt_deg(o):
    """Angle between base_link z and the vertical."""
    z = Rotation.from_quat(o.orientation_xyzw).apply((0.0, 0.0, 1.0))
    return math.degrees(math.acos(max(-1.0, min(1.0, z[2]))))


def _lowest_point_z(plant):
    R = Rotation.from_quat(plant.output(detail=False).orientation_xyzw).as_matrix()
    return float((plant._gear_pts @ R.T)[:, 2].min() + plant.output(detail=False).position_m[2])


def test_wings_start_parked_at_the_front_reversal():
    p = SimParams()
    o = Plant(p).output()
    assert np.allclose(o.crank_rad, p.mechanism.initial_crank_rad)
    assert np.allclose(o.flap_rad, 0.5 * p.mechanism.amplitude_rad)        # phi_0 + A/2: a reversal
    o = Plant(SimParams.from_flat({'mechanism.initial_crank_rad': (0.0, 1.0)})).output()
    assert o.flap_rad[0] == pytest.approx(0.0) and o.crank_rad[1] == pytest.approx(1.0)
    plant = Plant(p)
    plant.reset(crank_rad=(0.0, 0.0))                                      # explicit still wins
    assert np.allclose(plant.output().flap_rad, 0.0)
    with pytest.raises(ValueError, match=r'mechanism.initial_crank_rad.*outside allowed range'):
        SimParams.from_flat({'mechanism.initial_crank_rad': (7.0, 0.0)})


@pytest.mark.parametrize('crank, bound_deg', [(None, 25.0), (0.0, None)])
def test_spin_up_from_the_reversal_kicks_the_free_body_less(crank, bound_deg):
    """Zero g, step to 85 %: the wings' momentum at the start sets the body's mean pitch."""
    flat = {'plant_mode': 'free', 'gravity': False}
    if crank is not None:
        flat['mechanism.initial_crank_rad'] = (crank, crank)
    plant = Plant(SimParams.from_flat(flat))
    pitch = []
    for _ in range(300):
        plant.step((0.85, 0.85), (0.0, 0.0))
        pitch.append(_pitch_deg(plant.output(detail=False)))
    mean = abs(np.mean(pitch[100:]))
    if bound_deg is not None:
        assert mean < bound_deg
    else:
        assert mean > 40.0                                                # mid-stroke start: the large kick


def test_resting_with_the_motors_off_stays_put_and_level():
    plant = Plant(SimParams.from_flat(GROUND))
    o0 = plant.output(detail=False)
    plant.run(2000, (0.0, 0.0), (0.0, 0.0))
    o = plant.output(detail=False)
    assert plant.ground_contact_points == 4
    assert np.allclose(o.position_m, o0.position_m, atol=1e-9)
    assert np.allclose(o.orientation_xyzw, (0, 0, 0, 1), atol=1e-9)
    assert np.allclose(o.velocity_world_mps, 0.0, atol=1e-9)
    assert np.allclose(plant.ground_contact_world[0], (0.0, 0.0, plant.params.body.mass_kg * G), rtol=1e-6, atol=1e-9)


def test_a_level_drop_lands_on_its_feet_and_comes_to_rest():
    plant = Plant(SimParams.from_flat(GROUND))
    rest = plant.output(detail=False).position_m.copy()
    plant.reset(position_m=rest + (0.0, 0.0, 0.05))
    lowest = 1.0
    for _ in range(1500):
        plant.step((0.0, 0.0), (0.0, 0.0))
        lowest = min(lowest, _lowest_point_z(plant))
    o = plant.output(detail=False)
    assert lowest > -0.01                                  # 0.5 m/s touchdown: the feet compress, bounded
    assert plant.ground_contact_points == 4
    assert np.linalg.norm(o.velocity_world_mps) < 1e-4
    assert np.linalg.norm(o.angular_velocity_body_rad_s) < 1e-3
    assert _tilt_deg(o) < 0.5
    assert o.position_m[2] == pytest.approx(rest[2], abs=1e-4)
    assert np.linalg.norm(o.position_m[:2] - rest[:2]) < 0.005


def test_cradle_holds_below_the_weight():
    plant = Plant(SimParams.from_flat(CRADLE))
    o0 = plant.output(detail=False)
    plant.run(1000, (0.6, 0.6), (0.0, 0.0))                 # flaps, mean lift below the weight
    o = plant.output(detail=False)
    assert plant.held_in_cradle and plant.cradle_release_s is None
    assert np.array_equal(o.position_m, o0.position_m) and np.array_equal(o.orientation_xyzw, o0.orientation_xyzw)
    assert np.allclose(o.imu_specific_force_mps2, (0.0, 0.0, G), atol=1e-9)


def test_cradle_take_off_at_hover_throttle_and_landing_back():
    """Spin-up without attitude control: the cradle lets go at the parked reversal after the
    first crank cycle whose mean lift beat the weight; the body lifts off near level (it is
    open-loop unstable afterwards); motors cut, it falls back and comes to rest."""
    p = SimParams.from_flat(CRADLE)
    plant = Plant(p)
    dt, u = p.dt_s, 0.85
    psi_ref = plant.crank_rad[0]
    t, lift, psi, pitch, z = [], [], [], [], []
    while plant.cradle_release_s is None:
        assert plant.time_s < 1.0, 'not released at hover throttle'
        plant.step((u, u), (0.0, 0.0))
        o = plant.output(detail=False)
        t.append(plant.time_s)
        lift.append(o.aero_force_body_n[:, 2].sum())        # held level: body z = world z
        psi.append(plant.crank_rad[0])
    t_rel = plant.cradle_release_s
    assert t_rel == pytest.approx(plant.time_s)
    # released at the parked crank angle (a reversal), within one step of crank travel
    step_rad = abs(psi[-1] - psi[-2])
    cyc = (psi[-1] - psi_ref) / (2 * math.pi)
    assert abs(cyc - round(cyc)) * 2 * math.pi <= step_rad
    # the cycle that ended there had a mean lift above the weight; the one before did not
    lift, psi = np.array(lift), np.array(psi) - psi_ref
    n = int(round(cyc))
    last = (psi > 2 * math.pi * (n - 1)) & (psi <= 2 * math.pi * n)
    assert lift[last].mean() > p.body.mass_kg * G
    for j in range(n - 1):                                  # earlier whole cycles did not
        sel = (psi > 2 * math.pi * j) & (psi <= 2 * math.pi * (j + 1))
        assert lift[sel].mean() <= p.body.mass_kg * G
    assert _tilt_deg(plant.output(detail=False)) == pytest.approx(0.0, abs=1e-9)
    z0 = plant.output(detail=False).position_m[2]
    for _ in range(50):
        plant.step((u, u), (0.0, 0.0))
        o = plant.output(detail=False)
        pitch.append(_pitch_deg(o))
        z.append(o.position_m[2] - z0)
    assert z[-1] > 0.005                                     # lifting off
    assert abs(np.mean(pitch)) < 15.0                         # near level over the first 50 ms (measured -10 deg)
    plant.run(int(1.5 / dt), (0.0, 0.0), (0.0, 0.0))       # motors off: falls back
    o = plant.output(detail=False)
    assert plant.ground_contact_points >= 3
    assert np.linalg.norm(o.velocity_world_mps) < 1e-4
    assert np.linalg.norm(o.angular_velocity_body_rad_s) < 1e-3
    assert _lowest_point_z(plant) > -1e-3                    # resting on its contact points, not in the ground


def test_bad_ground_settings_are_refused():
    with pytest.raises(ValueError, match=r'body.gear_damping_ns_m.*unstable at dt_s = 0.01.*allowed damping'):
        Plant(SimParams.from_flat({**GROUND, 'dt_s': 0.01}))
    plant = Plant(SimParams.from_flat(GROUND))
    with pytest.raises(ValueError, match=r'position_m: z = 0 m puts the landing gear 45.0 mm into the ground'):
        plant.reset(position_m=(0.0, 0.0, 0.0))


def test_ground_study_cli(capsys):
    from tiltwing_sim import ground_study
    assert ground_study.main(['--throttle', '0.85']) == 0
    out = capsys.readouterr().out
    for tag in ('(a) resting', '(b) level drop', '(c) 1 s ramp', '(d) launch cradle', '(e) motors cut'):
        assert tag in out
    with pytest.raises(SystemExit):
        ground_study.main(['--throttle', '1.5'])

"""The mission plan and its report (tiltwing_control.mission): pure, no ROS."""
import json
import math

import numpy as np
import pytest

from tiltwing_control import mission as ms


def test_the_papers_mission_in_order():
    plan = ms.paper_mission()
    assert [p.mode for p in plan] == [ms.HOVER, ms.HOVER, ms.DIRECTIONAL, ms.HOVER, ms.GLIDE, ms.HOVER, ms.IDLE]
    glide = plan[4]
    assert glide.wind_mps[0] < 0.0 and glide.dihedral_rad is not None
    assert plan[5].wind_mps == (0.0, 0.0, 0.0)           # the wind is taken away again
    quick = ms.paper_mission(quick=True)
    assert all(q.hold_s < p.hold_s for q, p in zip(quick, plan) if p.mode != ms.GLIDE)
    assert quick[4].hold_s >= 3.0
    # Flapping phases demand the weight; the glide and the landing no thrust.
    for p in plan:
        fz = p.wrench_at(0.0)[0]
        assert fz == pytest.approx(ms.WEIGHT_N) if p.mode in (ms.HOVER, ms.DIRECTIONAL) else fz == 0.0


def test_wrench_profile_is_piecewise_constant_and_holds_the_last():
    ph = ms.Phase('x', ms.HOVER, (ms.Segment(1.0, 0.3, roll_nm=0.001), ms.Segment(2.0, 0.3, yaw_nm=-0.002)))
    assert ph.hold_s == 3.0
    assert ph.wrench_at(0.5) == (0.3, 0.001, 0.0, 0.0)
    assert ph.wrench_at(1.5) == (0.3, 0.0, 0.0, -0.002)
    assert ph.wrench_at(9.0) == (0.3, 0.0, 0.0, -0.002)


@pytest.mark.parametrize('kw,needle', [({'mode': 7}, 'mode = 7'), ({'segments': ()}, 'segments'),
                                       ({'segments': (ms.Segment(0.0, 0.3),)}, 'duration_s'),
                                       ({'timeout_s': math.nan}, 'timeout_s')])
def test_bad_phases_name_the_field(kw, needle):
    args = dict(name='p', mode=ms.HOVER, segments=(ms.Segment(1.0, 0.3),))
    args.update(kw)
    with pytest.raises(ValueError, match=needle):
        ms.Phase(**args)


def test_unit_frames_to_base_link():
    # Left unit: X_S = +y_B, Y_S = -x_B; right: X_S = -y_B, Y_S = +x_B (docs/architecture.md).
    assert np.allclose(ms.unit_to_body((1, 0, 0), 0), (0, 1, 0))
    assert np.allclose(ms.unit_to_body((0, 1, 0), 0), (-1, 0, 0))
    assert np.allclose(ms.unit_to_body((1, 0, 0), 1), (0, -1, 0))
    assert np.allclose(ms.unit_to_body((0, 1, 0), 1), (1, 0, 0))
    assert np.allclose(ms.unit_to_body((0, 0, 2), 1), (0, 0, 2))


def synthetic_record():
    """Hover 0-2 s (locked after 0.5 s, motors 0.7), glide 2-4 s (motors 0, lift 0.2 N, drag 0.1 N)."""
    r = ms.Record()
    for i in range(400):
        t = i * 0.01
        r.motor_t.append(t)
        r.motor.append((0.7, 0.7) if t < 2.0 else (0.0, 0.0))
        r.sync_t.append(t)
        r.locked.append(0.5 <= t < 2.0)
        r.phase_error_rad.append(0.01 if t >= 0.5 else 1.0)
        r.wrench_t.append(t)
        if t < 2.0:
            r.force_body_n.append((0.0, 0.0, 0.15, 0.0, 0.0, 0.15))
        else:   # each unit: drag 0.05 N backward (-x), lift 0.1 N
            r.force_body_n.append((-0.05, 0.0, 0.1, -0.05, 0.0, 0.1))
        r.odom_t.append(t)
        r.position_m.append((0.0, 0.0, 1.0))
        r.tilt_from_level_rad.append(math.radians(3.0) if t < 1.0 else 0.0)
        r.joint_t.append(t)
        r.flap_rad.append((0.0, 0.0))
        r.tilt_rad.append((0.0, 0.0))
    r.mode_t += [0.0, 1.0, 2.0, 2.5]
    r.mode += [ms.IDLE, ms.HOVER, ms.HOVER, ms.GLIDE]
    r.target += [ms.HOVER, ms.HOVER, ms.GLIDE, ms.GLIDE]
    phases = [ms.PhaseLog('hover', ms.HOVER, 0.0, 1.0, 2.0, True, 'ok'),
              ms.PhaseLog('glide', ms.GLIDE, 2.0, 2.5, 4.0, True, 'ok')]
    return r, phases


def test_phase_summary_from_the_recorded_series():
    rec, phases = synthetic_record()
    hover, glide = ms.phase_summary(rec, phases)
    assert hover['duration_s'] == 2.0 and hover['transition_s'] == 1.0
    # energy proxy: (0.7^2 + 0.7^2) * 2 s
    assert hover['energy_proxy_u2_s'] == pytest.approx(2 * 0.49 * 2.0, rel=1e-3)
    assert glide['energy_proxy_u2_s'] == pytest.approx(0.0, abs=1e-9)
    assert hover['pll_locked_after_s'] == pytest.approx(0.5)
    assert hover['phase_error_rms_deg'] == pytest.approx(math.degrees(0.01), abs=0.01)
    assert hover['max_tilt_from_level_deg'] == pytest.approx(3.0)
    assert hover['mean_force_body_n'] == pytest.approx([0.0, 0.0, 0.3])
    assert hover['glide_ratio'] is None
    assert glide['glide_ratio'] == pytest.approx(0.2 / 0.1)
    assert glide['pll_locked_after_s'] is None


def test_zero_order_hold_integral_counts_the_command_holding_at_the_start():
    t = np.array([0.0, 1.0, 3.0])
    y = np.array([1.0, 2.0, 4.0])
    assert ms._zoh_integral(t, y, 0.5, 2.0) == pytest.approx(0.5 * 1.0 + 1.0 * 2.0)
    assert ms._zoh_integral(t, y, 2.0, 5.0) == pytest.approx(1.0 * 2.0 + 2.0 * 4.0)


def test_dihedral_reached_from_flap_angle_and_tilt():
    from tiltwing_control.dihedral import flap_angle_for_dihedral
    rec = ms.Record()
    beta, gamma = math.radians(40.0), math.radians(5.0)
    phi = flap_angle_for_dihedral(gamma, beta)
    for i in range(300):
        rec.joint_t.append(i * 0.01)
        rec.flap_rad.append((phi, phi + math.radians(1.0)))
        rec.tilt_rad.append((beta, beta))
    log = ms.PhaseLog('glide', ms.GLIDE, 0.0, 0.5, 3.0, True, '')
    left, right = ms.dihedral_reached(rec, log, (gamma, gamma))
    assert left == pytest.approx(0.0, abs=1e-9)
    assert right > math.radians(0.3)


def test_report_files(tmp_path):
    rec, phases = synthetic_record()
    files = ms.write_report(rec, phases, tmp_path, notes=['a note'])
    names = {p.name for p in files}
    assert {'summary.md', 'summary.json', 'timeseries.csv', 'mode_timeline.png', 'wings.png', 'commands.png',
            'forces.png', 'trajectory_attitude.png'} <= names
    for p in files:
        assert p.stat().st_size > 0
    data = json.loads((tmp_path / 'summary.json').read_text())
    assert [r['phase'] for r in data['phases']] == ['hover', 'glide'] and data['notes'] == ['a note']
    md = (tmp_path / 'summary.md').read_text()
    assert '| glide | GLIDE | True |' in md and '* a note' in md
    header = (tmp_path / 'timeseries.csv').read_text().splitlines()[0].split(',')
    assert header[:2] == ['t_s', 'channel'] and 'left_fz_n' in header and 'motor_left' in header

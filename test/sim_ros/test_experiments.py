"""The rig-experiment bookkeeping (pure): schedules, frequency estimate, reports."""
import math

import numpy as np
import pytest

from tiltwing_sim import experiments as ex


def test_schedule_is_the_papers_two_series():
    plan = ex.schedule()
    thr = [s for s in plan if s.experiment == 'throttle']
    tilt = [s for s in plan if s.experiment == 'tilt']
    assert [s.throttle for s in thr] == [0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
    assert all(s.tilt_rad == 0.0 for s in thr)
    assert [round(math.degrees(s.tilt_rad)) for s in tilt] == list(range(-90, 91, 15))
    assert all(s.throttle == 0.9 for s in tilt)


@pytest.mark.parametrize('f_hz', [9.3, 10.5, 12.0])
def test_frequency_from_asymmetric_noisy_stroke(f_hz):
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 3.0, 1 / 317.0)  # the paper's sensor rate
    phi = np.radians(-5 + 94 * np.sin(2 * np.pi * f_hz * t + 0.3)) + rng.normal(0, 0.01, t.size)
    assert ex.flapping_frequency_hz(t, phi) == pytest.approx(f_hz, rel=0.01)


def test_frequency_undefined_without_two_cycles():
    t = np.linspace(0, 0.05, 20)
    assert math.isnan(ex.flapping_frequency_hz(t, np.sin(2 * np.pi * 10 * t)))


def test_phase_of_walks_the_plan():
    plan = ex.schedule(throttles=(0.5, 1.0), tilts_deg=(), settle_s=1.0, measure_s=2.0)
    assert ex.phase_of(10.5, plan, 10.0) == (0, 'settle')
    assert ex.phase_of(12.9, plan, 10.0) == (0, 'measure')
    assert ex.phase_of(13.1, plan, 10.0) == (1, 'settle')
    assert ex.phase_of(16.1, plan, 10.0) is None


def test_window_means_and_thrust(tmp_path):
    s = ex.Setting('tilt', 0.9, math.radians(30), 1.0, 1.0)
    w = ex.Window(s)
    for i in range(100):
        w.wrench.append([0.01, -0.09 + 0.01 * math.sin(i), 0.156, 0.0, -0.017, 0.0])
    r = w.result()
    assert r['fz_n'] == pytest.approx(0.156)
    assert r['thrust_n'] == pytest.approx(math.hypot(r['fy_n'], 0.156))
    assert r['tilt_deg'] == pytest.approx(30.0)
    with pytest.raises(ValueError, match='no wrench samples'):
        ex.Window(s).result()


def test_window_averages_whole_cycles_only():
    s = ex.Setting('throttle', 1.0, 0.0, 1.0, 1.0)
    w = ex.Window(s)
    f_hz, t = 10.0, np.arange(0.0, 1.03, 1e-3)  # 10.3 cycles: a partial cycle at the end
    w.phi_t_s, w.phi_rad = list(t), list(np.sin(2 * np.pi * f_hz * t))
    w.t_s = list(t)
    w.wrench = [[0, 0, 0.2 + 0.1 * np.sin(2 * np.pi * f_hz * x), 0, 0, 0] for x in t]
    r = w.result()
    assert r['cycles'] == 9   # up-crossings at 0.1 ... 1.0 s
    assert r['fz_n'] == pytest.approx(0.2, abs=1e-4)   # the plain mean over 1.03 s is off
    assert abs(np.mean([x[2] for x in w.wrench]) - 0.2) > 1e-3


def test_reports_are_written(tmp_path):
    rows = []
    for u in (0.5, 0.75, 1.0):
        rows.append(dict(experiment='throttle', throttle=u, tilt_deg=0.0, frequency_hz=10 * u,
                         fx_n=0.0, fy_n=0.0, fz_n=0.2 * u, tx_nm=0.0, ty_nm=-0.017, tz_nm=0.0,
                         thrust_n=0.2 * u, samples=10, phi_samples=10, cycles=3))
    for b in (-90, 0, 90):
        rows.append(dict(experiment='tilt', throttle=0.9, tilt_deg=float(b), frequency_hz=10.0,
                         fx_n=0.0, fy_n=-0.18 * math.sin(math.radians(b)),
                         fz_n=0.18 * math.cos(math.radians(b)), tx_nm=0.0, ty_nm=0.0, tz_nm=0.0,
                         thrust_n=0.18, samples=10, phi_samples=10, cycles=3))
    ex.write_csv(rows, tmp_path / 'f.csv')
    assert (tmp_path / 'f.csv').read_text().count('\n') == 7
    md = ex.summary_markdown(rows)
    assert 'R² = 1.0000' in md and 'spread (max−min)/mean = 0.0 %' in md
    figs = ex.plot(rows, tmp_path)
    assert [p.name for p in figs] == ['throttle_series.png', 'tilt_series.png']
    assert all(p.stat().st_size > 10_000 for p in figs)


@pytest.mark.parametrize('argv, needle', [
    (['--tilt-deg', '200'], '--tilt-deg = 200 is out of range; allowed [-90, 90]'),
    (['--tilt-deg', 'nan'], '--tilt-deg = nan is out of range'),
    (['--throttle', '1.5', '--motor', 'dc'], '--throttle = 1.5 is out of range; allowed [-1, 1]'),
    (['--frequency-hz', '-3'], 'ideal_frequency_hz'),
    (['--pitch-limit-deg', '120'], 'pitch_limit_rad'),
])
def test_aero_study_refuses_bad_flags_naming_them(argv, needle):
    from tiltwing_sim import aero_study
    with pytest.raises(SystemExit) as e:
        aero_study.main(argv)
    assert needle in str(e.value)

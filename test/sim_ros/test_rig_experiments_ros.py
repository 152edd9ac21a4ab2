"""The main job's graph (rig_experiments.launch.xml) runs end to end over DDS."""
import csv
import math

import pytest

from rostest_util import wait_for

pytestmark = pytest.mark.ros


def test_quick_series_from_the_launch_file(ros_graph, tmp_path):
    out = tmp_path / 'rig'
    procs = ros_graph.launch('tiltwing_sim', 'rig_experiments.launch.xml', quick='true',
                             out_dir=str(out))
    labels = sorted(p.label for p in procs)
    assert labels == ['rig_experiments', 'sim']
    client = next(p for p in procs if p.label == 'rig_experiments')
    wait_for(lambda: client.returncode is not None, 240.0, what='rig_experiments to finish')
    assert client.returncode == 0, ros_graph.output('rig_experiments')
    codes = ros_graph.stop_processes()
    assert codes['sim'] == 0, ros_graph.output('sim')

    rows = list(csv.DictReader(open(out / 'forces.csv')))
    assert [r['experiment'] for r in rows] == ['throttle'] * 3 + ['tilt'] * 5
    thr = [r for r in rows if r['experiment'] == 'throttle']
    lift = [float(r['fz_n']) for r in thr]
    freq = [float(r['frequency_hz']) for r in thr]
    assert lift == sorted(lift) and freq == sorted(freq), 'lift and frequency rise with throttle'
    assert 0.1 < lift[-1] < 0.4
    tilt = {round(float(r['tilt_deg'])): r for r in rows if r['experiment'] == 'tilt'}
    # Paper signs in frame S: F_y ≈ −T sin β, F_z ≈ T cos β.
    assert float(tilt[90]['fy_n']) < -0.1 < 0.1 < float(tilt[-90]['fy_n'])
    assert abs(float(tilt[90]['fz_n'])) < 0.05 and float(tilt[0]['fz_n']) > 0.1
    thrust = [float(r['thrust_n']) for r in tilt.values()]
    assert (max(thrust) - min(thrust)) / (sum(thrust) / len(thrust)) < 0.15
    for name in ('summary.md', 'throttle_series.png', 'tilt_series.png'):
        assert (out / name).stat().st_size > 1000
    assert 'Vectored thrust: mean' in (out / 'summary.md').read_text()
    assert not math.isnan(freq[0])

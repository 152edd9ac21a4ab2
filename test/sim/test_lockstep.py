"""The plant's lock-step gate (tiltwing_sim.lockstep): which stream holds the plant, when."""
import pytest

from tiltwing_sim.lockstep import CommandGate, GateConfig

LAG = 0.006


def steady(gate, name, period, n, t0=0.0, wall0=0.0):
    for k in range(n):
        gate.arrived(name, t0 + k * period, wall0 + k * 0.01)
    return t0 + (n - 1) * period, wall0 + (n - 1) * 0.01


def test_holds_the_plant_once_past_a_streams_due_message_plus_the_lag():
    gate = CommandGate(('motor', 'tilt'), GateConfig(max_lag_s=LAG))
    last, wall = steady(gate, 'tilt', 0.01, 5)
    assert gate.period_s('tilt') == pytest.approx(0.01)
    assert gate.holding(last + 0.01 + LAG - 1e-6, wall) is None
    assert gate.holding(last + 0.01 + LAG + 1e-6, wall) == 'tilt'
    gate.arrived('tilt', last + 0.012, wall + 0.01)         # the late message releases it
    assert gate.holding(last + 0.01 + LAG + 1e-6, wall + 0.01) is None


def test_a_stream_holds_only_once_its_period_is_known_and_while_it_is_live():
    gate = CommandGate(('motor',), GateConfig(max_lag_s=LAG, stream_timeout_s=1.0))
    assert gate.holding(100.0, 0.0) is None                # never seen
    gate.arrived('motor', 0.0, 0.0)
    assert gate.holding(100.0, 0.0) is None                # one arrival: no period yet
    gate.arrived('motor', 0.002, 0.001)
    assert gate.holding(0.002 + 0.002 + LAG + 1e-6, 0.5) == 'motor'
    assert gate.holding(0.002 + 0.002 + LAG + 1e-6, 1.002) is None    # silent > 1 s of wall time


def test_a_stream_back_from_silence_learns_its_period_anew():
    gate = CommandGate(('motor',), GateConfig(max_lag_s=LAG, stream_timeout_s=1.0))
    steady(gate, 'motor', 0.002, 10)
    gate.arrived('motor', 5.0, 10.0)                       # after 10 s of silence
    assert gate.period_s('motor') is None
    gate.arrived('motor', 5.02, 10.01)
    assert gate.period_s('motor') == pytest.approx(0.02)


def test_period_is_a_median_robust_to_a_late_message():
    gate = CommandGate(('tilt',), GateConfig(max_lag_s=LAG))
    times = [0.0, 0.01, 0.02, 0.05, 0.06, 0.07]             # one 30 ms gap among 10 ms ones
    for k, t in enumerate(times):
        gate.arrived('tilt', t, k * 0.01)
    assert gate.period_s('tilt') == pytest.approx(0.01)


@pytest.mark.parametrize('kw, field', [({'max_lag_s': -0.1}, 'max_lag_s'), ({'stream_timeout_s': 0.0}, 'stream_timeout_s'),
                                       ({'window': 0}, 'window'), ({'max_lag_s': float('nan')}, 'max_lag_s')])
def test_bad_configuration_is_refused_naming_the_field(kw, field):
    with pytest.raises(ValueError, match=field):
        GateConfig(**kw)


def test_unknown_stream_is_refused():
    gate = CommandGate(('motor',))
    with pytest.raises(ValueError, match='tilt'):
        gate.arrived('tilt', 0.0, 0.0)

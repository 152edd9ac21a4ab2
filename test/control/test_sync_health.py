"""wing_sync's health monitor (tiltwing_control.sync_health): what it reports, and when."""
import math

import pytest

from tiltwing_control.sync_health import ERROR, OK, WARN, SyncHealthConfig, SyncHealthMonitor

DT = 0.02   # wing_sync's status rate, 50 Hz


def run(mon, t0, duration_s, **kw):
    args = dict(enabled=True, left_valid=True, right_valid=True, locked=True, state='locked',
                trim=0.01, mismatch_trim=0.01, mean_demand=0.8)
    args.update(kw)
    out = []
    n = int(round(duration_s / DT))
    for i in range(1, n + 1):
        out.append((t0 + i * DT, mon.update(t0 + i * DT, **args)))
    return out


def test_a_healthy_locked_pair_is_ok():
    mon = SyncHealthMonitor()
    h = run(mon, 0.0, 3.0)[-1][1]
    assert (h.level, h.message, h.weak_motor, h.locks_lost) == (OK, 'locked', '', 0)
    assert h.values['weak_motor'] == 'none' and h.values['locked'] == 'True'


def test_a_weak_motor_is_reported_after_the_window_naming_the_side_and_clears():
    cfg = SyncHealthConfig()
    mon = SyncHealthMonitor(cfg)
    run(mon, 0.0, 1.0)
    # left gets -trim: a negative trim is more command for the left motor
    hist = run(mon, 1.0, 2.0, trim=-0.16)
    first = next(t for t, h in hist if h.weak_motor)
    assert first - 1.0 >= cfg.weak_motor_window_s - 1e-9 and first - 1.0 <= cfg.weak_motor_window_s + 2 * DT
    h = hist[-1][1]
    assert (h.level, h.weak_motor) == (WARN, 'left') and h.message == 'weak motor: left'
    assert any('weak motor: left' in e for _, x in hist for e in x.events)
    assert h.trim_fraction == pytest.approx(0.2)
    # the other side
    mon2 = SyncHealthMonitor(cfg)
    assert run(mon2, 0.0, 1.5, trim=0.2)[-1][1].weak_motor == 'right'
    # between the clear and the report level it stays reported; below the clear level it clears
    assert run(mon, 3.0, 2.0, trim=-0.1)[-1][1].weak_motor == 'left'
    hist = run(mon, 5.0, 1.5, trim=-0.04)
    assert hist[-1][1].weak_motor == '' and hist[-1][1].level == OK
    assert any('cleared' in e for _, x in hist for e in x.events)


def test_short_trim_excursions_and_low_demand_are_not_a_weak_motor():
    mon = SyncHealthMonitor()
    for k in range(4):    # 0.5 s of a large trim (acquiring), then 0.5 s of a normal one
        run(mon, k * 1.0, 0.5, trim=-0.25, locked=False, state='acquiring')
        assert not run(mon, k * 1.0 + 0.5, 0.5)[-1][1].weak_motor
    # at idle-like demand the fraction is not judged
    assert not run(mon, 4.0, 2.0, trim=-0.04, mean_demand=0.03)[-1][1].weak_motor


def test_a_wing_without_an_estimate_is_an_error_only_while_enabled():
    mon = SyncHealthMonitor()
    h = run(mon, 0.0, 0.1, left_valid=False, locked=False, state='no_estimate')[-1][1]
    assert h.level == ERROR and 'left wing' in h.message and h.values['left_estimate_valid'] == 'False'
    h = run(mon, 0.1, 0.1, left_valid=False, right_valid=False, locked=False)[-1][1]
    assert 'left and right wing' in h.message
    h = run(mon, 0.2, 0.1, enabled=False, left_valid=False, locked=False, state='inactive')[-1][1]
    assert (h.level, h.message) == (OK, 'inactive')


def test_a_lost_lock_is_warned_and_counted_but_roll_priority_is_not():
    mon = SyncHealthMonitor()
    run(mon, 0.0, 1.0)
    hist = run(mon, 1.0, 0.2, locked=False, state='acquiring')
    h = hist[-1][1]
    assert (h.level, h.message, h.locks_lost) == (WARN, 'lock lost', 1)
    assert any('lock lost' in e for e in hist[0][1].events)
    assert run(mon, 1.2, 0.5)[-1][1].level == OK
    h = run(mon, 1.7, 0.5, locked=False, state='roll_priority')[-1][1]
    assert (h.level, h.locks_lost) == (OK, 1) and h.message == 'roll priority'


def test_no_lock_long_after_enabling_is_warned():
    cfg = SyncHealthConfig(acquire_warn_s=1.0)
    mon = SyncHealthMonitor(cfg)
    hist = run(mon, 0.0, 1.5, locked=False, state='acquiring')
    assert hist[int(0.9 / DT)][1].level == OK
    assert hist[-1][1].level == WARN and hist[-1][1].message.startswith('no lock 1.')


@pytest.mark.parametrize('field, value', [('trim', math.nan), ('mismatch_trim', 2.0), ('mean_demand', math.inf)])
def test_bad_input_is_refused_naming_the_field(field, value):
    mon = SyncHealthMonitor()
    kw = dict(enabled=True, left_valid=True, right_valid=True, locked=True, state='locked',
              trim=0.0, mismatch_trim=0.0, mean_demand=0.8)
    kw[field] = value
    with pytest.raises(ValueError, match=field):
        mon.update(0.1, **kw)


def test_time_going_backwards_is_refused():
    mon = SyncHealthMonitor()
    run(mon, 0.0, 0.2)
    with pytest.raises(ValueError, match='t_s'):
        run(mon, 0.0, 0.02)


def test_config_ranges():
    with pytest.raises(ValueError, match='weak_motor_clear_fraction'):
        SyncHealthConfig(weak_motor_fraction=0.1, weak_motor_clear_fraction=0.2)
    with pytest.raises(ValueError, match='weak_motor_window_s'):
        SyncHealthConfig(weak_motor_window_s=-1.0)

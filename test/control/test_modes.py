"""Mode state machine: requests, guards, ramps, timeouts, aborts (time passed in)."""
import pytest

from tiltwing_control.modes import (DIRECTIONAL, GLIDE, HOVER, IDLE, ModeConfig, ModeInputs,
                                    ModeMachine)

OK = ModeInputs(feedback_ok=True, pll_locked=False, wings_stopped=False)
LOCKED = ModeInputs(feedback_ok=True, pll_locked=True, wings_stopped=False)
STOPPED = ModeInputs(feedback_ok=True, pll_locked=False, wings_stopped=True)
NOFB = ModeInputs(feedback_ok=False)


def run(m, t0, t1, inputs, dt=0.01):
    t = t0
    st = None
    while t < t1 - 1e-9:
        t = round(t + dt, 9)
        st = m.update(t, inputs)
    return st, t


def hovering(cfg=None):
    m = ModeMachine(cfg or ModeConfig())
    assert m.request(HOVER, 0.0, OK)[0]
    st, t = run(m, 0.0, 1.2, OK)
    st = m.update(t + 0.01, LOCKED)
    assert st.mode == HOVER
    return m, t + 0.01


def test_unknown_mode_is_refused():
    m = ModeMachine()
    for bad in (7, -1, 'HOVER', 1.0, True):
        ok, why = m.request(bad, 0.0, OK)
        assert not ok and 'unknown mode' in why


def test_not_allowed_from_here():
    m = ModeMachine()
    ok, why = m.request(DIRECTIONAL, 0.0, OK)
    assert not ok and 'not allowed from here' in why and 'HOVER first' in why
    ok, why = m.request(GLIDE, 0.0, OK)
    assert not ok and 'not allowed from here' in why
    assert m.mode == IDLE


def test_guards():
    m = ModeMachine()
    ok, why = m.request(HOVER, 0.0, NOFB)
    assert not ok and 'guard not met' in why and 'feedback' in why
    m, t = hovering()
    ok, why = m.request(DIRECTIONAL, t, OK)          # not locked
    assert not ok and 'guard not met' in why and 'PLL' in why


def test_takeoff_ramps_then_waits_for_lock():
    m = ModeMachine(ModeConfig(spin_up_s=1.0))
    ok, why = m.request(HOVER, 0.0, OK)
    assert ok and 'spinning up' in why
    sig = []
    t = 0.0
    for _ in range(100):
        t = round(t + 0.01, 9)
        st = m.update(t, OK)
        sig.append(st.sigma)
        assert st.mode == IDLE and st.target_mode == HOVER
        assert st.motor_owner == 'mixer' and st.sync_enabled
        # thrust only until the lock: a moment demand must not keep the phases from locking
        assert not st.allocate_moments and not st.degraded
    assert sig[0] == pytest.approx(0.01) and sig[49] == pytest.approx(0.5) and sig[-1] == 1.0
    st, t = run(m, t, 2.0, OK)
    assert st.phase == 'wait_lock' and st.mode == IDLE and not st.allocate_moments
    st = m.update(t + 0.01, LOCKED)
    assert st.mode == HOVER and st.target_mode == HOVER and st.phase == 'steady'
    assert st.allocate_moments


def test_takeoff_times_out_to_idle():
    m = ModeMachine(ModeConfig(spin_up_s=1.0, lock_timeout_s=2.0, stop_s=0.5))
    m.request(HOVER, 0.0, OK)
    st, t = run(m, 0.0, 2.99, OK)
    assert st.target_mode == HOVER and st.phase == 'wait_lock'
    st = m.update(3.01, OK)
    assert any('aborted' in e and 'no PLL lock' in e for e in st.events)
    assert st.target_mode == IDLE and st.mode == IDLE
    st, t = run(m, 3.01, 4.0, OK)
    assert st.mode == IDLE and st.phase == 'steady'


def test_hover_directional_blend_and_back():
    m, t = hovering(ModeConfig(directional_blend_s=1.0))
    ok, why = m.request(DIRECTIONAL, t, LOCKED)
    assert ok
    st, t = run(m, t, t + 0.5, LOCKED)
    assert st.mix_from == HOVER and st.mix_to == DIRECTIONAL and st.sigma == pytest.approx(0.5, abs=0.02)
    assert st.mode == HOVER and st.target_mode == DIRECTIONAL
    st, t = run(m, t, t + 0.6, LOCKED)
    assert st.mode == DIRECTIONAL and st.phase == 'steady'
    assert m.request(HOVER, t, LOCKED)[0]
    st, t = run(m, t, t + 1.1, LOCKED)
    assert st.mode == HOVER


def test_reversal_mid_blend_continues_from_where_it_is():
    m, t = hovering(ModeConfig(directional_blend_s=1.0))
    m.request(DIRECTIONAL, t, LOCKED)
    st, t = run(m, t, t + 0.3, LOCKED)
    s_fwd = st.sigma
    ok, why = m.request(HOVER, t, LOCKED)
    assert ok and 'reversing' in why
    st = m.update(t + 0.01, LOCKED)
    assert st.mix_from == DIRECTIONAL and st.mix_to == HOVER
    assert st.sigma == pytest.approx(1 - s_fwd + 0.01, abs=0.02)     # no jump in the blend
    st, t = run(m, t, t + 0.4, LOCKED)
    assert st.mode == HOVER and st.phase == 'steady'


def test_feedback_loss_aborts_directional_entry():
    m, t = hovering(ModeConfig(directional_blend_s=1.0))
    m.request(DIRECTIONAL, t, LOCKED)
    st, t = run(m, t, t + 0.5, LOCKED)
    st = m.update(t + 0.01, NOFB)
    assert any('aborted' in e for e in st.events)
    assert st.target_mode == HOVER
    st, t = run(m, t, t + 1.0, NOFB)
    assert st.mode == HOVER


def test_glide_entry_stops_flapping_then_hands_the_motors_to_the_servo():
    m, t = hovering(ModeConfig(glide_entry_s=1.0, wing_stop_timeout_s=2.0))
    ok, why = m.request(GLIDE, t, LOCKED)
    assert ok and 'dihedral servo' in why
    st, t = run(m, t, t + 0.5, LOCKED)
    assert st.phase == 'blend' and not st.sync_enabled and st.motor_owner == 'mixer'
    st, t = run(m, t, t + 0.6, OK)
    assert st.phase == 'wait_stop' and st.motor_owner == 'none' and st.mode == HOVER
    st = m.update(t + 0.01, STOPPED)
    assert st.mode == GLIDE and st.motor_owner == 'servo' and st.servo_enabled


def test_glide_entry_times_out_back_to_hover():
    m, t = hovering(ModeConfig(glide_entry_s=0.5, wing_stop_timeout_s=1.0, glide_exit_s=0.5))
    m.request(GLIDE, t, LOCKED)
    st, t = run(m, t, t + 1.6, OK)       # the wings never stop
    assert st.target_mode == HOVER
    st, t = run(m, t, t + 0.6, LOCKED)
    assert st.mode == HOVER


def test_leaving_glide_spins_up_and_waits_for_lock_before_reporting_hover():
    m, t = hovering(ModeConfig(glide_entry_s=0.5, glide_exit_s=1.0, lock_timeout_s=3.0))
    m.request(GLIDE, t, LOCKED)
    st, t = run(m, t, t + 0.6, STOPPED)
    assert st.mode == GLIDE
    ok, why = m.request(DIRECTIONAL, t, OK)
    assert not ok and 'through HOVER' in why
    ok, why = m.request(HOVER, t, OK)
    assert ok and 'PLL' in why
    st, t = run(m, t, t + 1.5, OK)
    assert st.mode == GLIDE and st.target_mode == HOVER and st.phase == 'wait_lock'
    assert st.motor_owner == 'mixer' and st.sync_enabled and not st.servo_enabled
    # in the air: leaving glide keeps the moments allocated while it spins up
    assert st.allocate_moments
    st = m.update(t + 0.01, LOCKED)
    assert st.mode == HOVER


def test_leaving_glide_without_lock_aborts_back_to_glide():
    m, t = hovering(ModeConfig(glide_entry_s=0.5, glide_exit_s=0.5, lock_timeout_s=1.0,
                               wing_stop_timeout_s=1.0))
    m.request(GLIDE, t, LOCKED)
    st, t = run(m, t, t + 0.6, STOPPED)
    m.request(HOVER, t, OK)
    st, t = run(m, t, t + 1.6, OK)
    assert st.target_mode == GLIDE
    st, t = run(m, t, t + 0.6, STOPPED)
    assert st.mode == GLIDE and st.motor_owner == 'servo'


def test_idle_is_always_accepted_and_ramps_down():
    m, t = hovering(ModeConfig(stop_s=0.5))
    m.request(DIRECTIONAL, t, LOCKED)
    st, t = run(m, t, t + 0.2, LOCKED)
    ok, why = m.request(IDLE, t, LOCKED)
    assert ok and 'stopping' in why
    st = m.update(t + 0.01, LOCKED)
    assert st.target_mode == IDLE and st.mix_to == IDLE and st.motor_owner == 'mixer'
    st, t = run(m, t, t + 0.6, LOCKED)
    assert st.mode == IDLE and st.motor_owner == 'none'


def test_requests_during_a_transition():
    m, t = hovering(ModeConfig(glide_entry_s=1.0))
    m.request(GLIDE, t, LOCKED)
    ok, why = m.request(GLIDE, t + 0.1, LOCKED)
    assert ok and 'already' in why
    ok, why = m.request(DIRECTIONAL, t + 0.2, LOCKED)
    assert not ok and 'in progress' in why
    ok, _ = m.request(HOVER, t + 0.3, LOCKED)       # back to where it came from
    assert ok


def test_same_mode_is_a_no_op():
    m, t = hovering()
    ok, why = m.request(HOVER, t, LOCKED)
    assert ok and 'already in HOVER' in why


def test_time_must_not_go_backwards():
    m = ModeMachine()
    m.update(1.0, OK)
    with pytest.raises(ValueError, match='t_s'):
        m.update(0.5, OK)


def test_glide_from_idle_only_when_allowed():
    m = ModeMachine(ModeConfig(allow_glide_from_idle=True, glide_entry_s=0.2))
    assert m.request(GLIDE, 0.0, OK)[0]
    st, t = run(m, 0.0, 0.3, STOPPED)
    assert st.mode == GLIDE


def test_bad_config():
    with pytest.raises(ValueError, match='stop_s'):
        ModeConfig(stop_s=-1.0)


# ----------------------------------------------------------------------------- stale inputs
SYNC_STALE = ModeInputs(feedback_ok=True, pll_locked=False, sync_fresh=False)
NOFB_LOCKED_STALE = ModeInputs(feedback_ok=False, pll_locked=False, sync_fresh=True)


@pytest.mark.parametrize('bad,why', [(NOFB_LOCKED_STALE, 'wings/joint_states'), (SYNC_STALE, 'wing_sync/status')])
def test_hover_with_stale_inputs_holds_trim_and_symmetric_throttle(bad, why):
    m, t = hovering()
    st = m.update(t + 0.01, LOCKED)
    assert st.degraded == '' and st.allocate_moments
    st = m.update(t + 0.02, bad)
    # At once: thrust only (the mixer then holds the tilts at the trim, the throttle
    # symmetric), still HOVER, the reason named, and the PLL keeps its trims.
    assert st.mode == HOVER and not st.allocate_moments and why in st.degraded
    assert st.motor_owner == 'mixer' and st.sync_enabled
    assert any('degraded' in e for e in st.events)
    st, t2 = run(m, t + 0.02, t + 3.0, bad)
    assert st.mode == HOVER and not st.allocate_moments      # held, no timeout drops it
    st = m.update(t2 + 0.01, LOCKED)
    assert st.degraded == '' and st.allocate_moments and any('normal operation' in e for e in st.events)


def test_hover_with_a_lost_lock_degrades_after_the_lock_timeout_only():
    """A short unlock (a roll-priority release) is normal; one longer than lock_timeout_s is not."""
    m, t = hovering(ModeConfig(lock_timeout_s=2.0))
    st, t = run(m, t, t + 1.9, OK)                 # fresh status, unlocked, for 1.9 s
    assert st.allocate_moments and st.degraded == ''
    st = m.update(t + 0.01, LOCKED)                # locked again: the clock restarts
    st, t = run(m, t + 0.01, t + 1.9, OK)
    assert st.allocate_moments
    st, t = run(m, t, t + 0.2, OK)                 # now 2.1 s unlocked
    assert not st.allocate_moments and 'PLL unlocked' in st.degraded
    st = m.update(t + 0.01, LOCKED)
    assert st.allocate_moments


def test_directional_with_stale_inputs_blends_back_to_hover():
    m, t = hovering()
    assert m.request(DIRECTIONAL, t, LOCKED)[0]
    st, t = run(m, t, t + 1.6, LOCKED)
    assert st.mode == DIRECTIONAL and st.phase == 'steady'
    st = m.update(t + 0.01, SYNC_STALE)
    assert st.target_mode == HOVER and st.phase == 'blend' and not st.allocate_moments
    sig = [st.sigma]
    t += 0.01
    while st.mode != HOVER:
        t = round(t + 0.01, 9)
        st = m.update(t, SYNC_STALE)
        assert not st.allocate_moments          # no moments on stale data during the blend either
        sig.append(st.sigma)
    assert all(b >= a for a, b in zip(sig, sig[1:-1]))   # a ramp, not a jump
    assert st.mode == HOVER and 'wing_sync/status' in st.degraded


def test_glide_with_stale_feedback_takes_the_motors_from_the_servo():
    m, t = hovering()
    assert m.request(GLIDE, t, LOCKED)[0]
    st, t = run(m, t, t + 1.0, OK)
    st = m.update(t + 0.01, STOPPED)
    assert st.mode == GLIDE and st.servo_enabled and st.motor_owner == 'servo'
    st = m.update(t + 0.02, NOFB)
    assert st.mode == GLIDE and not st.servo_enabled and st.motor_owner == 'none'
    assert 'wings/joint_states' in st.degraded
    # The tilts stay the glide model's (mix_from = mix_to = GLIDE): the glide goes on.
    assert st.mix_from == st.mix_to == GLIDE
    st = m.update(t + 0.03, STOPPED)
    assert st.servo_enabled and st.motor_owner == 'servo' and st.degraded == ''


def test_idle_and_transitions_are_not_degraded_by_stale_inputs():
    m = ModeMachine()
    st = m.update(0.01, NOFB)
    assert st.degraded == '' and st.mode == IDLE
    assert m.request(HOVER, 0.02, OK)[0]
    st = m.update(0.5, SYNC_STALE)                 # spin-up: guarded by its own timeout
    assert st.degraded == '' and st.phase == 'blend'

"""The TLE493D driver's own detection of a frozen sensor (stuck frame counter) and a reset,
on the register-level emulator in virtual time: no repeated or reset frame is ever passed on
as a fresh angle, the wing goes stale within a bounded number of polls, and it recovers.
"""
import math

from hal.hal_testutil import sensor_rig
from tiltwing_hal.tle493d import Tle493dSettings

PERIOD_S = 1e-3


def poll_until(drv, clock, pred, limit):
    """Poll at PERIOD_S until pred(sample) or `limit` polls; returns (polls, samples)."""
    samples = []
    for i in range(1, limit + 1):
        t0 = clock.now()
        s = drv.poll()
        if s is None:
            drv.check_stale(clock.now())
        samples.append(s)
        clock.advance(max(PERIOD_S - (clock.now() - t0), 0.0))
        if pred(s):
            return i, samples
    return None, samples


def test_stuck_frame_counter_is_detected_and_never_published():
    settings = Tle493dSettings()
    clock, emu, bus, drv = sensor_rig(settings=settings)
    assert drv.start()
    n, _ = poll_until(drv, clock, lambda s: s is not None and not drv.health.stale, 200)
    assert n is not None
    emu.stick_frame_counter(True)
    t_on = clock.now()
    n, samples = poll_until(drv, clock, lambda s: drv.health.stuck_frame_faults > 0, 100)
    assert n is not None and n <= settings.stuck_frame_limit + 1
    assert all(s is None for s in samples[1:])        # repeated frames are never a fresh angle
    n_stale, _ = poll_until(drv, clock, lambda s: drv.health.stale, 100)
    stale_s = clock.now() - t_on
    print(f'\nstuck frame counter: fault after {n} polls, stale after {stale_s * 1e3:.1f} ms')
    assert drv.health.stale and stale_s <= settings.stale_timeout_s + 0.02
    emu.stick_frame_counter(False)
    n, _ = poll_until(drv, clock, lambda s: s is not None and not drv.health.stale, 200)
    assert n is not None and drv.health.recoveries >= 1 and math.isfinite(drv.health.last_recovery_s)


def test_sensor_reset_is_detected_at_the_next_read_and_reconfigured():
    clock, emu, bus, drv = sensor_rig()
    assert drv.start()
    poll_until(drv, clock, lambda s: s is not None, 200)
    emu.reset(clock.now())
    n, samples = poll_until(drv, clock, lambda s: drv.health.resets_detected > 0, 20)
    print(f'\nsensor reset: detected at poll {n}')
    assert n is not None and n <= 2 and samples[n - 1] is None
    n, _ = poll_until(drv, clock, lambda s: s is not None, 200)
    assert n is not None and drv.health.reconfigurations >= 1

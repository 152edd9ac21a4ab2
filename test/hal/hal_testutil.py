"""Shared helpers of the HAL tests (plain module, not a conftest)."""

import math

from tiltwing_hal.calibration import SensorCalibration
from tiltwing_hal.emulated_bus import EmulatedBus, VirtualClock
from tiltwing_hal.tle493d import Tle493dDriver, Tle493dSettings
from tiltwing_hal.tle493d_emulator import Tle493dEmulator, flapping


def sensor_rig(trajectory=None, settings=None, calibration=None, clock_hz=1e6, **emu_kwargs):
    """A virtual-time bus with one emulated TLE493D and a driver on it."""
    clock = VirtualClock()
    emu = Tle493dEmulator(trajectory=trajectory or flapping(10.0), **emu_kwargs)
    bus = EmulatedBus([emu], clock=clock, clock_hz=clock_hz)
    if calibration is None:
        calibration = SensorCalibration(zero_offset_rad=emu.mount_offset_rad, direction=emu.direction)
    drv = Tle493dDriver(bus, settings or Tle493dSettings(), calibration, clock=clock)
    return clock, emu, bus, drv


def run(drv, clock, n, period_s=1e-3):
    """Poll ``n`` times at ``period_s`` (virtual time); return the samples (None kept)."""
    out = []
    for _ in range(n):
        t0 = clock.now()
        out.append(drv.poll())
        rest = period_s - (clock.now() - t0)
        clock.advance(max(rest, 0.0))
    return out


def angle_diff(a, b):
    return (a - b + math.pi) % (2 * math.pi) - math.pi

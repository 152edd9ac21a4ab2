"""An emulated I2C bus routing transfers to register-level device emulators.

Pure Python (no rclpy). The bus owns the notion of time the devices see:

* ``clock`` is an object with ``now() -> float`` (seconds) and ``sleep(dt)``.
  :class:`VirtualClock` makes tests deterministic (every transfer advances it by
  the transfer's duration on the wire); :class:`RealClock` is the monotonic clock.
* With ``realtime=True`` (and a real clock) each transfer lasts as long as it
  would on the wire at ``clock_hz`` (busy-wait to the end of the transfer), so
  the node and the benchmark see realistic rates.

A device implements :class:`I2CDevice`: it says which 7-bit addresses it answers
(``answers``) and handles ``on_write`` / ``on_read`` / ``on_write_read`` and the
general call (address 0x00). Devices raise :class:`~tiltwing_hal.i2c.I2CError`
subclasses to inject faults; an address nobody answers is a NACK.
"""

from __future__ import annotations

import threading
import time

from .i2c import I2CBus, I2CNack, transfer_time_s

GENERAL_CALL = 0x00


class VirtualClock:
    """A clock that moves only when told to (deterministic tests)."""

    def __init__(self, t0: float = 0.0):
        self._t = float(t0)

    def now(self) -> float:
        return self._t

    def sleep(self, dt: float) -> None:
        if dt > 0:
            self._t += float(dt)

    advance = sleep


class RealClock:
    """``time.monotonic`` with a precise sleep (sleep most, spin the rest)."""

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, dt: float) -> None:
        if dt <= 0:
            return
        end = time.monotonic() + dt
        if dt > 0.002:
            time.sleep(dt - 0.001)
        while time.monotonic() < end:
            pass

    def sleep_until(self, t_end: float) -> None:
        self.sleep(t_end - time.monotonic())


class I2CDevice:
    """Base class of an emulated slave. Times are the bus clock's seconds."""

    def answers(self, addr: int) -> bool:
        raise NotImplementedError

    def on_write(self, data: bytes, t: float, duration: float) -> None:
        raise NotImplementedError

    def on_read(self, n: int, t: float, duration: float) -> tuple[bytes, float]:
        """Return (data, extra_seconds): extra time is clock stretching."""
        raise NotImplementedError

    def on_write_read(self, data: bytes, n: int, t: float, duration: float) -> tuple[bytes, float]:
        raise NotImplementedError

    def on_general_call(self, data: bytes, t: float) -> bool:
        """Return True if the device acknowledged the general call."""
        return False


class EmulatedBus(I2CBus):
    """An I2C bus with emulated devices on it (thread-safe: one transfer at a time)."""

    def __init__(self, devices=(), clock=None, clock_hz: float = 400_000.0, realtime: bool = False):
        self.devices = list(devices)
        self.clock = clock if clock is not None else VirtualClock()
        self.clock_hz = float(clock_hz)
        self.realtime = bool(realtime)
        self._lock = threading.Lock()
        self.transfers = 0
        self.busy_s = 0.0

    def attach(self, device: I2CDevice) -> I2CDevice:
        self.devices.append(device)
        return device

    def _finish(self, t0: float, duration: float) -> None:
        self.transfers += 1
        self.busy_s += duration
        if isinstance(self.clock, VirtualClock):
            self.clock.advance(duration)
        elif self.realtime:
            # a real i2c-dev transfer blocks in the kernel: sleep through most of it, spin the end
            end = t0 + duration
            rest = end - self.clock.now() - 60e-6
            if rest > 0:
                time.sleep(rest)
            while self.clock.now() < end:
                pass

    def _target(self, addr: int) -> I2CDevice:
        for dev in self.devices:
            if dev.answers(addr):
                return dev
        raise I2CNack(f'no device acknowledged address 0x{addr:02X}')

    def write(self, addr: int, data: bytes) -> None:
        data = bytes(data)
        with self._lock:
            t0 = self.clock.now()
            duration = transfer_time_s(self.clock_hz, write_bytes=len(data))
            try:
                if addr == GENERAL_CALL:
                    acked = [dev.on_general_call(data, t0) for dev in self.devices]
                    if not any(acked):
                        raise I2CNack('general call not acknowledged')
                    return
                self._target(addr).on_write(data, t0, duration)
            finally:
                self._finish(t0, duration)

    def read(self, addr: int, n: int) -> bytes:
        with self._lock:
            t0 = self.clock.now()
            duration = transfer_time_s(self.clock_hz, read_bytes=int(n))
            extra = 0.0
            try:
                data, extra = self._target(addr).on_read(int(n), t0, duration)
                return bytes(data)
            finally:
                self._finish(t0, duration + extra)

    def write_read(self, addr: int, data: bytes, n: int) -> bytes:
        data = bytes(data)
        with self._lock:
            t0 = self.clock.now()
            duration = transfer_time_s(self.clock_hz, write_bytes=len(data), read_bytes=int(n))
            extra = 0.0
            try:
                out, extra = self._target(addr).on_write_read(data, int(n), t0, duration)
                return bytes(out)
            finally:
                self._finish(t0, duration + extra)

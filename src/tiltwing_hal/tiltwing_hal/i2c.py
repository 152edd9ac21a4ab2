"""A small I2C bus interface (pure Python, no rclpy).

Drivers talk to a bus through three calls on 7-bit addresses:

* ``write(addr, data)``: one START, address+W, the bytes, STOP. ``data`` may be
  empty (an address-only "quick" frame, used by reset/recovery sequences).
* ``read(addr, n)``: one START, address+R, ``n`` bytes, STOP (``n`` may be 0).
* ``write_read(addr, data, n)``: write then repeated START and read, one transfer.

Every failure is an exception derived from :class:`I2CError`, so a driver can
retry and account for faults without knowing the bus behind it:
:class:`I2CNack` (address or data not acknowledged), :class:`I2CTimeout`
(bus timeout, e.g. a slave holding SCL), :class:`I2CBusError` (arbitration lost,
collision, any other bus-level fault).

Implementations: :class:`Smbus2Bus` for a Linux ``/dev/i2c-N`` through smbus2's
``i2c_rdwr`` (combined transfers), and the emulated bus in :mod:`emulated_bus`
that routes transfers to register-level device emulators.

:func:`transfer_clocks` gives the SCL clock count of a transfer, used for the
theoretical bus limit in the benchmark.
"""

from __future__ import annotations

import errno
import threading


class I2CError(IOError):
    """Any I2C transfer failure."""


class I2CNack(I2CError):
    """The slave did not acknowledge its address or a data byte."""


class I2CTimeout(I2CError):
    """The transfer did not complete in time (SCL held low, adapter timeout)."""


class I2CBusError(I2CError):
    """Arbitration lost, bus collision or another bus-level error."""


def transfer_clocks(write_bytes: int = 0, read_bytes: int = 0) -> int:
    """SCL clock cycles of one transfer, START/STOP counted as one clock each.

    Each byte (address bytes included) costs 9 clocks (8 data + ACK). With
    ``write_bytes > 0`` and ``read_bytes > 0`` the transfer is a combined
    write-then-read (two address bytes and a repeated START). With both 0 it is
    an address-only frame. A 7-byte read: 1 + 9 * (1 + 7) + 1 = 74 clocks.
    """
    write_bytes, read_bytes = int(write_bytes), int(read_bytes)
    if write_bytes and read_bytes:
        return 2 + 9 * (1 + write_bytes) + 1 + 9 * (1 + read_bytes)
    return 2 + 9 * (1 + write_bytes + read_bytes)


def transfer_time_s(clock_hz: float, write_bytes: int = 0, read_bytes: int = 0) -> float:
    """Duration of one transfer at ``clock_hz`` SCL (ignores clock stretching)."""
    return transfer_clocks(write_bytes, read_bytes) / float(clock_hz)


class I2CBus:
    """Interface every bus implements. Subclasses override the three transfers."""

    #: nominal SCL frequency in Hz (informational; the adapter sets the real one)
    clock_hz: float = 400_000.0

    def write(self, addr: int, data: bytes) -> None:
        raise NotImplementedError

    def read(self, addr: int, n: int) -> bytes:
        raise NotImplementedError

    def write_read(self, addr: int, data: bytes, n: int) -> bytes:
        raise NotImplementedError

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _check_addr(addr: int) -> None:
    if not 0 <= int(addr) <= 0x7F:
        raise ValueError(f'7-bit I2C address out of range: {addr!r}')


def map_os_error(exc: OSError) -> I2CError:
    """Translate an ``OSError`` from i2c-dev into the bus exception hierarchy."""
    code = exc.errno
    if code in (errno.ENXIO, errno.EREMOTEIO, errno.ENODEV):
        return I2CNack(f'NACK ({errno.errorcode.get(code, code)}): {exc}')
    if code == errno.ETIMEDOUT:
        return I2CTimeout(f'bus timeout: {exc}')
    return I2CBusError(f'bus error ({errno.errorcode.get(code, code) if code else "?"}): {exc}')


class Smbus2Bus(I2CBus):
    """``/dev/i2c-N`` through smbus2 (``i2c_rdwr`` combined transfers).

    The SCL clock is a property of the adapter (device tree / ``dtparam``),
    ``clock_hz`` only records what it is set to, for the diagnostics and the
    bus-limit computation.
    """

    def __init__(self, bus: int | str, clock_hz: float = 400_000.0):
        try:
            from smbus2 import SMBus, i2c_msg  # imported here: tests need no smbus2
        except ImportError as exc:  # pragma: no cover - depends on the machine
            raise I2CError('smbus2 is not installed (pip install smbus2 / apt python3-smbus2)') from exc
        self._i2c_msg = i2c_msg
        try:
            self._bus = SMBus(bus)
        except OSError as exc:
            raise I2CError(f'cannot open I2C bus {bus!r}: {exc}') from exc
        self.clock_hz = float(clock_hz)
        self._lock = threading.Lock()

    def _rdwr(self, *msgs):
        with self._lock:
            try:
                self._bus.i2c_rdwr(*msgs)
            except OSError as exc:
                raise map_os_error(exc) from exc

    def write(self, addr: int, data: bytes) -> None:
        _check_addr(addr)
        self._rdwr(self._i2c_msg.write(addr, list(bytes(data))))

    def read(self, addr: int, n: int) -> bytes:
        _check_addr(addr)
        msg = self._i2c_msg.read(addr, int(n))
        self._rdwr(msg)
        return bytes(msg)

    def write_read(self, addr: int, data: bytes, n: int) -> bytes:
        _check_addr(addr)
        wmsg = self._i2c_msg.write(addr, list(bytes(data)))
        rmsg = self._i2c_msg.read(addr, int(n))
        self._rdwr(wmsg, rmsg)
        return bytes(rmsg)

    def close(self) -> None:
        with self._lock:
            self._bus.close()

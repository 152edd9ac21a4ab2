"""The bus interface: clock counting, the smbus2 adapter's transfers and error mapping."""

import errno

import pytest

from tiltwing_hal import i2c
from tiltwing_hal.i2c import I2CBusError, I2CNack, I2CTimeout, Smbus2Bus, transfer_clocks


def test_transfer_clocks():
    assert transfer_clocks(read_bytes=7) == 74
    assert transfer_clocks(write_bytes=2) == 2 + 27
    assert transfer_clocks() == 11                       # address-only frame
    assert transfer_clocks(write_bytes=1, read_bytes=1) == 2 + 18 + 1 + 18


class FakeSMBus:
    """Stands in for the kernel adapter behind smbus2 (records i2c_rdwr messages)."""
    fail = None

    def __init__(self, bus):
        self.bus = bus
        self.msgs = []

    def i2c_rdwr(self, *msgs):
        if FakeSMBus.fail is not None:
            raise OSError(FakeSMBus.fail, 'fake')
        for m in msgs:
            self.msgs.append((m.addr, m.flags, m.len))
            if m.flags & 1:  # read: fill with a counter
                for k in range(m.len):
                    m.buf[k] = bytes([k + 1])

    def close(self):
        pass


@pytest.fixture
def bus(monkeypatch):
    import smbus2
    monkeypatch.setattr(smbus2, 'SMBus', FakeSMBus)
    FakeSMBus.fail = None
    b = Smbus2Bus(1, clock_hz=1e6)
    yield b
    b.close()


def test_smbus2_transfers(bus):
    assert bus.read(0x35, 3) == b'\x01\x02\x03'
    bus.write(0x35, b'\x10\x21\x15')
    assert bus.write_read(0x40, b'\xfe', 1) == b'\x01'
    assert [(a, n) for a, _, n in bus._bus.msgs] == [(0x35, 3), (0x35, 3), (0x40, 1), (0x40, 1)]
    with pytest.raises(ValueError):
        bus.read(0x80, 1)


@pytest.mark.parametrize('code, exc', [(errno.EREMOTEIO, I2CNack), (errno.ENXIO, I2CNack),
                                       (errno.ETIMEDOUT, I2CTimeout), (errno.EAGAIN, I2CBusError),
                                       (errno.EIO, I2CBusError)])
def test_smbus2_errors_mapped(bus, code, exc):
    FakeSMBus.fail = code
    with pytest.raises(exc):
        bus.read(0x35, 7)
    assert issubclass(exc, i2c.I2CError)

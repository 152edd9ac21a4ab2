"""Register-level emulator of the TLE493D-A2B6 behind the I2C bus interface (no rclpy).

The emulator holds the 23 registers and behaves as the user manual describes
(see :mod:`tiltwing_hal.tle493d` for the map): power-up in the 2-byte read
protocol (a bare read returns 0xFF), writes with auto-incremented register
address, the 1-byte read protocol streaming from 0x00, parity flags FF/CF
computed from what was written (no conversions while they are invalid),
master-controlled mode with the ADC trigger before the first MSB (conversion
inside the read, clock stretched) or after register 0x05 (conversion after the
read), fast mode and low-power mode converting on their own clock, the frame
counter, PD0/PD3, P, the ID bits, the general-call reset, and /INT pulses on
SCL that corrupt a transfer they fall into (when INT is enabled and collision
avoidance is off or in fast mode).

The field is that of a diametric magnet turning with the wing: magnet angle
``θ(t) = mount_offset + direction · φ(t)`` and

    Bx = ox + sx · B0 cos θ,   By = oy + sy · B0 sin(θ + δ),   Bz = bz

plus Gaussian noise, quantised to 12 bits and clipped to the range.

Faults (all at the register/bus level, never by touching the driver):
NACK for a count or a duration, bus timeout, a stuck frame counter (ADC hung:
no new conversions), parity errors (one bit of a read frame flipped), a reset
(registers back to power-up values, as after a brown-out), random NACK and
parity faults at given probabilities.
"""

from __future__ import annotations

import math
import random

from . import tle493d as reg
from .emulated_bus import I2CDevice
from .i2c import I2CBusError, I2CNack, I2CTimeout

# Assumed conversion times (one conversion of the enabled channels). The fast-mode
# rate of the generation-2 parts is several kHz; these are emulator settings.
DEFAULT_CONVERSION_TIME_S = 175e-6
LOW_POWER_PERIOD_S = (1.0 / 770.0, 1.0 / 97.0)   # PRD = 0, 1
INT_PULSE_S = 2e-6
FACTORY_RESERVED_12 = 0x00
FACTORY_VERSION = 0x09


def flapping(frequency_hz: float = 10.0, amplitude_rad: float = math.radians(94.0),
             offset_rad: float = 0.0, phase_rad: float = 0.0):
    """φ(t) of a sinusoidal stroke."""
    w = 2.0 * math.pi * frequency_hz
    return lambda t: offset_rad + amplitude_rad * math.sin(w * t + phase_rad)


def spin(rate_rad_s: float = 2.0 * math.pi / 4.0, phi0: float = 0.0):
    """φ(t) of a constant-speed spin (calibration)."""
    return lambda t: phi0 + rate_rad_s * t


def hold(angle_rad: float = 0.0):
    return lambda t: angle_rad


class Tle493dEmulator(I2CDevice):
    def __init__(self, *, trajectory=None, iicadr: int = 0, field_mT: float = 60.0,
                 mount_offset_rad: float = math.radians(10.0), direction: int = 1,
                 offset_mT=(0.0, 0.0), scale=(1.0, 1.0), misalignment_rad: float = 0.0,
                 bz_mT: float = 5.0, noise_mT: float = 0.0, temperature_c: float = 25.0,
                 conversion_time_s: float = DEFAULT_CONVERSION_TIME_S, seed: int = 0):
        self.trajectory = trajectory or hold(0.0)
        self.field_mT = float(field_mT)
        self.mount_offset_rad = float(mount_offset_rad)
        self.direction = 1 if direction >= 0 else -1
        self.offset_mT = tuple(float(v) for v in offset_mT)
        self.scale = tuple(float(v) for v in scale)
        self.misalignment_rad = float(misalignment_rad)
        self.bz_mT = float(bz_mT)
        self.noise_mT = float(noise_mT)
        self.temperature_c = float(temperature_c)
        self.conversion_time_s = float(conversion_time_s)
        self.rng = random.Random(seed)
        self._power_iicadr = int(iicadr) & 0b11  # address pins/fuses of this part
        # faults
        self.nack_count = 0
        self.nack_until = -math.inf
        self._nack_from = -math.inf
        self.timeout_count = 0
        self.parity_error_count = 0
        self.frame_counter_stuck = False
        self.nack_probability = 0.0
        self.parity_error_probability = 0.0
        # statistics
        self.conversions = 0
        self.reads = 0
        self.writes = 0
        self.int_pulses = 0
        self.collisions = 0
        self.resets = 0
        self.power_on(0.0)

    # -- state -------------------------------------------------------------------------
    def power_on(self, t: float) -> None:
        """Power-up register values (also the state after a reset)."""
        self.regs = bytearray(reg.REGISTER_COUNT)
        self.regs[reg.REG_CONFIG] = 0x00
        self.regs[reg.REG_MOD1] = (self._power_iicadr << reg.MOD1_IICADR_SHIFT)
        self.regs[reg.REG_RESERVED_12] = FACTORY_RESERVED_12
        self.regs[reg.REG_MOD2] = 0x00
        self.regs[reg.REG_VER] = FACTORY_VERSION
        self.frm = 0
        self._pending = None        # completion time of a triggered conversion (MCM)
        self._next_periodic = None  # next conversion time in fast/low-power modes
        self._last_conv_t = t
        self._latch_diag(pd=False)
        self._write_data(0, 0, 0)
        self._update_mode(t)

    def reset(self, t: float = 0.0) -> None:
        """Fault injection: the sensor resets (brown-out) and forgets its configuration."""
        self.resets += 1
        self.power_on(t)

    @property
    def mod1(self) -> int:
        return self.regs[reg.REG_MOD1]

    @property
    def config(self) -> int:
        return self.regs[reg.REG_CONFIG]

    @property
    def mode(self) -> int:
        return self.mod1 & reg.MOD1_MODE_MASK

    @property
    def iicadr(self) -> int:
        return (self.mod1 & reg.MOD1_IICADR_MASK) >> reg.MOD1_IICADR_SHIFT

    @property
    def address(self) -> int:
        return reg.IIC_ADDRESSES[self.iicadr]

    @property
    def one_byte_read(self) -> bool:
        return bool(self.mod1 & reg.MOD1_PR)

    @property
    def interrupt_enabled(self) -> bool:
        return not (self.mod1 & reg.MOD1_INT)

    @property
    def collision_avoidance(self) -> bool:
        return not (self.mod1 & reg.MOD1_CA)

    @property
    def trigger(self) -> int:
        return (self.config & reg.CFG_TRIG_MASK) >> reg.CFG_TRIG_SHIFT

    @property
    def short_range(self) -> bool:
        return bool(self.config & reg.CFG_X2)

    def flags_ok(self) -> bool:
        return reg.fuse_parity_ok(self.mod1, self.regs[reg.REG_MOD2]) and reg.config_parity_ok(self.config)

    def _update_mode(self, t: float) -> None:
        if self.mode in (reg.MODE_FAST, reg.MODE_LOW_POWER) and self.flags_ok():
            if self._next_periodic is None:
                self._next_periodic = t + self._period()
        else:
            self._next_periodic = None
        if self.mode != reg.MODE_MASTER_CONTROLLED:
            self._pending = None

    def _period(self) -> float:
        if self.mode == reg.MODE_FAST:
            return self.conversion_time_s
        return LOW_POWER_PERIOD_S[1 if self.regs[reg.REG_MOD2] & reg.MOD2_PRD else 0]

    # -- physics -----------------------------------------------------------------------
    def truth_phi(self, t: float) -> float:
        return float(self.trajectory(t))

    def magnet_angle(self, t: float) -> float:
        return self.mount_offset_rad + self.direction * self.truth_phi(t)

    def field_at(self, t: float):
        th = self.magnet_angle(t)
        b0 = self.field_mT
        n = self.noise_mT
        bx = self.offset_mT[0] + self.scale[0] * b0 * math.cos(th)
        by = self.offset_mT[1] + self.scale[1] * b0 * math.sin(th + self.misalignment_rad)
        bz = self.bz_mT
        if n > 0:
            bx += self.rng.gauss(0.0, n)
            by += self.rng.gauss(0.0, n)
            bz += self.rng.gauss(0.0, n)
        return bx, by, bz

    def _write_data(self, bx: int, by: int, bz: int) -> None:
        frame = reg.encode_frame(bx, by, bz, reg.temp_c_to_raw12(self.temperature_c), self.iicadr,
                                 self.regs[reg.REG_DIAG] & 0x7F)
        self.regs[0:7] = frame

    def _refresh_id_and_parity(self) -> None:
        self.regs[reg.REG_TEMP2] = (self.regs[reg.REG_TEMP2] & ~0x30 & 0xFF) | (self.iicadr << 4)
        p = reg.bus_parity_bit(self.regs[0:6])
        self.regs[reg.REG_DIAG] = (self.regs[reg.REG_DIAG] & 0x7F) | (reg.DIAG_P if p else 0)

    def _latch_diag(self, pd: bool) -> None:
        d = self.frm & reg.DIAG_FRM
        if reg.fuse_parity_ok(self.regs[reg.REG_MOD1], self.regs[reg.REG_MOD2]):
            d |= reg.DIAG_FF
        if reg.config_parity_ok(self.regs[reg.REG_CONFIG]):
            d |= reg.DIAG_CF
        if pd:
            d |= reg.DIAG_PD0 | reg.DIAG_PD3
        self.regs[reg.REG_DIAG] = d

    def _convert(self, t_mid: float) -> None:
        """One conversion: sample the field at ``t_mid``, bump FRM, refresh the data registers."""
        if self.frame_counter_stuck or not self.flags_ok():
            return
        bx, by, bz = self.field_at(t_mid)
        x2 = self.short_range
        if self.config & reg.CFG_AM:
            bz = 0.0
        self.frm = (self.frm + 1) & 0b11
        self.conversions += 1
        self._last_conv_t = t_mid
        self._latch_diag(pd=True)
        self._write_data(reg.mT_to_raw(bx, x2), reg.mT_to_raw(by, x2), reg.mT_to_raw(bz, x2))

    def advance(self, t: float) -> None:
        """Run the sensor's own conversions up to time ``t``."""
        if self._pending is not None and t >= self._pending:
            done = self._pending
            self._pending = None
            self._convert(done - 0.5 * self.conversion_time_s)
        if self._next_periodic is not None:
            period = self._period()
            # only the latest conversion before t matters for the registers; count the INT pulses
            if t >= self._next_periodic:
                k = int((t - self._next_periodic) // period) + 1
                last = self._next_periodic + (k - 1) * period
                self._next_periodic = last + period
                if self.interrupt_enabled:
                    self.int_pulses += k
                if k > 1 and not self.frame_counter_stuck and self.flags_ok():
                    self.frm = (self.frm + (k - 1)) & 0b11
                    self.conversions += k - 1
                self._convert(last - 0.5 * period)

    def _int_collision(self, t: float, duration: float) -> bool:
        """An /INT pulse inside a transfer corrupts it (no CA, or fast mode)."""
        if self._next_periodic is None or not self.interrupt_enabled:
            return False
        if self.collision_avoidance and self.mode != reg.MODE_FAST:
            return False
        nxt = self._next_periodic
        return t <= nxt <= t + duration

    # -- bus interface -----------------------------------------------------------------
    def answers(self, addr: int) -> bool:
        return addr == self.address

    def _bus_faults(self, t: float, duration: float) -> None:
        if self.nack_count > 0:
            self.nack_count -= 1
            raise I2CNack(f'TLE493D 0x{self.address:02X}: injected NACK')
        if self._nack_from <= t < self.nack_until:
            raise I2CNack(f'TLE493D 0x{self.address:02X}: injected NACK (window)')
        if self.timeout_count > 0:
            self.timeout_count -= 1
            raise I2CTimeout(f'TLE493D 0x{self.address:02X}: injected bus timeout')
        if self.nack_probability and self.rng.random() < self.nack_probability:
            raise I2CNack(f'TLE493D 0x{self.address:02X}: random NACK')
        self.advance(t)
        if self._int_collision(t, duration):
            self.collisions += 1
            raise I2CBusError(f'TLE493D 0x{self.address:02X}: /INT pulse collided with the transfer')

    def on_write(self, data: bytes, t: float, duration: float) -> None:
        self._bus_faults(t, duration)
        self.writes += 1
        if not data:
            return
        ptr = data[0]
        for b in data[1:]:
            if ptr in (reg.REG_CONFIG, reg.REG_MOD1, reg.REG_MOD2):
                self.regs[ptr] = b
            elif ptr == reg.REG_RESERVED_12:
                pass  # reserved, keeps the factory value
            ptr = (ptr + 1) % reg.REGISTER_COUNT
        self._latch_diag(pd=bool(self.regs[reg.REG_DIAG] & reg.DIAG_PD0))
        self._refresh_id_and_parity()
        self._update_mode(t + duration)

    def _stream(self, start: int, n: int) -> bytes:
        out = bytearray()
        for i in range(n):
            a = start + i
            out.append(self.regs[a] if a < reg.REGISTER_COUNT else 0x00)
        return bytes(out)

    def _read(self, start: int, n: int, t: float, duration: float) -> tuple[bytes, float]:
        self._bus_faults(t, duration)
        self.reads += 1
        extra = 0.0
        mcm = self.mode == reg.MODE_MASTER_CONTROLLED and self.flags_ok()
        if mcm and self.trigger == reg.TRIG_BEFORE_MSB and start <= reg.REG_BX and n > 0:
            # conversion inside the read: the sensor stretches SCL until it is done
            self._convert(t + 0.5 * self.conversion_time_s)
            extra = self.conversion_time_s
        if mcm and self._pending is not None:
            diag = self.regs[reg.REG_DIAG] & ~(reg.DIAG_PD0 | reg.DIAG_PD3)
            self.regs[reg.REG_DIAG] = diag  # data registers not yet updated
        data = bytearray(self._stream(start, n))
        if mcm and self.trigger in (reg.TRIG_AFTER_REG05, 0b11) and start <= reg.REG_TEMP2 < start + n \
                and self._pending is None:
            # a trigger while the ADC is still converting is ignored
            self._pending = t + duration + extra + self.conversion_time_s
        flip = self.parity_error_count > 0 or (
            self.parity_error_probability and self.rng.random() < self.parity_error_probability)
        if flip and n >= 6 and start == 0:
            if self.parity_error_count > 0:
                self.parity_error_count -= 1
            data[self.rng.randrange(0, 6)] ^= 1 << self.rng.randrange(0, 8)
        return bytes(data), extra

    def on_read(self, n: int, t: float, duration: float) -> tuple[bytes, float]:
        if not self.one_byte_read:
            self._bus_faults(t, duration)
            self.reads += 1
            return b'\xff' * n, 0.0  # 2-byte protocol: a read needs a register address first
        return self._read(0, n, t, duration)

    def on_write_read(self, data: bytes, n: int, t: float, duration: float) -> tuple[bytes, float]:
        start = data[0] if data else 0
        return self._read(start, n, t, duration)

    def on_general_call(self, data: bytes, t: float) -> bool:
        # The general-call address resets the sensor (datasheet reset sequence).
        self.resets += 1
        self.power_on(t)
        return True

    # -- fault injection API ----------------------------------------------------------
    def inject_nack(self, count: int = 1) -> None:
        self.nack_count += int(count)

    def inject_nack_window(self, t_start: float, duration_s: float) -> None:
        self.nack_until = t_start + duration_s
        self._nack_from = t_start

    def inject_timeout(self, count: int = 1) -> None:
        self.timeout_count += int(count)

    def inject_parity_error(self, count: int = 1) -> None:
        self.parity_error_count += int(count)

    def stick_frame_counter(self, stuck: bool = True) -> None:
        self.frame_counter_stuck = bool(stuck)


# Emulated sensors of the two wings with realistic imperfections (node and
# calibration tool defaults). The right unit is mounted mirrored: its magnet
# turns the other way for positive (forward) φ.
SIDE_PRESETS = {
    'left': dict(direction=1, mount_offset_rad=math.radians(10.0), offset_mT=(2.5, -1.5),
                 scale=(1.06, 0.95), misalignment_rad=math.radians(3.0), noise_mT=0.1,
                 field_mT=60.0, bz_mT=4.0, iicadr=0),
    'right': dict(direction=-1, mount_offset_rad=math.radians(10.0), offset_mT=(-1.8, 2.2),
                  scale=(0.96, 1.05), misalignment_rad=math.radians(-2.5), noise_mT=0.1,
                  field_mT=55.0, bz_mT=-3.0, iicadr=0),
}


def preset(side: str, **overrides) -> dict:
    if side not in SIDE_PRESETS:
        raise ValueError(f"side must be one of {sorted(SIDE_PRESETS)}, got {side!r}")
    kw = dict(SIDE_PRESETS[side])
    kw.update({k: v for k, v in overrides.items() if v is not None})
    return kw

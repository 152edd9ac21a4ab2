"""Infineon TLE493D-A2B6 3D Hall sensor: register map, frame decoding and driver core.

Pure Python (numpy only through :mod:`calibration`), no rclpy.

Register map (generation-2 TLx493D, 23 registers, 0x00-0x16)::

    0x00 Bx[11:4]   0x01 By[11:4]   0x02 Bz[11:4]   0x03 Temp[9:2]
    0x04 Bx[3:0] | By[3:0]                         (bits 7:4 | 3:0)
    0x05 Temp[1:0] | ID[1:0] | Bz[3:0]             (bits 7:6 | 5:4 | 3:0)
    0x06 Diag: P(7) FF(6) CF(5) T(4) PD3(3) PD0(2) FRM[1:0]
    0x07-0x0F reserved (wake-up thresholds on other family members)
    0x10 Config: DT(7) AM(6) TRIG[1:0](5:4) X2(3) TL_mag[1:0](2:1) CP(0)
    0x11 MOD1: FP(7) IICadr[1:0](6:5) PR(4) CA(3) INT(2) MODE[1:0](1:0)
    0x12 reserved (factory)   0x13 MOD2: PRD(7)   0x14-0x15 reserved   0x16 Ver

Field values are 12-bit two's complement, 7.7 LSB/mT in full range (±160 mT),
doubled with X2 (short range). Temperature is 10 bits read (two implicit LSBs):
``T = (raw12 - 1180) * 0.24 + 25`` °C.

Parity:

* P, bus parity: odd parity over registers 0x00-0x05 together with P itself.
* CP, configuration parity: even parity over register 0x10 (CP included).
* FP, fuse/mode parity: odd parity over MOD1 (FP included) and PRD of MOD2.
* FF and CF in Diag are the sensor's own check of FP and CP (1 = valid);
  T = 1 means test mode, which a configured sensor never reports.

Protocol: after power-up the sensor uses the 2-byte read protocol (PR = 0: a
register address must precede every read, a bare read returns 0xFF). The driver
switches to the 1-byte read protocol (PR = 1: a bare read streams from 0x00),
so one 7-byte read (regs 0x00-0x06) yields Bx, By, Bz, T, the parity bit and the
frame counter: 74 SCL clocks.

Operating modes used here:

* ``master_controlled`` (MODE = 01) with TRIG = 10: each read, right after
  register 0x05 has been clocked out, triggers the next conversion. Read n
  returns the conversion triggered at the end of read n-1: the driver stamps
  it at that time plus half the conversion time.
* ``fast`` (MODE = 11): the sensor converts continuously; reads pick up the
  latest frame, stamped half an update period before the read.

Interrupt: in fast and low-power modes the sensor can pulse /INT on SCL after
each conversion. A Linux i2c-dev master cannot receive it and an /INT pulse
inside a transfer corrupts it, so the driver disables INT (INT = 1) and polls,
using the frame counter FRM (2 bits, +1 per conversion) to tell a new frame
from a repeated one. Collision avoidance (CA = 0) is kept enabled where it
applies.

Reset: recovery frames to address 0xFF (7-bit 0x7F, read) twice, then the
general-call address 0x00 twice, then ≥ 30 µs; then configuration.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from .calibration import SensorCalibration, wrap_angle
from .i2c import I2CError, I2CNack, I2CTimeout

# ---- register addresses --------------------------------------------------------------
REG_BX = 0x00
REG_BY = 0x01
REG_BZ = 0x02
REG_TEMP = 0x03
REG_BX2 = 0x04
REG_TEMP2 = 0x05
REG_DIAG = 0x06
REG_CONFIG = 0x10
REG_MOD1 = 0x11
REG_RESERVED_12 = 0x12
REG_MOD2 = 0x13
REG_VER = 0x16
REGISTER_COUNT = 0x17
FRAME_BYTES = 7  # 0x00..0x06

RECOVERY_ADDRESS = 0x7F  # 0xFF on the wire with the R bit
GENERAL_CALL = 0x00
RESET_WAIT_S = 30e-6

# Diag bits
DIAG_P = 0x80
DIAG_FF = 0x40
DIAG_CF = 0x20
DIAG_T = 0x10
DIAG_PD3 = 0x08
DIAG_PD0 = 0x04
DIAG_FRM = 0x03

# Config bits
CFG_DT = 0x80
CFG_AM = 0x40
CFG_TRIG_SHIFT = 4
CFG_TRIG_MASK = 0x30
CFG_X2 = 0x08
CFG_TL_MAG_SHIFT = 1
CFG_CP = 0x01
TRIG_NONE = 0b00
TRIG_BEFORE_MSB = 0b01
TRIG_AFTER_REG05 = 0b10

# MOD1 bits
MOD1_FP = 0x80
MOD1_IICADR_SHIFT = 5
MOD1_IICADR_MASK = 0x60
MOD1_PR = 0x10
MOD1_CA = 0x08
MOD1_INT = 0x04
MOD1_MODE_MASK = 0x03
MODE_LOW_POWER = 0b00
MODE_MASTER_CONTROLLED = 0b01
MODE_FAST = 0b11

# MOD2
MOD2_PRD = 0x80

# 7-bit addresses selected by IICadr (A0..A3); the A2B6 ships as A0 = 0x35.
IIC_ADDRESSES = (0x35, 0x22, 0x78, 0x44)

FULL_RANGE_LSB_PER_MT = 7.7
TEMP_OFFSET_LSB12 = 1180.0
TEMP_LSB_C = 0.24
TEMP_REF_C = 25.0


# ---- parity helpers ------------------------------------------------------------------
def parity8(value: int) -> int:
    """XOR of the bits of ``value`` (1 if an odd number of bits is set)."""
    v = int(value)
    v ^= v >> 16
    v ^= v >> 8
    v ^= v >> 4
    v ^= v >> 2
    v ^= v >> 1
    return v & 1


def xor_bytes(data) -> int:
    out = 0
    for b in data:
        out ^= b
    return out


def bus_parity_bit(regs_0_to_5) -> int:
    """The P bit that makes registers 0x00-0x05 plus P odd."""
    return parity8(xor_bytes(regs_0_to_5)) ^ 1


def config_parity_bit(config_without_cp: int) -> int:
    """The CP bit that makes register 0x10 even."""
    return parity8(config_without_cp & ~CFG_CP & 0xFF)


def fuse_parity_bit(mod1_without_fp: int, mod2: int) -> int:
    """The FP bit that makes MOD1 (with FP) and PRD odd."""
    return parity8((mod1_without_fp & ~MOD1_FP & 0xFF) ^ (mod2 & MOD2_PRD)) ^ 1


def config_parity_ok(config: int) -> bool:
    return parity8(config) == 0


def fuse_parity_ok(mod1: int, mod2: int) -> bool:
    return parity8((mod1 & 0xFF) ^ (mod2 & MOD2_PRD)) == 1


def encode_config(*, disable_temp=False, angle_mode=False, trigger=TRIG_AFTER_REG05,
                  short_range=False, tl_mag=0) -> int:
    """Config register value with a valid CP."""
    v = ((CFG_DT if disable_temp else 0) | (CFG_AM if angle_mode else 0)
         | ((trigger & 0b11) << CFG_TRIG_SHIFT) | (CFG_X2 if short_range else 0)
         | ((tl_mag & 0b11) << CFG_TL_MAG_SHIFT))
    return v | config_parity_bit(v)


def encode_mod1(*, iicadr=0, one_byte_read=True, collision_avoidance=True,
                interrupt=False, mode=MODE_MASTER_CONTROLLED, mod2=0x00) -> int:
    """MOD1 value with a valid FP. CA and INT are active-low in the register."""
    v = (((iicadr & 0b11) << MOD1_IICADR_SHIFT) | (MOD1_PR if one_byte_read else 0)
         | (0 if collision_avoidance else MOD1_CA) | (0 if interrupt else MOD1_INT)
         | (mode & MOD1_MODE_MASK))
    return v | (MOD1_FP if fuse_parity_bit(v, mod2) else 0)


def sign12(v: int) -> int:
    v &= 0xFFF
    return v - 0x1000 if v & 0x800 else v


def sign10(v: int) -> int:
    v &= 0x3FF
    return v - 0x400 if v & 0x200 else v


@dataclass(frozen=True)
class Frame:
    """One decoded 7-byte measurement frame (registers 0x00-0x06)."""

    bx: int
    by: int
    bz: int
    temp12: int
    ident: int
    diag: int
    raw: bytes

    @property
    def frame_counter(self) -> int:
        return self.diag & DIAG_FRM

    @property
    def parity_ok(self) -> bool:
        """Registers 0x00-0x05 and P together have an odd number of ones."""
        return (parity8(xor_bytes(self.raw[:6])) ^ (1 if self.diag & DIAG_P else 0)) == 1

    @property
    def fuse_flag_ok(self) -> bool:
        return bool(self.diag & DIAG_FF)

    @property
    def config_flag_ok(self) -> bool:
        return bool(self.diag & DIAG_CF)

    @property
    def test_mode(self) -> bool:
        return bool(self.diag & DIAG_T)

    @property
    def conversion_done(self) -> bool:
        return bool(self.diag & DIAG_PD0) and bool(self.diag & DIAG_PD3)

    def field_mT(self, short_range: bool = False):
        k = FULL_RANGE_LSB_PER_MT * (2.0 if short_range else 1.0)
        return self.bx / k, self.by / k, self.bz / k

    @property
    def temperature_c(self) -> float:
        return (self.temp12 - TEMP_OFFSET_LSB12) * TEMP_LSB_C + TEMP_REF_C


def decode_frame(data) -> Frame:
    """Decode registers 0x00-0x06 (at least 7 bytes)."""
    d = bytes(data)
    if len(d) < FRAME_BYTES:
        raise ValueError(f'a TLE493D frame has {FRAME_BYTES} bytes, got {len(d)}')
    bx = sign12((d[REG_BX] << 4) | (d[REG_BX2] >> 4))
    by = sign12((d[REG_BY] << 4) | (d[REG_BX2] & 0x0F))
    bz = sign12((d[REG_BZ] << 4) | (d[REG_TEMP2] & 0x0F))
    temp10 = sign10((d[REG_TEMP] << 2) | (d[REG_TEMP2] >> 6))
    ident = (d[REG_TEMP2] >> 4) & 0b11
    return Frame(bx=bx, by=by, bz=bz, temp12=temp10 * 4, ident=ident, diag=d[REG_DIAG], raw=d[:FRAME_BYTES])


def encode_frame(bx: int, by: int, bz: int, temp12: int, ident: int, diag_flags: int) -> bytes:
    """Registers 0x00-0x06 for raw values; P is computed, ``diag_flags`` gives bits 6-0."""
    bx &= 0xFFF
    by &= 0xFFF
    bz &= 0xFFF
    t10 = (int(temp12) >> 2) & 0x3FF
    regs = [bx >> 4, by >> 4, bz >> 4, t10 >> 2,
            ((bx & 0xF) << 4) | (by & 0xF),
            ((t10 & 0b11) << 6) | ((ident & 0b11) << 4) | (bz & 0xF)]
    p = bus_parity_bit(regs)
    return bytes(regs + [(diag_flags & 0x7F) | (DIAG_P if p else 0)])


def mT_to_raw(b_mT: float, short_range: bool = False) -> int:
    k = FULL_RANGE_LSB_PER_MT * (2.0 if short_range else 1.0)
    return int(max(-2048, min(2047, round(b_mT * k))))


def temp_c_to_raw12(temp_c: float) -> int:
    return int(round((temp_c - TEMP_REF_C) / TEMP_LSB_C + TEMP_OFFSET_LSB12))


# ---- angle tracking ------------------------------------------------------------------
class AngleTracker:
    """Calibrated φ, continuous across ±180°, with a windowed least-squares velocity.

    After a gap longer than ``reanchor_gap_s`` (or on :meth:`reset`) the angle is
    re-anchored to (-π, π] (a flapping wing's mid-stroke is 0) and the velocity
    window restarts.
    """

    def __init__(self, calibration: SensorCalibration, velocity_window: int = 4,
                 reanchor_gap_s: float = 0.05):
        self.calibration = calibration
        self.velocity_window = max(2, int(velocity_window))
        self.reanchor_gap_s = float(reanchor_gap_s)
        self.reset()

    def reset(self) -> None:
        self._phi = None
        self._t = None
        self._hist = deque(maxlen=self.velocity_window)

    def update(self, t: float, bx_mT: float, by_mT: float):
        """Return (φ, velocity) for a fresh sample; velocity is NaN until two samples."""
        wrapped = float(self.calibration.flap_angle_wrapped(bx_mT, by_mT))
        if self._phi is None or self._t is None or (t - self._t) > self.reanchor_gap_s:
            phi = wrapped
            self._hist.clear()
        else:
            phi = self._phi + float(wrap_angle(wrapped - self._phi))
        self._phi, self._t = phi, t
        self._hist.append((t, phi))
        return phi, self._velocity()

    def _velocity(self) -> float:
        n = len(self._hist)
        if n < 2:
            return float('nan')
        t0 = self._hist[-1][0]
        ts = [t - t0 for t, _ in self._hist]
        ps = [p for _, p in self._hist]
        tm = sum(ts) / n
        pm = sum(ps) / n
        den = sum((t - tm) ** 2 for t in ts)
        if den <= 0:
            return float('nan')
        return sum((t - tm) * (p - pm) for t, p in zip(ts, ps)) / den


# ---- driver core ---------------------------------------------------------------------
@dataclass
class Tle493dSettings:
    """What the driver configures and how it judges faults."""

    address: int = 0x35
    mode: str = 'master_controlled'      # or 'fast'
    trigger: str = 'after_reg05'         # or 'before_msb' (master-controlled only)
    short_range: bool = False
    measure_bz: bool = True
    measure_temperature: bool = True
    conversion_time_s: float = 175e-6    # used for the measurement time stamp
    max_retries: int = 2                 # immediate retries of a failed transfer per poll
    stale_after_failures: int = 10       # consecutive polls without a fresh sample
    stale_timeout_s: float = 0.05        # or no fresh sample for this long
    stuck_frame_limit: int = 8           # repeated frame counters before it is a fault
    reconfigure_after_failures: int = 3  # consecutive failed polls before reset + configure

    def __post_init__(self):
        if self.mode not in ('master_controlled', 'fast'):
            raise ValueError(f"mode must be 'master_controlled' or 'fast', got {self.mode!r}")
        if self.trigger not in ('after_reg05', 'before_msb'):
            raise ValueError(f"trigger must be 'after_reg05' or 'before_msb', got {self.trigger!r}")
        if self.address not in IIC_ADDRESSES:
            raise ValueError(f'address must be one of {[hex(a) for a in IIC_ADDRESSES]}, got {self.address!r}')


@dataclass
class Sample:
    """A fresh, checked measurement."""

    t: float                 # measurement time (clock seconds)
    phi: float               # rad, calibrated, continuous
    velocity: float          # rad/s (NaN until known)
    field_mT: tuple          # (Bx, By, Bz)
    temperature_c: float
    frame_counter: int
    read_t: float            # when the read completed


@dataclass
class Health:
    polls: int = 0
    good_samples: int = 0
    read_errors: int = 0
    nacks: int = 0
    timeouts: int = 0
    bus_errors: int = 0
    retries: int = 0
    parity_errors: int = 0
    invalid_frames: int = 0      # T bit, FF/CF flags, ID mismatch
    conversion_pending: int = 0  # read before the conversion completed (PD0/PD3 clear)
    repeated_frames: int = 0     # same FRM as last time (no new conversion)
    missed_frames: int = 0       # FRM advanced by more than 1
    stuck_frame_faults: int = 0
    resets_detected: int = 0
    reconfigurations: int = 0
    consecutive_failures: int = 0
    stale: bool = True
    stale_events: int = 0
    recoveries: int = 0
    last_good_t: float = float('nan')
    last_error: str = ''
    last_recovery_s: float = float('nan')   # time from going stale to the next fresh sample
    events: list = field(default_factory=list)

    def as_dict(self) -> dict:
        d = dict(self.__dict__)
        d.pop('events', None)
        return d


class ConfigurationError(I2CError):
    """The sensor did not take the configuration (read-back mismatch or bad flags)."""


class Tle493dDriver:
    """Driver core: configure, poll, check, track φ; faults accounted in :attr:`health`.

    ``bus`` is any :class:`~tiltwing_hal.i2c.I2CBus`; ``clock`` has ``now()`` and
    ``sleep(dt)``. Call :meth:`start` once, then :meth:`poll` at the sample rate;
    ``poll`` returns a :class:`Sample` only for a fresh, checked frame and never
    raises for bus faults.
    """

    def __init__(self, bus, settings: Tle493dSettings | None = None,
                 calibration: SensorCalibration | None = None, clock=None,
                 velocity_window: int = 4, max_events: int = 50):
        from .emulated_bus import RealClock
        self.bus = bus
        self.settings = settings or Tle493dSettings()
        self.clock = clock or RealClock()
        self.tracker = AngleTracker(calibration or SensorCalibration(), velocity_window=velocity_window)
        self.health = Health()
        self._max_events = max_events
        self._last_frm = None
        self._same_frm = 0
        self._last_read_end = None
        self._stale_since = None
        self._stuck_reported = False
        self.version = None
        self.configured = False

    # -- helpers ------------------------------------------------------------------------
    @property
    def calibration(self) -> SensorCalibration:
        return self.tracker.calibration

    def set_calibration(self, calibration: SensorCalibration) -> None:
        self.tracker.calibration = calibration
        self.tracker.reset()

    def _event(self, text: str) -> None:
        self.health.events.append((self.clock.now(), text))
        del self.health.events[:-self._max_events]

    def drain_events(self) -> list:
        ev, self.health.events = self.health.events, []
        return ev

    def _iicadr(self) -> int:
        return IIC_ADDRESSES.index(self.settings.address)

    def config_value(self) -> int:
        s = self.settings
        trig = TRIG_AFTER_REG05 if s.trigger == 'after_reg05' else TRIG_BEFORE_MSB
        if s.mode == 'fast':
            trig = TRIG_NONE
        return encode_config(disable_temp=not s.measure_temperature, angle_mode=not s.measure_bz,
                             trigger=trig, short_range=s.short_range)

    def mod1_value(self, mod2: int = 0x00) -> int:
        s = self.settings
        mode = MODE_FAST if s.mode == 'fast' else MODE_MASTER_CONTROLLED
        # CA is not available in fast mode: disable it there (CA bit = 1).
        return encode_mod1(iicadr=self._iicadr(), one_byte_read=True,
                           collision_avoidance=(s.mode != 'fast'), interrupt=False, mode=mode, mod2=mod2)

    def _count_error(self, exc: I2CError) -> None:
        h = self.health
        h.read_errors += 1
        if isinstance(exc, I2CNack):
            h.nacks += 1
        elif isinstance(exc, I2CTimeout):
            h.timeouts += 1
        else:
            h.bus_errors += 1
        h.last_error = f'{type(exc).__name__}: {exc}'

    # -- bring-up -----------------------------------------------------------------------
    def reset(self) -> None:
        """Recovery frames (0xFF) and the general-call reset (0x00), then 30 µs."""
        for _ in range(2):
            try:
                self.bus.read(RECOVERY_ADDRESS, 0)
            except I2CError:
                pass  # nobody answers 0x7F: a NACK here is expected
        for _ in range(2):
            try:
                self.bus.write(GENERAL_CALL, b'')
            except I2CError:
                pass
        self.clock.sleep(RESET_WAIT_S)

    def configure(self) -> None:
        """Write MOD1 (twice, as /INT may disturb the first), then Config+MOD1; verify."""
        mod1 = self.mod1_value()
        cfg = self.config_value()
        for _ in range(2):
            try:
                self.bus.write(self.settings.address, bytes([REG_MOD1, mod1]))
            except I2CError as exc:
                last = exc
            else:
                last = None
        if last is not None:
            raise last
        self.bus.write(self.settings.address, bytes([REG_CONFIG, cfg, mod1]))
        regs = self.bus.read(self.settings.address, REGISTER_COUNT)
        if regs[REG_CONFIG] != cfg or regs[REG_MOD1] != mod1:
            raise ConfigurationError(
                f'read back Config=0x{regs[REG_CONFIG]:02X} MOD1=0x{regs[REG_MOD1]:02X}, '
                f'wrote 0x{cfg:02X} 0x{mod1:02X}')
        mod2 = regs[REG_MOD2]
        if not fuse_parity_ok(mod1, mod2):  # PRD of MOD2 enters FP: redo with the real MOD2
            mod1 = self.mod1_value(mod2)
            self.bus.write(self.settings.address, bytes([REG_MOD1, mod1]))
            regs = self.bus.read(self.settings.address, REGISTER_COUNT)
        diag = regs[REG_DIAG]
        if not (diag & DIAG_FF) or not (diag & DIAG_CF) or (diag & DIAG_T):
            raise ConfigurationError(f'sensor flags after configuration: Diag=0x{diag:02X}')
        self.version = regs[REG_VER]
        self._last_frm = None
        self._same_frm = 0
        self._last_read_end = self.clock.now()
        self.configured = True
        self.health.reconfigurations += 1
        self._event(f'configured: Config=0x{cfg:02X} MOD1=0x{mod1:02X} Ver=0x{self.version:02X}')
        if not (self.settings.mode == 'master_controlled' and self.settings.trigger == 'before_msb'):
            # prime: the frame now in the registers predates the configuration (and in
            # master-controlled mode this read triggers the first conversion). The read-back
            # above may itself have triggered one: let it finish first.
            self.clock.sleep(self.settings.conversion_time_s)
            prime = decode_frame(self.bus.read(self.settings.address, FRAME_BYTES))
            self._last_frm = prime.frame_counter
            self._last_read_end = self.clock.now()

    def start(self) -> bool:
        """Reset and configure; returns False (and accounts the fault) if it failed."""
        try:
            self.reset()
            self.configure()
            return True
        except I2CError as exc:
            self._count_error(exc)
            self.configured = False
            self._event(f'configuration failed: {exc}')
            return False

    # -- polling ------------------------------------------------------------------------
    def _read_frame(self) -> bytes | None:
        s = self.settings
        for attempt in range(1 + max(0, s.max_retries)):
            if attempt:
                self.health.retries += 1
            try:
                return self.bus.read(s.address, FRAME_BYTES)
            except I2CError as exc:
                self._count_error(exc)
        return None

    def _measurement_time(self, read_start: float, read_end: float) -> float:
        s = self.settings
        if s.mode == 'fast':
            return read_start - 0.5 * s.conversion_time_s
        if s.trigger == 'before_msb':
            return read_start + 0.5 * s.conversion_time_s
        prev = self._last_read_end if self._last_read_end is not None else read_start
        return prev + 0.5 * s.conversion_time_s

    def poll(self) -> Sample | None:
        """One read cycle. Returns a fresh checked sample, or None (fault accounted)."""
        h = self.health
        h.polls += 1
        now = self.clock.now()
        if not self.configured:
            if not self.start():
                return self._failed(now, 'not configured')
        s = self.settings
        if s.mode == 'master_controlled' and s.trigger == 'after_reg05' and self._last_read_end is not None:
            # the conversion triggered by the previous read must be done before this read
            wait = self._last_read_end + s.conversion_time_s - self.clock.now()
            if wait > 0:
                self.clock.sleep(wait)
        t0 = self.clock.now()
        raw = self._read_frame()
        t1 = self.clock.now()
        if raw is None:
            return self._failed(t1, 'read failed')
        frame = decode_frame(raw)
        if all(b == 0xFF for b in raw):
            h.resets_detected += 1
            self._event('sensor answers 0xFF frames: reset or lost configuration, reconfiguring')
            self.configured = False
            return self._failed(t1, 'sensor reset detected')
        if not frame.parity_ok:
            h.parity_errors += 1
            h.last_error = f'bus parity error in frame {raw.hex()}'
            return self._failed(t1, 'parity error')
        if frame.test_mode or not frame.fuse_flag_ok or not frame.config_flag_ok \
                or frame.ident != self._iicadr():
            h.invalid_frames += 1
            h.last_error = f'invalid diag/ID in frame {raw.hex()}'
            if frame.test_mode or not frame.fuse_flag_ok or not frame.config_flag_ok:
                h.resets_detected += 1
                self.configured = False
                self._event(f'sensor flags lost (Diag=0x{frame.diag:02X}): reconfiguring')
            return self._failed(t1, 'invalid frame')
        if not frame.conversion_done:
            h.conversion_pending += 1
            self._last_read_end = t1
            return self._failed(t1, 'conversion not complete')
        frm = frame.frame_counter
        if self._last_frm is not None and frm == self._last_frm:
            h.repeated_frames += 1
            self._same_frm += 1
            if self._same_frm >= self.settings.stuck_frame_limit and not self._stuck_reported:
                h.stuck_frame_faults += 1
                self._stuck_reported = True
                h.last_error = f'frame counter stuck at {frm} for {self._same_frm} reads'
                self._event(h.last_error + ': resetting the sensor')
                self.configured = False
            if self.settings.mode == 'master_controlled':
                self._last_read_end = t1
            return self._failed(t1, 'repeated frame')
        if self._last_frm is not None:
            step = (frm - self._last_frm) % 4
            if step > 1:
                h.missed_frames += step - 1
        t_meas = self._measurement_time(t0, t1)
        self._last_frm = frm
        self._same_frm = 0
        self._stuck_reported = False
        self._last_read_end = t1
        bx, by, bz = frame.field_mT(self.settings.short_range)
        phi, vel = self.tracker.update(t_meas, bx, by)
        if h.stale:
            if self._stale_since is not None:
                h.recoveries += 1
                h.last_recovery_s = t1 - self._stale_since
                self._event(f'recovered after {h.last_recovery_s * 1e3:.1f} ms')
            h.stale = False
            self._stale_since = None
        h.good_samples += 1
        h.consecutive_failures = 0
        h.last_good_t = t_meas
        return Sample(t=t_meas, phi=phi, velocity=vel, field_mT=(bx, by, bz),
                      temperature_c=frame.temperature_c, frame_counter=frm, read_t=t1)

    def _failed(self, t: float, why: str):
        h = self.health
        h.consecutive_failures += 1
        s = self.settings
        if h.consecutive_failures >= s.reconfigure_after_failures and self.configured \
                and why in ('read failed', 'parity error', 'invalid frame'):
            self.configured = False  # next poll resets and reconfigures
        self.check_stale(t)
        return None

    def check_stale(self, t: float) -> bool:
        """Update and return the stale decision at time ``t`` (also call it when idle)."""
        h = self.health
        s = self.settings
        age = (t - h.last_good_t) if h.last_good_t == h.last_good_t else float('inf')
        stale = h.consecutive_failures >= s.stale_after_failures or age > s.stale_timeout_s
        if stale and not h.stale:
            h.stale = True
            h.stale_events += 1
            self._stale_since = t
            self.tracker.reset()
            self._event(f'wing marked stale: {h.consecutive_failures} failed polls, '
                        f'last good sample {age * 1e3:.1f} ms ago ({h.last_error})')
        return h.stale

    def sample_age(self, t: float) -> float:
        h = self.health
        return (t - h.last_good_t) if h.last_good_t == h.last_good_t else float('inf')

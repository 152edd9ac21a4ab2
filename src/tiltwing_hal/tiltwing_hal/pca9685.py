"""NXP PCA9685 16-channel 12-bit PWM controller: register map and driver core (no rclpy).

Registers::

    0x00 MODE1: RESTART(7) EXTCLK(6) AI(5) SLEEP(4) SUB1(3) SUB2(2) SUB3(1) ALLCALL(0); reset 0x11
    0x01 MODE2: INVRT(4) OCH(3) OUTDRV(2) OUTNE[1:0]; reset 0x04
    0x02-0x05 SUBADR1-3, ALLCALLADR
    0x06 + 4n  LEDn_ON_L, LEDn_ON_H, LEDn_OFF_L, LEDn_OFF_H  (n = 0..15; bit 4 of _H = full ON / full OFF)
    0xFA-0xFD ALL_LED_ON_L/H, ALL_LED_OFF_L/H
    0xFE PRE_SCALE (writable only while SLEEP = 1; reset 0x1E), 0xFF TestMode

The 12-bit counter runs at ``f_osc / (PRE_SCALE + 1)``; one PWM period is 4096
counts, so ``f_pwm = f_osc / (4096 (PRE_SCALE + 1))`` and the prescale for a
wanted rate is ``round(f_osc / (4096 f_pwm)) - 1`` (3..255). An output goes high
at count ON and low at count OFF: pulse width ``((OFF - ON) mod 4096)`` counts.

The internal oscillator is nominally 25 MHz but the part-to-part spread is
several percent (up to ±5 % seen on boards), so every pulse width scales with
it: the driver takes the *measured* oscillator frequency (``config/``) for both
the prescale and the pulse-to-count conversion.

Sleep/restart: PRE_SCALE is written with SLEEP = 1; after clearing SLEEP the
oscillator needs 500 µs before RESTART may be written (which restarts the PWM
channels that were running before sleep). With AI = 1 one transfer writes a
channel's four registers, and with OCH = 0 (default) outputs change at the STOP
of that transfer, so a pulse width never shows half-written.
"""

from __future__ import annotations

from .i2c import I2CError

MODE1 = 0x00
MODE2 = 0x01
LED0_ON_L = 0x06
ALL_LED_ON_L = 0xFA
ALL_LED_OFF_H = 0xFD
PRE_SCALE = 0xFE

MODE1_RESTART = 0x80
MODE1_EXTCLK = 0x40
MODE1_AI = 0x20
MODE1_SLEEP = 0x10
MODE1_ALLCALL = 0x01
MODE2_INVRT = 0x10
MODE2_OCH = 0x08
MODE2_OUTDRV = 0x04

FULL_BIT = 0x10  # bit 4 of LEDn_ON_H / LEDn_OFF_H
COUNTS = 4096
PRESCALE_MIN = 3
PRESCALE_MAX = 255
NOMINAL_OSC_HZ = 25_000_000.0
OSC_STARTUP_S = 500e-6
DEFAULT_ADDRESS = 0x40
SWRST_DATA = 0x06


def led_base(channel: int) -> int:
    if not 0 <= int(channel) <= 15:
        raise ValueError(f'PCA9685 channel must be 0..15, got {channel!r}')
    return LED0_ON_L + 4 * int(channel)


def prescale_for(pwm_hz: float, osc_hz: float = NOMINAL_OSC_HZ) -> int:
    ps = int(round(osc_hz / (COUNTS * float(pwm_hz)))) - 1
    if not PRESCALE_MIN <= ps <= PRESCALE_MAX:
        raise ValueError(f'{pwm_hz} Hz needs prescale {ps}, outside {PRESCALE_MIN}..{PRESCALE_MAX}')
    return ps


def pwm_frequency(prescale: int, osc_hz: float = NOMINAL_OSC_HZ) -> float:
    return osc_hz / (COUNTS * (int(prescale) + 1))


def oscillator_from_measured_pwm(measured_pwm_hz: float, prescale: int) -> float:
    """Oscillator frequency from a PWM frequency measured on an output (scope, counter)."""
    return float(measured_pwm_hz) * COUNTS * (int(prescale) + 1)


def oscillator_from_measured_pulse(measured_pulse_s: float, counts: int, prescale: int) -> float:
    """Oscillator frequency from the measured width of a pulse of ``counts`` counts."""
    return counts * (int(prescale) + 1) / float(measured_pulse_s)


def channel_bytes(on: int, off: int, full_on: bool = False, full_off: bool = False) -> bytes:
    on &= 0x0FFF
    off &= 0x0FFF
    return bytes([on & 0xFF, (on >> 8) | (FULL_BIT if full_on else 0),
                  off & 0xFF, (off >> 8) | (FULL_BIT if full_off else 0)])


class Pca9685:
    """Driver core. ``osc_hz`` is the measured oscillator frequency."""

    def __init__(self, bus, address: int = DEFAULT_ADDRESS, osc_hz: float = NOMINAL_OSC_HZ,
                 clock=None, totem_pole: bool = True):
        from .emulated_bus import RealClock
        self.bus = bus
        self.address = int(address)
        self.osc_hz = float(osc_hz)
        self.clock = clock or RealClock()
        self.totem_pole = totem_pole
        self.prescale = None
        self.initialised = False

    @property
    def tick_s(self) -> float:
        return (self.prescale + 1) / self.osc_hz

    @property
    def frequency_hz(self) -> float:
        return pwm_frequency(self.prescale, self.osc_hz)

    def _w(self, reg: int, *values: int) -> None:
        self.bus.write(self.address, bytes([reg, *values]))

    def _r(self, reg: int, n: int = 1) -> bytes:
        return self.bus.write_read(self.address, bytes([reg]), n)

    def init(self, pwm_hz: float = 50.0) -> None:
        """Sleep, set the prescale, wake (500 µs), restart; all outputs off. Verified by read-back."""
        self.prescale = prescale_for(pwm_hz, self.osc_hz)
        self._w(MODE1, MODE1_SLEEP | MODE1_AI | MODE1_ALLCALL)     # oscillator off
        self._w(MODE2, MODE2_OUTDRV if self.totem_pole else 0x00)  # OCH = 0: change on STOP
        self._w(ALL_LED_ON_L, *channel_bytes(0, 0, full_off=True))
        self._w(PRE_SCALE, self.prescale)
        self._w(MODE1, MODE1_AI | MODE1_ALLCALL)                    # wake
        self.clock.sleep(OSC_STARTUP_S)
        mode1 = self._r(MODE1)[0]
        if mode1 & MODE1_RESTART:
            self._w(MODE1, MODE1_RESTART | MODE1_AI | MODE1_ALLCALL)
        back = self._r(PRE_SCALE)[0]
        mode1 = self._r(MODE1)[0]
        if back != self.prescale or mode1 & MODE1_SLEEP or not mode1 & MODE1_AI:
            raise I2CError(f'PCA9685 0x{self.address:02X} did not take the set-up '
                           f'(PRE_SCALE 0x{back:02X}, MODE1 0x{mode1:02X})')
        self.initialised = True

    def verify(self) -> bool:
        """True if the chip still runs with our set-up (a supply dip resets it to sleep)."""
        mode1 = self._r(MODE1)[0]
        return (not mode1 & MODE1_SLEEP) and bool(mode1 & MODE1_AI) and self._r(PRE_SCALE)[0] == self.prescale

    def counts_for(self, width_s: float) -> int:
        return int(round(width_s / self.tick_s))

    def set_pulse(self, channel: int, width_s: float) -> int:
        """Set a channel's high time; returns the counts written (0 = full off)."""
        counts = self.counts_for(width_s)
        if counts <= 0:
            data = channel_bytes(0, 0, full_off=True)
        elif counts >= COUNTS:
            data = channel_bytes(0, 0, full_on=True)
        else:
            data = channel_bytes(0, counts)
        self._w(led_base(channel), *data)
        return max(0, min(COUNTS, counts))

    def set_pulses(self, widths_s: dict) -> dict:
        """Several channels; contiguous channels go in one auto-increment transfer."""
        out = {}
        chans = sorted(widths_s)
        i = 0
        while i < len(chans):
            j = i
            while j + 1 < len(chans) and chans[j + 1] == chans[j] + 1:
                j += 1
            payload = b''
            for ch in chans[i:j + 1]:
                counts = self.counts_for(widths_s[ch])
                if counts <= 0:
                    payload += channel_bytes(0, 0, full_off=True)
                elif counts >= COUNTS:
                    payload += channel_bytes(0, 0, full_on=True)
                else:
                    payload += channel_bytes(0, counts)
                out[ch] = max(0, min(COUNTS, counts))
            self.bus.write(self.address, bytes([led_base(chans[i])]) + payload)
            i = j + 1
        return out

    def all_off(self) -> None:
        self._w(ALL_LED_ON_L, *channel_bytes(0, 0, full_off=True))

    def sleep(self) -> None:
        mode1 = self._r(MODE1)[0]
        self._w(MODE1, (mode1 & ~MODE1_RESTART & 0xFF) | MODE1_SLEEP)

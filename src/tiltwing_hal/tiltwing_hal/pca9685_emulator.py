"""Register-level emulator of the NXP PCA9685 behind the I2C bus interface (no rclpy).

Models the register file (256 addresses, reset values), auto-increment (AI)
with the datasheet's roll-over of the LED block, ALL_LED broadcast writes,
PRE_SCALE writable only in sleep, the 500 µs oscillator start-up before RESTART
takes effect, outputs changing at the STOP of a transfer (OCH = 0) or per byte
(OCH = 1), full-ON/full-OFF bits, the ALLCALL address and the general-call
software reset (SWRST, data 0x06).

The chip's oscillator runs at ``osc_true_hz`` (nominal 25 MHz, with the part's
error), so the pulses it *records* are those the registers imply on that
oscillator: ``width = ((OFF - ON) mod 4096) (PRE_SCALE + 1) / osc_true_hz``,
effective from the next PWM period start after the update. ``log`` holds
``(t_effective, channel, width_s, period_s)`` for every change of an output.

Faults: NACK for a count or a time window, power loss (register reset).
"""

from __future__ import annotations

import math

from . import pca9685 as reg
from .emulated_bus import I2CDevice
from .i2c import I2CNack

ALLCALL_ADDRESS = 0x70
LED_LAST = 0x45


class Pca9685Emulator(I2CDevice):
    def __init__(self, address: int = reg.DEFAULT_ADDRESS, osc_true_hz: float = reg.NOMINAL_OSC_HZ,
                 max_log: int = 100_000):
        self.address = int(address)
        self.osc_true_hz = float(osc_true_hz)
        self.max_log = int(max_log)
        self.log = []
        self.nack_count = 0
        self.nack_from = -math.inf
        self.nack_until = -math.inf
        self.transfers = 0
        self.early_restart_writes = 0
        self.prescale_writes_ignored = 0
        self.power_on(0.0)

    # -- state -------------------------------------------------------------------------
    def power_on(self, t: float = 0.0) -> None:
        self.regs = bytearray(256)
        self.regs[reg.MODE1] = reg.MODE1_SLEEP | reg.MODE1_ALLCALL
        self.regs[reg.MODE2] = reg.MODE2_OUTDRV
        self.regs[0x02], self.regs[0x03], self.regs[0x04] = 0xE2, 0xE4, 0xE8
        self.regs[0x05] = 0xE0
        for ch in range(16):
            self.regs[reg.led_base(ch) + 3] = reg.FULL_BIT  # LEDn full OFF
        self.regs[reg.ALL_LED_OFF_H] = reg.FULL_BIT
        self.regs[reg.PRE_SCALE] = 0x1E
        self.osc_on_since = None      # oscillator start time (None while sleeping)
        self.running = [False] * 16   # PWM channel active (cleared by sleep until restart)
        self._was_running = False
        self._effective = [0.0] * 16
        self._pointer = 0
        self._publish_all(t)

    def power_loss(self, t: float = 0.0) -> None:
        """Fault injection: supply dip, the chip comes back with reset values."""
        self.power_on(t)

    @property
    def sleeping(self) -> bool:
        return bool(self.regs[reg.MODE1] & reg.MODE1_SLEEP)

    @property
    def prescale(self) -> int:
        return self.regs[reg.PRE_SCALE]

    def period_s(self) -> float:
        return reg.COUNTS * (self.prescale + 1) / self.osc_true_hz

    def frequency_hz(self) -> float:
        return 1.0 / self.period_s()

    def counts(self, channel: int):
        b = reg.led_base(channel)
        r = self.regs
        on = r[b] | ((r[b + 1] & 0x0F) << 8)
        off = r[b + 2] | ((r[b + 3] & 0x0F) << 8)
        return on, off, bool(r[b + 1] & reg.FULL_BIT), bool(r[b + 3] & reg.FULL_BIT)

    def width_s(self, channel: int) -> float:
        """Current high time of a channel's output (0 while asleep or off)."""
        if self.sleeping or self.osc_on_since is None or not self.running[channel]:
            return 0.0
        on, off, full_on, full_off = self.counts(channel)
        if full_off:
            return 0.0
        if full_on:
            return self.period_s()
        return ((off - on) % reg.COUNTS) * (self.prescale + 1) / self.osc_true_hz

    def width_us(self, channel: int) -> float:
        return self.width_s(channel) * 1e6

    def _publish(self, channel: int, t: float) -> None:
        w = self.width_s(channel)
        if w != self._effective[channel]:
            self._effective[channel] = w
            period = self.period_s()
            t_eff = t
            if self.osc_on_since is not None:
                k = math.ceil((t - self.osc_on_since) / period)
                t_eff = self.osc_on_since + max(k, 0) * period
            self.log.append((t_eff, channel, w, period))
            del self.log[:-self.max_log]

    def _publish_all(self, t: float) -> None:
        for ch in range(16):
            self._publish(ch, t)

    # -- register writes ---------------------------------------------------------------
    def _write_reg(self, addr: int, value: int, t: float) -> None:
        r = self.regs
        if addr == reg.MODE1:
            old = r[reg.MODE1]
            new = value & 0xFF
            # RESTART: writing 1 clears it and restarts the channels (once the oscillator is up)
            restart_req = bool(new & reg.MODE1_RESTART)
            new &= ~reg.MODE1_RESTART & 0xFF
            keep_restart = old & reg.MODE1_RESTART
            if (old & reg.MODE1_SLEEP) and not (new & reg.MODE1_SLEEP):
                self.osc_on_since = t
            if not (old & reg.MODE1_SLEEP) and (new & reg.MODE1_SLEEP):
                self.osc_on_since = None
                if any(self.running):
                    keep_restart = reg.MODE1_RESTART
                    self._was_running = True
                self.running = [False] * 16
            if restart_req and keep_restart:
                if self.osc_on_since is not None and t - self.osc_on_since >= reg.OSC_STARTUP_S:
                    keep_restart = 0
                    if self._was_running:
                        self.running = [True] * 16
                        self._was_running = False
                else:
                    self.early_restart_writes += 1
            r[reg.MODE1] = new | keep_restart
        elif addr == reg.PRE_SCALE:
            if r[reg.MODE1] & reg.MODE1_SLEEP:
                r[reg.PRE_SCALE] = max(reg.PRESCALE_MIN, value)
            else:
                self.prescale_writes_ignored += 1
        elif reg.LED0_ON_L <= addr <= LED_LAST:
            r[addr] = value
            ch = (addr - reg.LED0_ON_L) // 4
            if not self.sleeping:
                self.running[ch] = True
        elif reg.ALL_LED_ON_L <= addr <= reg.ALL_LED_OFF_H:
            r[addr] = value
            k = addr - reg.ALL_LED_ON_L
            for ch in range(16):
                r[reg.led_base(ch) + k] = value
                if not self.sleeping:
                    self.running[ch] = True
        elif addr == 0xFF:
            pass  # TestMode: ignored
        else:
            r[addr] = value

    def _next_pointer(self, ptr: int) -> int:
        if not self.regs[reg.MODE1] & reg.MODE1_AI:
            return ptr
        if ptr == LED_LAST:
            return 0x00
        if ptr == 0xFF:
            return 0x00
        return (ptr + 1) & 0xFF

    # -- bus interface -----------------------------------------------------------------
    def answers(self, addr: int) -> bool:
        if addr == self.address:
            return True
        return addr == ALLCALL_ADDRESS and bool(self.regs[reg.MODE1] & reg.MODE1_ALLCALL)

    def _faults(self, t: float) -> None:
        if self.nack_count > 0:
            self.nack_count -= 1
            raise I2CNack(f'PCA9685 0x{self.address:02X}: injected NACK')
        if self.nack_from <= t < self.nack_until:
            raise I2CNack(f'PCA9685 0x{self.address:02X}: injected NACK (window)')

    def on_write(self, data: bytes, t: float, duration: float) -> None:
        self._faults(t)
        self.transfers += 1
        if not data:
            return
        ptr = data[0]
        och_ack = bool(self.regs[reg.MODE2] & reg.MODE2_OCH)
        n = len(data) - 1
        for i, b in enumerate(data[1:]):
            tb = t + duration * (i + 2) / (n + 2)
            self._write_reg(ptr, b, tb)
            if och_ack:
                self._publish_all(tb)
            ptr = self._next_pointer(ptr)
        self._pointer = ptr
        self._publish_all(t + duration)  # OCH = 0: outputs change on STOP

    def on_read(self, n: int, t: float, duration: float):
        self._faults(t)
        self.transfers += 1
        out = bytearray()
        ptr = self._pointer
        for _ in range(n):
            out.append(self.regs[ptr])
            ptr = self._next_pointer(ptr)
        self._pointer = ptr
        return bytes(out), 0.0

    def on_write_read(self, data: bytes, n: int, t: float, duration: float):
        self._faults(t)
        if data:
            self._pointer = data[0]
        self.transfers += 1
        out = bytearray()
        ptr = self._pointer
        for _ in range(n):
            out.append(self.regs[ptr])
            ptr = self._next_pointer(ptr)
        self._pointer = ptr
        return bytes(out), 0.0

    def on_general_call(self, data: bytes, t: float) -> bool:
        if data[:1] == bytes([reg.SWRST_DATA]):
            self.power_on(t)
            return True
        return False

    # -- fault injection -----------------------------------------------------------------
    def inject_nack(self, count: int = 1) -> None:
        self.nack_count += int(count)

    def inject_nack_window(self, t_start: float, duration_s: float) -> None:
        self.nack_from, self.nack_until = t_start, t_start + duration_s

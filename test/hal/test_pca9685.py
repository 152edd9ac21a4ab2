"""PCA9685 driver against the register-level emulator, and oscillator calibration."""

import pytest

from tiltwing_hal import pca9685 as reg
from tiltwing_hal.emulated_bus import EmulatedBus, VirtualClock
from tiltwing_hal.i2c import I2CNack
from tiltwing_hal.pca9685 import Pca9685, oscillator_from_measured_pulse, oscillator_from_measured_pwm
from tiltwing_hal.pca9685_emulator import Pca9685Emulator


def rig(osc_true_hz=25e6, osc_hz=25e6):
    clock = VirtualClock()
    emu = Pca9685Emulator(osc_true_hz=osc_true_hz)
    bus = EmulatedBus([emu], clock=clock, clock_hz=400e3)
    drv = Pca9685(bus, osc_hz=osc_hz, clock=clock)
    return clock, emu, bus, drv


def test_prescale_formula():
    assert reg.prescale_for(50.0) == 121          # round(25e6 / (4096 * 50)) - 1
    assert reg.prescale_for(200.0) == 30
    assert reg.prescale_for(1526.0) == 3
    assert reg.pwm_frequency(121) == pytest.approx(25e6 / 4096 / 122)
    with pytest.raises(ValueError):
        reg.prescale_for(2000.0)
    with pytest.raises(ValueError):
        reg.prescale_for(20.0)


def test_power_up_registers_and_init_sequence():
    clock, emu, bus, drv = rig()
    assert emu.regs[reg.MODE1] == 0x11 and emu.regs[reg.MODE2] == 0x04 and emu.prescale == 0x1E
    assert all(emu.width_s(ch) == 0.0 for ch in range(16))
    drv.init(50.0)
    assert emu.prescale == 121 and not emu.sleeping
    assert emu.regs[reg.MODE1] & reg.MODE1_AI
    assert emu.prescale_writes_ignored == 0 and emu.early_restart_writes == 0
    assert emu.frequency_hz() == pytest.approx(50.0, rel=0.01)


def test_prescale_ignored_unless_asleep():
    clock, emu, bus, drv = rig()
    drv.init(50.0)
    bus.write(0x40, bytes([reg.PRE_SCALE, 30]))
    assert emu.prescale == 121 and emu.prescale_writes_ignored == 1


def test_pulse_widths_recorded_with_register_timing():
    clock, emu, bus, drv = rig()
    drv.init(50.0)
    counts = drv.set_pulse(0, 1500e-6)
    assert counts == round(1500e-6 / (122 / 25e6))
    assert emu.width_us(0) == pytest.approx(counts * 122 / 25e6 * 1e6)
    assert abs(emu.width_us(0) - 1500.0) <= 0.5 * 122 / 25e6 * 1e6
    on, off, full_on, full_off = emu.counts(0)
    assert (on, off, full_on, full_off) == (0, counts, False, False)
    # one auto-increment transfer for contiguous channels
    n0 = emu.transfers
    drv.set_pulses({1: 1000e-6, 2: 2000e-6, 3: 1200e-6, 7: 1800e-6})
    assert emu.transfers - n0 == 2
    assert emu.width_us(2) == pytest.approx(2000.0, abs=5.0)
    t_eff, ch, w, period = emu.log[-1]
    assert ch == 7 and period == pytest.approx(0.02, rel=0.01)
    # changes take effect at a PWM period boundary
    assert (t_eff - emu.osc_on_since) / period == pytest.approx(round((t_eff - emu.osc_on_since) / period))
    drv.set_pulse(0, 0.0)
    assert emu.width_s(0) == 0.0 and emu.counts(0)[3]
    drv.all_off()
    assert all(emu.width_s(ch) == 0.0 for ch in range(16))


def test_oscillator_error_shows_in_pulses_and_calibration_removes_it():
    true_osc = 25e6 * 1.04  # a part 4 % fast
    clock, emu, bus, drv = rig(osc_true_hz=true_osc, osc_hz=25e6)
    drv.init(50.0)
    drv.set_pulse(0, 1500e-6)
    assert emu.width_us(0) == pytest.approx(1500.0 / 1.04, rel=0.002)   # 58 µs short
    # calibrate: measure the output frequency (what a counter shows), compute the oscillator
    measured = emu.frequency_hz()
    osc = oscillator_from_measured_pwm(measured, drv.prescale)
    assert osc == pytest.approx(true_osc, rel=1e-9)
    # or from the width of a known-count pulse
    assert oscillator_from_measured_pulse(emu.width_s(0), emu.counts(0)[1], drv.prescale) == pytest.approx(true_osc)
    clock2, emu2, bus2, drv2 = rig(osc_true_hz=true_osc, osc_hz=osc)
    drv2.init(50.0)
    drv2.set_pulse(0, 1500e-6)
    assert abs(emu2.width_us(0) - 1500.0) <= 0.5 * drv2.tick_s * 1e6 + 1e-6
    assert emu2.frequency_hz() == pytest.approx(50.0, rel=0.005)


def test_sleep_and_restart():
    clock, emu, bus, drv = rig()
    drv.init(50.0)
    drv.set_pulse(4, 1500e-6)
    drv.sleep()
    assert emu.width_s(4) == 0.0 and emu.regs[reg.MODE1] & reg.MODE1_RESTART
    # waking without waiting 500 µs: the restart is refused
    bus.write(0x40, bytes([reg.MODE1, reg.MODE1_AI]))
    bus.write(0x40, bytes([reg.MODE1, reg.MODE1_RESTART | reg.MODE1_AI]))
    assert emu.early_restart_writes == 1 and emu.width_s(4) == 0.0
    clock.advance(600e-6)
    bus.write(0x40, bytes([reg.MODE1, reg.MODE1_RESTART | reg.MODE1_AI]))
    assert emu.width_us(4) == pytest.approx(1500.0, abs=5.0)
    assert not emu.regs[reg.MODE1] & reg.MODE1_RESTART


def test_software_reset_and_nack():
    clock, emu, bus, drv = rig()
    drv.init(50.0)
    drv.set_pulse(0, 1500e-6)
    bus.write(0x00, bytes([reg.SWRST_DATA]))
    assert emu.sleeping and emu.width_s(0) == 0.0 and emu.prescale == 0x1E
    emu.inject_nack(1)
    with pytest.raises(I2CNack):
        drv.set_pulse(0, 1500e-6)
    drv.init(50.0)
    drv.set_pulse(0, 1500e-6)
    assert emu.width_us(0) == pytest.approx(1500.0, abs=5.0)


def test_output_change_on_ack_glitches_per_byte():
    # OCH = 1 updates per byte: the emulator shows the intermediate widths (why OCH = 0 is used)
    clock, emu, bus, drv = rig()
    drv.init(50.0)
    drv.set_pulse(0, 1000e-6)
    bus.write(0x40, bytes([reg.MODE2, reg.MODE2_OUTDRV | reg.MODE2_OCH]))
    n = len(emu.log)
    drv.set_pulse(0, 2000e-6)
    widths = [w * 1e6 for (_, ch, w, _) in emu.log[n:] if ch == 0]
    assert widths[-1] == pytest.approx(2000.0, abs=5.0)
    assert any(abs(w - 1000.0) > 10 and abs(w - 2000.0) > 10 for w in widths)  # a half-written value
    # with OCH = 0 (the driver's setting) only the final value is ever seen
    bus.write(0x40, bytes([reg.MODE2, reg.MODE2_OUTDRV]))
    n = len(emu.log)
    drv.set_pulse(0, 1000e-6)
    assert [round(w * 1e6) for (_, ch, w, _) in emu.log[n:] if ch == 0] == [round(emu.width_us(0))]


def test_verify_detects_a_chip_reset():
    clock, emu, bus, drv = rig()
    drv.init(50.0)
    drv.set_pulse(0, 1500e-6)
    assert drv.verify()
    emu.power_loss(clock.now())
    assert not drv.verify() and emu.width_s(0) == 0.0
    drv.init(50.0)
    drv.set_pulse(0, 1500e-6)
    assert drv.verify() and emu.width_us(0) == pytest.approx(1500.0, abs=5.0)

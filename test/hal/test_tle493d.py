"""TLE493D-A2B6: register decoding, parity, emulator protocol, driver faults."""

import math

import pytest

from hal.hal_testutil import angle_diff, run, sensor_rig
from tiltwing_hal import tle493d as reg
from tiltwing_hal.calibration import SensorCalibration
from tiltwing_hal.emulated_bus import EmulatedBus, VirtualClock
from tiltwing_hal.i2c import I2CBusError, I2CNack, transfer_clocks
from tiltwing_hal.tle493d import Tle493dSettings, decode_frame
from tiltwing_hal.tle493d_emulator import Tle493dEmulator, flapping, hold, spin


def ones(b):
    return bin(b).count('1')


# ---- decoding of known frames -------------------------------------------------------
def test_decode_known_frame():
    # Bx = 0x123, By = -1, Bz = -2048, T = 25 °C (raw12 1180 -> 10 bits 295), ID 0,
    # Diag: FF CF PD3 PD0, FRM = 2; P makes regs 0..5 + P odd (22 ones -> P = 1).
    regs = [0x12, 0xFF, 0x80, 0x49, 0x3F, 0xC0]
    assert sum(ones(b) for b in regs) == 22
    frame = decode_frame(bytes(regs + [0xEE]))
    assert (frame.bx, frame.by, frame.bz) == (0x123, -1, -2048)
    assert frame.temp12 == 1180 and frame.temperature_c == pytest.approx(25.0)
    assert frame.frame_counter == 2 and frame.ident == 0
    assert frame.parity_ok and frame.fuse_flag_ok and frame.config_flag_ok
    assert frame.conversion_done and not frame.test_mode
    bx, by, bz = frame.field_mT()
    assert bx == pytest.approx(291 / 7.7) and by == pytest.approx(-1 / 7.7)
    assert frame.field_mT(short_range=True)[0] == pytest.approx(291 / 15.4)
    # P cleared: parity error; one data bit flipped: parity error
    assert not decode_frame(bytes(regs + [0x6E])).parity_ok
    assert not decode_frame(bytes([0x13] + regs[1:] + [0xEE])).parity_ok


def test_decode_nibble_layout():
    # Bx LSBs in reg4[7:4], By LSBs in reg4[3:0], Bz LSBs in reg5[3:0], temp LSBs in reg5[7:6]
    f = decode_frame(bytes([0x00, 0x00, 0x00, 0x00, 0xA5, 0x1C, 0x00]))
    assert f.bx == 0xA and f.by == 0x5 and f.bz == 0xC and f.ident == 1 and f.temp12 == 0
    f = decode_frame(bytes([0x7F, 0x80, 0x00, 0x80, 0xF0, 0x40, 0x00]))
    assert f.bx == 2047 and f.by == -2048 and f.temp12 == sign10x4(0x80 << 2 | 1)


def sign10x4(v):
    v &= 0x3FF
    return (v - 0x400 if v & 0x200 else v) * 4


def test_encode_decode_roundtrip():
    for bx, by, bz in [(0, 0, 0), (2047, -2048, 1), (-1, 5, -300), (1234, -777, 42)]:
        raw = reg.encode_frame(bx, by, bz, 1180, 2, reg.DIAG_FF | reg.DIAG_CF | 3)
        f = decode_frame(raw)
        assert (f.bx, f.by, f.bz, f.ident, f.frame_counter) == (bx, by, bz, 2, 3)
        assert f.parity_ok


def test_config_and_mod1_parity_values():
    # Config: ADC trigger after reg 05, everything measured, CP even -> 0b0010_0001
    assert reg.encode_config(trigger=reg.TRIG_AFTER_REG05) == 0x21
    assert reg.config_parity_ok(0x21) and not reg.config_parity_ok(0x20)
    # MOD1: FP, address A3, 1-byte read, CA off, INT off, master controlled -> 0b1111_1101
    mod1 = reg.encode_mod1(iicadr=3, one_byte_read=True, collision_avoidance=False,
                           interrupt=False, mode=reg.MODE_MASTER_CONTROLLED)
    assert mod1 == 0xFD
    assert reg.fuse_parity_ok(0xFD, 0x00)
    # PRD of MOD2 takes part in FP
    assert not reg.fuse_parity_ok(0xFD, reg.MOD2_PRD)
    for v in range(256):
        m = reg.encode_mod1(iicadr=v & 3, one_byte_read=bool(v & 4), collision_avoidance=bool(v & 8),
                            interrupt=bool(v & 16), mode=(v >> 5) & 3, mod2=v & 0x80)
        assert ones(m) + (1 if v & 0x80 else 0) & 1 == 1
        c = reg.encode_config(disable_temp=bool(v & 1), angle_mode=bool(v & 2), trigger=(v >> 2) & 3,
                              short_range=bool(v & 16), tl_mag=(v >> 5) & 3)
        assert ones(c) % 2 == 0


def test_seven_byte_read_is_74_clocks():
    assert transfer_clocks(read_bytes=7) == 74
    assert 400e3 / 74 == pytest.approx(5405, rel=1e-3)


# ---- emulator protocol ---------------------------------------------------------------
def test_emulator_power_up_two_byte_protocol_and_reset():
    clock = VirtualClock()
    emu = Tle493dEmulator()
    bus = EmulatedBus([emu], clock=clock)
    assert bus.read(0x35, 7) == b'\xff' * 7           # 2-byte protocol: bare read is 0xFF
    regs = bus.write_read(0x35, bytes([0x10]), 2)      # with a register address it answers
    assert regs == bytes([0x00, 0x00])
    with pytest.raises(I2CNack):
        bus.read(0x22, 1)                              # nobody at A1
    # configure: 1-byte protocol, master controlled
    mod1 = reg.encode_mod1(mode=reg.MODE_MASTER_CONTROLLED)
    bus.write(0x35, bytes([0x10, reg.encode_config(), mod1]))
    regs = bus.read(0x35, reg.REGISTER_COUNT)
    assert regs[0x10] == 0x21 and regs[0x11] == mod1
    assert regs[6] & reg.DIAG_FF and regs[6] & reg.DIAG_CF
    # general call resets: back to the 2-byte protocol
    bus.write(0x00, b'')
    assert bus.read(0x35, 7) == b'\xff' * 7


def test_emulator_bad_parity_config_blocks_conversions():
    clock = VirtualClock()
    emu = Tle493dEmulator(trajectory=hold(0.3))
    bus = EmulatedBus([emu], clock=clock)
    good = reg.encode_mod1(mode=reg.MODE_MASTER_CONTROLLED)
    bus.write(0x35, bytes([0x10, 0x20, good]))  # CP wrong
    for _ in range(5):
        f = decode_frame(bus.read(0x35, 7))
        clock.advance(1e-3)
    assert not f.config_flag_ok and emu.conversions == 0


def test_emulator_address_change_follows_iicadr():
    clock = VirtualClock()
    emu = Tle493dEmulator()
    bus = EmulatedBus([emu], clock=clock)
    bus.write(0x35, bytes([0x11, reg.encode_mod1(iicadr=1)]))
    assert emu.address == 0x22
    assert bus.read(0x22, 7)[5] >> 4 & 3 == 1   # ID bits follow the address


def test_int_pulse_collides_in_fast_mode_with_int_enabled():
    clock = VirtualClock()
    emu = Tle493dEmulator(trajectory=flapping(10))
    bus = EmulatedBus([emu], clock=clock, clock_hz=400e3)
    bus.write(0x35, bytes([0x10, reg.encode_config(trigger=0),
                           reg.encode_mod1(mode=reg.MODE_FAST, interrupt=True, collision_avoidance=False)]))
    errors = 0
    for _ in range(200):
        try:
            bus.read(0x35, 7)
        except I2CBusError:
            errors += 1
        clock.advance(3e-4)
    assert errors > 0 and emu.collisions == errors and emu.int_pulses > 0


# ---- driver --------------------------------------------------------------------------
def test_driver_configures_master_controlled_and_tracks_truth():
    clock, emu, bus, drv = sensor_rig(flapping(10.0), noise_mT=0.05)
    assert drv.start()
    assert emu.one_byte_read and emu.mode == reg.MODE_MASTER_CONTROLLED and not emu.interrupt_enabled
    assert emu.trigger == reg.TRIG_AFTER_REG05
    samples = [s for s in run(drv, clock, 1000) if s is not None]
    assert len(samples) >= 995
    err = max(abs(angle_diff(s.phi, emu.truth_phi(s.t))) for s in samples)
    assert err < math.radians(0.5)
    assert drv.health.read_errors == 0 and not drv.health.stale
    assert all(s.t <= s.read_t for s in samples)
    # the stamp is the measurement time, which is before the read that fetched it
    assert samples[-1].temperature_c == pytest.approx(25.0, abs=0.5)


def test_driver_zero_offset_and_direction_sign():
    # a right-wing sensor mounted mirrored: the magnet turns the other way
    clock, emu, bus, drv = sensor_rig(flapping(5.0), direction=-1, mount_offset_rad=math.radians(-170))
    drv.start()
    samples = [s for s in run(drv, clock, 400) if s is not None]
    assert max(abs(s.phi - emu.truth_phi(s.t)) for s in samples) < math.radians(0.5)
    # with the wrong sign the stroke is mirrored
    cal = SensorCalibration(zero_offset_rad=math.radians(-170), direction=+1)
    drv.set_calibration(cal)
    samples = [s for s in run(drv, clock, 200) if s is not None]
    assert max(abs(s.phi - emu.truth_phi(s.t)) for s in samples) > math.radians(30)


def test_unwrap_continuous_across_180_and_velocity():
    rate = 2 * math.pi * 2.0  # two turns per second
    clock, emu, bus, drv = sensor_rig(spin(rate, phi0=math.radians(170)), mount_offset_rad=0.0)
    drv.start()
    samples = [s for s in run(drv, clock, 1500) if s is not None]
    phis = [s.phi for s in samples]
    steps = [b - a for a, b in zip(phis, phis[1:])]
    assert max(abs(d) for d in steps) < math.radians(5)      # no 360° jumps
    assert phis[-1] - phis[0] > 2 * math.pi * 2.5              # several turns, unwrapped
    assert abs(samples[-1].phi - emu.truth_phi(samples[-1].t)) < math.radians(0.5)
    vel = [s.velocity for s in samples[10:]]
    assert sum(vel) / len(vel) == pytest.approx(rate, rel=0.01)
    assert all(abs(v - rate) < 0.1 * rate for v in vel)   # 12-bit quantisation over a 3 ms window


def test_fast_mode_frame_counter_separates_new_from_repeated():
    settings = Tle493dSettings(mode='fast', conversion_time_s=500e-6)
    clock, emu, bus, drv = sensor_rig(flapping(10.0), settings=settings, conversion_time_s=500e-6)
    drv.start()
    assert emu.mode == reg.MODE_FAST and not emu.interrupt_enabled
    out = run(drv, clock, 1000, period_s=200e-6)   # polling faster than the sensor converts
    fresh = [s for s in out if s is not None]
    assert drv.health.repeated_frames > 0
    assert 300 <= len(fresh) <= 420                 # ~ one per 500 µs conversion
    assert len({(s.t, s.frame_counter) for s in fresh}) == len(fresh)
    # the frame is up to one update period old when read: stamp uncertainty ±T/2
    err = max(abs(angle_diff(s.phi, emu.truth_phi(s.t))) for s in fresh)
    assert err < math.radians(2.0)


def test_nack_burst_is_retried_and_counted():
    clock, emu, bus, drv = sensor_rig()
    drv.start()
    run(drv, clock, 10)
    emu.inject_nack(2)  # fewer than 1 + max_retries: the same poll succeeds
    s = drv.poll()
    assert s is not None
    assert drv.health.nacks == 2 and drv.health.retries == 2 and drv.health.read_errors == 2


def test_nack_window_marks_stale_then_recovers():
    clock, emu, bus, drv = sensor_rig()
    drv.start()
    run(drv, clock, 50)
    emu.inject_nack_window(clock.now(), 0.1)
    during = run(drv, clock, 100)
    assert all(s is None for s in during)          # nothing published while failing
    assert drv.health.stale and drv.health.stale_events == 1 and drv.health.nacks > 0
    after = run(drv, clock, 20)
    assert drv.health.recoveries == 1 and not drv.health.stale
    first_ok = next(i for i, s in enumerate(after) if s is not None)
    assert first_ok <= 3
    assert drv.health.last_recovery_s < 0.15


def test_timeout_is_counted():
    clock, emu, bus, drv = sensor_rig()
    drv.start()
    run(drv, clock, 5)
    emu.inject_timeout(1)
    assert drv.poll() is not None
    assert drv.health.timeouts == 1


def test_parity_error_drops_the_sample():
    clock, emu, bus, drv = sensor_rig()
    drv.start()
    run(drv, clock, 10)
    good = drv.health.good_samples
    emu.inject_parity_error(1)
    assert drv.poll() is None
    assert drv.health.parity_errors == 1 and drv.health.good_samples == good
    assert run(drv, clock, 3)[-1] is not None


def test_stuck_frame_counter_never_published_and_goes_stale():
    clock, emu, bus, drv = sensor_rig()
    drv.start()
    run(drv, clock, 20)
    emu.stick_frame_counter(True)
    out = run(drv, clock, 100)
    assert all(s is None for s in out)
    h = drv.health
    assert h.repeated_frames >= Tle493dSettings().stuck_frame_limit
    assert h.stuck_frame_faults >= 1 and h.stale
    emu.stick_frame_counter(False)
    out = run(drv, clock, 30)
    assert any(s is not None for s in out) and not drv.health.stale


def test_sensor_reset_mid_run_detected_and_reconfigured():
    clock, emu, bus, drv = sensor_rig()
    drv.start()
    run(drv, clock, 20)
    emu.reset(clock.now())
    out = run(drv, clock, 20)
    assert drv.health.resets_detected >= 1
    assert drv.health.reconfigurations >= 2
    assert emu.one_byte_read and emu.mode == reg.MODE_MASTER_CONTROLLED
    assert out[0] is None and any(s is not None for s in out[1:5])
    good = [s for s in out if s is not None]
    assert max(abs(angle_diff(s.phi, emu.truth_phi(s.t))) for s in good) < math.radians(0.5)


def test_stale_by_age_when_not_polled_successfully():
    clock, emu, bus, drv = sensor_rig()
    drv.start()
    run(drv, clock, 5)
    clock.advance(0.2)
    assert drv.check_stale(clock.now())
    assert drv.sample_age(clock.now()) > 0.19


def test_settings_validation():
    with pytest.raises(ValueError):
        Tle493dSettings(mode='turbo')
    with pytest.raises(ValueError):
        Tle493dSettings(address=0x36)

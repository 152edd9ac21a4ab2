#!/usr/bin/env python3
"""Benchmark of tiltwing_hal on the emulators: prints measured figures, asserts nothing.

    source scripts/setup.sh && python bench/bench_hal.py [--seconds 8] [--quick]

1. I2C bus limit for one 7-byte TLE493D frame read (74 SCL clocks) at 400 kHz and 1 MHz.
2. Driver core alone (no ROS), emulated bus with wire timing: the fastest sustained
   read rate in Python, and at 1 kHz the sample-interval jitter.
3. Both wing_angle_sensor nodes as processes (emulated sensors, wire-timed bus): the
   achieved read-and-publish rate per wing and its jitter, from the measurement stamps
   of the received wings/joint_states, for several settings.
4. Recovery from a NACK burst: time from the end of the fault to the next fresh sample.
5. Angle error on the emulated sensor with realistic offset/scale/misalignment, before and
   after the ellipse calibration, over a full turn and over a flapping run.
6. PCA9685 pulse error with the nominal vs the measured oscillator.

Every ROS process runs in a private ROS_DOMAIN_ID with loopback-only discovery and is
ended by the bench.
"""

import argparse
import math
import os
import statistics
import sys
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'src' / 'tiltwing_hal'))

from tiltwing_hal.calibration import SensorCalibration, calibrate  # noqa: E402
from tiltwing_hal.emulated_bus import EmulatedBus, RealClock, VirtualClock  # noqa: E402
from tiltwing_hal.i2c import transfer_clocks  # noqa: E402
from tiltwing_hal.pca9685 import Pca9685, oscillator_from_measured_pwm  # noqa: E402
from tiltwing_hal.pca9685_emulator import Pca9685Emulator  # noqa: E402
from tiltwing_hal.tle493d import FRAME_BYTES, Tle493dDriver, Tle493dSettings  # noqa: E402
from tiltwing_hal.tle493d_emulator import Tle493dEmulator, flapping, preset, spin  # noqa: E402


def pct(values, q):
    v = sorted(values)
    return v[min(len(v) - 1, int(q * len(v)))] if v else float('nan')


def jitter_stats(stamps, period):
    iv = np.diff(np.asarray(stamps))
    dev = np.abs(iv - period)
    return {'n': len(stamps), 'rate_hz': (len(stamps) - 1) / (stamps[-1] - stamps[0]) if len(stamps) > 1 else 0,
            'p50_us': float(np.percentile(dev, 50) * 1e6), 'p99_us': float(np.percentile(dev, 99) * 1e6),
            'max_us': float(dev.max() * 1e6), 'gaps_over_2T': int(np.sum(iv > 2 * period))}


def section(title):
    print(f'\n== {title} ' + '=' * max(0, 70 - len(title)))


# ---- 1 ---------------------------------------------------------------------------------
def bus_limits():
    section('1. I2C limit for one TLE493D frame (7-byte read)')
    clocks = transfer_clocks(read_bytes=FRAME_BYTES)
    print(f'clocks per frame read: {clocks} (START + address + 7 data bytes with ACKs + STOP)')
    for hz in (400e3, 1e6):
        print(f'  {hz / 1e3:6.0f} kHz: {hz / clocks:7.0f} frames/s on one bus, {hz / clocks / 2:7.0f} per wing '
              f'with both wings on one bus; {clocks / hz * 1e6:5.1f} µs per read')


# ---- 2 ---------------------------------------------------------------------------------
def core_loop(seconds):
    section('2. driver core alone (no ROS), emulated sensor, wire-timed bus')
    for clock_hz in (400e3, 1e6):
        clk = RealClock()
        emu = Tle493dEmulator(trajectory=flapping(10.0), **preset('left'))
        bus = EmulatedBus([emu], clock=clk, clock_hz=clock_hz, realtime=True)
        drv = Tle493dDriver(bus, Tle493dSettings(), clock=clk)
        drv.start()
        n, t_end, t0 = 0, clk.now() + min(2.0, seconds), clk.now()
        while clk.now() < t_end:
            if drv.poll() is not None:
                n += 1
        rate = n / (clk.now() - t0)
        print(f'  {clock_hz / 1e3:5.0f} kHz, polling flat out: {rate:7.0f} fresh samples/s '
              f'(repeated/pending frames: {drv.health.conversion_pending + drv.health.repeated_frames}; '
              f'the emulated conversion takes {emu.conversion_time_s * 1e6:.0f} µs)')
    # 1 kHz schedule, as the node does it
    clk = RealClock()
    emu = Tle493dEmulator(trajectory=flapping(10.0), **preset('left'))
    bus = EmulatedBus([emu], clock=clk, clock_hz=1e6, realtime=True)
    drv = Tle493dDriver(bus, Tle493dSettings(), clock=clk)
    drv.start()
    stamps, period = [], 1e-3
    next_t = clk.now()
    t_end = next_t + min(3.0, seconds)
    while clk.now() < t_end:
        next_t += period
        s = drv.poll()
        if s is not None:
            stamps.append(s.t)
        now = clk.now()
        if now > next_t:
            next_t += (int((now - next_t) / period) + 1) * period
        rest = next_t - clk.now() - 300e-6
        if rest > 0:
            time.sleep(rest)
        while clk.now() < next_t:
            pass
    js = jitter_stats(stamps, period)
    print(f"  1 kHz schedule, 1 MHz bus: {js['rate_hz']:.1f} Hz, interval jitter p50 {js['p50_us']:.1f} µs, "
          f"p99 {js['p99_us']:.1f} µs, max {js['max_us']:.0f} µs")


# ---- 3 ---------------------------------------------------------------------------------
def node_rates(seconds, configs):
    section('3. wing_angle_sensor nodes as processes (both wings), received wings/joint_states')
    try:
        import rclpy
        from ament_index_python.packages import get_package_prefix, get_package_share_directory
        from rclpy.node import Node
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState
        from tiltwing_common import qos
        from tiltwing_common.processes import ProcessGroup
        from tiltwing_common.runtime import BackgroundSpinner
    except ImportError as exc:
        print(f'  skipped: ROS environment not set up ({exc}); source scripts/setup.sh first')
        return
    from tiltwing_common.processes import private_domain
    domain_cm = private_domain(160, 230)  # outside the tests' range
    domain = domain_cm.__enter__()
    exe = f"{get_package_prefix('tiltwing_hal')}/lib/tiltwing_hal/wing_angle_sensor"
    cfg_file = f"{get_package_share_directory('tiltwing_hal')}/config/hal_wing_angle_sensor.yaml"
    share = get_package_share_directory('tiltwing_hal')
    print(f'  ROS_DOMAIN_ID={domain}, loopback only; {seconds:.0f} s per setting, first second dropped')
    print(f"  {'setting':44s} {'wing':6s} {'rate Hz':>8s} {'p50 µs':>7s} {'p99 µs':>7s} {'max µs':>7s} {'gaps>2T':>7s}"
          '   (received by a Python client | the node\'s own last 1-s diagnostics window)')
    for label, rate_hz, clock_hz, prio in configs:
        env = {'ROS_DOMAIN_ID': str(domain), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
        ctx = rclpy.Context()
        rclpy.init(context=ctx, domain_id=domain)
        node = Node('bench_client', context=ctx)
        rec = {'left_flap': [], 'right_flap': []}
        lk = threading.Lock()

        def cb(m, rec=rec, lk=lk):
            t = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
            with lk:
                rec.setdefault(m.name[0], []).append(t)
        node.create_subscription(JointState, 'wings/joint_states', cb, qos.SENSOR)
        diag = {}

        def dcb(arr, diag=diag):
            for st in arr.status:
                diag[st.name] = {kv.key: kv.value for kv in st.values}
        node.create_subscription(DiagnosticArray, 'diagnostics', dcb, 10)
        spinner = BackgroundSpinner(node, context=ctx).start()
        with ProcessGroup(env=env, log_dir=None) as group:
            for side in ('left', 'right'):
                group.start(f'{side}_sensor', [sys.executable, exe, '--ros-args',
                                               '-r', f'__node:={side}_wing_angle_sensor',
                                               '--params-file', cfg_file, '-p', 'bus:=emulated',
                                               '-p', f'calibration_file:={share}/config/hal_calibration_{side}.yaml',
                                               '-p', f'rate_hz:={rate_hz}', '-p', f'i2c_clock_hz:={clock_hz}',
                                               '-p', f'realtime_priority:={prio}'])
            time.sleep(seconds + 2.0)
            group.stop_all()
        spinner.stop()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        for wing in ('left_flap', 'right_flap'):
            st = sorted(rec.get(wing, []))
            if len(st) < 10:
                print(f'  {label:44s} {wing:6s} no data')
                continue
            t_start = st[0] + 1.0
            st = [t for t in st if t >= t_start]
            js = jitter_stats(st, 1.0 / rate_hz)
            d = diag.get(f'wing_angle_sensor: {wing}', {})
            print(f"  {label:44s} {wing.split('_')[0]:6s} {js['rate_hz']:8.1f} {js['p50_us']:7.1f} "
                  f"{js['p99_us']:7.1f} {js['max_us']:7.0f} {js['gaps_over_2T']:7d}   node: "
                  f"{d.get('achieved_rate_hz', '?')} Hz, p99 {d.get('interval_jitter_p99_us', '?')} µs, "
                  f"missed ticks {d.get('missed_ticks', '?')}, published {d.get('published', '?')}")
    domain_cm.__exit__(None, None, None)


# ---- 4 ---------------------------------------------------------------------------------
def nack_recovery(trials=10):
    section('4. recovery from a NACK burst (driver core, 1 kHz polling, wire-timed bus)')
    results = []
    for k in range(trials):
        clk = RealClock()
        emu = Tle493dEmulator(trajectory=flapping(10.0), **preset('left'))
        bus = EmulatedBus([emu], clock=clk, clock_hz=1e6, realtime=True)
        drv = Tle493dDriver(bus, Tle493dSettings(), clock=clk)
        drv.start()
        period = 1e-3
        burst = 0.02 + 0.01 * k
        fault_at, fault_end, recovered = None, None, None
        t0 = clk.now()
        next_t = t0
        while clk.now() - t0 < 0.5:
            next_t += period
            now = clk.now()
            if fault_at is None and now - t0 > 0.1:
                fault_at, fault_end = now, now + burst
                emu.inject_nack_window(now, burst)
            s = drv.poll()
            if s is not None and fault_end is not None and s.read_t > fault_end and recovered is None:
                recovered = s.read_t - fault_end
            rest = next_t - clk.now()
            if rest > 0:
                clk.sleep(rest)
        results.append((burst, recovered, drv.health.stale_events, drv.health.nacks))
    rec = [r[1] * 1e3 for r in results if r[1] is not None]
    print(f'  bursts of 20..{20 + 10 * (trials - 1)} ms; stale reported in {sum(r[2] > 0 for r in results)}/{trials}; '
          f'NACKs counted per burst: {min(r[3] for r in results)}..{max(r[3] for r in results)}')
    print(f'  time from the end of the fault to the next fresh sample: median {statistics.median(rec):.2f} ms, '
          f'max {max(rec):.2f} ms (target < 50 ms)')


# ---- 5 ---------------------------------------------------------------------------------
def calibration_accuracy():
    section('5. angle error on the emulated sensor, before / after calibration')
    for side in ('left', 'right'):
        kw = preset(side)
        clock = VirtualClock()
        emu = Tle493dEmulator(trajectory=spin(2 * math.pi / 4.0, -math.pi), seed=3, **kw)
        bus = EmulatedBus([emu], clock=clock, clock_hz=1e6)
        drv = Tle493dDriver(bus, Tle493dSettings(), SensorCalibration(direction=kw['direction']), clock=clock)
        drv.start()
        bx, by, ref = [], [], []
        while clock.now() < 4.0:
            t0 = clock.now()
            s = drv.poll()
            if s is not None:
                bx.append(s.field_mT[0])
                by.append(s.field_mT[1])
                ref.append(emu.truth_phi(s.t))
            clock.advance(2e-3 - (clock.now() - t0))
        res = calibrate(np.array(bx), np.array(by), direction=kw['direction'], reference=np.array(ref))
        # flapping run with the calibration
        clock2 = VirtualClock()
        emu2 = Tle493dEmulator(trajectory=flapping(10.0), seed=4, **kw)
        bus2 = EmulatedBus([emu2], clock=clock2, clock_hz=1e6)
        drv2 = Tle493dDriver(bus2, Tle493dSettings(), res.calibration, clock=clock2)
        drv2.start()
        err = []
        while clock2.now() < 2.0:
            t0 = clock2.now()
            s = drv2.poll()
            if s is not None:
                d = s.phi - emu2.truth_phi(s.t)
                err.append(math.atan2(math.sin(d), math.cos(d)))
            clock2.advance(1e-3 - (clock2.now() - t0))
        rms = math.degrees(math.sqrt(sum(e * e for e in err) / len(err)))
        print(f"  {side:5s}: full turn before {res.before['rms_deg']:.2f}° RMS ({res.before['max_deg']:.2f}° max), "
              f"after {res.after['rms_deg']:.3f}° RMS ({res.after['max_deg']:.2f}° max); "
              f"10 Hz flapping after: {rms:.3f}° RMS (target < 1°)")
    print(f"  (emulated: offset {preset('left')['offset_mT']} mT, scale {preset('left')['scale']}, "
          f"misalignment {math.degrees(preset('left')['misalignment_rad']):.1f}°, noise {preset('left')['noise_mT']} mT)")


# ---- 6 ---------------------------------------------------------------------------------
def pca_oscillator():
    section('6. PCA9685 pulse width vs oscillator calibration (emulated chip 3 % fast)')
    true_osc = 25e6 * 1.03
    for label, osc in (('nominal 25 MHz', 25e6), ('measured', None)):
        clock = VirtualClock()
        emu = Pca9685Emulator(osc_true_hz=true_osc)
        bus = EmulatedBus([emu], clock=clock)
        if osc is None:
            probe = Pca9685(bus, osc_hz=25e6, clock=clock)
            probe.init(50.0)
            osc = oscillator_from_measured_pwm(emu.frequency_hz(), probe.prescale)
        drv = Pca9685(bus, osc_hz=osc, clock=clock)
        drv.init(50.0)
        errs = []
        for us in (1000, 1250, 1500, 1750, 2000):
            drv.set_pulse(0, us * 1e-6)
            errs.append(emu.width_us(0) - us)
        print(f'  {label:15s} ({osc / 1e6:.4f} MHz): pulse error {min(errs):+.1f} .. {max(errs):+.1f} µs '
              f'over 1000-2000 µs; PWM {emu.frequency_hz():.3f} Hz; one count = {drv.tick_s * 1e6:.2f} µs')


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--seconds', type=float, default=8.0, help='measurement time per node setting')
    ap.add_argument('--quick', action='store_true', help='one node setting only')
    a = ap.parse_args()
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    print(f'tiltwing_hal benchmark on {os.cpu_count()} cores, Python {sys.version.split()[0]}')
    bus_limits()
    core_loop(a.seconds)
    configs = [('1 kHz, 1 MHz bus, SCHED_FIFO 50', 1000.0, 1e6, 50)]
    if not a.quick:
        configs += [('1 kHz, 1 MHz bus, normal scheduling', 1000.0, 1e6, 0),
                    ('1 kHz, 400 kHz bus, SCHED_FIFO 50', 1000.0, 400e3, 50),
                    ('2 kHz, 1 MHz bus, SCHED_FIFO 50', 2000.0, 1e6, 50),
                    ('317 Hz (the paper), 400 kHz bus, normal', 317.0, 400e3, 0)]
    node_rates(a.seconds, configs)
    nack_recovery()
    calibration_accuracy()
    pca_oscillator()


if __name__ == '__main__':
    main()

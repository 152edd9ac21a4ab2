"""wing_angle_sensor: one TLE493D-A2B6 per instance, publishing its wing's flapping angle.

ROS plumbing only; the driver is :mod:`tiltwing_hal.tle493d`. A sampling thread
polls the sensor at ``rate_hz`` on a deadline schedule (sleep, then a short spin
for the last ``busy_wait_us``) and publishes each fresh, checked sample:

* ``wings/joint_states`` (sensor_msgs/JointState, sensor-data QoS): one joint
  (``joint_name``), position φ (rad, calibrated, continuous), velocity (rad/s),
  stamped with the measurement time;
* ``wings/<side>/magnetic_field`` (sensor_msgs/MagneticField, sensor-data QoS,
  tesla, every ``field_every_n`` samples);
* ``diagnostics`` (diagnostic_msgs/DiagnosticArray): achieved rate, jitter,
  read errors by kind, parity/frame-counter faults, resets, last good sample
  age, stale (level STALE: no angles are published then).

``bus:=emulated`` runs the register-level emulator in-process with a φ(t)
trajectory and fault injection, so the node runs for real without hardware.
"""

import math
import os
import re
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.time import Time
from sensor_msgs.msg import JointState, MagneticField

from tiltwing_common import qos
from tiltwing_common.params import ParameterError, ParamSpec, declare, origin
from tiltwing_common.runtime import run_node

from .calibration import SensorCalibration
from .emulated_bus import EmulatedBus, RealClock
from .i2c import I2CError, transfer_clocks
from .tle493d import FRAME_BYTES, IIC_ADDRESSES, Tle493dDriver, Tle493dSettings
from .tle493d_emulator import Tle493dEmulator, flapping, hold, preset, spin

PI = math.pi
FAULT_RE = re.compile(r'^(nack|timeout|parity|stuck|unstuck|reset)(?::([0-9.]+))?$')

PARAMS = [
    ParamSpec('joint_name', 'left_flap', 'joint name in wings/joint_states (left_flap or right_flap)',
              dynamic=False),
    ParamSpec('side', 'left', 'which wing: names wings/<side>/magnetic_field and the emulated sensor preset',
              choices=('left', 'right'), dynamic=False),
    ParamSpec('base_frame', 'base_link', 'header.frame_id of the joint states', dynamic=False),
    ParamSpec('sensor_frame', '', "header.frame_id of the field (default '<side>_hall_sensor')", dynamic=False),
    ParamSpec('bus', 'emulated', 'i2c: /dev/i2c-N through smbus2; emulated: the register-level emulator in-process',
              choices=('i2c', 'emulated'), dynamic=False),
    ParamSpec('i2c_bus', 1, 'N of /dev/i2c-N', 0, 255, dynamic=False),
    ParamSpec('i2c_address', 0x35, '7-bit sensor address (A0 0x35=53, A1 0x22=34, A2 0x78=120, A3 0x44=68)',
              0, 127, dynamic=False),
    ParamSpec('i2c_clock_hz', 1_000_000.0, 'SCL clock of the bus, Hz (set in the adapter; emulated: the wire speed)',
              10_000.0, 3_400_000.0, dynamic=False),
    ParamSpec('sensor_mode', 'master_controlled', 'master_controlled (conversion triggered by each read) or fast',
              choices=('master_controlled', 'fast'), dynamic=False),
    ParamSpec('conversion_time_s', 175e-6, 'sensor conversion time, s (stamps; emulated sensor speed)',
              20e-6, 5e-3, dynamic=False),
    ParamSpec('rate_hz', 1000.0, 'sampling (and publishing) rate, Hz; the paper polled at 317 Hz', 317.0, 5000.0),
    ParamSpec('realtime_priority', 0, 'SCHED_FIFO priority of the sampling thread (0 = normal scheduling; '
              'needs root or CAP_SYS_NICE)', 0, 99, dynamic=False),
    ParamSpec('busy_wait_us', 300.0, 'spin this long before each deadline instead of sleeping, µs (jitter vs CPU)',
              0.0, 5000.0),
    ParamSpec('calibration_file', '', "calibration YAML from wing_angle_calibrate ('' = zero_offset_rad/direction)",
              dynamic=False),
    ParamSpec('zero_offset_rad', 0.0, 'magnet angle at mid-stroke when no calibration file is given, rad',
              -PI, PI, dynamic=False),
    ParamSpec('direction', 1, '+1 or -1: sign from magnet angle to forward-positive φ (no calibration file)',
              -1, 1, dynamic=False),
    ParamSpec('velocity_window', 4, 'samples in the least-squares velocity estimate', 2, 64, dynamic=False),
    ParamSpec('max_retries', 2, 'immediate retries of a failed read', 0, 10),
    ParamSpec('stale_after_failures', 10, 'consecutive polls without a fresh sample before the wing is stale',
              1, 100000),
    ParamSpec('stale_timeout_s', 0.05, 'or no fresh sample for this long, s', 0.001, 10.0),
    ParamSpec('stuck_frame_limit', 8, 'repeated frame counters before it is a fault', 2, 10000),
    ParamSpec('field_every_n', 10, 'publish the magnetic field every n samples', 1, 100000),
    ParamSpec('diagnostics_period_s', 1.0, 'diagnostics period, s', 0.1, 60.0, dynamic=False),
    # emulated sensor
    ParamSpec('emulated_trajectory', 'flapping', 'φ(t) of the emulated wing', choices=('flapping', 'hold', 'spin'),
              dynamic=False),
    ParamSpec('emulated_frequency_hz', 10.0, 'flapping frequency (spin: turns per second), Hz', 0.0, 50.0,
              dynamic=False),
    ParamSpec('emulated_amplitude_rad', math.radians(94.0), 'flapping amplitude, rad (the paper: 188° stroke)',
              0.0, PI, dynamic=False),
    ParamSpec('emulated_phase_rad', 0.0, 'flapping phase, rad', -PI, PI, dynamic=False),
    ParamSpec('emulated_noise_mT', 0.1, 'field noise (1 σ), mT', 0.0, 10.0, dynamic=False),
    ParamSpec('emulated_seed', 0, 'noise seed', 0, 2 ** 31 - 1, dynamic=False),
    ParamSpec('fault_nack_probability', 0.0, 'emulated: probability that a transfer is NACKed', 0.0, 1.0),
    ParamSpec('fault_parity_probability', 0.0, 'emulated: probability that a frame has a flipped bit', 0.0, 1.0),
    ParamSpec('fault_command', '', 'emulated: inject now: nack:<s>, timeout:<n>, parity:<n>, stuck, unstuck, reset'),
    ParamSpec('fault_schedule', '', "emulated: faults at node times, e.g. 'nack@2.0:0.1;reset@4;stuck@6;unstuck@7'",
              dynamic=False),
]


def parse_fault(text: str):
    m = FAULT_RE.match(text.strip())
    if not m:
        raise ValueError(f"fault {text!r}: expected nack:<s>, timeout:<n>, parity:<n>, stuck, unstuck or reset")
    return m.group(1), (float(m.group(2)) if m.group(2) else None)


def parse_schedule(text: str):
    out = []
    for item in filter(None, (s.strip() for s in text.split(';'))):
        if '@' not in item:
            raise ValueError(f"fault_schedule item {item!r}: expected kind@time[:arg]")
        kind, rest = item.split('@', 1)
        t_txt, _, arg = rest.partition(':')
        kind_arg = parse_fault(kind + (':' + arg if arg else ''))
        out.append((float(t_txt), kind_arg))
    return sorted(out)


class WingAngleSensorNode(Node):
    def __init__(self):
        super().__init__('wing_angle_sensor')
        self.emu = None
        self.p = declare(self, PARAMS, on_change=self._on_change)
        p = self.p
        if p['i2c_address'] not in IIC_ADDRESSES:
            raise ParameterError(f"parameter 'i2c_address' = {p['i2c_address']}: allowed "
                                 f"{', '.join(str(a) for a in IIC_ADDRESSES)} (0x35, 0x22, 0x78, 0x44) "
                                 f"(from {origin(self, 'i2c_address')})")
        if p['direction'] == 0:
            raise ParameterError(f"parameter 'direction' = 0: allowed -1 or 1 (from {origin(self, 'direction')})")
        try:
            self.schedule = parse_schedule(p['fault_schedule'])
            if p['fault_command']:
                parse_fault(p['fault_command'])
        except ValueError as exc:
            raise ParameterError(str(exc)) from None
        if p['calibration_file']:
            try:
                cal = SensorCalibration.load(p['calibration_file'])
            except (OSError, ValueError) as exc:
                raise ParameterError(f"parameter 'calibration_file' = {p['calibration_file']!r} "
                                     f"(from {origin(self, 'calibration_file')}): {exc}") from None
        else:
            cal = SensorCalibration(zero_offset_rad=p['zero_offset_rad'], direction=p['direction'])
        self.calibration = cal
        self.sensor_frame = p['sensor_frame'] or f"{p['side']}_hall_sensor"

        self.clock = RealClock()
        self.t0 = self.clock.now()
        self.emu = None
        if p['bus'] == 'emulated':
            kw = preset(p['side'], noise_mT=p['emulated_noise_mT'])
            kw['iicadr'] = IIC_ADDRESSES.index(p['i2c_address'])
            f = p['emulated_frequency_hz']
            traj = {'flapping': flapping(f, p['emulated_amplitude_rad'], 0.0, p['emulated_phase_rad']),
                    'hold': hold(0.0),
                    'spin': spin(2 * PI * f)}[p['emulated_trajectory']]
            t0 = self.t0
            self.emu = Tle493dEmulator(trajectory=lambda t: traj(t - t0), seed=p['emulated_seed'],
                                       conversion_time_s=p['conversion_time_s'], **kw)
            self.emu.nack_probability = p['fault_nack_probability']
            self.emu.parity_error_probability = p['fault_parity_probability']
            self.bus = EmulatedBus([self.emu], clock=self.clock, clock_hz=p['i2c_clock_hz'], realtime=True)
            self.hardware_id = f"emulated TLE493D-A2B6 0x{p['i2c_address']:02X}"
        else:
            from .i2c import Smbus2Bus
            try:
                self.bus = Smbus2Bus(p['i2c_bus'], clock_hz=p['i2c_clock_hz'])
            except I2CError as exc:
                raise ParameterError(f"parameter 'i2c_bus' = {p['i2c_bus']}: {exc}") from None
            self.hardware_id = f"TLE493D-A2B6 /dev/i2c-{p['i2c_bus']} 0x{p['i2c_address']:02X}"
        self.settings = Tle493dSettings(
            address=p['i2c_address'], mode=p['sensor_mode'], conversion_time_s=p['conversion_time_s'],
            max_retries=p['max_retries'], stale_after_failures=p['stale_after_failures'],
            stale_timeout_s=p['stale_timeout_s'], stuck_frame_limit=p['stuck_frame_limit'])
        self.driver = Tle493dDriver(self.bus, self.settings, cal, clock=self.clock,
                                    velocity_window=p['velocity_window'])
        self._lock = threading.Lock()
        self._pending_faults = []
        if p['fault_command']:
            self._pending_faults.append(parse_fault(p['fault_command']))

        self.pub_js = self.create_publisher(JointState, 'wings/joint_states', qos.SENSOR)
        self.pub_field = self.create_publisher(MagneticField, f"wings/{p['side']}/magnetic_field", qos.SENSOR)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)  # absolute, as diagnostic_updater

        # statistics for diagnostics (sampling thread writes, timer reads under the lock)
        self._window_samples = 0
        self._window_polls = 0
        self._window_t = self.clock.now()
        self._intervals = []
        self._last_sample_t = None
        self._overruns = 0
        self._published = 0
        self._offset_ns = None
        self._offset_t = 0.0
        self._last_stamp_ns = None

        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(p['diagnostics_period_s'], self._diagnostics, clock=steady)
        self._running = True
        self._thread = threading.Thread(target=self._loop, name='tle493d-sampling', daemon=True)
        self._thread.start()
        self.get_logger().info(
            f"{self.hardware_id}: joint {p['joint_name']}, {p['sensor_mode']} mode, {p['rate_hz']:.0f} Hz, "
            f"calibration {p['calibration_file'] or 'none (zero offset %.3f rad, direction %+d)' % (cal.zero_offset_rad, cal.direction)}")

    # -- parameters -------------------------------------------------------------------
    def _on_change(self, changed):
        if 'fault_command' in changed and changed['fault_command']:
            if self.emu is None:
                return 'fault_command needs bus:=emulated'
            try:
                fault = parse_fault(changed['fault_command'])
            except ValueError as exc:
                return str(exc)
            with self._lock:
                self._pending_faults.append(fault)
        s = getattr(self, 'settings', None)
        if s is not None:
            for key in ('max_retries', 'stale_after_failures', 'stale_timeout_s', 'stuck_frame_limit'):
                if key in changed:
                    setattr(s, key, changed[key])
        if self.emu is not None:
            if 'fault_nack_probability' in changed:
                self.emu.nack_probability = changed['fault_nack_probability']
            if 'fault_parity_probability' in changed:
                self.emu.parity_error_probability = changed['fault_parity_probability']
        return None

    def _apply_fault(self, kind, arg, t):
        e = self.emu
        if e is None:
            return
        if kind == 'nack':
            e.inject_nack_window(t, arg if arg is not None else 0.1)
        elif kind == 'timeout':
            e.inject_timeout(int(arg or 1))
        elif kind == 'parity':
            e.inject_parity_error(int(arg or 1))
        elif kind == 'stuck':
            e.stick_frame_counter(True)
        elif kind == 'unstuck':
            e.stick_frame_counter(False)
        elif kind == 'reset':
            e.reset(t)
        self.get_logger().warning(f'emulated fault injected: {kind}{"" if arg is None else ":%g" % arg}')

    # -- sampling thread --------------------------------------------------------------
    def _loop(self):
        drv = self.driver
        clock = self.clock
        prio = self.p['realtime_priority']
        if prio > 0:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))  # this thread only
                self.get_logger().info(f'sampling thread: SCHED_FIFO priority {prio}')
            except (OSError, AttributeError) as exc:
                self.get_logger().warning(f'realtime_priority {prio} not granted ({exc}): normal scheduling')
        if not drv.start():
            self.get_logger().error(f'sensor configuration failed ({drv.health.last_error}); retrying while polling')
        next_t = clock.now()
        field_n = 0
        while self._running:
            period = 1.0 / self.p['rate_hz']
            next_t += period
            now = clock.now()
            with self._lock:
                faults, self._pending_faults = self._pending_faults, []
            while self.schedule and self.schedule[0][0] <= now - self.t0:
                faults.append(self.schedule.pop(0)[1])
            for kind, arg in faults:
                self._apply_fault(kind, arg, now)
            sample = drv.poll()
            if sample is not None and not drv.health.stale:
                try:
                    self._publish(sample, field_n % self.p['field_every_n'] == 0)
                except Exception:  # noqa: BLE001 - the context is gone: the process is stopping
                    if not self.context.ok():
                        break
                    raise
                field_n += 1
            else:
                drv.check_stale(clock.now())
            for _, text in drv.drain_events():
                if 'stale' in text or 'reset' in text or 'stuck' in text or 'failed' in text:
                    self.get_logger().warning(text)
                else:
                    self.get_logger().info(text)
            with self._lock:
                self._window_polls += 1
                if sample is not None:
                    self._window_samples += 1
                    if self._last_sample_t is not None:
                        self._intervals.append(sample.t - self._last_sample_t)
                        del self._intervals[:-5000]
                    self._last_sample_t = sample.t
            now = clock.now()
            if now > next_t:
                # late: drop the missed ticks instead of polling back-to-back (a read right
                # after the previous one would find the conversion still running)
                missed = int((now - next_t) / period) + 1
                self._overruns += missed
                next_t += missed * period
            margin = self.p['busy_wait_us'] * 1e-6
            if prio > 0:
                margin = min(margin, 50e-6)  # real-time wake-ups are prompt; a long spin would starve DDS
            rest = next_t - clock.now() - margin
            if rest > 0:
                time.sleep(rest)
            while clock.now() < next_t:
                pass

    def _clock_offset_ns(self) -> int:
        """ROS time minus the sampling clock, from the tightest of a few paired reads."""
        best = None
        for _ in range(5):
            a = self.clock.now()
            r = self.get_clock().now().nanoseconds
            b = self.clock.now()
            if best is None or b - a < best[0]:
                best = (b - a, r - int(0.5 * (a + b) * 1e9))
        return best[1]

    def _stamp(self, t_meas: float):
        """Measurement time on the ROS clock; strictly increasing."""
        now = self.clock.now()
        if self._offset_ns is None or now - self._offset_t > 1.0:
            self._offset_ns, self._offset_t = self._clock_offset_ns(), now
        ns = int(t_meas * 1e9) + self._offset_ns
        if self._last_stamp_ns is not None and ns <= self._last_stamp_ns:
            ns = self._last_stamp_ns + 1
        self._last_stamp_ns = ns
        return Time(nanoseconds=ns).to_msg()

    def _publish(self, s, with_field: bool):
        stamp = self._stamp(s.t)
        js = JointState()
        js.header.stamp = stamp
        js.header.frame_id = self.p['base_frame']
        js.name = [self.p['joint_name']]
        js.position = [float(s.phi)]
        if s.velocity == s.velocity:
            js.velocity = [float(s.velocity)]
        self.pub_js.publish(js)
        self._published += 1
        if with_field:
            m = MagneticField()
            m.header.stamp = stamp
            m.header.frame_id = self.sensor_frame
            m.magnetic_field.x, m.magnetic_field.y, m.magnetic_field.z = (float(v) * 1e-3 for v in s.field_mT)
            self.pub_field.publish(m)

    # -- diagnostics --------------------------------------------------------------------
    def _diagnostics(self):
        now = self.clock.now()
        with self._lock:
            dt = now - self._window_t
            rate = self._window_samples / dt if dt > 0 else 0.0
            poll_rate = self._window_polls / dt if dt > 0 else 0.0
            self._window_samples = self._window_polls = 0
            self._window_t = now
            intervals = sorted(self._intervals)
            self._intervals = []
        h = self.driver.health
        period = 1.0 / self.p['rate_hz']
        if intervals:
            dev = sorted(abs(i - period) for i in intervals)
            p99 = dev[min(len(dev) - 1, int(0.99 * len(dev)))]
        else:
            p99 = float('nan')
        age = self.driver.sample_age(now)
        st = DiagnosticStatus(name=f"wing_angle_sensor: {self.p['joint_name']}", hardware_id=self.hardware_id)
        if h.stale:
            st.level = DiagnosticStatus.STALE
            st.message = f'stale: no angle published ({h.last_error or "no sample yet"})'
        elif rate < 0.9 * self.p['rate_hz']:
            st.level = DiagnosticStatus.WARN
            st.message = f"achieved {rate:.0f} Hz of {self.p['rate_hz']:.0f} Hz"
        else:
            st.level = DiagnosticStatus.OK
            st.message = f'{rate:.0f} Hz'
        limit = self.p['i2c_clock_hz'] / transfer_clocks(read_bytes=FRAME_BYTES)
        vals = {
            'achieved_rate_hz': f'{rate:.1f}', 'poll_rate_hz': f'{poll_rate:.1f}',
            'requested_rate_hz': f"{self.p['rate_hz']:.1f}",
            'bus_limit_hz': f'{limit:.0f}',
            'interval_jitter_p99_us': f'{p99 * 1e6:.1f}',
            'last_good_sample_age_s': f'{age:.4f}' if math.isfinite(age) else 'inf',
            'stale': str(h.stale).lower(),
            'read_errors': str(h.read_errors), 'nacks': str(h.nacks), 'timeouts': str(h.timeouts),
            'bus_errors': str(h.bus_errors), 'retries': str(h.retries),
            'parity_errors': str(h.parity_errors), 'invalid_frames': str(h.invalid_frames), 'conversion_pending': str(h.conversion_pending),
            'repeated_frames': str(h.repeated_frames), 'missed_frames': str(h.missed_frames),
            'stuck_frame_faults': str(h.stuck_frame_faults), 'resets_detected': str(h.resets_detected),
            'reconfigurations': str(h.reconfigurations), 'stale_events': str(h.stale_events),
            'recoveries': str(h.recoveries),
            'last_recovery_ms': f'{h.last_recovery_s * 1e3:.1f}' if h.last_recovery_s == h.last_recovery_s else '',
            'good_samples': str(h.good_samples), 'published': str(self._published),
            'missed_ticks': str(self._overruns), 'last_error': h.last_error,
        }
        st.values = [KeyValue(key=k, value=v) for k, v in vals.items()]
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [st]
        self.pub_diag.publish(arr)

    def close(self):
        self._running = False
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self.bus.close()


def main(args=None):
    raise SystemExit(run_node(WingAngleSensorNode, args))


if __name__ == '__main__':
    main()

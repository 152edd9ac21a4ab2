"""actuator_output: ESC and tilt-servo PWM through a PCA9685.

ROS plumbing only; the logic is :mod:`tiltwing_hal.actuator_core` and the chip
driver :mod:`tiltwing_hal.pca9685`. Subscribes (reliable, keep last 10):

* ``actuators/motor_command`` (std_msgs/Float64MultiArray ``[left, right]`` in [-1, 1]),
* ``actuators/tilt_command``  (std_msgs/Float64MultiArray ``[left, right]`` β in rad, ±π/2),

and every ``1 / update_rate_hz`` turns the core's output into pulse widths on
the PCA9685 (only channels whose width changed are written). Publishes
``diagnostics``: state (arming / armed / failsafe with its reason), the pulses,
rejected inputs, I2C errors, and with ``bus:=emulated`` the widths the emulated
chip actually outputs on its (mis-tuned) oscillator; and ``wings/joint_states``
with ``left_tilt``/``right_tilt`` (sensor-data QoS): the rate-limited tilt
setpoints sent to the servos, which give no position feedback.
"""

import math
import threading

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from tiltwing_common import qos
from tiltwing_common.checks import RejectionThrottle
from tiltwing_common.params import ParameterError, ParamSpec, declare, origin
from tiltwing_common.runtime import run_node

from .actuator_core import ActuatorCore, ActuatorLimits, EscConfig, ServoConfig
from .emulated_bus import EmulatedBus, RealClock
from .i2c import I2CError
from .pca9685 import NOMINAL_OSC_HZ, Pca9685
from .pca9685_emulator import Pca9685Emulator

HALF_PI = math.pi / 2.0
SIDES = ('left', 'right')

PARAMS = [
    ParamSpec('bus', 'emulated', 'i2c: /dev/i2c-N through smbus2; emulated: the register-level PCA9685 emulator',
              choices=('i2c', 'emulated'), dynamic=False),
    ParamSpec('i2c_bus', 1, 'N of /dev/i2c-N', 0, 255, dynamic=False),
    ParamSpec('i2c_address', 0x40, '7-bit PCA9685 address (0x40 = 64 .. 0x7F, not the all-call 0x70)',
              0x40, 0x7F, dynamic=False),
    ParamSpec('i2c_clock_hz', 400_000.0, 'SCL clock of the bus, Hz (emulated: the wire speed)',
              10_000.0, 1_000_000.0, dynamic=False),
    ParamSpec('oscillator_hz', NOMINAL_OSC_HZ, 'measured PCA9685 oscillator frequency, Hz (see docs/hal.md)',
              20e6, 30e6, dynamic=False),
    ParamSpec('emulated_oscillator_hz', NOMINAL_OSC_HZ * 1.03,
              'emulated chip: its true oscillator frequency, Hz (a part 3 % fast)', 20e6, 30e6, dynamic=False),
    ParamSpec('pwm_frequency_hz', 50.0, 'PWM period rate for ESCs and servos, Hz', 24.0, 1526.0, dynamic=False),
    ParamSpec('update_rate_hz', 100.0, 'output update (and timeout check) rate, Hz', 5.0, 1000.0, dynamic=False),
    ParamSpec('command_timeout_s', 0.25, 'no motor command for this long: failsafe, s', 0.01, 10.0),
    ParamSpec('arm_time_s', 2.0, 'ESC arming: neutral pulse for this long after start, s', 0.0, 30.0, dynamic=False),
    ParamSpec('motor_limit', 1.0, 'largest |motor command| passed on', 0.05, 1.0),
    ParamSpec('motor_rate_per_s', 8.0, 'motor command slew limit, 1/s', 0.1, 1000.0),
    ParamSpec('tilt_limit_rad', HALF_PI, 'tilt setpoints clamped to ±this, rad', 0.01, HALF_PI),
    ParamSpec('tilt_rate_rad_s', 8.0, 'tilt slew limit, rad/s', 0.1, 1000.0),
    ParamSpec('publish_tilt_joint_states', True, 'publish left_tilt/right_tilt on wings/joint_states: the '
              'rate-limited setpoint sent to the servos (hobby servos give no position feedback)', dynamic=False),
    ParamSpec('base_frame', 'base_link', 'header.frame_id of the tilt joint states', dynamic=False),
    ParamSpec('failsafe_latch', False, 'after a failsafe, require a motor command within the deadband first'),
    ParamSpec('esc.bidirectional', True, 'bidirectional ESCs (forward flapping, reverse for the glide servo)',
              dynamic=False),
    ParamSpec('esc.neutral_us', 1500.0, 'ESC neutral / stop pulse, µs', 500.0, 2500.0, dynamic=False),
    ParamSpec('esc.forward_start_us', 1540.0, 'first forward pulse past the deadband, µs', 500.0, 2500.0,
              dynamic=False),
    ParamSpec('esc.forward_max_us', 2000.0, 'full forward pulse, µs', 500.0, 2500.0, dynamic=False),
    ParamSpec('esc.reverse_start_us', 1460.0, 'first reverse pulse past the deadband, µs', 500.0, 2500.0,
              dynamic=False),
    ParamSpec('esc.reverse_max_us', 1000.0, 'full reverse pulse, µs', 500.0, 2500.0, dynamic=False),
    ParamSpec('esc.deadband', 0.02, 'motor commands below this magnitude give neutral', 0.0, 0.5, dynamic=False),
]
for _i, _s in enumerate(SIDES):
    PARAMS += [
        ParamSpec(f'esc.{_s}.channel', _i, f'PCA9685 channel of the {_s} ESC', 0, 15, dynamic=False),
        ParamSpec(f'esc.{_s}.reverse', False, f'{_s} motor wired the other way (flip the command sign)',
                  dynamic=False),
        ParamSpec(f'servo.{_s}.channel', 2 + _i, f'PCA9685 channel of the {_s} tilt servo', 0, 15, dynamic=False),
        ParamSpec(f'servo.{_s}.pulse_at_minus90_us', 1000.0, f'{_s} servo pulse at β = -π/2, µs', 500.0, 2500.0,
                  dynamic=False),
        ParamSpec(f'servo.{_s}.pulse_at_0_us', 1500.0, f'{_s} servo pulse at β = 0, µs', 500.0, 2500.0,
                  dynamic=False),
        ParamSpec(f'servo.{_s}.pulse_at_plus90_us', 2000.0, f'{_s} servo pulse at β = +π/2, µs', 500.0, 2500.0,
                  dynamic=False),
        ParamSpec(f'servo.{_s}.direction', 1, f'{_s} servo: -1 if mounted mirrored', -1, 1, dynamic=False),
    ]
PARAMS += [
    ParamSpec('servo.min_us', 900.0, 'servo pulse floor, µs', 500.0, 2500.0, dynamic=False),
    ParamSpec('servo.max_us', 2100.0, 'servo pulse ceiling, µs', 500.0, 2500.0, dynamic=False),
]


class ActuatorOutputNode(Node):
    def __init__(self):
        super().__init__('actuator_output')
        self.core = None
        self.p = declare(self, PARAMS, on_change=self._on_change)
        p = self.p
        try:
            escs = tuple(EscConfig(
                channel=p[f'esc.{s}.channel'], bidirectional=p['esc.bidirectional'], neutral_us=p['esc.neutral_us'],
                forward_start_us=p['esc.forward_start_us'], forward_max_us=p['esc.forward_max_us'],
                reverse_start_us=p['esc.reverse_start_us'], reverse_max_us=p['esc.reverse_max_us'],
                deadband=p['esc.deadband'], reverse=p[f'esc.{s}.reverse']) for s in SIDES)
            servos = tuple(ServoConfig(
                channel=p[f'servo.{s}.channel'], pulse_at_minus90_us=p[f'servo.{s}.pulse_at_minus90_us'],
                pulse_at_0_us=p[f'servo.{s}.pulse_at_0_us'], pulse_at_plus90_us=p[f'servo.{s}.pulse_at_plus90_us'],
                direction=p[f'servo.{s}.direction'], min_us=p['servo.min_us'], max_us=p['servo.max_us'])
                for s in SIDES)
            limits = ActuatorLimits(**self._limits_kwargs(p))
        except ValueError as exc:
            raise ParameterError(f'pulse mapping: {exc}') from None
        channels = [e.channel for e in escs] + [s.channel for s in servos]
        if len(set(channels)) != 4:
            raise ParameterError(f'esc.*.channel and servo.*.channel must be four different channels, got {channels}')
        if p['i2c_address'] == 0x70:
            raise ParameterError("parameter 'i2c_address' = 112 (0x70) is the PCA9685 all-call address "
                                 f"(from {origin(self, 'i2c_address')})")

        self.clock = RealClock()
        self._rejections = RejectionThrottle(period_s=1.0)
        self.emu = None
        if p['bus'] == 'emulated':
            self.emu = Pca9685Emulator(address=p['i2c_address'], osc_true_hz=p['emulated_oscillator_hz'])
            self.bus = EmulatedBus([self.emu], clock=self.clock, clock_hz=p['i2c_clock_hz'], realtime=True)
            self.hardware_id = f"emulated PCA9685 0x{p['i2c_address']:02X}"
        else:
            from .i2c import Smbus2Bus
            try:
                self.bus = Smbus2Bus(p['i2c_bus'], clock_hz=p['i2c_clock_hz'])
            except I2CError as exc:
                raise ParameterError(f"parameter 'i2c_bus' = {p['i2c_bus']}: {exc}") from None
            self.hardware_id = f"PCA9685 /dev/i2c-{p['i2c_bus']} 0x{p['i2c_address']:02X}"
        self.pca = Pca9685(self.bus, address=p['i2c_address'], osc_hz=p['oscillator_hz'], clock=self.clock)
        self.core = ActuatorCore(escs=escs, servos=servos, limits=limits)
        self._lock = threading.Lock()
        self.core.start(self.clock.now())
        self.core.drain_events()
        self.get_logger().info(f'arming: ESCs at neutral for {limits.arm_time_s:.1f} s')
        self._written = {}
        self.i2c_errors = 0
        self.last_i2c_error = ''
        self._chip_ok = self._init_chip()

        self.create_subscription(Float64MultiArray, 'actuators/motor_command', self._on_motor, qos.COMMAND)
        self.create_subscription(Float64MultiArray, 'actuators/tilt_command', self._on_tilt, qos.COMMAND)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', 10)  # absolute, as diagnostic_updater
        self.pub_js = (self.create_publisher(JointState, 'wings/joint_states', qos.SENSOR)
                       if p['publish_tilt_joint_states'] else None)
        self._prev_tilts = None
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0 / p['update_rate_hz'], self._update, clock=steady)
        self.create_timer(1.0, self._diagnostics, clock=steady)
        self._last_out = None
        self.get_logger().info(
            f"{self.hardware_id}: {p['pwm_frequency_hz']:g} Hz PWM, oscillator {p['oscillator_hz'] / 1e6:.4f} MHz, "
            f"ESC channels {escs[0].channel}/{escs[1].channel}, servo channels {servos[0].channel}/{servos[1].channel}")

    @staticmethod
    def _limits_kwargs(p):
        return dict(command_timeout_s=p['command_timeout_s'], arm_time_s=p['arm_time_s'],
                    motor_limit=p['motor_limit'], motor_rate_per_s=p['motor_rate_per_s'],
                    tilt_limit_rad=p['tilt_limit_rad'], tilt_rate_rad_s=p['tilt_rate_rad_s'],
                    failsafe_latch=p['failsafe_latch'])

    def _on_change(self, changed):
        if self.core is None:
            return None
        merged = dict(self.p)
        merged.update(changed)
        try:
            limits = ActuatorLimits(**self._limits_kwargs(merged))
        except ValueError as exc:
            return str(exc)
        with self._lock:
            self.core.limits = limits
        return None

    def _init_chip(self) -> bool:
        try:
            self.pca.init(self.p['pwm_frequency_hz'])
            self._written = {}
            return True
        except I2CError as exc:
            self._i2c_error(exc)
            return False

    def _i2c_error(self, exc):
        self.i2c_errors += 1
        self.last_i2c_error = f'{type(exc).__name__}: {exc}'
        self.get_logger().error(f'PCA9685: {self.last_i2c_error}', throttle_duration_sec=1.0)

    def _warn(self, topic, why):
        # Throttled per distinct reason, so one fault never hides another.
        if self._rejections.should_log(topic, why):
            self.get_logger().warning(f'{topic}: {why}')

    def _on_motor(self, msg):
        with self._lock:
            why = self.core.motor_command(list(msg.data), self.clock.now())
        if why:
            self._warn('actuators/motor_command', why)

    def _on_tilt(self, msg):
        with self._lock:
            why = self.core.tilt_command(list(msg.data), self.clock.now())
        if why:
            self._warn('actuators/tilt_command', why)

    def _update(self):
        with self._lock:
            out = self.core.update(self.clock.now())
            events = self.core.drain_events()
        self._last_out = out
        if self.pub_js is not None:
            self._publish_tilts(out)
        for _, text in events:
            if 'FAILSAFE' in text:
                self.get_logger().error(text)
            else:
                self.get_logger().info(text)
        if not self._chip_ok:
            self._chip_ok = self._init_chip()
            if not self._chip_ok:
                return
        changed = {ch: us * 1e-6 for ch, us in out.pulses_us.items() if self._written.get(ch) != us}
        if not changed:
            return
        try:
            self.pca.set_pulses(changed)
            for ch in changed:
                self._written[ch] = out.pulses_us[ch]
        except I2CError as exc:
            self._i2c_error(exc)
            self._chip_ok = False   # re-initialise (a power dip resets the chip to sleep)

    def _publish_tilts(self, out):
        now = self.clock.now()
        js = JointState()
        js.header.stamp = self.get_clock().now().to_msg()
        js.header.frame_id = self.p['base_frame']
        js.name = ['left_tilt', 'right_tilt']
        js.position = [float(out.tilts[0]), float(out.tilts[1])]
        if self._prev_tilts is not None and now > self._prev_tilts[0]:
            dt = now - self._prev_tilts[0]
            js.velocity = [(out.tilts[i] - self._prev_tilts[1][i]) / dt for i in range(2)]
        self._prev_tilts = (now, out.tilts)
        self.pub_js.publish(js)

    def _diagnostics(self):
        if self._chip_ok:
            try:
                if not self.pca.verify():
                    self.get_logger().error('PCA9685 lost its set-up (reset or power dip): re-initialising')
                    self.i2c_errors += 1
                    self.last_i2c_error = 'chip found reset'
                    self._chip_ok = False
            except I2CError as exc:
                self._i2c_error(exc)
                self._chip_ok = False
        out = self._last_out
        st = DiagnosticStatus(name='actuator_output: ESCs and tilt servos', hardware_id=self.hardware_id)
        if out is None:
            return
        if not self._chip_ok:
            st.level, st.message = DiagnosticStatus.ERROR, f'PCA9685 not responding ({self.last_i2c_error})'
        elif out.state == 'failsafe':
            st.level, st.message = DiagnosticStatus.WARN, f'failsafe: {out.failsafe_reason}'
        else:
            st.level, st.message = DiagnosticStatus.OK, out.state
        core = self.core
        vals = {'state': out.state, 'failsafe_reason': out.failsafe_reason,
                'motor_left': f'{out.motors[0]:.3f}', 'motor_right': f'{out.motors[1]:.3f}',
                'tilt_left_rad': f'{out.tilts[0]:.4f}', 'tilt_right_rad': f'{out.tilts[1]:.4f}',
                'pwm_frequency_hz': f'{self.pca.frequency_hz:.3f}' if self.pca.prescale is not None else '',
                'oscillator_hz': f"{self.p['oscillator_hz']:.0f}",
                'i2c_errors': str(self.i2c_errors), 'last_i2c_error': self.last_i2c_error}
        for ch, us in sorted(out.pulses_us.items()):
            vals[f'pulse_us.ch{ch}'] = f'{us:.1f}'
        for k, n in sorted(core.rejections.items()):
            vals[f'rejected.{k}'] = str(n)
        if self.emu is not None:
            for ch in sorted(out.pulses_us):
                vals[f'emulated_output_us.ch{ch}'] = f'{self.emu.width_us(ch):.1f}'
            vals['emulated_output_frequency_hz'] = f'{self.emu.frequency_hz():.3f}'
        st.values = [KeyValue(key=k, value=v) for k, v in vals.items()]
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [st]
        self.pub_diag.publish(arr)

    def close(self):
        """Motors to neutral before the process goes (the PCA9685 keeps its last pulses)."""
        if self.core is None:
            return
        try:
            neutral = {e.channel: e.neutral_us * 1e-6 for e in self.core.escs}
            self.pca.set_pulses(neutral)
        except I2CError:
            pass
        self.bus.close()


def main(args=None):
    raise SystemExit(run_node(ActuatorOutputNode, args))


if __name__ == '__main__':
    main()

"""``wing_angle_calibrate``: spin the wing slowly, fit the field ellipse, write the YAML.

No ROS graph needed (stop the ``wing_angle_sensor`` node of that wing first: the
tool talks to the sensor directly). On hardware::

    ros2 run tiltwing_hal wing_angle_calibrate --side left --bus i2c --i2c-bus 1 \\
        --duration 20 --zero hold --out config/hal_calibration_left.yaml

turn the wing slowly through its whole range (by hand, or the motor at a crawl)
for ``--duration`` seconds; with ``--zero hold`` then hold it at mid-stroke.
With ``--bus emulated`` the emulated sensor of that side (realistic offset,
scale and misalignment) spins one turn in virtual time and its truth serves as
the reference encoder, so the before/after errors are the true ones.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from .calibration import (CalibrationError, SensorCalibration, calibrate, zero_offset_from_hold,
                          zero_offset_from_stroke)
from .emulated_bus import EmulatedBus, RealClock, VirtualClock
from .tle493d import IIC_ADDRESSES, Tle493dDriver, Tle493dSettings
from .tle493d_emulator import Tle493dEmulator, preset


def _int_auto(text: str) -> int:
    return int(text, 0)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog='wing_angle_calibrate', description=__doc__.split('\n')[0])
    p.add_argument('--side', choices=('left', 'right'), required=True)
    p.add_argument('--bus', choices=('emulated', 'i2c'), default='emulated')
    p.add_argument('--i2c-bus', default='1', help='N of /dev/i2c-N (or a path)')
    p.add_argument('--address', type=_int_auto, default=IIC_ADDRESSES[0])
    p.add_argument('--clock-hz', type=float, default=400e3, help='SCL clock the adapter runs (informational)')
    p.add_argument('--direction', type=int, choices=(-1, 1), default=None,
                   help='+1 if the magnet angle grows with forward φ (default: left +1, right -1)')
    p.add_argument('--duration', type=float, default=None, help='spin recording time, s (default 4 emulated, 20 i2c)')
    p.add_argument('--rate-hz', type=float, default=500.0)
    p.add_argument('--zero', choices=('hold', 'stroke', 'reference', 'keep', 'value'), default=None,
                   help='zero offset: hold the wing at mid-stroke; middle of the recorded stroke; '
                        'the reference (emulated truth); keep the one in --out; --zero-offset-deg')
    p.add_argument('--zero-offset-deg', type=float, default=None)
    p.add_argument('--zero-duration', type=float, default=1.0)
    p.add_argument('--reference', choices=('truth', 'uniform', 'none'), default=None,
                   help='angle reference for the error report (truth: emulated only; uniform: constant-speed spin)')
    p.add_argument('--out', required=True, help='calibration YAML to write')
    p.add_argument('--seed', type=int, default=1)
    return p


def _record(drv, clock, duration, rate_hz, truth_fn=None):
    bx, by, ref, ts = [], [], [], []
    period = 1.0 / rate_hz
    t_end = clock.now() + duration
    while clock.now() < t_end:
        t0 = clock.now()
        s = drv.poll()
        if s is not None:
            bx.append(s.field_mT[0])
            by.append(s.field_mT[1])
            ts.append(s.t)
            if truth_fn is not None:
                ref.append(truth_fn(s.t))
        clock.sleep(period - (clock.now() - t0))
    return np.array(bx), np.array(by), (np.array(ref) if truth_fn else None), np.array(ts)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    direction = args.direction if args.direction is not None else (1 if args.side == 'left' else -1)
    emulated = args.bus == 'emulated'
    duration = args.duration if args.duration is not None else (4.0 if emulated else 20.0)
    zero_mode = args.zero or ('hold' if emulated else 'hold')
    reference = args.reference or ('truth' if emulated else 'none')
    if reference == 'truth' and not emulated:
        print('--reference truth needs --bus emulated', file=sys.stderr)
        return 2
    settings = Tle493dSettings(address=args.address)
    identity = SensorCalibration(direction=direction)
    emu = None
    if emulated:
        clock = VirtualClock()
        kw = preset(args.side)
        kw['direction'] = direction if args.direction is not None else kw['direction']
        rate = 2.0 * math.pi / duration
        phase = {'spin_end': duration}
        emu = Tle493dEmulator(trajectory=lambda t: (-math.pi + rate * t) if t < phase['spin_end'] else 0.0,
                              seed=args.seed, **kw)
        bus = EmulatedBus([emu], clock=clock, clock_hz=args.clock_hz)
    else:
        from .i2c import Smbus2Bus
        clock = RealClock()
        bus = Smbus2Bus(int(args.i2c_bus) if str(args.i2c_bus).isdigit() else args.i2c_bus, clock_hz=args.clock_hz)
    drv = Tle493dDriver(bus, settings, identity, clock=clock)
    if not drv.start():
        print(f'sensor did not configure: {drv.health.last_error}', file=sys.stderr)
        return 1
    print(f'recording the spin for {duration:.1f} s: turn the {args.side} wing slowly through its range',
          file=sys.stderr)
    truth_fn = emu.truth_phi if emu is not None else None
    bx, by, truth, ts = _record(drv, clock, duration, args.rate_hz, truth_fn)
    ref = truth if reference == 'truth' else ('uniform' if reference == 'uniform' else None)
    try:
        res = calibrate(bx, by, direction=direction, reference=ref, t=ts)
    except CalibrationError as exc:
        print(f'calibration failed: {exc}', file=sys.stderr)
        return 1
    cal = res.calibration
    zero = None
    if zero_mode == 'hold':
        if not emulated and sys.stdin is not None and sys.stdin.isatty():
            input('hold the wing at mid-stroke and press Enter ')
        drv.set_calibration(cal)
        hx, hy, _, _ = _record(drv, clock, args.zero_duration, args.rate_hz)
        zero = zero_offset_from_hold(cal.magnet_angle(hx, hy))
    elif zero_mode == 'stroke':
        zero = zero_offset_from_stroke(cal.magnet_angle(bx, by))
    elif zero_mode == 'reference':
        zero = res.after.get('offset_rad') if res.after else None
    elif zero_mode == 'keep':
        zero = SensorCalibration.load(args.out).zero_offset_rad
    elif zero_mode == 'value':
        if args.zero_offset_deg is None:
            print('--zero value needs --zero-offset-deg', file=sys.stderr)
            return 2
        zero = math.radians(args.zero_offset_deg)
    if zero is not None:
        cal.zero_offset_rad = float(zero)
        cal.info['zero_offset_from'] = zero_mode
    final = SensorCalibration(offset_mT=cal.offset_mT, matrix=cal.matrix, zero_offset_rad=cal.zero_offset_rad,
                              direction=cal.direction, info=cal.info)
    if emu is not None:
        final.info['emulated_truth'] = {
            'offset_mT': list(emu.offset_mT), 'scale': list(emu.scale),
            'misalignment_deg': math.degrees(emu.misalignment_rad),
            'mount_offset_deg': math.degrees(emu.mount_offset_rad)}
    header = (f'Wing-angle sensor calibration, {args.side} wing, written by wing_angle_calibrate '
              f'(bus: {args.bus}).\nLoaded by the wing_angle_sensor node (parameter calibration_file).')
    if emulated:
        header += '\nMade on the emulated sensor: re-run with --bus i2c on the robot.'
    final.save(args.out, header=header)
    print(res.report())
    print(f'zero offset ({zero_mode}): {math.degrees(final.zero_offset_rad):+.2f} deg')
    print(f'wrote {args.out}')
    return 0


if __name__ == '__main__':  # pragma: no cover
    sys.exit(main())

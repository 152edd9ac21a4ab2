"""``pca9685_oscillator``: measure the PCA9685's oscillator and write it to the config.

Every pulse width the board makes scales with its oscillator (nominal 25 MHz,
several percent off on real parts). Procedure (docs/hal.md):

1. stop ``actuator_output`` and put a test signal on a free channel::

       pca9685_oscillator --bus i2c --i2c-bus 1 --signal --channel 15 --pwm-frequency-hz 50

   (prescale from the *nominal* 25 MHz, 50 % duty; the tool prints the prescale);
2. measure that output's frequency with a frequency counter, scope or logic analyser;
3. compute and store::

       pca9685_oscillator --measured-frequency-hz 51.37 --prescale 121 \\
           --update config/hal_actuator_output.yaml

   or from a measured pulse width: ``--measured-pulse-us 1460 --counts 300 --prescale 121``.

``--bus emulated --emulated-oscillator-hz 25.75e6`` runs step 1-2 against the
register emulator (it "measures" the emulated chip's output) to show the loop.
"""

from __future__ import annotations

import argparse
import re
import sys

from . import pca9685 as reg


def update_yaml(path: str, osc_hz: float) -> None:
    with open(path, encoding='utf-8') as fh:
        text = fh.read()
    new, n = re.subn(r'(^\s*oscillator_hz:\s*)([-+0-9.eE]+)', lambda m: f'{m.group(1)}{osc_hz:.1f}', text,
                     count=1, flags=re.M)
    if n != 1:
        raise SystemExit(f'{path}: no oscillator_hz line to update')
    with open(path, 'w', encoding='utf-8') as fh:
        fh.write(new)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='pca9685_oscillator', description=__doc__.split('\n')[0])
    ap.add_argument('--bus', choices=('i2c', 'emulated'), default=None)
    ap.add_argument('--i2c-bus', type=int, default=1)
    ap.add_argument('--address', type=lambda s: int(s, 0), default=reg.DEFAULT_ADDRESS)
    ap.add_argument('--signal', action='store_true', help='output the 50 %% test signal on --channel')
    ap.add_argument('--channel', type=int, default=15)
    ap.add_argument('--pwm-frequency-hz', type=float, default=50.0)
    ap.add_argument('--emulated-oscillator-hz', type=float, default=reg.NOMINAL_OSC_HZ * 1.03)
    ap.add_argument('--measured-frequency-hz', type=float)
    ap.add_argument('--measured-pulse-us', type=float)
    ap.add_argument('--counts', type=int, help='counts of the measured pulse (2048 for the test signal)')
    ap.add_argument('--prescale', type=int)
    ap.add_argument('--update', help='parameter YAML whose oscillator_hz to rewrite')
    a = ap.parse_args(argv)

    prescale = a.prescale if a.prescale is not None else reg.prescale_for(a.pwm_frequency_hz)
    measured_f = a.measured_frequency_hz
    if a.bus is not None:
        from .emulated_bus import EmulatedBus, RealClock, VirtualClock
        if a.bus == 'emulated':
            from .pca9685_emulator import Pca9685Emulator
            emu = Pca9685Emulator(address=a.address, osc_true_hz=a.emulated_oscillator_hz)
            bus = EmulatedBus([emu], clock=VirtualClock())
            clock = bus.clock
        else:
            from .i2c import Smbus2Bus
            bus, clock, emu = Smbus2Bus(a.i2c_bus), RealClock(), None
        drv = reg.Pca9685(bus, address=a.address, osc_hz=reg.NOMINAL_OSC_HZ, clock=clock)
        drv.init(a.pwm_frequency_hz)
        prescale = drv.prescale
        bus.write(a.address, bytes([reg.led_base(a.channel)]) + reg.channel_bytes(0, reg.COUNTS // 2))
        print(f'channel {a.channel}: 50 % duty, prescale {prescale} '
              f'(nominal {reg.pwm_frequency(prescale):.3f} Hz at 25 MHz)')
        if emu is not None and measured_f is None:
            measured_f = emu.frequency_hz()
            print(f'emulated measurement: {measured_f:.4f} Hz')
        elif measured_f is None:
            print('measure the output frequency now, then run again with --measured-frequency-hz')
            return 0
    if measured_f is not None:
        osc = reg.oscillator_from_measured_pwm(measured_f, prescale)
    elif a.measured_pulse_us is not None and a.counts:
        osc = reg.oscillator_from_measured_pulse(a.measured_pulse_us * 1e-6, a.counts, prescale)
    else:
        ap.error('give --measured-frequency-hz, or --measured-pulse-us with --counts, or --bus to drive a signal')
        return 2
    err = (osc / reg.NOMINAL_OSC_HZ - 1.0) * 100.0
    print(f'oscillator: {osc:.1f} Hz ({err:+.2f} % from 25 MHz)')
    if not 20e6 <= osc <= 30e6:
        print('that is outside 20-30 MHz: check the measurement and the prescale', file=sys.stderr)
        return 1
    if a.update:
        update_yaml(a.update, osc)
        print(f'wrote oscillator_hz: {osc:.1f} to {a.update}')
    return 0


if __name__ == '__main__':  # pragma: no cover
    sys.exit(main())

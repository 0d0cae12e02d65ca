"""
``spark_emulator``: emulated SPARK MAX devices on a CAN bus, for benches and tests.

Example, a robot's eight SPARKs on a virtual SocketCAN interface::

    sudo ip link add dev vcan0 type vcan && sudo ip link set vcan0 up
    spark_emulator --channel vcan0 --drive-ids 1 3 5 7 --steer-ids 2 4 6 8

then start the ``hardware`` node with ``can_channel:=vcan0``. Runs until SIGINT or SIGTERM.
``--reset-after 6:10`` resets device 6 ten seconds after the start (a brown-out: its
configuration is lost), to watch the node reconfigure it; ``--heartbeat-locked 3`` and
``--duplicate 4`` show the start-up refusing a locked device and two devices on one id.
"""

import argparse
import math
import signal
import sys
import threading
import time

import can

from swerve_icr_ros.spark.emulator import (CIM_DRIVE, EmulatedSpark, PG71_STEER,
                                           SparkMaxEmulator)


def parse_args(args=None) -> argparse.Namespace:
    """Parse the command line."""
    parser = argparse.ArgumentParser(
        prog='spark_emulator', description=__doc__.split('\n')[0],
        formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--interface', default='socketcan',
                        help='python-can interface (default: socketcan)')
    parser.add_argument('--channel', default='vcan0', help='CAN channel (default: vcan0)')
    parser.add_argument('--drive-ids', type=int, nargs='*', default=[1, 3, 5, 7],
                        help='CAN ids of emulated drive SPARKs (CIM model)')
    parser.add_argument('--steer-ids', type=int, nargs='*', default=[2, 4, 6, 8],
                        help='CAN ids of emulated steer SPARKs (PG71 model)')
    parser.add_argument('--steer-offsets', type=float, nargs='*', default=[],
                        help='absolute-sensor zero of each steer, rad (default 0)')
    parser.add_argument('--old-firmware', type=int, nargs='*', default=[], metavar='ID',
                        help='devices that report firmware 1.5.2')
    parser.add_argument('--silent', type=int, nargs='*', default=[], metavar='ID',
                        help='devices that send nothing')
    parser.add_argument('--fault', type=int, nargs='*', default=[], metavar='ID',
                        help='devices with an active sensor fault')
    parser.add_argument('--fail-parameter', nargs='*', default=[], metavar='ID:PARAM',
                        help='refuse writes of parameter PARAM (number) on device ID')
    parser.add_argument('--reset-after', nargs='*', default=[], metavar='ID:SECONDS',
                        help='reset device ID (configuration lost) SECONDS after the start')
    parser.add_argument('--heartbeat-locked', type=int, nargs='*', default=[], metavar='ID',
                        help='devices locked to a roboRIO heartbeat (they ignore ours)')
    parser.add_argument('--duplicate', type=int, nargs='*', default=[], metavar='ID',
                        help='CAN ids answered by two devices (two unique ids)')
    return parser.parse_args(args)


def reset_schedule(options: argparse.Namespace) -> list:
    """Return the ``(device, seconds)`` resets the options ask for, soonest first."""
    schedule = []
    for item in options.reset_after:
        device, _, seconds = item.partition(':')
        schedule.append((int(device), float(seconds)))
    return sorted(schedule, key=lambda entry: entry[1])


def build_devices(options: argparse.Namespace) -> list:
    """Return the :class:`EmulatedSpark` list the options describe."""
    failing = {}
    for item in options.fail_parameter:
        device, _, parameter = item.partition(':')
        failing[int(device)] = int(parameter)
    offsets = list(options.steer_offsets) + [0.0] * len(options.steer_ids)
    devices = [EmulatedSpark(d, CIM_DRIVE) for d in options.drive_ids]
    devices += [EmulatedSpark(d, PG71_STEER, analog_offset=math.fmod(offset, 2 * math.pi))
                for d, offset in zip(options.steer_ids, offsets)]
    for device in devices:
        number = device.device
        if number in options.old_firmware:
            device.firmware = (1, 5, 2)
        device.silent = number in options.silent
        if number in options.fault:
            device.active_faults = 1 << 2  # sensor fault
        device.failing_parameter = failing.get(number)
        device.heartbeat_locked = number in options.heartbeat_locked
        if number in options.duplicate:
            device.twin_unique_id = 0x7E000000 + number
    return devices


def main(args=None) -> int:
    """Run the emulator until SIGINT or SIGTERM; exit code 0."""
    options = parse_args(args)
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    with can.Bus(interface=options.interface, channel=options.channel) as bus:
        devices = build_devices(options)
        unknown = {d for d, _ in reset_schedule(options)} - {d.device for d in devices}
        if unknown:
            print(f'spark_emulator: --reset-after names unknown devices {sorted(unknown)}',
                  file=sys.stderr)
            return 2
        with SparkMaxEmulator(bus, devices) as emulator:
            print(f'spark_emulator: {len(devices)} SPARK MAX on '
                  f'{options.interface}:{options.channel}', flush=True)
            started = time.monotonic()
            for device, seconds in reset_schedule(options):
                if stop.wait(max(0.0, started + seconds - time.monotonic())):
                    break
                emulator.reset(device)
                print(f'spark_emulator: device {device} reset', flush=True)
            stop.wait()
    return 0


if __name__ == '__main__':
    sys.exit(main())

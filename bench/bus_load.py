"""
CAN bus load: frames counted on a virtual bus next to the estimate from the rates.

Four modules' SPARKs are emulated; SparkDriveIO starts against them and is written at its
configured rate for a few seconds while a third bus on the same virtual channel counts every
frame. The measured rate should sit at or just under the estimate (the estimate counts every
periodic frame at its nominal rate; Python timers on a loaded machine only run late).
"""

import time
import uuid

import can

from swerve_icr_ros.drive.interface import ModuleTarget
from swerve_icr_ros.spark.bus_load import estimate_bus_load, frame_bits
from swerve_icr_ros.spark.config import CanBusConfig, SparkDriveConfig, SparkModule
from swerve_icr_ros.spark.drive_io import SparkDriveIO
from swerve_icr_ros.spark.emulator import (CIM_DRIVE, EmulatedSpark, PG71_STEER,
                                           SparkMaxEmulator)

SECONDS = 3.0
NAMES = ('rear_left', 'front_left', 'front_right', 'rear_right')
WRITE_RATE = 50.0  # Hz, the hardware node's update_rate default


def run() -> str:
    """Measure the frame rate of a running drive and return a printable report."""
    config = SparkDriveConfig()
    bitrate = CanBusConfig().can_bitrate
    modules = [SparkModule(name, drive_id=1 + 2 * i, steer_id=2 + 2 * i)
               for i, name in enumerate(NAMES)]
    devices = []
    for module in modules:
        devices += [EmulatedSpark(module.drive_id, CIM_DRIVE),
                    EmulatedSpark(module.steer_id, PG71_STEER)]
    channel = f'bench-bus-load-{uuid.uuid4().hex}'
    with can.Bus(interface='virtual', channel=channel) as emulator_bus, \
            can.Bus(interface='virtual', channel=channel) as io_bus, \
            can.Bus(interface='virtual', channel=channel) as monitor, \
            SparkMaxEmulator(emulator_bus, devices):
        io = SparkDriveIO.on_bus(io_bus, modules, config, write_rate=WRITE_RATE)
        io.start()
        try:
            while monitor.recv(timeout=0) is not None:
                pass  # start-up traffic is not steady-state load
            frames = bits = 0
            start = time.monotonic()
            next_write = start
            while (now := time.monotonic()) < start + SECONDS:
                if now >= next_write:
                    io.write([ModuleTarget(0.3, 5.0)] * len(modules))
                    next_write += 1.0 / WRITE_RATE
                message = monitor.recv(timeout=max(0.0, next_write - time.monotonic()))
                while message is not None:
                    frames += 1
                    bits += frame_bits(len(message.data))
                    message = monitor.recv(timeout=0)
            elapsed = time.monotonic() - start
        finally:
            io.close()
    estimate = estimate_bus_load(config, len(modules), WRITE_RATE, bitrate)
    # The emulator sends no legacy status broadcast (1/s per device); take it out.
    background = 2 * len(modules) * 1.0
    measured_rate = frames / elapsed
    measured_percent = 100.0 * bits / elapsed / bitrate
    return '\n'.join([
        f'{len(modules)} modules, heartbeat {1 / config.heartbeat_period:.0f} Hz, '
        f'setpoints {WRITE_RATE:.0f} Hz, status periods {list(config.status_periods)} ms',
        f'estimate : {estimate}',
        f'           ({estimate.frames_per_second - background:.0f} frames/s without the '
        'legacy status broadcast the emulator does not send)',
        f'measured : {measured_rate:.0f} frames/s, {measured_percent:.1f} % of '
        f'{bitrate / 1e6:g} Mbit/s over {elapsed:.1f} s on a virtual bus',
        f'ratio    : {measured_rate / (estimate.frames_per_second - background):.2f} '
        'of the estimate'])


if __name__ == '__main__':
    print(run())

"""SparkDriveIO over a recording fake backend: the IO needs nothing but the backend seam."""

import math
import time

import pytest

from swerve_icr_ros.drive.interface import ModuleTarget
from swerve_icr_ros.spark.backend import (BusCounters, DeviceFeedback, FirmwareVersion,
                                          MotorControllerBackend)
from swerve_icr_ros.spark.config import CanBusConfig, SparkDriveConfig, SparkModule
from swerve_icr_ros.spark.drive_io import SparkDriveIO

FRAMES = ('STATUS_0', 'STATUS_1', 'STATUS_2', 'STATUS_3')


class RecordingBackend(MotorControllerBackend):
    """Devices that accept everything and report fresh frames with fixed values."""

    def __init__(self, ids):
        self.ids = ids
        self.sent = []  # (kind, device, value)
        self.configured = {}
        self.check = None

    def firmware_version(self, device):
        return FirmwareVersion(25, 1, 0)

    def configure(self, device, writes):
        self.configured.setdefault(device, []).extend(writes)

    def enable_status_frames(self, device, frames):
        pass

    def clear_faults(self, device):
        return True

    def send_heartbeat(self, devices):
        self.sent.append(('heartbeat', tuple(devices), None))
        return True

    def send_velocity(self, device, velocity):
        self.sent.append(('velocity', device, velocity))
        return True

    def send_position(self, device, position):
        self.sent.append(('position', device, position))
        return True

    def set_status_check(self, check):
        self.check = check

    def feedback(self, device):
        now = time.monotonic()
        return DeviceFeedback(device=device, current=1.0, primary_velocity=0.0,
                              primary_position=2.0, analog_position=1.0,
                              unique_ids=frozenset({device}),
                              seen={f: now for f in FRAMES})

    def counters(self):
        return BusCounters()

    def close(self):
        self.sent.append(('close', None, None))


def test_the_io_runs_on_any_backend():
    backend = RecordingBackend([1, 2])
    config = SparkDriveConfig(unique_id_wait=0.01)
    io = SparkDriveIO(backend, [SparkModule('only', drive_id=1, steer_id=2, steer_offset=1.0)],
                      config, write_rate=50.0, max_wheel_speed=5.0)
    assert backend.check is not None  # the plausibility check is installed on the backend
    io.start()
    try:
        assert set(backend.configured) == {1, 2}
        io.write([ModuleTarget(steer_angle=0.5, drive_velocity=100.0)])
        assert ('velocity', 1, 5.0) in backend.sent  # clamped to max_wheel_speed
        assert ('position', 2, pytest.approx(1.5)) in backend.sent
        inputs = io.read()
        assert inputs.ready
        (module,) = inputs.modules
        assert module.connected
        assert module.steer_angle == pytest.approx(0.0)  # sensor 1.0 at offset 1.0
        assert module.drive_position == 2.0
        assert {d.hardware_id for d in inputs.devices} == {
            'socketcan:can0 SPARK MAX 1', 'socketcan:can0 SPARK MAX 2', 'socketcan:can0'}
        assert 'only_drive 25.1.0' in io.describe()
    finally:
        io.close()
    assert backend.sent[-1] == ('close', None, None)
    assert ('heartbeat', (), None) in backend.sent  # the all-zero heartbeat at close
    assert math.isfinite(io.bus_load().percent)


def test_open_bus_names_a_bus_that_cannot_be_opened():
    bus = CanBusConfig(can_interface='no_such_interface', can_channel='nowhere0')
    with pytest.raises(RuntimeError, match='cannot open CAN bus no_such_interface:nowhere0'):
        SparkDriveIO.open_bus(bus, [SparkModule('only', drive_id=1, steer_id=2)],
                              write_rate=50.0)

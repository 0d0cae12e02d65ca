"""A SPARK that resets (brown-out, power glitch) is detected, reconfigured, and driving resumes."""

import math
import time

from can_rig import (driving_until, FAST_UNIQUE_ID, measurements, ready, spark_io_rig,
                     statuses)
import pytest

from swerve_icr_ros.drive.interface import ERROR, ModuleTarget
from swerve_icr_ros.spark import protocol
from swerve_icr_ros.spark.config import SparkDriveConfig
from swerve_icr_ros.spark.parameter_writes import drive_configuration, steer_configuration


class RecordingLog:
    """A logger that keeps (level, message) pairs, as SparkDriveIO's ``logger``."""

    def __init__(self):
        self.lines = []

    def info(self, message):
        self.lines.append(('info', message))

    def warning(self, message):
        self.lines.append(('warning', message))

    def error(self, message):
        self.lines.append(('error', message))

    def find(self, level, *words):
        return [m for lv, m in self.lines if lv == level and all(w in m for w in words)]


def holds_configuration(emulator, device, writes):
    """Return True if the emulated ``device`` holds every value of ``writes``."""
    held = emulator.state(device).parameters
    for write in writes:
        expected = write.value
        if isinstance(expected, float):
            expected = protocol.float32(expected)
        if held[int(write.parameter)] != expected:
            return False
    return True


@pytest.mark.parametrize('boot_time, status_timeout, reason', [
    (0.05, 0.5, "'has reset' warning"),  # back before status_timeout: the warning tells
    (0.3, 0.2, 'status frames stopped'),  # silent longer than status_timeout
])
def test_a_reset_device_is_reconfigured_and_driving_resumes(
        boot_time, status_timeout, reason):
    config = SparkDriveConfig(status_timeout=status_timeout, **FAST_UNIQUE_ID)
    log = RecordingLog()
    with spark_io_rig(config=config, logger=log) as rig:
        rig.io.start()
        started = time.monotonic()
        emulator = rig.emulator
        assert not emulator.state(3).has_reset  # the power-on warning was cleared at start
        targets = [ModuleTarget(0.0, 4.0)] * 2

        def running():
            # turning, and the IO has seen the warning clear since it configured the device
            seen = rig.io.backend.feedback(3).seen.get('STATUS_1', -math.inf)
            return abs(emulator.state(3).output_velocity) > 1.0 and seen > started + 0.02
        driving_until(rig.io, targets, running, 1.0)
        before = measurements(rig.io)[1].drive_position
        emulator.reset(3, boot_time=boot_time)
        assert not holds_configuration(emulator, 3, drive_configuration(config))
        # every drive stops while the device is not configured; it stays disabled
        driving_until(rig.io, targets, lambda: not ready(rig.io), 1.0)
        driving_until(rig.io, targets, lambda: emulator.state(1).setpoint == 0.0, 0.5)
        # configured again, verified, status frames on, 'has reset' cleared, healthy
        driving_until(rig.io, targets, lambda: ready(rig.io), 2.0)
        assert holds_configuration(emulator, 3, drive_configuration(config))
        state = emulator.state(3)
        assert state.enabled_statuses == 0b0111 and not state.has_reset
        assert log.find('warning', 'right_drive (CAN id 3)', reason), log.lines
        assert log.find('info', 'right_drive (CAN id 3) reconfigured')
        status = {s.name: dict(s.values) for s in rig.io.read().devices}
        assert status['right_drive']['reconfigurations'] == '1'
        assert status['right_drive']['configuration'] == 'configured'
        assert status['left_drive']['reconfigurations'] == '0'
        # driving resumes on both modules, the reset drive included (it coasted meanwhile)
        driving_until(rig.io, targets, lambda: emulator.state(1).setpoint == 4.0
                      and emulator.state(3).setpoint == -4.0, 1.0)
        driving_until(rig.io, targets,
                      lambda: emulator.state(3).output_velocity < -3.5, 1.0)
        # the device's counter restarted at 0, the wheel angle the IO reports did not
        assert measurements(rig.io)[1].drive_position >= before - 0.05


def test_a_reset_device_that_refuses_a_parameter_stays_in_error_and_drives_stay_stopped():
    config = SparkDriveConfig(reconfigure_retry=0.1, **FAST_UNIQUE_ID)
    log = RecordingLog()
    with spark_io_rig(config=config, logger=log) as rig:
        rig.io.start()
        emulator = rig.emulator
        targets = [ModuleTarget(0.3, 4.0)] * 2
        driving_until(rig.io, targets, lambda: emulator.state(1).setpoint == 4.0, 1.0)
        emulator.device(4).failing_parameter = int(protocol.Parameter.POSITION_PID_WRAP_ENABLE)
        emulator.reset(4, boot_time=0.02)

        def refused():
            return len(log.find('error', 'right_steer (CAN id 4)',
                                'POSITION_PID_WRAP_ENABLE')) >= 2  # and retried
        driving_until(rig.io, targets, refused, 2.0)
        status = statuses(rig.io)['right_steer']
        assert status.level == ERROR
        assert 'reconfiguring' in status.message
        assert 'POSITION_PID_WRAP_ENABLE' in status.message
        assert dict(status.values)['configuration'] == 'reconfiguring'
        assert not ready(rig.io)
        assert all(emulator.state(d).setpoint == 0.0 for d in (1, 3))
        assert not emulator.state(4).enabled  # no heartbeat for a device on defaults
        assert emulator.state(2).enabled  # the others keep theirs
        # once the device takes the parameter, the next attempt succeeds
        emulator.device(4).failing_parameter = None
        driving_until(rig.io, targets, lambda: ready(rig.io), 2.0)
        assert holds_configuration(emulator, 4, steer_configuration(config))
        driving_until(rig.io, targets, lambda: emulator.state(1).setpoint == 4.0, 1.0)

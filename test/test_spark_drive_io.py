"""SparkDriveIO against emulated SPARK MAX devices on a python-can virtual bus."""

import math

import can
from can_rig import (drive_for, FaultyBus, measurements, ready, spark_io_rig, statuses,
                     TEST_CONFIG, TWO_MODULES)
from conftest import wait_until
import pytest

from swerve_icr_ros.drive.interface import ERROR, ModuleTarget, OK
from swerve_icr_ros.spark import protocol
from swerve_icr_ros.spark.bus_load import estimate_bus_load, frame_bits
from swerve_icr_ros.spark.config import SparkDriveConfig
from swerve_icr_ros.spark.drive_io import SparkStartupError
from swerve_icr_ros.spark.parameter_writes import drive_configuration, steer_configuration


def test_start_writes_and_verifies_the_configuration(rig):
    config = TEST_CONFIG
    for module in TWO_MODULES:
        for device, writes, status_frames in (
                (module.drive_id, drive_configuration(config), 0b0111),
                (module.steer_id, steer_configuration(config), 0b1111)):
            state = rig.emulator.state(device)
            for write in writes:
                held = state.parameters[int(write.parameter)]
                expected = write.value
                if isinstance(expected, float):
                    expected = protocol.float32(expected)
                assert held == expected, write.parameter.name
            assert state.enabled_statuses == status_frames
            assert state.received['PARAMETER_WRITE'] == len(writes)
    assert state.parameters[protocol.Parameter.MOTOR_TYPE] == protocol.MotorType.BRUSHED
    summary = rig.io.describe()
    assert 'left_drive 25.0.3' in summary and 'right_steer 25.0.3' in summary
    assert '% of 1 Mbit/s' in summary


def test_setpoints_reach_the_right_devices_in_device_units(rig):
    targets = [ModuleTarget(steer_angle=0.5, drive_velocity=5.0),
               ModuleTarget(steer_angle=-0.25, drive_velocity=2.0)]
    rig.io.write(targets)
    emulator = rig.emulator
    wait_until(lambda: emulator.state(3).control == 'velocity', 2.0, 'a velocity setpoint')
    wait_until(lambda: emulator.state(4).control == 'position', 2.0, 'a position setpoint')
    assert emulator.state(1).setpoint == 5.0
    assert emulator.state(3).setpoint == -2.0  # inverted drive
    # sensor = sign * angle + offset, wrapped into [0, 2 pi)
    assert emulator.state(2).setpoint == pytest.approx(protocol.float32(1.5))
    assert emulator.state(4).setpoint == pytest.approx(
        protocol.float32((0.25 + 5.5) % (2 * math.pi)))


def test_measurements_follow_the_emulated_motion(rig):
    targets = [ModuleTarget(steer_angle=0.5, drive_velocity=5.0),
               ModuleTarget(steer_angle=-2.5, drive_velocity=-3.0)]
    start = rig.emulator.state(1).output_angle
    drive_for(rig.io, targets, 1.2)
    left, right = measurements(rig.io)
    assert left.steer_angle == pytest.approx(0.5, abs=0.02)
    assert right.steer_angle == pytest.approx(-2.5, abs=0.02)
    assert left.drive_velocity == pytest.approx(5.0, abs=0.05)
    assert right.drive_velocity == pytest.approx(-3.0, abs=0.05)
    # the wheel angle the IO reports is the emulated wheel's (one encoder count, 20 ms)
    travelled = rig.emulator.state(1).output_angle - start
    assert left.drive_position == pytest.approx(travelled, abs=0.15)
    assert left.drive_current > 0
    # The emulated right drive turns backwards in device terms (inverted module).
    assert rig.emulator.state(3).output_velocity == pytest.approx(3.0, abs=0.05)


def test_absolute_encoder_offset_makes_forward_zero(rig):
    # At power-on the emulated wheels point forward; the sensors read their offsets.
    wait_until(lambda: all(math.isfinite(m.steer_angle) for m in measurements(rig.io)), 2.0,
               'steer angles')
    for measurement in measurements(rig.io):
        assert measurement.steer_angle == pytest.approx(0.0, abs=0.01)


def test_steer_hold_keeps_the_last_angle(rig):
    drive_for(rig.io, [ModuleTarget(0.8, 1.0)] * 2, 0.6)
    held = rig.emulator.state(2).setpoint
    drive_for(rig.io, [ModuleTarget.stop()] * 2, 0.2)
    assert rig.emulator.state(2).setpoint == held
    assert rig.emulator.state(1).setpoint == 0.0
    assert measurements(rig.io)[0].steer_angle == pytest.approx(0.8, abs=0.02)


def test_a_silent_device_stops_every_drive_and_recovers(rig):
    targets = [ModuleTarget(0.0, 4.0)] * 2
    drive_for(rig.io, targets, 0.3)
    assert ready(rig.io)
    rig.emulator.device(4).silent = True
    wait_until(lambda: not ready(rig.io), 1.0, 'the IO not ready')
    drive_for(rig.io, targets, 0.1)
    assert rig.emulator.state(1).setpoint == 0.0
    assert rig.emulator.state(3).setpoint == 0.0
    status = statuses(rig.io)
    assert status['right_steer'].level == ERROR
    assert 'right_steer' in status['right_steer'].message
    assert status['left_drive'].level == OK
    rig.emulator.device(4).silent = False
    wait_until(lambda: ready(rig.io), 1.0, 'the IO ready')
    drive_for(rig.io, targets, 0.1)
    assert rig.emulator.state(1).setpoint == 4.0


def test_a_faulted_device_stops_every_drive(rig):
    drive_for(rig.io, [ModuleTarget(0.0, 4.0)] * 2, 0.2)
    rig.emulator.device(1).active_faults = 1 << protocol.FAULT_NAMES.index('gate driver')
    wait_until(lambda: not ready(rig.io), 1.0, 'the IO not ready')
    drive_for(rig.io, [ModuleTarget(0.0, 4.0)] * 2, 0.1)
    assert rig.emulator.state(3).setpoint == 0.0
    status = statuses(rig.io)
    assert status['left_drive'].level == ERROR
    assert 'gate driver' in status['left_drive'].message
    rig.emulator.device(1).active_faults = 0
    wait_until(lambda: ready(rig.io), 1.0, 'the IO ready')


def test_heartbeat_stops_without_writes_and_on_close(rig):
    drive_for(rig.io, [ModuleTarget(0.0, 2.0)] * 2, 0.2)
    assert all(rig.emulator.state(d).enabled for d in (1, 2, 3, 4))
    # a stalled control loop: no write() for longer than write_timeout + SPARK timeout
    wait_until(lambda: not rig.emulator.state(1).enabled, 1.0, 'device 1 disabled')
    drive_for(rig.io, [ModuleTarget(0.0, 2.0)] * 2, 0.2)
    assert rig.emulator.state(1).enabled
    rig.io.close()
    assert rig.emulator.state(1).setpoint == 0.0
    wait_until(lambda: not any(rig.emulator.state(d).enabled for d in (1, 2, 3, 4)), 0.5,
               'every device disabled')


def test_old_firmware_fails_start_naming_the_device():
    with spark_io_rig(overrides={3: {'firmware': (1, 5, 2)}}) as rig:
        with pytest.raises(SparkStartupError, match=r'right_drive \(CAN id 3\).*1\.5\.2'):
            rig.io.start()


def test_refused_parameter_fails_start_naming_device_and_parameter():
    failing = int(protocol.Parameter.POSITION_PID_WRAP_ENABLE)
    with spark_io_rig(overrides={4: {'failing_parameter': failing}}) as rig:
        with pytest.raises(SparkStartupError,
                           match=r'right_steer \(CAN id 4\).*POSITION_PID_WRAP_ENABLE'):
            rig.io.start()


def test_missing_device_fails_start():
    with spark_io_rig(overrides={2: {'silent': True}}) as rig:
        with pytest.raises(SparkStartupError, match=r'left_steer \(CAN id 2\).*answer'):
            rig.io.start()


def test_malformed_and_unknown_frames_are_counted_and_ignored(rig):
    drive_for(rig.io, [ModuleTarget(0.0, 1.0)] * 2, 0.1)
    noise = can.Bus(interface='virtual', channel=rig.channel)
    try:
        status_2 = protocol.FRAMES['STATUS_2']
        noise.send(can.Message(arbitration_id=status_2.arbitration_id(1),
                               data=b'\x00\x01', is_extended_id=True))
        noise.send(can.Message(arbitration_id=0x123, data=b'\x01', is_extended_id=False))
        noise.send(can.Message(arbitration_id=status_2.arbitration_id(40),
                               data=bytes(8), is_extended_id=True))
        wait_until(lambda: rig.io.backend.counters().unknown >= 2, 2.0, 'unknown frames')
        wait_until(lambda: rig.io.backend.counters().malformed == 1, 2.0, 'a malformed frame')
    finally:
        noise.shutdown()
    drive_for(rig.io, [ModuleTarget(0.0, 1.0)] * 2, 0.1)
    assert ready(rig.io)
    assert math.isfinite(measurements(rig.io)[0].drive_velocity)


def test_send_errors_are_counted_and_never_raise():
    with spark_io_rig(bus_class=FaultyBus) as rig:
        rig.io.start()
        rig.io_bus.failing = True
        drive_for(rig.io, [ModuleTarget(0.0, 1.0)] * 2, 0.1)
        errors = rig.io.backend.counters().send_errors
        assert errors >= 4
        assert statuses(rig.io)['can_bus'].level != OK
        rig.io_bus.failing = False
        drive_for(rig.io, [ModuleTarget(0.0, 1.0)] * 2, 0.2)
        assert rig.emulator.state(1).setpoint == 1.0
        assert rig.io.backend.counters().send_errors == errors


def test_bus_load_estimate_of_the_defaults_is_under_35_percent():
    load = estimate_bus_load(SparkDriveConfig(), module_count=4, write_rate=50.0,
                             bitrate=1_000_000)
    # sent: heartbeat 50/s + 8 setpoints at 50 Hz; received per device: 50 + 10 + 50 (+ 50
    # for STATUS_3 on steer) + 2 background (legacy status 1/s, unique id 1/s)
    assert load.transmitted_per_second == pytest.approx(50 + 400)
    assert load.received_per_second == pytest.approx(4 * (112 + 162))
    assert frame_bits(8) == 160
    assert load.percent < 35.0
    assert '%' in str(load)


def test_receive_errors_are_counted_and_receiving_resumes():
    with spark_io_rig(bus_class=FaultyBus) as rig:
        rig.io.start()
        drive_for(rig.io, [ModuleTarget(0.0, 1.0)] * 2, 0.1)
        rig.io_bus.down = True
        wait_until(lambda: rig.io.backend.counters().receive_errors >= 2, 2.0,
                   'receive errors')
        wait_until(lambda: not ready(rig.io), 1.0, 'the IO not ready')
        # stale is never passed on as a measurement
        wait_until(lambda: all(math.isnan(m.drive_velocity) and math.isnan(m.steer_angle)
                               for m in measurements(rig.io)), 0.5, 'NaN measurements')
        rig.io_bus.down = False
        wait_until(lambda: ready(rig.io), 1.0, 'the IO ready')
        drive_for(rig.io, [ModuleTarget(0.0, 1.0)] * 2, 0.2)
        assert measurements(rig.io)[0].drive_velocity == pytest.approx(1.0, abs=0.05)

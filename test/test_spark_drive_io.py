"""SparkDriveIO against emulated SPARK MAX devices on a python-can virtual bus."""

import math
import time
import uuid

import can
from can.interfaces.virtual import VirtualBus
import pytest

from swerve_icr_ros.drive.interface import ERROR, ModuleTarget, OK
from swerve_icr_ros.spark import protocol
from swerve_icr_ros.spark.bus_load import estimate_bus_load, frame_bits
from swerve_icr_ros.spark.config import SparkDriveConfig, SparkModule
from swerve_icr_ros.spark.drive_io import SparkDriveIO, SparkStartupError
from swerve_icr_ros.spark.emulator import (CIM_DRIVE, EmulatedSpark, PG71_STEER,
                                           SparkMaxEmulator)
from swerve_icr_ros.spark.parameter_writes import drive_configuration, steer_configuration

MODULES = (SparkModule('left', drive_id=1, steer_id=2, steer_offset=1.0),
           SparkModule('right', drive_id=3, steer_id=4, steer_offset=5.5,
                       drive_inverted=True, steer_inverted=True))
WRITE_RATE = 50.0  # Hz, what drive_for() calls write() at
# Emulated SPARKs broadcast their unique id every 50 ms, so start() needs to listen 0.15 s.
FAST_UNIQUE_ID = {'unique_id_wait': 0.15}
TEST_CONFIG = SparkDriveConfig(**FAST_UNIQUE_ID)


def ready(io):
    """Return ``read().ready``: every device usable."""
    return io.read().ready


def statuses(io):
    """Return ``{name: DeviceStatus}`` of the latest read()."""
    return {s.name: s for s in io.read().devices}


def measurements(io):
    """Return the module measurements of the latest read()."""
    return io.read().modules


def wait_until(predicate, timeout=2.0, period=0.01):
    """Poll ``predicate`` until it is true or ``timeout`` s have passed; return its value."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value or time.monotonic() > deadline:
            return value
        time.sleep(period)


def drive_for(io, targets, seconds, rate=50.0):
    """Call write() at ``rate`` Hz for ``seconds``, as a control loop does."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        io.write(targets)
        time.sleep(1.0 / rate)


def driving_until(io, targets, predicate, timeout):
    """Call write() at 50 Hz until ``predicate()`` holds; return its last value."""
    def step():
        io.write(targets)
        return predicate()
    return wait_until(step, timeout=timeout, period=0.02)


def emulated_devices(modules, overrides):
    """
    Return an emulated drive (CIM) and steer (PG71) SPARK per module.

    The steer's absolute sensor zero is put where the module's offset says it is, so that
    a calibrated robot reads 0 when the emulated wheel points forward.
    """
    devices = []
    for module in modules:
        devices.append(EmulatedSpark(module.drive_id, CIM_DRIVE,
                                     **overrides.get(module.drive_id, {})))
        devices.append(EmulatedSpark(module.steer_id, PG71_STEER,
                                     analog_offset=module.steer_offset,
                                     **overrides.get(module.steer_id, {})))
    return devices


class Rig:
    """A virtual bus with an emulator on one end and a SparkDriveIO on the other."""

    def __init__(self, modules=MODULES, config=TEST_CONFIG, overrides=None,
                 io_bus=None, logger=None, **io_options):
        channel = f'spark-test-{uuid.uuid4().hex}'
        self.emulator_bus = can.Bus(interface='virtual', channel=channel)
        self.io_bus = io_bus(channel) if io_bus else can.Bus(interface='virtual',
                                                             channel=channel)
        self.channel = channel
        self.emulator = SparkMaxEmulator(self.emulator_bus,
                                         emulated_devices(modules, overrides or {}),
                                         unique_id_period=0.05)
        self.emulator.start()
        self.io = SparkDriveIO.on_bus(self.io_bus, modules, config, write_rate=WRITE_RATE,
                                      logger=logger, **io_options)

    def close(self):
        self.io.close()
        self.emulator.stop()
        self.io_bus.shutdown()
        self.emulator_bus.shutdown()


@pytest.fixture
def rig():
    rig = Rig()
    rig.io.start()
    yield rig
    rig.close()


def make_rig(**kwargs):
    return Rig(**kwargs)


def test_start_writes_and_verifies_the_configuration(rig):
    config = TEST_CONFIG
    for module in MODULES:
        for device, writes, statuses in (
                (module.drive_id, drive_configuration(config), 0b0111),
                (module.steer_id, steer_configuration(config), 0b1111)):
            state = rig.emulator.state(device)
            for write in writes:
                held = state.parameters[int(write.parameter)]
                expected = write.value
                if isinstance(expected, float):
                    expected = protocol.float32(expected)
                assert held == expected, write.parameter.name
            assert state.enabled_statuses == statuses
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
    assert wait_until(lambda: emulator.state(3).control == 'velocity')
    assert wait_until(lambda: emulator.state(4).control == 'position')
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
    assert wait_until(lambda: all(math.isfinite(m.steer_angle) for m in measurements(rig.io)))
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
    assert wait_until(lambda: not ready(rig.io), timeout=1.0)
    drive_for(rig.io, targets, 0.1)
    assert rig.emulator.state(1).setpoint == 0.0
    assert rig.emulator.state(3).setpoint == 0.0
    status = statuses(rig.io)
    assert status['right_steer'].level == ERROR
    assert 'right_steer' in status['right_steer'].message
    assert status['left_drive'].level == OK
    rig.emulator.device(4).silent = False
    assert wait_until(lambda: ready(rig.io), timeout=1.0)
    drive_for(rig.io, targets, 0.1)
    assert rig.emulator.state(1).setpoint == 4.0


def test_a_faulted_device_stops_every_drive(rig):
    drive_for(rig.io, [ModuleTarget(0.0, 4.0)] * 2, 0.2)
    rig.emulator.device(1).active_faults = 1 << protocol.FAULT_NAMES.index('gate driver')
    assert wait_until(lambda: not ready(rig.io), timeout=1.0)
    drive_for(rig.io, [ModuleTarget(0.0, 4.0)] * 2, 0.1)
    assert rig.emulator.state(3).setpoint == 0.0
    status = statuses(rig.io)
    assert status['left_drive'].level == ERROR
    assert 'gate driver' in status['left_drive'].message
    rig.emulator.device(1).active_faults = 0
    assert wait_until(lambda: ready(rig.io), timeout=1.0)


def test_heartbeat_stops_without_writes_and_on_close(rig):
    drive_for(rig.io, [ModuleTarget(0.0, 2.0)] * 2, 0.2)
    assert all(rig.emulator.state(d).enabled for d in (1, 2, 3, 4))
    # a stalled control loop: no write() for longer than write_timeout + SPARK timeout
    assert wait_until(lambda: not rig.emulator.state(1).enabled, timeout=1.0)
    drive_for(rig.io, [ModuleTarget(0.0, 2.0)] * 2, 0.2)
    assert rig.emulator.state(1).enabled
    rig.io.close()
    assert rig.emulator.state(1).setpoint == 0.0
    assert wait_until(lambda: not any(rig.emulator.state(d).enabled for d in (1, 2, 3, 4)),
                      timeout=0.5)


def test_old_firmware_fails_start_naming_the_device():
    rig = make_rig(overrides={3: {'firmware': (1, 5, 2)}})
    try:
        with pytest.raises(SparkStartupError, match=r'right_drive \(CAN id 3\).*1\.5\.2'):
            rig.io.start()
    finally:
        rig.close()


def test_refused_parameter_fails_start_naming_device_and_parameter():
    failing = int(protocol.Parameter.POSITION_PID_WRAP_ENABLE)
    rig = make_rig(overrides={4: {'failing_parameter': failing}})
    try:
        with pytest.raises(SparkStartupError,
                           match=r'right_steer \(CAN id 4\).*POSITION_PID_WRAP_ENABLE'):
            rig.io.start()
    finally:
        rig.close()


def test_missing_device_fails_start():
    rig = make_rig(overrides={2: {'silent': True}})
    try:
        with pytest.raises(SparkStartupError, match=r'left_steer \(CAN id 2\).*answer'):
            rig.io.start()
    finally:
        rig.close()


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
        assert wait_until(lambda: rig.io.backend.counters().unknown >= 2)
        assert wait_until(lambda: rig.io.backend.counters().malformed == 1)
    finally:
        noise.shutdown()
    drive_for(rig.io, [ModuleTarget(0.0, 1.0)] * 2, 0.1)
    assert ready(rig.io)
    assert math.isfinite(measurements(rig.io)[0].drive_velocity)


class FlakyBus(VirtualBus):
    """A virtual bus that fails like a real one: a full TX queue, an interface gone down."""

    failing = False  # sends raise
    down = False  # receives raise

    def send(self, msg, timeout=None):
        if self.failing:
            raise can.CanOperationError('Transmit buffer full')
        super().send(msg, timeout)

    def _recv_internal(self, timeout):
        if self.down:
            raise can.CanOperationError('Network is down')
        return super()._recv_internal(timeout)


def test_send_errors_are_counted_and_never_raise():
    rig = make_rig(io_bus=lambda channel: FlakyBus(channel=channel))
    try:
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
    finally:
        rig.close()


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
    rig = make_rig(io_bus=lambda channel: FlakyBus(channel=channel))
    try:
        rig.io.start()
        drive_for(rig.io, [ModuleTarget(0.0, 1.0)] * 2, 0.1)
        rig.io_bus.down = True
        assert wait_until(lambda: rig.io.backend.counters().receive_errors >= 2)
        assert wait_until(lambda: not ready(rig.io), timeout=1.0)
        # stale is never passed on as a measurement
        assert wait_until(lambda: all(math.isnan(m.drive_velocity) and math.isnan(m.steer_angle)
                                      for m in measurements(rig.io)), timeout=0.5)
        rig.io_bus.down = False
        assert wait_until(lambda: ready(rig.io), timeout=1.0)
        drive_for(rig.io, [ModuleTarget(0.0, 1.0)] * 2, 0.2)
        assert measurements(rig.io)[0].drive_velocity == pytest.approx(1.0, abs=0.05)
    finally:
        rig.close()

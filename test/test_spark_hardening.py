"""
SPARK hardening against emulated devices on a python-can virtual bus (issue 8).

Limits of every drive setpoint, current limits, implausible feedback, a bus that raises
what no bus should, enable and disable, the heartbeat lock, two devices on one id, and a
start-up cut short. Speed bounds are derived here from the motor data, not taken from the
code under test.
"""

import math
import random
import signal
import struct
import threading
import time

from can_rig import (drive_for, driving_until, FAST_UNIQUE_ID, FaultyBus, spark_io_rig,
                     statuses)
from conftest import wait_until
import pytest

from swerve_icr_ros.drive.interface import ERROR, ModuleTarget
from swerve_icr_ros.spark import protocol
from swerve_icr_ros.spark.config import SparkDriveConfig
from swerve_icr_ros.spark.drive_io import SparkStartupError
from swerve_icr_ros.spark.protocol import Parameter

#: Wheel free speed of the default drive: CIM 5330 rpm through 8:1, in rad/s.
WHEEL_FREE_SPEED = 5330.0 / 8.0 * 2 * math.pi / 60.0


def bus_values(io):
    return dict(statuses(io)['can_bus'].values)


# -- setpoint limits ------------------------------------------------------------------------

@pytest.mark.parametrize('command, expected', [
    (1e6, WHEEL_FREE_SPEED), (-1e6, -WHEEL_FREE_SPEED), (1e39, WHEEL_FREE_SPEED),
    (-1e308, -WHEEL_FREE_SPEED), (math.inf, 0.0), (-math.inf, 0.0), (math.nan, 0.0),
    (12.5, 12.5)])
def test_a_drive_setpoint_is_clamped_before_packing_and_never_raises(rig, command, expected):
    drive_for(rig.io, [ModuleTarget(0.0, command), ModuleTarget(1e39, command)], 0.1)
    assert rig.emulator.state(1).setpoint == pytest.approx(expected, rel=1e-6)
    assert rig.emulator.state(3).setpoint == pytest.approx(-expected, rel=1e-6)  # inverted
    assert 0.0 <= rig.emulator.state(4).setpoint < 2 * math.pi  # a 1e39 rad steer command
    values = bus_values(rig.io)
    over = abs(command) > WHEEL_FREE_SPEED and math.isfinite(command)
    assert (int(values['drive_setpoints_clamped']) > 0) == over
    assert (int(values['drive_setpoints_non_finite']) > 0) == (not math.isfinite(command))


def test_max_wheel_speed_lowers_the_clamp():
    with spark_io_rig(max_wheel_speed=10.0) as rig:
        rig.io.start()
        drive_for(rig.io, [ModuleTarget(0.0, 1e6)] * 2, 0.3)
        assert rig.emulator.state(1).setpoint == 10.0
        assert rig.emulator.state(1).output_velocity == pytest.approx(10.0, abs=0.3)


# -- current limits -------------------------------------------------------------------------

def test_current_limits_are_written_and_verified():
    config = SparkDriveConfig(drive_current_limit=35, steer_current_limit=15,
                              **FAST_UNIQUE_ID)
    with spark_io_rig(config=config) as rig:
        rig.io.start()
        for device, limit in ((1, 35), (3, 35), (2, 15), (4, 15)):
            held = rig.emulator.state(device).parameters
            assert held[Parameter.SMART_CURRENT_STALL_LIMIT] == limit
            assert held[Parameter.SMART_CURRENT_FREE_LIMIT] == limit
            assert held[Parameter.CURRENT_CHOP] == float(limit)  # brushed mode's limit


def test_default_current_limits_are_40_a_drive_and_20_a_steer(rig):
    for device, limit in ((1, 40), (2, 20)):
        assert rig.emulator.state(device).parameters[Parameter.SMART_CURRENT_STALL_LIMIT] == limit
    # REV's factory defaults, which the SPARKs would run on otherwise: 80 A stall, 20 A free
    assert protocol.PARAMETERS[Parameter.SMART_CURRENT_STALL_LIMIT].default == 80


def test_a_refused_current_limit_fails_start_naming_it():
    failing = int(Parameter.SMART_CURRENT_STALL_LIMIT)
    with spark_io_rig(overrides={1: {'failing_parameter': failing}}) as rig:
        with pytest.raises(SparkStartupError,
                           match=r'left_drive \(CAN id 1\).*SMART_CURRENT_STALL_LIMIT'):
            rig.io.start()


# -- implausible feedback -------------------------------------------------------------------

def nan_payload():
    return struct.pack('<ff', math.nan, math.nan)


@pytest.mark.parametrize('device, frame, name', [
    (1, 'STATUS_2', 'left_drive'), (2, 'STATUS_3', 'left_steer'),
    (2, 'STATUS_2', 'left_steer')])
def test_nan_status_payloads_fault_the_device_and_never_feed_odometry(rig, device, frame,
                                                                      name):
    targets = [ModuleTarget(0.2, 3.0)] * 2
    drive_for(rig.io, targets, 0.3)
    assert rig.io.read().ready
    payload = nan_payload if frame == 'STATUS_2' else (
        lambda: bytes(4) + struct.pack('<f', math.nan))
    rig.emulator.device(device).payload_override[frame] = payload
    driving_until(rig.io, targets, lambda: not rig.io.read().ready, 1.0)
    inputs = rig.io.read()
    status = {s.name: s for s in inputs.devices}[name]
    assert status.level == ERROR and name in status.message and 'implausible' in status.message
    left, right = inputs.modules
    assert not left.connected and not left.usable
    assert all(math.isnan(v) for v in (left.steer_angle, left.drive_position,
                                       left.drive_velocity))
    assert right.connected and math.isfinite(right.drive_position)
    drive_for(rig.io, targets, 0.1)
    assert rig.emulator.state(1).setpoint == 0.0 and rig.emulator.state(3).setpoint == 0.0
    del rig.emulator.device(device).payload_override[frame]
    driving_until(rig.io, targets, lambda: rig.io.read().ready, 1.0)
    assert rig.io.read().modules[0].connected


def test_random_status_payloads_never_move_odometry_faster_than_the_wheel_can(rig):
    generator = random.Random(20261214)
    rig.emulator.device(1).payload_override['STATUS_2'] = lambda: generator.randbytes(8)
    # The wheel stands still; the fastest it could turn is the free speed with the margin.
    bound = 1.5 * WHEEL_FREE_SPEED
    readings, faulted = [], 0
    end = time.monotonic() + 1.5
    while time.monotonic() < end:
        rig.io.write([ModuleTarget(0.0, 0.0)] * 2)
        inputs = rig.io.read()
        faulted += not inputs.ready
        left = inputs.modules[0]
        if left.connected:
            readings.append((time.monotonic(), left.drive_position))
        time.sleep(0.02)
    assert faulted > 10
    assert int(bus_values(rig.io)['implausible_frames']) > 10
    for (t0, p0), (t1, p1) in zip(readings, readings[1:]):
        # a frame period either side, and the encoder's and float32's few counts
        assert abs(p1 - p0) <= bound * (t1 - t0 + 0.1) + 0.05


# -- a bus that breaks in an unexpected way ----------------------------------------------------

def test_a_bus_raising_an_unexpected_exception_is_reported_and_nothing_dies_silently():
    uncaught = []
    previous_hook = threading.excepthook
    threading.excepthook = uncaught.append
    rig = spark_io_rig(bus_class=FaultyBus)  # broken: send raises RuntimeError, no CanError
    try:
        rig.io.start()
        targets = [ModuleTarget(0.0, 2.0)] * 2
        drive_for(rig.io, targets, 0.2)
        assert rig.emulator.state(1).enabled
        rig.io_bus.broken = True
        drive_for(rig.io, targets, 0.3)  # write() must not raise either
        inputs = rig.io.read()
        bus = {s.name: s for s in inputs.devices}['can_bus']
        assert not inputs.ready
        assert bus.level == ERROR and 'RuntimeError' in bus.message
        assert 'heartbeat stopped' in bus.message
        assert not rig.emulator.state(1).enabled  # no heartbeat reaches it any more
        rig.io.set_enabled(False)  # must not raise on the broken bus either
        assert not rig.io.read().ready
        assert not uncaught
        rig.io_bus.broken = False
        rig.io.set_enabled(True)  # a new heartbeat thread
        driving_until(rig.io, targets, lambda: rig.io.read().ready, 1.0)
        driving_until(rig.io, targets, lambda: rig.emulator.state(1).enabled, 1.0)
        driving_until(rig.io, targets, lambda: rig.emulator.state(1).setpoint == 2.0, 1.0)
    finally:
        rig.close()
        threading.excepthook = previous_hook


# -- enable, disable, stall and close ----------------------------------------------------------

def heartbeats_since(emulator, since):
    return [(t, bits) for t, bits in list(emulator.heartbeats) if t >= since]


def test_disable_sends_one_all_zero_heartbeat_then_none_and_enable_drives_again(rig):
    targets = [ModuleTarget(0.0, 3.0)] * 2
    drive_for(rig.io, targets, 0.3)
    assert all(rig.emulator.state(d).enabled for d in (1, 2, 3, 4))
    before = time.monotonic()
    rig.io.set_enabled(False)
    drive_for(rig.io, targets, 0.3)  # the loop keeps writing; nothing may move
    beats = heartbeats_since(rig.emulator, before)
    zeros = [i for i, (_, bits) in enumerate(beats) if bits == 0]
    assert len(zeros) == 1 and zeros[0] == len(beats) - 1, beats  # all-zero, then none
    for device in (1, 2, 3, 4):
        state = rig.emulator.state(device)
        assert not state.enabled
        assert state.disabled_at - before <= 0.1  # on the emulator's clock
    assert rig.emulator.state(1).setpoint == 0.0
    assert dict(statuses(rig.io)['can_bus'].values)['enabled'] == 'false'
    after = time.monotonic()
    rig.io.set_enabled(True)
    driving_until(rig.io, targets, lambda: all(
        rig.emulator.state(d).enabled for d in (1, 2, 3, 4)), 0.5)
    assert all(bits == protocol.heartbeat_bitfield([1, 2, 3, 4])
               for _, bits in heartbeats_since(rig.emulator, after))
    driving_until(rig.io, targets, lambda: rig.emulator.state(1).setpoint == 3.0, 0.5)


def test_a_write_stall_disables_every_spark_with_an_all_zero_heartbeat(rig):
    drive_for(rig.io, [ModuleTarget(0.0, 2.0)] * 2, 0.2)
    wait_until(lambda: not rig.emulator.state(1).enabled, 1.0, 'device 1 disabled')
    disabled_at = rig.emulator.state(1).disabled_at
    zero_times = [t for t, bits in list(rig.emulator.heartbeats) if bits == 0]
    assert disabled_at in zero_times  # the explicit heartbeat did it, not the timeout


def test_close_sends_an_all_zero_heartbeat(rig):
    drive_for(rig.io, [ModuleTarget(0.0, 2.0)] * 2, 0.2)
    rig.io.close()
    wait_until(lambda: not rig.emulator.state(1).enabled, 0.5, 'device 1 disabled')
    time_, bits = rig.emulator.heartbeats[-1]
    assert bits == 0
    assert all(rig.emulator.state(d).disabled_at == time_ for d in (1, 2, 3, 4))


# -- refused at start ------------------------------------------------------------------------

def test_a_heartbeat_locked_device_is_refused_at_start_naming_it():
    with spark_io_rig(overrides={4: {'heartbeat_locked': True}}) as rig:
        with pytest.raises(SparkStartupError,
                           match=r'right_steer \(CAN id 4\).*PRIMARY_HEARTBEAT_LOCK'):
            rig.io.start()


def test_two_devices_on_one_id_are_refused_at_start_naming_both():
    with spark_io_rig(overrides={3: {'unique_id': 0x12345678,
                                     'twin_unique_id': 0x0BADCAFE}}) as rig:
        with pytest.raises(SparkStartupError) as raised:
            rig.io.start()
        message = str(raised.value)
        assert 'right_drive (CAN id 3)' in message and '2 devices' in message
        assert '0x12345678' in message and '0x0badcafe' in message


# -- start-up cut short ----------------------------------------------------------------------

def test_close_from_another_thread_during_start_aborts_it_cleanly():
    rig = spark_io_rig(config=SparkDriveConfig(unique_id_wait=5.0))
    outcome = []

    def start():
        try:
            rig.io.start()
            outcome.append(None)
        except Exception as error:
            outcome.append(error)

    starter = threading.Thread(target=start)
    try:
        starter.start()
        wait_until(lambda: rig.emulator.state(1).received.get('PARAMETER_WRITE', 0) > 2, 2.0,
                   'parameter writes')
        rig.io.close()
        starter.join(timeout=5.0)
        assert not starter.is_alive()
        assert isinstance(outcome[0], SparkStartupError)
        assert 'start-up interrupted' in str(outcome[0])
        assert not any(rig.emulator.state(d).enabled for d in (1, 2, 3, 4))
        assert all(bits == 0 for _, bits in list(rig.emulator.heartbeats))
        assert not [t for t in threading.enumerate()
                    if t.name in ('spark-heartbeat', 'spark-supervisor')]
    finally:
        rig.close()


def test_close_from_a_signal_handler_during_start_makes_start_raise():
    rig = spark_io_rig(config=SparkDriveConfig(unique_id_wait=5.0))
    previous = signal.signal(signal.SIGALRM, lambda *_: rig.io.close())
    try:
        signal.setitimer(signal.ITIMER_REAL, 0.3)
        with pytest.raises(SparkStartupError, match='start-up interrupted'):
            rig.io.start()
        assert not any(rig.emulator.state(d).enabled for d in (1, 2, 3, 4))
        assert rig.emulator.heartbeats and rig.emulator.heartbeats[-1][1] == 0
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        rig.close()

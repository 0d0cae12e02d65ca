"""The SPARK MAX emulator: the device rules it must obey, seen as raw frames on the bus."""

import math
import os
import signal
import subprocess
import sys
import time
import uuid

import can
from can_rig import CanRig
from conftest import wait_until
import pytest

from swerve_icr_ros.spark import protocol
from swerve_icr_ros.spark.backend import ParameterWrite
from swerve_icr_ros.spark.emulator import CIM_DRIVE, EmulatedSpark, HEARTBEAT_TIMEOUT
from swerve_icr_ros.spark.emulator_main import build_devices, parse_args, reset_schedule
from swerve_icr_ros.spark.protocol import FRAMES, Parameter
from swerve_icr_ros.spark.spark_max import SparkMaxBackend

DEVICE = 7


@pytest.fixture
def buses():
    """Yield an emulated drive SPARK and a raw bus on a fresh virtual channel."""
    with CanRig(devices=[EmulatedSpark(DEVICE, CIM_DRIVE)], client=True) as rig:
        yield rig.emulator, rig.client


def send(bus, name, device=DEVICE, **values):
    spec = FRAMES[name]
    bus.send(can.Message(arbitration_id=spec.arbitration_id(device), is_extended_id=True,
                         data=spec.encode(**values)))


def collect(bus, seconds):
    """Return ``{frame name: count}`` of the SPARK frames received within ``seconds``."""
    counts = {}
    end = time.monotonic() + seconds
    while (remaining := end - time.monotonic()) > 0:
        message = bus.recv(timeout=remaining)
        if message is None:
            break
        fields = protocol.split_frc_can_id(message.arbitration_id)
        spec = protocol.frame_for_api(fields.api_class, fields.api_index)
        if spec is not None and fields.device == DEVICE:
            counts[spec.name] = counts.get(spec.name, 0) + 1
    return counts


def receive(bus, name, timeout=1.0):
    """Return the decoded values of the next ``name`` frame; fail after ``timeout`` s."""
    spec = FRAMES[name]

    def next_frame():
        message = bus.recv(timeout=0.01)
        if message is not None and message.arbitration_id == spec.arbitration_id(DEVICE):
            return spec.decode(message.data)
        return None
    return wait_until(next_frame, timeout, f'a {name} frame', step=0)


def test_status_0_and_1_from_power_on_2_and_3_once_enabled(buses):
    emulator, client = buses
    counts = collect(client, 0.3)
    # STATUS_0 every 10 ms and STATUS_1 every 250 ms by default
    assert 20 <= counts.get('STATUS_0', 0) <= 35
    assert 1 <= counts.get('STATUS_1', 0) <= 2
    assert 'STATUS_2' not in counts and 'STATUS_3' not in counts
    send(client, 'SET_STATUSES_ENABLED', MASK=0b1100, ENABLED_BITFIELD=0b1100)
    answer = receive(client, 'SET_STATUSES_ENABLED_RESPONSE')
    assert answer == {'RESULT_CODE': 0, 'SPECIFIED_MASK': 0b1100, 'ENABLED_BITFIELD': 0b1111}
    counts = collect(client, 0.3)
    assert 10 <= counts.get('STATUS_2', 0) <= 20  # 20 ms default period
    assert 10 <= counts.get('STATUS_3', 0) <= 20


def test_status_periods_follow_their_parameters(buses):
    emulator, client = buses
    bits = protocol.parameter_to_bits(Parameter.STATUS_0_PERIOD, 50)
    send(client, 'PARAMETER_WRITE', PARAMETER_ID=int(Parameter.STATUS_0_PERIOD), VALUE=bits)
    answer = receive(client, 'PARAMETER_WRITE_RESPONSE')
    assert answer == {'PARAMETER_ID': 158, 'PARAMETER_TYPE': protocol.ParameterType.UINT32,
                      'VALUE': 50, 'RESULT_CODE': 0}
    counts = collect(client, 0.5)
    assert 8 <= counts['STATUS_0'] <= 12


def test_parameter_write_answers(buses):
    emulator, client = buses
    bits = protocol.parameter_to_bits(Parameter.P_0, 0.25)
    send(client, 'PARAMETER_WRITE', PARAMETER_ID=int(Parameter.P_0), VALUE=bits)
    answer = receive(client, 'PARAMETER_WRITE_RESPONSE')
    assert answer['PARAMETER_TYPE'] == protocol.ParameterType.FLOAT
    assert protocol.parameter_from_bits(Parameter.P_0, answer['VALUE']) == 0.25
    assert emulator.state(DEVICE).parameters[Parameter.P_0] == 0.25
    send(client, 'PARAMETER_WRITE', PARAMETER_ID=4, VALUE=1)  # a reserved id
    assert receive(client, 'PARAMETER_WRITE_RESPONSE')['RESULT_CODE'] == \
        protocol.ParameterResult.INVALID_ID
    emulator.device(DEVICE).failing_parameter = int(Parameter.P_0)
    send(client, 'PARAMETER_WRITE', PARAMETER_ID=int(Parameter.P_0), VALUE=0)
    answer = receive(client, 'PARAMETER_WRITE_RESPONSE')
    assert answer['RESULT_CODE'] == protocol.ParameterResult.INVALID
    assert protocol.parameter_from_bits(Parameter.P_0, answer['VALUE']) == 0.25


def test_firmware_request_is_a_remote_frame(buses):
    emulator, client = buses
    spec = FRAMES['GET_FIRMWARE_VERSION']
    client.send(can.Message(arbitration_id=spec.arbitration_id(DEVICE), is_extended_id=True,
                            is_remote_frame=True, dlc=8))
    answer = receive(client, 'GET_FIRMWARE_VERSION')
    assert (answer['MAJOR'], answer['MINOR'], answer['BUILD']) == (25, 0, 3)


def test_heartbeat_rule_and_velocity_lag(buses):
    emulator, client = buses
    send(client, 'VELOCITY_SETPOINT', SETPOINT=3000.0)  # native rpm: no conversion set
    time.sleep(0.1)
    assert emulator.state(DEVICE).motor_rpm == 0.0  # not enabled without a heartbeat
    bits = protocol.heartbeat_bitfield([DEVICE])
    start = time.monotonic()
    rpm_at_tau = None
    while time.monotonic() - start < 0.4:
        send(client, 'SECONDARY_HEARTBEAT', device=0, ENABLED_SPARKS_BITFIELD=bits)
        if rpm_at_tau is None and time.monotonic() - start >= CIM_DRIVE.time_constant:
            rpm_at_tau = emulator.state(DEVICE).motor_rpm
        time.sleep(0.02)
    assert emulator.state(DEVICE).enabled
    assert 0.4 * 3000 < rpm_at_tau < 0.85 * 3000  # first-order lag: 63 % at tau
    assert emulator.state(DEVICE).motor_rpm == pytest.approx(3000.0, rel=0.01)
    last_beat = time.monotonic()
    wait_until(lambda: not emulator.state(DEVICE).enabled, 1.0, step=0.005, fail=False)
    disabled_after = time.monotonic() - last_beat
    assert HEARTBEAT_TIMEOUT - 0.03 <= disabled_after <= HEARTBEAT_TIMEOUT + 0.1
    time.sleep(0.3)
    assert abs(emulator.state(DEVICE).motor_rpm) < 100  # braked to a stop


def test_heartbeat_for_other_devices_does_not_enable(buses):
    emulator, client = buses
    send(client, 'SECONDARY_HEARTBEAT', device=0,
         ENABLED_SPARKS_BITFIELD=protocol.heartbeat_bitfield([DEVICE + 1]))
    time.sleep(0.02)
    assert not emulator.state(DEVICE).enabled


def test_old_firmware_ignores_the_new_frames(buses):
    emulator, client = buses
    emulator.device(DEVICE).firmware = (1, 5, 2)
    backend = SparkMaxBackend(client, [DEVICE], response_timeout=0.05, attempts=1)
    try:
        assert str(backend.firmware_version(DEVICE)) == '1.5.2'
        with pytest.raises(Exception, match='no PARAMETER_WRITE_RESPONSE'):
            backend.configure(DEVICE, [ParameterWrite(Parameter.P_0, 1.0)])
    finally:
        backend.close()


def test_position_loop_with_wrap_takes_the_short_way(buses):
    emulator, client = buses
    backend = SparkMaxBackend(client, [DEVICE])
    try:
        backend.configure(DEVICE, [
            ParameterWrite(Parameter.POSITION_CONVERSION, 2 * math.pi / CIM_DRIVE.gear_ratio),
            ParameterWrite(Parameter.CLOSED_LOOP_SENSOR, protocol.Sensor.MAIN_ENCODER),
            ParameterWrite(Parameter.POSITION_PID_WRAP_ENABLE, True),
            ParameterWrite(Parameter.POSITION_PID_MAX_INPUT, 2 * math.pi)])
        target = 2 * math.pi - 0.5  # from 0, the short way is -0.5 rad
        end = time.monotonic() + 1.5
        while time.monotonic() < end:
            backend.send_heartbeat([DEVICE])
            backend.send_position(DEVICE, target)
            time.sleep(0.02)
        assert emulator.state(DEVICE).output_angle == pytest.approx(-0.5, abs=0.01)
    finally:
        backend.close()


def test_command_line_options_build_the_devices():
    options = parse_args(['--drive-ids', '1', '3', '--steer-ids', '2', '4',
                          '--steer-offsets', '0.5', '--old-firmware', '3', '--silent', '4',
                          '--fault', '1', '--fail-parameter', '2:149',
                          '--reset-after', '4:2.5', '3:1', '--heartbeat-locked', '2',
                          '--duplicate', '3'])
    devices = {d.device: d for d in build_devices(options)}
    assert sorted(devices) == [1, 2, 3, 4]
    assert devices[2].analog_offset == 0.5 and devices[4].analog_offset == 0.0
    assert devices[3].firmware[0] < 25
    assert devices[4].silent and not devices[2].silent
    assert devices[1].active_faults and not devices[3].active_faults
    assert devices[2].failing_parameter == 149
    assert devices[2].motor.gear_ratio > devices[1].motor.gear_ratio  # PG71 vs CIM
    assert reset_schedule(options) == [(3, 1.0), (4, 2.5)]
    assert devices[2].heartbeat_locked and not devices[1].heartbeat_locked
    assert len(devices[3].unique_ids) == 2 and len(devices[4].unique_ids) == 1


def test_console_script_exits_0_on_sigterm():
    process = subprocess.Popen(
        [sys.executable, '-m', 'swerve_icr_ros.spark.emulator_main', '--interface',
         'virtual', '--channel', f'cli-{uuid.uuid4().hex}'],
        stdout=subprocess.PIPE, text=True, env=dict(os.environ, PYTHONUNBUFFERED='1'))
    try:
        banner = process.stdout.readline()
        assert '8 SPARK MAX' in banner
        process.send_signal(signal.SIGTERM)
        assert process.wait(timeout=5) == 0
    finally:
        process.kill()
        process.wait()


def test_reset_loses_the_configuration_goes_quiet_and_reports_has_reset(buses):
    emulator, client = buses
    has_reset = protocol.HAS_RESET_WARNING
    assert receive(client, 'STATUS_1')['ACTIVE_WARNINGS'] == has_reset  # from power-on
    send(client, 'CLEAR_FAULTS')
    wait_until(lambda: not emulator.state(DEVICE).has_reset, 1.0, 'has_reset cleared', step=0.005)
    bits = protocol.parameter_to_bits(Parameter.P_0, 0.25)
    send(client, 'PARAMETER_WRITE', PARAMETER_ID=int(Parameter.P_0), VALUE=bits)
    send(client, 'SET_STATUSES_ENABLED', MASK=0b0100, ENABLED_BITFIELD=0b0100)
    assert receive(client, 'SET_STATUSES_ENABLED_RESPONSE')['ENABLED_BITFIELD'] == 0b0111
    values = receive(client, 'STATUS_1')
    assert values['ACTIVE_WARNINGS'] == 0 and values['STICKY_WARNINGS'] == 0
    emulator.reset(DEVICE, boot_time=0.15)
    reset_at = time.monotonic()
    state = emulator.state(DEVICE)
    assert state.parameters[Parameter.P_0] == 0.0 and state.enabled_statuses == 0b0011
    assert state.has_reset and state.resets == 1
    # quiet while it boots (after the frames already on their way): no frame, no answer
    wait_until(lambda: client.recv(timeout=0.03) is None, 1.0, 'a quiet bus', step=0)
    assert time.monotonic() - reset_at < 0.12
    send(client, 'PARAMETER_WRITE', PARAMETER_ID=int(Parameter.P_0), VALUE=bits)
    assert client.recv(timeout=1.0) is not None
    assert time.monotonic() - reset_at >= 0.14
    assert emulator.state(DEVICE).parameters[Parameter.P_0] == 0.0  # the write was lost
    values = receive(client, 'STATUS_1')
    assert values['ACTIVE_WARNINGS'] == has_reset and values['STICKY_WARNINGS'] == has_reset
    assert 'STATUS_2' not in collect(client, 0.1)  # off again, as from power-on
    send(client, 'CLEAR_FAULTS')
    wait_until(lambda: not emulator.state(DEVICE).has_reset, 1.0, 'has_reset cleared', step=0.005)


def heartbeat(client, devices):
    send(client, 'SECONDARY_HEARTBEAT', device=0,
         ENABLED_SPARKS_BITFIELD=protocol.heartbeat_bitfield(devices))


def test_a_heartbeat_without_the_bit_disables_at_once(buses):
    emulator, client = buses
    heartbeat(client, [DEVICE])
    wait_until(lambda: emulator.state(DEVICE).enabled, 1.0, 'enabled', step=0.005)
    assert math.isnan(emulator.state(DEVICE).disabled_at)
    heartbeat(client, [])
    wait_until(lambda: not emulator.state(DEVICE).enabled, 0.05, 'disabled', step=0.005)
    when = emulator.state(DEVICE).disabled_at
    assert emulator.heartbeats[-1] == (when, 0)  # disabled by that very frame
    heartbeat(client, [DEVICE])
    wait_until(lambda: emulator.state(DEVICE).enabled, 1.0, 'enabled', step=0.005)


def test_a_heartbeat_locked_device_says_so_and_ignores_our_heartbeat(buses):
    emulator, client = buses
    emulator.device(DEVICE).heartbeat_locked = True
    wait_until(lambda: receive(client, 'STATUS_0')['PRIMARY_HEARTBEAT_LOCK'], 1.0,
               'a STATUS_0 with PRIMARY_HEARTBEAT_LOCK', step=0)  # after those sent before
    for _ in range(5):
        heartbeat(client, [DEVICE])
        time.sleep(0.01)
    assert not emulator.state(DEVICE).enabled


def test_unique_ids_are_broadcast_and_a_twin_answers_too():
    with CanRig(devices=[EmulatedSpark(DEVICE, twin_unique_id=0xBEEF)], unique_id_period=0.05,
                client=True) as rig:
        client = rig.client
        ids = set()
        spec = FRAMES['UNIQUE_ID_BROADCAST']

        def two_ids():
            message = client.recv(timeout=0.1)
            if message is not None and message.arbitration_id == spec.arbitration_id(DEVICE):
                ids.add(spec.decode(message.data)['UNIQUE_ID'])
            return len(ids) >= 2
        wait_until(two_ids, 0.5, lambda: f'two unique ids, got {ids}', step=0)
        assert ids == {0x5A000000 + DEVICE, 0xBEEF}
        # two devices, two answers to one request
        request = FRAMES['GET_FIRMWARE_VERSION']
        client.send(can.Message(arbitration_id=request.arbitration_id(DEVICE),
                                is_extended_id=True, is_remote_frame=True, dlc=8))
        assert receive(client, 'GET_FIRMWARE_VERSION') is not None
        assert receive(client, 'GET_FIRMWARE_VERSION') is not None


def test_a_payload_override_replaces_the_status_data(buses):
    emulator, client = buses
    emulator.device(DEVICE).payload_override['STATUS_0'] = lambda: b'\xff' * 8
    spec = FRAMES['STATUS_0']

    def overridden():
        message = client.recv(timeout=0.1)
        return (message is not None and message.arbitration_id == spec.arbitration_id(DEVICE)
                and bytes(message.data) == b'\xff' * 8)
    wait_until(overridden, 0.5, 'an overridden STATUS_0', step=0)


def test_a_reset_reloads_the_flash_contents_not_the_factory_defaults(buses):
    emulator, client = buses
    emulator.device(DEVICE).flash = {int(Parameter.P_0): 0.125}
    bits = protocol.parameter_to_bits(Parameter.P_0, 0.25)
    send(client, 'PARAMETER_WRITE', PARAMETER_ID=int(Parameter.P_0), VALUE=bits)
    wait_until(lambda: emulator.state(DEVICE).parameters[Parameter.P_0] == 0.25, 1.0,
               'P_0 written', step=0.005)
    emulator.reset(DEVICE, boot_time=0.01)
    state = emulator.state(DEVICE)
    assert state.parameters[Parameter.P_0] == 0.125  # burnt value, not written, not factory
    assert state.parameters[Parameter.I_0] == protocol.PARAMETERS[Parameter.I_0].default

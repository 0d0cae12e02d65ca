"""
The swerve_hardware node against emulated SPARK MAX devices on a python-can virtual bus.

The node runs in this process (the virtual bus does not cross processes) in a private ROS
context on this test process's domain, loopback only (conftest), against the CAN rig of
can_rig. The shutdown test runs the console script's main() and the emulator together in a
child process (hardware_launcher.py).
"""

import json
import math
from pathlib import Path
import select
import signal
import subprocess
import sys
import time
import uuid

from can_rig import CanRig, DRIVE_IDS, GEOMETRY, OFFSETS, STEER_IDS
from conftest import CONFIG, diagnostic_values, spin_until, wait_until
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from swerve_icr_ros.core.se2 import quaternion_from_yaw
from swerve_icr_ros.nodes.hardware_node import HardwareNode
from swerve_icr_ros.nodes.ros_common import ERROR, module_commands_message, OK
from swerve_icr_ros.spark import protocol
from swerve_icr_ros.spark.drive_io import SparkStartupError

TWO_PI = 2 * math.pi
LAUNCHER = Path(__file__).with_name('hardware_launcher.py')


class Probe:
    """Publishes module_commands and goals, records joint_states, odom and diagnostics."""

    def __init__(self, context):
        self.node = Node(f'probe_{uuid.uuid4().hex[:8]}', context=context)
        self.commands = self.node.create_publisher(JointState, 'module_commands', 10)
        self.goals = self.node.create_publisher(PoseStamped, 'goal_pose', 10)
        self.joint_states = []
        self.odom = []
        self.diagnostics = []
        self.node.create_subscription(JointState, 'joint_states', self.joint_states.append,
                                      10)
        self.node.create_subscription(Odometry, 'odom', self.odom.append, 10)
        self.node.create_subscription(DiagnosticArray, '/diagnostics',
                                      self.diagnostics.append, 10)

    def command(self, steer, drive):
        stamp = self.node.get_clock().now().to_msg()
        self.commands.publish(module_commands_message(GEOMETRY, stamp, steer, drive))

    def device_status(self, device):
        """Return the latest DiagnosticStatus named for ``device``, or None."""
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name.endswith(f': {device}'):
                    return status
        return None


@pytest.fixture
def bench():
    """Yield the emulated paper robot on a CAN rig of its own."""
    with CanRig() as bench:
        yield bench


@pytest.fixture
def running(bench, ros_context, executor):
    """Return (bench, hardware node, probe), all spinning in one executor."""
    node = HardwareNode(context=ros_context, parameter_overrides=bench.node_parameters())
    probe = Probe(ros_context)
    executor.add_node(node)
    executor.add_node(probe.node)
    return bench, node, probe


def spin_commanding(executor, probe, steer, drive, seconds, rate=25.0):
    """Spin for ``seconds`` while publishing the same command at ``rate`` Hz."""
    end = time.monotonic() + seconds
    spin_commanding_until(executor, probe, steer, drive, lambda: time.monotonic() >= end,
                          seconds + 1.0, f'{seconds} s of commands', rate)


def test_start_configures_and_reports_every_spark(running, executor):
    bench, node, probe = running
    for device in DRIVE_IDS + STEER_IDS:
        state = bench.emulator.state(device)
        assert state.parameters[protocol.Parameter.MOTOR_TYPE] == protocol.MotorType.BRUSHED
        assert state.parameters[protocol.Parameter.STATUS_0_PERIOD] == 20
        assert state.parameters[protocol.Parameter.STATUS_1_PERIOD] == 100
    for device in DRIVE_IDS:
        state = bench.emulator.state(device)
        assert state.parameters[protocol.Parameter.CLOSED_LOOP_SENSOR] == \
            protocol.Sensor.MAIN_ENCODER
        assert state.parameters[protocol.Parameter.VELOCITY_CONVERSION] == \
            pytest.approx(TWO_PI / 8.0 / 60.0)
        assert state.enabled_statuses == 0b0111
    for device in STEER_IDS:
        state = bench.emulator.state(device)
        assert state.parameters[protocol.Parameter.CLOSED_LOOP_SENSOR] == protocol.Sensor.ANALOG
        assert state.parameters[protocol.Parameter.POSITION_PID_WRAP_ENABLE] is True
        assert state.parameters[protocol.Parameter.POSITION_PID_MAX_INPUT] == \
            pytest.approx(TWO_PI)
        assert state.enabled_statuses == 0b1111
    spin_until(executor, lambda: probe.device_status('can_bus') is not None, 3.0,
               'diagnostics')
    for module, drive_id, steer_id in zip(GEOMETRY.names, DRIVE_IDS, STEER_IDS):
        for role, can_id in (('drive', drive_id), ('steer', steer_id)):
            status = probe.device_status(f'{module}_{role}')
            assert status.level == bytes([OK]), status.message
            assert status.hardware_id == f'virtual:{bench.channel} SPARK MAX {can_id}'
            values = diagnostic_values(status)
            assert values['bus_voltage'] == '12.30 V'
            assert values['firmware'] == '25.0.3'
    load = diagnostic_values(probe.device_status('can_bus'))['estimated_load']
    assert load.endswith('% of 1 Mbit/s')
    assert float(load.split(',')[1].split('%')[0]) < 35.0


def test_commands_become_setpoints_on_the_right_devices(running, executor):
    bench, node, probe = running
    steer = [0.1, 0.2, -0.3, 3.0]
    drive = [1.0, 2.0, -3.0, 4.0]
    emulator = bench.emulator
    spin_commanding(executor, probe, steer, drive, 0.1)
    spin_until(executor, lambda: emulator.state(7).setpoint == 4.0, 2.0, 'drive setpoints')
    for device, velocity in zip(DRIVE_IDS, drive):
        assert emulator.state(device).control == 'velocity'
        assert emulator.state(device).setpoint == velocity
    for device, angle, offset in zip(STEER_IDS, steer, OFFSETS):
        assert emulator.state(device).control == 'position'
        assert emulator.state(device).setpoint == pytest.approx((angle + offset) % TWO_PI,
                                                                abs=1e-6)


def test_joint_states_and_odom_follow_the_emulated_motion(running, executor):
    bench, node, probe = running
    n = GEOMETRY.module_count
    spin_commanding(executor, probe, [0.0] * n, [5.0] * n, 1.0)
    spin_until(executor, lambda: probe.odom and probe.joint_states, 1.0, 'odom')
    first_x = probe.odom[0].pose.pose.position.x
    first_wheel = probe.joint_states[0].position[n]
    spin_commanding(executor, probe, [0.0] * n, [5.0] * n, 0.5)
    joints = probe.joint_states[-1]
    assert list(joints.name[:n]) == [GEOMETRY.steer_joint(i) for i in range(n)]
    for i in range(n):
        assert joints.position[i] == pytest.approx(0.0, abs=0.02)  # offsets calibrated
        assert joints.velocity[n + i] == pytest.approx(5.0, abs=0.1)
    assert list(joints.effort) == []   # effort is N m by the message; current is in diagnostics
    spin_until(executor, lambda: probe.device_status(f'{GEOMETRY.names[0]}_drive'), 2.0,
               'device diagnostics')
    for name in GEOMETRY.names:
        current = diagnostic_values(probe.device_status(f'{name}_drive'))['current']
        assert float(current.split()[0]) > 0.0  # motor current, in A
    odom = probe.odom[-1]
    assert odom.header.frame_id == 'odom' and odom.child_frame_id == 'base_link'
    assert odom.twist.twist.linear.x == pytest.approx(0.5, abs=0.02)  # r * 5 rad/s
    assert odom.twist.twist.linear.y == pytest.approx(0.0, abs=0.01)
    # the pose integrates the wheel angle the encoders report
    travelled = GEOMETRY.wheel_radius * (joints.position[n] - first_wheel)
    assert travelled > 0.2
    assert odom.pose.pose.position.x - first_x == pytest.approx(travelled, abs=0.02)
    wheel = bench.emulator.state(1).output_angle
    assert joints.position[n] == pytest.approx(wheel, abs=0.3)


def test_command_timeout_zeroes_the_drives_and_holds_the_steer(running, executor):
    bench, node, probe = running
    emulator = bench.emulator
    spin_commanding(executor, probe, [0.5] * 4, [3.0] * 4, 0.3)
    assert emulator.state(1).setpoint == 3.0
    held = [emulator.state(d).setpoint for d in STEER_IDS]
    spin_until(executor, lambda: all(emulator.state(d).setpoint == 0.0 for d in DRIVE_IDS),
               1.0, 'zero drive setpoints after command_timeout')
    assert [emulator.state(d).setpoint for d in STEER_IDS] == held
    assert all(emulator.state(d).enabled for d in DRIVE_IDS)  # stopped, not disabled


def test_a_silent_spark_stops_every_drive_with_an_error_naming_it(running, executor):
    bench, node, probe = running
    emulator = bench.emulator
    spin_commanding(executor, probe, [0.0] * 4, [2.0] * 4, 0.3)
    assert emulator.state(7).setpoint == 2.0
    emulator.device(6).silent = True  # front_right_steer
    spin_commanding(executor, probe, [0.0] * 4, [2.0] * 4, 0.5)
    assert all(emulator.state(d).setpoint == 0.0 for d in DRIVE_IDS)
    status = probe.device_status('front_right_steer')
    assert status.level == bytes([ERROR])
    assert 'front_right_steer' in status.message
    assert probe.device_status('node').level == bytes([ERROR])
    emulator.device(6).silent = False
    spin_commanding(executor, probe, [0.0] * 4, [2.0] * 4, 0.4)
    assert all(emulator.state(d).setpoint == 2.0 for d in DRIVE_IDS)
    assert probe.device_status('front_right_steer').level == bytes([OK])


def spin_commanding_until(executor, probe, steer, drive, condition, timeout, what,
                          rate=25.0):
    """Spin while publishing the same command at ``rate`` Hz until ``condition()``."""
    next_command = 0.0

    def command_and_spin():
        nonlocal next_command
        if time.monotonic() >= next_command:
            probe.command(steer, drive)
            next_command = time.monotonic() + 1.0 / rate
        executor.spin_once(timeout_sec=0.01)
    wait_until(condition, timeout, what, step=command_and_spin)


def test_a_reset_spark_is_reconfigured_and_driving_resumes(running, executor):
    bench, node, probe = running
    emulator = bench.emulator
    steer, drive = [0.0] * 4, [2.0] * 4
    spin_commanding_until(executor, probe, steer, drive,
                          lambda: emulator.state(7).setpoint == 2.0, 2.0, 'driving')
    emulator.reset(6, boot_time=0.3)  # front_right_steer, silent longer than status_timeout
    spin_commanding_until(executor, probe, steer, drive,
                          lambda: all(emulator.state(d).setpoint == 0.0 for d in DRIVE_IDS),
                          2.0, 'every drive stopped')
    spin_commanding_until(executor, probe, steer, drive,
                          lambda: probe.device_status('node').level == bytes([ERROR]), 2.0,
                          'the node in ERROR')

    def reconfigured():
        status = probe.device_status('front_right_steer')
        return (status is not None and status.level == bytes([OK])
                and diagnostic_values(status)['reconfigurations'] == '1')
    spin_commanding_until(executor, probe, steer, drive, reconfigured, 3.0,
                          'front_right_steer reconfigured')
    state = emulator.state(6)
    assert state.parameters[protocol.Parameter.CLOSED_LOOP_SENSOR] == protocol.Sensor.ANALOG
    assert state.parameters[protocol.Parameter.POSITION_PID_WRAP_ENABLE] is True
    assert state.enabled_statuses == 0b1111 and not state.has_reset
    spin_commanding_until(executor, probe, steer, drive,
                          lambda: all(emulator.state(d).setpoint == 2.0 for d in DRIVE_IDS),
                          2.0, 'driving again')
    assert diagnostic_values(probe.device_status('front_left_steer'))['reconfigurations'] \
        == '0'


def test_a_faulted_spark_stops_every_drive(running, executor):
    bench, node, probe = running
    emulator = bench.emulator
    spin_commanding(executor, probe, [0.0] * 4, [2.0] * 4, 0.3)
    emulator.device(1).active_faults = 1 << protocol.FAULT_NAMES.index('temperature')
    spin_commanding(executor, probe, [0.0] * 4, [2.0] * 4, 0.5)
    assert all(emulator.state(d).setpoint == 0.0 for d in DRIVE_IDS)
    status = probe.device_status('rear_left_drive')
    assert status.level == bytes([ERROR]) and 'temperature' in status.message


@pytest.mark.parametrize('overrides, pattern', [
    ({5: {'firmware': (1, 5, 2)}}, r'front_right_drive \(CAN id 5\).*firmware 1\.5\.2'),
    ({2: {'failing_parameter': int(protocol.Parameter.POSITION_PID_WRAP_ENABLE)}},
     r'rear_left_steer \(CAN id 2\).*POSITION_PID_WRAP_ENABLE'),
])
def test_start_fails_naming_the_device_and_parameter(ros_context, overrides, pattern):
    with CanRig(overrides=overrides) as bench:
        with pytest.raises(SparkStartupError, match=pattern):
            HardwareNode(context=ros_context, parameter_overrides=bench.node_parameters())


def test_bad_parameters_are_named(bench, ros_context):
    with pytest.raises(ValueError, match='drive_can_ids needs 4 entries'):
        HardwareNode(context=ros_context,
                     parameter_overrides=bench.node_parameters(drive_can_ids=[1, 3, 5]))
    with pytest.raises(ValueError, match='must all differ'):
        HardwareNode(context=ros_context,
                     parameter_overrides=bench.node_parameters(steer_can_ids=[2, 4, 6, 7]))


def test_a_bus_that_cannot_open_fails_start_with_its_name(bench, ros_context):
    with pytest.raises(RuntimeError, match='cannot open CAN bus socketcan:nocan9'):
        HardwareNode(context=ros_context, parameter_overrides=[
            Parameter('can_interface', value='socketcan'),
            Parameter('can_channel', value='nocan9')])


def read_until(process, text, timeout):
    """Read the child's output lines until one contains ``text``; return them all."""
    lines = []

    def read_a_line():
        ready, _, _ = select.select([process.stdout], [], [], 0.1)
        if ready:
            line = process.stdout.readline()
            if not line:
                pytest.fail(f'the child ended before "{text}"; output:\n{"".join(lines)}')
            lines.append(line)
            return text in line
        return False
    wait_until(read_a_line, timeout, lambda: f'"{text}"; output:\n{"".join(lines)}', step=0)
    return lines


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_signal_zeroes_setpoints_then_every_spark_disables(domain_env, signum):
    process = subprocess.Popen(
        [sys.executable, str(LAUNCHER), f'shutdown-{uuid.uuid4().hex}', str(CONFIG)],
        env=domain_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        read_until(process, 'RUNNING', 20.0)
        process.send_signal(signum)
        output, _ = process.communicate(timeout=10)
        assert process.returncode == 0, output
        states = json.loads(output.split('STATES ', 1)[1].splitlines()[0])
        assert states['enabled'] == [False] * 8
        assert states['drive_setpoints'] == [0.0] * 4
        assert states['disabled_after'] < 0.5  # heartbeat gone, SPARK timeout 0.1 s
    finally:
        process.kill()
        process.communicate()


def test_controller_drives_the_emulated_robot_to_a_goal(running, executor, ros_context):
    from swerve_icr_ros.nodes.controller_node import ControllerNode
    bench, node, probe = running
    probe.node.destroy_publisher(probe.commands)   # the controller is the one commander
    controller = ControllerNode(context=ros_context, parameter_overrides=[
        Parameter('kp', value=2.0), Parameter('position_tolerance', value=0.01),
        Parameter('yaw_tolerance', value=0.01)])
    executor.add_node(controller)
    goal = PoseStamped()
    goal.header.frame_id = 'odom'
    goal.pose.position.x, goal.pose.position.y = 0.3, 0.2
    qx, qy, qz, qw = quaternion_from_yaw(0.3)
    goal.pose.orientation.x, goal.pose.orientation.y = qx, qy
    goal.pose.orientation.z, goal.pose.orientation.w = qz, qw
    spin_until(executor, lambda: probe.odom, 2.0, 'odom')

    def at_goal():
        if not probe.odom:
            return False
        pose = probe.odom[-1].pose.pose
        yaw = 2 * math.atan2(pose.orientation.z, pose.orientation.w)
        return (math.hypot(pose.position.x - 0.3, pose.position.y - 0.2) < 0.015
                and abs(yaw - 0.3) < 0.015 and abs(probe.odom[-1].twist.twist.linear.x) < 0.01)

    def publish_goal_and_spin():
        probe.goals.publish(goal)  # until the controller has it; it ignores repeats
        for _ in range(10):
            executor.spin_once(timeout_sec=0.01)
    wait_until(at_goal, 15.0, lambda: f'the goal; at {probe.odom[-1].pose.pose}',
               step=publish_goal_and_spin)
    # the odometry came from the emulated wheels: every one of them turned
    for device in DRIVE_IDS:
        assert abs(bench.emulator.state(device).output_angle) * GEOMETRY.wheel_radius > 0.05


def call_enable(executor, probe, node, value):
    """Call the hardware node's ~/enable and return the answer."""
    from std_srvs.srv import SetBool
    client = probe.node.create_client(SetBool, f'{node.get_name()}/enable')
    spin_until(executor, client.service_is_ready, 3.0, 'the enable service')
    future = client.call_async(SetBool.Request(data=value))
    spin_until(executor, future.done, 3.0, 'the enable answer')
    return future.result()


def test_enable_false_disables_every_spark_and_true_drives_again(running, executor):
    """~/enable false: every SPARK disabled within 0.1 s; true: drives on new commands."""
    bench, node, probe = running
    emulator = bench.emulator
    spin_commanding(executor, probe, [0.0] * 4, [2.0] * 4, 0.2)
    spin_until(executor, lambda: emulator.state(1).setpoint == 2.0, 2.0, 'driving')
    asked = time.monotonic()
    assert call_enable(executor, probe, node, False).success
    spin_until(executor, lambda: not any(emulator.state(d).enabled
                                         for d in DRIVE_IDS + STEER_IDS), 2.0, 'disabled')
    latest = max(emulator.state(d).disabled_at for d in DRIVE_IDS + STEER_IDS)
    assert latest - asked < 0.1 + 0.05   # the all-zero heartbeat, at most one tick late
    spin_commanding(executor, probe, [0.0] * 4, [2.0] * 4, 0.3)
    assert not any(emulator.state(d).enabled for d in DRIVE_IDS + STEER_IDS)
    assert call_enable(executor, probe, node, True).success
    spin_commanding_until(executor, probe, [0.0] * 4, [3.0] * 4,
                          lambda: all(emulator.state(d).enabled for d in DRIVE_IDS)
                          and emulator.state(1).setpoint == 3.0, 3.0, 'driving again')


def test_the_real_robot_starts_disabled(bench, ros_context, executor):
    """Without start_enabled the SPARKs get no heartbeat: commands do not move them."""
    node = HardwareNode(context=ros_context,
                        parameter_overrides=bench.node_parameters(start_enabled=False))
    probe = Probe(ros_context)
    executor.add_node(node)
    executor.add_node(probe.node)
    spin_commanding(executor, probe, [0.0] * 4, [2.0] * 4, 0.5)
    assert not any(bench.emulator.state(d).enabled for d in DRIVE_IDS + STEER_IDS)
    assert diagnostic_values(probe.device_status('node'))['enabled'] == 'False'

"""The shared drive loop's safety through the simulated hardware node (issue 8)."""

import pytest
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.drive.interface import ModuleTarget
from swerve_icr_ros.drive.loop import clamp_target
from swerve_icr_ros.nodes.ros_common import module_commands_message
from swerve_icr_ros.nodes.sim_hardware_node import SimHardwareNode

PAPER = SwerveGeometry.paper_robot()
N = PAPER.module_count
IDEAL = {'steer_time_constant': 0.0, 'drive_time_constant': 0.0, 'max_steer_rate': 0.0}


def wheel_rates(probe):
    """Return the drive joint velocities of the newest joint_states."""
    return list(probe.joint_states[-1].velocity[N:])


def drive(probe, speed):
    """Publish one command: every steer 0, every drive ``speed``."""
    probe.command_pub.publish(module_commands_message(
        PAPER, probe.node.get_clock().now().to_msg(), [0.0] * N, [speed] * N))


def keep_driving(probe, speed, condition):
    """Return a condition that publishes a command each time it is asked."""
    def check():
        drive(probe, speed)
        return condition()
    return check


def enable(probe, spin, value):
    """Call the sim's ~/enable and return the answer."""
    client = probe.node.create_client(SetBool, 'swerve_sim_hardware/enable')
    spin(client.service_is_ready, 5.0, 'the enable service')
    future = client.call_async(SetBool.Request(data=value))
    spin(future.done, 5.0, 'the enable answer')
    return future.result()


@pytest.mark.parametrize('value', [1e6, -1e6, 1e39, float('inf'), float('nan')])
def test_clamp_never_raises_and_keeps_the_limit(value):
    """Any float becomes a drive within +-Psi_max (non-finite: zero) and counts as clamped."""
    target, clamped = clamp_target(ModuleTarget(7.0, value), 10.0)
    assert clamped
    finite = value == value and abs(value) != float('inf')
    expected = (10.0 if value > 0 else -10.0) if finite else 0.0
    assert target.drive_velocity == expected
    assert target.steer_angle == pytest.approx(7.0 - 2 * 3.141592653589793)


@pytest.mark.parametrize('speed, expected', [(1e6, 10.0), (1e39, 10.0), (-1e39, -10.0)])
def test_over_limit_commands_are_clamped_and_counted(make_node, probe, spin, speed, expected):
    """1e6 and 1e39 rad/s drive at Psi_max, never beyond; the clamps show on /diagnostics."""
    make_node(SimHardwareNode, **IDEAL)
    spin(keep_driving(probe, speed, lambda: probe.joint_states
                      and wheel_rates(probe) == [expected] * N), 10.0, 'the clamped drive')
    spin(lambda: int((probe.status('swerve_sim_hardware') or {}).get('clamped_commands', 0))
         > 0, 5.0, 'clamps counted')


def test_disable_stops_at_once_and_enable_waits_for_a_new_command(make_node, probe, spin):
    """~/enable false: zero drive on the next tick; true: only a newer command drives."""
    make_node(SimHardwareNode, **IDEAL)
    spin(keep_driving(probe, 5.0, lambda: probe.joint_states
                      and wheel_rates(probe) == [5.0] * N), 10.0, 'driving')
    assert enable(probe, spin, False).success
    start = len(probe.joint_states)
    spin(lambda: len(probe.joint_states) > start + 1, 5.0, 'a tick after disable')
    assert wheel_rates(probe) == [0.0] * N
    spin(lambda: probe.status('swerve_sim_hardware')['enabled'] == 'False', 5.0,
         'disabled in diagnostics')
    assert enable(probe, spin, True).success
    start = len(probe.joint_states)
    spin(lambda: len(probe.joint_states) > start + 5, 5.0, 'ticks after enable')
    assert wheel_rates(probe) == [0.0] * N   # the command from before does not drive
    spin(keep_driving(probe, 5.0, lambda: wheel_rates(probe) == [5.0] * N), 5.0,
         'driving on a new command')


def test_start_disabled_waits_for_enable(make_node, probe, spin):
    """With start_enabled false the sim does not drive until ~/enable true."""
    make_node(SimHardwareNode, start_enabled=False, **IDEAL)
    spin(lambda: probe.joint_states and probe.status('swerve_sim_hardware'), 5.0, 'the sim')
    start = len(probe.joint_states)
    spin(keep_driving(probe, 5.0, lambda: len(probe.joint_states) > start + 20), 5.0,
         'ticks under command')
    assert wheel_rates(probe) == [0.0] * N
    assert enable(probe, spin, True).success
    spin(keep_driving(probe, 5.0, lambda: wheel_rates(probe) == [5.0] * N), 5.0, 'driving')


def test_two_commanders_hold_zero_drive(make_node, probe, spin, ros_context, executor, namespace):
    """A second publisher on module_commands: zero drive, ERROR naming both; then drive."""
    make_node(SimHardwareNode, **IDEAL)
    spin(keep_driving(probe, 5.0, lambda: probe.joint_states
                      and wheel_rates(probe) == [5.0] * N), 10.0, 'driving')
    other = Node('other_controller', namespace=namespace, context=ros_context)
    other.create_publisher(JointState, 'module_commands', 10)
    executor.add_node(other)

    def held():
        status = probe.status('swerve_sim_hardware')
        return (wheel_rates(probe) == [0.0] * N and status is not None
                and status['level'] == 2 and 'other_controller' in status['message']
                and 'probe' in status['message'])
    spin(keep_driving(probe, 5.0, held), 5.0, 'the hold with both publishers named')
    executor.remove_node(other)
    other.destroy_node()
    spin(keep_driving(probe, 5.0, lambda: wheel_rates(probe) == [5.0] * N), 5.0,
         'driving again with one commander')

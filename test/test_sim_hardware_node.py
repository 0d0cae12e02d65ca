"""The swerve_sim_hardware node on its own: a probe plays the controller."""

import math

from conftest import stamp_seconds
import numpy as np
import pytest
from rclpy.parameter import Parameter

from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.nodes.ros_common import module_commands_message, pose_from_message
from swerve_icr_ros.nodes.sim_hardware_node import SimHardwareNode

PAPER = SwerveGeometry.paper_robot()
N = PAPER.module_count
IDEAL = {'steer_time_constant': 0.0, 'drive_time_constant': 0.0, 'max_steer_rate': 0.0}


def command(probe, steer, drive, stamp=None):
    """Publish one module_commands message."""
    stamp = stamp or probe.node.get_clock().now().to_msg()
    probe.command_pub.publish(module_commands_message(PAPER, stamp, steer, drive))


def test_publishes_the_contract_topics(make_node, probe, spin):
    """joint_states, odom and sim/ground_truth with the contract's names and frames."""
    make_node(SimHardwareNode, initial_x=1.0, initial_y=-2.0, initial_yaw=0.5)
    spin(lambda: probe.joint_states and probe.odometry and probe.truth, 10.0, 'sim topics')
    joints = probe.joint_states[-1]
    assert joints.name == ([f'{m}_steer_joint' for m in PAPER.names]
                           + [f'{m}_drive_joint' for m in PAPER.names])
    assert len(joints.position) == len(joints.velocity) == 2 * N
    assert len(joints.effort) == 0   # effort is N m by the message: none is measured
    odom = probe.odometry[-1]
    assert (odom.header.frame_id, odom.child_frame_id) == ('odom', 'base_link')
    pose = pose_from_message(odom.pose.pose)
    assert (pose.x, pose.y, pose.theta) == pytest.approx((1.0, -2.0, 0.5))
    assert probe.truth[-1][1] == pytest.approx([1.0, -2.0, 0.5])


def test_a_command_drives_and_odometry_matches_ground_truth(make_node, probe, spin):
    """All wheels at 90 degrees, 5 rad/s: the robot slides left at 0.5 m/s, odom = truth."""
    make_node(SimHardwareNode, **IDEAL)

    def keep_commanding():
        command(probe, [math.pi / 2] * N, [5.0] * N)
        return probe.truth and probe.truth[-1][1][1] > 0.2
    spin(keep_commanding, 10.0, 'the robot to move 0.2 m left')
    truth = probe.truth[-1][1]
    assert abs(truth[0]) < 1e-9 and abs(truth[2]) < 1e-9
    stamp, pose = probe.truth[-1]

    def odometry_of_that_tick():
        return [m for m in probe.odometry if stamp_seconds(m.header.stamp) == stamp]
    spin(odometry_of_that_tick, 5.0, 'the odometry of the same tick')
    odometry = odometry_of_that_tick()[0]
    assert odometry.twist.twist.linear.y == pytest.approx(0.5)
    assert pose_from_message(odometry.pose.pose).as_array() == pytest.approx(pose)


def test_stale_command_stops_the_drive(make_node, probe, spin):
    """One command, then silence: after command_timeout every drive is zero, steer held."""
    make_node(SimHardwareNode, command_timeout=0.1, **IDEAL)
    spin(lambda: probe.joint_states, 10.0, 'joint states')
    command(probe, [0.3] * N, [4.0] * N)
    spin(lambda: probe.joint_states[-1].velocity[N] == pytest.approx(4.0), 5.0, 'driving')
    spin(lambda: list(probe.joint_states[-1].velocity[N:]) == [0.0] * N, 5.0, 'stopped')
    assert probe.joint_states[-1].position[:N] == pytest.approx([0.3] * N)


def test_lags_and_rate_limit(make_node, probe, spin):
    """With the default lags the steer moves at most max_steer_rate * dt per tick."""
    make_node(SimHardwareNode, max_steer_rate=2.0, update_rate=100.0)

    def keep_commanding():
        command(probe, [1.5] * N, [0.0] * N)
        return len(probe.joint_states) > 20
    spin(keep_commanding, 10.0, 'twenty ticks')
    angles = np.array([m.position[0] for m in probe.joint_states])
    assert np.all(np.diff(angles) <= 2.0 * 0.01 + 1e-12)
    assert angles[-1] > angles[0]


def test_clock_and_lockstep(make_node, probe, spin):
    """publish_clock stamps with ticks x dt; lockstep waits for the answer to each odometry."""
    make_node(SimHardwareNode, publish_clock=True, lockstep=True, update_rate=50.0,
              command_timeout=30.0, **IDEAL)
    spin(lambda: probe.odometry, 10.0, 'the first odometry')
    first = probe.odometry[0].header.stamp
    assert (first.sec, first.nanosec) == (0, 20_000_000)
    for k in range(5):   # answer each odometry with its stamp: exactly one tick each
        stamp = probe.odometry[-1].header.stamp
        command(probe, [math.pi / 2] * N, [10.0] * N, stamp)
        spin(lambda: len(probe.odometry) >= k + 2, 10.0, 'the next tick')
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in probe.odometry]
    assert stamps == pytest.approx([0.02 * (k + 1) for k in range(len(stamps))])
    assert len(probe.odometry) == 6
    assert probe.truth[-1][1][1] == pytest.approx(5 * 0.02 * 1.0)   # 5 driven ticks


def test_unknown_joint_command_is_rejected(make_node, probe, spin):
    """A module_commands naming unknown joints is ignored and counted."""
    from sensor_msgs.msg import JointState
    make_node(SimHardwareNode, **IDEAL)
    bad = JointState(name=['wheel_of_fortune_drive_joint'], position=[0.0], velocity=[9.0])

    def keep_sending():
        probe.command_pub.publish(bad)
        status = probe.status('swerve_sim_hardware')
        return status is not None and int(status['rejected_commands']) > 0
    spin(keep_sending, 10.0, 'a rejected command in diagnostics')
    assert all(v == 0.0 for v in probe.joint_states[-1].velocity[N:])


@pytest.mark.parametrize('overrides, words', [
    ({'update_rate': 0.0}, 'update_rate'),
    ({'module_y': [0.5]}, 'one entry per module'),
    ({'steer_time_constant': -0.1}, 'steer_time_constant'),
    ({'odom_frame': ''}, 'odom_frame'),
])
def test_bad_parameters_raise_clear_errors(ros_context, overrides, words):
    """Bad parameters stop the node at construction, naming what is wrong."""
    with pytest.raises(ValueError, match=words):
        SimHardwareNode(context=ros_context, parameter_overrides=[
            Parameter(k, value=v) for k, v in overrides.items()])


def test_mismatched_module_lists_exit_non_zero(processes):
    """The console script exits 1 and names the problem when the module lists disagree."""
    child = processes.start('sim_hardware', '--ros-args', '-p', 'module_x:=[0.5, 0.5]')
    output, _ = child.communicate(timeout=30)
    assert child.returncode == 1
    assert 'one entry per module' in output

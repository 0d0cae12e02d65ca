"""At home in ROS: /tf, odometry covariance, markers, robot_description, parameters (issue 11)."""

import math
import xml.etree.ElementTree as ElementTree

from conftest import CONFIG
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.nodes.controller_node import ControllerNode
from swerve_icr_ros.nodes.ros_common import module_commands_message, pose_from_message
from swerve_icr_ros.nodes.sim_hardware_node import SimHardwareNode
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

PAPER = SwerveGeometry.paper_robot()
N = PAPER.module_count
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def test_tf_matches_odometry_with_every_message(make_node, probe, spin):
    """Odom -> base_link on /tf at every odometry stamp, equal to the odometry's pose."""
    transforms = []
    probe.node.create_subscription(TFMessage, '/tf', transforms.append, 1000)
    make_node(SimHardwareNode, initial_x=0.5, initial_y=-0.25, initial_yaw=0.3)

    def drive():
        probe.command_pub.publish(module_commands_message(
            PAPER, probe.node.get_clock().now().to_msg(), [0.4] * N, [3.0] * N))
        return len(probe.odometry) > 30 and transforms
    spin(drive, 10.0, 'odometry and /tf')
    by_stamp = {(t.header.stamp.sec, t.header.stamp.nanosec): t
                for m in transforms for t in m.transforms}
    matched = 0
    for odom in probe.odometry[-20:]:
        key = (odom.header.stamp.sec, odom.header.stamp.nanosec)
        if key not in by_stamp:
            continue
        tf = by_stamp[key]
        assert (tf.header.frame_id, tf.child_frame_id) == ('odom', 'base_link')
        pose = pose_from_message(odom.pose.pose)
        assert tf.transform.translation.x == pytest.approx(pose.x, abs=1e-12)
        assert tf.transform.translation.y == pytest.approx(pose.y, abs=1e-12)
        q = tf.transform.rotation
        assert 2.0 * math.atan2(q.z, q.w) == pytest.approx(pose.theta, abs=1e-9)
        matched += 1
    assert matched >= 15   # nearly every odometry message has its transform


def test_odometry_covariance_is_positive_where_observed(make_node, probe, spin):
    """Twist and pose variances of x, y, yaw are > 0 once the robot moved; z etc. are 0."""
    make_node(SimHardwareNode)

    def drive():
        probe.command_pub.publish(module_commands_message(
            PAPER, probe.node.get_clock().now().to_msg(), [0.0] * N, [5.0] * N))
        return len(probe.odometry) > 50
    spin(drive, 10.0, 'odometry while driving')
    odom = probe.odometry[-1]
    for covariance in (np.reshape(odom.pose.covariance, (6, 6)),
                       np.reshape(odom.twist.covariance, (6, 6))):
        planar = covariance[np.ix_((0, 1, 5), (0, 1, 5))]
        assert np.all(np.linalg.eigvalsh(planar) > 0.0)   # positive definite
        assert np.allclose(covariance, covariance.T)
        assert covariance[2, 2] == covariance[3, 3] == covariance[4, 4] == 0.0
    first = np.reshape(probe.odometry[5].pose.covariance, (6, 6))
    assert np.reshape(odom.pose.covariance, (6, 6))[0, 0] > first[0, 0]   # grows with travel


def test_markers_and_robot_description(make_node, probe, spin):
    """~/markers draws footprint, one arrow per module, ICR, goal; the URDF has every joint."""
    make_node(ControllerNode)
    arrays, descriptions = [], []
    probe.node.create_subscription(MarkerArray, 'swerve_controller/markers', arrays.append, 10)
    probe.node.create_subscription(String, 'robot_description', descriptions.append, LATCHED)
    spin(lambda: arrays and descriptions, 5.0, 'markers and robot_description')
    markers = arrays[-1].markers
    namespaces = [m.ns for m in markers]
    assert namespaces.count('modules') == N
    assert {'footprint', 'icr', 'goal', 'path'} <= set(namespaces)
    assert len({(m.ns, m.id) for m in markers}) == len(markers)   # unique ids
    assert all(m.action == Marker.DELETE for m in markers if m.ns in ('icr', 'goal'))
    robot = ElementTree.fromstring(descriptions[-1].data)
    joints = {j.get('name'): j for j in robot.iter('joint')}
    for i, (x, y) in enumerate(PAPER.positions):
        steer = joints[PAPER.steer_joint(i)]
        assert steer.find('parent').get('link') == 'base_link'
        origin = [float(v) for v in steer.find('origin').get('xyz').split()]
        assert origin[:2] == pytest.approx([x, y])
        drive = joints[PAPER.drive_joint(i)]
        assert drive.find('parent').get('link') == steer.find('child').get('link')
    assert len(joints) == 2 * N


def controller_kp(processes, probe, spin, *overrides):
    """Start the controller process with the parameter file and ``overrides``; its k_p."""
    ns = probe.node.get_namespace()
    child = processes.start('controller', '--ros-args', '--params-file', str(CONFIG),
                            '-r', f'__ns:={ns}', *overrides)
    spin(lambda: probe.status('swerve_controller') is not None, 20.0, 'controller status')
    kp = float(probe.status('swerve_controller')['kp'])
    code, output = processes.stop(child)
    assert code == 0, output
    return kp


@pytest.mark.parametrize('override, expected', [('kp:=1.0', 1.0), ('kp:=2', 2.0)])
def test_plain_parameter_override_wins_over_the_file(processes, probe, spin, override,
                                                     expected):
    """`--params-file swerve.yaml -p kp:=1.0` (and an integer) does what its user means."""
    assert controller_kp(processes, probe, spin, '-p', override) == expected


def test_integer_for_a_float_parameter_at_run_time(make_node, probe, spin):
    """`ros2 param set kp 3` (an integer) is taken as 3.0; a string is refused by name."""
    from rclpy.parameter import Parameter
    node = make_node(ControllerNode, kp=2)
    assert node.controller.kp == 2.0 and isinstance(node.controller.kp, float)
    result = node.set_parameters([Parameter('kp', value=3)])[0]
    assert result.successful and node.controller.kp == 3.0
    refused = node.set_parameters([Parameter('kp', value='fast')])[0]
    assert not refused.successful and 'kp' in refused.reason

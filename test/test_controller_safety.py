"""The controller under bad requests and bad odometry: a reason, a safe robot (issue 8)."""

import math

from action_msgs.msg import GoalStatus, GoalStatusArray
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.nodes.controller_node import ControllerNode
from swerve_icr_ros.nodes.send_goal import goal_message
from test_controller_node import command_after, goal_verdict, PAPER_LAW

N = SwerveGeometry.paper_robot().module_count


def send_stamped_goal(probe, x, y, yaw, age):
    """Publish a goal stamped ``age`` seconds before now; return its stamp key."""
    now = probe.node.get_clock().now().nanoseconds
    from rclpy.time import Time
    stamp = Time(nanoseconds=now - int(age * 1e9)).to_msg()
    probe.goal_pub.publish(goal_message(x, y, yaw, 'odom', stamp))
    return f'{stamp.sec}.{stamp.nanosec:09d}'


def verdict_of(probe, spin, key):
    """Play odometry at the origin until the controller judges goal ``key``."""
    def judged():
        probe.send_odometry(0.0, 0.0, 0.0)
        return probe.goal_result(key) is not None
    spin(judged, 5.0, 'a verdict')
    return probe.goal_result(key)


@pytest.mark.parametrize('age, words', [(5.0, 's old'), (-5.0, 'in the future')])
def test_stale_goal_is_rejected(make_node, probe, spin, age, words):
    """A goal stamped 5 s ago (or ahead) is refused against goal_max_age; drive stays zero."""
    make_node(ControllerNode)
    command_after(probe, spin)
    verdict = verdict_of(probe, spin, send_stamped_goal(probe, 1.0, 0.0, 0.0, age))
    assert verdict.startswith('rejected') and words in verdict
    assert probe.drive_speeds(command_after(probe, spin)) == [0.0] * N


def test_goal_before_odometry_is_rejected_not_queued(make_node, probe, spin):
    """A goal sent while no odometry exists is refused; odometry later does not start it."""
    make_node(ControllerNode)
    key = probe.send_goal(1.0, 0.0, 0.0)
    spin(lambda: probe.goal_result(key) is not None, 5.0, 'a verdict without odometry')
    assert 'no valid odometry' in probe.goal_result(key)
    for _ in range(3):
        assert probe.drive_speeds(command_after(probe, spin)) == [0.0] * N


@pytest.mark.parametrize('x', [1e308, -1e308, 1e9, 60.0])
def test_goal_outside_the_workspace_is_rejected(make_node, probe, spin, x):
    """Huge goals are refused by the workspace: never a NaN or full-speed-forever command."""
    make_node(ControllerNode)
    command_after(probe, spin)
    verdict = goal_verdict(probe, spin, x, 0.0, 0.0)
    assert verdict.startswith('rejected') and 'workspace' in verdict
    msg = command_after(probe, spin)
    assert all(math.isfinite(v) for v in probe.drive_speeds(msg))
    assert probe.drive_speeds(msg) == [0.0] * N


def test_odometry_in_another_frame_is_rejected_never_adopted(make_node, probe, spin):
    """Odometry in 'map' is not answered and counted; odom goals still work on odom odometry."""
    make_node(ControllerNode)
    start = len(probe.commands)
    for _ in range(5):
        probe.send_odometry(0.0, 0.0, 0.0, frame='map')
    spin(lambda: int((probe.status('swerve_controller') or {}).get('rejected_odometry', 0))
         >= 1, 5.0, 'rejected map odometry')
    assert all(probe.drive_speeds(m) == [0.0] * N for m in probe.commands[start:])
    assert goal_verdict(probe, spin, 1.0, 0.0, 0.0) == 'accepted'


def test_odometry_jump_stops_and_aborts(make_node, probe, spin):
    """Odometry that jumps 10 m between two messages stops the robot and aborts the goal."""
    make_node(ControllerNode)
    command_after(probe, spin)
    assert goal_verdict(probe, spin, 1.0, 0.0, 0.0) == 'accepted'
    assert max(abs(v) for v in probe.drive_speeds(command_after(probe, spin))) > 0.1
    assert probe.drive_speeds(command_after(probe, spin, (10.0, 0.0, 0.0))) == [0.0] * N
    spin(lambda: probe.status('swerve_controller')['goal_status'] == 'ABORTED', 5.0,
         'the aborted goal')
    assert 'jumped' in probe.status('swerve_controller')['goal_reason']
    assert probe.drive_speeds(command_after(probe, spin, (10.0, 0.0, 0.0))) == [0.0] * N


def status_subscription(probe, statuses, depth=10):
    """Subscribe ~/goal_status, transient local (a deep queue: see every transition)."""
    qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
    probe.node.create_subscription(GoalStatusArray, 'swerve_controller/goal_status',
                                   lambda m: statuses.append(m.status_list[0].status), qos)


def test_goal_status_transitions_and_late_subscriber(make_node, probe, spin):
    """ACCEPTED, EXECUTING, SUCCEEDED on ~/goal_status; a late subscriber gets the last."""
    node = make_node(ControllerNode, odometry_jump_margin=1.0, **PAPER_LAW)
    statuses = []
    status_subscription(probe, statuses)
    spin(lambda: node.status_pub.get_subscription_count() > 0, 5.0, 'the status subscriber')
    command_after(probe, spin)
    assert goal_verdict(probe, spin, 0.5, 0.0, 0.0) == 'accepted'
    command_after(probe, spin, (0.5, 0.0, 0.0))   # at the goal
    spin(lambda: GoalStatus.STATUS_SUCCEEDED in statuses, 5.0, 'SUCCEEDED')
    assert statuses[:3] == [GoalStatus.STATUS_ACCEPTED, GoalStatus.STATUS_EXECUTING,
                            GoalStatus.STATUS_SUCCEEDED]
    late = []
    status_subscription(probe, late, depth=1)
    spin(lambda: late, 5.0, 'the last status for a late subscriber')
    assert late == [GoalStatus.STATUS_SUCCEEDED]


def speed_and_time(probe, msg):
    """Return (the fastest |drive| of a command, its stamp in s)."""
    from conftest import stamp_seconds
    return max(abs(v) for v in probe.drive_speeds(msg)), stamp_seconds(msg.header.stamp)


def test_cancel_decelerates_to_rest_and_reports_canceled(make_node, probe, spin):
    """~/cancel: CANCELED, the drives slow to zero within max_wheel_acceleration; again: no."""
    make_node(ControllerNode, motion_profile='paper', max_wheel_acceleration=20.0)
    statuses = []
    status_subscription(probe, statuses)
    client = probe.node.create_client(Trigger, 'swerve_controller/cancel')
    command_after(probe, spin)
    assert goal_verdict(probe, spin, 1.0, 0.0, 0.0) == 'accepted'
    spin(lambda: speed_and_time(probe, command_after(probe, spin))[0] > 1.0, 10.0,
         'the drives at speed (ramping at 20 rad/s^2)')
    spin(client.service_is_ready, 5.0, 'the cancel service')
    future = client.call_async(Trigger.Request())
    spin(future.done, 5.0, 'the cancel answer')
    assert future.result().success
    spin(lambda: statuses and statuses[-1] == GoalStatus.STATUS_CANCELED, 5.0, 'CANCELED')
    last_speed, last_time = speed_and_time(probe, probe.commands[-1])
    for _ in range(2000):
        speed, now = speed_and_time(probe, command_after(probe, spin))
        assert speed <= last_speed + 1e-9   # never faster again
        assert last_speed - speed <= 20.0 * (now - last_time) * 1.01 + 1e-9   # the limit
        last_speed, last_time = speed, now
        if speed == 0.0:
            break
    assert last_speed == 0.0
    again = client.call_async(Trigger.Request())
    spin(again.done, 5.0, 'the second cancel answer')
    assert not again.result().success and 'nothing' in again.result().message


def test_sigint_while_driving_leaves_zero_drive(processes, probe, spin):
    """The controller process ended by SIGINT at speed: its last command is zero drive."""
    from conftest import CONFIG
    ns = probe.node.get_namespace()
    child = processes.start('controller', '--ros-args', '--params-file', str(CONFIG),
                            '-r', f'__ns:={ns}')
    spin(lambda: probe.node.count_subscribers(f'{ns}/odom') > 0, 20.0, 'the controller')
    spin(lambda: (probe.send_odometry(0.0, 0.0, 0.0) and False) or probe.commands, 10.0,
         'a first command')
    key = probe.send_goal(1.0, 0.0, 0.0)
    spin(lambda: (probe.send_odometry(0.0, 0.0, 0.0) and False)
         or probe.goal_result(key) == 'accepted', 10.0, 'the goal accepted')
    command_after(probe, spin)
    assert max(abs(v) for v in probe.drive_speeds(probe.commands[-1])) > 0.1
    code, output = processes.stop(child)
    assert code == 0, output
    spin(lambda: probe.drive_speeds(probe.commands[-1]) == [0.0] * N, 5.0,
         'the zero-drive command sent on exit')


def test_another_commander_is_named(make_node, probe, spin):
    """A second node publishing module_commands shows on the controller's diagnostics."""
    make_node(ControllerNode)
    probe.command_pub   # the probe becomes a second commander

    def named():
        values = probe.status('swerve_controller') or {}
        return 'probe' in values.get('other_commanders', '') and values['level'] == 1
    spin(named, 5.0, 'the other commander named, WARN')

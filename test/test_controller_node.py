"""The swerve_controller node on its own: a probe plays odometry, joint states and goals."""

import math

import numpy as np
import pytest
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.core.se2 import Pose2D
from swerve_icr_ros.nodes.controller_node import ControllerNode

PAPER = SwerveGeometry.paper_robot()
N = PAPER.module_count
#: The paper's law exactly: no planned reference, no acceleration limit worth the name.
PAPER_LAW = {'motion_profile': 'paper', 'max_wheel_acceleration': 1e4}


def command_after(probe, spin, pose=(0.0, 0.0, 0.0)):
    """Publish one odometry message and return the module_commands that answers it."""
    start = len(probe.commands)
    stamp = probe.send_odometry(*pose)

    def answers():
        return [m for m in probe.commands[start:] if m.header.stamp == stamp]
    spin(answers, 5.0, 'the answer to an odometry message')
    return answers()[0]


def goal_verdict(probe, spin, x, y, yaw, frame='odom', pose=(0.0, 0.0, 0.0)):
    """Send a goal, play odometry at ``pose`` until the controller judges it; the verdict."""
    key = probe.send_goal(x, y, yaw, frame)

    def judged():
        probe.send_odometry(*pose)
        return probe.goal_result(key) is not None
    spin(judged, 5.0, 'the verdict on the goal')
    return probe.goal_result(key)


def test_contract_joint_names_and_idle_hold(make_node, probe, spin):
    """Without a goal every drive is zero; names and NaN fields follow the contract."""
    make_node(ControllerNode)
    msg = command_after(probe, spin)
    assert msg.name == ([f'{m}_steer_joint' for m in PAPER.names]
                        + [f'{m}_drive_joint' for m in PAPER.names])
    assert np.all(np.isnan(msg.position[N:])) and np.all(np.isnan(msg.velocity[:N]))
    assert probe.drive_speeds(msg) == [0.0] * N
    spin(lambda: (probe.status('swerve_controller') or {}).get('state') == 'idle', 5.0,
         'idle diagnostics')


def test_goal_commands_are_the_master_slave_law(make_node, probe, spin):
    """The first command to the paper's goal is u = G^-1 k_p (x_d - x) at every wheel."""
    make_node(ControllerNode, kp=0.4714, steer_alignment=False, **PAPER_LAW)
    command_after(probe, spin)
    assert goal_verdict(probe, spin, 1.0, 1.0, 1.0) == 'accepted'
    msg = command_after(probe, spin)
    steer, drive = np.array(msg.position[:N]), np.array(msg.velocity[N:])
    # Independent of the library: the twist of the robot centre is k_p e (x_dot = u_tilde),
    # each wheel moves at r_dot + omega J p_i (theta = 0).
    twist = 0.4714 * np.array([1.0, 1.0, 1.0])
    for i, (a, b) in enumerate(PAPER.positions):
        v = twist[:2] + twist[2] * np.array([-b, a])
        assert abs(drive[i]) * 0.1 == pytest.approx(np.hypot(*v), rel=1e-9)
        ground = np.sign(drive[i]) * np.array([math.cos(steer[i]), math.sin(steer[i])])
        assert ground @ v / np.hypot(*v) == pytest.approx(1.0, abs=1e-9)
    # The ICR (paper eq. 1) lies on every wheel's drive axis.
    spin(lambda: probe.icr, 5.0, 'an ICR')
    icr = np.array([probe.icr[-1].point.x, probe.icr[-1].point.y])
    assert icr == pytest.approx([-1.0, 1.0], abs=1e-9)   # (x - y_dot/w, y + x_dot/w)
    for i, p in enumerate(PAPER.positions):
        axis = np.array([math.cos(steer[i]), math.sin(steer[i])])
        assert axis @ (p - icr) == pytest.approx(0.0, abs=1e-9)
    values = probe.status('swerve_controller')
    assert float(values['kp']) == pytest.approx(0.4714)
    assert float(values['scale']) == pytest.approx(1.0)
    # The paper's gain is its bound: the first command is exactly at the limit, unscaled.
    assert float(values['desaturation_scale']) == pytest.approx(1.0)
    assert float(values['steer_alignment_scale']) == pytest.approx(1.0)


@pytest.mark.parametrize('frame, x, reason', [
    ('map', 1.0, "goal frame 'map'"), ('odom', math.nan, 'not finite'),
    ('odom', math.inf, 'not finite')])
def test_bad_goal_is_rejected_and_robot_stays(make_node, probe, spin, frame, x, reason):
    """A goal in another frame or with NaN/inf is refused with a reason; drive stays zero."""
    make_node(ControllerNode, odom_timeout=5.0)   # the probe's odometry comes in bursts
    command_after(probe, spin)
    verdict = goal_verdict(probe, spin, x, 1.0, 1.0, frame=frame)
    assert verdict.startswith('rejected') and reason in verdict
    for _ in range(3):
        assert probe.drive_speeds(command_after(probe, spin)) == [0.0] * N
    assert probe.status('swerve_controller')['state'] == 'idle'


def test_empty_frame_goal_is_accepted(make_node, probe, spin):
    """An empty frame_id means the odometry frame."""
    make_node(ControllerNode)
    command_after(probe, spin)
    assert goal_verdict(probe, spin, 0.5, 0.0, 0.0, frame='') == 'accepted'
    assert max(abs(v) for v in probe.drive_speeds(command_after(probe, spin))) > 0.1


def test_goal_reached_holds_steer(make_node, probe, spin):
    """At the goal the drive is zero and the steer angles stay at their last command."""
    # the probe moves the robot at will
    make_node(ControllerNode, odometry_jump_margin=1.0, **PAPER_LAW)
    command_after(probe, spin)
    assert goal_verdict(probe, spin, 0.5, 0.0, 0.0) == 'accepted'
    moving = command_after(probe, spin, (0.4, 0.0, 0.0))
    assert max(abs(v) for v in probe.drive_speeds(moving)) > 0.1
    held = command_after(probe, spin, (0.5, 0.0, 0.0))
    assert probe.drive_speeds(held) == [0.0] * N
    assert held.position[:N] == pytest.approx(moving.position[:N])
    spin(lambda: (probe.status('swerve_controller') or {}).get('state') == 'reached', 5.0,
         'reached')


def test_watchdog_stops_and_aborts(make_node, probe, spin, executor):
    """Odometry stops: zero drive, WARN, goal aborted; odometry back: still stopped."""
    import time
    node = make_node(ControllerNode, odom_timeout=0.3)
    command_after(probe, spin)
    assert goal_verdict(probe, spin, 1.0, 0.0, 0.0) == 'accepted'
    assert max(abs(v) for v in probe.drive_speeds(command_after(probe, spin))) > 0.1
    last_odometry = time.monotonic()
    start = len(probe.commands)
    spin(lambda: any(probe.drive_speeds(m) == [0.0] * N for m in probe.commands[start:]),
         5.0, 'a watchdog stop')
    stopped = time.monotonic() - last_odometry
    stop = next(m for m in probe.commands[start:] if probe.drive_speeds(m) == [0.0] * N)
    assert all(math.isnan(p) for p in stop.position[:N])   # steer held
    # Generous bound: the timeout plus one watchdog period plus scheduling slack.
    assert stopped <= 0.3 + node.watchdog_period + 0.5
    spin(lambda: probe.status('swerve_controller')['level'] == 1, 5.0, 'WARN diagnostics')
    assert probe.status('swerve_controller')['state'] == 'odometry lost'
    resumed = command_after(probe, spin)
    assert probe.drive_speeds(resumed) == [0.0] * N   # no old goal resumes by itself
    spin(lambda: probe.status('swerve_controller')['level'] == 0, 5.0, 'OK diagnostics')
    values = probe.status('swerve_controller')
    assert (values['goal_status'], values['goal_reason']) == ('ABORTED', 'odometry lost')
    assert goal_verdict(probe, spin, 1.0, 0.0, 0.0) == 'accepted'   # a new goal drives
    assert max(abs(v) for v in probe.drive_speeds(command_after(probe, spin))) > 0.1


def test_non_finite_odometry_counts_as_missing(make_node, probe, spin):
    """Odometry with NaN is not answered; when it is all there is, the watchdog stops the robot."""
    make_node(ControllerNode, odom_timeout=0.2)
    command_after(probe, spin)
    assert goal_verdict(probe, spin, 1.0, 0.0, 0.0) == 'accepted'

    def bad_odometry_until_stop():
        probe.send_odometry(math.nan, 0.0, 0.0)
        return probe.commands and probe.drive_speeds(probe.commands[-1]) == [0.0] * N
    spin(bad_odometry_until_stop, 5.0, 'a stop under NaN odometry')
    spin(lambda: int(probe.status('swerve_controller')['rejected_odometry']) > 0, 5.0,
         'rejected odometry in diagnostics')


def joint_states(angles):
    """Return a joint_states message with the given steer angles."""
    msg = JointState()
    msg.name = [f'{m}_steer_joint' for m in PAPER.names]
    msg.position = [float(a) for a in angles]
    msg.velocity = [0.0] * N
    return msg


@pytest.mark.parametrize('alignment', [True, False])
def test_steer_alignment_uses_fresh_joint_states(make_node, probe, spin, alignment):
    """Wheels measured 90 degrees off their command: no drive with alignment, full without."""
    make_node(ControllerNode, steer_alignment=alignment, **PAPER_LAW)
    command_after(probe, spin)
    # A pure translation along x: every steer angle 0.
    assert goal_verdict(probe, spin, 1.0, 0.0, 0.0) == 'accepted'
    probe.joint_pub.publish(joint_states([math.pi / 2] * N))

    def measured_angles_used():
        command_after(probe, spin)   # a cycle that sees the measured angles
        return (probe.status('swerve_controller')['steer_alignment'] != 'on, no joint_states'
                or not alignment)
    spin(measured_angles_used, 5.0, 'joint states seen')
    # The scale from one cycle's angles slows the next cycle (within the acceleration limit).
    drive = probe.drive_speeds(command_after(probe, spin))
    if alignment:
        assert max(abs(v) for v in drive) < 1e-9
    else:
        assert min(abs(v) for v in drive) == pytest.approx(0.4714 * 1.0 / 0.1)


def test_runtime_kp_change_is_validated(make_node, probe, spin):
    """The gain kp can be tuned at run time; a negative kp is refused and the old one kept."""
    node = make_node(ControllerNode)
    result = node.set_parameters([Parameter('kp', value=1.5)])[0]
    assert result.successful
    assert node.controller.kp == 1.5
    result = node.set_parameters([Parameter('kp', value=-1.0)])[0]
    assert not result.successful
    assert node.controller.kp == 1.5
    assert not node.set_parameters([Parameter('odom_timeout', value=2.0)])[0].successful


def test_runtime_change_keeps_every_other_setting(make_node):
    """A run-time change touches only its parameter; the auto-gain cap applies to goals."""
    node = make_node(ControllerNode)
    assert node.set_parameters([Parameter('auto_gain', value=True),
                                Parameter('max_auto_kp', value=0.3)])[0].successful
    assert node.set_parameters([Parameter('yaw_tolerance', value=0.01)])[0].successful
    config = node.controller.config
    assert (config.auto_gain, config.max_auto_kp, config.yaw_tolerance) == (True, 0.3, 0.01)
    # The paper's goal has an exact bound of 0.4714 1/s; the cap of 0.3 wins.
    kp = node.controller.set_goal(Pose2D(1.0, 1.0, 1.0), Pose2D(0.0, 0.0, 0.0))
    assert kp == pytest.approx(0.3)
    assert not node.set_parameters([Parameter('max_auto_kp', value=0.0)])[0].successful
    assert node.controller.config.max_auto_kp == 0.3


@pytest.mark.parametrize('overrides, words', [
    ({'kp': -1.0}, 'kp'),
    ({'module_x': [0.5, 0.5]}, 'one entry per module'),
    ({'master_module': 'middle'}, 'master_module'),
    ({'odom_timeout': 0.0}, 'odom_timeout'),
])
def test_bad_parameters_raise_clear_errors(ros_context, overrides, words):
    """Bad parameters stop the node at construction, naming what is wrong."""
    with pytest.raises(ValueError, match=words):
        ControllerNode(context=ros_context, parameter_overrides=[
            Parameter(k, value=v) for k, v in overrides.items()])


def test_bad_parameter_exits_non_zero(processes):
    """The console script exits 1 with the reason when a parameter is bad."""
    child = processes.start('controller', '--ros-args', '-p', 'kp:=-1.0')
    output, _ = child.communicate(timeout=30)
    assert child.returncode == 1
    assert 'cannot run: parameter kp' in output

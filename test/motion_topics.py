"""
The motion contract's topics for the in-process node tests, and checks derived here.

:class:`MotionProbe` adds to conftest's Probe what the motion tests need: ``follow_path``,
``cmd_vel`` and ``~/cancel`` out; ``~/goal_status``, ``~/control`` and ``/rosout`` in. The
checks (wheel limits, rigid wheel vectors about u, cross-track) are written from the
definitions, not from the code under test.
"""

import math

from conftest import stamp_seconds, wait_until
import numpy as np

from swerve_icr_ros.core.kinematics import SwerveGeometry

PAPER = SwerveGeometry.paper_robot()
N = PAPER.module_count
PSI_MAX = PAPER.max_wheel_speed
A_MAX = 20.0          # max_wheel_acceleration, the shared default (rad/s^2)
DT = 0.01             # the simulation's tick (update_rate 100 Hz)
#: Lockstep on the simulation's own clock, as fast as the loop goes.
FAST = {'lockstep': True, 'publish_clock': True, 'real_time_factor': 50.0,
        'command_timeout': 1.0}
ACCEPTED, EXECUTING, SUCCEEDED, CANCELED, ABORTED = 1, 2, 4, 5, 6


class MotionProbe:
    """Publishers and recorders of the motion topics on the probe's node."""

    def __init__(self, probe, executor):
        """Subscribe and advertise on ``probe.node`` (the test's namespace)."""
        from action_msgs.msg import GoalStatusArray
        from geometry_msgs.msg import TwistStamped
        from nav_msgs.msg import Path
        from rcl_interfaces.msg import Log
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from std_srvs.srv import Trigger

        self.probe, self.executor, node = probe, executor, probe.node
        self.status_qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.statuses = []   # (goal stamp s, status number, uuid bytes), in arrival order
        self.control = {}    # odometry stamp s -> u (3,)
        self.log = []        # (level, message) of the controller
        node.create_subscription(GoalStatusArray, 'swerve_controller/goal_status',
                                 self._on_status, self.status_qos)
        node.create_subscription(TwistStamped, 'swerve_controller/control', self._on_control,
                                 1000)
        node.create_subscription(Log, '/rosout', self._on_log, 1000)
        self.path_pub = node.create_publisher(Path, 'follow_path', 10)
        self._twist_pub = None   # made on first use: cmd_vel may be TwistStamped instead
        self.cancel_client = node.create_client(Trigger, 'swerve_controller/cancel')

    @property
    def twist_pub(self):
        """Return the geometry_msgs/Twist publisher on cmd_vel, made on first use."""
        if self._twist_pub is None:
            from geometry_msgs.msg import Twist
            self._twist_pub = self.probe.node.create_publisher(Twist, 'cmd_vel', 10)
        return self._twist_pub

    def _on_status(self, msg) -> None:
        for s in msg.status_list:
            self.statuses.append((stamp_seconds(s.goal_info.stamp), s.status,
                                  bytes(s.goal_info.goal_id.uuid)))

    def _on_control(self, msg) -> None:
        t = msg.twist
        self.control[stamp_seconds(msg.header.stamp)] = np.array(
            [t.linear.x, t.linear.y, t.angular.z])

    def _on_log(self, msg) -> None:
        if msg.name.endswith('swerve_controller'):
            self.log.append((msg.level, msg.msg))

    # ---- requests -----------------------------------------------------------------------

    def now(self):
        """Return the time of the probe's clock (the controller's clock: system time)."""
        return self.probe.node.get_clock().now().to_msg()

    def send_goal(self, x, y, yaw) -> float:
        """Publish a goal stamped now; return its stamp (s), the key of its status."""
        from swerve_icr_ros.nodes.send_goal import goal_message
        stamp = self.now()
        self.probe.goal_pub.publish(goal_message(x, y, yaw, 'odom', stamp))
        return stamp_seconds(stamp)

    def send_path(self, poses, frame='odom') -> float:
        """Publish a path through (x, y, yaw) poses stamped now; return its stamp (s)."""
        from swerve_icr_ros.nodes.send_path import path_message
        stamp = self.now()
        self.path_pub.publish(path_message(poses, frame, stamp))
        return stamp_seconds(stamp)

    def send_twist(self, vx, vy, omega) -> None:
        """Publish one body twist on cmd_vel."""
        from geometry_msgs.msg import Twist
        msg = Twist()
        msg.linear.x, msg.linear.y, msg.angular.z = float(vx), float(vy), float(omega)
        self.twist_pub.publish(msg)

    def cancel(self):
        """Call ~/cancel; return the Trigger response."""
        from std_srvs.srv import Trigger
        future = self.cancel_client.call_async(Trigger.Request())
        self.spin(future.done, 10.0, 'the cancel response')
        return future.result()

    # ---- waiting ------------------------------------------------------------------------

    def spin(self, condition, timeout=30.0, what='condition', step=None):
        """Spin until ``condition()``; ``step()`` (if given) runs between two spins."""
        def once():
            self.executor.spin_once(timeout_sec=0.01)
            if step is not None:
                step()
        return wait_until(condition, timeout, what, step=once)

    def sim_time(self) -> float:
        """Return the newest ground truth's stamp (s), or -inf."""
        return self.probe.truth[-1][0] if self.probe.truth else -math.inf

    def run_until(self, t_end, step=None):
        """Spin until the simulation reaches ``t_end`` (s)."""
        self.spin(lambda: self.sim_time() >= t_end, 120.0, f'simulated time {t_end:g} s',
                  step)

    def status_of(self, stamp: float) -> list:
        """Return the statuses published for the request stamped ``stamp``, in order."""
        return [s for t, s, _ in self.statuses if abs(t - stamp) < 1e-9]

    def wait_status(self, stamp: float, wanted, step=None, timeout=60.0) -> None:
        """Spin until the request's newest status is ``wanted``."""
        self.spin(lambda: self.status_of(stamp)[-1:] == [wanted], timeout,
                  lambda: f'status {wanted} of {stamp}, got {self.status_of(stamp)}', step)

    def wait_at_rest(self, cycles: int = 20) -> None:
        """Spin until the last ``cycles`` commands answering odometry are all zero drive."""
        def resting():
            _, _, drive = answered_commands(self.probe, self.sim_time() - 2.0)
            return len(drive) >= cycles and not np.any(drive[-cycles:])
        self.spin(resting, 60.0, 'the robot at rest')

    def logged(self, text: str) -> bool:
        """Return whether the controller logged a message containing ``text``."""
        return any(text in message for _, message in self.log)

    def twist_sender(self, twist, period=0.1):
        """Return a step that publishes ``twist`` every ``period`` s of simulated time."""
        state = {'next': -math.inf, 'last': None}

        def step():
            t = self.sim_time()
            if t >= state['next']:
                self.send_twist(*twist)
                state['next'], state['last'] = t + period, t
        step.state = state
        return step


# ---- what was commanded, and checks from the definitions --------------------------------

def answered_commands(probe, t0=-math.inf):
    """
    Return (t, steer (M, n), drive (M, n)) of the commands answering odometry from ``t0``.

    Only commands stamped like a ground-truth message: the watchdog's stops carry the
    wall clock. Sorted by stamp, one per stamp, names in the geometry's order.
    """
    truth = {s for s, _ in probe.truth}
    rows = {}
    for m in probe.commands:
        t = stamp_seconds(m.header.stamp)
        if t in truth and t >= t0:
            index = {name: k for k, name in enumerate(m.name)}
            steer = [m.position[index[PAPER.steer_joint(i)]] for i in range(N)]
            drive = [m.velocity[index[PAPER.drive_joint(i)]] for i in range(N)]
            rows[t] = (steer, drive)
    t = np.array(sorted(rows))
    return (t, np.array([rows[s][0] for s in t]).reshape(-1, N),
            np.array([rows[s][1] for s in t]).reshape(-1, N))


def assert_within_wheel_limits(probe, t0=-math.inf):
    """
    Every command within Psi_max, every |psi_i| change within a_max x dt (1 % slack).

    Magnitudes: a steer flip with a sign change of psi is no change of wheel speed.
    """
    t, _, drive = answered_commands(probe, t0)
    assert len(t) > 10
    assert np.all(np.isfinite(drive))
    assert np.abs(drive).max() <= PSI_MAX * (1.0 + 1e-9)
    change = np.abs(np.diff(np.abs(drive), axis=0))
    allowed = A_MAX * np.diff(t)[:, None] * 1.01 + 1e-9
    worst = int(np.argmax((change - allowed).max(axis=1)))
    assert np.all(change <= allowed), (
        f'|psi| changed by {change[worst]} at t = {t[worst + 1]:.2f} s (allowed '
        f'{allowed[worst, 0]:.4g})')
    return t, drive


def body_twists(probe, t0, t1):
    """
    Return the body twist (vx, vy, omega) of the ground truth between t0 and t1, (M, 3).

    Finite differences of consecutive poses, the displacement rotated into base_link at
    the midpoint heading (second-order exact for a constant twist).
    """
    rows = [(t, p) for t, p in probe.truth if t0 <= t <= t1]
    t = np.array([r[0] for r in rows])
    pose = np.array([r[1] for r in rows])
    dt = np.diff(t)
    d = np.diff(pose, axis=0)
    mid = pose[:-1, 2] + 0.5 * d[:, 2]
    vx = (np.cos(mid) * d[:, 0] + np.sin(mid) * d[:, 1]) / dt
    vy = (-np.sin(mid) * d[:, 0] + np.cos(mid) * d[:, 1]) / dt
    return np.column_stack([vx, vy, d[:, 2] / dt])


def rigid_about_master(u, theta, steer, drive):
    """
    Return the largest misfit of the wheel velocities against u (m/s).

    u = (master ground velocity x, y in odom, omega): wheel i moves at
    v_m + omega z x R(theta) (p_i - p_m); its command says r psi_i (cos, sin)(theta + phi_i).
    """
    p = PAPER.positions - PAPER.positions[PAPER.master]
    c, s = math.cos(theta), math.sin(theta)
    rel = np.column_stack([c * p[:, 0] - s * p[:, 1], s * p[:, 0] + c * p[:, 1]])
    expected = np.column_stack([u[0] - u[2] * rel[:, 1], u[1] + u[2] * rel[:, 0]])
    heading = theta + np.asarray(steer)
    commanded = PAPER.wheel_radius * np.asarray(drive)[:, None] * np.column_stack(
        [np.cos(heading), np.sin(heading)])
    return float(np.abs(expected - commanded).max())

"""
Shared fixtures for the ROS tests: a private context, a domain of our own, a probe.

Every test process talks on its own ROS domain (100..199, derived from the pid, so that
parallel pytest processes do not hear each other) and only over loopback. Nodes under test
are created in a private rclpy Context; subprocesses get the same domain through their
environment. Waiting is always on a condition with a deadline, never a blind sleep: one
``wait_until`` (``spin_until`` is it, spinning an executor between checks). The emulated
SPARK robot and its CAN rig live in can_rig.py.
"""

import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'  # before rclpy is imported

import pytest  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config' / 'swerve.yaml'
DOMAIN_ID = 100 + os.getpid() % 100


def _domain_env():
    """Return the environment for child processes: our domain, loopback only."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(DOMAIN_ID)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['PYTHONUNBUFFERED'] = '1'
    return env


@pytest.fixture
def ros_context():
    """Yield an initialized private Context on this process's domain; shut it down after."""
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    yield context
    context.try_shutdown()


@pytest.fixture
def executor(ros_context):
    """Yield a single-threaded executor in the private context; its nodes are destroyed."""
    ex = SingleThreadedExecutor(context=ros_context)
    yield ex
    for node in list(ex.get_nodes()):
        ex.remove_node(node)
        node.destroy_node()
    ex.shutdown()


def wait_until(condition, timeout: float, what='condition', step=0.01, fail: bool = True):
    """
    Return the first true value of ``condition()``, checking until ``timeout`` s have passed.

    Between two checks ``step()`` runs (spin an executor, send a command), or, for a number,
    the wait sleeps that many seconds. On a timeout the test fails naming ``what`` (a string,
    or a function that returns one, to say how far it got); with ``fail=False`` the last
    (false) value is returned instead, for a caller that measures how long a wait took.
    """
    deadline = time.monotonic() + timeout
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() > deadline:
            if not fail:
                return value
            pytest.fail(f'timed out after {timeout} s waiting for '
                        f'{what() if callable(what) else what}')
        if callable(step):
            step()
        elif step > 0:
            time.sleep(step)


def spin_until(executor, condition, timeout: float, what='condition'):
    """Spin ``executor`` until ``condition()`` is true; fail naming ``what`` after ``timeout``."""
    return wait_until(condition, timeout, what, step=lambda: executor.spin_once(timeout_sec=0.01))


def stamp_seconds(stamp) -> float:
    """Return a builtin_interfaces/Time in seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def diagnostic_values(status) -> dict:
    """Return a DiagnosticStatus's key/values as a dict of strings."""
    return {kv.key: kv.value for kv in status.values}


def finite(value: float) -> bool:
    """Return True for a finite float."""
    return math.isfinite(value)


@pytest.fixture
def domain_env():
    """Return the environment a child process needs to join this test's domain."""
    return _domain_env()


class Processes:
    """Console scripts started for one test; whatever is still running is ended after it."""

    def __init__(self, env):
        """Remember the environment the children get."""
        self.env = env
        self.children = []

    def start(self, exe: str, *args: str) -> subprocess.Popen:
        """Start the installed console script ``exe`` of this venv with ``args``."""
        path = Path(sys.executable).parent / exe
        child = subprocess.Popen([str(path), *args], env=self.env, stdout=subprocess.PIPE,
                                 stderr=subprocess.STDOUT, text=True)
        self.children.append(child)
        return child

    def stop(self, child: subprocess.Popen, sig=signal.SIGINT, timeout: float = 10.0):
        """Send ``sig`` and return (exit code, output)."""
        child.send_signal(sig)
        output, _ = child.communicate(timeout=timeout)
        return child.returncode, output

    def close(self):
        """Kill whatever is still running (a failed test must not leave nodes behind)."""
        for child in self.children:
            if child.poll() is None:
                child.kill()
                child.communicate()


@pytest.fixture
def processes(domain_env):
    """Yield a :class:`Processes` for console scripts on this test's domain."""
    procs = Processes(domain_env)
    yield procs
    procs.close()


@pytest.fixture
def namespace(request):
    """Return a ROS namespace of this test's own, so that tests never hear each other."""
    name = ''.join(c if c.isalnum() else '_' for c in request.node.name)
    while '__' in name:   # a double underscore is not allowed in a ROS name
        name = name.replace('__', '_')
    return f'/{name.strip("_")[:60].rstrip("_")}'


class Probe:
    """A test node: records what the nodes under test publish and publishes their inputs."""

    def __init__(self, node):
        """Subscribe and advertise every topic of the contract on ``node``."""
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PointStamped, PoseStamped
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import JointState

        self.node = node
        self.truth = []        # (stamp s, np.array([x, y, theta]))
        self.odometry = []     # nav_msgs/Odometry
        self.commands = []     # sensor_msgs/JointState
        self.joint_states = []
        self.icr = []          # geometry_msgs/PointStamped
        self.statuses = []     # diagnostic_msgs/DiagnosticStatus
        self.clock = []
        node.create_subscription(Odometry, 'sim/ground_truth', self._on_truth, 1000)
        node.create_subscription(Odometry, 'odom', self.odometry.append, 1000)
        node.create_subscription(JointState, 'module_commands', self.commands.append, 1000)
        node.create_subscription(JointState, 'joint_states', self.joint_states.append, 1000)
        node.create_subscription(PointStamped, 'swerve_controller/icr', self.icr.append, 1000)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 1000)
        self.goal_pub = node.create_publisher(PoseStamped, 'goal_pose', 10)
        self.odom_pub = node.create_publisher(Odometry, 'odom', 10)
        self.joint_pub = node.create_publisher(JointState, 'joint_states', 10)
        self._command_pub = None

    @property
    def command_pub(self):
        """Return a module_commands publisher, made on first use: one more commander."""
        if self._command_pub is None:
            from sensor_msgs.msg import JointState
            self._command_pub = self.node.create_publisher(JointState, 'module_commands', 10)
        return self._command_pub

    def _on_truth(self, msg) -> None:
        """Record the true pose with its stamp."""
        from swerve_icr_ros.nodes.ros_common import pose_from_message
        p = pose_from_message(msg.pose.pose)
        self.truth.append((stamp_seconds(msg.header.stamp), p.as_array()))

    def _on_diagnostics(self, array) -> None:
        """Record the statuses of nodes in our namespace."""
        prefix = self.node.get_namespace().rstrip('/') + '/'
        self.statuses.extend(s for s in array.status if s.name.startswith(prefix))

    def status(self, node_name: str):
        """Return the values of the newest status of ``node_name`` (dict), or None."""
        name = self.node.get_namespace().rstrip('/') + '/' + node_name
        names = (name, f'{name}: node')  # a hardware node's own status beside its devices'
        for status in reversed(self.statuses):
            if status.name in names:
                return dict(diagnostic_values(status), level=status.level[0],
                            message=status.message)
        return None

    def send_goal(self, x, y, yaw, frame='odom') -> str:
        """Publish a goal pose (yaw as a quaternion) stamped now; return its stamp key."""
        from swerve_icr_ros.nodes.send_goal import goal_message
        msg = goal_message(x, y, yaw, frame, self.node.get_clock().now().to_msg())
        self.goal_pub.publish(msg)
        return f'{msg.header.stamp.sec}.{msg.header.stamp.nanosec:09d}'

    def goal_result(self, key: str):
        """Return the controller's verdict on the goal ``key`` ('accepted', ...) or None."""
        values = self.status('swerve_controller') or {}
        return values.get('last_goal_result') if values.get('last_goal_stamp') == key else None

    def send_odometry(self, x, y, yaw, frame='odom'):
        """Publish one odometry message at the given pose, stamped now; return the stamp."""
        from swerve_icr_ros.core.se2 import Pose2D
        from swerve_icr_ros.nodes.ros_common import odometry_message
        stamp = self.node.get_clock().now().to_msg()
        self.odom_pub.publish(odometry_message(stamp, Pose2D(x, y, yaw), (0.0, 0.0, 0.0),
                                               frame, 'base_link'))
        return stamp

    def drive_speeds(self, msg):
        """Return the drive joint velocities of a module_commands message, in name order."""
        return [v for name, v in zip(msg.name, msg.velocity) if name.endswith('_drive_joint')]


@pytest.fixture
def probe(executor, ros_context, namespace):
    """Return a :class:`Probe` in this test's namespace, spun by ``executor``."""
    from rclpy.node import Node
    node = Node('probe', namespace=namespace, context=ros_context)
    executor.add_node(node)
    return Probe(node)


@pytest.fixture
def make_node(executor, ros_context, namespace):
    """Return f(node_class, **parameters): the node in this test's namespace, in ``executor``."""
    from rclpy.parameter import Parameter

    def make(node_class, **parameters):
        overrides = [Parameter(k, value=v) for k, v in parameters.items()]
        node = node_class(context=ros_context, namespace=namespace,
                          parameter_overrides=overrides)
        executor.add_node(node)
        return node
    return make


@pytest.fixture
def spin(executor):
    """Return f(condition, timeout, what): spin the test's executor until condition()."""
    def run(condition, timeout=10.0, what='condition'):
        spin_until(executor, condition, timeout, what)
    return run


@pytest.fixture
def rig():
    """Yield a started SparkDriveIO on the emulated two-module robot (can_rig.spark_io_rig)."""
    from can_rig import spark_io_rig
    with spark_io_rig() as rig:
        rig.io.start()
        yield rig

"""
What every node of the package shares: parameters, message conversions and main().

The nodes stay thin adapters: they declare parameters through :func:`declare_geometry` and
:func:`declare`, turn messages into library types with the converters here, and start with
:func:`run_node`. Nothing in here computes kinematics; that lives in the library.
"""

import math
import signal
import sys
from typing import Optional, Sequence

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Quaternion
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
import rclpy
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState

from swerve_icr_ros.core.kinematics import GeometryConfig, SwerveGeometry
from swerve_icr_ros.core.parameters import parameter_specs, ParameterSpec
from swerve_icr_ros.core.se2 import Pose2D, quaternion_from_yaw, yaw_from_quaternion
from swerve_icr_ros.drive.interface import ModuleMeasurement, ModuleTarget

#: diagnostic_msgs levels as plain ints (DiagnosticStatus uses bytes).
OK, WARN, ERROR, STALE = 0, 1, 2, 3


def publisher(node: Node, msg_type, topic: str, qos=10):
    """
    Create a publisher without QoS event handlers.

    rclpy gives every publisher handlers that log an incompatible QoS, and the executor
    waits on each of them with every message it handles (about a third of a small node's
    CPU). The subscribing side logs the same incompatibility, so the publisher's are dropped.
    """
    return node.create_publisher(
        msg_type, topic, qos,
        event_callbacks=PublisherEventCallbacks(use_default_callbacks=False))


def declare(node: Node, spec: ParameterSpec):
    """
    Declare one parameter from its spec and return its value.

    The descriptor carries the description, unit and range (so ``ros2 param describe``
    shows them and ``ros2 param set`` refuses values outside the range). A floating-point
    parameter also takes an integer (``kp: 2`` in a file, ``-p kp:=2``), as a user means
    it, so it is declared with dynamic typing and converted here; any other type is refused
    with the parameter named.
    """
    unit = f' [{spec.unit}]' if spec.unit else ''
    descriptor = ParameterDescriptor(description=spec.description + unit,
                                     read_only=spec.read_only)
    default = list(spec.default) if isinstance(spec.default, tuple) else spec.default
    is_float = spec.type_name in ('double', 'double[]')
    if spec.low is not None or spec.high is not None:
        lo = -sys.float_info.max if spec.low is None else spec.low
        hi = sys.float_info.max if spec.high is None else spec.high
        if spec.type_name in ('int', 'int[]'):
            descriptor.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi))]
        elif spec.type_name == 'double':
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(lo), to_value=float(hi))]
    if is_float:
        descriptor.dynamic_typing = True
    try:
        value = node.declare_parameter(spec.name, default, descriptor).value
    except ParameterException as error:
        # A wrong type or a value outside the range in a parameter file: name it plainly.
        raise ValueError(f'parameter {spec.name}: {error}') from error
    return coerce(spec, value)


def coerce(spec: ParameterSpec, value):
    """
    Return ``value`` as the type of ``spec``'s default (an int becomes a float).

    Raises ValueError naming the parameter for any other type mismatch.
    """
    expected = spec.type_name
    if expected == 'double' and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if expected == 'double[]' and isinstance(value, (list, tuple)) and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        return tuple(float(v) for v in value)
    if isinstance(value, (list, tuple)) and expected.endswith('[]'):
        value = tuple(value)
    try:
        actual = _type_name_of(value)
    except TypeError:
        actual = type(value).__name__
    if actual != expected and not (expected.endswith('[]') and value == ()):
        raise ValueError(f'parameter {spec.name} must be a {expected}, got {value!r}')
    return value


def _type_name_of(value) -> str:
    """Return the ROS type name of a parameter value (as ParameterSpec names them)."""
    return ParameterSpec('', value, '').type_name


def declare_config(node: Node, config_class, **extra):
    """
    Declare every parameter of ``config_class`` and return the config built from them.

    ``extra`` passes fields that are not parameters. The config validates itself; its
    ValueError names the parameter, and ends the node at start.
    """
    values = {spec.name: declare(node, spec) for spec in parameter_specs(config_class)}
    return config_class(**values, **extra)


def declare_configs(node: Node, config_classes) -> dict:
    """Declare the parameters of every config class, in order; return {class: config}."""
    return {cls: declare_config(node, cls) for cls in config_classes}


def declare_geometry(node: Node) -> SwerveGeometry:
    """
    Declare the shared robot geometry (read-only) and return it, validated.

    Defaults are the paper's robot. Raises ValueError with the offending parameter named.
    """
    return declare_config(node, GeometryConfig).geometry()


def module_commands_message(geometry: SwerveGeometry, stamp, steer_angles: Sequence[float],
                            drive_speeds: Sequence[float]) -> JointState:
    """
    Build ``module_commands``: steer joints carry position, drive joints velocity.

    The field a joint is not commanded in is NaN (the contract, docs/design.md §5.4).
    """
    msg = JointState()
    msg.header.stamp = stamp
    n = geometry.module_count
    msg.name = ([geometry.steer_joint(i) for i in range(n)]
                + [geometry.drive_joint(i) for i in range(n)])
    msg.position = [float(a) for a in steer_angles] + [math.nan] * n
    msg.velocity = [math.nan] * n + [float(w) for w in drive_speeds]
    return msg


def targets_from_module_commands(geometry: SwerveGeometry, msg: JointState) -> list:
    """
    Turn a ``module_commands`` message into one :class:`ModuleTarget` per module.

    Joints are matched by name, so their order in the message does not matter. Raises
    ValueError for an unknown joint or missing fields; a module whose drive joint is absent
    gets zero drive, and a missing steer angle holds (NaN). Values pass as they are: the
    drive loop clamps them (:func:`swerve_icr_ros.drive.loop.clamp_target`).
    """
    index = {name: i for i, name in enumerate(msg.name)}
    known = {geometry.steer_joint(i) for i in range(geometry.module_count)}
    known |= {geometry.drive_joint(i) for i in range(geometry.module_count)}
    unknown = set(index) - known
    if unknown:
        raise ValueError(f'module_commands names unknown joints {sorted(unknown)}')
    targets = []
    for i in range(geometry.module_count):
        steer = math.nan
        drive = 0.0
        k = index.get(geometry.steer_joint(i))
        if k is not None:
            if k >= len(msg.position):
                raise ValueError(f'{geometry.steer_joint(i)} has no position')
            steer = float(msg.position[k])
        k = index.get(geometry.drive_joint(i))
        if k is not None:
            if k >= len(msg.velocity):
                raise ValueError(f'{geometry.drive_joint(i)} has no velocity')
            drive = float(msg.velocity[k])
        targets.append(ModuleTarget(steer, drive))
    return targets


class ModuleCommandInput:
    """
    The ``module_commands`` subscription of a hardware node, real or simulated.

    The callback only parses and hands the targets to ``store(targets, now_ns)`` (the drive
    loop, which clamps and times them). A malformed message is counted and logged
    (throttled), never applied. ``last_stamp`` is the header stamp of the last good one.
    """

    def __init__(self, node: Node, geometry: SwerveGeometry, store, clock):
        """Subscribe ``module_commands`` on ``node``; arrival times come from ``clock``."""
        self.rejected = 0
        self.last_stamp = None
        self._node = node
        self._geometry = geometry
        self._store = store
        self._clock = clock
        node.create_subscription(JointState, 'module_commands', self._on_message, 10)

    def _on_message(self, msg: JointState) -> None:
        """Store the message's targets, or count it as rejected."""
        try:
            targets = targets_from_module_commands(self._geometry, msg)
        except ValueError as error:
            self.rejected += 1
            self._node.get_logger().error(f'rejected module_commands: {error}',
                                          throttle_duration_sec=1.0)
            return
        self._store(targets, self._clock.now().nanoseconds)
        self.last_stamp = msg.header.stamp


def joint_state_message(geometry: SwerveGeometry, stamp,
                        measurements: Sequence[ModuleMeasurement]) -> JointState:
    """
    Build ``joint_states``: every joint with position and velocity, ``effort`` empty.

    The message defines effort in N m; the SPARKs report motor current in A, which goes to
    ``/diagnostics`` (per device) instead of being passed off as a torque.
    """
    msg = JointState()
    msg.header.stamp = stamp
    n = geometry.module_count
    msg.name = ([geometry.steer_joint(i) for i in range(n)]
                + [geometry.drive_joint(i) for i in range(n)])
    msg.position = ([float(m.steer_angle) for m in measurements]
                    + [float(m.drive_position) for m in measurements])
    msg.velocity = ([float(m.steer_velocity) for m in measurements]
                    + [float(m.drive_velocity) for m in measurements])
    return msg


def odometry_message(stamp, pose: Pose2D, body_twist: Sequence[float], frame_id: str,
                     child_frame_id: str, pose_covariance: Optional[Sequence[float]] = None,
                     twist_covariance: Optional[Sequence[float]] = None) -> Odometry:
    """
    Build an Odometry: pose in ``frame_id``, twist in ``child_frame_id`` (REP-105).

    The covariances are ROS's row-major 6x6 lists (zero when not given).
    """
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.pose.pose.position.x = float(pose.x)
    msg.pose.pose.position.y = float(pose.y)
    qx, qy, qz, qw = quaternion_from_yaw(float(pose.theta))
    msg.pose.pose.orientation = Quaternion(x=qx, y=qy, z=qz, w=qw)
    msg.twist.twist.linear.x = float(body_twist[0])
    msg.twist.twist.linear.y = float(body_twist[1])
    msg.twist.twist.angular.z = float(body_twist[2])
    if pose_covariance is not None:
        msg.pose.covariance = [float(v) for v in pose_covariance]
    if twist_covariance is not None:
        msg.twist.covariance = [float(v) for v in twist_covariance]
    return msg


def transform_message(stamp, pose: Pose2D, frame_id: str, child_frame_id: str):
    """Return the TransformStamped ``frame_id`` -> ``child_frame_id`` at ``pose``."""
    from geometry_msgs.msg import TransformStamped
    msg = TransformStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.transform.translation.x = float(pose.x)
    msg.transform.translation.y = float(pose.y)
    qx, qy, qz, qw = quaternion_from_yaw(float(pose.theta))
    msg.transform.rotation = Quaternion(x=qx, y=qy, z=qz, w=qw)
    return msg


def pose_from_message(pose) -> Pose2D:
    """Return the planar pose of a geometry_msgs/Pose (yaw from its quaternion)."""
    q = pose.orientation
    return Pose2D(float(pose.position.x), float(pose.position.y),
                  yaw_from_quaternion(q.x, q.y, q.z, q.w))


def stamp_ns(stamp) -> int:
    """Return a builtin_interfaces/Time in integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def stamp_key(stamp) -> str:
    """Return a builtin_interfaces/Time as 'sec.nanosec', how diagnostics name a message."""
    return f'{stamp.sec}.{stamp.nanosec:09d}'


def stamp_key_ns(key: str) -> int:
    """Return a :func:`stamp_key` string in integer nanoseconds (-1 if it is none)."""
    sec, _, nanosec = key.partition('.')
    try:
        return int(sec) * 1_000_000_000 + int(nanosec)
    except ValueError:
        return -1


def diagnostic_status(name: str, hardware_id: str, level: int, message: str,
                      values: dict) -> DiagnosticStatus:
    """Build one DiagnosticStatus; values are formatted as strings, as the message wants."""
    return DiagnosticStatus(
        level=bytes([level]), name=name, message=message, hardware_id=hardware_id,
        values=[KeyValue(key=str(k), value=_format(v)) for k, v in values.items()])


def _format(value) -> str:
    """Format a diagnostic value compactly."""
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)


class ShutdownRequested(KeyboardInterrupt):
    """SIGINT or SIGTERM arrived during start-up: stop starting, disable, exit 0."""


class _Shutdown:
    """
    SIGINT/SIGTERM for :func:`run_node`, without raising inside rclpy while it spins.

    During start-up (a SPARK being configured) the handler raises :class:`ShutdownRequested`
    so that the blocking start ends. Once spinning it only sets :attr:`requested` and wakes
    the executor through a guard condition: an exception raised in the middle of an rclpy
    call would surface as a RuntimeError and look like a failure.
    """

    def __init__(self):
        """Install the handlers; :meth:`restore` puts the previous ones back."""
        self.requested = False
        self.guard = None
        self._previous = {s: signal.signal(s, self._on_signal)
                          for s in (signal.SIGINT, signal.SIGTERM)}

    def _on_signal(self, signum, frame):
        self.requested = True
        if self.guard is None:
            raise ShutdownRequested(signal.Signals(signum).name)
        self.guard.trigger()

    def restore(self) -> None:
        """Put the previous handlers back."""
        for s, handler in self._previous.items():
            signal.signal(s, handler)


def run_node(node_class, args=None) -> int:
    """
    Create ``node_class()``, spin it until SIGINT/SIGTERM, and return an exit code.

    0 on a signal or a normal end; 1 when the node cannot start (bad parameters, hardware
    that does not answer): the reason is logged and the process ends, nothing half-runs.
    The signals are handled here rather than by rclpy, so that the context is still valid
    when the node's ``on_shutdown()`` runs: the controller publishes its zero-drive command
    and the hardware disables its motor controllers before the process ends. A signal
    during start-up (a SPARK being configured) is a clean exit too.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    shutdown = _Shutdown()
    node = None
    code = 0
    try:
        node = node_class()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        shutdown.guard = node.create_guard_condition(lambda: None)
        while not shutdown.requested and rclpy.ok():
            executor.spin_once(timeout_sec=1.0)
    except (KeyboardInterrupt, ExternalShutdownException):
        shutdown.requested = True
    except (ValueError, RuntimeError) as error:
        if not shutdown.requested:   # a signal that interrupted start-up is no failure
            name = node.get_name() if node is not None else node_class.__name__
            rclpy.logging.get_logger(name).fatal(f'cannot run: {error}')
            code = 1
    finally:
        shutdown.restore()
        try:
            if node is not None:
                if shutdown.requested and hasattr(node, 'on_shutdown'):
                    node.on_shutdown()
                node.destroy_node()
        finally:
            rclpy.try_shutdown()
    return code

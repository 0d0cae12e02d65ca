"""
What every node of the package shares: parameters, message conversions and main().

The nodes stay thin adapters: they declare parameters through :func:`declare_geometry` and
:func:`declare`, turn messages into library types with the converters here, and start with
:func:`run_node`. Nothing in here computes kinematics; that lives in the library.
"""

import math
import sys
from typing import Optional, Sequence

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Quaternion
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from sensor_msgs.msg import JointState

from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.core.se2 import Pose2D, quaternion_from_yaw, yaw_from_quaternion
from swerve_icr_ros.drive.interface import CommandWatchdog, ModuleMeasurement, ModuleTarget

#: diagnostic_msgs levels as plain ints (DiagnosticStatus uses bytes).
OK, WARN, ERROR, STALE = 0, 1, 2, 3


def declare(node: Node, name: str, default, description: str, *,
            low: Optional[float] = None, high: Optional[float] = None,
            read_only: bool = False):
    """
    Declare one parameter with a descriptor and return its value.

    ``low``/``high`` become the descriptor's range (so ``ros2 param set`` refuses values
    outside it) and are checked here too, because a parameter file bypasses nothing else.
    """
    descriptor = ParameterDescriptor(description=description, read_only=read_only)
    if low is not None or high is not None:
        if isinstance(default, bool) or not isinstance(default, (int, float)):
            raise TypeError(f'a range needs a numeric parameter: {name}')
        lo = -sys.float_info.max if low is None else low
        hi = sys.float_info.max if high is None else high
        if isinstance(default, int):
            descriptor.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi))]
        else:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(lo), to_value=float(hi))]
    try:
        value = node.declare_parameter(name, default, descriptor).value
    except ParameterException as error:
        # A wrong type or a value outside the range in a parameter file: name it plainly.
        raise ValueError(f'parameter {name}: {error}') from error
    if isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f'parameter {name} must be a finite number, got {value}')
    if low is not None and value < low or high is not None and value > high:
        raise ValueError(f'parameter {name} = {value} is outside [{low}, {high}]')
    return value


def declare_geometry(node: Node) -> SwerveGeometry:
    """
    Declare the shared robot geometry (read-only) and return it, validated.

    Defaults are the paper's robot. Raises ValueError with the offending parameter named.
    """
    paper = SwerveGeometry.paper_robot()
    names = declare(node, 'module_names', list(paper.names),
                    'module names in config order; joints are <name>_steer_joint and '
                    '<name>_drive_joint', read_only=True)
    module_x = declare(node, 'module_x', paper.positions[:, 0].tolist(),
                       'module x positions in base_link (m, forward)', read_only=True)
    module_y = declare(node, 'module_y', paper.positions[:, 1].tolist(),
                       'module y positions in base_link (m, left)', read_only=True)
    radius = declare(node, 'wheel_radius', paper.wheel_radius, 'wheel radius r (m)',
                     low=1e-4, high=10.0, read_only=True)
    max_speed = declare(node, 'max_wheel_speed', paper.max_wheel_speed,
                        'Psi_max, the wheel speed limit (rad/s)', low=1e-3, high=1e4,
                        read_only=True)
    master = declare(node, 'master_module', paper.names[paper.master],
                     'the master module whose ground velocity is controlled',
                     read_only=True)
    return SwerveGeometry.from_lists(list(names), list(module_x), list(module_y), radius,
                                     max_speed, master)


def declare_odometry_frames(node: Node) -> tuple:
    """
    Declare ``odom_frame`` and ``base_frame`` (read-only) and return them.

    The odometry's pose is in ``odom_frame`` and its twist in ``base_frame`` (REP-105).
    Raises ValueError if either is empty.
    """
    odom = declare(node, 'odom_frame', 'odom', 'frame of the odometry pose (header.frame_id)',
                   read_only=True)
    base = declare(node, 'base_frame', 'base_link',
                   'frame of the odometry twist (child_frame_id)', read_only=True)
    if not odom or not base:
        raise ValueError('parameters odom_frame and base_frame must not be empty')
    return odom, base


def module_commands_message(geometry: SwerveGeometry, stamp, steer_angles: Sequence[float],
                            drive_speeds: Sequence[float]) -> JointState:
    """
    Build ``module_commands``: steer joints carry position, drive joints velocity.

    The field a joint is not commanded in is NaN (the contract in DESIGN.md section 4).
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
    or non-finite gets zero drive, and a missing or NaN steer angle holds.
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
        targets.append(ModuleTarget(steer if math.isfinite(steer) else math.nan,
                                    drive if math.isfinite(drive) else 0.0))
    return targets


class ModuleCommandInput:
    """
    The ``module_commands`` subscription of a hardware node, real or simulated.

    The callback only parses and stores; :meth:`targets` is what the node's timer sends:
    the latest targets while fresh, zero drive with every steer held once they are older
    than ``timeout``. A malformed message is counted and logged (throttled), never applied.
    """

    def __init__(self, node: Node, geometry: SwerveGeometry, timeout: float, clock):
        """Subscribe ``module_commands`` on ``node``; arrival times come from ``clock``."""
        self.watchdog = CommandWatchdog(geometry.module_count, timeout)
        self.rejected = 0
        self.last_stamp = None
        self._node = node
        self._geometry = geometry
        self._clock = clock
        self._timeout = timeout
        node.create_subscription(JointState, 'module_commands', self._on_message, 10)

    @property
    def fresh(self) -> bool:
        """Whether the last :meth:`targets` call found a fresh command."""
        return self.watchdog.fresh

    @property
    def arrival_ns(self) -> Optional[int]:
        """Return the arrival time (ns, the node's steady clock) of the last command."""
        return self.watchdog.arrival_ns

    def _on_message(self, msg: JointState) -> None:
        """Store the message's targets, or count it as rejected."""
        try:
            targets = targets_from_module_commands(self._geometry, msg)
        except ValueError as error:
            self.rejected += 1
            self._node.get_logger().error(f'rejected module_commands: {error}',
                                          throttle_duration_sec=1.0)
            return
        self.watchdog.store(targets, self._clock.now().nanoseconds)
        self.last_stamp = msg.header.stamp

    def targets(self, now_ns: int) -> list:
        """Return the targets to send now, logging once when commands start or stop."""
        targets, change = self.watchdog.targets(now_ns)
        if change == 'fresh':
            self._node.get_logger().info('module_commands arriving: driving')
        elif change == 'stale':
            self._node.get_logger().warn(f'no module_commands for {self._timeout:g} s: '
                                         'zero drive, steer held')
        return targets


def joint_state_message(geometry: SwerveGeometry, stamp,
                        measurements: Sequence[ModuleMeasurement]) -> JointState:
    """Build ``joint_states``: every joint with position and velocity, current as effort."""
    msg = JointState()
    msg.header.stamp = stamp
    n = geometry.module_count
    msg.name = ([geometry.steer_joint(i) for i in range(n)]
                + [geometry.drive_joint(i) for i in range(n)])
    msg.position = ([float(m.steer_angle) for m in measurements]
                    + [float(m.drive_position) for m in measurements])
    msg.velocity = ([float(m.steer_velocity) for m in measurements]
                    + [float(m.drive_velocity) for m in measurements])
    msg.effort = ([float(m.steer_current) for m in measurements]
                  + [float(m.drive_current) for m in measurements])
    return msg


def odometry_message(stamp, pose: Pose2D, body_twist: Sequence[float], frame_id: str,
                     child_frame_id: str) -> Odometry:
    """Build an Odometry: pose in ``frame_id``, twist in ``child_frame_id`` (REP-105)."""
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


def run_node(node_class, args=None) -> int:
    """
    Create ``node_class()``, spin it until SIGINT/SIGTERM, and return an exit code.

    0 on a signal or a normal end; 1 when the node cannot start (bad parameters, hardware
    that does not answer): the reason is logged and the process ends, nothing half-runs.
    """
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = node_class()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, RuntimeError) as error:
        if node is not None and not rclpy.ok():
            # A signal shut the context down while spin was building its wait set; rclpy
            # then raises RCLError ('context is not valid') instead of ExternalShutdown.
            pass
        else:
            name = node.get_name() if node is not None else node_class.__name__
            rclpy.logging.get_logger(name).fatal(f'cannot run: {error}')
            code = 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code

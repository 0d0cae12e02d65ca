"""
What the real and the simulated hardware nodes share: one loop, one set of publications.

:class:`DriveNode` declares the geometry, frames and drive-loop parameters, subscribes
``module_commands`` (the callback only stores, into the drive loop), runs the
:class:`~swerve_icr_ros.drive.loop.DriveLoop` from one timer on the steady clock, and
publishes from each tick's sample: ``joint_states``, wheel odometry on ``odom`` (with
covariance), odom -> base_link on ``/tf`` (``publish_tf``) and ``/diagnostics`` (one
status per device the IO reports, and one for the node). A subclass brings only its IO
(:meth:`DriveNode.start_drive`) and, if it needs them, a stamp of its own
(:meth:`DriveNode.stamp`), a condition to tick (:meth:`DriveNode.ready_to_tick`) and
extra publications (:meth:`DriveNode.publish_extra`).
"""

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from swerve_icr_ros.core.frames import FramesConfig
from swerve_icr_ros.core.kinematics import GeometryConfig
from swerve_icr_ros.core.odometry import covariance_6x6
from swerve_icr_ros.drive.interface import DriveIO, ERROR, OK, WARN
from swerve_icr_ros.drive.loop import DriveLoop, DriveLoopConfig, DriveSample
from swerve_icr_ros.nodes.ros_common import (
    declare_configs, diagnostic_status, joint_state_message, ModuleCommandInput,
    odometry_message, publisher, transform_message)
from tf2_msgs.msg import TFMessage

#: Seconds between /diagnostics messages (and at once on a change of state).
DIAGNOSTICS_PERIOD = 1.0

#: Seconds between checks for more than one publisher on module_commands.
COMMANDER_CHECK_PERIOD = 0.1


class DriveNode(Node):
    """The skeleton of a hardware node: parameters, the drive loop, its publications."""

    #: The config classes whose fields are this node's parameters, in declaration order.
    CONFIGS = (GeometryConfig, FramesConfig, DriveLoopConfig)

    def __init__(self, node_name: str, **kwargs):
        """Declare every parameter of :attr:`CONFIGS` (ValueError naming a bad one)."""
        super().__init__(node_name, **kwargs)
        self.configs = declare_configs(self, self.CONFIGS)
        self.geometry = self.configs[GeometryConfig].geometry()
        self.frames = self.configs[FramesConfig]
        self.loop_config = next(c for c in self.configs.values()
                                if isinstance(c, DriveLoopConfig))
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.loop = None
        self._last_diagnostics_ns = 0
        self._last_hold = None

    def start_drive(self, io: DriveIO, rate: float, start_pose) -> None:
        """Build the drive loop on ``io``, the topics, and the timer at ``rate`` Hz."""
        self.loop = DriveLoop(self.geometry, io, self.loop_config, start_pose)
        self.joint_pub = publisher(self, JointState, 'joint_states')
        self.odom_pub = publisher(self, Odometry, 'odom')
        self.diagnostics_pub = publisher(self, DiagnosticArray, '/diagnostics')
        self.tf_pub = (publisher(self, TFMessage, '/tf', 100)
                       if self.loop_config.publish_tf else None)
        self.commands = ModuleCommandInput(self, self.geometry, self.loop.command,
                                           self.steady)
        self.create_service(SetBool, '~/enable', self._on_enable)
        # One timer: the commander check runs every few ticks (each timer costs CPU).
        self._check_every = max(1, round(COMMANDER_CHECK_PERIOD * rate))
        self._timer_ticks = 0
        self.create_timer(1.0 / rate, self._on_tick, clock=self.steady)
        if not self.loop.enabled:
            service = self.resolve_service_name('~/enable')
            self.get_logger().warn(f'started disabled: call {service} with data: true to drive')

    def _on_enable(self, request, response):
        """Enable (drive on commands received from now on) or disable (zero drive at once)."""
        self.loop.set_enabled(bool(request.data))
        response.success = True
        response.message = 'enabled' if request.data else 'disabled'
        return response

    def _check_commanders(self) -> None:
        """Hold zero drive while more than one node publishes module_commands."""
        topic = self.resolve_topic_name('module_commands')
        publishers = self.get_publishers_info_by_topic(topic)
        if len(publishers) > 1:
            names = sorted(f'{p.node_namespace.rstrip("/")}/{p.node_name}' for p in publishers)
            self.loop.hold(f'{len(publishers)} publishers on {topic} ({", ".join(names)})')
        else:
            self.loop.hold('')

    # ---- hooks for the subclasses -------------------------------------------------------

    def stamp(self):
        """Return the stamp of this tick's messages (the node's clock)."""
        return self.get_clock().now().to_msg()

    def ready_to_tick(self, now_ns: int) -> bool:
        """Return whether the loop may tick now (always, unless a subclass waits)."""
        return True

    def publish_extra(self, sample: DriveSample, stamp) -> None:
        """Publish what only this kind of hardware has (nothing by default)."""

    def node_values(self, sample: DriveSample) -> dict:
        """Return the node status's diagnostic values beyond the shared ones."""
        return {}

    # ---- the tick -----------------------------------------------------------------------

    def _on_tick(self) -> None:
        """Tick the drive loop once and publish what it measured."""
        now = self.steady.now().nanoseconds
        self._timer_ticks += 1
        if self._timer_ticks % self._check_every == 0:
            self._check_commanders()
        if not self.ready_to_tick(now):
            return
        sample = self.loop.tick(now)
        self._log(sample)
        stamp = self.stamp()
        self.joint_pub.publish(joint_state_message(self.geometry, stamp,
                                                   sample.inputs.modules))
        if sample.odometry_updated:
            odometry = self.loop.odometry
            self.odom_pub.publish(odometry_message(
                stamp, sample.pose, sample.body_twist, self.frames.odom_frame,
                self.frames.base_frame, covariance_6x6(odometry.pose_covariance),
                covariance_6x6(odometry.twist_covariance)))
            if self.tf_pub is not None:
                self.tf_pub.publish(TFMessage(transforms=[transform_message(
                    stamp, sample.pose, self.frames.odom_frame, self.frames.base_frame)]))
        self.publish_extra(sample, stamp)
        if sample.hold != self._last_hold:
            self._last_hold = sample.hold
            self._last_diagnostics_ns = 0   # publish the change now
        if now - self._last_diagnostics_ns >= DIAGNOSTICS_PERIOD * 1e9:
            self._last_diagnostics_ns = now
            self._publish_diagnostics(sample)

    def _log(self, sample: DriveSample) -> None:
        """Log the loop's events once each, at their level."""
        logger = self.get_logger()
        for level, text in sample.events:
            # One call site per severity: rclpy refuses to change it at one site.
            if level >= ERROR:
                logger.error(text)
            elif level == WARN:
                logger.warn(text)
            else:
                logger.info(text)

    def _publish_diagnostics(self, sample: DriveSample) -> None:
        """Publish one status per device and one for the node."""
        array = DiagnosticArray()
        array.header.stamp = self.get_clock().now().to_msg()
        prefix = self.get_fully_qualified_name()
        for device in sample.inputs.devices:
            array.status.append(diagnostic_status(
                f'{prefix}: {device.name}', device.hardware_id or self.get_name(), device.level,
                device.message, dict(device.values)))
        if sample.hold in ('', 'no fresh module_commands', 'disabled'):
            level = OK if not sample.hold else WARN
        else:
            level = ERROR
        message = ('driving' if not sample.hold else
                   'no fresh module_commands: drive stopped'
                   if sample.hold == 'no fresh module_commands'
                   else f'{sample.hold}: every drive stopped')
        values = {'enabled': sample.enabled, 'hold': sample.hold or 'none',
                  'rejected_commands': self.commands.rejected,
                  'clamped_commands': self.loop.clamped_commands,
                  'odometry_skipped': self.loop.odometry_skipped,
                  'x': sample.pose.x, 'y': sample.pose.y, 'yaw': sample.pose.theta}
        values.update(self.node_values(sample))
        array.status.append(diagnostic_status(f'{prefix}: node', self.get_name(), level,
                                              message, values))
        self.diagnostics_pub.publish(array)

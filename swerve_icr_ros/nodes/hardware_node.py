"""
The ``swerve_hardware`` node: the real robot's SPARK MAX controllers over CAN.

The shared :class:`~swerve_icr_ros.nodes.drive_node.DriveNode` runs the drive loop over a
:class:`~swerve_icr_ros.spark.drive_io.SparkDriveIO`; this node only declares the SPARK
set-up and brings the bus up. At start it opens the bus with python-can (``can_interface``,
``can_channel``), checks every SPARK's firmware, writes and verifies its configuration and
enables its status frames; any failure ends the node (exit code 1) with the device and the
parameter named. A signal during start-up disables every SPARK and exits 0.

The robot starts disabled (``start_enabled`` false): call ``~/enable`` with true to drive.
``/diagnostics`` carries one status per SPARK and one for the bus (from the IO's inputs) and
the node's own. A silent, faulted, implausible or reset SPARK stops every drive until it is
back (reconfigured in the background after a reset). On SIGINT/SIGTERM the node zeroes every
setpoint, sends an all-zero heartbeat and then none, so every SPARK disables itself, and
exits 0.
"""

from dataclasses import dataclass

from swerve_icr_ros.core.frames import FramesConfig
from swerve_icr_ros.core.kinematics import GeometryConfig
from swerve_icr_ros.core.parameters import check_ranges, parameter
from swerve_icr_ros.core.se2 import Pose2D
from swerve_icr_ros.drive.loop import DriveLoopConfig, UPDATE_RATE
from swerve_icr_ros.nodes.drive_node import DriveNode
from swerve_icr_ros.nodes.ros_common import run_node
from swerve_icr_ros.spark.config import CanBusConfig, SparkDriveConfig, SparkModulesConfig
from swerve_icr_ros.spark.drive_io import SparkDriveIO


@dataclass(frozen=True)
class HardwareRateConfig:
    """How often the hardware node sends setpoints and publishes what it reads."""

    update_rate: float = parameter(50.0, UPDATE_RATE, unit='Hz', low=1.0, high=200.0)

    def __post_init__(self):
        """Check the range."""
        check_ranges(self)


class HardwareNode(DriveNode):
    """The SPARK MAX drive of the robot: commands in, joint states and odometry out."""

    CONFIGS = (GeometryConfig, FramesConfig, DriveLoopConfig, HardwareRateConfig,
               CanBusConfig, SparkModulesConfig, SparkDriveConfig)

    def __init__(self, **kwargs):
        """
        Declare and validate the parameters, open the bus and start every SPARK.

        Raises ValueError naming a bad parameter, and RuntimeError naming a device that is
        missing, too old or refuses its configuration.
        """
        super().__init__('swerve_hardware', **kwargs)
        rate = self.configs[HardwareRateConfig].update_rate
        bus = self.configs[CanBusConfig]
        modules = self.configs[SparkModulesConfig].modules(self.geometry.names)
        config = self.configs[SparkDriveConfig]
        self.io = SparkDriveIO.open_bus(bus, modules, config, write_rate=rate,
                                        max_wheel_speed=self.geometry.max_wheel_speed,
                                        logger=self.get_logger())
        self.get_logger().info(f'starting {2 * len(modules)} SPARK MAX on {bus.name}: firmware, '
                               'configuration, status frames')
        try:
            self.io.start()
            self.start_drive(self.io, rate, Pose2D(0.0, 0.0, 0.0))
        except BaseException:
            # Whatever stops the start (a device, a signal), the SPARKs end up disabled.
            self._close_hardware()
            raise
        self.get_logger().info(f'{self.io.describe()}; '
                               f'{"enabled" if self.loop.enabled else "disabled"}')

    def _close_hardware(self) -> None:
        """Zero the setpoints, disable every SPARK, release the bus (once)."""
        if self.io is not None:
            self.io.close()
            self.io = None

    def destroy_node(self):
        """Stop the hardware safely, then destroy the node."""
        self._close_hardware()
        return super().destroy_node()


def main(args=None):
    """Run the swerve_hardware node until SIGINT/SIGTERM (exit 0; 1 if it cannot start)."""
    raise SystemExit(run_node(HardwareNode, args))


if __name__ == '__main__':
    main()

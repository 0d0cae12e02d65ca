"""
The ``swerve_sim_hardware`` node: the plant model behind the hardware node's topics.

The shared :class:`~swerve_icr_ros.nodes.drive_node.DriveNode` runs the drive loop over a
:class:`~swerve_icr_ros.drive.sim_io.SimDriveIO`; each tick advances the plant by a fixed
dt = 1/update_rate, so simulated time is ticks x dt whatever the machine's load. Beyond
what the real hardware publishes, this node adds the true pose on ``sim/ground_truth``,
optionally its own clock on ``/clock`` (``publish_clock``), and lockstep (``lockstep``): a
tick waits until the command answering the last odometry (same header stamp) has arrived,
so a closed loop through the controller is exactly repeatable.
"""

import dataclasses

from nav_msgs.msg import Odometry
from rclpy.time import Time
from rosgraph_msgs.msg import Clock as ClockMessage

from swerve_icr_ros.core.frames import FramesConfig
from swerve_icr_ros.core.kinematics import GeometryConfig
from swerve_icr_ros.core.plant import PlantConfig, SwervePlant
from swerve_icr_ros.drive.sim_io import SimConfig, SimDriveIO, SimDriveLoopConfig
from swerve_icr_ros.nodes.drive_node import DriveNode
from swerve_icr_ros.nodes.ros_common import odometry_message, publisher, run_node


class SimHardwareNode(DriveNode):
    """Simulated swerve hardware: commands in, encoders, odometry and ground truth out."""

    CONFIGS = (GeometryConfig, FramesConfig, SimDriveLoopConfig, SimConfig, PlantConfig)

    def __init__(self, **kwargs):
        """Declare and validate the parameters, build the plant, start the loop (ValueError)."""
        super().__init__('swerve_sim_hardware', **kwargs)
        self.sim = self.configs[SimConfig]
        plant_config = dataclasses.replace(self.configs[PlantConfig], seed=self.sim.seed)
        plant = SwervePlant(self.geometry, plant_config, self.sim.start_pose)
        self.ticks = 0
        self._odom_stamp = None
        self._odom_ns = 0
        self.truth_pub = publisher(self, Odometry, 'sim/ground_truth')
        self.clock_pub = (publisher(self, ClockMessage, '/clock')
                          if self.sim.publish_clock else None)
        io = SimDriveIO(plant, self.sim.dt_ns * 1e-9)
        self.start_drive(io, self.sim.update_rate * self.sim.real_time_factor,
                         self.sim.start_pose)
        start = self.sim.start_pose
        self.get_logger().info(
            f'{io.describe()}; {self.sim.update_rate:g} Hz from ({start.x:g}, {start.y:g}, '
            f'{start.theta:g}){", lockstep" if self.sim.lockstep else ""}')

    def ready_to_tick(self, now_ns: int) -> bool:
        """In lockstep, wait for the answer to the last odometry (at most command_timeout)."""
        return not (self.sim.lockstep and self._odom_stamp is not None
                    and self.commands.last_stamp != self._odom_stamp
                    and now_ns - self._odom_ns < self.loop.watchdog.timeout_ns)

    def stamp(self):
        """Return the simulated time with ``publish_clock``, else the node's clock."""
        self.ticks += 1
        if self.sim.publish_clock:
            return Time(nanoseconds=self.ticks * self.sim.dt_ns).to_msg()
        return super().stamp()

    def publish_extra(self, sample, stamp) -> None:
        """Publish /clock and the ground truth; remember the odometry lockstep waits on."""
        if self.clock_pub is not None:
            self.clock_pub.publish(ClockMessage(clock=stamp))
        pose, twist, _ = sample.inputs.ground_truth
        self.truth_pub.publish(odometry_message(stamp, pose, twist, self.frames.odom_frame,
                                                self.frames.base_frame))
        self._odom_stamp, self._odom_ns = stamp, self.steady.now().nanoseconds

    def node_values(self, sample) -> dict:
        """Add the simulated time and tick count."""
        return {'sim_time': self.ticks * self.sim.dt_ns * 1e-9, 'ticks': self.ticks}


def main(args=None):
    """Run the swerve_sim_hardware node until SIGINT/SIGTERM."""
    raise SystemExit(run_node(SimHardwareNode, args))


if __name__ == '__main__':
    main()

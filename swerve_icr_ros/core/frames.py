"""The frames of the odometry (REP-105), one declaration for every node (no ROS)."""

from dataclasses import dataclass

from swerve_icr_ros.core.parameters import parameter


@dataclass(frozen=True)
class FramesConfig:
    """
    The odometry's pose is in ``odom_frame``, its twist in ``base_frame`` (REP-105).

    The hardware nodes stamp odometry and TF with them; the controller accepts odometry and
    goals only in ``odom_frame``.
    """

    odom_frame: str = parameter('odom', 'frame of the odometry pose (header.frame_id)')
    base_frame: str = parameter('base_link', 'frame of the odometry twist (child_frame_id)')

    def __post_init__(self):
        """Reject empty frame names."""
        for name in ('odom_frame', 'base_frame'):
            if not getattr(self, name):
                raise ValueError(f'parameter {name} must not be empty')

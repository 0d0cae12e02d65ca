"""The motion parameters: acceleration limit, profile, path speed and velocity commands."""

from dataclasses import dataclass

from swerve_icr_ros.core.parameters import check_ranges, parameter

#: The paper's survey speed, 2 in/s.
SURVEY_PATH_SPEED = 0.0508

#: The values of ``motion_profile``.
MOTION_PROFILES = ('time_optimal', 'paper')


@dataclass(frozen=True)
class MotionConfig:
    """
    How goals, paths and velocity commands move the robot.

    ``max_wheel_acceleration`` belongs to the shared ``/**`` section: it bounds every
    commanded drive speed change except the immediate safety stops.
    """

    max_wheel_acceleration: float = parameter(
        20.0, 'bound on the change of every commanded drive speed |psi_i| (shared)',
        unit='rad/s^2', low=0.01, high=1e4)
    motion_profile: str = parameter(
        'time_optimal', "'time_optimal': plan the fastest reference under the wheel limits "
        "and track it with feed-forward; 'paper': the paper's law, eq. 20-23",
        read_only=False)
    path_speed: float = parameter(
        SURVEY_PATH_SPEED, 'base_link speed along follow_path (2 in/s)', unit='m/s',
        low=1e-4, high=10.0, read_only=False)
    profile_margin: float = parameter(
        0.02, 'share of Psi_max and max_wheel_acceleration the planned reference leaves '
        'to the feedback (without it the limits clip the feedback and the robot lags)',
        low=0.0, high=0.5)
    tracking_kp: float = parameter(
        3.0, 'feedback gain about the planned reference (time_optimal goals and paths); '
        'the error decays as exp(-k_p t)', unit='1/s', low=0.01, high=100.0, read_only=False)
    drive_lag: float = parameter(
        0.1, 'time constant of the first-order lag of the drives that the reference '
        'allows for (the simulation drive_time_constant); 0 = the kinematic model of the '
        'paper',
        unit='s', low=0.0, high=1.0, read_only=False)
    cmd_vel_timeout: float = parameter(
        0.5, 'no cmd_vel for this long -> decelerate to rest', unit='s', low=0.01,
        high=60.0)

    def __post_init__(self):
        """Check the ranges and the profile name, naming the parameter."""
        check_ranges(self)
        if self.motion_profile not in MOTION_PROFILES:
            raise ValueError(f'parameter motion_profile must be one of {MOTION_PROFILES}, '
                             f'got {self.motion_profile!r}')

"""
The one drive loop of the real and the simulated hardware (no ROS).

Both hardware nodes run the same cycle, whichever :class:`~swerve_icr_ros.drive.interface.DriveIO`
they drive: commands are clamped and stored as they arrive (:meth:`DriveLoop.command`), and
each :meth:`DriveLoop.tick` decides what may be sent now, writes it, reads the measurements
and their health, and integrates the wheel odometry. A tick returns one
:class:`DriveSample`, from which a node publishes everything it publishes.

What may be sent: the latest command while it is fresh and the drive may move; otherwise
zero drive with every steer held. The drive may not move while it is disabled, while a
device is not ready, or while the node holds it (:meth:`DriveLoop.hold`, for example when
two nodes publish commands at once). Each of these stops is immediate.
"""

from dataclasses import dataclass
import math
from typing import Optional, Sequence

from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.core.odometry import WheelOdometry
from swerve_icr_ros.core.parameters import check_ranges, parameter
from swerve_icr_ros.core.se2 import Pose2D, wrap_angle
from swerve_icr_ros.drive.interface import DriveInputs, DriveIO, ERROR, ModuleTarget, WARN


#: The meaning of ``update_rate``, whose default differs between the real and the sim node.
UPDATE_RATE = ('drive loop ticks per second: setpoints sent, joint_states and odom published '
               '(the sim advances 1/rate s of simulated time per tick)')


@dataclass(frozen=True)
class DriveLoopConfig:
    """The command watchdog and the enable state at start, as the robot has them."""

    command_timeout: float = parameter(0.2, 'module_commands older than this -> zero drive, '
                                       'steer held', unit='s', low=1e-3, high=60.0)
    start_enabled: bool = parameter(False, 'drive from the start; false = wait for '
                                    '~/enable (the real robot starts disabled)')
    publish_tf: bool = parameter(True, 'broadcast odom -> base_link on /tf with every '
                                 'odometry message')

    def __post_init__(self):
        """Check the ranges, naming the parameter."""
        check_ranges(self)


class CommandWatchdog:
    """
    The latest module targets, and the safe stop once they are older than a timeout.

    A callback stores the newest targets with their arrival time, and each cycle asks what
    to send now: the stored targets while they are fresh, zero drive with every steer held
    otherwise. Times are integers in ns from any monotonic clock.
    """

    def __init__(self, module_count: int, timeout: float):
        """Start with no command, i.e. stopped; ``timeout`` in s must be > 0."""
        if not timeout > 0.0:
            raise ValueError(f'command timeout must be > 0 s, got {timeout}')
        self.module_count = module_count
        self.timeout_ns = int(timeout * 1e9)
        self.fresh = False
        self.arrival_ns: Optional[int] = None
        self._targets: Optional[list] = None

    def store(self, targets: Sequence[ModuleTarget], now_ns: int) -> None:
        """Keep ``targets`` (one per module) as the command that arrived at ``now_ns``."""
        if len(targets) != self.module_count:
            raise ValueError(f'expected {self.module_count} targets, got {len(targets)}')
        self._targets = list(targets)
        self.arrival_ns = now_ns

    def forget(self) -> None:
        """Drop the stored command: only a newer one may drive."""
        self._targets = None
        self.arrival_ns = None

    def targets(self, now_ns: int) -> tuple:
        """
        Return (the targets to send at ``now_ns``, the change of freshness or None).

        The change is ``'fresh'`` when commands start arriving, ``'stale'`` when they stop
        (not before the first command ever came), so a node can log each edge once.
        """
        fresh = (self.arrival_ns is not None
                 and now_ns - self.arrival_ns <= self.timeout_ns)
        change = None
        if fresh != self.fresh:
            self.fresh = fresh
            change = 'fresh' if fresh else 'stale'
        if fresh:
            return self._targets, change
        return [ModuleTarget.stop()] * self.module_count, change


def clamp_target(target: ModuleTarget, max_wheel_speed: float) -> tuple:
    """
    Return (a target every actuator can take, whether it had to change it).

    Drive speed within +-``max_wheel_speed``, non-finite drive -> zero; a finite steer
    angle is wrapped to (-pi, pi], a non-finite one holds (NaN). Never raises for any float.
    """
    drive = target.drive_velocity
    clamped = not math.isfinite(drive) or abs(drive) > max_wheel_speed
    drive = (min(max(drive, -max_wheel_speed), max_wheel_speed) if math.isfinite(drive)
             else 0.0)
    steer = target.steer_angle
    if math.isfinite(steer):
        steer = float(wrap_angle(steer))
    else:
        clamped |= not math.isnan(steer)
        steer = math.nan
    return ModuleTarget(steer, drive), clamped


@dataclass(frozen=True)
class DriveSample:
    """
    One tick of the drive loop: what was sent, what was read, and the odometry.

    ``hold`` is why drive was held at zero ('' while commands drive the robot);
    ``events`` are (level, text) pairs to log once each (level as in diagnostics).
    """

    targets: tuple
    inputs: DriveInputs
    pose: Pose2D
    body_twist: tuple
    odometry_updated: bool
    command_fresh: bool
    enabled: bool
    hold: str
    events: tuple


class DriveLoop:
    """The command watchdog, a DriveIO and the wheel odometry, ticked by one timer."""

    def __init__(self, geometry: SwerveGeometry, io: DriveIO, config: DriveLoopConfig,
                 start_pose: Pose2D = Pose2D(0.0, 0.0, 0.0)):
        """Read the IO once, so that the first tick's odometry has wheel angles to start from."""
        if io.module_count != geometry.module_count:
            raise ValueError(f'the drive has {io.module_count} modules, the geometry '
                             f'{geometry.module_count}')
        self.geometry = geometry
        self.io = io
        self.config = config
        self.watchdog = CommandWatchdog(geometry.module_count, config.command_timeout)
        self.odometry = WheelOdometry(geometry, start_pose)
        self.enabled = config.start_enabled
        self.clamped_commands = 0
        self.odometry_skipped = 0
        self._hold_reason = ''
        self._events: list = []
        self._ready = True
        io.set_enabled(self.enabled)
        self._inputs = io.read()
        self._update_odometry(self._inputs)

    def command(self, targets: Sequence[ModuleTarget], now_ns: int) -> None:
        """Clamp and store the targets (one per module) that arrived at ``now_ns``."""
        safe = []
        for target in targets:
            target, clamped = clamp_target(target, self.geometry.max_wheel_speed)
            self.clamped_commands += clamped
            safe.append(target)
        self.watchdog.store(safe, now_ns)

    def set_enabled(self, enabled: bool) -> None:
        """Enable or disable the drive at once; after enabling only newer commands drive."""
        if enabled == self.enabled:
            return
        self.enabled = enabled
        self.watchdog.forget()
        self.io.set_enabled(enabled)
        self._events.append((WARN if not enabled else 0,
                             'enabled: driving on new module_commands' if enabled
                             else 'disabled: zero drive'))

    def hold(self, reason: str) -> None:
        """Hold zero drive for ``reason`` ('' releases it), for example several commanders."""
        if reason != self._hold_reason:
            self._events.append((ERROR, f'{reason}: zero drive') if reason
                                else (0, 'driving resumes'))
        self._hold_reason = reason

    def tick(self, now_ns: int) -> DriveSample:
        """Send what may be sent now, read the drive, integrate the odometry."""
        targets, change = self.watchdog.targets(now_ns)
        if change == 'fresh':
            self._events.append((0, 'module_commands arriving: driving'))
        elif change == 'stale':
            self._events.append((WARN, f'no module_commands for '
                                       f'{self.config.command_timeout:g} s: zero drive, '
                                       'steer held'))
        hold = self._why_held()
        if hold:
            targets = [ModuleTarget.stop()] * self.geometry.module_count
        self.io.write(targets)
        inputs = self.io.read()
        self._note_readiness(inputs)
        updated = self._update_odometry(inputs)
        events, self._events = tuple(self._events), []
        self._inputs = inputs
        return DriveSample(tuple(targets), inputs, self.odometry.pose,
                           tuple(float(v) for v in self.odometry.body_twist), updated,
                           self.watchdog.fresh, self.enabled, hold, events)

    def _why_held(self) -> str:
        """Return why drive must be zero now, or '' if the command may drive."""
        if not self.enabled:
            return 'disabled'
        if self._hold_reason:
            return self._hold_reason
        if not self._ready:
            return 'a device is not ready'
        if not self.watchdog.fresh:
            return 'no fresh module_commands'
        return ''

    def _note_readiness(self, inputs: DriveInputs) -> None:
        """Log once when a device goes bad (naming it) and once when all are back."""
        if inputs.ready != self._ready:
            self._ready = inputs.ready
            if inputs.ready:
                self._events.append((0, 'every device is ready: driving resumes'))
            else:
                problems = '; '.join(inputs.problems()) or 'a device is not ready'
                self._events.append((ERROR, f'{problems}: every drive stopped'))

    def _update_odometry(self, inputs: DriveInputs) -> bool:
        """Integrate the wheels if every module is usable; else keep the last wheel angles."""
        modules = inputs.modules
        if not all(m.usable for m in modules):
            # The next good sample carries the whole motion since the last one.
            self.odometry_skipped += 1
            return False
        self.odometry.update([m.steer_angle for m in modules],
                             [m.drive_position for m in modules],
                             [m.drive_velocity for m in modules])
        return True

"""
The module convention between the robot's units and a SPARK's, both ways, in one place.

The devices already work in wheel rad, wheel rad/s and steering-axis rad (their conversion
factors, :mod:`~swerve_icr_ros.spark.parameter_writes`); what stays in software is a
per-module sign (``*_inverted``) and the absolute sensor's zero (``steer_offset``):

- steer: ``angle = sign * (sensor - offset)``, wrapped to (-pi, pi]; its inverse
  ``sensor = (sign * angle + offset) mod 2 pi`` is the position setpoint, in [0, 2 pi);
- drive: ``wheel = sign * encoder``, and ``encoder = sign * wheel`` for the setpoint, which
  is first clamped to +-``limit`` (a non-finite command is 0) so that any float packs.
"""

import math
from typing import Optional, Tuple

from swerve_icr_ros.core.se2 import wrap_angle
from swerve_icr_ros.drive.interface import ModuleMeasurement
from swerve_icr_ros.spark.backend import DeviceFeedback
from swerve_icr_ros.spark.config import SparkModule, TWO_PI
from swerve_icr_ros.spark.supervision import DeviceState

#: What a module reads while its devices are not usable.
DISCONNECTED = ModuleMeasurement(math.nan, math.nan, math.nan, math.nan, math.nan, math.nan,
                                 connected=False)


def sign(inverted: bool) -> float:
    """Return -1 for an inverted device, else 1."""
    return -1.0 if inverted else 1.0


def drive_setpoint(module: SparkModule, wheel_speed: float, limit: float) -> Tuple[float, str]:
    """
    Return the device's velocity setpoint for ``wheel_speed`` (rad/s) and what was done.

    The second value is '' (passed), 'clamped' (beyond +-``limit``) or 'non-finite' (0).
    """
    if not math.isfinite(wheel_speed):
        return 0.0, 'non-finite'
    action = ''
    if abs(wheel_speed) > limit:
        wheel_speed, action = math.copysign(limit, wheel_speed), 'clamped'
    return sign(module.drive_inverted) * wheel_speed, action


def steer_setpoint(module: SparkModule, angle: float) -> float:
    """Return the sensor-frame position setpoint in [0, 2 pi) for a finite ``angle``."""
    return (sign(module.steer_inverted) * angle + module.steer_offset) % TWO_PI


def drive_position(feedback: DeviceFeedback, state: DeviceState) -> float:
    """
    Return the drive encoder position, continuous across resets (NaN until rebased).

    After a reset the counter restarts at 0; the first STATUS_2 after reconfiguring sets
    ``position_offset`` so that the wheel angle continues where it was (lock held).
    """
    if state.rebase:
        if not state.configured or (feedback.seen.get('STATUS_2', -math.inf)
                                    <= state.configured_at):
            return math.nan
        if math.isfinite(state.last_position):
            state.position_offset = state.last_position - feedback.primary_position
        state.rebase = False
    return feedback.primary_position + state.position_offset


def module_measurement(module: SparkModule, drive: DeviceFeedback, steer: DeviceFeedback,
                       position: float, status_timeout: float,
                       now: float) -> ModuleMeasurement:
    """
    Return the module's measurement from its two devices' feedback.

    ``position`` is the drive encoder's (:func:`drive_position`). A value whose frame is
    older than ``status_timeout`` is NaN.
    """
    def fresh(feedback: DeviceFeedback, frame: str, value: float) -> float:
        return value if feedback.age(frame, now) <= status_timeout else math.nan

    drive_sign, steer_sign = sign(module.drive_inverted), sign(module.steer_inverted)
    angle = wrap_angle(steer_sign * (steer.analog_position - module.steer_offset))
    return ModuleMeasurement(
        steer_angle=fresh(steer, 'STATUS_3', angle),
        steer_velocity=fresh(steer, 'STATUS_2', steer_sign * steer.primary_velocity),
        drive_position=fresh(drive, 'STATUS_2', drive_sign * position),
        drive_velocity=fresh(drive, 'STATUS_2', drive_sign * drive.primary_velocity),
        drive_current=fresh(drive, 'STATUS_0', drive.current),
        steer_current=fresh(steer, 'STATUS_0', steer.current))


def held_steer(measured: float) -> Optional[float]:
    """Return the setpoint that holds a steer where its sensor reads ``measured``."""
    return measured % TWO_PI if math.isfinite(measured) else None

"""
The parameter writes that configure a drive or a steer SPARK, from a SparkDriveConfig.

Units: the SPARKs are configured so that their own units are the module's. A drive encoder
reads wheel rad and wheel rad/s, a steer's absolute analog sensor steering-axis rad in
[0, 2 pi) and its hall encoder steering-axis rad/s, so the loops on the devices run in SI
units and the gains are per rad and per rad/s. Every write is verified against the value
the device echoes (:meth:`~swerve_icr_ros.spark.spark_max.SparkMaxBackend.write_parameter`).
"""

from typing import List

from swerve_icr_ros.spark.backend import ParameterWrite
from swerve_icr_ros.spark.config import PidGains, SparkDriveConfig, TWO_PI
from swerve_icr_ros.spark.protocol import IdleMode, MotorType, Parameter, Sensor

MINIMUM_FIRMWARE = 25
#: Status frames enabled on each kind of device: output/current, faults, encoder (and the
#: absolute analog sensor on steer devices).
DRIVE_STATUSES = (0, 1, 2)
STEER_STATUSES = (0, 1, 2, 3)


def _pid_writes(gains: PidGains) -> List[ParameterWrite]:
    return [ParameterWrite(Parameter.P_0, gains.p), ParameterWrite(Parameter.I_0, gains.i),
            ParameterWrite(Parameter.D_0, gains.d), ParameterWrite(Parameter.F_0, gains.f),
            ParameterWrite(Parameter.I_ZONE_0, 0.0),
            ParameterWrite(Parameter.OUTPUT_MIN_0, -1.0),
            ParameterWrite(Parameter.OUTPUT_MAX_0, 1.0)]


def _common_writes(config: SparkDriveConfig, current_limit: int) -> List[ParameterWrite]:
    """Motor type, brake, current limits and status periods."""
    periods = config.status_periods
    return [
        ParameterWrite(Parameter.MOTOR_TYPE, MotorType.BRUSHED),
        ParameterWrite(Parameter.IDLE_MODE, IdleMode.BRAKE),
        # REVLib documents the smart limit as brushless-only; brushed mode obeys the
        # secondary (chop) limit. Both are written, so either mode is limited.
        ParameterWrite(Parameter.SMART_CURRENT_STALL_LIMIT, current_limit),
        ParameterWrite(Parameter.SMART_CURRENT_FREE_LIMIT, current_limit),
        ParameterWrite(Parameter.CURRENT_CHOP, float(current_limit)),
        ParameterWrite(Parameter.STATUS_0_PERIOD, periods[0]),
        ParameterWrite(Parameter.STATUS_1_PERIOD, periods[1]),
        ParameterWrite(Parameter.STATUS_2_PERIOD, periods[2]),
        ParameterWrite(Parameter.STATUS_3_PERIOD, periods[3]),
    ]


def drive_configuration(config: SparkDriveConfig) -> List[ParameterWrite]:
    """Parameters of a drive SPARK: velocity loop on the encoder, in wheel rad and rad/s."""
    wheel_rad_per_encoder_rev = TWO_PI / config.drive_gear_ratio
    # REV's table gives the ramp in duty cycle per second; 1 / (s from 0 to full).
    ramp = 1.0 / config.drive_ramp_time if config.drive_ramp_time > 0 else 0.0
    return [
        *_common_writes(config, config.drive_current_limit),
        ParameterWrite(Parameter.ENCODER_COUNTS_PER_REV, config.drive_encoder_counts),
        ParameterWrite(Parameter.CLOSED_LOOP_SENSOR, Sensor.MAIN_ENCODER),
        ParameterWrite(Parameter.POSITION_CONVERSION, wheel_rad_per_encoder_rev),
        # native velocity is encoder rpm
        ParameterWrite(Parameter.VELOCITY_CONVERSION, wheel_rad_per_encoder_rev / 60.0),
        ParameterWrite(Parameter.CLOSED_LOOP_RAMP_RATE, ramp),
        *_pid_writes(config.drive_gains),
    ]


def steer_configuration(config: SparkDriveConfig) -> List[ParameterWrite]:
    """Parameters of a steer SPARK: wrapped position loop on the absolute analog sensor."""
    axis_rad_per_encoder_rev = TWO_PI / config.steer_gear_ratio
    axis_rad_per_volt = TWO_PI / config.steer_analog_full_scale
    return [
        *_common_writes(config, config.steer_current_limit),
        ParameterWrite(Parameter.ENCODER_COUNTS_PER_REV, config.steer_encoder_counts),
        ParameterWrite(Parameter.POSITION_CONVERSION, axis_rad_per_encoder_rev),
        ParameterWrite(Parameter.VELOCITY_CONVERSION, axis_rad_per_encoder_rev / 60.0),
        ParameterWrite(Parameter.ANALOG_SENSOR_MODE, 0),  # absolute
        ParameterWrite(Parameter.ANALOG_POSITION_CONVERSION, axis_rad_per_volt),
        ParameterWrite(Parameter.ANALOG_VELOCITY_CONVERSION, axis_rad_per_volt),
        ParameterWrite(Parameter.CLOSED_LOOP_SENSOR, Sensor.ANALOG),
        # the loop takes the short way round the circle
        ParameterWrite(Parameter.POSITION_PID_WRAP_ENABLE, True),
        ParameterWrite(Parameter.POSITION_PID_MIN_INPUT, 0.0),
        ParameterWrite(Parameter.POSITION_PID_MAX_INPUT, TWO_PI),
        *_pid_writes(config.steer_gains),
    ]

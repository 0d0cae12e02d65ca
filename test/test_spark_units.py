"""The module convention and the setpoint clamp, for every float (hypothesis)."""

import math

from hypothesis import given, strategies as st
import pytest

from swerve_icr_ros.spark.config import SparkModule
from swerve_icr_ros.spark.protocol import FRAMES
from swerve_icr_ros.spark.units import drive_setpoint, steer_setpoint

ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True)
MODULES = st.builds(SparkModule, name=st.just('m'), drive_id=st.just(1), steer_id=st.just(2),
                    steer_offset=st.floats(0.0, 6.283), drive_inverted=st.booleans(),
                    steer_inverted=st.booleans())


@given(module=MODULES, command=ANY_FLOAT, limit=st.floats(0.1, 1000.0))
def test_any_drive_command_becomes_a_packable_setpoint_within_limit(module, command, limit):
    setpoint, action = drive_setpoint(module, command, limit)
    assert math.isfinite(setpoint) and abs(setpoint) <= limit
    FRAMES['VELOCITY_SETPOINT'].encode(SETPOINT=setpoint)  # never raises
    sign = -1.0 if module.drive_inverted else 1.0
    if not math.isfinite(command):
        assert (setpoint, action) == (0.0, 'non-finite')
    elif abs(command) > limit:
        assert (setpoint, action) == (sign * math.copysign(limit, command), 'clamped')
    else:
        assert (setpoint, action) == (sign * command, '')


@given(module=MODULES, angle=st.floats(-1e300, 1e300))
def test_any_finite_steer_angle_becomes_a_sensor_setpoint_in_one_turn(module, angle):
    setpoint = steer_setpoint(module, angle)
    assert 0.0 <= setpoint < 2 * math.pi or setpoint == pytest.approx(2 * math.pi)
    FRAMES['POSITION_SETPOINT'].encode(SETPOINT=setpoint)


@given(module=MODULES, angle=st.floats(-math.pi + 1e-6, math.pi))
def test_the_sensor_setpoint_reads_back_as_the_commanded_angle(module, angle):
    # Independent inverse: what the sensor shows at the setpoint, through the module's
    # convention angle = sign * (sensor - offset), wrapped to (-pi, pi].
    sensor = steer_setpoint(module, angle)
    sign = -1.0 if module.steer_inverted else 1.0
    back = math.remainder(sign * (sensor - module.steer_offset), 2 * math.pi)
    assert math.remainder(back - angle, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)

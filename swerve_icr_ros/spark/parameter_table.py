"""
The SPARK MAX parameters the project writes: ids, types, factory defaults and value codec.

Transcribed from REV's public parameter table (``SparkParameters-v0.1.2.md``). A value
travels in PARAMETER_WRITE as 32 raw bits whose meaning the parameter's type gives. A
SPARK's parameters live in RAM; at power-on it loads them from its flash, which holds the
factory defaults of this table until someone burns other values (REVLib's burnFlash, the
REV Hardware Client). This package never burns flash.
"""

from dataclasses import dataclass
import enum
import struct
from typing import Dict


class ParameterType(enum.IntEnum):
    """
    Parameter types as REVLib numbers them (docs/design.md section 6.7).

    REV's frames JSON describes PARAMETER_WRITE_RESPONSE's type field as 1 int .. 4 bool;
    REVLib and SPARK traffic captured by others use int32 0, uint32 1, float 2, bool 3. The
    device checks the type itself (result code 2), so we only report this field.
    """

    INT32 = 0
    UINT32 = 1
    FLOAT = 2
    BOOL = 3


class Parameter(enum.IntEnum):
    """The SPARK parameters this project writes (ids from REV's parameter table)."""

    MOTOR_TYPE = 2
    IDLE_MODE = 6
    CLOSED_LOOP_SENSOR = 9
    CURRENT_CHOP = 11  # A; the secondary current limit, the one brushed mode obeys
    P_0 = 13
    I_0 = 14
    D_0 = 15
    F_0 = 16
    I_ZONE_0 = 17
    OUTPUT_MIN_0 = 19
    OUTPUT_MAX_0 = 20
    SMART_CURRENT_STALL_LIMIT = 59  # A at 0 rpm (brushless mode only, says REVLib)
    SMART_CURRENT_FREE_LIMIT = 60  # A at free speed
    ENCODER_COUNTS_PER_REV = 69
    POSITION_CONVERSION = 112
    VELOCITY_CONVERSION = 113
    CLOSED_LOOP_RAMP_RATE = 114  # duty cycle per second, 0 = no ramp
    ANALOG_POSITION_CONVERSION = 119
    ANALOG_VELOCITY_CONVERSION = 120
    ANALOG_SENSOR_MODE = 122
    POSITION_PID_WRAP_ENABLE = 149
    POSITION_PID_MIN_INPUT = 150
    POSITION_PID_MAX_INPUT = 151
    STATUS_0_PERIOD = 158  # ms (the table says us, its defaults are REV's ms periods)
    STATUS_1_PERIOD = 159
    STATUS_2_PERIOD = 160
    STATUS_3_PERIOD = 161


@dataclass(frozen=True)
class ParameterInfo:
    """Type and factory default of one parameter."""

    kind: ParameterType
    default: object


_U, _F, _B = ParameterType.UINT32, ParameterType.FLOAT, ParameterType.BOOL
PARAMETERS: Dict[Parameter, ParameterInfo] = {
    Parameter.MOTOR_TYPE: ParameterInfo(_U, 1),  # brushless
    Parameter.IDLE_MODE: ParameterInfo(_U, 0),  # coast
    Parameter.CLOSED_LOOP_SENSOR: ParameterInfo(_U, 0),  # none
    Parameter.CURRENT_CHOP: ParameterInfo(_F, 115.0),
    Parameter.P_0: ParameterInfo(_F, 0.0),
    Parameter.I_0: ParameterInfo(_F, 0.0),
    Parameter.D_0: ParameterInfo(_F, 0.0),
    Parameter.F_0: ParameterInfo(_F, 0.0),
    Parameter.I_ZONE_0: ParameterInfo(_F, 0.0),
    Parameter.OUTPUT_MIN_0: ParameterInfo(_F, -1.0),
    Parameter.OUTPUT_MAX_0: ParameterInfo(_F, 1.0),
    Parameter.SMART_CURRENT_STALL_LIMIT: ParameterInfo(_U, 80),
    Parameter.SMART_CURRENT_FREE_LIMIT: ParameterInfo(_U, 20),
    Parameter.ENCODER_COUNTS_PER_REV: ParameterInfo(_U, 4096),
    Parameter.POSITION_CONVERSION: ParameterInfo(_F, 1.0),
    Parameter.VELOCITY_CONVERSION: ParameterInfo(_F, 1.0),
    Parameter.CLOSED_LOOP_RAMP_RATE: ParameterInfo(_F, 0.0),
    Parameter.ANALOG_POSITION_CONVERSION: ParameterInfo(_F, 1.0),
    Parameter.ANALOG_VELOCITY_CONVERSION: ParameterInfo(_F, 1.0),
    Parameter.ANALOG_SENSOR_MODE: ParameterInfo(_U, 0),  # absolute
    Parameter.POSITION_PID_WRAP_ENABLE: ParameterInfo(_B, False),
    Parameter.POSITION_PID_MIN_INPUT: ParameterInfo(_F, 0.0),
    Parameter.POSITION_PID_MAX_INPUT: ParameterInfo(_F, 0.0),
    Parameter.STATUS_0_PERIOD: ParameterInfo(_U, 10),
    Parameter.STATUS_1_PERIOD: ParameterInfo(_U, 250),
    Parameter.STATUS_2_PERIOD: ParameterInfo(_U, 20),
    Parameter.STATUS_3_PERIOD: ParameterInfo(_U, 20),
}


class MotorType(enum.IntEnum):
    """Values of :attr:`Parameter.MOTOR_TYPE`."""

    BRUSHED = 0
    BRUSHLESS = 1


class IdleMode(enum.IntEnum):
    """Values of :attr:`Parameter.IDLE_MODE`."""

    COAST = 0
    BRAKE = 1


class Sensor(enum.IntEnum):
    """Values of :attr:`Parameter.CLOSED_LOOP_SENSOR`."""

    NONE = 0
    MAIN_ENCODER = 1
    ANALOG = 2
    ALT_ENCODER = 3
    DUTY_CYCLE = 4


class ParameterResult(enum.IntEnum):
    """RESULT_CODE of PARAMETER_WRITE_RESPONSE."""

    SUCCESS = 0
    INVALID_ID = 1
    MISMATCHED_TYPE = 2
    ACCESS_MODE = 3
    INVALID = 4
    NOT_IMPLEMENTED = 5


def parameter_to_bits(parameter: int, value) -> int:
    """Return the u32 that carries ``value`` of ``parameter`` in PARAMETER_WRITE."""
    kind = PARAMETERS[Parameter(parameter)].kind
    if kind == ParameterType.FLOAT:
        return struct.unpack('<I', struct.pack('<f', float(value)))[0]
    if kind == ParameterType.BOOL:
        return 1 if value else 0
    if kind == ParameterType.INT32:
        return int(value) & 0xFFFFFFFF
    if not 0 <= int(value) <= 0xFFFFFFFF:
        raise ValueError(f'{Parameter(parameter).name}={value} is not a uint32')
    return int(value)


def parameter_from_bits(parameter: int, bits: int):
    """Return the value of ``parameter`` carried as the u32 ``bits``."""
    kind = PARAMETERS[Parameter(parameter)].kind
    if kind == ParameterType.FLOAT:
        return struct.unpack('<f', struct.pack('<I', bits & 0xFFFFFFFF))[0]
    if kind == ParameterType.BOOL:
        return bool(bits)
    if kind == ParameterType.INT32 and bits >> 31:
        return bits - (1 << 32)
    return bits

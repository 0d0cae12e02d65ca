"""
REV SPARK MAX CAN protocol (firmware 25+): FRC CAN ids, the frame table and its codec.

Every frame the project sends or decodes is one row of :data:`FRAMES`: its API class and
index, its length, and its signals (bit position, width, kind, scale), transcribed from REV's
public frames spec 2.0.0 (``spark-frames-2.0.0-dev.11.json``) and parameter table
(``SparkParameters-v0.1.2.md``). Nothing else in the package packs bytes by hand.

Conventions of the spec, kept here: bit 0 is the least significant bit of byte 0, signals
are little-endian unless marked big-endian (only the firmware build number), a ``float`` is
an IEEE-754 single, and a scaled integer decodes as ``raw * scale``.

This module is plain Python (no python-can), so that anything can reuse it. The parameter
table lives in :mod:`~swerve_icr_ros.spark.parameter_table` and is re-exported here.
"""

from dataclasses import dataclass
import math
import struct
from typing import Dict, Tuple

from swerve_icr_ros.spark.parameter_table import (  # noqa: F401 (the protocol's names)
    IdleMode, MotorType, Parameter, parameter_from_bits, parameter_to_bits, ParameterInfo,
    ParameterResult, PARAMETERS, ParameterType, Sensor)

DEVICE_TYPE_MOTOR_CONTROLLER = 2
MANUFACTURER_REV = 5
MAX_DEVICE_ID = 62  # 63 is the FRC broadcast address


class MalformedFrame(ValueError):
    """A frame whose data is too short for its layout."""


@dataclass(frozen=True)
class FrcCanId:
    """The five fields of a 29-bit FRC CAN arbitration id."""

    device_type: int
    manufacturer: int
    api_class: int
    api_index: int
    device: int


def frc_can_id(api_class: int, api_index: int, device: int,
               device_type: int = DEVICE_TYPE_MOTOR_CONTROLLER,
               manufacturer: int = MANUFACTURER_REV) -> int:
    """Pack an FRC CAN id: ``type<<24 | manufacturer<<16 | class<<10 | index<<6 | device``."""
    if not 0 <= device <= MAX_DEVICE_ID:
        raise ValueError(f'CAN device id {device} is outside 0..{MAX_DEVICE_ID}')
    if not (0 <= api_class < 64 and 0 <= api_index < 16):
        raise ValueError(f'API class/index {api_class}/{api_index} out of range')
    return (device_type << 24 | manufacturer << 16 | api_class << 10 | api_index << 6
            | device)


def split_frc_can_id(arbitration_id: int) -> FrcCanId:
    """Unpack a 29-bit FRC CAN id into its fields."""
    return FrcCanId(device_type=(arbitration_id >> 24) & 0x1F,
                    manufacturer=(arbitration_id >> 16) & 0xFF,
                    api_class=(arbitration_id >> 10) & 0x3F,
                    api_index=(arbitration_id >> 6) & 0x0F,
                    device=arbitration_id & 0x3F)


@dataclass(frozen=True)
class Signal:
    """
    One field of a frame.

    ``kind`` is ``'uint'``, ``'int'`` (two's complement), ``'float'`` (IEEE-754 single) or
    ``'bool'``; a scaled integer is ``value = raw * scale``. Big-endian signals must be
    byte-aligned.
    """

    name: str
    start: int
    length: int
    kind: str = 'uint'
    scale: float = 1.0
    big_endian: bool = False

    def to_raw(self, value) -> int:
        """Return the unsigned bit pattern of ``value`` for this signal."""
        if self.kind == 'float':
            return struct.unpack('<I', struct.pack('<f', float(value)))[0]
        if self.kind == 'bool':
            return 1 if value else 0
        if self.scale != 1.0:
            # Physical values saturate at the representable range rather than wrap round.
            raw = round(float(value) / self.scale)
            low, high = self._raw_range()
            raw = min(max(raw, low), high)
        else:
            raw = int(value)
            low, high = self._raw_range()
            if not low <= raw <= high:
                raise ValueError(f'{self.name}={value} does not fit in {self.length} bits')
        return raw & ((1 << self.length) - 1)

    def from_raw(self, raw: int):
        """Return the value of the unsigned bit pattern ``raw``."""
        if self.kind == 'float':
            return struct.unpack('<f', struct.pack('<I', raw))[0]
        if self.kind == 'bool':
            return bool(raw)
        if self.kind == 'int' and raw >> (self.length - 1):
            raw -= 1 << self.length
        return raw * self.scale if self.scale != 1.0 else raw

    def _raw_range(self) -> Tuple[int, int]:
        if self.kind == 'int':
            return -(1 << (self.length - 1)), (1 << (self.length - 1)) - 1
        return 0, (1 << self.length) - 1


@dataclass(frozen=True)
class Frame:
    """
    Layout of one SPARK frame: FRC API class and index, length in bytes, signals.

    ``remote_request`` marks a frame that is asked for with an RTR frame of the same id and
    answered by the device with data.
    """

    name: str
    api_class: int
    api_index: int
    length: int
    signals: Tuple[Signal, ...] = ()
    remote_request: bool = False

    def arbitration_id(self, device: int) -> int:
        """Return the 29-bit id of this frame for ``device``."""
        return frc_can_id(self.api_class, self.api_index, device)

    def encode(self, **values) -> bytes:
        """Pack signal values (missing signals are 0) into ``length`` bytes."""
        by_name = {s.name: s for s in self.signals}
        unknown = set(values) - set(by_name)
        if unknown:
            raise KeyError(f'{self.name} has no signal {sorted(unknown)}')
        word = 0
        for name, value in values.items():
            signal = by_name[name]
            raw = signal.to_raw(value)
            if signal.big_endian:
                raw = int.from_bytes(raw.to_bytes(signal.length // 8, 'big'), 'little')
            word |= raw << signal.start
        return word.to_bytes(self.length, 'little')

    def decode(self, data: bytes) -> Dict[str, object]:
        """Unpack ``data`` into ``{signal name: value}``; raise :class:`MalformedFrame`."""
        if len(data) < self.length:
            raise MalformedFrame(f'{self.name} needs {self.length} bytes, got {len(data)}')
        word = int.from_bytes(bytes(data[:self.length]), 'little')
        values = {}
        for signal in self.signals:
            raw = (word >> signal.start) & ((1 << signal.length) - 1)
            if signal.big_endian:
                raw = int.from_bytes(raw.to_bytes(signal.length // 8, 'little'), 'big')
            values[signal.name] = signal.from_raw(raw)
        return values


def _setpoint_signals() -> Tuple[Signal, ...]:
    # Velocity and position setpoints share one layout. Units follow the device's
    # conversion factors (we configure rad and rad/s).
    return (Signal('SETPOINT', 0, 32, 'float'),
            Signal('ARBITRARY_FEEDFORWARD', 32, 16, 'int', 0.0009765923),
            Signal('PID_SLOT', 48, 2),
            Signal('ARBITRARY_FEEDFORWARD_UNITS', 50, 1))  # 0 voltage, 1 duty cycle


# STATUS_1 packs four bytes of one-bit flags; we carry each byte as a bitfield and name the
# bits in FAULT_NAMES / WARNING_NAMES (bit i of the byte is entry i).
FAULT_NAMES = ('other', 'motor type', 'sensor', 'CAN', 'temperature', 'gate driver',
               'ESC EEPROM', 'firmware')
WARNING_NAMES = ('brownout', 'overcurrent', 'ESC EEPROM', 'external EEPROM', 'sensor',
                 'stall', 'has reset', 'other')
# The firmware sets 'has reset' (STATUS_1 bit 22, sticky copy bit 46) when it powers up, with
# its parameters reloaded from its flash (what was last burnt there, not what was written
# over CAN since); CLEAR_FAULTS (REVLib's clearFaults) clears the sticky faults and warnings.
HAS_RESET_WARNING = 1 << WARNING_NAMES.index('has reset')

FRAMES: Dict[str, Frame] = {frame.name: frame for frame in (
    Frame('VELOCITY_SETPOINT', 0, 0, 8, _setpoint_signals()),
    Frame('POSITION_SETPOINT', 0, 4, 8, _setpoint_signals()),
    Frame('SET_STATUSES_ENABLED', 1, 0, 4, (
        Signal('MASK', 0, 16),  # bit n selects STATUS_n
        Signal('ENABLED_BITFIELD', 16, 16))),
    Frame('SET_STATUSES_ENABLED_RESPONSE', 1, 1, 5, (
        Signal('RESULT_CODE', 0, 8),  # 0 success, 1 a frame does not exist
        Signal('SPECIFIED_MASK', 8, 16),
        Signal('ENABLED_BITFIELD', 24, 16))),
    Frame('CLEAR_FAULTS', 6, 14, 0),  # no data and no answer
    Frame('GET_FIRMWARE_VERSION', 9, 8, 8, (
        Signal('MAJOR', 0, 8),
        Signal('MINOR', 8, 8),
        Signal('BUILD', 16, 16, big_endian=True),
        Signal('DEBUG_BUILD', 32, 8),
        Signal('HW_REV', 40, 8)), remote_request=True),
    Frame('SECONDARY_HEARTBEAT', 11, 2, 8, (
        Signal('ENABLED_SPARKS_BITFIELD', 0, 64),)),  # bit n enables device n
    Frame('PARAMETER_WRITE', 14, 0, 5, (
        Signal('PARAMETER_ID', 0, 8),
        Signal('VALUE', 8, 32))),  # raw bits; see ParameterType
    Frame('PARAMETER_WRITE_RESPONSE', 14, 1, 7, (
        Signal('PARAMETER_ID', 0, 8),
        Signal('PARAMETER_TYPE', 8, 8),
        Signal('VALUE', 16, 32),  # the value now in force
        Signal('RESULT_CODE', 48, 8))),
    Frame('STATUS_0', 46, 0, 8, (
        Signal('APPLIED_OUTPUT', 0, 16, 'int', 3.082369457075716e-05),  # duty, -1..1
        Signal('VOLTAGE', 16, 12, 'uint', 0.0073260073260073),  # bus voltage, V
        Signal('CURRENT', 28, 12, 'uint', 0.0366300366300366),  # motor current, A
        Signal('MOTOR_TEMPERATURE', 40, 8),  # degC
        Signal('HARD_FORWARD_LIMIT_REACHED', 48, 1, 'bool'),
        Signal('HARD_REVERSE_LIMIT_REACHED', 49, 1, 'bool'),
        Signal('SOFT_FORWARD_LIMIT_REACHED', 50, 1, 'bool'),
        Signal('SOFT_REVERSE_LIMIT_REACHED', 51, 1, 'bool'),
        Signal('INVERTED', 52, 1, 'bool'),
        Signal('PRIMARY_HEARTBEAT_LOCK', 53, 1, 'bool'))),
    Frame('STATUS_1', 46, 1, 8, (
        Signal('ACTIVE_FAULTS', 0, 8),
        Signal('ACTIVE_WARNINGS', 16, 8),
        Signal('STICKY_FAULTS', 24, 8),
        Signal('STICKY_WARNINGS', 40, 8),
        Signal('IS_FOLLOWER', 48, 1, 'bool'))),
    Frame('STATUS_2', 46, 2, 8, (
        Signal('PRIMARY_ENCODER_VELOCITY', 0, 32, 'float'),  # velocity conversion units
        Signal('PRIMARY_ENCODER_POSITION', 32, 32, 'float'))),  # position conversion units
    Frame('STATUS_3', 46, 3, 8, (
        Signal('ANALOG_VOLTAGE', 0, 10, 'uint', 0.0048973607038123),  # V
        Signal('ANALOG_VELOCITY', 10, 22, 'int', 0.007812026887906498),
        Signal('ANALOG_POSITION', 32, 32, 'float'))),
    # Sent by every SPARK every 1 s (MAX) or 1..2 s (Flex): two devices on one CAN id show
    # up as two unique ids under that id.
    Frame('UNIQUE_ID_BROADCAST', 47, 0, 4, (Signal('UNIQUE_ID', 0, 32),)),
)}

# REV frames that every SPARK broadcasts and we deliberately ignore (so that they do not
# count as unknown): legacy status 0 for pre-25 software, and the status frames we never
# enable (4: alternate encoder, 5..7: absolute encoders, I accumulator).
IGNORED_API = frozenset({(6, 0), (46, 4), (46, 5), (46, 6), (46, 7)})

_BY_API = {(f.api_class, f.api_index): f for f in FRAMES.values()}


def frame_for_api(api_class: int, api_index: int):
    """Return the :class:`Frame` with this API class and index, or None."""
    return _BY_API.get((api_class, api_index))


def float32(value: float) -> float:
    """Round ``value`` to the nearest IEEE-754 single, as it travels on the bus."""
    if math.isnan(value):
        return value
    return struct.unpack('<f', struct.pack('<f', value))[0]


def heartbeat_bitfield(devices) -> int:
    """Return the SECONDARY_HEARTBEAT bitfield that enables exactly ``devices``."""
    bits = 0
    for device in devices:
        if not 0 <= device <= MAX_DEVICE_ID:
            raise ValueError(f'CAN device id {device} is outside 0..{MAX_DEVICE_ID}')
        bits |= 1 << device
    return bits


def fault_names(bits: int, names=FAULT_NAMES) -> Tuple[str, ...]:
    """Return the names of the set bits of a STATUS_1 fault or warning byte."""
    return tuple(name for i, name in enumerate(names) if bits >> i & 1)

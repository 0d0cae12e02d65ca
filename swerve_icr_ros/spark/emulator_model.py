"""
One emulated SPARK MAX and its motor: configuration, fault switches, state and physics.

:class:`~swerve_icr_ros.spark.emulator.SparkMaxEmulator` puts these on a bus. The motor model
is a brushed motor: the velocity loop is a first-order lag to the commanded motor speed, the
position loop a proportional law on the (wrapped) error feeding that lag, both saturated at
the motor's free speed. It uses its own loop gains, not the PID gains written to it: it
checks the protocol and the units, not a tuning.
"""

from dataclasses import dataclass, field
import math
from typing import Callable, Dict, Optional, Tuple

from swerve_icr_ros.spark import protocol
from swerve_icr_ros.spark.protocol import Parameter, Sensor

HEARTBEAT_TIMEOUT = 0.1  # s without a heartbeat before a SPARK disables itself
STATUS_FRAME_NAMES = ('STATUS_0', 'STATUS_1', 'STATUS_2', 'STATUS_3')
PERIOD_PARAMETERS = (Parameter.STATUS_0_PERIOD, Parameter.STATUS_1_PERIOD,
                     Parameter.STATUS_2_PERIOD, Parameter.STATUS_3_PERIOD)


@dataclass(frozen=True)
class MotorModel:
    """
    A brushed DC motor behind a gearbox, seen from its shaft encoder.

    ``gear_ratio`` is motor revolutions per output revolution; the output carries the
    absolute (analog) sensor, one output turn spanning ``analog_full_scale`` volts.
    """

    free_speed_rpm: float = 5330.0  # CIM and the RS775 of a PG71 are both about 5300 rpm
    time_constant: float = 0.05  # s, velocity response
    free_current: float = 2.7  # A
    stall_current: float = 131.0  # A
    gear_ratio: float = 8.0
    position_gain: float = 8.0  # 1/s, model position loop bandwidth
    analog_full_scale: float = 3.3  # V per output turn


CIM_DRIVE = MotorModel()
PG71_STEER = MotorModel(free_current=1.1, stall_current=22.0, gear_ratio=71.0)


@dataclass
class EmulatedSpark:
    """
    Configuration and fault switches of one emulated device (mutable at run time).

    ``analog_offset`` (rad) is where the absolute sensor's zero sits on the output, i.e. the
    offset a calibration must find. ``failing_parameter`` is refused with result INVALID.
    ``flash`` holds parameter values burnt into the device (loaded at power-on over the
    factory defaults). ``heartbeat_locked``: the device is locked to a roboRIO's heartbeat
    and ignores ours. ``unique_id`` is what it broadcasts (None: derived from the CAN id);
    ``twin_unique_id`` adds a second device on the same CAN id, which broadcasts that id and
    answers every request too. ``payload_override`` maps a status frame name to a function
    returning the data bytes to send instead of the real ones (corrupt or NaN payloads).
    """

    device: int
    motor: MotorModel = CIM_DRIVE
    firmware: Tuple[int, int, int] = (25, 0, 3)
    silent: bool = False
    active_faults: int = 0
    failing_parameter: Optional[int] = None
    analog_offset: float = 0.0
    bus_voltage: float = 12.3
    temperature: float = 28.0
    flash: Dict[int, object] = field(default_factory=dict)
    heartbeat_locked: bool = False
    unique_id: Optional[int] = None
    twin_unique_id: Optional[int] = None
    payload_override: Dict[str, Callable[[], bytes]] = field(default_factory=dict)

    @property
    def unique_ids(self) -> Tuple[int, ...]:
        """Return the unique ids answering under this CAN id (two with a twin)."""
        own = self.unique_id if self.unique_id is not None else 0x5A000000 + self.device
        return (own,) if self.twin_unique_id is None else (own, self.twin_unique_id)


@dataclass(frozen=True)
class EmulatedState:
    """
    A snapshot of one emulated device, for tests and the bench.

    ``disabled_at`` is the emulator-clock (``time.monotonic()``) instant the device last
    stopped being enabled: an explicit heartbeat without its bit, or the last heartbeat
    plus :data:`HEARTBEAT_TIMEOUT` (NaN while enabled or never enabled).
    """

    device: int
    enabled: bool
    control: str  # 'none', 'velocity' or 'position'
    setpoint: float
    motor_rotations: float
    motor_rpm: float
    output_angle: float  # rad, the output shaft (wheel or steering axis)
    output_velocity: float  # rad/s
    enabled_statuses: int
    parameters: Dict[int, object]
    received: Dict[str, int]
    has_reset: bool = False  # the 'has reset' warning is set
    resets: int = 0  # calls of SparkMaxEmulator.reset
    disabled_at: float = math.nan


@dataclass
class EmulatedDevice:
    """The live state of one emulated device, and its physics (the emulator's lock held)."""

    config: EmulatedSpark
    parameters: Dict[int, object] = field(default_factory=dict)
    enabled_statuses: int = 0b0011  # STATUS_0 and STATUS_1 are on from power-on
    last_heartbeat: float = -math.inf
    zero_heartbeat_at: float = -math.inf  # latest heartbeat without this device's bit
    control: str = 'none'
    setpoint: float = 0.0
    rotations: float = 0.0
    rpm: float = 0.0
    command_rpm: float = 0.0
    next_due: Dict[str, float] = field(default_factory=dict)
    received: Dict[str, int] = field(default_factory=dict)
    has_reset: bool = True  # set at power-on, cleared by CLEAR_FAULTS
    encoder_zero: float = 0.0  # motor rotations where the encoder counter restarted
    booting_until: float = -math.inf  # silent while it restarts
    resets: int = 0

    def __post_init__(self):
        """Load the parameters from flash, as at power-on."""
        self.parameters = self.flash_contents()

    def flash_contents(self) -> Dict[int, object]:
        """Return the factory defaults with what was burnt into flash over them."""
        values = {int(p): info.default for p, info in protocol.PARAMETERS.items()}
        values.update({int(p): v for p, v in self.config.flash.items()})
        return values

    def quiet(self, now: float) -> bool:
        return self.config.silent or now < self.booting_until

    @property
    def modern(self) -> bool:
        return self.config.firmware[0] >= 25

    def enabled(self, now: float) -> bool:
        return (self.last_heartbeat > self.zero_heartbeat_at
                and now - self.last_heartbeat <= HEARTBEAT_TIMEOUT
                and not self.config.active_faults)

    def disabled_at(self, now: float) -> float:
        """Return when the device stopped being enabled (NaN if enabled or never was)."""
        if self.enabled(now) or self.last_heartbeat == -math.inf:
            return math.nan
        if self.zero_heartbeat_at > self.last_heartbeat:
            return self.zero_heartbeat_at
        return self.last_heartbeat + HEARTBEAT_TIMEOUT

    def heartbeat(self, enabled: bool, now: float) -> None:
        """Take one SECONDARY_HEARTBEAT with (``enabled``) or without this device's bit."""
        if self.config.heartbeat_locked:
            return  # it obeys the roboRIO's heartbeat only
        if enabled:
            self.last_heartbeat = now
        elif self.enabled(now):
            self.zero_heartbeat_at = now

    def power_up(self, now: float, boot_time: float) -> None:
        """Forget everything that lives in RAM, as a SPARK that lost power does."""
        self.parameters = self.flash_contents()
        self.enabled_statuses = 0b0011
        self.last_heartbeat = self.zero_heartbeat_at = -math.inf
        self.control, self.setpoint, self.command_rpm = 'none', 0.0, 0.0
        self.next_due = {}
        self.has_reset = True
        self.encoder_zero = self.rotations  # the wheel keeps its angle, the counter restarts
        self.booting_until = now + boot_time
        self.resets += 1

    def output_turns(self) -> float:
        return self.rotations / self.config.motor.gear_ratio

    def analog_voltage(self) -> float:
        turns = self.output_turns() + self.config.analog_offset / (2 * math.pi)
        return (turns % 1.0) * self.config.motor.analog_full_scale

    def advance(self, dt: float, now: float) -> None:
        """Step the motor by ``dt`` seconds under the current control."""
        motor = self.config.motor
        command = 0.0
        if self.enabled(now) and self.control == 'velocity':
            command = self.setpoint / (self.parameters[Parameter.VELOCITY_CONVERSION] or 1.0)
        elif self.enabled(now) and self.control == 'position':
            command = self._position_loop()
        command = max(-motor.free_speed_rpm, min(motor.free_speed_rpm, command))
        self.command_rpm = command
        self.rpm += (command - self.rpm) * (1.0 - math.exp(-dt / motor.time_constant))
        self.rotations += self.rpm / 60.0 * dt

    def _position_loop(self) -> float:
        """Motor rpm commanded by the model's proportional position loop."""
        motor = self.config.motor
        params = self.parameters
        if params[Parameter.CLOSED_LOOP_SENSOR] == Sensor.ANALOG:
            factor = params[Parameter.ANALOG_POSITION_CONVERSION] or 1.0
            measured = self.analog_voltage() * factor
            units_per_motor_rev = motor.analog_full_scale * factor / motor.gear_ratio
        else:
            factor = params[Parameter.POSITION_CONVERSION] or 1.0
            measured = (self.rotations - self.encoder_zero) * factor
            units_per_motor_rev = factor
        error = self.setpoint - measured
        if params[Parameter.POSITION_PID_WRAP_ENABLE]:
            low = params[Parameter.POSITION_PID_MIN_INPUT]
            span = params[Parameter.POSITION_PID_MAX_INPUT] - low
            if span > 0:
                error = (error + span / 2) % span - span / 2
        return motor.position_gain * error / units_per_motor_rev * 60.0

    def status_values(self, name: str, now: float) -> dict:
        """Return the signal values of status frame ``name`` now."""
        motor = self.config.motor
        params = self.parameters
        if name == 'STATUS_0':
            enabled = self.enabled(now)
            applied = self.command_rpm / motor.free_speed_rpm if enabled else 0.0
            slip = abs(applied - self.rpm / motor.free_speed_rpm)
            current = motor.free_current * abs(applied) + motor.stall_current * slip
            return {'APPLIED_OUTPUT': applied, 'VOLTAGE': self.config.bus_voltage,
                    'CURRENT': current if enabled else 0.0,
                    'MOTOR_TEMPERATURE': round(self.config.temperature),
                    'PRIMARY_HEARTBEAT_LOCK': self.config.heartbeat_locked}
        if name == 'STATUS_1':
            warnings = protocol.HAS_RESET_WARNING if self.has_reset else 0
            return {'ACTIVE_FAULTS': self.config.active_faults,
                    'STICKY_FAULTS': self.config.active_faults,
                    'ACTIVE_WARNINGS': warnings, 'STICKY_WARNINGS': warnings}
        if name == 'STATUS_2':
            # Positions come from a quadrature counter: whole counts only.
            counts = params[Parameter.ENCODER_COUNTS_PER_REV] or 1
            rotations = math.floor((self.rotations - self.encoder_zero) * counts) / counts
            return {
                'PRIMARY_ENCODER_VELOCITY': self.rpm * params[Parameter.VELOCITY_CONVERSION],
                'PRIMARY_ENCODER_POSITION': rotations * params[Parameter.POSITION_CONVERSION]}
        voltage = self.analog_voltage()
        volts_per_second = self.rpm / 60.0 / motor.gear_ratio * motor.analog_full_scale
        return {'ANALOG_VOLTAGE': voltage,
                'ANALOG_VELOCITY': volts_per_second
                * params[Parameter.ANALOG_VELOCITY_CONVERSION],
                'ANALOG_POSITION': voltage * params[Parameter.ANALOG_POSITION_CONVERSION]}

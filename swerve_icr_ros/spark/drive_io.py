"""
The real drive hardware: one drive and one steer SPARK MAX per module.

:class:`SparkDriveIO` is the :class:`~swerve_icr_ros.drive.interface.DriveIO` of the robot. Units:

- The SPARKs are configured so that their own units are the module's: the drive encoder
  reads wheel rad and wheel rad/s (position and velocity conversion factors from the gear
  ratio), the steer's absolute analog sensor reads steering-axis rad in [0, 2 pi) and its
  hall encoder steering-axis rad/s. The closed loops on the devices therefore run in SI
  units and the gains are per rad and per rad/s.
- What stays in software is the module convention: a per-module sign (``*_inverted``) and
  the absolute-encoder zero (``steer_offset``): ``angle = sign * (sensor - offset)``.

Safety: the heartbeat that keeps the SPARKs enabled is sent by a thread of its own, but only
while :meth:`SparkDriveIO.write` keeps being called (``write_timeout``), so a stalled control
loop disables every SPARK. While any device is silent (``status_timeout``), reports an
active fault or is not configured, every drive is commanded to zero and every steer holds.

Resets: the configuration lives in the SPARK's RAM (nothing is burnt to flash), so a device
that browns out or loses power comes back with factory defaults. A supervisor thread treats
a device as reset, and so unconfigured, when its status frames stop for ``status_timeout``
(a reset device also never sends STATUS_2/3 again by itself, they are off by default) or
when its STATUS_1 raises the firmware's 'has reset' warning after having shown it clear. An
unconfigured device is left out of the heartbeat and gets no setpoints (it stays disabled);
once it talks again the supervisor re-runs its whole start-up sequence (firmware, verified
parameter writes, status frames, CLEAR_FAULTS), retrying every ``reconfigure_retry`` seconds,
and marks it configured. The control loop never waits for it. A drive's encoder counter
restarts at 0 on a reset; its position is rebased so that the wheel angle stays continuous.
"""

from dataclasses import dataclass, field
import logging
import math
import threading
import time
from typing import List, Optional, Sequence, Tuple

import can

from swerve_icr_ros.core.se2 import wrap_angle
from swerve_icr_ros.drive.interface import DeviceStatus, DriveIO, ModuleMeasurement, ModuleTarget
from swerve_icr_ros.spark import protocol
from swerve_icr_ros.spark.backend import (BusCounters, DeviceFeedback, ParameterWrite,
                                          SparkError, SparkMaxBackend)
from swerve_icr_ros.spark.bus_load import estimate_bus_load
from swerve_icr_ros.spark.protocol import IdleMode, MotorType, Parameter, Sensor

LOG = logging.getLogger(__name__)
MINIMUM_FIRMWARE = 25
TWO_PI = 2.0 * math.pi
OK, WARN, ERROR = 0, 1, 2  # diagnostic_msgs/DiagnosticStatus levels


class SparkStartupError(RuntimeError):
    """Start-up failed: a device is missing, too old, or refused a parameter."""


@dataclass(frozen=True)
class PidGains:
    """PID slot 0 of a SPARK, in the device's (converted) units, output in duty cycle."""

    p: float
    i: float = 0.0
    d: float = 0.0
    f: float = 0.0
    i_zone: float = 0.0
    output_min: float = -1.0
    output_max: float = 1.0


@dataclass(frozen=True)
class StatusPeriods:
    """Status frame periods in ms (STATUS_3 is enabled on steer devices only)."""

    status_0: int = 20
    status_1: int = 100
    status_2: int = 20
    status_3: int = 20


@dataclass(frozen=True)
class SparkModule:
    """CAN ids and conventions of one module."""

    name: str
    drive_id: int
    steer_id: int
    steer_offset: float = 0.0  # rad, absolute sensor reading when the wheel points forward
    drive_inverted: bool = False
    steer_inverted: bool = False


@dataclass(frozen=True)
class SparkDriveConfig:
    """
    Hardware constants shared by every module, and the timing of the IO.

    Gear ratios are encoder revolutions per wheel (drive) or steering-axis (steer)
    revolution; encoder counts are per encoder revolution, every edge of A and B.
    """

    drive_gear_ratio: float = 8.0
    steer_gear_ratio: float = 71.0
    drive_encoder_counts: int = 1440  # 360 CPR quadrature (AndyMark E4T)
    steer_encoder_counts: int = 28  # PG71 motor hall encoder: 7 pulses per motor rev
    steer_analog_full_scale: float = 3.3  # V for one turn of the absolute sensor
    drive_gains: PidGains = PidGains(p=0.01, f=0.015)
    steer_gains: PidGains = PidGains(p=1.0)
    status_periods: StatusPeriods = field(default_factory=StatusPeriods)
    heartbeat_period: float = 0.02  # s; a SPARK disables 0.1 s after the last heartbeat
    write_timeout: float = 0.1  # s without write() before the heartbeat stops
    status_timeout: float = 0.2  # s of silence before a device is in error
    response_timeout: float = 0.1  # s per request attempt
    reconfigure_retry: float = 1.0  # s between reconfiguration attempts of a reset device
    write_rate: float = 50.0  # Hz at which write() is called (for the bus-load estimate)
    bitrate: int = 1_000_000  # bit/s of the bus (for the bus-load estimate)

    def __post_init__(self):
        """Reject constants that would make the conversions meaningless."""
        for name in ('drive_gear_ratio', 'steer_gear_ratio', 'steer_analog_full_scale',
                     'heartbeat_period', 'write_timeout', 'status_timeout',
                     'reconfigure_retry'):
            if not getattr(self, name) > 0:
                raise ValueError(f'{name} must be > 0, got {getattr(self, name)}')
        for name in ('drive_encoder_counts', 'steer_encoder_counts'):
            if not 1 <= getattr(self, name) <= 0xFFFFFFFF:
                raise ValueError(f'{name} must be a positive integer')
        if self.heartbeat_period > 0.05:
            raise ValueError('heartbeat_period must be <= 0.05 s (SPARK timeout is 0.1 s)')


def _pid_writes(gains: PidGains) -> List[ParameterWrite]:
    return [ParameterWrite(Parameter.P_0, gains.p), ParameterWrite(Parameter.I_0, gains.i),
            ParameterWrite(Parameter.D_0, gains.d), ParameterWrite(Parameter.F_0, gains.f),
            ParameterWrite(Parameter.I_ZONE_0, gains.i_zone),
            ParameterWrite(Parameter.OUTPUT_MIN_0, gains.output_min),
            ParameterWrite(Parameter.OUTPUT_MAX_0, gains.output_max)]


def _period_writes(periods: StatusPeriods) -> List[ParameterWrite]:
    return [ParameterWrite(Parameter.STATUS_0_PERIOD, periods.status_0),
            ParameterWrite(Parameter.STATUS_1_PERIOD, periods.status_1),
            ParameterWrite(Parameter.STATUS_2_PERIOD, periods.status_2),
            ParameterWrite(Parameter.STATUS_3_PERIOD, periods.status_3)]


def drive_configuration(config: SparkDriveConfig) -> List[ParameterWrite]:
    """Parameters of a drive SPARK: velocity loop on the encoder, in wheel rad and rad/s."""
    wheel_rad_per_encoder_rev = TWO_PI / config.drive_gear_ratio
    return [
        ParameterWrite(Parameter.MOTOR_TYPE, MotorType.BRUSHED),
        ParameterWrite(Parameter.IDLE_MODE, IdleMode.BRAKE),
        ParameterWrite(Parameter.ENCODER_COUNTS_PER_REV, config.drive_encoder_counts),
        ParameterWrite(Parameter.CLOSED_LOOP_SENSOR, Sensor.MAIN_ENCODER),
        ParameterWrite(Parameter.POSITION_CONVERSION, wheel_rad_per_encoder_rev),
        # native velocity is encoder rpm
        ParameterWrite(Parameter.VELOCITY_CONVERSION, wheel_rad_per_encoder_rev / 60.0),
        *_pid_writes(config.drive_gains),
        *_period_writes(config.status_periods),
    ]


def steer_configuration(config: SparkDriveConfig) -> List[ParameterWrite]:
    """Parameters of a steer SPARK: wrapped position loop on the absolute analog sensor."""
    axis_rad_per_encoder_rev = TWO_PI / config.steer_gear_ratio
    axis_rad_per_volt = TWO_PI / config.steer_analog_full_scale
    return [
        ParameterWrite(Parameter.MOTOR_TYPE, MotorType.BRUSHED),
        ParameterWrite(Parameter.IDLE_MODE, IdleMode.BRAKE),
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
        *_period_writes(config.status_periods),
    ]


DRIVE_STATUSES = (0, 1, 2)  # output/current, faults, encoder
STEER_STATUSES = (0, 1, 2, 3)  # ... and the absolute analog sensor
_REQUIRED_FRAMES = {'drive': ('STATUS_0', 'STATUS_2'),
                    'steer': ('STATUS_0', 'STATUS_2', 'STATUS_3')}


@dataclass(frozen=True)
class _Device:
    name: str
    can_id: int
    role: str  # 'drive' or 'steer'

    @property
    def label(self) -> str:
        return f'{self.name} (CAN id {self.can_id})'


@dataclass
class _Configuration:
    """Whether a device holds our configuration, and the reconfigurations it went through."""

    configured: bool = False
    configured_at: float = -math.inf  # time.monotonic() the configuration was finished
    reason: str = ''  # why the device is being reconfigured
    error: Optional[str] = None  # the last failed attempt's reason
    attempts: int = 0  # of the current reconfiguration
    next_attempt: float = -math.inf
    reconfigurations: int = 0  # successful, since start
    reset_clear_seen: bool = False  # a STATUS_1 without 'has reset' came after configuring
    last_status_1: float = -math.inf  # arrival time of the latest STATUS_1 looked at
    position_offset: float = 0.0  # added to the drive encoder (rebased after a reset)
    last_position: float = math.nan  # drive encoder position + offset when it went
    rebase: bool = False  # rebase position_offset on the first STATUS_2 after configuring


class SparkDriveIO(DriveIO):
    """
    Eight SPARK MAX (four modules) on a python-can bus, behind :class:`DriveIO`.

    Call :meth:`start` once (it raises :class:`SparkStartupError`), then :meth:`write` and
    :meth:`read` every control cycle, and :meth:`close` at the end. The bus belongs to the
    caller, who shuts it down after :meth:`close`.
    """

    def __init__(self, bus: can.BusABC, modules: Sequence[SparkModule],
                 config: SparkDriveConfig = SparkDriveConfig(), logger=None):
        """
        Prepare the IO for ``modules`` on ``bus``; nothing is sent before start().

        ``logger`` (anything with ``info``, ``warning`` and ``error`` taking one string, such
        as a ROS node's logger) gets the reconfiguration events; a :mod:`logging` logger by
        default.
        """
        self._modules = tuple(modules)
        self._config = config
        self._devices = tuple(
            device for m in self._modules for device in (
                _Device(f'{m.name}_drive', m.drive_id, 'drive'),
                _Device(f'{m.name}_steer', m.steer_id, 'steer')))
        ids = [d.can_id for d in self._devices]
        if len(set(ids)) != len(ids):
            raise ValueError(f'CAN ids must be distinct, got {ids}')
        self._backend = SparkMaxBackend(bus, ids, response_timeout=config.response_timeout)
        self._firmware = {}
        self._log = logger if logger is not None else LOG
        self._configuration = {d.can_id: _Configuration() for d in self._devices}
        self._steer_setpoints: List[Optional[float]] = [None] * len(self._modules)
        self._lock = threading.Lock()
        self._last_write = -math.inf
        self._troubles_reported = 0
        self._heartbeat_stop = threading.Event()
        self._heartbeat_thread: Optional[threading.Thread] = None
        self._supervisor_thread: Optional[threading.Thread] = None

    @property
    def module_count(self) -> int:
        """Return the number of modules."""
        return len(self._modules)

    @property
    def backend(self) -> SparkMaxBackend:
        """Return the SPARK protocol layer, for its counters and for tests."""
        return self._backend

    # -- start-up ------------------------------------------------------------------------

    def start(self) -> None:
        """
        Check firmware, write and verify the configuration, enable statuses, heartbeat.

        Raise :class:`SparkStartupError` naming the device (and the parameter) that failed.
        """
        for device in self._devices:
            try:
                self._check_firmware(device)
            except SparkError as error:
                raise SparkStartupError(f'{device.label} {error}') from error
        for device in self._devices:
            try:
                self._configure(device)
            except SparkError as error:
                raise SparkStartupError(f'{device.label}: {error}') from error
        self._wait_for_feedback()
        self._last_write = time.monotonic()
        self._heartbeat_stop.clear()
        self._heartbeat_thread = threading.Thread(
            target=self._heartbeat_loop, name='spark-heartbeat', daemon=True)
        self._heartbeat_thread.start()
        self._supervisor_thread = threading.Thread(
            target=self._supervisor_loop, name='spark-supervisor', daemon=True)
        self._supervisor_thread.start()

    def _check_firmware(self, device: _Device) -> None:
        """Ask ``device`` for its firmware; raise :class:`SparkError` if absent or too old."""
        version = self._backend.firmware_version(device.can_id)
        if version is None:
            raise SparkError('does not answer GET_FIRMWARE_VERSION')
        if version.major < MINIMUM_FIRMWARE:
            raise SparkError(
                f'runs firmware {version}; {MINIMUM_FIRMWARE}.0.0 or later is required '
                '(update it with the REV Hardware Client)')
        self._firmware[device.can_id] = version

    def _configure(self, device: _Device) -> None:
        """Write and verify the parameters, enable the statuses, clear the sticky flags."""
        if device.role == 'drive':
            writes, statuses = drive_configuration(self._config), DRIVE_STATUSES
        else:
            writes, statuses = steer_configuration(self._config), STEER_STATUSES
        for write in writes:
            if self._heartbeat_stop.is_set() and self._supervisor_thread is not None:
                raise SparkError('closing: configuration abandoned')
            self._backend.configure(device.can_id, [write])
        self._backend.enable_status_frames(device.can_id, statuses)
        # 'has reset' was raised at power-on; clearing it lets the next reset show.
        self._backend.clear_faults(device.can_id)
        with self._lock:
            state = self._configuration[device.can_id]
            state.configured = True
            state.configured_at = time.monotonic()
            state.reset_clear_seen = False
            state.error = None

    def _wait_for_feedback(self) -> None:
        """Return once every device sends the status frames it was asked for."""
        deadline = time.monotonic() + max(1.0, 5 * self._config.status_timeout)
        while True:
            now = time.monotonic()
            problems = [(d, self._problem(d, self._backend.feedback(d.can_id), now))
                        for d in self._devices]
            problems = [(d, p) for d, p in problems if p is not None]
            if not problems:
                return
            if now > deadline:
                device, problem = problems[0]
                raise SparkStartupError(f'{device.name} (CAN id {device.can_id}): {problem}')
            time.sleep(0.01)

    def _heartbeat_loop(self) -> None:
        period = self._config.heartbeat_period
        next_beat = time.monotonic()
        while not self._heartbeat_stop.wait(max(0.0, next_beat - time.monotonic())):
            next_beat += period
            now = time.monotonic()
            next_beat = max(next_beat, now)
            with self._lock:
                alive = now - self._last_write <= self._config.write_timeout
                # An unconfigured device stays disabled: it runs on factory defaults.
                ids = [d.can_id for d in self._devices
                       if self._configuration[d.can_id].configured]
            if alive:
                self._backend.send_heartbeat(ids)

    # -- reset detection and reconfiguration ---------------------------------------------

    def _supervisor_loop(self) -> None:
        period = min(0.02, self._config.status_timeout / 4)
        while not self._heartbeat_stop.wait(period):
            for device in self._devices:
                if self._heartbeat_stop.is_set():
                    return
                self._supervise(device)

    def _supervise(self, device: _Device) -> None:
        """Notice a reset of ``device``, or reconfigure it once it talks again."""
        now = time.monotonic()
        feedback = self._backend.feedback(device.can_id)
        with self._lock:
            state = self._configuration[device.can_id]
            if state.configured:
                reason = self._reset_evidence(device, state, feedback, now)
                if reason is None:
                    return
                state.configured = False
                state.reason, state.error, state.attempts = reason, None, 0
                state.next_attempt = now
                if device.role == 'drive' and not state.rebase:
                    state.last_position = feedback.primary_position + state.position_offset
                    state.rebase = True
            elif now < state.next_attempt or not self._talking(feedback, now):
                return
            else:
                reason = None
                state.attempts += 1
                attempt = state.attempts
        if reason is not None:
            self._log.warning(f'{device.label}: {reason}; reconfiguring it, every drive '
                              'stopped meanwhile')
            return
        try:
            self._check_firmware(device)
            self._configure(device)
        except SparkError as error:
            with self._lock:
                state.error = f'attempt {attempt} failed: {error}'
                state.next_attempt = time.monotonic() + self._config.reconfigure_retry
            self._log.error(f'{device.label}: reconfiguration attempt {attempt} failed: '
                            f'{error}; every drive stays stopped, next attempt in '
                            f'{self._config.reconfigure_retry:g} s')
            return
        with self._lock:
            state.reconfigurations += 1
            count = state.reconfigurations
        self._log.info(f'{device.label} reconfigured after {state.reason} (attempt {attempt}, '
                       f'reconfiguration {count} since start)')

    def _reset_evidence(self, device: _Device, state: _Configuration,
                        feedback: DeviceFeedback, now: float) -> Optional[str]:
        """Why a configured ``device`` must be taken as reset, or None (lock held)."""
        for frame in _REQUIRED_FRAMES[device.role]:
            # Frames get status_timeout after configuring to start.
            last = max(feedback.seen.get(frame, -math.inf), state.configured_at)
            if now - last > self._config.status_timeout:
                return f'status frames stopped (no {frame} for {now - last:.2f} s)'
        arrived = feedback.seen.get('STATUS_1', -math.inf)
        if arrived > state.last_status_1 and arrived > state.configured_at:
            state.last_status_1 = arrived
            has_reset = ((feedback.active_warnings | feedback.sticky_warnings)
                         & protocol.HAS_RESET_WARNING)
            # Only a flag that rises counts: a STATUS_1 sent before our CLEAR_FAULTS may
            # still carry the power-on one, and a firmware that keeps it set is not reset.
            if has_reset and state.reset_clear_seen:
                return "'has reset' warning"
            if not has_reset:
                state.reset_clear_seen = True
        return None

    def _talking(self, feedback: DeviceFeedback, now: float) -> bool:
        """Return True if ``device`` sends the statuses that are on from power-on."""
        return any(feedback.age(frame, now) <= self._config.status_timeout
                   for frame in ('STATUS_0', 'STATUS_1'))

    # -- the DriveIO interface ---------------------------------------------------------------

    def write(self, targets: Sequence[ModuleTarget]) -> None:
        """Send drive velocity and steer position setpoints (drives zero while unhealthy)."""
        if len(targets) != len(self._modules):
            raise ValueError(f'expected {len(self._modules)} targets, got {len(targets)}')
        with self._lock:
            self._last_write = time.monotonic()
        healthy = self.healthy()
        with self._lock:
            configured = {i for i, c in self._configuration.items() if c.configured}
        for index, (module, target) in enumerate(zip(self._modules, targets)):
            sign = -1.0 if module.drive_inverted else 1.0
            velocity = target.drive_velocity
            if not healthy or not math.isfinite(velocity):
                velocity = 0.0
            if module.drive_id in configured:
                self._backend.send_velocity(module.drive_id, sign * velocity)
            setpoint = self._steer_setpoint(index, module, target.steer_angle, healthy)
            if setpoint is not None and module.steer_id in configured:
                self._backend.send_position(module.steer_id, setpoint)

    def _steer_setpoint(self, index: int, module: SparkModule, angle: float,
                        healthy: bool) -> Optional[float]:
        """Sensor-frame setpoint in [0, 2 pi): the new angle, or the held one."""
        if healthy and math.isfinite(angle):
            sign = -1.0 if module.steer_inverted else 1.0
            self._steer_setpoints[index] = (sign * angle + module.steer_offset) % TWO_PI
        elif self._steer_setpoints[index] is None:
            # Nothing commanded yet: hold where the wheel is.
            measured = self._backend.feedback(module.steer_id).analog_position
            if math.isfinite(measured):
                self._steer_setpoints[index] = measured % TWO_PI
        return self._steer_setpoints[index]

    def read(self) -> list:
        """
        Return a :class:`ModuleMeasurement` per module.

        A value whose frame has not arrived for ``status_timeout`` is NaN: stale data is
        never passed on as a measurement.
        """
        now = time.monotonic()
        limit = self._config.status_timeout

        def fresh(feedback: DeviceFeedback, frame: str, value: float) -> float:
            return value if feedback.age(frame, now) <= limit else math.nan

        measurements = []
        for module in self._modules:
            drive = self._backend.feedback(module.drive_id)
            steer = self._backend.feedback(module.steer_id)
            drive_sign = -1.0 if module.drive_inverted else 1.0
            steer_sign = -1.0 if module.steer_inverted else 1.0
            angle = steer_sign * (steer.analog_position - module.steer_offset)
            measurements.append(ModuleMeasurement(
                steer_angle=fresh(steer, 'STATUS_3', wrap_angle(angle)),
                steer_velocity=fresh(steer, 'STATUS_2', steer_sign * steer.primary_velocity),
                drive_position=fresh(drive, 'STATUS_2',
                                     drive_sign * self._drive_position(module, drive)),
                drive_velocity=fresh(drive, 'STATUS_2', drive_sign * drive.primary_velocity),
                drive_current=fresh(drive, 'STATUS_0', drive.current),
                steer_current=fresh(steer, 'STATUS_0', steer.current)))
        return measurements

    def _drive_position(self, module: SparkModule, feedback: DeviceFeedback) -> float:
        """Drive encoder position, continuous across resets of the device (NaN meanwhile)."""
        with self._lock:
            state = self._configuration[module.drive_id]
            if state.rebase:
                if not state.configured or (feedback.seen.get('STATUS_2', -math.inf)
                                            <= state.configured_at):
                    return math.nan
                if math.isfinite(state.last_position):
                    state.position_offset = state.last_position - feedback.primary_position
                state.rebase = False
            return feedback.primary_position + state.position_offset

    def healthy(self) -> bool:
        """Return True if every device is fresh and free of active faults."""
        now = time.monotonic()
        return all(self._problem(d, self._backend.feedback(d.can_id), now) is None
                   for d in self._devices)

    def _problem(self, device: _Device, feedback: DeviceFeedback,
                 now: float) -> Optional[str]:
        """Why ``device`` is unusable, or None."""
        problems = []
        for frame in _REQUIRED_FRAMES[device.role]:
            age = feedback.age(frame, now)
            if age > self._config.status_timeout:
                problems.append(f'no {frame} for {age:.2f} s' if math.isfinite(age)
                                else f'no {frame} received')
                break
        if feedback.active_faults:
            problems.append('fault: '
                            + ', '.join(protocol.fault_names(feedback.active_faults)))
        with self._lock:
            state = self._configuration[device.can_id]
            if not state.configured:
                problems.append((f'reconfiguring after {state.reason}' if state.reason
                                 else 'not configured')
                                + (f', {state.error}' if state.error else ''))
        return '; '.join(problems) if problems else None

    def status(self) -> list:
        """Return a :class:`DeviceStatus` per SPARK, then one for the bus."""
        now = time.monotonic()
        statuses = []
        for device in self._devices:
            feedback = self._backend.feedback(device.can_id)
            problem = self._problem(device, feedback, now)
            warnings = protocol.fault_names(feedback.active_warnings, protocol.WARNING_NAMES)
            # 'has reset' of a configured device is handled: that reset is behind us.
            worrying = [w for w in warnings if w != 'has reset']
            if problem is not None:
                level, message = ERROR, f'{device.name}: {problem}'
            elif worrying:
                level, message = WARN, 'warning: ' + ', '.join(worrying)
            else:
                level, message = OK, 'OK'
            with self._lock:
                state = self._configuration[device.can_id]
                configuration = ('configured' if state.configured else 'reconfiguring')
                reconfigurations = state.reconfigurations
            version = self._firmware.get(device.can_id)
            age = min((feedback.age(f, now) for f in feedback.seen), default=math.inf)
            statuses.append(DeviceStatus(name=device.name, level=level, message=message, values=(
                ('can_id', str(device.can_id)),
                ('firmware', str(version) if version else 'unknown'),
                ('bus_voltage', f'{feedback.bus_voltage:.2f} V'),
                ('current', f'{feedback.current:.2f} A'),
                ('temperature', f'{feedback.temperature:.0f} degC'),
                ('applied_output', f'{feedback.applied_output:.3f}'),
                ('faults', ', '.join(protocol.fault_names(feedback.active_faults)) or 'none'),
                ('sticky_faults',
                 ', '.join(protocol.fault_names(feedback.sticky_faults)) or 'none'),
                ('warnings', ', '.join(warnings) or 'none'),
                ('last_frame_age', f'{age:.3f} s'),
                ('configuration', configuration),
                ('reconfigurations', str(reconfigurations)))))
        statuses.append(self._bus_status())
        return statuses

    def _bus_status(self) -> DeviceStatus:
        counters: BusCounters = self._backend.counters()
        load = self.bus_load()
        # WARN while errors keep coming (since the previous status), not forever after one.
        troubles = (counters.send_errors + counters.receive_errors + counters.malformed
                    - self._troubles_reported)
        self._troubles_reported += troubles
        level = WARN if troubles else OK
        message = (f'{counters.send_errors} send errors, {counters.receive_errors} receive '
                   f'errors, {counters.malformed} malformed frames since start'
                   if troubles else 'OK')
        return DeviceStatus(name='can_bus', level=level, message=message, values=(
            ('frames_sent', str(counters.sent)),
            ('frames_received', str(counters.received)),
            ('send_errors', str(counters.send_errors)),
            ('receive_errors', str(counters.receive_errors)),
            ('malformed_frames', str(counters.malformed)),
            ('unknown_frames', str(counters.unknown)),
            ('estimated_load', f'{load.frames_per_second:.0f} frames/s, '
                               f'{load.percent:.1f} % of {load.bitrate / 1e6:g} Mbit/s')))

    def bus_load(self):
        """Return the :class:`~swerve_icr_ros.spark.bus_load.BusLoad` this set-up causes."""
        return estimate_bus_load(self._config, self.module_count)

    def firmware(self) -> Tuple:
        """Return ``(device name, FirmwareVersion)`` pairs found at start."""
        return tuple((d.name, self._firmware.get(d.can_id)) for d in self._devices)

    def disable(self) -> None:
        """Zero every setpoint, then stop the heartbeat so that every SPARK disables."""
        if self._heartbeat_thread is None:
            return
        for module in self._modules:
            self._backend.send_velocity(module.drive_id, 0.0)
        self._heartbeat_stop.set()
        self._heartbeat_thread.join(timeout=1.0)
        self._heartbeat_thread = None
        if self._supervisor_thread is not None:
            # A reconfiguration in progress ends within its current request.
            self._supervisor_thread.join(timeout=2.0)
            self._supervisor_thread = None

    def close(self) -> None:
        """Disable every SPARK and stop receiving."""
        self.disable()
        self._backend.close()

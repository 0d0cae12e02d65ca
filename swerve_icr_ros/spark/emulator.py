"""
An emulator of SPARK MAX controllers and their motors, speaking the real CAN frames.

It stands in for the robot in tests (python-can ``virtual`` bus) and on a bench (``vcan``).
Each emulated device (:mod:`~swerve_icr_ros.spark.emulator_model`)

- answers GET_FIRMWARE_VERSION, PARAMETER_WRITE and SET_STATUSES_ENABLED;
- is enabled only while SECONDARY_HEARTBEAT frames with its bit keep arriving: it disables
  itself :data:`HEARTBEAT_TIMEOUT` after the last one, and at once on a heartbeat without
  its bit (bit n enables device n, so a heartbeat without it is a disable);
- sends STATUS_0 and STATUS_1 from power-on, STATUS_2 and STATUS_3 once enabled, each at the
  period of its parameter, and UNIQUE_ID_BROADCAST every ``unique_id_period``;
- runs a brushed-motor model.

Like the real firmware, a device reports the 'has reset' warning (active and sticky) from
power-on until it receives CLEAR_FAULTS, and loads its parameters from flash at power-on.

Fault injection (for tests): old firmware (answers the version request, ignores the
25+ frames), silent (sends nothing), active faults (output off, reported in STATUS_1),
a parameter whose write is refused, a reset (:meth:`SparkMaxEmulator.reset`: the
configuration back at its flash contents, silent for a moment, then 'has reset'), a
heartbeat lock (locked to a roboRIO, ignores our heartbeat), a second device on the same
CAN id (two unique ids, two answers to every request), and replaced status payloads
(random or NaN data). All can be changed while the emulator runs.
"""

from collections import deque
import math
import threading
import time
from typing import Optional, Sequence

import can

from swerve_icr_ros.spark import protocol
from swerve_icr_ros.spark.emulator_model import (  # noqa: F401 (the emulator's names)
    CIM_DRIVE, EmulatedDevice, EmulatedSpark, EmulatedState, HEARTBEAT_TIMEOUT, MotorModel,
    PERIOD_PARAMETERS, PG71_STEER, STATUS_FRAME_NAMES)
from swerve_icr_ros.spark.protocol import FRAMES, Parameter


class SparkMaxEmulator:
    """Emulated SPARK MAX devices on one python-can bus, run by one background thread."""

    def __init__(self, bus: can.BusABC, devices: Sequence[EmulatedSpark],
                 tick: float = 0.005, unique_id_period: float = 1.0):
        """
        Emulate ``devices`` on ``bus``; the motor model steps every ``tick`` seconds.

        ``unique_id_period`` is the UNIQUE_ID_BROADCAST period (a SPARK MAX's is 1 s).
        """
        self._bus = bus
        self._devices = {d.device: EmulatedDevice(config=d) for d in devices}
        self._tick = tick
        self._unique_id_period = unique_id_period
        self._next_unique_id = -math.inf
        #: (emulator time, ENABLED_SPARKS_BITFIELD) of the latest heartbeats received
        self.heartbeats = deque(maxlen=10000)
        self._lock = threading.Lock()
        self._running = threading.Event()
        self._thread: Optional[threading.Thread] = None

    def __enter__(self) -> 'SparkMaxEmulator':
        """Start on entry."""
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        """Stop on exit."""
        self.stop()

    def start(self) -> None:
        """Start the emulator thread."""
        self._running.set()
        self._thread = threading.Thread(target=self._run, name='spark-emulator', daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the emulator thread (the bus belongs to the caller)."""
        self._running.clear()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    def device(self, device: int) -> EmulatedSpark:
        """Return the live configuration of ``device``, to flip its fault switches."""
        return self._devices[device].config

    def state(self, device: int) -> EmulatedState:
        """Return a snapshot of ``device``."""
        now = time.monotonic()
        with self._lock:
            d = self._devices[device]
            ratio = d.config.motor.gear_ratio
            return EmulatedState(
                device=device, enabled=d.enabled(now), control=d.control,
                setpoint=d.setpoint, motor_rotations=d.rotations, motor_rpm=d.rpm,
                output_angle=2 * math.pi * d.rotations / ratio,
                output_velocity=2 * math.pi * d.rpm / 60.0 / ratio,
                enabled_statuses=d.enabled_statuses, parameters=dict(d.parameters),
                received=dict(d.received), has_reset=d.has_reset, resets=d.resets,
                disabled_at=d.disabled_at(now))

    def reset(self, device: int, boot_time: float = 0.05) -> None:
        """
        Reset ``device`` as a brown-out or a power glitch does.

        Its CAN-written configuration is lost (every parameter back at its flash contents,
        only STATUS_0 and STATUS_1 enabled, no setpoint, disabled until the next heartbeat) and
        its encoder counter restarts at 0; it is silent for ``boot_time`` seconds, then
        comes back with the 'has reset' warning set.
        """
        with self._lock:
            self._devices[device].power_up(time.monotonic(), boot_time)

    # -- the loop ------------------------------------------------------------------------

    def _run(self) -> None:
        last_step = time.monotonic()
        next_step = last_step + self._tick
        while self._running.is_set():
            message = self._bus.recv(timeout=max(0.0, next_step - time.monotonic()))
            if message is not None:
                self._handle(message)
            now = time.monotonic()
            if now >= next_step:
                self._step(now - last_step, now)
                last_step = now
                next_step = max(next_step + self._tick, now)

    def _send(self, frame: str, device: int, data: Optional[bytes] = None, **values) -> None:
        spec = FRAMES[frame]
        message = can.Message(arbitration_id=spec.arbitration_id(device), is_extended_id=True,
                              data=spec.encode(**values) if data is None else data)
        try:
            self._bus.send(message, timeout=0.01)
        except can.CanError:
            pass  # a real device drops the frame too

    def _handle(self, message: can.Message) -> None:
        fields = protocol.split_frc_can_id(message.arbitration_id)
        if (fields.device_type != protocol.DEVICE_TYPE_MOTOR_CONTROLLER
                or fields.manufacturer != protocol.MANUFACTURER_REV):
            return
        spec = protocol.frame_for_api(fields.api_class, fields.api_index)
        if spec is None:
            return
        now = time.monotonic()
        if spec.name == 'SECONDARY_HEARTBEAT':
            try:
                bits = spec.decode(message.data)['ENABLED_SPARKS_BITFIELD']
            except protocol.MalformedFrame:
                return
            with self._lock:
                self.heartbeats.append((now, bits))
                for number, d in self._devices.items():
                    if not d.quiet(now):
                        d.heartbeat(bool(bits >> number & 1), now)
                        d.received[spec.name] = d.received.get(spec.name, 0) + 1
            return
        d = self._devices.get(fields.device)
        if d is None or d.quiet(now):
            return
        with self._lock:
            d.received[spec.name] = d.received.get(spec.name, 0) + 1
        answers = len(d.config.unique_ids)  # a twin on the same id answers too
        if spec.name == 'GET_FIRMWARE_VERSION':
            if message.is_remote_frame:
                major, minor, build = d.config.firmware
                for _ in range(answers):
                    self._send(spec.name, d.config.device, MAJOR=major, MINOR=minor,
                               BUILD=build, HW_REV=1)
            return
        if not d.modern:
            return  # pre-25 firmware knows none of the frames below
        try:
            values = spec.decode(message.data)
        except protocol.MalformedFrame:
            return
        if spec.name in ('VELOCITY_SETPOINT', 'POSITION_SETPOINT'):
            with self._lock:
                d.control = 'velocity' if spec.name == 'VELOCITY_SETPOINT' else 'position'
                d.setpoint = values['SETPOINT']
        elif spec.name == 'CLEAR_FAULTS':
            with self._lock:
                d.has_reset = False
        elif spec.name == 'PARAMETER_WRITE':
            self._write_parameter(d, values['PARAMETER_ID'], values['VALUE'])
        elif spec.name == 'SET_STATUSES_ENABLED':
            with self._lock:
                mask = values['MASK']
                d.enabled_statuses = ((d.enabled_statuses & ~mask)
                                      | (values['ENABLED_BITFIELD'] & mask))
                result = 0 if mask < 0x100 else 1  # only STATUS_0..7 exist
                self._send('SET_STATUSES_ENABLED_RESPONSE', d.config.device,
                           RESULT_CODE=result, SPECIFIED_MASK=mask,
                           ENABLED_BITFIELD=d.enabled_statuses)

    def _write_parameter(self, d: EmulatedDevice, parameter_id: int, bits: int) -> None:
        device = d.config.device
        try:
            parameter = Parameter(parameter_id)
        except ValueError:
            self._send('PARAMETER_WRITE_RESPONSE', device, PARAMETER_ID=parameter_id,
                       RESULT_CODE=protocol.ParameterResult.INVALID_ID)
            return
        kind = protocol.PARAMETERS[parameter].kind
        with self._lock:
            if parameter_id == d.config.failing_parameter:
                result = protocol.ParameterResult.INVALID
            else:
                d.parameters[parameter_id] = protocol.parameter_from_bits(parameter, bits)
                result = protocol.ParameterResult.SUCCESS
            held = protocol.parameter_to_bits(parameter, d.parameters[parameter_id])
        for _ in d.config.unique_ids:
            self._send('PARAMETER_WRITE_RESPONSE', device, PARAMETER_ID=parameter_id,
                       PARAMETER_TYPE=int(kind), VALUE=held, RESULT_CODE=result)

    # -- the periodic frames -------------------------------------------------------------

    def _step(self, dt: float, now: float) -> None:
        outgoing = []
        with self._lock:
            broadcast = now >= self._next_unique_id
            if broadcast:
                self._next_unique_id = now + self._unique_id_period
            for d in self._devices.values():
                d.advance(dt, now)
                if not d.quiet(now) and d.modern:
                    outgoing.extend(self._due_statuses(d, now))
                    if broadcast:
                        outgoing.extend(('UNIQUE_ID_BROADCAST', d.config.device, None,
                                         {'UNIQUE_ID': u}) for u in d.config.unique_ids)
        for frame, device, data, values in outgoing:
            self._send(frame, device, data, **values)

    def _due_statuses(self, d: EmulatedDevice, now: float):
        for number, name in enumerate(STATUS_FRAME_NAMES):
            if not d.enabled_statuses >> number & 1:
                continue
            period = d.parameters[PERIOD_PARAMETERS[number]] / 1000.0
            due = d.next_due.get(name, now)
            if now < due:
                continue
            # Keep the nominal rate although the model only runs every tick.
            d.next_due[name] = max(due + period, now - period)
            override = d.config.payload_override.get(name)
            if override is not None:
                yield name, d.config.device, bytes(override()), {}
            else:
                yield name, d.config.device, None, d.status_values(name, now)

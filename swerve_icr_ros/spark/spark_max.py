"""
REV SPARK MAX (firmware 25+) on a python-can bus: the :class:`MotorControllerBackend`.

Threads: python-can's :class:`can.Notifier` calls :meth:`SparkMaxBackend.on_message` from its
own thread; every shared structure is guarded by one lock, and feedback is handed out as
immutable snapshots. Sends go one at a time (the heartbeat thread and the control loop both
send; python-can buses are not promised to be thread-safe). The locks are re-entrant, so a
signal handler that calls ``SparkDriveIO.close()`` while the main thread is inside a send
cannot deadlock on them.
"""

from dataclasses import replace
import logging
import math
import queue
import threading
import time
from typing import Dict, Iterable, Optional, Sequence

import can

from swerve_icr_ros.spark import protocol
from swerve_icr_ros.spark.backend import (BusCounters, DeviceFeedback, FirmwareVersion,
                                          MotorControllerBackend, ParameterWrite, SparkError,
                                          StatusCheck)
from swerve_icr_ros.spark.protocol import FRAMES

LOG = logging.getLogger(__name__)
RECEIVE_ERROR_BACKOFF = 0.05  # s between receive attempts while the bus fails
_STATUS_VALUES = {  # frame -> (signal, DeviceFeedback field)
    'STATUS_0': (('APPLIED_OUTPUT', 'applied_output'), ('VOLTAGE', 'bus_voltage'),
                 ('CURRENT', 'current'), ('MOTOR_TEMPERATURE', 'temperature'),
                 ('PRIMARY_HEARTBEAT_LOCK', 'heartbeat_locked')),
    'STATUS_1': (('ACTIVE_FAULTS', 'active_faults'), ('ACTIVE_WARNINGS', 'active_warnings'),
                 ('STICKY_FAULTS', 'sticky_faults'), ('STICKY_WARNINGS', 'sticky_warnings')),
    'STATUS_2': (('PRIMARY_ENCODER_VELOCITY', 'primary_velocity'),
                 ('PRIMARY_ENCODER_POSITION', 'primary_position')),
    'STATUS_3': (('ANALOG_VOLTAGE', 'analog_voltage'), ('ANALOG_VELOCITY', 'analog_velocity'),
                 ('ANALOG_POSITION', 'analog_position')),
}


class _Throttle:
    """Let one log line through per ``period`` seconds, counting the ones held back."""

    def __init__(self, period: float):
        self._period = period
        self._last = -math.inf
        self.suppressed = 0

    def ready(self) -> bool:
        now = time.monotonic()
        if now - self._last >= self._period:
            self._last = now
            return True
        self.suppressed += 1
        return False


class _Receiver(can.Listener):
    """The notifier's view of a backend: frames and receive errors, nothing else."""

    def __init__(self, backend: 'SparkMaxBackend'):
        self._backend = backend

    def on_message_received(self, msg: can.Message) -> None:
        self._backend.on_message(msg)

    def on_error(self, exc: Exception) -> None:
        # Handled here, so the notifier keeps its thread running.
        self._backend.on_receive_error(exc)


class SparkMaxBackend(MotorControllerBackend):
    """
    REV SPARK MAX (firmware 25+) on a python-can bus.

    ``devices`` are the CAN ids this backend owns; frames from other devices count as
    unknown. Requests (firmware, parameter writes, status enables) wait ``response_timeout``
    for their answer and are sent up to ``attempts`` times, since a frame can be lost to a
    full transmit queue. Periodic frames (heartbeat, setpoints) are not retried here: the next
    period is their retry.
    """

    def __init__(self, bus: can.BusABC, devices: Iterable[int],
                 response_timeout: float = 0.1, attempts: int = 3,
                 send_timeout: float = 0.005):
        """Listen on ``bus`` for ``devices``."""
        self._bus = bus
        self._devices = frozenset(devices)
        for device in self._devices:
            protocol.frc_can_id(0, 0, device)  # validates the id range
        self._response_timeout = response_timeout
        self._attempts = attempts
        self._send_timeout = send_timeout
        self._lock = threading.RLock()
        self._send_lock = threading.RLock()
        self._feedback = {d: DeviceFeedback(device=d) for d in self._devices}
        self._waiting: Dict[tuple, queue.Queue] = {}
        self._counters = BusCounters()
        self._send_log = _Throttle(1.0)
        self._receive_log = _Throttle(1.0)
        self._check: Optional[StatusCheck] = None
        self._notifier = can.Notifier(bus, [_Receiver(self)], timeout=0.05)

    # -- sending -------------------------------------------------------------------------

    def send(self, frame: str, device: int, **values) -> bool:
        """Encode and send one frame; count, log (throttled) and swallow send errors."""
        spec = FRAMES[frame]
        message = can.Message(arbitration_id=spec.arbitration_id(device),
                              is_extended_id=True, data=spec.encode(**values))
        return self._send(message)

    def _send(self, message: can.Message) -> bool:
        try:
            with self._send_lock:
                self._bus.send(message, timeout=self._send_timeout)
        except Exception as error:
            if not isinstance(error, (can.CanError, OSError)):
                # Not a bus's own failure: count it, and let the caller decide.
                with self._lock:
                    self._counters.unexpected_errors += 1
                    self._counters.last_unexpected = f'{type(error).__name__}: {error}'
                raise
            # Buffer full, bus off, interface down: never fatal; the caller retries.
            with self._lock:
                self._counters.send_errors += 1
                count = self._counters.send_errors
            if self._send_log.ready():
                LOG.warning('CAN send failed (%d so far, %d messages suppressed): %s',
                            count, self._send_log.suppressed, error)
                self._send_log.suppressed = 0
            return False
        with self._lock:
            self._counters.sent += 1
        return True

    def send_heartbeat(self, devices: Iterable[int]) -> bool:
        """Send SECONDARY_HEARTBEAT enabling exactly ``devices`` (none: all-zero)."""
        bits = protocol.heartbeat_bitfield(devices)
        return self.send('SECONDARY_HEARTBEAT', 0, ENABLED_SPARKS_BITFIELD=bits)

    def send_velocity(self, device: int, velocity: float) -> bool:
        """Send VELOCITY_SETPOINT (velocity conversion units, PID slot 0, no feed-forward)."""
        return self.send('VELOCITY_SETPOINT', device, SETPOINT=velocity)

    def send_position(self, device: int, position: float) -> bool:
        """Send POSITION_SETPOINT (closed-loop sensor units, PID slot 0, no feed-forward)."""
        return self.send('POSITION_SETPOINT', device, SETPOINT=position)

    def clear_faults(self, device: int) -> bool:
        """Send CLEAR_FAULTS (the device does not answer it)."""
        return self.send('CLEAR_FAULTS', device)

    # -- requests ------------------------------------------------------------------------

    def _request(self, key: tuple, send, accept) -> Optional[dict]:
        """Send with ``send()`` until a decoded answer under ``key`` passes ``accept``."""
        answers: queue.Queue = queue.Queue()
        with self._lock:
            self._waiting[key] = answers
        try:
            for _ in range(self._attempts):
                send()
                deadline = time.monotonic() + self._response_timeout
                while (remaining := deadline - time.monotonic()) > 0:
                    try:
                        answer = answers.get(timeout=remaining)
                    except queue.Empty:
                        break
                    if accept(answer):
                        return answer
            return None
        finally:
            with self._lock:
                self._waiting.pop(key, None)

    def firmware_version(self, device: int) -> Optional[FirmwareVersion]:
        """Send the GET_FIRMWARE_VERSION remote request and decode the answer."""
        spec = FRAMES['GET_FIRMWARE_VERSION']
        request = can.Message(arbitration_id=spec.arbitration_id(device),
                              is_extended_id=True, is_remote_frame=True, dlc=spec.length)
        answer = self._request(('GET_FIRMWARE_VERSION', device),
                               lambda: self._send(request), lambda _: True)
        if answer is None:
            return None
        return FirmwareVersion(answer['MAJOR'], answer['MINOR'], answer['BUILD'])

    def write_parameter(self, device: int, write: ParameterWrite) -> dict:
        """
        Write one parameter and return the decoded PARAMETER_WRITE_RESPONSE.

        Raise :class:`SparkError` if there is no response, the result code is not success,
        or the value now in force differs from the one written.
        """
        name = f'SPARK {device} parameter {write.parameter.name} ({int(write.parameter)})'
        bits = protocol.parameter_to_bits(write.parameter, write.value)
        answer = self._request(
            ('PARAMETER_WRITE_RESPONSE', device),
            lambda: self.send('PARAMETER_WRITE', device, PARAMETER_ID=int(write.parameter),
                              VALUE=bits),
            lambda a: a['PARAMETER_ID'] == int(write.parameter))
        if answer is None:
            raise SparkError(f'{name}: no PARAMETER_WRITE_RESPONSE')
        result = answer['RESULT_CODE']
        if result != protocol.ParameterResult.SUCCESS:
            try:
                reason = protocol.ParameterResult(result).name
            except ValueError:
                reason = f'code {result}'
            raise SparkError(f'{name}: write of {write.value!r} refused ({reason})')
        if answer['VALUE'] != bits:
            held = protocol.parameter_from_bits(write.parameter, answer['VALUE'])
            raise SparkError(f'{name}: wrote {write.value!r}, device holds {held!r}')
        return answer

    def configure(self, device: int, writes: Sequence[ParameterWrite]) -> None:
        """Write and verify every parameter in order."""
        for write in writes:
            self.write_parameter(device, write)

    def enable_status_frames(self, device: int, frames: Iterable[int]) -> None:
        """Enable the given STATUS_n frames (others keep their state) and check the answer."""
        mask = 0
        for number in frames:
            mask |= 1 << number
        answer = self._request(
            ('SET_STATUSES_ENABLED_RESPONSE', device),
            lambda: self.send('SET_STATUSES_ENABLED', device, MASK=mask,
                              ENABLED_BITFIELD=mask),
            lambda a: a['SPECIFIED_MASK'] == mask)
        if answer is None:
            raise SparkError(f'SPARK {device}: no SET_STATUSES_ENABLED_RESPONSE')
        if answer['RESULT_CODE'] != 0 or answer['ENABLED_BITFIELD'] & mask != mask:
            raise SparkError(f'SPARK {device}: status frames {mask:#06x} not enabled '
                             f'(result {answer["RESULT_CODE"]}, '
                             f'enabled {answer["ENABLED_BITFIELD"]:#06x})')

    # -- receiving -----------------------------------------------------------------------

    def set_status_check(self, check: Optional[StatusCheck]) -> None:
        """Judge every status frame with ``check`` before it is stored."""
        self._check = check

    def on_message(self, message: can.Message) -> None:
        """Decode one received frame (called by the notifier thread)."""
        now = time.monotonic()
        with self._lock:
            self._counters.received += 1
        if message.is_error_frame or message.is_remote_frame:
            return
        fields = protocol.split_frc_can_id(message.arbitration_id)
        api = (fields.api_class, fields.api_index)
        spec = protocol.frame_for_api(*api)
        ours = (message.is_extended_id
                and fields.device_type == protocol.DEVICE_TYPE_MOTOR_CONTROLLER
                and fields.manufacturer == protocol.MANUFACTURER_REV
                and fields.device in self._devices)
        if ours and api in protocol.IGNORED_API:
            return
        if not ours or spec is None:
            with self._lock:
                self._counters.unknown += 1
            return
        try:
            values = spec.decode(message.data)
        except protocol.MalformedFrame:
            with self._lock:
                self._counters.malformed += 1
            return
        with self._lock:
            waiting = self._waiting.get((spec.name, fields.device))
            if waiting is not None:
                waiting.put(values)
            old = self._feedback[fields.device]
            if spec.name == 'UNIQUE_ID_BROADCAST':
                self._feedback[fields.device] = replace(
                    old, unique_ids=old.unique_ids | {values['UNIQUE_ID']})
            elif spec.api_class == 46:
                check = self._check
                reason = check(fields.device, spec.name, values, old, now) if check else None
                if reason is not None:
                    self._counters.implausible += 1
                self._store_status(old, spec.name, values, now, reason)

    def on_receive_error(self, error: Exception) -> None:
        """
        Count and log (throttled) a failed receive, and back off before the next one.

        An interface that goes down makes every receive fail at once; the pause keeps that
        from spinning a core, and receiving resumes by itself when the interface is back.
        """
        with self._lock:
            self._counters.receive_errors += 1
            count = self._counters.receive_errors
        if self._receive_log.ready():
            LOG.warning('CAN receive failed (%d so far, %d messages suppressed): %s',
                        count, self._receive_log.suppressed, error)
            self._receive_log.suppressed = 0
        time.sleep(RECEIVE_ERROR_BACKOFF)

    def _store_status(self, old: DeviceFeedback, name: str, values: dict, now: float,
                      implausible: Optional[str]) -> None:
        """Store a status frame's values (NaN instead of a rejected frame's), lock held."""
        seen = dict(old.seen)
        seen[name] = now
        changes = {}
        for signal, attribute in _STATUS_VALUES[name]:
            value = values[signal]
            if attribute in ('temperature',):
                value = float(value)
            if implausible is not None and isinstance(value, float):
                value = math.nan
            changes[attribute] = value
        if implausible is not None:
            changes.update(implausible=f'{name}: {implausible}', implausible_at=now)
        self._feedback[old.device] = replace(old, seen=seen, **changes)

    def feedback(self, device: int) -> DeviceFeedback:
        """Return the latest feedback snapshot of ``device``."""
        with self._lock:
            return self._feedback[device]

    def counters(self) -> BusCounters:
        """Return a copy of the frame counters."""
        with self._lock:
            return replace(self._counters)

    def close(self) -> None:
        """Stop the receive thread (the bus belongs to whoever opened it)."""
        self._notifier.stop()

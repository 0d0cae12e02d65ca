"""
Supervision of the SPARKs: the heartbeat thread, reset detection and reconfiguration.

Heartbeat: a thread sends SECONDARY_HEARTBEAT every ``heartbeat_period``, enabling the
configured devices, but only while the IO is enabled and ``write()`` keeps being called
(``write_timeout``). When either stops (disable, a stalled control loop, close) it sends
one explicit all-zero heartbeat, which disables every SPARK at once, then none. An
exception of any kind from the bus ends the thread cleanly after a last all-zero attempt;
the failure is kept in :attr:`Supervisor.heartbeat_error` (ERROR in ``read()``) and the
next ``set_enabled(True)`` starts a new thread.

Resets: the configuration is written to the SPARK's RAM (nothing is burnt to flash), so a
device that browns out or loses power comes back with its flash contents: whatever was
last burnt there (the factory defaults on a device nobody burnt), not our configuration.
A second thread treats a device as reset, and so unconfigured, when its status frames stop
for ``status_timeout`` (a reset device also never sends STATUS_2/3 again by itself, they
are off by default) or when its STATUS_1 raises the firmware's 'has reset' warning after
having shown it clear. An unconfigured device is left out of the heartbeat and gets no
setpoints (it stays disabled); once it talks again the thread re-runs its whole start-up
sequence, retrying every ``reconfigure_retry`` seconds, and marks it configured. The
control loop never waits for it. A drive's encoder counter restarts at 0 on a reset; its
position is rebased so that the wheel angle stays continuous.
"""

from dataclasses import dataclass
import math
import threading
import time
from typing import Callable, Dict, Optional

from swerve_icr_ros.spark import protocol
from swerve_icr_ros.spark.backend import DeviceFeedback, MotorControllerBackend, SparkError
from swerve_icr_ros.spark.config import SparkDriveConfig

#: Status frames a configured device must keep sending.
REQUIRED_FRAMES = {'drive': ('STATUS_0', 'STATUS_2'),
                   'steer': ('STATUS_0', 'STATUS_2', 'STATUS_3')}


@dataclass(frozen=True)
class Device:
    """One SPARK of the drive: its name, CAN id and role ('drive' or 'steer')."""

    name: str
    can_id: int
    role: str

    @property
    def label(self) -> str:
        """Return the name with the CAN id, as every message names a device."""
        return f'{self.name} (CAN id {self.can_id})'


@dataclass
class DeviceState:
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


class Supervisor:
    """
    The heartbeat and reset-supervision threads of a set of devices.

    ``reconfigure(device)`` runs a device's start-up sequence (raising
    :class:`SparkError`); ``states`` and ``lock`` are shared with the IO. The locks are
    re-entrant: close() from a signal handler may interrupt a holder in the same thread.
    """

    def __init__(self, backend: MotorControllerBackend, config: SparkDriveConfig, devices,
                 reconfigure: Callable[[Device], None], log):
        """Prepare the threads; nothing runs before :meth:`start`."""
        self._backend = backend
        self._config = config
        self._devices = tuple(devices)
        self._reconfigure = reconfigure
        self._log = log
        self.lock = threading.RLock()
        self.states: Dict[int, DeviceState] = {d.can_id: DeviceState() for d in devices}
        self.heartbeat_error: Optional[str] = None
        self._enabled = True
        self._last_write = -math.inf
        self._beat_lock = threading.RLock()  # decide-and-send of one heartbeat
        self._beating = False  # the latest heartbeat enabled devices
        self._stop = threading.Event()
        self._heartbeat: Optional[threading.Thread] = None
        self._supervisor: Optional[threading.Thread] = None

    @property
    def stopping(self) -> bool:
        """Return True once :meth:`stop` was called."""
        return self._stop.is_set()

    @property
    def enabled(self) -> bool:
        """Return False after a disable, True after an enable (the latest call wins)."""
        return self._enabled

    def start(self) -> None:
        """Start both threads."""
        self._last_write = time.monotonic()
        self._start_heartbeat()
        self._supervisor = threading.Thread(target=self._supervise_loop,
                                            name='spark-supervisor', daemon=True)
        self._supervisor.start()

    def _start_heartbeat(self) -> None:
        self.heartbeat_error = None
        self._heartbeat = threading.Thread(target=self._heartbeat_loop,
                                           name='spark-heartbeat', daemon=True)
        self._heartbeat.start()

    def note_write(self) -> None:
        """Record that the control loop wrote setpoints now."""
        with self.lock:
            self._last_write = time.monotonic()

    def set_enabled(self, enabled: bool) -> None:
        """Enable (heartbeats again) or disable (one all-zero heartbeat now, then none)."""
        with self._beat_lock:
            self._enabled = enabled
            if not enabled:
                self._beating = False
                self._backend.send_heartbeat(())  # may raise: the IO reports it
        dead = self._heartbeat is not None and not self._heartbeat.is_alive()
        if enabled and dead and not self.stopping:
            self._start_heartbeat()

    def stop(self) -> None:
        """Send an all-zero heartbeat, stop both threads and wait for them."""
        with self._beat_lock:
            self._stop.set()
            self._beating = False
        try:
            self._backend.send_heartbeat(())
        except Exception as error:  # a broken bus cannot stop the shutdown
            self._log.error(f'all-zero heartbeat at shutdown failed: {error!r}')
        for thread in (self._heartbeat, self._supervisor):
            # A reconfiguration in progress ends within its current request.
            if thread is not None and thread is not threading.current_thread():
                thread.join(timeout=2.0)

    # -- heartbeat -------------------------------------------------------------------------

    def _heartbeat_loop(self) -> None:
        period = self._config.heartbeat_period
        next_beat = time.monotonic()
        try:
            while not self._stop.wait(max(0.0, next_beat - time.monotonic())):
                next_beat = max(next_beat + period, time.monotonic())
                self._beat()
        except Exception as error:  # any kind: a bus that breaks must not kill us silently
            self.heartbeat_error = f'heartbeat stopped: {type(error).__name__}: {error}'
            self._log.error(f'{self.heartbeat_error}; every SPARK disables within 0.1 s')
            try:
                self._backend.send_heartbeat(())
            except Exception:
                pass  # the devices time out by themselves

    def _beat(self) -> None:
        """Send one heartbeat: the configured devices, or one all-zero after a stop."""
        with self._beat_lock:
            if self._stop.is_set():
                return
            with self.lock:
                alive = time.monotonic() - self._last_write <= self._config.write_timeout
                ids = [d.can_id for d in self._devices if self.states[d.can_id].configured]
            if alive and self._enabled:
                self._backend.send_heartbeat(ids)
                self._beating = True
            elif self._beating:
                self._backend.send_heartbeat(())  # write stall: disable every SPARK now
                self._beating = False

    # -- reset detection and reconfiguration ---------------------------------------------

    def _supervise_loop(self) -> None:
        period = min(0.02, self._config.status_timeout / 4)
        while not self._stop.wait(period):
            for device in self._devices:
                if self._stop.is_set():
                    return
                try:
                    self._supervise(device)
                except Exception as error:  # keep supervising the others
                    self._log.error(f'{device.label}: supervision failed: {error!r}')

    def _supervise(self, device: Device) -> None:
        """Notice a reset of ``device``, or reconfigure it once it talks again."""
        now = time.monotonic()
        feedback = self._backend.feedback(device.can_id)
        with self.lock:
            state = self.states[device.can_id]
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
            self._reconfigure(device)
        except SparkError as error:
            with self.lock:
                state.error = f'attempt {attempt} failed: {error}'
                state.next_attempt = time.monotonic() + self._config.reconfigure_retry
            self._log.error(f'{device.label}: reconfiguration attempt {attempt} failed: '
                            f'{error}; every drive stays stopped, next attempt in '
                            f'{self._config.reconfigure_retry:g} s')
            return
        with self.lock:
            state.reconfigurations += 1
            count = state.reconfigurations
        self._log.info(f'{device.label} reconfigured after {state.reason} (attempt {attempt}, '
                       f'reconfiguration {count} since start)')

    def _reset_evidence(self, device: Device, state: DeviceState,
                        feedback: DeviceFeedback, now: float) -> Optional[str]:
        """Why a configured ``device`` must be taken as reset, or None (lock held)."""
        for frame in REQUIRED_FRAMES[device.role]:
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
        """Return True if the device sends the statuses that are on from power-on."""
        return any(feedback.age(frame, now) <= self._config.status_timeout
                   for frame in ('STATUS_0', 'STATUS_1'))

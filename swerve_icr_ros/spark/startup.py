"""
Bringing the SPARKs up: firmware, verified parameter writes, status frames, start-up checks.

:class:`StartupSequence` runs the start-up of every device (:meth:`StartupSequence.run`)
and of one device again after a reset (:meth:`StartupSequence.bring_up`). At start it also
refuses a device locked to a roboRIO's heartbeat (STATUS_0 PRIMARY_HEARTBEAT_LOCK: it would
ignore ours until power-cycled) and two devices answering one CAN id (two values of
UNIQUE_ID_BROADCAST under it, listened for ``unique_id_wait`` seconds, since a SPARK sends it
every 1 to 2 s). :meth:`StartupSequence.abort` (from close(), a signal handler or another
thread) makes a running start-up raise 'start-up interrupted' at its next step.
"""

import threading
import time
from typing import Callable, Dict

from swerve_icr_ros.spark.backend import FirmwareVersion, MotorControllerBackend, SparkError
from swerve_icr_ros.spark.config import SparkDriveConfig
from swerve_icr_ros.spark.health import device_problem
from swerve_icr_ros.spark.parameter_writes import (drive_configuration, DRIVE_STATUSES,
                                                   MINIMUM_FIRMWARE, steer_configuration,
                                                   STEER_STATUSES)
from swerve_icr_ros.spark.supervision import Device, DeviceState


class SparkStartupError(RuntimeError):
    """Start-up failed: a device is missing, too old, refused a parameter, or it was cut."""


INTERRUPTED = 'start-up interrupted (close() was called): every SPARK disabled'


class StartupSequence:
    """The start-up steps of a drive's devices, abortable between any two requests."""

    def __init__(self, backend: MotorControllerBackend, config: SparkDriveConfig, devices,
                 log):
        """Prepare for ``devices``; nothing is sent before :meth:`run`."""
        self._backend = backend
        self._config = config
        self._devices = tuple(devices)
        self._log = log
        self._aborted = threading.Event()
        self.firmware: Dict[int, FirmwareVersion] = {}

    @property
    def aborted(self) -> bool:
        """Return True once :meth:`abort` was called."""
        return self._aborted.is_set()

    def abort(self) -> None:
        """Make the running (or next) start-up raise 'start-up interrupted'."""
        self._aborted.set()

    def _check_abort(self) -> None:
        if self._aborted.is_set():
            raise SparkStartupError(INTERRUPTED)

    def run(self, lock, states: Dict[int, DeviceState]) -> None:
        """Bring every device up; raise :class:`SparkStartupError` naming what failed."""
        started = time.monotonic()
        try:
            for device in self._devices:
                self._check_abort()
                try:
                    self.check_firmware(device)
                except SparkError as error:
                    self._check_abort()
                    raise SparkStartupError(f'{device.label} {error}') from error
            for device in self._devices:
                try:
                    self.bring_up(device, lock, states[device.can_id],
                                  self._aborted.is_set)
                except SparkError as error:
                    self._check_abort()
                    raise SparkStartupError(f'{device.label}: {error}') from error
            self._wait_for_feedback(lock, states, started)
        except SparkStartupError:
            raise
        except Exception:  # the bus closed under us, or worse
            self._check_abort()
            raise
        self._check_abort()

    def check_firmware(self, device: Device) -> None:
        """Ask ``device`` for its firmware; raise :class:`SparkError` if absent or too old."""
        version = self._backend.firmware_version(device.can_id)
        if version is None:
            raise SparkError('does not answer GET_FIRMWARE_VERSION')
        if version.major < MINIMUM_FIRMWARE:
            raise SparkError(
                f'runs firmware {version}; {MINIMUM_FIRMWARE}.0.0 or later is required '
                '(update it with the REV Hardware Client)')
        self.firmware[device.can_id] = version

    def bring_up(self, device: Device, lock, state: DeviceState,
                 stopping: Callable[[], bool]) -> None:
        """
        Configure ``device``: firmware (after a reset), parameters, statuses, clear faults.

        Every write is verified; ``stopping()`` true abandons it between two requests.
        """
        if device.can_id not in self.firmware or state.reason:
            self.check_firmware(device)
        if device.role == 'drive':
            writes, statuses = drive_configuration(self._config), DRIVE_STATUSES
        else:
            writes, statuses = steer_configuration(self._config), STEER_STATUSES
        for write in writes:
            if stopping():
                raise SparkError('closing: configuration abandoned')
            self._backend.configure(device.can_id, [write])
        self._backend.enable_status_frames(device.can_id, statuses)
        # 'has reset' was raised at power-on; clearing it lets the next reset show.
        self._backend.clear_faults(device.can_id)
        with lock:
            state.configured = True
            state.configured_at = time.monotonic()
            state.reset_clear_seen = False
            state.error = None

    def _wait_for_feedback(self, lock, states, started: float) -> None:
        """Return once every device streams its frames, unlocked and alone on its id."""
        config = self._config
        deadline = time.monotonic() + max(1.0, 5 * config.status_timeout)
        while True:
            self._check_abort()
            now = time.monotonic()
            with lock:
                problems = [(d, device_problem(d, self._backend.feedback(d.can_id),
                                               states[d.can_id], config, now))
                            for d in self._devices]
            problems = [(d, p) for d, p in problems if p is not None]
            if not problems and now - started >= config.unique_id_wait:
                return
            hopeless = [(d, p) for d, p in problems
                        if 'PRIMARY_HEARTBEAT_LOCK' in p or 'devices answer' in p]
            if hopeless or (problems and now > max(deadline, started + config.unique_id_wait)):
                device, problem = (hopeless or problems)[0]
                raise SparkStartupError(f'{device.label}: {problem}')
            time.sleep(0.01)

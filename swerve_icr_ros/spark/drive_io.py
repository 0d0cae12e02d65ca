"""
The real drive hardware: one drive and one steer SPARK MAX per module, behind DriveIO.

:class:`SparkDriveIO` is the :class:`~swerve_icr_ros.drive.interface.DriveIO` of the robot.
It receives its :class:`~swerve_icr_ros.spark.backend.MotorControllerBackend` (the seam to
the bus; :meth:`SparkDriveIO.open_bus` builds a SPARK MAX backend on a python-can bus) and does
the unit conversion, setpoints and feedback here; configuration is in
:mod:`~swerve_icr_ros.spark.config`, the heartbeat and reset handling in
:mod:`~swerve_icr_ros.spark.supervision`, health in :mod:`~swerve_icr_ros.spark.health`.

The module convention (signs, absolute-sensor zero, the setpoint clamp) is in
:mod:`~swerve_icr_ros.spark.units`.

Safety: while any device is silent, faulted, implausible, reconfiguring or locked, or the
bus misbehaves, ``read()`` says ``ready`` false and ``write()`` commands every drive to zero
and holds every steer. A drive setpoint is clamped to the wheel's speed limit before it is
packed (non-finite: zero); both are counted. ``set_enabled(False)`` and ``close()`` disable
every SPARK at once with an all-zero heartbeat. ``close()`` from another thread or a signal
handler during ``start()`` makes ``start()`` raise 'start-up interrupted'.
"""

import logging
import math
import threading
import time
from typing import List, Optional, Sequence

import can

from swerve_icr_ros.drive.interface import (DriveInputs, DriveIO, ERROR, ModuleMeasurement,
                                            ModuleTarget)
from swerve_icr_ros.spark import units
from swerve_icr_ros.spark.backend import MotorControllerBackend
from swerve_icr_ros.spark.bus_load import estimate_bus_load
from swerve_icr_ros.spark.config import CanBusConfig, SparkDriveConfig, SparkModule
from swerve_icr_ros.spark.health import DriveHealth, PlausibilityCheck
from swerve_icr_ros.spark.spark_max import SparkMaxBackend
from swerve_icr_ros.spark.startup import SparkStartupError, StartupSequence
from swerve_icr_ros.spark.supervision import Device, Supervisor

__all__ = ['SparkDriveIO', 'SparkStartupError']
LOG = logging.getLogger(__name__)


class SparkDriveIO(DriveIO):
    """
    The SPARK MAX of every module behind :class:`DriveIO`.

    Call :meth:`start` once (it raises :class:`SparkStartupError`), then :meth:`write` and
    :meth:`read` every control cycle, and :meth:`close` at the end.
    """

    def __init__(self, backend: MotorControllerBackend, modules: Sequence[SparkModule],
                 config: SparkDriveConfig = SparkDriveConfig(), *, write_rate: float,
                 bus: CanBusConfig = CanBusConfig(), max_wheel_speed: Optional[float] = None,
                 logger=None, owned_bus: Optional[can.BusABC] = None):
        """
        Prepare the IO for ``modules`` on ``backend``; nothing is sent before start().

        ``write_rate`` (Hz of write()) and ``bus`` feed the bus-load estimate and the
        hardware ids; drive setpoints are clamped to ``max_wheel_speed`` (rad/s; default
        and upper bound: the wheel's free speed). ``logger`` (anything with ``info``,
        ``warning`` and ``error`` taking one string, such as a ROS node's logger) gets the
        events. ``owned_bus`` is shut down by :meth:`close`.
        """
        self._modules = tuple(modules)
        self._config = config
        self._bus = bus
        self._write_rate = write_rate
        self._owned_bus = owned_bus
        self._log = logger if logger is not None else LOG
        self._devices = tuple(device for m in self._modules for device in (
            Device(f'{m.name}_drive', m.drive_id, 'drive'),
            Device(f'{m.name}_steer', m.steer_id, 'steer')))
        ids = [d.can_id for d in self._devices]
        if len(set(ids)) != len(ids):
            raise ValueError(f'CAN ids must be distinct, got {ids}')
        limit = config.drive_free_speed
        self._speed_limit = limit if max_wheel_speed is None else min(max_wheel_speed, limit)
        self._backend = backend
        self._startup = StartupSequence(backend, config, self._devices, self._log)
        self._supervisor = Supervisor(backend, config, self._devices, self._configure_again,
                                      self._log)
        self._states = self._supervisor.states
        backend.set_status_check(PlausibilityCheck(config, self._devices, self._since))
        self._health = DriveHealth(backend, config, self._devices, self._states,
                                   self._supervisor.lock, bus.name, self._startup.firmware)
        self._steer_setpoints: List[Optional[float]] = [None] * len(self._modules)
        self._clamped = self._non_finite = 0
        self._write_error: Optional[str] = None
        self._closed = False
        self._start_thread: Optional[int] = None  # ident of the thread inside start()
        self._start_done = threading.Event()

    @classmethod
    def open_bus(cls, bus: CanBusConfig, modules: Sequence[SparkModule],
                 config: SparkDriveConfig = SparkDriveConfig(), **kwargs) -> 'SparkDriveIO':
        """Open ``bus`` with python-can and return an IO that owns it (closed by close())."""
        try:
            can_bus = can.Bus(interface=bus.can_interface, channel=bus.can_channel,
                              bitrate=bus.can_bitrate)
        except (can.CanError, OSError, ValueError, ImportError) as error:
            raise RuntimeError(f'cannot open CAN bus {bus.name}: {error} (is the interface '
                               'up? see the README, "Real set-up")') from error
        try:
            return cls.on_bus(can_bus, modules, config, bus=bus, owned_bus=can_bus, **kwargs)
        except BaseException:
            can_bus.shutdown()
            raise

    @classmethod
    def on_bus(cls, can_bus: can.BusABC, modules: Sequence[SparkModule],
               config: SparkDriveConfig = SparkDriveConfig(), **kwargs) -> 'SparkDriveIO':
        """Return an IO with a SPARK MAX backend on the python-can bus ``can_bus``."""
        ids = [i for m in modules for i in (m.drive_id, m.steer_id)]
        backend = SparkMaxBackend(can_bus, ids, response_timeout=config.response_timeout)
        try:
            return cls(backend, modules, config, **kwargs)
        except BaseException:
            backend.close()
            raise

    @property
    def module_count(self) -> int:
        """Return the number of modules."""
        return len(self._modules)

    @property
    def backend(self) -> MotorControllerBackend:
        """Return the backend, for its counters and for tests."""
        return self._backend

    def _since(self, can_id: int) -> Optional[float]:
        state = self._states[can_id]
        return state.configured_at if state.configured else None

    def _configure_again(self, device: Device) -> None:
        self._startup.bring_up(device, self._supervisor.lock, self._states[device.can_id],
                               lambda: self._supervisor.stopping)

    # -- start and stop ------------------------------------------------------------------

    def start(self) -> None:
        """
        Check firmware, write and verify the configuration, enable statuses, heartbeat.

        Raise :class:`SparkStartupError` naming the device (and the parameter) that failed,
        or saying 'start-up interrupted' when close() came first.
        """
        self._start_thread = threading.get_ident()
        try:
            self._startup.run(self._supervisor.lock, self._states)
            self._supervisor.start()
        except SparkStartupError:
            if self._startup.aborted:
                self._shutdown()  # close() left it to us
            raise
        finally:
            self._start_thread = None
            self._start_done.set()

    def set_enabled(self, enabled: bool) -> None:
        """Enable the SPARKs, or disable every one at once (all-zero heartbeat, then none)."""
        if not enabled:
            self._send_zero_drives()
        try:
            self._supervisor.set_enabled(enabled)
        except Exception as error:
            self._write_error = f'heartbeat failed: {type(error).__name__}: {error}'
            self._log.error(f'set_enabled({enabled}): {self._write_error}')

    def close(self) -> None:
        """
        Zero every drive, disable every SPARK, stop the threads, release the bus.

        During start(), from another thread: abort it and return once it has shut down.
        From a signal handler interrupting start() in this thread: abort it and return at
        once; start() shuts down at its next step and raises 'start-up interrupted'.
        """
        self._startup.abort()
        starter = self._start_thread
        if starter is not None:
            if starter == threading.get_ident():
                return
            self._start_done.wait(timeout=5.0)
        self._shutdown()

    def _shutdown(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._send_zero_drives()
        self._supervisor.stop()
        self._backend.close()
        if self._owned_bus is not None:
            self._owned_bus.shutdown()

    def _send_zero_drives(self) -> None:
        for module in self._modules:
            try:
                self._backend.send_velocity(module.drive_id, 0.0)
            except Exception:
                pass  # the all-zero heartbeat that follows disables them anyway

    def describe(self) -> str:
        """Return the start-up summary: devices, firmware, bus, load estimate."""
        firmware = ', '.join(f'{d.name} {self._startup.firmware.get(d.can_id, "unknown")}'
                             for d in self._devices)
        return (f'{len(self._devices)} SPARK MAX on {self._bus.name} ({firmware}); '
                f'bus load estimate: {self.bus_load()}')

    def bus_load(self):
        """Return the :class:`~swerve_icr_ros.spark.bus_load.BusLoad` of this set-up."""
        return estimate_bus_load(self._config, self.module_count, self._write_rate,
                                 self._bus.can_bitrate)

    # -- write ---------------------------------------------------------------------------

    def write(self, targets: Sequence[ModuleTarget]) -> None:
        """Send drive velocity and steer position setpoints (drives zero unless ready)."""
        if len(targets) != len(self._modules):
            raise ValueError(f'expected {len(self._modules)} targets, got {len(targets)}')
        self._supervisor.note_write()
        now = time.monotonic()
        ready = self._write_error is None and all(
            p is None for p in self._health.problems(now).values())
        with self._supervisor.lock:
            configured = {i for i, s in self._states.items() if s.configured}
        stopped = not (ready and self._supervisor.enabled)
        try:
            for index, (module, target) in enumerate(zip(self._modules, targets)):
                velocity, action = units.drive_setpoint(module, target.drive_velocity,
                                                        self._speed_limit)
                self._clamped += action == 'clamped'
                self._non_finite += action == 'non-finite'
                if module.drive_id in configured:
                    self._backend.send_velocity(module.drive_id, 0.0 if stopped else velocity)
                if ready and math.isfinite(target.steer_angle):
                    self._steer_setpoints[index] = units.steer_setpoint(module,
                                                                        target.steer_angle)
                elif self._steer_setpoints[index] is None:  # nothing yet: hold where it is
                    self._steer_setpoints[index] = units.held_steer(
                        self._backend.feedback(module.steer_id).analog_position)
                setpoint = self._steer_setpoints[index]
                if setpoint is not None and module.steer_id in configured:
                    self._backend.send_position(module.steer_id, setpoint)
        except Exception as error:  # a bus that raises what no bus should
            if self._write_error is None:
                self._log.error(f'CAN send raised {type(error).__name__}: {error}; every '
                                'drive stopped')
            self._write_error = f'sending setpoints raised {type(error).__name__}: {error}'
            return
        self._write_error = None

    # -- read ----------------------------------------------------------------------------

    def read(self) -> DriveInputs:
        """
        Return a measurement per module and a status per SPARK and for the bus.

        A module whose devices are not both usable is not connected and reads NaN; a value
        whose frame has not arrived for ``status_timeout`` is NaN: stale or implausible
        data is never passed on as a measurement.
        """
        now = time.monotonic()
        problems = self._health.problems(now)
        measurements = tuple(self._measure(m, problems, now) for m in self._modules)
        faults = [f for f in (self._supervisor.heartbeat_error, self._write_error) if f]
        statuses = self._health.statuses(problems, now, faults, self.bus_load(), extra=(
            ('enabled', str(self._supervisor.enabled).lower()),
            ('drive_setpoints_clamped', str(self._clamped)),
            ('drive_setpoints_non_finite', str(self._non_finite))))
        ready = (all(p is None for p in problems.values())
                 and all(s.level < ERROR for s in statuses))
        return DriveInputs(modules=measurements, devices=tuple(statuses), ready=ready)

    def _measure(self, module: SparkModule, problems: dict, now: float) -> ModuleMeasurement:
        if problems[module.drive_id] is not None or problems[module.steer_id] is not None:
            return units.DISCONNECTED
        drive = self._backend.feedback(module.drive_id)
        with self._supervisor.lock:
            position = units.drive_position(drive, self._states[module.drive_id])
        return units.module_measurement(module, drive, self._backend.feedback(module.steer_id),
                                        position, self._config.status_timeout, now)

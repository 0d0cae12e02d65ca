"""
Health of the SPARKs: plausibility of every status frame, problems, diagnostics.

Plausibility (:class:`PlausibilityCheck`), applied by the backend to every status frame of
a configured device before it is stored: a frame is rejected (the device is faulted for
``status_timeout``, its values are NaN and never reach odometry) when

- a value it carries is not finite;
- its velocity exceeds the free speed times ``plausibility_margin``:
  ``|v| > margin * free_rpm * 2 pi / 60 / gear_ratio`` (wheel rad/s for a drive,
  steering-axis rad/s for a steer);
- its position moved further since the last accepted frame than that speed allows:
  ``|p - p_last| > v_max * (dt + 2 T) + slack``, with ``T`` the frame's period (frames may
  arrive in bursts) and ``slack`` the quantisation (encoder counts, float32, 10-bit ADC);
  a steer angle's change is taken the short way round. Anchoring on the last *accepted*
  frame keeps a run of garbage from walking the position away step by step;
- a steer's absolute angle lies outside the sensor's one turn, [-0.1, 2 pi + 0.3] rad.

Caveat: a random payload that happens to be plausible (small finite numbers near the last
ones) cannot be told from a real one; it can move odometry by at most what the speed limit
allows in that time.
"""

import math
from typing import Callable, Dict, Optional

from swerve_icr_ros.core.se2 import wrap_angle
from swerve_icr_ros.drive.interface import DeviceStatus, ERROR, OK, WARN
from swerve_icr_ros.spark import protocol
from swerve_icr_ros.spark.backend import BusCounters, DeviceFeedback
from swerve_icr_ros.spark.config import SparkDriveConfig, TWO_PI
from swerve_icr_ros.spark.supervision import Device, DeviceState, REQUIRED_FRAMES

TROUBLE_MEMORY = 1.0  # s a bus error keeps the bus status at WARN
POSITION_SLACK = 0.05  # rad: float32 at 1e4 rad, a few encoder counts, ADC steps
ANALOG_RANGE = (-0.1, TWO_PI + 0.3)  # rad a steer's absolute sensor can report


class PlausibilityCheck:
    """
    A :data:`~swerve_icr_ros.spark.backend.StatusCheck` for the devices of one drive.

    ``configured_since(can_id)`` returns the time the device was last configured, or None
    while it is not (frames are then in the device's default units and not judged).
    """

    def __init__(self, config: SparkDriveConfig, devices,
                 configured_since: Callable[[int], Optional[float]]):
        """Derive the speed limits of each device from ``config``."""
        margin = config.plausibility_margin
        self._roles = {d.can_id: d.role for d in devices}
        self._limits = {'drive': margin * config.drive_free_speed,
                        'steer': margin * config.steer_free_speed}
        self._periods = {'STATUS_2': config.status_periods[2] / 1000.0,
                         'STATUS_3': config.status_periods[3] / 1000.0}
        self._configured_since = configured_since
        self._accepted = {}  # (device, frame) -> (time, position) of the last accepted frame

    def __call__(self, device: int, name: str, values: dict, previous: DeviceFeedback,
                 now: float) -> Optional[str]:
        """Return why this frame is implausible, or None."""
        if name not in ('STATUS_2', 'STATUS_3') or device not in self._roles:
            return None
        since = self._configured_since(device)
        if since is None:
            return None
        role = self._roles[device]
        limit = self._limits[role]
        for key, value in values.items():
            if isinstance(value, float) and not math.isfinite(value):
                return f'{key} is {value}'
        if name == 'STATUS_2':
            velocity = values['PRIMARY_ENCODER_VELOCITY']
            if abs(velocity) > limit:
                return f'velocity {velocity:.4g} rad/s beyond {limit:.3g} rad/s'
            position = values['PRIMARY_ENCODER_POSITION']
            if role != 'drive':
                return None  # a steer's hall position is not used
        else:
            position = values['ANALOG_POSITION']
            if not ANALOG_RANGE[0] <= position <= ANALOG_RANGE[1]:
                return f'absolute angle {position:.4g} rad outside the sensor turn'
        key = (device, name)
        last_time, last = self._accepted.get(key, (-math.inf, math.nan))
        if last_time > since:  # the last accepted frame is in today's units
            allowance = limit * (now - last_time + 2 * self._periods[name]) + POSITION_SLACK
            change = position - last
            if name == 'STATUS_3':
                change = float(wrap_angle(change))
            if abs(change) > allowance:
                return (f'position jumped {change:.4g} rad in {now - last_time:.3f} s (at '
                        f'most {allowance:.3g})')
        self._accepted[key] = (now, position)
        return None


def device_problem(device: Device, feedback: DeviceFeedback, state: DeviceState,
                   config: SparkDriveConfig, now: float) -> Optional[str]:
    """Why ``device`` is unusable (silent, faulted, implausible, unconfigured), or None."""
    problems = []
    for frame in REQUIRED_FRAMES[device.role]:
        age = feedback.age(frame, now)
        if age > config.status_timeout:
            problems.append(f'no {frame} for {age:.2f} s' if math.isfinite(age)
                            else f'no {frame} received')
            break
    if feedback.active_faults:
        problems.append('fault: ' + ', '.join(protocol.fault_names(feedback.active_faults)))
    if now - feedback.implausible_at <= config.status_timeout:
        problems.append(f'implausible {feedback.implausible}')
    if feedback.heartbeat_locked:
        problems.append('PRIMARY_HEARTBEAT_LOCK: locked to a roboRIO heartbeat, ignores ours '
                        '(power-cycle it away from the roboRIO)')
    if len(feedback.unique_ids) > 1:
        problems.append(f'{len(feedback.unique_ids)} devices answer this CAN id (unique ids '
                        + ', '.join(f'{u:#010x}' for u in sorted(feedback.unique_ids))
                        + '): give each its own id with the REV Hardware Client')
    if not state.configured:
        problems.append((f'reconfiguring after {state.reason}' if state.reason
                         else 'not configured') + (f', {state.error}' if state.error else ''))
    return '; '.join(problems) if problems else None


def device_status(device: Device, feedback: DeviceFeedback, state: DeviceState,
                  problem: Optional[str], firmware, hardware_id: str,
                  now: float) -> DeviceStatus:
    """Return the :class:`DeviceStatus` of one SPARK (``problem`` from device_problem)."""
    warnings = protocol.fault_names(feedback.active_warnings, protocol.WARNING_NAMES)
    # 'has reset' of a configured device is handled: that reset is behind us.
    worrying = [w for w in warnings if w != 'has reset']
    if problem is not None:
        level, message = ERROR, f'{device.name}: {problem}'
    elif worrying:
        level, message = WARN, f'{device.name}: warning: ' + ', '.join(worrying)
    else:
        level, message = OK, 'OK'
    age = min((feedback.age(f, now) for f in feedback.seen), default=math.inf)
    values = (
        ('can_id', str(device.can_id)),
        ('firmware', str(firmware) if firmware else 'unknown'),
        ('bus_voltage', f'{feedback.bus_voltage:.2f} V'),
        ('current', f'{feedback.current:.2f} A'),
        ('temperature', f'{feedback.temperature:.0f} degC'),
        ('applied_output', f'{feedback.applied_output:.3f}'),
        ('faults', ', '.join(protocol.fault_names(feedback.active_faults)) or 'none'),
        ('sticky_faults', ', '.join(protocol.fault_names(feedback.sticky_faults)) or 'none'),
        ('warnings', ', '.join(warnings) or 'none'),
        ('unique_ids', ', '.join(f'{u:#010x}' for u in sorted(feedback.unique_ids))
         or 'none heard'),
        ('last_implausible', feedback.implausible or 'none'),
        ('last_frame_age', f'{age:.3f} s'),
        ('configuration', 'configured' if state.configured else 'reconfiguring'),
        ('reconfigurations', str(state.reconfigurations)))
    return DeviceStatus(name=device.name, level=level, message=message, values=values,
                        hardware_id=hardware_id)


def bus_status(name: str, counters: BusCounters, troubles: bool, faults, load,
               extra=()) -> DeviceStatus:
    """
    Return the :class:`DeviceStatus` of the bus.

    ERROR while ``faults`` (messages: the heartbeat stopped, sends raise) are not empty,
    WARN while ``troubles`` (errors came in lately), else OK.
    """
    if faults:
        level, message = ERROR, f'{name}: ' + '; '.join(faults)
    elif troubles:
        level, message = WARN, (f'{counters.send_errors} send errors, {counters.receive_errors}'
                                f' receive errors, {counters.malformed} malformed frames '
                                'since start')
    else:
        level, message = OK, 'OK'
    values = (
        ('frames_sent', str(counters.sent)),
        ('frames_received', str(counters.received)),
        ('send_errors', str(counters.send_errors)),
        ('receive_errors', str(counters.receive_errors)),
        ('malformed_frames', str(counters.malformed)),
        ('unknown_frames', str(counters.unknown)),
        ('implausible_frames', str(counters.implausible)),
        ('unexpected_errors', str(counters.unexpected_errors)),
        ('estimated_load', f'{load.frames_per_second:.0f} frames/s, '
                           f'{load.percent:.1f} % of {load.bitrate / 1e6:g} Mbit/s'),
        *extra)
    return DeviceStatus(name='can_bus', level=level, message=message, values=values,
                        hardware_id=name)


class DriveHealth:
    """
    The health of every device of one drive and of its bus, from the backend's feedback.

    ``states`` and ``lock`` are the supervisor's; ``firmware`` maps CAN ids to the
    versions read at start.
    """

    def __init__(self, backend, config: SparkDriveConfig, devices, states, lock,
                 bus_name: str, firmware: Dict[int, object]):
        """Watch ``devices`` on ``backend``."""
        self._backend = backend
        self._config = config
        self._devices = tuple(devices)
        self._states = states
        self._lock = lock
        self._bus_name = bus_name
        self._firmware = firmware
        self._troubles = (0, -math.inf)  # (error count, time it last grew)

    def problems(self, now: float) -> Dict[int, Optional[str]]:
        """Return {CAN id: why the device is unusable, or None}."""
        with self._lock:
            return {d.can_id: device_problem(d, self._backend.feedback(d.can_id),
                                             self._states[d.can_id], self._config, now)
                    for d in self._devices}

    def statuses(self, problems: Dict[int, Optional[str]], now: float, faults, load,
                 extra=()) -> list:
        """Return a :class:`DeviceStatus` per device, then the bus's (see bus_status)."""
        with self._lock:
            statuses = [device_status(d, self._backend.feedback(d.can_id),
                                      self._states[d.can_id], problems[d.can_id],
                                      self._firmware.get(d.can_id),
                                      f'{self._bus_name} SPARK MAX {d.can_id}', now)
                        for d in self._devices]
        counters = self._backend.counters()
        errors = counters.send_errors + counters.receive_errors + counters.malformed
        if errors != self._troubles[0]:
            self._troubles = (errors, now)
        troubled = now - self._troubles[1] <= TROUBLE_MEMORY
        statuses.append(bus_status(self._bus_name, counters, troubled, faults, load, extra))
        return statuses

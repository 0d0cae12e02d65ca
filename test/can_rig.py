"""
The CAN rig of the SPARK and hardware tests: emulated SPARK MAX devices on a virtual bus.

One builder of emulated robots (:func:`emulated_devices`, a drive and a steer SPARK per
module, overrides per CAN id) and one rig (:class:`CanRig`: a fresh python-can virtual
channel with a :class:`SparkMaxEmulator` on one end; further ends for a SparkDriveIO, a
hardware node or raw frames). The paper robot's four modules are the default robot; the
SparkDriveIO tests use a two-module robot whose right module is inverted. A virtual channel
does not cross processes: whatever talks to the rig runs in the process that made it.
"""

import time
import uuid

import can
from can.interfaces.virtual import VirtualBus
from conftest import wait_until

from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.spark.config import SparkDriveConfig, SparkModule
from swerve_icr_ros.spark.drive_io import SparkDriveIO
from swerve_icr_ros.spark.emulator import (CIM_DRIVE, EmulatedSpark, PG71_STEER,
                                           SparkMaxEmulator)

GEOMETRY = SwerveGeometry.paper_robot()
DRIVE_IDS = [1, 3, 5, 7]
STEER_IDS = [2, 4, 6, 8]
OFFSETS = [0.3, 1.2, 2.5, 4.0]  # where each emulated absolute sensor has its zero
#: The paper robot's modules in the hardware node's default CAN ids, with the offsets above.
PAPER_MODULES = tuple(SparkModule(name, drive_id=drive, steer_id=steer, steer_offset=offset)
                      for name, drive, steer, offset in zip(GEOMETRY.names, DRIVE_IDS,
                                                            STEER_IDS, OFFSETS))
#: The SparkDriveIO tests' robot: two modules, the right one inverted in drive and steer.
TWO_MODULES = (SparkModule('left', drive_id=1, steer_id=2, steer_offset=1.0),
               SparkModule('right', drive_id=3, steer_id=4, steer_offset=5.5,
                           drive_inverted=True, steer_inverted=True))
WRITE_RATE = 50.0  # Hz, what drive_for() calls write() at
# Emulated SPARKs broadcast their unique id every 50 ms, so start() needs to listen 0.15 s.
FAST_UNIQUE_ID = {'unique_id_wait': 0.15}
FAST_UNIQUE_ID_PERIOD = 0.05
TEST_CONFIG = SparkDriveConfig(**FAST_UNIQUE_ID)


def emulated_devices(modules=PAPER_MODULES, overrides=None):
    """
    Return an emulated drive (CIM) and steer (PG71) SPARK per module.

    The steer's absolute sensor zero is put where the module's offset says it is, so that
    a calibrated robot reads 0 when the emulated wheel points forward. ``overrides`` maps a
    CAN id to EmulatedSpark fields (firmware, silent, failing_parameter, ...).
    """
    overrides = overrides or {}
    devices = []
    for module in modules:
        devices.append(EmulatedSpark(module.drive_id, CIM_DRIVE,
                                     **overrides.get(module.drive_id, {})))
        devices.append(EmulatedSpark(module.steer_id, PG71_STEER,
                                     analog_offset=module.steer_offset,
                                     **overrides.get(module.steer_id, {})))
    return devices


class CanRig:
    """
    A fresh virtual CAN channel with emulated SPARKs on it, and the ends opened onto it.

    The emulator emulates ``devices``, by default :func:`emulated_devices` of ``modules``
    with ``overrides``. With ``client``, ``rig.client`` is a raw end opened before the
    emulator starts (it sees every frame from power-on). ``open_io()`` puts a SparkDriveIO
    of ``modules`` on its own end (``io``, ``io_bus``); ``node_parameters()`` are what a
    swerve_hardware node needs to reach the rig. ``close()`` (or leaving a ``with`` block)
    closes the IO, stops the emulator and shuts every end down.
    """

    def __init__(self, modules=PAPER_MODULES, overrides=None, *, devices=None,
                 unique_id_period=1.0, channel=None, client=False):
        """Start the emulator on ``channel`` (None: a new one of this rig's own)."""
        self.modules = tuple(modules)
        self.channel = channel or f'can-rig-{uuid.uuid4().hex}'
        self.io = None
        self.io_bus = None
        self._buses = []
        if devices is None:
            devices = emulated_devices(self.modules, overrides)
        emulator_bus = self.open_bus()
        self.client = self.open_bus() if client else None
        self.emulator = SparkMaxEmulator(emulator_bus, devices,
                                         unique_id_period=unique_id_period)
        self.emulator.start()

    def open_bus(self, bus_class=None) -> can.BusABC:
        """Return a new end of the channel (a ``bus_class`` virtual bus if given)."""
        if bus_class is None:
            bus = can.Bus(interface='virtual', channel=self.channel)
        else:
            bus = bus_class(channel=self.channel)
        self._buses.append(bus)
        return bus

    def open_io(self, config=TEST_CONFIG, bus_class=None, **options) -> SparkDriveIO:
        """Return a SparkDriveIO of the rig's modules on a new end; nothing sent yet."""
        self.io_bus = self.open_bus(bus_class)
        self.io = SparkDriveIO.on_bus(self.io_bus, self.modules, config,
                                      write_rate=WRITE_RATE, **options)
        return self.io

    def node_settings(self, **extra) -> dict:
        """Return the swerve_hardware parameters that reach this rig, started enabled."""
        return {'can_interface': 'virtual', 'can_channel': self.channel,
                'steer_offsets': [m.steer_offset for m in self.modules],
                'start_enabled': True, **extra}

    def node_parameters(self, **extra) -> list:
        """Return :meth:`node_settings` as rclpy parameter overrides."""
        from rclpy.parameter import Parameter
        return [Parameter(name, value=value)
                for name, value in self.node_settings(**extra).items()]

    def close(self) -> None:
        """Close the IO, stop the emulator, shut every end of the channel down."""
        if self.io is not None:
            self.io.close()
        self.emulator.stop()
        for bus in reversed(self._buses):
            bus.shutdown()

    def __enter__(self) -> 'CanRig':
        """Return the rig."""
        return self

    def __exit__(self, *exc) -> None:
        """Close the rig."""
        self.close()


def spark_io_rig(modules=TWO_MODULES, overrides=None, config=TEST_CONFIG, bus_class=None,
                 **options) -> CanRig:
    """Return a CanRig with a SparkDriveIO (not started) on ``modules``, unique ids fast."""
    rig = CanRig(modules, overrides, unique_id_period=FAST_UNIQUE_ID_PERIOD)
    rig.open_io(config, bus_class, **options)
    return rig


class FaultyBus(VirtualBus):
    """
    A virtual bus that fails as a real one can, switch by switch.

    ``failing``: sends raise CanOperationError (a full TX queue); ``down``: receives raise
    CanOperationError (the interface went down); ``broken``: sends raise RuntimeError, which
    no bus should (a driver bug).
    """

    failing = False
    down = False
    broken = False

    def send(self, msg, timeout=None):
        """Send, or raise as the switches say."""
        if self.broken:
            raise RuntimeError('driver bug')
        if self.failing:
            raise can.CanOperationError('Transmit buffer full')
        super().send(msg, timeout)

    def _recv_internal(self, timeout):
        """Receive, or raise while ``down``."""
        if self.down:
            raise can.CanOperationError('Network is down')
        return super()._recv_internal(timeout)


# -- what the SparkDriveIO tests read and how they drive ----------------------------------------

def ready(io):
    """Return ``read().ready``: every device usable."""
    return io.read().ready


def statuses(io):
    """Return ``{name: DeviceStatus}`` of the latest read()."""
    return {s.name: s for s in io.read().devices}


def measurements(io):
    """Return the module measurements of the latest read()."""
    return io.read().modules


def drive_for(io, targets, seconds, rate=WRITE_RATE):
    """Call write() at ``rate`` Hz for ``seconds``, as a control loop does."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        io.write(targets)
        time.sleep(1.0 / rate)


def driving_until(io, targets, predicate, timeout, what='condition'):
    """Call write() at 50 Hz until ``predicate()`` holds (the test fails after ``timeout``)."""
    def written_then_checked():
        io.write(targets)
        return predicate()
    return wait_until(written_then_checked, timeout, what, step=1.0 / WRITE_RATE)

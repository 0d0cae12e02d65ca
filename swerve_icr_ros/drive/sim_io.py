"""The simulated implementation of :class:`~swerve_icr_ros.drive.interface.DriveIO`."""

import math
from typing import Sequence

from swerve_icr_ros.core.plant import SwervePlant
from swerve_icr_ros.drive.interface import DriveIO, ModuleMeasurement, ModuleTarget


class SimDriveIO(DriveIO):
    """
    The plant model behind the same interface as the SPARK MAX bus.

    Unlike real hardware, time passes only when :meth:`step` is called, so a simulation is
    exactly repeatable whatever the machine's load.
    """

    def __init__(self, plant: SwervePlant):
        """Wrap ``plant``; its robot starts at rest."""
        self.plant = plant

    @property
    def module_count(self) -> int:
        """Return the number of modules."""
        return self.plant.geometry.module_count

    def write(self, targets: Sequence[ModuleTarget]) -> None:
        """Pass the targets to the plant (NaN steer holds, non-finite drive is zero)."""
        if len(targets) != self.module_count:
            raise ValueError(f'expected {self.module_count} targets, got {len(targets)}')
        self.plant.command([t.steer_angle for t in targets],
                           [t.drive_velocity for t in targets])

    def step(self, dt: float) -> None:
        """Advance the simulated robot by ``dt`` seconds."""
        self.plant.step(dt)

    def read(self) -> list:
        """Return what the simulated encoders read, one measurement per module."""
        steer, steer_rate, wheel_angle, wheel_rate = self.plant.encoder_readings()
        return [ModuleMeasurement(float(steer[i]), float(steer_rate[i]), float(wheel_angle[i]),
                                  float(wheel_rate[i]), math.nan, math.nan)
                for i in range(self.module_count)]

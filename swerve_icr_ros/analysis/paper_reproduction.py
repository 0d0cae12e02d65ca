"""
The paper's simulation (section 5) from the library alone: figures 5-9 and a table.

Scenario: W = L = 1 m, r = 0.1 m, Psi_max = 10 rad/s, from (0, 0, 0) to (1 m, 1 m, 1 rad).
Two runs side by side: the paper's fixed gain k_p = 0.4714 (its bound, tau = 2.12 s), and a
high gain with runtime desaturation, which keeps every wheel at Psi_max and the path on the
same straight line in state space, but arrives sooner.

    paper_reproduction --output out/paper
"""

import argparse
from pathlib import Path
import sys

import numpy as np

from swerve_icr_ros.analysis.figures import Run, write_figures, write_table
from swerve_icr_ros.core.controller import ControllerConfig, MasterSlaveController
from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.core.plant import PlantConfig, SwervePlant
from swerve_icr_ros.core.se2 import Pose2D

PAPER_START = Pose2D(0.0, 0.0, 0.0)
PAPER_GOAL = Pose2D(1.0, 1.0, 1.0)
PAPER_KP = ControllerConfig().kp   # the controller's default is the paper's gain
HIGH_KP = 4.0


def simulate(geometry: SwerveGeometry, start: Pose2D, goal: Pose2D,
             controller_config: ControllerConfig, plant_config: PlantConfig,
             duration: float = 12.0, dt: float = 0.01, label: str = 'run',
             steer_alignment: bool = True) -> Run:
    """
    Close the loop of controller and plant at period ``dt`` and record every cycle.

    Each cycle reads the plant's true pose (the paper's full-state feedback), runs the
    controller (given the measured steer angles when ``steer_alignment``) and steps the
    plant by dt with the commands held (zero-order hold).
    """
    plant = SwervePlant(geometry, plant_config, start)
    controller = MasterSlaveController(geometry, controller_config)
    kp = controller.set_goal(goal, start)
    steps = int(round(duration / dt)) + 1
    n = geometry.module_count
    t = np.zeros(steps)
    pose = np.zeros((steps, 3))
    drive = np.zeros((steps, n))
    steer = np.zeros((steps, n))
    u = np.zeros((steps, 3))
    for k in range(steps):
        measured_steer = plant.encoder_readings()[0] if steer_alignment else None
        out = controller.update(plant.pose, measured_steer)
        t[k] = plant.time
        pose[k] = plant.pose.as_array()
        drive[k], steer[k], u[k] = out.drive_speeds, out.steer_angles, out.u
        plant.command(out.steer_angles, out.drive_speeds)
        plant.step(dt)
    return Run(label, geometry, t, pose, drive, steer, u, goal, kp)


def paper_runs(plant_config: PlantConfig = PlantConfig.ideal()) -> list:
    """
    Return the two runs of the reproduction: the paper's gain, and high gain desaturated.

    With the ideal plant the wheels turn at once, as in the paper's kinematic simulation,
    so steer-alignment scaling is left out; with lags it is on, as on the robot.
    """
    geometry = SwerveGeometry.paper_robot()
    alignment = plant_config != PlantConfig.ideal()
    fixed = simulate(geometry, PAPER_START, PAPER_GOAL,
                     ControllerConfig(kp=PAPER_KP, desaturate=False), plant_config,
                     label=f'paper k_p = {PAPER_KP}', steer_alignment=alignment)
    fast = simulate(geometry, PAPER_START, PAPER_GOAL,
                    ControllerConfig(kp=HIGH_KP, desaturate=True), plant_config,
                    label=f'k_p = {HIGH_KP:g} with desaturation', steer_alignment=alignment)
    return [fixed, fast]


def main(args=None) -> int:
    """Write the figures of both runs and the table, and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--output', type=Path, default=Path('out/paper'),
                        help='folder for the PNG figures and table.md')
    parser.add_argument('--with-lags', action='store_true',
                        help='use the default actuator lags instead of the ideal plant')
    options = parser.parse_args(args)
    plant_config = PlantConfig() if options.with_lags else PlantConfig.ideal()
    runs = paper_runs(plant_config)
    for run, sub in zip(runs, ('paper_gain', 'high_gain')):
        for path in write_figures(run, options.output / sub):
            print(f'wrote {path}')
    table = write_table(runs, options.output / 'table.md')
    print(f'wrote {options.output / "table.md"}\n')
    print(table)
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""
``demo``: the paper's drive through the real nodes over real topics, recorded and plotted.

Starts ``sim_hardware`` and ``controller`` as subprocesses of the installed console scripts
(``--ros-args --params-file <config>``), sends the goal (default the paper's (1 m, 1 m,
1 rad) from the origin) the way ``send_goal`` does, records ``sim/ground_truth``,
``module_commands`` and the controller's ``/diagnostics`` (u, k_p, scale), ends the nodes
with SIGINT, checks their exit codes and writes the paper's figures 5-9 and the summary
table through :mod:`swerve_icr_ros.analysis.figures`.

The simulation runs in lockstep with the controller and stamps everything with its own time
(ticks x dt), so the recording does not depend on the machine's load. Traffic stays on
loopback (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST is set if missing).
"""

import argparse
import math
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time

import numpy as np

from swerve_icr_ros.resources import config_file

#: Console script -> module, for running from a source tree without installed scripts.
MODULES = {'sim_hardware': 'swerve_icr_ros.nodes.sim_hardware_node',
           'controller': 'swerve_icr_ros.nodes.controller_node'}


def default_config() -> Path:
    """Return the installed config/swerve.yaml (share directory, prefix or source tree)."""
    return config_file('swerve.yaml')


def executable(name: str) -> list:
    """Return the command that runs console script ``name`` (installed beside this one)."""
    beside = Path(sys.argv[0]).resolve().parent / name
    if beside.is_file() and os.access(beside, os.X_OK):
        return [str(beside)]
    found = shutil.which(name)
    if found:
        return [found]
    return [sys.executable, '-m', MODULES[name]]


def parse_arguments(argv):
    """Parse the demo's options."""
    parser = argparse.ArgumentParser(
        prog='demo', description='Drive the simulated swerve robot to a goal through the '
        'real controller and sim nodes; record, plot and tabulate the run.')
    parser.add_argument('--goal', nargs=3, type=float, default=[1.0, 1.0, 1.0],
                        metavar=('X', 'Y', 'YAW'), help='goal in odom (m, m, rad)')
    parser.add_argument('--kp', type=float, default=None,
                        help='controller gain k_p (1/s); default: the config file')
    parser.add_argument('--auto-gain', action='store_true',
                        help='k_p from the exact saturation bound of the goal')
    parser.add_argument('--duration', type=float, default=14.0,
                        help='seconds of simulated time recorded after the goal (default 14)')
    parser.add_argument('--output', type=Path, default=Path('out/demo'),
                        help='folder for the figures, table, recording and node logs')
    parser.add_argument('--params-file', type=Path, default=None,
                        help='parameter file (default: the package config/swerve.yaml)')
    options = parser.parse_args(argv)
    if not all(math.isfinite(v) for v in options.goal):
        parser.error('--goal needs three finite numbers')
    if options.kp is not None and not (math.isfinite(options.kp) and options.kp > 0.0):
        parser.error('--kp must be a number > 0')
    if not (math.isfinite(options.duration) and options.duration > 0.0):
        parser.error('--duration must be > 0')
    return options


def write_overrides(path: Path, options) -> Path:
    """Write the demo's parameters; as the later file they win over the config's."""
    controller = ['diagnostics_period: 0.0']   # one /diagnostics per cycle: u for figure 9
    if options.kp is not None:
        controller.append(f'kp: {float(options.kp)!r}')
    if options.auto_gain:
        controller.append('auto_gain: true')
    # lockstep waits up to command_timeout for each answer: longer than any scheduling hiccup
    text = ('/**/swerve_sim_hardware:\n  ros__parameters:\n    lockstep: true\n'
            '    publish_clock: true\n    command_timeout: 1.0\n'
            '/**/swerve_controller:\n  ros__parameters:\n'
            + ''.join(f'    {line}\n' for line in controller))
    path.write_text(text)
    return path


class Recording:
    """What the demo hears: ground truth, commands and the controller's diagnostics."""

    def __init__(self, node, controller_name: str):
        """Subscribe ``node`` to the recorded topics."""
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import JointState

        from swerve_icr_ros.nodes.ros_common import pose_from_message, stamp_key_ns, stamp_ns

        self._pose = pose_from_message
        self._stamp_ns, self._stamp_key_ns = stamp_ns, stamp_key_ns
        self.controller_name = controller_name
        self.truth = {}
        self.commands = []
        self.diagnostics = {}
        node.create_subscription(Odometry, 'sim/ground_truth', self._on_truth, 100)
        node.create_subscription(JointState, 'module_commands', self._on_command, 100)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 100)

    def _on_truth(self, msg) -> None:
        """Store the true pose by stamp."""
        p = self._pose(msg.pose.pose)
        self.truth[self._stamp_ns(msg.header.stamp)] = (p.x, p.y, p.theta)

    def _on_command(self, msg) -> None:
        """Store a command with its stamp (the odometry it answers)."""
        self.commands.append((self._stamp_ns(msg.header.stamp), list(msg.name),
                              np.array(msg.position), np.array(msg.velocity)))

    def _on_diagnostics(self, array) -> None:
        """Store the controller's u, k_p, scale and goal bookkeeping by odometry stamp."""
        for status in array.status:
            if status.name == self.controller_name:
                values = {kv.key: kv.value for kv in status.values}
                self.diagnostics[self._stamp_key_ns(values.get('odom_stamp', ''))] = values

    def latest_truth(self) -> int:
        """Return the stamp of the newest ground truth (ns), or -1."""
        return max(self.truth) if self.truth else -1


def build_run(recording: Recording, geometry, goal, start_ns: int, label: str):
    """Turn the recording from ``start_ns`` on into a :class:`figures.Run`."""
    from swerve_icr_ros.analysis.figures import Run

    n = geometry.module_count
    steer_names = [geometry.steer_joint(i) for i in range(n)]
    drive_names = [geometry.drive_joint(i) for i in range(n)]
    rows = []
    for stamp, names, position, velocity in sorted(recording.commands, key=lambda c: c[0]):
        values = recording.diagnostics.get(stamp)
        if stamp < start_ns or stamp not in recording.truth or values is None:
            continue   # watchdog commands and anything before the goal
        index = {name: k for k, name in enumerate(names)}
        steer = [position[index[name]] for name in steer_names]
        drive = [velocity[index[name]] for name in drive_names]
        u = [float(values[k]) for k in ('u_x', 'u_y', 'omega')]
        rows.append((stamp, recording.truth[stamp], steer, drive, u, float(values['kp'])))
    if len(rows) < 10:
        raise RuntimeError(f'only {len(rows)} matched samples were recorded')
    t = np.array([(r[0] - rows[0][0]) * 1e-9 for r in rows])
    steer = np.array([r[2] for r in rows])
    for k in range(1, len(steer)):   # a held steer angle (NaN) is the previous one
        steer[k] = np.where(np.isfinite(steer[k]), steer[k], steer[k - 1])
    return Run(label=label, geometry=geometry, t=t, pose=np.array([r[1] for r in rows]),
               drive_speeds=np.array([r[3] for r in rows]), steer_angles=steer,
               u=np.array([r[4] for r in rows]), goal=goal, kp=rows[0][5])


def run_demo(options) -> int:
    """Run the demo; return 0 on success, 1 with a logged reason otherwise."""
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_DOMAIN_ID', '61')
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from swerve_icr_ros.analysis.figures import summary_row, write_figures, write_table
    from swerve_icr_ros.core.se2 import Pose2D
    from swerve_icr_ros.nodes.send_goal import GoalRejected, send_goal

    output = options.output
    output.mkdir(parents=True, exist_ok=True)
    config = options.params_file or default_config()
    if not config.is_file():
        print(f'demo: no parameter file at {config}', file=sys.stderr)
        return 1
    overrides = write_overrides(output / 'demo_params.yaml', options)
    ros_args = ['--ros-args', '--params-file', str(config), '--params-file', str(overrides)]
    goal = Pose2D(*options.goal)

    rclpy.init(args=[])
    node = Node('swerve_demo')
    log = node.get_logger()
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    children = {}
    code = 0
    try:
        geometry = _geometry_from(config)
        recording = Recording(node, f'{node.get_namespace().rstrip("/")}/swerve_controller')
        for name in ('sim_hardware', 'controller'):
            with open(output / f'{name}.log', 'w') as log_file:
                children[name] = subprocess.Popen(executable(name) + ros_args,
                                                  stdout=log_file, stderr=subprocess.STDOUT)
        log.info(f'started sim_hardware and controller with {config}; '
                 f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]}')
        _spin_until(executor, children, lambda: recording.truth and recording.diagnostics,
                    30.0, 'odometry from sim_hardware and diagnostics from controller')
        send_goal(node, executor, goal.x, goal.y, goal.theta, 'odom', timeout=20.0)
        start_ns = min(stamp for stamp, values in recording.diagnostics.items()
                       if values.get('last_goal_result') == 'accepted')
        log.info(f'goal ({goal.x:g}, {goal.y:g}, {goal.theta:g}) accepted; recording '
                 f'{options.duration:g} s of simulated time')
        end_ns = start_ns + int(options.duration * 1e9)
        _spin_until(executor, children, lambda: recording.latest_truth() >= end_ns,
                    4.0 * options.duration + 30.0, 'the end of the recording')
        code = _stop(children, log)
        children = {}
        run = build_run(recording, geometry, goal, start_ns,
                        f'demo (ROS nodes), goal ({goal.x:g}, {goal.y:g}, {goal.theta:g})')
        np.savez(output / 'recording.npz', t=run.t, pose=run.pose,
                 drive_speeds=run.drive_speeds, steer_angles=run.steer_angles, u=run.u)
        paths = write_figures(run, output)
        table = write_table([run], output / 'summary.md')
        row = summary_row(run)
        print(table)
        print(f'tau = {row["tau (s)"]:.3f} s with k_p = {run.kp:.4g} 1/s; wrote '
              + ', '.join(str(p) for p in paths) + f', {output / "summary.md"}')
    except (RuntimeError, TimeoutError, GoalRejected, ValueError) as error:
        log.error(f'demo failed: {error} (node logs in {output})')
        code = 1
    except KeyboardInterrupt:
        code = 1
    finally:
        if children:
            _stop(children, log)
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return code


def _geometry_from(config: Path):
    """Read the shared geometry from the parameter file, as the nodes will."""
    import yaml

    from swerve_icr_ros.core.kinematics import SwerveGeometry

    shared = yaml.safe_load(config.read_text()).get('/**', {}).get('ros__parameters', {})
    paper = SwerveGeometry.paper_robot()
    return SwerveGeometry.from_lists(
        shared.get('module_names', list(paper.names)),
        shared.get('module_x', paper.positions[:, 0].tolist()),
        shared.get('module_y', paper.positions[:, 1].tolist()),
        shared.get('wheel_radius', paper.wheel_radius),
        shared.get('max_wheel_speed', paper.max_wheel_speed),
        shared.get('master_module', paper.names[paper.master]))


def _spin_until(executor, children, condition, timeout: float, what: str) -> None:
    """Spin until ``condition()``; raise RuntimeError if a child dies or time runs out."""
    deadline = time.monotonic() + timeout
    while not condition():
        for name, child in children.items():
            if child.poll() is not None:
                raise RuntimeError(f'{name} exited with code {child.returncode}')
        if time.monotonic() > deadline:
            raise RuntimeError(f'timed out after {timeout:g} s waiting for {what}')
        executor.spin_once(timeout_sec=0.05)


def _stop(children: dict, log) -> int:
    """End every child with SIGINT; return 0 if all exited with code 0, else 1."""
    code = 0
    for child in children.values():
        if child.poll() is None:
            child.send_signal(signal.SIGINT)
    for name, child in children.items():
        try:
            child.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
            log.error(f'{name} did not end on SIGINT; killed')
            code = 1
            continue
        if child.returncode != 0:
            log.error(f'{name} exited with code {child.returncode}')
            code = 1
    return code


def main(args=None):
    """Run the demo (``args`` without the program name; default sys.argv[1:])."""
    options = parse_arguments(sys.argv[1:] if args is None else args)
    raise SystemExit(run_demo(options))


if __name__ == '__main__':
    main()

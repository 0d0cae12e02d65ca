"""
``demo``: the robot driven through the real nodes over real topics, recorded and plotted.

Three runs, each a fresh ``sim_hardware`` + ``controller`` pair
(:class:`~swerve_icr_ros.analysis.sim_session.SimSession`: lockstep on the simulation's
clock, default lags), from the origin:

1. the paper's goal (1 m, 1 m, 1 rad) with ``motion_profile: paper`` (eq. 20-23 under the
   shared ``max_wheel_acceleration``): figures 5-9 like the paper's;
2. the same goal with ``time_optimal`` (the default);
3. a path at ``path_speed`` (2 in/s): 2 m straight, a 90 degree corner, 1 m straight.

It records ``sim/ground_truth``, ``module_commands``, the controller's ``~/control`` (u, same
stamp as the odometry it answers) and ``~/goal_status`` (when a request starts and ends),
never ``/diagnostics``; then writes ``summary.md`` (the issue's table), ``goals.png`` (the two
goals side by side: states, |psi_i| and |d psi_i/dt| against the limits), ``path.png`` and
the paper run's ``fig5``-``fig9``. Traffic stays on loopback.
"""

import argparse
import math
import os
from pathlib import Path
import signal
import sys
import time

import numpy as np

from swerve_icr_ros.resources import config_file

#: The issue's path from the origin: 2 m straight, a 90 degree corner, 1 m straight.
SURVEY_PATH = ((2.0, 0.0, 0.0), (2.0, 1.0, 0.0))

#: action_msgs/GoalStatus numbers that end a request: SUCCEEDED first, CANCELED, ABORTED.
ENDED = (4, 5, 6)

#: The simulation as fast as the lockstep loop goes.
FAST_SIM = {'real_time_factor': 100.0}


def parse_arguments(argv):
    """Parse the demo's options."""
    parser = argparse.ArgumentParser(
        prog='demo', description='Drive the simulated swerve robot through the real '
        'controller and sim nodes (the paper goal with both profiles, and a path); record, '
        'plot and tabulate the runs.')
    parser.add_argument('--goal', nargs=3, type=float, default=[1.0, 1.0, 1.0],
                        metavar=('X', 'Y', 'YAW'), help='goal in odom (m, m, rad)')
    parser.add_argument('--duration', type=float, default=14.0,
                        help='simulated seconds recorded after each goal (default 14)')
    parser.add_argument('--path', nargs='+', type=float, default=None, metavar='X Y YAW',
                        help='path poses, x y yaw triples (default: 2 m, corner, 1 m)')
    parser.add_argument('--output', type=Path, default=Path('out/demo'),
                        help='folder for the figures, table, recordings and node logs')
    parser.add_argument('--params-file', type=Path, default=None,
                        help='parameter file (default: the package config/swerve.yaml)')
    options = parser.parse_args(argv)
    if not all(math.isfinite(v) for v in options.goal):
        parser.error('--goal needs three finite numbers')
    if not (math.isfinite(options.duration) and options.duration > 0.0):
        parser.error('--duration must be > 0')
    values = SURVEY_PATH if options.path is None else options.path
    if options.path is not None:
        if len(values) % 3 or not all(math.isfinite(v) for v in values):
            parser.error('--path needs finite x y yaw triples')
        values = [tuple(values[k:k + 3]) for k in range(0, len(values), 3)]
    options.path = [tuple(p) for p in values]
    return options


class Recorder:
    """What one run publishes, by stamp (ns): truth, commands, u and the request's status."""

    def __init__(self, node, controller: str = 'swerve_controller'):
        """Subscribe ``node`` to the run's topics."""
        from action_msgs.msg import GoalStatusArray
        from geometry_msgs.msg import TwistStamped
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import JointState

        from swerve_icr_ros.nodes.ros_common import pose_from_message, stamp_ns
        from swerve_icr_ros.nodes.send_goal import STATUS_QOS

        self._pose, self._ns = pose_from_message, stamp_ns
        self.truth, self.commands, self.control, self.statuses = {}, {}, {}, {}
        self._subscriptions = [
            node.create_subscription(Odometry, 'sim/ground_truth', self._on_truth, 1000),
            node.create_subscription(JointState, 'module_commands', self._on_command, 1000),
            node.create_subscription(TwistStamped, f'{controller}/control', self._on_control,
                                     1000),
            node.create_subscription(GoalStatusArray, f'{controller}/goal_status',
                                     self._on_status, STATUS_QOS)]
        self._node = node

    def _on_truth(self, msg) -> None:
        p = self._pose(msg.pose.pose)
        self.truth[self._ns(msg.header.stamp)] = (p.x, p.y, p.theta)

    def _on_command(self, msg) -> None:
        self.commands[self._ns(msg.header.stamp)] = dict(
            zip(msg.name, zip(msg.position, msg.velocity)))

    def _on_control(self, msg) -> None:
        t = msg.twist
        self.control[self._ns(msg.header.stamp)] = (t.linear.x, t.linear.y, t.angular.z)

    def _on_status(self, msg) -> None:
        for s in msg.status_list:
            self.statuses[self._ns(s.goal_info.stamp)] = s.status

    def latest_truth(self) -> int:
        """Return the newest ground truth's stamp (ns), or -1."""
        return max(self.truth) if self.truth else -1

    def close(self) -> None:
        """Drop the subscriptions."""
        for subscription in self._subscriptions:
            self._node.destroy_subscription(subscription)

    def series(self, geometry, first_cycle_waits: bool):
        """
        Return (t s, pose, steer, drive, u) from the request's first cycle on.

        The first cycle is the first with u != 0, or the one before it when the profile's
        reference waits one interval (time_optimal: that cycle commands zero). A held
        steer angle (NaN) is the previous one.
        """
        stamps = sorted(s for s in self.control
                        if s in self.truth and s in self.commands)
        moving = [s for s in stamps if any(self.control[s])]
        if not moving:
            raise RuntimeError('the robot was never commanded to move')
        k = stamps.index(moving[0]) - (1 if first_cycle_waits else 0)
        stamps = stamps[max(0, k):]
        n = geometry.module_count
        steer = np.array([[self.commands[s][geometry.steer_joint(i)][0] for i in range(n)]
                          for s in stamps])
        drive = np.array([[self.commands[s][geometry.drive_joint(i)][1] for i in range(n)]
                          for s in stamps])
        for j in range(1, len(steer)):
            steer[j] = np.where(np.isfinite(steer[j]), steer[j], steer[j - 1])
        t = (np.array(stamps) - stamps[0]) * 1e-9
        pose = np.array([self.truth[s] for s in stamps])
        u = np.array([self.control[s] for s in stamps])
        return t, pose, np.nan_to_num(steer), drive, u


def drive_once(options, config: Path, name: str, controller: dict, request, until):
    """
    Start a session, send ``request(node, executor)``, record until ``until(recorder, t0)``.

    ``t0`` is the newest ground truth (ns) once the request has a status; the session's
    controller is fresh, so ``recorder.statuses`` holds this request's only.

    Returns the Recorder; the nodes' logs go to ``<output>/<name>/``. RuntimeError if a
    node dies, does not end cleanly or time runs out.
    """
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from swerve_icr_ros.analysis.sim_session import failed_exits, SimSession

    node = Node(f'swerve_demo_{name}')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    recorder = Recorder(node)
    session = SimSession([config], options.output / name,
                         {'sim_hardware': dict(FAST_SIM), 'controller': controller})
    try:
        with session:
            _spin(executor, session, lambda: recorder.truth and recorder.control, 30.0,
                  'odometry answered by the controller')
            request(node, executor)
            _spin(executor, session, lambda: recorder.statuses, 20.0, 'the request status')
            started = recorder.latest_truth()
            _spin(executor, session, lambda: until(recorder, started), 600.0,
                  f'the end of run {name}')
            # The simulation first: an idle controller then takes its SIGINT between
            # callbacks (see the report on run_node: a signal inside one can end it with 1).
            sim = session.children['sim_hardware']
            sim.send_signal(signal.SIGINT)
            sim.wait(timeout=10.0)
            codes = session.stop()
        problems = failed_exits(codes)
        if problems:
            raise RuntimeError('; '.join(problems))
        return recorder
    finally:
        recorder.close()
        executor.shutdown()
        node.destroy_node()


def _spin(executor, session, condition, timeout: float, what: str) -> None:
    """Spin until ``condition()``; RuntimeError if a child dies or time runs out."""
    deadline = time.monotonic() + timeout
    while not condition():
        session.check()
        if time.monotonic() > deadline:
            raise RuntimeError(f'timed out after {timeout:g} s waiting for {what}')
        executor.spin_once(timeout_sec=0.02)


def run_demo(options) -> int:
    """Run the demo; return 0 on success, 1 with the reason printed otherwise."""
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.setdefault('ROS_DOMAIN_ID', '61')
    import rclpy

    rclpy.init(args=[])
    try:
        return _run(options)
    except (RuntimeError, TimeoutError, ValueError, FileNotFoundError) as error:
        print(f'demo failed: {error} (node logs in {options.output})', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 1
    finally:
        rclpy.try_shutdown()


def _run(options) -> int:
    """Drive the three runs, then write the figures and the table."""
    from swerve_icr_ros.analysis import motion_figures as mf
    from swerve_icr_ros.analysis.figures import Run, summary_row, write_figures, write_table
    from swerve_icr_ros.core.se2 import Pose2D
    from swerve_icr_ros.motion.time_optimal import TimeOptimalPlanner
    from swerve_icr_ros.nodes.send_goal import send_goal
    from swerve_icr_ros.nodes.send_path import send_path
    import yaml   # after swerve_icr_ros: the lint's import order is alphabetical

    output = options.output
    output.mkdir(parents=True, exist_ok=True)
    config = options.params_file or config_file('swerve.yaml')
    shared = yaml.safe_load(Path(config).read_text())['/**']['ros__parameters']
    geometry, a_max = _geometry_from(shared), float(shared['max_wheel_acceleration'])
    goal = Pose2D(*options.goal)
    planner = TimeOptimalPlanner(geometry, a_max)
    bound = planner.plan_goal((0.0, 0.0, 0.0), goal.as_array()).duration
    runs = []
    for profile in ('paper', 'time_optimal'):
        def request(node, executor):
            send_goal(node, executor, goal.x, goal.y, goal.theta, 'odom', timeout=20.0)
        recorder = drive_once(options, config, profile, {'motion_profile': profile}, request,
                              lambda r, t0: r.latest_truth() >= t0 + options.duration * 1e9)
        t, pose, steer, drive, u = recorder.series(geometry, profile == 'time_optimal')
        name = {'paper': 'paper law', 'time_optimal': 'time-optimal'}[profile]
        runs.append(Run(f'{name}, goal ({goal.x:g}, {goal.y:g}, {goal.theta:g})',
                        geometry, t, pose, drive, steer, u, goal, float(shared['kp'])))
        np.savez(output / f'{profile}.npz', t=t, pose=pose, steer=steer, drive=drive, u=u)
        print(f'demo: {runs[-1].label}: {len(t)} cycles recorded', flush=True)

    speed = float(shared['path_speed'])
    ended = {}

    def path_done(recorder, t0):
        """Two simulated seconds after the path's status became final."""
        status = list(recorder.statuses.values())[-1]
        if status in ENDED and 'at' not in ended:
            ended.update(at=recorder.latest_truth(), status=status)
        return 'at' in ended and recorder.latest_truth() >= ended['at'] + 2e9
    recorder = drive_once(options, config, 'path', {},
                          lambda node, executor: send_path(node, executor, options.path,
                                                           'odom', timeout=20.0),
                          path_done)
    if ended['status'] != ENDED[0]:
        raise RuntimeError(f'the path ended with status {ended["status"]}, not SUCCEEDED')
    t, pose, steer, drive, u = recorder.series(geometry, True)
    kp = float(shared['tracking_kp'])
    waypoints = np.vstack([pose[:1], np.array(options.path, dtype=float)])
    path_run = mf.PathRun(f'path at {1e3 * speed:.1f} mm/s', t, pose, drive, waypoints, speed,
                          corner_margin=speed ** 2 / (2.0 * geometry.wheel_radius * a_max)
                          + 2.0 * speed / kp)
    np.savez(output / 'path.npz', t=t, pose=pose, steer=steer, drive=drive, u=u)

    figures = write_figures(runs[0], output)
    figures.append(mf.write_goal_comparison(runs, a_max, bound, output / 'goals.png'))
    figures.append(mf.write_path_figure(path_run, output / 'path.png'))
    paper_table = write_table(runs[:1], output / 'paper_run.md')
    text = (f'Goal ({goal.x:g}, {goal.y:g}, {goal.theta:g}) from the origin through the nodes '
            f'(default lags); time-optimal bound of the line under Psi_max = '
            f'{geometry.max_wheel_speed:g} rad/s and max_wheel_acceleration = {a_max:g} '
            f'rad/s^2: {bound:.3f} s (1.2 x = {1.2 * bound:.3f} s)\n\n'
            + mf.markdown_table([mf.goal_row(r, bound) for r in runs])
            + f'\nPath at {1e3 * speed:.1f} mm/s through {options.path}; its straight parts '
            f'begin {1e3 * path_run.corner_margin:.0f} mm from a corner:\n\n'
            + mf.markdown_table([mf.path_row(path_run)])
            + f'\nThe paper run, figures 5-9 (k_p = {runs[0].kp:g} 1/s):\n\n' + paper_table)
    (output / 'summary.md').write_text(text)
    print(text)
    print(f'tau = {summary_row(runs[0])["tau (s)"]:.3f} s (paper run); wrote '
          + ', '.join(str(p) for p in figures) + f', {output / "summary.md"}')
    return 0


def _geometry_from(shared: dict):
    """Return the geometry of the parameter file's shared section, as the nodes read it."""
    from swerve_icr_ros.core.kinematics import SwerveGeometry

    paper = SwerveGeometry.paper_robot()
    return SwerveGeometry.from_lists(
        shared.get('module_names', list(paper.names)),
        shared.get('module_x', paper.positions[:, 0].tolist()),
        shared.get('module_y', paper.positions[:, 1].tolist()),
        shared.get('wheel_radius', paper.wheel_radius),
        shared.get('max_wheel_speed', paper.max_wheel_speed),
        shared.get('master_module', paper.names[paper.master]))


def main(args=None):
    """Run the demo (``args`` without the program name; default sys.argv[1:])."""
    options = parse_arguments(sys.argv[1:] if args is None else args)
    raise SystemExit(run_demo(options))


__all__ = ['main', 'parse_arguments', 'Recorder', 'run_demo']

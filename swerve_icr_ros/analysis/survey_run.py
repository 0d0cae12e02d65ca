"""
``survey``: plan a contamination-safe survey, drive it through the controller, verify it.

``survey [--sim] [--output DIR] [--params-file F] [--ros-args ...]``. The node
``swerve_survey`` reads the geometry and the survey parameters (:class:`SurveyConfig`) from
the parameter file, waits for the first odometry and plans from that pose
(:func:`~swerve_icr_ros.survey.planner.plan_survey`). Each segment is one nav_msgs/Path on
``follow_path``: ``path_speed`` is set to the segment's speed first (the controller's
``set_parameters`` service), the path's header stamp is fresh and non-zero, and the
segment ends when ``swerve_controller/goal_status`` reports that stamp SUCCEEDED; ABORTED,
CANCELED, or no end within twice the estimated duration + 10 s of the robot's clock (the
odometry stamps) stops the survey: ``swerve_controller/cancel``, the robot brought to rest,
the report says which segment and why (the reason from ``/diagnostics``), exit code 1.

Recorded: the ground truth ``sim/ground_truth`` with ``--sim``, else the odometry. Then
the verifier (:mod:`swerve_icr_ros.survey.verifier`) and the report files
(:mod:`swerve_icr_ros.analysis.survey_report`) in ``--output``; with ``--sim`` the nodes'
logs too. ``--sim`` starts ``sim_hardware`` and ``controller`` (:mod:`sim_session`) in
lockstep, faster than real time, at ``start_pose``, on this process's ``ROS_DOMAIN_ID``
and loopback only. ``--ros-args`` after the options go to every node (e.g. ``-p
area:=[1.0,-0.3,1.4,0.3]``). Exit 0 only for a complete, verified survey.
"""

import argparse
import dataclasses
import os
from pathlib import Path
import sys


def parse_arguments(argv):
    """Return (options, ROS arguments): everything from ``--ros-args`` on goes to ROS."""
    argv = list(argv)
    split = argv.index('--ros-args') if '--ros-args' in argv else len(argv)
    parser = argparse.ArgumentParser(
        prog='survey', description='Survey a floor area: every wheel only on clean or '
        'already surveyed floor; plan, drive through the controller, verify from the run.')
    parser.add_argument('--sim', action='store_true',
                        help='start the simulated robot and the controller (lockstep)')
    parser.add_argument('--output', type=Path, default=Path('out/survey'),
                        help='folder for coverage.png, speed.png, report.md, report.json')
    parser.add_argument('--params-file', type=Path, default=None,
                        help='parameter file (default: the package config/swerve.yaml)')
    return parser.parse_args(argv[:split]), argv[split + 1:]


def run_survey(options, ros_args) -> int:
    """Run the survey; return the exit code (0 complete and verified, 1 otherwise)."""
    if options.sim:
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions
    from std_srvs.srv import Trigger

    from swerve_icr_ros.analysis.sim_session import failed_exits, SimSession
    from swerve_icr_ros.analysis.survey_driver import SurveyDriver, SurveyNode
    from swerve_icr_ros.resources import config_file
    from swerve_icr_ros.survey.planner import plan_survey, SurveyPlanError

    try:
        params = options.params_file or config_file('swerve.yaml')
    except FileNotFoundError as error:
        print(f'survey: {error}', file=sys.stderr)
        return 1
    if not Path(params).is_file():
        print(f'survey: no parameter file at {params}', file=sys.stderr)
        return 1
    output = options.output
    output.mkdir(parents=True, exist_ok=True)
    rclpy.init(args=['--ros-args', '--params-file', str(params), *ros_args],
               signal_handler_options=SignalHandlerOptions.NO)
    node, session, driver, code = None, None, None, 1
    executor = SingleThreadedExecutor()
    try:
        node = SurveyNode('sim/ground_truth' if options.sim else 'odom')
        executor.add_node(node)
        log = node.get_logger()
        config = node.survey
        if options.sim:
            plan_survey(config, node.geometry, node.max_wheel_acceleration)  # refuse early
            start = config.start
            session = SimSession([params], output, {'sim_hardware': {
                'initial_x': start.x, 'initial_y': start.y, 'initial_yaw': start.theta}},
                ros_args)
            session.start()
            log.info(f'started sim_hardware and controller (logs in {output}); '
                     f'ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID", "0")}')
        driver = SurveyDriver(node, executor, session)
        pose = driver.wait_for_odometry()
        plan = plan_survey(dataclasses.replace(config, start_pose=(pose.x, pose.y, pose.theta)),
                           node.geometry, node.max_wheel_acceleration)
        log.info(f'plan from ({pose.x:.3f}, {pose.y:.3f}, {pose.theta:.3f}): '
                 f'{len(plan.segments)} segments, {plan.lane_count} lanes, estimated '
                 f'{plan.estimated_time:.1f} s, efficiency {plan.efficiency:.3f}')
        results = driver.drive(plan)
        exits = failed_exits(session.stop()) if session is not None else []
        code = driver.finish(plan, results, output, exits)
    except SurveyPlanError as error:
        _refused(output, str(error))
        print(f'survey refused: {error}', file=sys.stderr)
    except (RuntimeError, ValueError, TimeoutError, KeyboardInterrupt) as error:
        print(f'survey failed: {str(error) or "interrupted"} (output in {output})',
              file=sys.stderr)
        if driver is not None and session is None:   # a real robot: stop the path
            try:
                driver.call(node.cancel_client, Trigger.Request(), 'cancel')
            except (RuntimeError, KeyboardInterrupt):
                print('survey: cancel got no answer: stop the robot', file=sys.stderr)
    finally:
        if session is not None and session.children:
            for problem in failed_exits(session.stop()):
                print(f'survey: {problem}', file=sys.stderr)
        executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def _refused(output: Path, reason: str) -> None:
    """Write report.md and report.json for a survey that was not planned."""
    import json

    (output / 'report.md').write_text(f'# Survey report\n\nNo survey: {reason}\n')
    (output / 'report.json').write_text(json.dumps({'refused': reason}, indent=2))


def main(args=None):
    """Run ``survey`` (``args`` without the program name; default sys.argv[1:])."""
    options, ros_args = parse_arguments(sys.argv[1:] if args is None else args)
    raise SystemExit(run_survey(options, ros_args))


if __name__ == '__main__':
    main()

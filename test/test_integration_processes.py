"""
The installed console scripts as separate processes, configured by config/swerve.yaml.

As a user would run them: ``sim_hardware`` and ``controller`` with ``--ros-args
--params-file config/swerve.yaml`` (plus a namespace of the test's own), goals given with
``send_goal``; a probe in this process watches the ground truth and the diagnostics.
"""

import signal

from conftest import CONFIG
import numpy as np


def ros_args(namespace, *extra_files):
    """Return the ROS arguments every node of a test gets."""
    args = ['--ros-args', '-r', f'__ns:={namespace}', '--params-file', str(CONFIG)]
    for path in extra_files:
        args += ['--params-file', str(path)]
    return args


def send_goal(processes, namespace, *goal_args):
    """Run send_goal in ``namespace``; return (exit code, output)."""
    child = processes.start('send_goal', *goal_args, '--timeout', '20',
                            '--ros-args', '-r', f'__ns:={namespace}')
    output, _ = child.communicate(timeout=60)
    return child.returncode, output


def test_console_scripts_drive_to_a_goal(processes, probe, spin, namespace, tmp_path):
    """A wrong-frame goal is refused by send_goal; a good one is reached; signals end 0."""
    gains = tmp_path / 'gains.yaml'   # wins over the config's section (later file)
    gains.write_text('/**/swerve_controller:\n  ros__parameters:\n    kp: 2.0\n')
    sim = processes.start('sim_hardware', *ros_args(namespace))
    controller = processes.start('controller', *ros_args(namespace, gains))
    spin(lambda: probe.truth and probe.status('swerve_controller'), 30.0, 'both nodes')
    assert float(probe.status('swerve_controller')['kp']) == 2.0

    code, output = send_goal(processes, namespace, '0.4', '-0.3', '0.5', '--frame', 'map')
    assert code == 1 and "goal frame 'map'" in output
    code, output = send_goal(processes, namespace, '0.4', '-0.3', '0.5')
    assert code == 0, output
    assert 'accepted' in output
    goal = np.array([0.4, -0.3, 0.5])
    spin(lambda: np.abs(probe.truth[-1][1] - goal).max() < 0.01, 30.0, 'arrival')
    spin(lambda: probe.status('swerve_controller')['state'] == 'reached', 30.0, 'reached')

    code, output = processes.stop(sim, signal.SIGINT)
    assert code == 0, output
    code, output = processes.stop(controller, signal.SIGTERM)
    assert code == 0, output
    assert 'goal accepted' in output and 'goal reached' in output


def test_signals_end_each_node_cleanly(processes, probe, spin, namespace):
    """SIGTERM ends the sim and SIGINT the controller, both with exit code 0."""
    sim = processes.start('sim_hardware', *ros_args(namespace))
    controller = processes.start('controller', *ros_args(namespace))
    spin(lambda: probe.status('swerve_sim_hardware') and probe.status('swerve_controller'),
         30.0, 'both nodes')
    code, output = processes.stop(sim, signal.SIGTERM)
    assert code == 0, output
    code, output = processes.stop(controller, signal.SIGINT)
    assert code == 0, output


def test_send_goal_without_controller_times_out(processes, namespace):
    """With no controller, send_goal gives up with exit code 2 and says what to check."""
    code, output = send_goal(processes, namespace, '1', '1', '1', '--timeout', '1')
    assert code == 2
    assert 'nobody subscribes' in output


def test_send_path_follows_a_path_and_names_a_refusal(processes, probe, spin, namespace):
    """send_path --wait exits 0 at the path's end; a path outside the workspace exits 1."""
    sim = processes.start('sim_hardware', *ros_args(namespace))
    controller = processes.start('controller', *ros_args(namespace), '-p', 'path_speed:=0.25')
    spin(lambda: probe.truth and probe.status('swerve_controller'), 30.0, 'both nodes')

    def send_path(*values):
        child = processes.start('send_path', *values, '--timeout', '30', '--wait',
                                '--ros-args', '-r', f'__ns:={namespace}')
        output, _ = child.communicate(timeout=60)
        return child.returncode, output
    code, output = send_path('0.3', '0', '0', '0.3', '0.2', '0')
    assert code == 0, output
    assert 'succeeded' in output
    end = np.array([0.3, 0.2, 0.0])
    spin(lambda: np.abs(probe.truth[-1][1] - end).max() < 0.01, 5.0, 'the ground truth at '
         'the end of the path')   # the probe catches up with what it missed meanwhile
    code, output = send_path('60', '0', '0')
    assert code == 1 and 'workspace' in output, output
    for child, sig in ((sim, signal.SIGINT), (controller, signal.SIGTERM)):
        code, output = processes.stop(child, sig)
        assert code == 0, output

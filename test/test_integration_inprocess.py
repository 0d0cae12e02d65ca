"""
Controller and simulated hardware in one executor with a probe, in simulated time.

The sim runs in lockstep with the controller and stamps everything with its own time
(ticks x dt), so the closed loop and every time measured here are independent of the
machine's load; the real-time factor only makes the run quicker than the wall clock.
"""

import math
import time

from conftest import stamp_seconds
import numpy as np
import pytest

from swerve_icr_ros.core.kinematics import SwerveGeometry
from swerve_icr_ros.nodes.controller_node import ControllerNode
from swerve_icr_ros.nodes.sim_hardware_node import SimHardwareNode

PAPER = SwerveGeometry.paper_robot()
N = PAPER.module_count
GOAL = np.array([1.0, 1.0, 1.0])
IDEAL = {'steer_time_constant': 0.0, 'drive_time_constant': 0.0, 'max_steer_rate': 0.0}
# command_timeout: lockstep waits this long (wall clock) for each answer before it steps.
#: The paper's law exactly (eq. 20-23): no planned reference, no acceleration limit.
PAPER_LAW = {'motion_profile': 'paper', 'max_wheel_acceleration': 1e4}
FAST = {'lockstep': True, 'publish_clock': True, 'real_time_factor': 50.0, 'command_timeout': 1.0}


def start(make_node, probe, spin, sim=None, controller=None):
    """Start the sim and the controller; return them once odometry is answered."""
    sim_node = make_node(SimHardwareNode, **FAST, **(sim or {}))
    controller_node = make_node(ControllerNode, diagnostics_period=0.0, **(controller or {}))
    spin(lambda: probe.truth and probe.status('swerve_controller'), 20.0, 'a running loop')
    return sim_node, controller_node


def accept(probe, spin, goal):
    """Send ``goal``; return the simulated time (s) of the odometry it was applied on."""
    key = probe.send_goal(*goal)
    spin(lambda: probe.goal_result(key) is not None, 20.0, 'the verdict on the goal')
    assert probe.goal_result(key) == 'accepted'
    stamps = [{kv.key: kv.value for kv in s.values} for s in probe.statuses]
    first = min(int(v['odom_stamp'].replace('.', '')) for v in stamps
                if v.get('last_goal_stamp') == key)
    return first // 1_000_000_000 + (first % 1_000_000_000) * 1e-9   # as stamp_seconds


def run_until(probe, spin, t_end):
    """Spin until the ground truth reaches simulated time ``t_end``."""
    spin(lambda: probe.truth[-1][0] >= t_end, 120.0, f'simulated time {t_end:g} s')


def time_constants(probe, t0, start_pose, goal):
    """Return, per state, the time from t0 at which it first covers 63.2 % of its step."""
    t = np.array([s for s, _ in probe.truth])
    pose = np.array([p for _, p in probe.truth])
    keep = t >= t0
    t, pose = t[keep], pose[keep]
    progress = (pose - start_pose) / (goal - start_pose)
    taus = []
    for k in range(3):
        j = int(np.argmax(progress[:, k] >= 1.0 - math.exp(-1.0)))
        assert j > 0, 'never reached 63.2 %'
        p0, p1 = progress[j - 1, k], progress[j, k]
        taus.append(t[j - 1] + (1.0 - math.exp(-1.0) - p0) / (p1 - p0) * (t[j] - t[j - 1]) - t0)
    return np.array(taus), progress


def answers(probe, t0):
    """Return (steer, drive) arrays of the commands that answer odometry from t0 on."""
    truth_stamps = {s for s, _ in probe.truth}
    rows = [(np.array(m.position[:N]), np.array(m.velocity[N:])) for m in probe.commands
            if stamp_seconds(m.header.stamp) in truth_stamps
            and stamp_seconds(m.header.stamp) >= t0]
    return np.array([r[0] for r in rows]), np.array([r[1] for r in rows])


def rigid_residual(steer, drive):
    """
    Return the largest misfit of the wheel vectors against one rigid twist, per command.

    Own least squares: wheel i at (a_i, b_i) moves at (v_x - w b_i, v_y + w a_i) in base_link.
    """
    a, b = PAPER.positions[:, 0], PAPER.positions[:, 1]
    design = np.zeros((2 * N, 3))
    design[0::2, 0], design[0::2, 2] = 1.0, -b
    design[1::2, 1], design[1::2, 2] = 1.0, a
    worst = []
    for phi, psi in zip(steer, drive):
        v = np.empty(2 * N)
        v[0::2] = 0.1 * psi * np.cos(phi)
        v[1::2] = 0.1 * psi * np.sin(phi)
        twist, *_ = np.linalg.lstsq(design, v, rcond=None)
        worst.append(np.max(np.abs(design @ twist - v)))
    return np.array(worst)


def test_paper_goal_with_ideal_actuators(make_node, probe, spin):
    """The paper's run: tau = 1/k_p = 2.12 s, no overshoot, wheels within Psi_max, rigid."""
    start(make_node, probe, spin, sim=IDEAL, controller={'kp': 0.4714, 'auto_gain': False,
                                                         **PAPER_LAW})
    t0 = accept(probe, spin, GOAL)
    run_until(probe, spin, t0 + 13.0)
    taus, progress = time_constants(probe, t0, np.zeros(3), GOAL)
    print(f'\ntau with zero lags: {taus} s')
    assert taus == pytest.approx([2.12] * 3, rel=0.03)
    assert np.all(progress <= 1.0 + 1e-6)
    assert np.abs(probe.truth[-1][1] - GOAL).max() < 0.01
    steer, drive = answers(probe, t0)
    assert len(drive) > 1000
    assert np.all(np.abs(drive) <= PAPER.max_wheel_speed + 1e-9)
    assert np.abs(drive).max() > 0.9 * PAPER.max_wheel_speed   # the bound is nearly used
    assert np.all(rigid_residual(steer, drive) < 1e-9)


def test_paper_goal_with_default_lags(make_node, probe, spin):
    """With steer/drive lags and the steer rate limit the robot still arrives, no overshoot."""
    start(make_node, probe, spin, controller={'kp': 0.4714, 'auto_gain': False,
                                              **PAPER_LAW})
    t0 = accept(probe, spin, GOAL)
    run_until(probe, spin, t0 + 14.0)
    taus, progress = time_constants(probe, t0, np.zeros(3), GOAL)
    print(f'\ntau with default lags: {taus} s')
    assert np.all(progress <= 1.0 + 1e-6)
    assert np.abs(probe.truth[-1][1] - GOAL).max() < 0.01
    assert np.all(taus < 2.12 * 1.1)
    steer, drive = answers(probe, t0)
    assert np.all(np.abs(drive) <= PAPER.max_wheel_speed + 1e-9)
    assert np.all(rigid_residual(steer, drive) < 1e-9)


def test_second_goal_mid_motion_is_followed(make_node, probe, spin):
    """A new goal during the drive is followed from where the robot is, and reached."""
    start(make_node, probe, spin, controller={'kp': 2.0})
    t0 = accept(probe, spin, GOAL)
    run_until(probe, spin, t0 + 1.0)
    second = np.array([-0.5, 0.5, -1.0])
    t1 = accept(probe, spin, second)
    at_switch = dict(probe.truth)[t1]
    assert 0.2 < np.linalg.norm(at_switch[:2]) and np.linalg.norm(at_switch[:2] - 1.0) > 0.1
    run_until(probe, spin, t1 + 10.0)
    assert np.abs(probe.truth[-1][1] - second).max() < 0.01
    steer, drive = answers(probe, t0)
    assert np.all(np.abs(drive) <= PAPER.max_wheel_speed + 1e-9)   # desaturated


def test_watchdog_when_the_sim_dies(make_node, probe, spin, executor):
    """Kill the sim mid-motion: zero drive commands follow within odom_timeout + a period."""
    sim, controller = start(make_node, probe, spin, controller={'odom_timeout': 0.3})
    t0 = accept(probe, spin, GOAL)
    run_until(probe, spin, t0 + 0.5)
    assert np.abs(answers(probe, t0)[1][-1]).max() > 1.0
    executor.remove_node(sim)
    sim.destroy_node()
    killed = time.monotonic()
    count = len(probe.commands)

    def stopped():
        return any(not any(probe.drive_speeds(m)) for m in probe.commands[count:])
    spin(stopped, 5.0, 'zero drive commands')
    # Generous: the timeout, one watchdog period and scheduling slack on a loaded machine.
    assert time.monotonic() - killed <= 0.3 + controller.watchdog_period + 0.5
    stop = next(m for m in probe.commands[count:] if not any(probe.drive_speeds(m)))
    assert all(math.isnan(p) for p in stop.position[:N])
    spin(lambda: probe.status('swerve_controller')['level'] == 1, 5.0, 'WARN diagnostics')

"""
Latency from an odometry message to the module_commands that answers it, through the node.

The controller runs as its own process (the installed ``controller`` console script with
``config/swerve.yaml``), tracking a far goal so that every cycle does the full master-slave
computation. This process publishes odometry at a fixed rate, stamped with the time it is
sent, and matches each command to its odometry by the header stamp the controller copies:
latency = time received - stamp. It includes DDS on loopback both ways and the executors
of both processes. The highest rate is the fastest of a doubling sweep at which at least
99 % of the odometry is answered and the latency does not grow during the window.
"""

import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import threading
import time

import numpy as np

RATES = (50, 100, 200)
SWEEP = (400, 800, 1200, 1600, 2400, 3200)
SECONDS = 3.0
SWEEP_SECONDS = 2.0
NAMESPACE = '/latency_bench'


def _config() -> Path:
    """Return the repository's config/swerve.yaml."""
    return Path(__file__).resolve().parents[1] / 'config' / 'swerve.yaml'


def _controller_command() -> list:
    """Return the command line of the installed controller console script."""
    script = Path(sys.executable).parent / 'controller'
    exe = [str(script)] if script.exists() else [sys.executable, '-m',
                                                 'swerve_icr_ros.nodes.controller_node']
    return exe + ['--ros-args', '-r', f'__ns:={NAMESPACE}', '--params-file', str(_config())]


class _Probe:
    """Publishes odometry, records when each answer arrives."""

    def __init__(self, node):
        """Advertise odom and goal_pose, subscribe module_commands."""
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Odometry
        from sensor_msgs.msg import JointState

        from swerve_icr_ros.nodes.ros_common import stamp_ns

        self._stamp_ns = stamp_ns
        self.node = node
        self.odom_pub = node.create_publisher(Odometry, 'odom', 100)
        self.goal_pub = node.create_publisher(PoseStamped, 'goal_pose', 10)
        self.answers = {}
        self.driving = False
        self.lock = threading.Lock()
        node.create_subscription(JointState, 'module_commands', self._on_command, 1000)

    def _on_command(self, msg) -> None:
        """Record the arrival time of a command by the stamp it answers, and if it drives."""
        now = time.time_ns()
        with self.lock:
            self.answers[self._stamp_ns(msg.header.stamp)] = now
            self.driving = any(v != 0.0 for v in msg.velocity if v == v)

    def publish_odometry(self) -> int:
        """Publish odometry at the origin stamped now; return the stamp in ns."""
        from builtin_interfaces.msg import Time

        from swerve_icr_ros.core.se2 import Pose2D
        from swerve_icr_ros.nodes.ros_common import odometry_message

        now = time.time_ns()
        stamp = Time(sec=now // 1_000_000_000, nanosec=now % 1_000_000_000)
        self.odom_pub.publish(odometry_message(stamp, Pose2D(0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                               'odom', 'base_link'))
        return now


def _measure(probe: _Probe, rate: float, seconds: float) -> dict:
    """Publish odometry at ``rate`` for ``seconds``; return the latency statistics."""
    sent = []
    period = 1.0 / rate
    start = time.perf_counter()
    k = 0
    while True:
        target = start + k * period
        now = time.perf_counter()
        if target - start >= seconds:
            break
        if target > now:
            time.sleep(target - now)
        sent.append(probe.publish_odometry())
        k += 1
    deadline = time.monotonic() + 1.0   # let the last answers arrive
    while time.monotonic() < deadline:
        with probe.lock:
            if all(s in probe.answers for s in sent[-5:]):
                break
        time.sleep(0.01)
    with probe.lock:
        latencies = np.array([probe.answers[s] - s for s in sent if s in probe.answers]) * 1e-6
    half = len(latencies) // 2
    return {
        'rate': rate, 'sent_rate': len(sent) / (time.perf_counter() - start),
        'answered': len(latencies) / max(len(sent), 1),
        'p50': float(np.percentile(latencies, 50)) if len(latencies) else float('nan'),
        'p99': float(np.percentile(latencies, 99)) if len(latencies) else float('nan'),
        'first_half_p50': float(np.median(latencies[:half])) if half else float('nan'),
        'last_half_p50': float(np.median(latencies[half:])) if half else float('nan'),
    }


def _keeps_up(result: dict) -> bool:
    """Return True when nearly all odometry was answered and the latency did not grow."""
    return (result['answered'] >= 0.99
            and result['last_half_p50'] <= 2.0 * result['first_half_p50'] + 2.0)


def run() -> str:
    """Run the benchmark and return the table (latencies in ms)."""
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    domain = int(os.environ.setdefault('ROS_DOMAIN_ID', '63'))
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from swerve_icr_ros.nodes.send_goal import goal_message

    child = subprocess.Popen(_controller_command(), stdout=subprocess.DEVNULL,
                             stderr=subprocess.STDOUT, env=dict(os.environ))
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    node = Node('latency_probe', namespace=NAMESPACE, context=context)
    probe = _Probe(node)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        deadline = time.monotonic() + 30.0
        goal_sent = -math.inf
        while not probe.driving:   # the controller is up, has odometry, tracks the goal
            if child.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError('the controller did not drive to the goal within 30 s')
            probe.publish_odometry()
            # A goal needs valid odometry first; far, inside the workspace. Sent again only
            # after a while: every new goal restarts its planned reference from rest.
            if probe.answers and time.monotonic() - goal_sent > 5.0:
                probe.goal_pub.publish(goal_message(40.0, 40.0, 3.0, 'odom',
                                                    node.get_clock().now().to_msg()))
                goal_sent = time.monotonic()
            time.sleep(0.01)
        # One discarded second first: the controller's first tracking cycles (imports,
        # caches, DDS matching of the answer) are not the steady state being measured.
        _measure(probe, 100.0, 1.0)
        results = [_measure(probe, rate, SECONDS) for rate in RATES]
        highest = None
        for rate in SWEEP:
            result = _measure(probe, rate, SWEEP_SECONDS)
            results.append(result)
            if not _keeps_up(result):
                break
            highest = result
    finally:
        child.send_signal(signal.SIGINT)
        try:
            child.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()
        spinner.join(timeout=5.0)
    lines = ['odometry -> module_commands through the controller node (own process, DDS on '
             'loopback)', '',
             '| odom rate (Hz) | sent (Hz) | answered | p50 (ms) | p99 (ms) | keeps up |',
             '|---|---|---|---|---|---|']
    for r in results:
        lines.append(f'| {r["rate"]} | {r["sent_rate"]:.0f} | {100 * r["answered"]:.1f} % | '
                     f'{r["p50"]:.2f} | {r["p99"]:.2f} | {"yes" if _keeps_up(r) else "no"} |')
    lines.append('')
    if highest is None:
        lines.append(f'highest rate answered without falling behind: below {SWEEP[0]} Hz')
    else:
        lines.append(f'highest rate answered without falling behind: {highest["rate"]} Hz '
                     f'(sent {highest["sent_rate"]:.0f} Hz; sweep {", ".join(map(str, SWEEP))})')
    return '\n'.join(lines)


if __name__ == '__main__':
    print(run())

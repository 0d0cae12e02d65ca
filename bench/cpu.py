"""
CPU of the nodes against the least rclpy can do the same job with, measured side by side.

1. The controller (the installed ``controller`` with ``config/swerve.yaml``, tracking a far
   goal, so every cycle does the full master-slave computation) and a minimal rclpy node
   that answers odometry with a JointState of the same size (2n joints, position and
   velocity, the stamp copied) both answer the odometry this process publishes at 100 Hz.
2. The simulated hardware (``sim_hardware``) at its ``update_rate``, and a minimal rclpy
   node publishing what the sim publishes each cycle (joint_states, odom, sim/ground_truth,
   /tf) from a timer at that rate.

The two nodes of a pair run at the same time, each its own process (LOCALHOST discovery,
this process's domain, a namespace each), so both see the same load; CPU is the change of
utime + stime in /proc/<pid>/stat over the same window after a warm-up, in % of one core.
The ratios are what to compare: the machine is shared. Then the controller runs once more
under cProfile (on its main thread's CPU time) and the report says where its time goes.
"""

import math
import os
from pathlib import Path
import pstats
import signal
import subprocess
import sys
import tempfile
import threading
import time

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config' / 'swerve.yaml'
ODOM_RATE = 100.0
WARM_UP = 2.0
WINDOW = 6.0
MODULES = ('rear_left', 'front_left', 'front_right', 'rear_right')
GOAL = (40.0, 40.0, 3.0)   # far, inside the controller's default workspace


def cpu_seconds(pid: int) -> float:
    """Return utime + stime of process ``pid`` in seconds (/proc/<pid>/stat, fields 14-15)."""
    with open(f'/proc/{pid}/stat') as stat:
        fields = stat.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _node_args(namespace: str) -> list:
    """Return the ROS arguments: the parameter file and a namespace of its own."""
    return ['--ros-args', '-r', f'__ns:={namespace}', '--params-file', str(CONFIG)]


def _installed(script: str, namespace: str) -> list:
    """Return the command of this venv's console script ``script`` in ``namespace``."""
    return [str(Path(sys.executable).parent / script)] + _node_args(namespace)


def _here(*args: str) -> list:
    """Return the command running this file's ``__main__`` with ``args``."""
    return [sys.executable, '-m', 'bench.cpu', *args]


class _Bench:
    """This process's nodes: publish odometry and goals, count what the children send."""

    def __init__(self, domain: int):
        """Start a private context and a spinning executor."""
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.counts = {}
        self._spinner = threading.Thread(target=self.executor.spin, daemon=True)
        self._spinner.start()

    def node(self, namespace: str, counted):
        """Return a node in ``namespace`` that counts ``counted`` = (type, topic) messages."""
        from rclpy.node import Node
        node = Node('cpu_bench', namespace=namespace, context=self.context)
        self.counts[namespace] = self.counts[namespace + ' moving'] = 0

        def on_message(msg):
            self.counts[namespace] += 1
            if _drive_moving(msg):
                self.counts[namespace + ' moving'] += 1
        node.create_subscription(*counted, on_message, 100)
        self.executor.add_node(node)
        return node

    def close(self) -> None:
        """Shut the executor and context down."""
        for node in self.executor.get_nodes():
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown()
        self.context.try_shutdown()
        self._spinner.join(timeout=5.0)


def _drive_moving(msg) -> bool:
    """Return True for a JointState with a non-zero finite drive velocity."""
    return any(abs(v) > 1e-9 for n, v in zip(getattr(msg, 'name', ()),
                                             getattr(msg, 'velocity', ()))
               if n.endswith('_drive_joint') and math.isfinite(v))


def _odometry_loop(nodes: list, stop: threading.Event) -> None:
    """Publish odometry at the origin to every node's ``odom`` at ODOM_RATE, goals at 1 Hz."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Odometry

    from swerve_icr_ros.core.se2 import Pose2D
    from swerve_icr_ros.nodes.ros_common import odometry_message
    from swerve_icr_ros.nodes.send_goal import goal_message
    publishers = [(n, n.create_publisher(Odometry, 'odom', 100),
                   n.create_publisher(PoseStamped, 'goal_pose', 10)) for n in nodes]
    start, k = time.perf_counter(), 0
    while not stop.is_set():
        delay = start + k / ODOM_RATE - time.perf_counter()
        if delay > 0.0:
            time.sleep(delay)
        for node, odom, goal in publishers:
            stamp = node.get_clock().now().to_msg()
            if k % int(ODOM_RATE) == 0:
                goal.publish(goal_message(*GOAL, 'odom', stamp))
            odom.publish(odometry_message(stamp, Pose2D(0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                          'odom', 'base_link'))
        k += 1


def _stop(child: subprocess.Popen) -> None:
    """End a child with SIGINT (its clean shutdown), kill it if it hangs."""
    if child.poll() is None:
        child.send_signal(signal.SIGINT)
    try:
        child.wait(timeout=15.0)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()


def _side_by_side(bench: _Bench, runs: dict, counted, feed: bool) -> dict:
    """
    Run ``runs`` = {namespace: command} at once; return {namespace: (CPU %, Hz, moving Hz)}.

    With ``feed``, this process publishes odometry (and a far goal) to each of them.
    """
    nodes = [bench.node(namespace, counted) for namespace in runs]
    stop = threading.Event()
    feeder = threading.Thread(target=_odometry_loop, args=(nodes, stop), daemon=True)
    if feed:
        feeder.start()
    env = dict(os.environ, PYTHONUNBUFFERED='1')
    children = {ns: subprocess.Popen(command, cwd=REPO, env=env, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.STDOUT)
                for ns, command in runs.items()}
    try:
        deadline = time.monotonic() + 30.0
        while not all(bench.counts[ns] for ns in runs):   # each started and sending
            if time.monotonic() > deadline or any(c.poll() is not None
                                                  for c in children.values()):
                raise RuntimeError(f'not every one of {list(runs)} sent within 30 s')
            time.sleep(0.05)
        time.sleep(WARM_UP)
        counts0, wall0 = dict(bench.counts), time.monotonic()
        cpu0 = {ns: cpu_seconds(c.pid) for ns, c in children.items()}
        time.sleep(WINDOW)
        cpu1 = {ns: cpu_seconds(c.pid) for ns, c in children.items()}
        window = time.monotonic() - wall0
        counts1 = dict(bench.counts)
    finally:
        stop.set()
        for child in children.values():
            _stop(child)
        if feed:
            feeder.join(timeout=5.0)
        for node in nodes:
            bench.executor.remove_node(node)
            node.destroy_node()
    return {ns: (100.0 * (cpu1[ns] - cpu0[ns]) / window,
                 (counts1[ns] - counts0[ns]) / window,
                 (counts1[ns + ' moving'] - counts0[ns + ' moving']) / window) for ns in runs}


#: Profile categories: the first whose keys occur in 'file:function' takes the time.
RULES = (('start-up (imports, node creation)', ('<frozen', '__init__.py:<module>', '_imp.')),
         ('diagnostics', ('diagnostic',)),
         ('parameter handling', ('parameter',)),
         ('message construction/conversion', ('/msg/_', 'ros_common.py')),
         ('rcl calls (wait, take, publish)', ('_rclpy_pybind11',)),
         ('executor and rclpy (Python)', ('rclpy/',)),
         ('controller computation', ('swerve_icr_ros/core/', 'swerve_icr_ros/motion/')),
         ('controller node', ('swerve_icr_ros/nodes/',)))


def _attribute(stats: dict, key, seconds: float, shares: dict, depth: int = 0) -> None:
    """
    Add ``seconds`` of function ``key``'s own time to its category in ``shares``.

    A function no rule names (a built-in, the standard library) passes its time up to its
    callers, in proportion to the time each call site spent in it, so getattr inside a
    message setter counts as message construction and inside the executor as executor.
    """
    where = f'{key[0]}:{key[2]}'
    category = next((name for name, keys in RULES if any(k in where for k in keys)), None)
    callers = stats[key][4]
    spent = sum(edge[2] for edge in callers.values())
    if category is None and depth < 8 and seconds > 1e-7 and spent > 0.0:
        for caller, edge in callers.items():
            _attribute(stats, caller, seconds * edge[2] / spent, shares, depth + 1)
        return
    shares[category or 'other'] = shares.get(category or 'other', 0.0) + seconds


def _profile_report(out: str) -> list:
    """Return the report's lines for the cProfile dump ``out`` (and its ``.cpu`` file)."""
    stats = pstats.Stats(out).stats
    shares = {}
    for key, row in stats.items():
        _attribute(stats, key, row[2], shares)
    total = sum(shares.values())
    top = sorted(((row[2], row[1], row[3], f'{Path(key[0]).name}:{key[2]}')
                  for key, row in stats.items()), reverse=True)[:12]
    process = float(Path(out + '.cpu').read_text())
    lines = ['', f'Controller under cProfile, the whole run: its main thread (Python, rclpy, '
             f'the rcl calls) used {total:.2f} s of CPU, the whole process {process:.2f} s (the '
             'rest is in the FastDDS threads). cProfile slows Python code: read the shares.', '',
             "| where the main thread's time goes | share |", '|---|---|']
    ranked = sorted(shares.items(), key=lambda kv: -kv[1])
    lines += [f'| {k} | {100 * v / total:.0f} % |' for k, v in ranked]
    lines += ['', '| function | own s | calls | cumulative s |', '|---|---|---|---|']
    lines += [f'| {name} | {own:.3f} | {calls} | {cum:.3f} |' for own, calls, cum, name in top]
    return lines


def _profiled_controller(namespace: str, out: str) -> None:
    """Run the controller node under cProfile on its main thread's CPU time; dump to out."""
    import cProfile
    from swerve_icr_ros.nodes import controller_node
    sys.argv = ['controller'] + _node_args(namespace)
    profiler = cProfile.Profile(time.thread_time)
    try:
        profiler.runcall(controller_node.main)
    except SystemExit:
        pass
    finally:
        profiler.dump_stats(out)
        Path(out + '.cpu').write_text(f'{cpu_seconds(os.getpid())}\n')


def run() -> str:
    """Run the benchmark and return its report."""
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    domain = int(os.environ.setdefault('ROS_DOMAIN_ID', '63'))
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    import yaml

    from swerve_icr_ros.core.parameters import parameter_defaults
    from swerve_icr_ros.drive.sim_io import SimConfig
    shared = yaml.safe_load(CONFIG.read_text()).get('/**', {}).get('ros__parameters', {})
    sim_rate = float(shared.get('update_rate', parameter_defaults(SimConfig)['update_rate']))
    commands = (JointState, 'module_commands')
    bench = _Bench(domain)
    try:
        control = _side_by_side(bench, {'/cpu_ctl': _installed('controller', '/cpu_ctl'),
                                        '/cpu_resp': _here('responder', '/cpu_resp')},
                                commands, feed=True)
        entities = _side_by_side(bench, {'/cpu_wide': _here('wide', '/cpu_wide'),
                                         '/cpu_quiet': _here('wide_quiet', '/cpu_quiet')},
                                 commands, feed=True)
        simulation = _side_by_side(
            bench, {'/cpu_sim': _installed('sim_hardware', '/cpu_sim'),
                    '/cpu_pub': _here('publisher', '/cpu_pub', str(sim_rate))},
            (Odometry, 'odom'), feed=False)
        with tempfile.TemporaryDirectory() as tmp:
            out = os.path.join(tmp, 'controller.prof')
            _side_by_side(bench, {'/cpu_prof': _here('profile', '/cpu_prof', out)}, commands,
                          feed=True)
            profile = _profile_report(out)
    finally:
        bench.close()

    def row(what, mine, minimal, reference):
        (a, rate_a, moving), (b, rate_b, _) = mine, minimal
        sent = f'{rate_a:.0f}' + (f' ({moving:.0f} moving)' if moving else '')
        return (f'| {what} | {a:.1f} | {sent} | {reference} | {b:.1f} | {rate_b:.0f} '
                f'| {a / b:.2f} |')
    return '\n'.join([
        f'CPU in % of one core over {WINDOW:.0f} s after {WARM_UP:.0f} s warm-up; the two '
        f'nodes of a row run at the same time, each its own process ({os.cpu_count()} cores)',
        '', '| node | CPU (%) | sent (Hz) | minimal rclpy node | its CPU (%) | its rate (Hz) '
        '| ratio |', '|---|---|---|---|---|---|---|',
        row(f'controller, odometry at {ODOM_RATE:.0f} Hz', control['/cpu_ctl'],
            control['/cpu_resp'], 'odom -> same-size JointState'),
        row(f'sim_hardware at {sim_rate:.0f} Hz', simulation['/cpu_sim'],
            simulation['/cpu_pub'], 'timer: joint_states, 2 Odometry, /tf'),
        row("responder + the controller's idle entities", entities['/cpu_wide'],
            entities['/cpu_quiet'], 'the same, no QoS event handlers'),
    ] + profile)


def _add_controller_entities(node, default_callbacks: bool) -> None:
    """
    Give ``node`` as many entities as the controller has beyond the responder's, idle.

    6 more publishers, 2 more subscriptions and 3 timers; with ``default_callbacks`` each
    publisher and subscription also carries rclpy's default QoS event handlers (waitables
    that the executor adds to every wait), as the controller's do.
    """
    from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
    from std_msgs.msg import String
    publish = {'event_callbacks': PublisherEventCallbacks(use_default_callbacks=False)}
    subscribe = {'event_callbacks': SubscriptionEventCallbacks(use_default_callbacks=False)}
    publish, subscribe = ({}, {}) if default_callbacks else (publish, subscribe)
    for i in range(6):
        node.create_publisher(String, f'idle_out_{i}', 10, **publish)
    for i in range(2):
        node.create_subscription(String, f'idle_in_{i}', lambda msg: None, 10, **subscribe)
    for period in (0.05, 0.1, 1.0):
        node.create_timer(period, lambda: None)


def _minimal(kind: str, namespace: str, rate: float = 100.0) -> None:
    """
    Run a minimal rclpy node of ``kind`` until SIGINT.

    ``responder``, ``publisher``, or ``wide`` and ``wide_quiet``: the responder with the
    controller's entity count, with and without the default QoS event handlers.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from geometry_msgs.msg import TransformStamped
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    from tf2_msgs.msg import TFMessage
    rclpy.init()
    node = Node(f'minimal_{kind}', namespace=namespace)
    names = [f'{m}_steer_joint' for m in MODULES] + [f'{m}_drive_joint' for m in MODULES]
    n = len(MODULES)
    if kind == 'publisher':
        joints = node.create_publisher(JointState, 'joint_states', 10)
        odom = node.create_publisher(Odometry, 'odom', 10)
        truth = node.create_publisher(Odometry, 'sim/ground_truth', 10)
        tf = node.create_publisher(TFMessage, '/tf', 100)

        def tick():
            stamp = node.get_clock().now().to_msg()
            msg = JointState(name=names, position=[0.0] * 2 * n, velocity=[0.0] * 2 * n)
            msg.header.stamp = stamp
            joints.publish(msg)
            for publisher in (odom, truth):
                o = Odometry(child_frame_id='base_link')
                o.header.stamp, o.header.frame_id = stamp, 'odom'
                publisher.publish(o)
            t = TransformStamped(child_frame_id='base_link')
            t.header.stamp, t.header.frame_id = stamp, 'odom'
            tf.publish(TFMessage(transforms=[t]))
        node.create_timer(1.0 / rate, tick)
    else:
        answers = node.create_publisher(JointState, 'module_commands', 10)

        def answer(odometry):
            msg = JointState(name=names, position=[0.0] * n + [math.nan] * n,
                             velocity=[math.nan] * n + [0.0] * n)
            msg.header.stamp = odometry.header.stamp
            answers.publish(msg)
        node.create_subscription(Odometry, 'odom', answer, 10)
        if kind.startswith('wide'):
            _add_controller_entities(node, default_callbacks=kind == 'wide')
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    if len(sys.argv) > 3 and sys.argv[1] == 'profile':   # profile NS OUT
        _profiled_controller(sys.argv[2], sys.argv[3])
    elif len(sys.argv) > 2:   # a minimal node: KIND NS [RATE]
        _minimal(sys.argv[1], sys.argv[2], *map(float, sys.argv[3:]))
    else:
        print(run())

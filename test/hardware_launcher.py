"""
The swerve_hardware console script beside its emulated SPARKs, in one process.

The shutdown test runs this file as a child process (a python-can virtual bus does not cross
processes): ``python hardware_launcher.py CHANNEL PARAMS_FILE``. It emulates the paper robot's
eight SPARKs on the virtual CAN channel CHANNEL, runs the node's ``main()`` with PARAMS_FILE
and the parameters that reach the emulator (started enabled), and prints ``RUNNING`` once
every SPARK is enabled and has a setpoint (the node's timer sends them: the node spins).
When ``main()`` returns (the test signals the process) it waits up to 1 s for every SPARK
to disable, prints ``STATES {json}`` (``disabled_after`` s since main() returned, ``enabled``
per CAN id 1..8, ``drive_setpoints``) and exits with main()'s exit code.
"""

import json
import sys
import threading
import time

from can_rig import CanRig, DRIVE_IDS
from conftest import wait_until

from swerve_icr_ros.nodes.hardware_node import main

NODE = 'swerve_hardware'  # parameters given node-specific, as the file's section is
DEVICE_IDS = range(1, 9)


def ros_arguments(params_file: str, settings: dict) -> list:
    """Return the node's arguments: the parameter file, then ``settings`` as ``-p``."""
    arguments = ['--ros-args', '--params-file', params_file]
    for name, value in settings.items():
        text = str(value).lower() if isinstance(value, bool) else str(value)
        arguments += ['-p', f'{NODE}:{name}:={text}']
    return arguments


def report_running(emulator) -> None:
    """Print RUNNING once every SPARK is enabled under a control mode (give up after 20 s)."""
    def every_spark_driven():
        states = [emulator.state(d) for d in DEVICE_IDS]
        return all(s.enabled and s.control != 'none' for s in states)
    if wait_until(every_spark_driven, 20.0, step=0.01, fail=False):
        print('RUNNING', flush=True)


def run(channel: str, params_file: str) -> int:
    """Run the node against the emulated robot on ``channel``; return main()'s exit code."""
    with CanRig(channel=channel) as rig:
        emulator = rig.emulator
        threading.Thread(target=report_running, args=(emulator,), daemon=True).start()
        try:
            main(ros_arguments(params_file, rig.node_settings()))
            code = 0
        except SystemExit as end:
            code = end.code
        stopped = time.monotonic()
        wait_until(lambda: not any(emulator.state(d).enabled for d in DEVICE_IDS), 1.0,
                   step=0.005, fail=False)
        print('STATES ' + json.dumps({
            'disabled_after': time.monotonic() - stopped,
            'enabled': [emulator.state(d).enabled for d in DEVICE_IDS],
            'drive_setpoints': [emulator.state(d).setpoint for d in DRIVE_IDS]}), flush=True)
    return code


if __name__ == '__main__':
    if len(sys.argv) != 3:
        sys.exit(f'usage: {sys.argv[0]} CHANNEL PARAMS_FILE')
    sys.exit(run(sys.argv[1], sys.argv[2]))

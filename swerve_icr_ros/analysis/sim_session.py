"""
The simulated robot as processes: ``sim_hardware`` and ``controller`` in lockstep.

A :class:`SimSession` starts the two installed console scripts as children on the caller's
ROS domain (``ROS_DOMAIN_ID`` from the environment), loopback only, each with
``--ros-args --params-file <file> ... -p name:=value ...`` and its output in
``<log_dir>/<executable>.log``. :data:`LOCKSTEP` puts the simulation in lockstep with the
controller on its own clock: each tick waits for the command that answers the last
odometry, messages carry the simulated time (ticks x dt), and the tick timer runs
``real_time_factor`` times faster than real time, so the run is as fast as the loop
allows and does not depend on the machine's load. :meth:`SimSession.stop` ends the
children with SIGINT and checks their exit codes (0 is a clean end: the controller's zero
drive was sent).
"""

import math
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time
from typing import Dict, Optional, Sequence

#: Console script -> module, for a source tree without installed scripts.
MODULES = {'sim_hardware': 'swerve_icr_ros.nodes.sim_hardware_node',
           'controller': 'swerve_icr_ros.nodes.controller_node'}

#: The simulation's parameters for a lockstep run on its own clock. command_timeout is how
#: long (wall time) a tick waits for the controller's answer: longer than a reliable DDS
#: sample's repair after a loss on a loaded machine (seen: > 0.5 s), while simulated time
#: stands still, so a late message does not change the motion.
LOCKSTEP = {'lockstep': True, 'publish_clock': True, 'command_timeout': 5.0,
            'real_time_factor': 20.0}

#: The controller's in a lockstep run: its odometry watchdog (wall time) waits longer than
#: the simulation does for a command, so a repaired message is no lost odometry.
CONTROLLER_LOCKSTEP = {'odom_timeout': 10.0}


def executable(name: str) -> list:
    """
    Return the command that runs console script ``name``.

    Beside the running script, then beside the interpreter (a virtual environment), then
    on PATH; else ``python -m <module>`` from :data:`MODULES`.
    """
    for directory in (Path(sys.argv[0]).resolve().parent, Path(sys.executable).parent):
        candidate = directory / name
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return [str(candidate)]
    found = shutil.which(name)
    if found:
        return [found]
    return [sys.executable, '-m', MODULES[name]]


def parameter_argument(name: str, value) -> str:
    """Return ``name:=value`` for ``-p`` (YAML: true/false, floats exact, lists)."""
    if isinstance(value, bool):
        text = 'true' if value else 'false'
    elif isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f'parameter {name} must be finite, got {value}')
        text = repr(value)
    elif isinstance(value, (list, tuple)):
        text = '[' + ','.join(parameter_argument('', v)[2:] for v in value) + ']'
    else:
        text = str(value)
    return f'{name}:={text}'


class SimSession:
    """
    ``sim_hardware`` and ``controller`` as child processes; a context manager.

    ``params_files`` go to both, in order (a later file wins); ``overrides`` maps an
    executable name to {parameter: value} given with ``-p`` (these win over the files);
    the simulation gets :data:`LOCKSTEP` and the controller :data:`CONTROLLER_LOCKSTEP`
    first, so an override can change them;
    ``ros_args`` (e.g. ``['-r', '__ns:=/robot']``) go to both.
    """

    NAMES = ('sim_hardware', 'controller')

    def __init__(self, params_files: Sequence[Path], log_dir: Path,
                 overrides: Optional[Dict[str, dict]] = None, ros_args: Sequence[str] = ()):
        """Remember what to start; nothing runs before :meth:`start`."""
        self.params_files = [Path(p) for p in params_files]
        self.log_dir = Path(log_dir)
        self.overrides = {'sim_hardware': dict(LOCKSTEP),
                          'controller': dict(CONTROLLER_LOCKSTEP)}
        for name, values in (overrides or {}).items():
            if name not in self.overrides:
                raise ValueError(f'unknown executable {name!r}; expected one of {self.NAMES}')
            self.overrides[name].update(values)
        self.ros_args = list(ros_args)
        self.children: Dict[str, subprocess.Popen] = {}

    def command(self, name: str) -> list:
        """Return the full command line of child ``name``."""
        args = ['--ros-args']
        for path in self.params_files:
            args += ['--params-file', str(path)]
        args += self.ros_args
        for key, value in self.overrides[name].items():
            args += ['-p', parameter_argument(key, value)]
        return executable(name) + args

    def environment(self) -> dict:
        """Return the children's environment: the caller's domain, discovery on loopback."""
        env = dict(os.environ)
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        env['PYTHONUNBUFFERED'] = '1'
        return env

    def start(self) -> None:
        """Start both children, their output into ``log_dir``; FileNotFoundError if no file."""
        for path in self.params_files:
            if not path.is_file():
                raise FileNotFoundError(f'no parameter file at {path}')
        self.log_dir.mkdir(parents=True, exist_ok=True)
        env = self.environment()
        for name in self.NAMES:
            with open(self.log_dir / f'{name}.log', 'w') as log_file:
                self.children[name] = subprocess.Popen(
                    self.command(name), stdout=log_file, stderr=subprocess.STDOUT, env=env)

    def check(self) -> None:
        """Raise RuntimeError naming a child that has exited (the log file says why)."""
        for name, child in self.children.items():
            if child.poll() is not None:
                raise RuntimeError(f'{name} exited with code {child.returncode} '
                                   f'(see {self.log_dir / (name + ".log")})')

    def stop(self, timeout: float = 10.0) -> Dict[str, int]:
        """
        End every child with SIGINT; return {name: exit code}.

        A child that does not end within ``timeout`` s is killed (its code is then
        negative). Calling it again returns {}.
        """
        for child in self.children.values():
            if child.poll() is None:
                child.send_signal(signal.SIGINT)
        codes = {}
        deadline = time.monotonic() + timeout
        for name, child in self.children.items():
            try:
                child.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                child.kill()
                child.wait()
            codes[name] = child.returncode
        self.children = {}
        return codes

    def __enter__(self) -> 'SimSession':
        """Start the children."""
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        """Stop whatever still runs."""
        self.stop()


def failed_exits(codes: Dict[str, int]) -> list:
    """Return one sentence per child that did not end with code 0 ([] when all did)."""
    killed = ' (killed: no end on SIGINT)'
    return [f'{name} ended with code {code}' + (killed if code < 0 else '')
            for name, code in codes.items() if code != 0]

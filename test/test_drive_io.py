"""Tests of the IO interface's shared pieces: the command watchdog."""

import math

import pytest

from swerve_icr_ros.drive.interface import ModuleTarget
from swerve_icr_ros.drive.loop import CommandWatchdog

MS = 1_000_000  # ns


def test_no_command_yet_means_stopped_and_no_edge():
    """Before any command: zero drive, steer held, and no 'stale' edge to log."""
    watchdog = CommandWatchdog(3, timeout=0.2)
    targets, change = watchdog.targets(0)
    assert change is None and not watchdog.fresh
    assert all(t.drive_velocity == 0.0 and math.isnan(t.steer_angle) for t in targets)
    assert len(targets) == 3


def test_fresh_until_the_timeout_then_stop_once():
    """Targets pass while younger than the timeout; one 'stale' edge, then stop targets."""
    watchdog = CommandWatchdog(2, timeout=0.2)
    command = [ModuleTarget(0.5, 3.0), ModuleTarget(-0.5, -3.0)]
    watchdog.store(command, 1000 * MS)
    assert watchdog.targets(1000 * MS) == (command, 'fresh')
    assert watchdog.targets(1200 * MS) == (command, None)
    targets, change = watchdog.targets(1201 * MS)
    assert change == 'stale'
    assert [t.drive_velocity for t in targets] == [0.0, 0.0]
    assert all(math.isnan(t.steer_angle) for t in targets)
    assert watchdog.targets(1300 * MS)[1] is None
    watchdog.store(command, 1400 * MS)
    assert watchdog.targets(1400 * MS) == (command, 'fresh')


def test_wrong_module_count_and_timeout_are_refused():
    """A command for the wrong number of modules, or a zero timeout, is an error."""
    with pytest.raises(ValueError, match='expected 4 targets'):
        CommandWatchdog(4, 0.2).store([ModuleTarget.stop()] * 3, 0)
    with pytest.raises(ValueError, match='timeout'):
        CommandWatchdog(4, 0.0)

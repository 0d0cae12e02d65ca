"""A signal while the hardware node is still configuring its SPARKs: disabled, exit 0."""

import json
import signal
import subprocess
import sys
import uuid

from conftest import CONFIG
import pytest
from test_hardware_node import LAUNCHER, read_until


@pytest.mark.parametrize('signum', [signal.SIGTERM, signal.SIGINT])
def test_signal_during_start_up_disables_and_exits_zero(domain_env, signum):
    """Signalled during start-up (listening for duplicate ids): no FATAL, every SPARK off."""
    process = subprocess.Popen(
        [sys.executable, str(LAUNCHER), f'startup-{uuid.uuid4().hex}', str(CONFIG)],
        env=domain_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        before = read_until(process, 'starting 8 SPARK MAX', 20.0)
        process.send_signal(signum)
        output, _ = process.communicate(timeout=10)
        output = '\n'.join(before) + '\n' + output
        assert 'RUNNING' not in output   # it was still starting
        assert process.returncode == 0, output
        assert 'FATAL' not in output and 'cannot run' not in output
        states = json.loads(output.split('STATES ', 1)[1].splitlines()[0])
        assert states['enabled'] == [False] * 8
    finally:
        process.kill()
        process.communicate()

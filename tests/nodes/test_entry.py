"""Every node ends with status 0 and no traceback on SIGINT or SIGTERM, one or several, at any moment.

The moments are counted from when the executable has installed its handlers (SIGTERM caught,
in /proc/PID/status), which its console script does before anything heavy is imported: 0 s
lands in the imports of numpy, scipy and rclpy, later ones in rclpy.init, the node's
construction and the run. Before that moment only the interpreter itself is starting
(about 0.1-0.3 s here), and Python's own default handling applies.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest


HANDLERS_TIMEOUT_S = 30.0


def executable(name: str) -> str:
    from ament_index_python.packages import get_package_prefix

    return os.path.join(get_package_prefix('gyrocompass_sim'), 'lib', 'gyrocompass_sim', name)


def catches_sigterm(pid: int) -> bool:
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('SigCgt:'):
            return bool(int(line.split()[1], 16) >> (signal.SIGTERM - 1) & 1)
    return False


@pytest.mark.parametrize(('name', 'sig', 'count', 'after_s'), [
    ('gyrocompass_node', signal.SIGINT, 1, 0.0),
    ('gyrocompass_node', signal.SIGTERM, 3, 0.4),
    ('gyrocompass_node', signal.SIGINT, 2, 2.5),
    ('stability_node', signal.SIGTERM, 1, 0.0),
    ('stability_node', signal.SIGINT, 3, 0.8),
    ('stability_node', signal.SIGTERM, 2, 2.5),
    ('recorder_node', signal.SIGINT, 2, 0.5),
    ('heading_monitor', signal.SIGTERM, 2, 0.5),
])
def test_signals_at_any_moment_end_the_node_cleanly(tmp_path, name, sig, count, after_s):
    proc = subprocess.Popen([executable(name)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            cwd=tmp_path)
    try:
        deadline = time.monotonic() + HANDLERS_TIMEOUT_S
        while not catches_sigterm(proc.pid):
            assert proc.poll() is None and time.monotonic() < deadline, 'the handlers were never installed'
            time.sleep(0.005)
        time.sleep(after_s)
        for _ in range(count):
            proc.send_signal(sig)
            time.sleep(0.05)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert 'Traceback' not in err, err


# An rclpy Task whose __init__ a Stop interrupted lacks _exception, which its __del__ reads.
HALF_BUILT_TASK = '''
import gc, sys
from rclpy.task import Task
from gyrocompass_sim.nodes import entry
entry.install_signal_handlers()
entry.ENDING.signalled = sys.argv[1] == 'signalled'
task = Task.__new__(Task)
del task
gc.collect()
'''


@pytest.mark.parametrize(('state', 'reported'), [('signalled', False), ('running', True)])
def test_a_half_built_rclpy_object_is_silent_only_after_a_stop_signal(state, reported):
    import sys

    result = subprocess.run([sys.executable, '-c', HALF_BUILT_TASK, state], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    assert ("AttributeError: 'Task' object has no attribute '_exception'" in result.stderr) is reported, result.stderr

"""``gyrocompass run`` and ``gyrocompass replay`` ended by SIGTERM or ``kill -9`` leave no process behind.

Each command is started as the leader of a session of its own; every process it starts, and
every process those start, inherits the session however it is reparented (a child of a
process killed with -9 is adopted by init but keeps its session). So once the command has
ended, no process of its session may be left. The commands are signalled while they work: the
batch run in the middle of writing its bag, the replay with its node, its publishers and the
/clock publisher up (its DDS sockets open). Linux only (/proc).
"""

import contextlib
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

from gyrocompass_sim.processes import group_alive

pytestmark = pytest.mark.skipif(not sys.platform.startswith('linux'), reason='/proc is Linux')

LONG = ('/**/gyrocompass_node:\n  ros__parameters:\n    duration_s: 10000000.0\n    publish_rate_hz: 0.2\n'
        '    gyro:\n      initial_azimuth_error_deg: 5.0\n')
SHORT = ('/**/gyrocompass_node:\n  ros__parameters:\n    duration_s: 600.0\n    publish_rate_hz: 1.0\n'
         '    gyro:\n      initial_azimuth_error_deg: 5.0\n')


def in_session(sid: int) -> set:
    """The pids of the live (not zombie) processes of session ``sid``, from /proc."""
    found = set()
    for stat in Path('/proc').glob('[0-9]*/stat'):
        try:
            fields = stat.read_text().rsplit(')', 1)[1].split()
        except OSError:
            continue
        if fields[0] != 'Z' and int(fields[3]) == sid:
            found.add(int(stat.parent.name))
    return found


def has_sockets(pid: int) -> bool:
    """Whether the process has a socket open: a replay has once its node's DDS participant is up."""
    try:
        return any(os.readlink(fd).startswith('socket:') for fd in Path(f'/proc/{pid}/fd').iterdir())
    except OSError:
        return False


def gyrocompass(*argv) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-m', 'gyrocompass_sim', *argv], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)


def wait_for(condition, what: str, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f'{what} within {timeout_s:g} s'
        time.sleep(0.05)


def stop_and_check_session(proc: subprocess.Popen, stop_signal: int) -> int:
    """Signal the command (only it), wait for it, and assert its session is empty; its exit status."""
    try:
        proc.send_signal(stop_signal)
        status = proc.wait(timeout=60)
        deadline = time.monotonic() + 10.0
        while in_session(proc.pid) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not in_session(proc.pid), f'still running after the command ended: {sorted(in_session(proc.pid))}'
        assert not group_alive(proc.pid)
        return status
    finally:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(proc.pid, signal.SIGKILL)  # what a failing run left behind
        proc.kill()
        proc.wait()


# make test keeps kill -9 of the run (its children, if any, would be orphaned); SIGTERM ends it by
# the same StopSignals as in tests/faults/test_batch_stop.py.
STOPS = [pytest.param(signal.SIGTERM, 128 + signal.SIGTERM, marks=pytest.mark.soak), (signal.SIGKILL, -signal.SIGKILL)]


@pytest.mark.parametrize('stop_signal, status', STOPS, ids=['SIGTERM', 'SIGKILL'])
def test_a_stopped_batch_run_leaves_no_process_behind(tmp_path, stop_signal, status):
    (tmp_path / 'long.yaml').write_text(LONG)
    bag = tmp_path / 'run'
    proc = gyrocompass('run', str(tmp_path / 'long.yaml'), '--out', str(bag))
    wait_for(lambda: (bag / 'run_0.mcap').exists() or proc.poll() is not None, 'the run started its bag')
    time.sleep(0.3)  # into the run
    assert proc.poll() is None
    assert stop_and_check_session(proc, stop_signal) == status


@pytest.fixture(scope='module')
def short_bag(tmp_path_factory):
    where = tmp_path_factory.mktemp('replay')
    (where / 'short.yaml').write_text(SHORT)
    made = subprocess.run([sys.executable, '-m', 'gyrocompass_sim', 'run', str(where / 'short.yaml'), '--out',
                           str(where / 'short')], capture_output=True, text=True, timeout=120)
    assert made.returncode == 0, made.stderr
    return where / 'short'


@pytest.mark.parametrize('stop_signal, status', [(signal.SIGTERM, 0), (signal.SIGKILL, -signal.SIGKILL)],
                         ids=['SIGTERM', 'SIGKILL'])
def test_a_stopped_replay_leaves_no_process_behind(short_bag, stop_signal, status):
    proc = gyrocompass('replay', str(short_bag), '--rate', '0.01', '--clock', '--loop')
    wait_for(lambda: has_sockets(proc.pid) or proc.poll() is not None, 'the replay started its node')
    time.sleep(0.3)  # publishing /clock
    assert proc.poll() is None
    assert stop_and_check_session(proc, stop_signal) == status

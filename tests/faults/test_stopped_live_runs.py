"""Live runs stopped by a signal: the recorder finishes the bag, and ``gyrocompass check`` passes on it.

gyrocompass_node runs open-ended (``duration_s: 0``, its default) at 20 Hz on the wall clock
with NMEA at 1 Hz, recorded by recorder_node. The run is stopped after a few seconds in one
of two ways: the recorder alone is stopped while the node publishes on (SIGTERM, as a service
manager stops it), or the node is stopped first and then the recorder (SIGINT, as Ctrl-C at
two terminals). Either way the recorder exits 0 with the bag finished (metadata.yaml), and
every check holds: the re-run ends where the recording ends, and nothing the node would have
published after the stop is counted as lost.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

from gyrocompass_sim.processes import stop_process

REPO = Path(__file__).resolve().parents[2]
LIB = REPO / 'install/gyrocompass_sim/lib/gyrocompass_sim'
RECORD_S = 3.0

pytestmark = pytest.mark.skipif(not (LIB / 'recorder_node').exists(), reason='the colcon workspace is not built')


def record_and_stop(bag: Path, how: str) -> tuple[int, float]:
    """Record a live run into ``bag`` and stop it as ``how`` says; the recorder's exit status and
    how long it took to exit after its signal, s."""
    env = dict(os.environ)  # tests/conftest.py: loopback, a domain of this run's own
    recorder = subprocess.Popen([str(LIB / 'recorder_node'), '--ros-args', '-p', f'output:={bag}'], env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    node = subprocess.Popen([str(LIB / 'gyrocompass_node'), '--ros-args', '--params-file',
                             str(REPO / 'config/default.yaml'), '-p', 'publish_rate_hz:=20.0',
                             '-p', 'real_time_factor:=1.0', '-p', 'epoch_s:=-1.0', '-p', 'duration_s:=0.0',
                             '-p', 'nmea.rate_hz:=1.0', '-p', 'wait_for_subscribers:=1'], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        mcap = bag / f'{bag.name}_0.mcap'
        deadline = time.monotonic() + 60.0
        while not (mcap.exists() and mcap.stat().st_size > 4096) and time.monotonic() < deadline:
            assert recorder.poll() is None, recorder.stderr.read()
            time.sleep(0.05)
        time.sleep(RECORD_S)
        if how == 'recorder SIGTERM':
            signalled = time.monotonic()
            status = stop_process(recorder, signal.SIGTERM)
        else:
            assert stop_process(node, signal.SIGINT) == 0
            time.sleep(0.5)
            signalled = time.monotonic()
            status = stop_process(recorder, signal.SIGINT)
        return status, time.monotonic() - signalled
    finally:
        stop_process(recorder, signal.SIGKILL)
        recorder.stderr.close()
        stop_process(node)


# make test keeps the Ctrl-C case; the recorder's finish on SIGTERM is also in tests/nodes/test_recorder_node.py.
@pytest.mark.parametrize('how', [pytest.param('recorder SIGTERM', marks=pytest.mark.soak),
                                 'node SIGINT, then recorder SIGINT'])
def test_check_passes_on_a_stopped_live_run(tmp_path, how):
    bag = tmp_path / 'stopped'
    status, stop_s = record_and_stop(bag, how)
    assert status == 0
    # The drain takes what had arrived at the signal, then 0.2 s of quiet; a publisher that
    # goes on must not hold the recorder to its 20 s drain limit.
    assert stop_s < 5.0, stop_s
    assert (bag / 'metadata.yaml').exists()
    result = subprocess.run([sys.executable, '-m', 'gyrocompass_sim', 'check', str(bag)], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'OK (structure, reproduction, stability)' in result.stdout

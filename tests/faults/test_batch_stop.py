"""``gyrocompass run`` stopped by SIGINT or SIGTERM: a finished bag of the run up to the stop, which checks.

The batch mode checks for a stop after every chunk of samples it writes (bag.batch.CHUNK_SAMPLES),
never in the middle of a write; it then writes the reports due through the last sample written and
finishes the bag, as if the run had been configured to end there. An exception in the middle of
a run instead leaves the bag clearly unfinished (no footer, no metadata.yaml), which check refuses
and ``check --salvage`` rebuilds: never a bag that looks complete and is not.
"""

import signal
import subprocess
import sys
import time

import pytest

from gyrocompass_sim.bag.batch import CHUNK_SAMPLES, run_to_bag
from gyrocompass_sim.bag.check import run_checks
from gyrocompass_sim.bag.reader import BagReader
from gyrocompass_sim.commands.check import load_checks
from gyrocompass_sim.sim.scenario import scenario_from_parameters
from gyrocompass_sim.sim.simulator import BLOCK_S

VALUES = {'duration_s': 1e6, 'publish_rate_hz': 10.0, 'nmea.rate_hz': 1.0, 'gyro.initial_azimuth_error_deg': 5.0}


def gyrocompass(*argv, timeout_s=120):
    return subprocess.run([sys.executable, '-m', 'gyrocompass_sim', *argv], capture_output=True, text=True,
                          timeout=timeout_s)


def stop_after(chunks: int, then=lambda: True):
    calls = {'n': 0}

    def should_stop():
        calls['n'] += 1
        return calls['n'] >= chunks and then()
    return should_stop


def test_a_stopped_batch_run_is_a_finished_bag_that_checks(tmp_path):
    bag = tmp_path / 'stopped'
    result = run_to_bag(scenario_from_parameters(VALUES), bag, epoch_ns=0, should_stop=stop_after(3))
    # Blocks of BLOCK_S = 60 s, 600 samples at 10 Hz: each is one chunk (CHUNK_SAMPLES = 1024).
    assert result.stopped and result.sample_count == 3 * round(BLOCK_S * 10.0) and BLOCK_S * 10.0 < CHUNK_SAMPLES
    assert (bag / 'metadata.yaml').exists()
    with BagReader(bag) as reader:
        reader.check_data_crcs()
        assert run_checks(reader, load_checks()) == []
        assert reader.metadata.topics and all(
            t.message_count > 0 for t in reader.metadata.topics)


def test_an_exception_mid_run_leaves_the_bag_clearly_unfinished(tmp_path):
    bag = tmp_path / 'interrupted'

    def interrupt():
        raise KeyboardInterrupt  # where Python's own SIGINT handler would raise it

    with pytest.raises(KeyboardInterrupt):
        run_to_bag(scenario_from_parameters(VALUES), bag, epoch_ns=0, should_stop=stop_after(3, interrupt))
    assert sorted(p.name for p in bag.iterdir()) == ['interrupted_0.mcap']  # no metadata.yaml
    refused = gyrocompass('check', str(bag))
    assert refused.returncode == 2 and len(refused.stderr.splitlines()) == 1, refused.stderr
    assert '--salvage' in refused.stderr
    salvaged = gyrocompass('check', '--salvage', str(bag), '--out', str(tmp_path / 'salvaged'), '--only',
                           'structure')
    assert salvaged.returncode == 0, salvaged.stdout + salvaged.stderr


# make test keeps SIGTERM (the signal that left no metadata.yaml); SIGINT takes the same path.
@pytest.mark.parametrize('stop_signal', [pytest.param(signal.SIGINT, marks=pytest.mark.soak), signal.SIGTERM],
                         ids=['SIGINT', 'SIGTERM'])
def test_gyrocompass_run_finishes_the_bag_on_a_signal(tmp_path, stop_signal):
    config = tmp_path / 'long.yaml'
    config.write_text('gyrocompass_node:\n  ros__parameters:\n    duration_s: 10000000.0\n    publish_rate_hz: 0.2\n'
                      '    gyro:\n      initial_azimuth_error_deg: 5.0\n')
    bag = tmp_path / 'run'
    proc = subprocess.Popen([sys.executable, '-m', 'gyrocompass_sim', 'run', str(config), '--out', str(bag)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60.0
        while not (bag / 'run_0.mcap').exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)  # into the run
        proc.send_signal(stop_signal)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
        proc.wait()
    assert proc.returncode == 128 + stop_signal, err
    assert len(err.splitlines()) == 1 and 'finished' in err, err
    checked = gyrocompass('check', str(bag))
    assert checked.returncode == 0, checked.stdout + checked.stderr
    assert 'OK (structure, reproduction, stability)' in checked.stdout

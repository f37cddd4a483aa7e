"""``kill -9`` of recorder_node mid-run, then ``gyrocompass check --salvage``: at most the flush interval lost,
and every check (structure, reproduction, stability) holds on the salvaged bag.

gyrocompass_node runs at 50 Hz on the wall clock (real_time_factor 1, ``epoch_s: -1``), the
recorder records it with ``flush_interval_s`` 1 s (its default); after a few seconds it is
killed with SIGKILL at the worst moment, 0.9 s after a flush: the chunk in progress is almost
a flush interval long. Its log times are receive times on the
system clock, the clock the kill is timed on here.

What the writer promises (gyrocompass_sim.bag.writer): a chunk is ended by the first message
whose log time is a flush interval F or more after the chunk's first message, or by its 200th
message, whichever comes first (and by a 0.1 s timer if messages stop). At the kill at time T,
the chunk in progress started less than F + one sample period before T (else the message
closing it would have come), and the chunk before it ended at most one sample period before
that. So every message received earlier than T - F - 2/rate is in a complete chunk, and
salvage must keep it.

At ``real_time_factor`` 0 the node runs as fast as its subscribers take its messages, and
what a subscriber acknowledges is only in its process: there the promise is about what was
*published*, checked against a witness, a second recorder that is not killed. The node waits
for every recorder to have on disk all but WINDOW_SAMPLES of what it published
(gyrocompass_sim.nodes.written_watermark), so at a kill at T at most WINDOW_SAMPLES +
PACING_SAMPLES samples are lost: every sample the witness holds that is older than that, in
simulated time, than the newest sample published before T is in the salvaged bag. In wall time,
every message published before T - F - SCHEDULING_S is.
"""

import os
from pathlib import Path
import random
import signal
import struct
import subprocess
import sys
import time

import pytest

from gyrocompass_sim.nodes.qos_profiles import PACING_SAMPLES
from gyrocompass_sim.nodes.written_watermark import WINDOW_SAMPLES
from gyrocompass_sim.processes import stop_process

REPO = Path(__file__).resolve().parents[2]
LIB = REPO / 'install/gyrocompass_sim/lib/gyrocompass_sim'
RATE_HZ = 50.0
FLUSH_INTERVAL_S = 1.0
RECORD_S = 3.5  # from the recorder's first write after its header (the node's configuration) to the kill
# The recorder's receive times lag when it is descheduled on a shared 2-core machine: a
# callback that runs late stamps late, and the chunk it closes closes late by as much.
SCHEDULING_S = 0.25
MAIN_TOPICS = ('/gyrocompass/heading', '/gyrocompass/imu', '/gyrocompass/state', '/ship/motion')

pytestmark = pytest.mark.skipif(not (LIB / 'recorder_node').exists(), reason='the colcon workspace is not built')


def gyrocompass(*argv, timeout_s=120):
    return subprocess.run([sys.executable, '-m', 'gyrocompass_sim', *argv], capture_output=True, text=True,
                          timeout=timeout_s)


_first_sizes = {}


def first_size(path: Path) -> int:
    """The size the file had when first seen (the MCAP header)."""
    return _first_sizes.setdefault(path, path.stat().st_size)


def sequence_of(data: bytes) -> int:
    """GyroState/ShipMotion ``sequence``: after the header (stamp, frame_id), aligned to 8 (CDR)."""
    import struct
    (n,) = struct.unpack_from('<I', data, 12)
    return struct.unpack_from('<Q', data, 4 + ((12 + n + 7) // 8) * 8)[0]


@pytest.fixture
def killed_recording(tmp_path):
    bag = tmp_path / 'killed'
    env = dict(os.environ)  # tests/conftest.py: loopback, a domain of this run's own
    recorder = subprocess.Popen([str(LIB / 'recorder_node'), '--ros-args', '-p', f'output:={bag}',
                                 '-p', f'flush_interval_s:={FLUSH_INTERVAL_S}'], env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    node = subprocess.Popen([str(LIB / 'gyrocompass_node'), '--ros-args', '--params-file',
                             str(REPO / 'config/default.yaml'), '-p', f'publish_rate_hz:={RATE_HZ}',
                             '-p', 'real_time_factor:=1.0', '-p', 'epoch_s:=-1.0', '-p', 'duration_s:=120.0',
                             '-p', 'wait_for_subscribers:=1'], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        mcap = bag / 'killed_0.mcap'
        deadline = time.monotonic() + 60.0
        while not (mcap.exists() and mcap.stat().st_size > first_size(mcap)) and time.monotonic() < deadline:
            assert recorder.poll() is None, recorder.stderr.read()
            time.sleep(0.02)
        assert time.monotonic() < deadline, 'the recorder wrote nothing in 60 s'
        time.sleep(RECORD_S)
        # The worst moment: just before the chunk in progress would be flushed, a flush
        # interval after the last flush (seen as the file growing).
        size = mcap.stat().st_size
        while mcap.stat().st_size == size and time.monotonic() < deadline:
            time.sleep(0.005)
        time.sleep(0.9 * FLUSH_INTERVAL_S)
        killed_at_ns = time.time_ns()
        recorder.send_signal(signal.SIGKILL)
        recorder.wait(timeout=10)
    finally:
        stop_process(recorder, signal.SIGKILL)
        recorder.stderr.close()
        stop_process(node)
    return bag, killed_at_ns


def test_salvage_after_kill_loses_at_most_the_flush_interval(killed_recording, tmp_path):
    from gyrocompass_sim.bag.reader import BagReader

    bag, killed_at_ns = killed_recording
    assert not (bag / 'metadata.yaml').exists()  # killed: the recorder did not finish the bag
    refused = gyrocompass('check', str(bag))
    assert refused.returncode == 2 and len(refused.stderr.splitlines()) == 1, refused.stderr

    before = {p.name: p.read_bytes() for p in bag.iterdir()}
    out = tmp_path / 'salvaged'
    salvaged = gyrocompass('check', '--salvage', str(bag), '--out', str(out))
    assert salvaged.returncode == 0, salvaged.stdout + salvaged.stderr
    assert {p.name: p.read_bytes() for p in bag.iterdir()} == before  # the input is only read

    last_ns = {}
    sequences = {'/gyrocompass/state': [], '/ship/motion': []}
    with BagReader(out) as reader:
        for m in reader.messages():
            last_ns[m.topic] = max(last_ns.get(m.topic, 0), m.log_time_ns)
            if m.topic in sequences:
                sequences[m.topic].append(sequence_of(m.data))
    assert set(MAIN_TOPICS) <= set(last_ns), sorted(last_ns)
    # Every complete chunk kept: the samples recorded run without a hole.
    for topic, seq in sequences.items():
        assert seq == list(range(seq[0], seq[0] + len(seq))), topic
    # Recorded for RECORD_S after its first write (less the wait for matching, well under a second),
    # less what the kill may take: more than 1.5 s of samples kept.
    assert len(sequences['/gyrocompass/state']) > 1.5 * RATE_HZ
    lost_s = (killed_at_ns - max(last_ns.values())) * 1e-9
    assert 0.0 <= lost_s <= FLUSH_INTERVAL_S + 2.0 / RATE_HZ + SCHEDULING_S, lost_s


# At real_time_factor 0, 10 Hz (config/default.yaml): the recorder under test is killed at a seeded
# random moment between KILL_AFTER_S after its first write; the witness records on past the kill.
FAST_RATE_HZ = 10.0
KILL_AFTER_S = (0.5, 3.0)
WITNESS_AFTER_KILL_S = 1.0
STAMPED_TOPICS = ('/gyrocompass/heading', '/gyrocompass/imu', '/gyrocompass/state', '/ship/motion')
NODE_TOPICS = STAMPED_TOPICS + ('/gyrocompass/nmea',)


def stamp_ns_of(data: bytes) -> int:
    """The header stamp of a stamped message: sec (int32), nanosec (uint32) after the CDR encapsulation."""
    sec, nanosec = struct.unpack_from('<iI', data, 4)
    return sec * 1_000_000_000 + nanosec


def recorder(bag: Path, env: dict) -> subprocess.Popen:
    return subprocess.Popen([str(LIB / 'recorder_node'), '--ros-args', '-p', f'output:={bag}',
                             '-p', f'flush_interval_s:={FLUSH_INTERVAL_S}'], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


# A few seeds here; `make soak` runs many (RECORDER_KILL_SEEDS=1,2,...).
SEEDS = [int(seed) for seed in os.environ.get('RECORDER_KILL_SEEDS', '11,12').split(',')]


@pytest.fixture(params=SEEDS, ids=lambda seed: f'seed{seed}')
def killed_fast_recording(request, tmp_path):
    """(killed bag, witness bag, kill time on the system clock) of a run at real_time_factor 0."""
    bag, witness_bag = tmp_path / 'killed', tmp_path / 'witness'
    kill_after_s = random.Random(request.param).uniform(*KILL_AFTER_S)
    env = dict(os.environ)  # tests/conftest.py: loopback, a domain of this run's own
    killed, witness = recorder(bag, env), recorder(witness_bag, env)
    # Both recorders subscribed to every topic before the first sample.
    node = subprocess.Popen([str(LIB / 'gyrocompass_node'), '--ros-args', '--params-file',
                             str(REPO / 'config/default.yaml'), '-p', f'publish_rate_hz:={FAST_RATE_HZ}',
                             '-p', 'real_time_factor:=0.0', '-p', 'duration_s:=86400.0',
                             '-p', 'wait_for_subscribers:=2'], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        mcap = bag / 'killed_0.mcap'
        deadline = time.monotonic() + 60.0
        while not (mcap.exists() and mcap.stat().st_size > first_size(mcap)) and time.monotonic() < deadline:
            assert killed.poll() is None and witness.poll() is None, killed.stderr.read() + witness.stderr.read()
            time.sleep(0.02)
        assert time.monotonic() < deadline, 'the recorder wrote nothing in 60 s'
        time.sleep(kill_after_s)
        assert node.poll() is None, node.stderr.read()
        killed_at_ns = time.time_ns()
        killed.send_signal(signal.SIGKILL)
        killed.wait(timeout=10)
        time.sleep(WITNESS_AFTER_KILL_S)
        assert stop_process(witness) == 0, witness.stderr.read()
    finally:
        stop_process(killed, signal.SIGKILL)
        stop_process(witness)
        stop_process(node)
        for proc in (killed, witness, node):
            proc.stderr.close()
    return bag, witness_bag, killed_at_ns


def node_messages(bag: Path) -> list:
    from gyrocompass_sim.bag.reader import BagReader

    with BagReader(bag) as reader:
        return [m for m in reader.messages() if m.topic in NODE_TOPICS]


def test_a_killed_recorder_loses_at_most_the_window_of_what_was_published(killed_fast_recording, tmp_path):
    bag, witness_bag, killed_at_ns = killed_fast_recording
    out = tmp_path / 'salvaged'
    salvaged = gyrocompass('check', '--salvage', str(bag), '--out', str(out))
    assert salvaged.returncode == 0, salvaged.stdout + salvaged.stderr  # salvaged, and the result checked

    witnessed = node_messages(witness_bag)
    kept = {(m.topic, m.data) for m in node_messages(out)}
    # The witness holds every sample from the first on; the salvaged bag a run of them without a hole.
    for messages in (witnessed, node_messages(out)):
        states = [sequence_of(m.data) for m in messages if m.topic == '/gyrocompass/state']
        assert states == list(range(len(states)))
    published = [m for m in witnessed if m.publish_time_ns <= killed_at_ns]
    newest_stamp_ns = max(stamp_ns_of(m.data) for m in published if m.topic in STAMPED_TOPICS)

    lost = [m for m in published if (m.topic, m.data) not in kept]
    oldest_lost_stamp_ns = min((stamp_ns_of(m.data) for m in lost if m.topic in STAMPED_TOPICS),
                               default=newest_stamp_ns)
    lost_sim_s = (newest_stamp_ns - oldest_lost_stamp_ns) * 1e-9
    lost_wall_s = (killed_at_ns - min(m.publish_time_ns for m in lost)) * 1e-9 if lost else 0.0
    print(f'lost {len(lost)} of {len(published)} messages published before the kill: '
          f'{lost_sim_s:.1f} s simulated, {lost_wall_s:.3f} s of wall time')
    # Simulated time: a window and the pacing step published after the last wait.
    assert lost_sim_s <= (WINDOW_SAMPLES + PACING_SAMPLES) / FAST_RATE_HZ
    assert lost_wall_s <= FLUSH_INTERVAL_S + SCHEDULING_S
    # What the salvaged bag holds is what was published, as the witness has it.
    assert kept <= {(m.topic, m.data) for m in witnessed}

"""WrittenWatermarks: which recorders hold less on disk than a publisher may run ahead of them.

Checkpoints here are every 10 samples, 0.1 s apart; topic /a has a message per sample, /b one
per two samples; the window is 50 samples.
"""

import time
from types import SimpleNamespace

import pytest

from gyrocompass_sim.nodes import written_watermark
from gyrocompass_sim.sim import topics
from gyrocompass_sim.nodes.written_watermark import (RECORDER_CHUNK_MESSAGES, WINDOW_SAMPLES, WrittenWatermarks)
from gyrocompass_sim.nodes.qos_profiles import PACING_SAMPLES

WINDOW = 50
STEP = 10
PERIOD_S = 0.1
FLUSH_S = 2.0  # a quarter of it: a checkpoint more than 0.5 s old must be on disk


def marks_after(samples: int) -> WrittenWatermarks:
    marks = WrittenWatermarks(WINDOW)
    for k in range(0, samples + 1, STEP):
        marks.checkpoint(k, {'/a': k, '/b': k // 2}, k / STEP * PERIOD_S)
    return marks


@pytest.mark.parametrize('a, b, covered', [
    (30, 15, 30),   # exactly the messages of checkpoint 30
    (39, 15, 30),   # /a further, /b not: the newest checkpoint both reach
    (35, 19, 30),
    (40, 20, 40),
    (9, 4, 0),
])
def test_written_samples_is_the_newest_checkpoint_every_topic_has_reached(a, b, covered):
    marks = marks_after(40)
    marks.update('/rec#1', ['/a', '/b'], [a, b], FLUSH_S)
    assert marks.written_samples('/rec#1') == covered


@pytest.mark.parametrize('samples, written, lagging', [
    (40, 0, False),    # 40 samples in: nothing is a window old yet (and the newest wall-old checkpoint is 0)
    (100, 50, False),  # exactly a window behind
    (100, 49, True),   # a sample more
    (100, 0, True),
])
def test_a_recorder_lags_once_it_misses_a_checkpoint_a_window_old(samples, written, lagging):
    marks = marks_after(samples)
    marks.update('/rec#1', ['/a', '/b'], [written, written // 2], FLUSH_S)
    # At the newest checkpoint's time: the wall rule asks for the checkpoint 0.5 s (50 samples) older.
    assert marks.lagging(samples / STEP * PERIOD_S) == (['/rec#1'] if lagging else [])


@pytest.mark.parametrize('later_s, lagging', [(0.0, False), (0.3, False), (0.6, True)])
def test_a_recorder_lags_once_it_misses_a_checkpoint_a_quarter_of_its_flush_interval_old(later_s, lagging):
    # Written up to checkpoint 100 of 120 (taken at 1.0 s of 1.2 s): within the sample window; the
    # checkpoint taken at 1.1 s must be on disk once the clock passes 1.6 s.
    marks = marks_after(120)
    marks.update('/rec#1', ['/a', '/b'], [100, 50], FLUSH_S)
    assert marks.lagging(1.2 + later_s) == (['/rec#1'] if lagging else [])


def test_topics_a_recorder_does_not_record_hold_nothing_back():
    marks = marks_after(200)
    marks.update('/only_a#1', ['/a', '/other'], [200, 3], FLUSH_S)
    marks.update('/none#2', ['/elsewhere'], [1], FLUSH_S)
    assert marks.lagging(2.0) == []
    assert marks.written_samples('/none#2') == 200


def test_recorders_are_tracked_apart_and_forgotten():
    marks = marks_after(200)
    marks.update('/recorder_node#1', ['/a', '/b'], [200, 100], FLUSH_S)
    marks.update('/recorder_node#2', ['/a', '/b'], [20, 10], FLUSH_S)
    assert marks.lagging(2.0) == ['/recorder_node#2']
    marks.forget('/recorder_node#2')
    assert marks.recorders == {'/recorder_node#1'} and marks.lagging(2.0) == []


def test_checkpoints_kept_span_one_window():
    marks = marks_after(10_000)
    marks.update('/rec#1', ['/a'], [10_000 - WINDOW], FLUSH_S)
    assert marks.written_samples('/rec#1') == 10_000 - WINDOW
    # Older than the window: no checkpoint kept that it covers, and so it lags.
    marks.update('/rec#1', ['/a'], [10_000 - WINDOW - STEP], FLUSH_S)
    assert marks.written_samples('/rec#1') is None
    assert marks.lagging(1000.0) == ['/rec#1']


def test_the_recorder_ends_chunks_within_every_pacing_step():
    # A node publishes at least 3 topics per sample (heading, imu, state), PACING_SAMPLES samples
    # between pacing points: a recorder ending a chunk every RECORDER_CHUNK_MESSAGES messages puts
    # every step behind the one in progress on disk without waiting for its flush interval.
    assert RECORDER_CHUNK_MESSAGES < 3 * PACING_SAMPLES
    assert WINDOW_SAMPLES >= 2 * PACING_SAMPLES


def test_the_window_must_be_positive():
    with pytest.raises(ValueError):
        WrittenWatermarks(0)


# RecorderPacing, the node's side, with a stand-in node and executor: the executor hands the
# acknowledgements queued for it to the subscription's callback, one per spin.

class _Node:
    def __init__(self) -> None:
        self.logged: list[tuple[str, str]] = []
        self.present = ['recorder_node']  # node names of the acknowledgement's publishers
        self.context = SimpleNamespace(ok=lambda: True)
        self.callback = None

    def create_subscription(self, msg_type, topic, callback, qos):
        assert topic == topics.RECORDER_WRITTEN
        self.callback = callback
        return object()

    def get_logger(self):
        return SimpleNamespace(warning=lambda line: self.logged.append(('warning', line)),
                               info=lambda line: self.logged.append(('info', line)))

    def get_publishers_info_by_topic(self, topic):
        return [SimpleNamespace(node_name=name, node_namespace='/') for name in self.present]


class _Executor:
    def __init__(self, node: _Node) -> None:
        self.node = node
        self.queue: list = []

    def spin_once(self, timeout_sec: float) -> None:
        if self.queue:
            self.node.callback(self.queue.pop(0))
        else:
            time.sleep(min(timeout_sec, 0.001))


def _ack(sequence: int):
    return SimpleNamespace(recorder='/recorder_node#1', topics=['/a'], sequences=[sequence], flush_interval_s=1.0)


def _timed_wait(pacing, executor, samples: int) -> float:
    start = time.monotonic()
    pacing.wait(executor, samples, {'/a': samples})
    return time.monotonic() - start


@pytest.fixture
def pacing(monkeypatch):
    monkeypatch.setattr(written_watermark, 'STALL_TIMEOUT_S', 0.2)
    node = _Node()
    recorder_pacing, executor = written_watermark.RecorderPacing(node, stop_requested=lambda: False), _Executor(node)
    recorder_pacing.wait(executor, 0, {'/a': 0})  # subscribes, importing the message type: once, and slow
    return recorder_pacing, executor, node


def test_a_recorder_that_keeps_up_is_never_waited_for(pacing):
    recorder_pacing, executor, node = pacing
    for samples in range(100, 3001, 100):
        executor.queue.append(_ack(samples - 100))  # the step before the one in progress is on disk
        assert _timed_wait(recorder_pacing, executor, samples) < 0.1
    assert node.logged == []


def test_a_stalled_recorder_is_waited_for_once_then_not_until_it_catches_up(pacing):
    recorder_pacing, executor, node = pacing
    executor.queue.append(_ack(0))
    waits = [_timed_wait(recorder_pacing, executor, samples) for samples in range(100, 1301, 100)]
    # Lagging from 1100 samples on (a window past the first checkpoint, 100): one wait of the stall
    # timeout, one line, then none.
    assert all(w < 0.1 for w in waits[:10]) and 0.2 <= waits[10] < 1.0 and waits[11] < 0.1
    assert [level for level, _ in node.logged] == ['warning'] and '/recorder_node#1' in node.logged[0][1]
    executor.queue.append(_ack(1300))
    assert _timed_wait(recorder_pacing, executor, 1400) < 0.1
    assert [level for level, _ in node.logged] == ['warning', 'info']


def test_a_recorder_that_left_the_graph_is_forgotten(pacing, monkeypatch):
    recorder_pacing, executor, node = pacing
    monkeypatch.setattr(written_watermark, 'STALL_TIMEOUT_S', 30.0)
    monkeypatch.setattr(written_watermark, '_GRAPH_POLL_S', 0.05)
    executor.queue.append(_ack(0))
    node.present = []
    waits = [_timed_wait(recorder_pacing, executor, samples) for samples in range(100, 1201, 100)]
    assert max(waits) < 1.0
    assert node.logged == [('warning', 'recorder /recorder_node#1 left the graph; not waiting for it')]

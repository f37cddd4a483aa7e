"""WrittenWatermarks: which recorders hold less on disk than a publisher may run ahead of them.

Checkpoints here are every 10 samples, 0.1 s apart; topic /a has a message per sample, /b one
per two samples; the window is 50 samples.
"""

import pytest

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

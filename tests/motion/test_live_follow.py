"""The live follower: a scripted route fed sample by sample gives the scripted compass.

Exact input at 10 Hz and 1 Hz, offered one by one with arrival times on a monotonic
clock, must give the scripted run's heading error within 0.01 deg at every emitted
sample, with the same status (the equivalence of tests/motion/test_equivalence.py,
live). Then: the bits do not depend on when blocks() is polled; every label emitted
is the one the whole route gets at the end; stopped input is held and picked up
again; the refusals of the scripted mode; and noisy 1 Hz input within the module's
stated bound.
"""

from __future__ import annotations

from dataclasses import fields
import dataclasses
import gc
import itertools
import math
import tracemalloc

import numpy as np
import pytest

from gyrocompass_sim.motion.config import motion_config
from gyrocompass_sim.motion.live_estimator import LiveEstimator
from gyrocompass_sim.motion.live_follow import LiveFollower
from gyrocompass_sim.motion.samples import MotionSample
from gyrocompass_sim.sim.params import ConfigError, KNOT_MPS
from gyrocompass_sim.sim.simulator import SampleBlock
from gyrocompass_sim.wire.messages import MessageFactory
from tests.motion.test_equivalence import (EXACT_BOUND_DEG, NO_MANEUVERS, heading_error_difference_deg, run,
                                           scripted)
from tests.motion.tracks import EPOCH_NS, noisy, scripted_track

S = 1_000_000_000
# Arrival on the monotonic clock: the stamp's offset from the voyage's start, plus a latency.
CLOCK_NS = 5 * S
LATENCY_NS = 20_000_000

# Shipped scenarios, shortened where the physics allows (a turn needs no hour of cruise before it;
# the settling from the initial azimuth error is on the way through all of them).
TURN_SPEED = 'turn_180_then_speed_change.yaml'
SHORT = [
    ('cruise_north_20kn_60n.yaml', {'duration_s': 600.0}),
    (TURN_SPEED, {'maneuvers.durations_s': [120.0, 180.0, 120.0, 120.0, 120.0]}),
    ('port_circulation_1dps.yaml', {'duration_s': 600.0, 'maneuvers.durations_s': [100.0, 500.0]}),
    ('starboard_circulation_from_east.yaml', {'duration_s': 600.0, 'maneuvers.durations_s': [100.0, 500.0]}),
    ('imo_speed_change.yaml', {'publish_rate_hz': 10.0, 'maneuvers.durations_s': [100.0, 120.0, 200.0]}),
    ('high_latitude_fast_turn.yaml', {'duration_s': 500.0, 'maneuvers.durations_s': [100.0, 400.0]}),
    # 90 deg turns from the four quadrants, to either side, then a speed change.
    *[(TURN_SPEED, {'start.heading_deg': h, 'maneuvers.durations_s': [60.0, 90.0, 60.0, 60.0, 60.0],
                    'maneuvers.turn_rates_dps': [0.0, r, 0.0, 0.0, 0.0]})
      for h, r in ((45.0, 1.0), (135.0, -1.0), (225.0, 1.0), (315.0, -1.0))],
]
# At 10 Hz the same turns with shorter cruises around them (the input costs per sample).
QUADRANTS_10HZ = [(name, {**over, 'maneuvers.durations_s': [20.0, 90.0, 20.0, 30.0, 30.0]}) for name, over in SHORT[6:]]
CASES = [(name, over, 1.0) for name, over in SHORT] + [(name, over, 10.0) for name, over in QUADRANTS_10HZ]
# Noisy 1 Hz input (0.05 kn, 0.2 deg, 3 m): the module's bounds, lag_s -> (heading error deg, Omega nu).
# Measured over seeds 1-5: lag_s 1 (three samples a window, no smoothing) 0.024 deg and 0.54 nu at
# most; lag_s 5 (eleven, the least-squares cubic smooths) 0.012 deg and 0.20 nu, bounded with the
# same margin of about 1.5 for the seeds the test does not run.
NOISY_BOUNDS = {1.0: (0.05, 0.8), 5.0: (0.02, 0.3)}


def live_scenario(name: str, overrides: dict, **motion):
    values = {**overrides, **NO_MANEUVERS, 'motion.source': 'ros'}
    values.update({f'motion.{k}': v for k, v in motion.items()})
    return scripted(name, **values)


def arrival(sample: MotionSample) -> int:
    return sample.stamp_ns - EPOCH_NS + CLOCK_NS + LATENCY_NS


def follow(scenario, samples, poll_every: int = 0) -> tuple:
    """(follower, blocks): ``samples`` offered one by one; blocks() after every ``poll_every``-th, and at the end."""
    follower = LiveFollower(scenario, motion_config(scenario.parameter_dict))
    blocks: list = []
    for k, s in enumerate(samples):
        assert follower.offer(s, arrival(s)) is None
        if poll_every and k % poll_every == 0:
            blocks += follower.blocks(arrival(s))
    blocks += follower.blocks(arrival(s))
    return follower, blocks


def columns(blocks: list) -> dict:
    """Every field of the blocks, one value per sample, joined."""
    out = {}
    for f in fields(SampleBlock):
        parts = [np.asarray(getattr(b, f.name)) for b in blocks]
        out[f.name] = np.concatenate([p if p.ndim else np.full(len(b), p) for p, b in zip(parts, blocks)])
    return out


@pytest.fixture(scope='module')
def turn_then_speed_change():
    name, overrides = SHORT[1]
    scenario = scripted(name, **overrides)
    track = scripted_track(scenario, 1.0)
    return scenario, run(scenario), track, live_scenario(name, overrides)


@pytest.mark.parametrize('name, overrides, rate_hz', CASES,
                         ids=[f'{n[:-5]}-{o.get("start.heading_deg", "")}-{r:g}hz' for n, o, r in CASES])
def test_exact_live_input_gives_the_scripted_heading_error_and_status(name, overrides, rate_hz):
    scenario = scripted(name, **overrides)
    expected = run(scenario)
    follower, blocks = follow(live_scenario(name, overrides), scripted_track(scenario, rate_hz).samples())
    got = columns(blocks)
    # All but the last window's worth of samples are final by the end of the input.
    assert got['t_s'].size > expected['t_s'].size - 15.0 * scenario.publish_rate_hz
    assert np.array_equal(got['sequence'], np.arange(got['t_s'].size))
    assert heading_error_difference_deg(got, expected).max() < EXACT_BOUND_DEG
    assert np.array_equal(got['status'], expected['status'][:got['t_s'].size])
    assert follower.epoch_ns == EPOCH_NS and follower.rejected == 0


def twenty_hz_input():
    """(track, live scenario): 20 Hz input to a 10 Hz compass, so that the integrator's spans hold two knots."""
    name, overrides = QUADRANTS_10HZ[1]
    overrides = {**overrides, 'maneuvers.durations_s': [20.0, 30.0, 20.0, 10.0, 20.0]}
    track = scripted_track(scripted(name, **{**overrides, 'publish_rate_hz': 20.0}), 20.0)
    return track, live_scenario(name, overrides)


@pytest.mark.parametrize('input_hz', [1.0, 20.0])
def test_when_blocks_are_polled_does_not_change_a_bit(turn_then_speed_change, input_hz):
    _, _, track, scenario = turn_then_speed_change if input_hz == 1.0 else (None, None, *twenty_hz_input())
    _, each = follow(scenario, track.samples(), poll_every=1)
    _, once = follow(scenario, track.samples())
    a, b = columns(each), columns(once)
    assert len(each) > len(once)
    # NaN where the linear model has no such quantity (p_alpha, p_beta, the Hamiltonian).
    assert all(np.array_equal(a[f], b[f], equal_nan=a[f].dtype.kind == 'f') for f in a)


def test_every_label_emitted_is_the_whole_routes_label_at_the_end(turn_then_speed_change):
    _, _, track, scenario = turn_then_speed_change
    follower, blocks = follow(scenario, track.samples(), poll_every=1)
    estimator = LiveEstimator(motion_config(scenario.parameter_dict).live)
    for s in track.samples():
        estimator.add(s)
    route = estimator.route()
    got = columns(blocks)
    segments = [route.segment_at(t) for t in got['t_s']]
    assert {str(k) for k in got['segment_kind']} == {'cruise', 'turn', 'accelerate'}
    assert [str(k) for k in got['segment_kind']] == [p.segment.kind.value for p in segments]
    assert got['segment_index'].tolist() == [p.index for p in segments]
    assert np.array_equal(got['segment_time_s'], got['t_s'] - np.array([p.start_time_s for p in segments]))


def test_stopped_input_is_held_and_picked_up_again():
    """Input stops for 20 s (timeout 2 s) on a cruise: the held motion is the cruise the ship keeps, so
    the heading error stays within the exact bound of the scripted run's through the hold and after it,
    and headings keep coming in real time."""
    name, overrides = SHORT[0]
    scenario = scripted(name, **{**overrides, 'duration_s': 120.0})
    expected = run(scenario)
    samples = list(scripted_track(scenario, 10.0).samples())
    follower = LiveFollower(live_scenario(name, overrides), motion_config(live_scenario(name, overrides)
                                                                          .parameter_dict))
    gap = [s for s in samples if 40.0 <= (s.stamp_ns - EPOCH_NS) / S < 60.0]
    blocks, newest_during_hold = [], []
    for s in samples:
        if gap[0].stamp_ns <= s.stamp_ns <= gap[-1].stamp_ns:
            blocks += follower.blocks(arrival(s))
            newest_during_hold.append((arrival(s), blocks[-1].t_s[-1], follower.holding))
            continue
        assert follower.offer(s, arrival(s)) is None
        blocks += follower.blocks(arrival(s))
        assert not follower.holding
    timeout_s, lag_s = 2.0, 1.0
    held = [(now, t) for now, t, holding in newest_during_hold if holding]
    # Holding from timeout_s after the last sample; before, the input is merely late.
    assert (held[0][0] - arrival(gap[0])) / S == pytest.approx(timeout_s, abs=0.11)
    # The held motion runs timeout_s behind real time; output trails it by the window and one step.
    last_now, last_t = held[-1]
    assert (last_now - CLOCK_NS) / S - last_t < timeout_s + 2.0 * lag_s + 0.3
    got = columns(blocks)
    assert heading_error_difference_deg(got, expected).max() < EXACT_BOUND_DEG
    assert np.array_equal(got['status'], expected['status'][:got['t_s'].size])
    assert follower.accepted == len(samples) - len(gap) and follower.rejected == 0


def test_the_blocks_encode_with_the_stamps_of_the_motion_they_come_from():
    """MessageFactory takes the follower's scenario and blocks as they are: sample k is stamped
    epoch + k / publish_rate_hz, the epoch being the first input sample's stamp."""
    name, overrides = SHORT[0]
    scenario = scripted(name, **{**overrides, 'duration_s': 30.0})
    follower, blocks = follow(live_scenario(name, overrides), scripted_track(scenario, 1.0).samples())
    factory = MessageFactory(follower.scenario, follower.epoch_ns)
    stamps = [stamp for b in blocks for stamp in factory.encode(b).stamps_ns]
    assert stamps == [EPOCH_NS + k * 100_000_000 for k in range(len(stamps))]
    assert len(stamps) > 250
    assert [(p.index, p.segment.kind, p.segment.duration_s) for p in follower.scenario.route.planned] == [
        (0, 'cruise', math.inf)]


def straight_at(latitude_deg: float, speed_kn: float, course_deg: float, n: int = 3) -> list:
    r = 6_371_000.0
    v = speed_kn * KNOT_MPS
    c = math.radians(course_deg)
    lat = math.radians(latitude_deg)
    return [MotionSample(EPOCH_NS + k * S, lat + v * k * math.cos(c) / r,
                         math.radians(10.0) + v * k * math.sin(c) / (r * math.cos(lat)), v, c, c) for k in range(n)]


@pytest.mark.parametrize('sample, reason', [
    (straight_at(89.95, 10.0, 0.0)[1], 'latitude 89.95 deg'),
    (straight_at(85.0, 78.0, 270.0)[1], "cancels the Earth's rotation"),
    (straight_at(60.0, 10.0, 0.0)[0], 'stamp not after'),
], ids=['polar', 'v-to-zero', 'repeated-stamp'])
def test_a_sample_the_scripted_mode_would_refuse_is_rejected_and_the_follower_goes_on(sample, reason):
    scenario = live_scenario('default.yaml', {})
    follower = LiveFollower(scenario, motion_config(scenario.parameter_dict))
    good = straight_at(60.0, 10.0, 0.0, 4)
    assert follower.offer(good[0], 0) is None
    assert reason in follower.offer(sample, S)
    assert [follower.offer(s, k * S) for k, s in enumerate(good[1:], 1)] == [None] * 3
    assert follower.accepted == 4 and follower.rejected == 1


@pytest.mark.parametrize('values, words', [
    ({}, "motion.source = 'scripted'"),
    ({**NO_MANEUVERS, 'motion.source': 'ros', 'model': 'bashirov_averaged', 'start.speed_kn': 0.0},
     'only koshlyakov'),
])
def test_a_scenario_that_cannot_follow_live_motion_is_refused_in_one_line(values, words):
    scenario = scripted('default.yaml', **values)
    with pytest.raises(ConfigError, match=words) as err:
        LiveFollower(scenario, motion_config(scenario.parameter_dict))
    assert '\n' not in str(err.value)


def test_a_stamp_inside_the_held_motion_is_rejected():
    scenario = live_scenario('default.yaml', {})
    follower = LiveFollower(scenario, motion_config(scenario.parameter_dict))
    samples = straight_at(60.0, 10.0, 0.0, 12)
    for k, s in enumerate(samples[:3]):
        assert follower.offer(s, k * S) is None
    follower.blocks(10 * S)   # 8 s without input: holding, fed up to 2 + 8 - 2 = 8 s
    assert follower.holding
    assert 'held motion' in follower.offer(samples[7], 10 * S)
    assert follower.offer(samples[11], 11 * S) is None and not follower.holding


@pytest.mark.parametrize('lag_s, seed', [(1.0, 1), (1.0, 2), (5.0, 1), (5.0, 2)])
def test_noisy_1_hz_input_stays_within_the_stated_bound(turn_then_speed_change, lag_s, seed):
    scenario, expected, track, _ = turn_then_speed_change
    name, overrides = SHORT[1]
    _, blocks = follow(live_scenario(name, overrides, lag_s=lag_s), noisy(track, seed).samples())
    got = columns(blocks)
    heading_bound_deg, omega_bound_nu = NOISY_BOUNDS[lag_s]
    assert heading_error_difference_deg(got, expected).max() < heading_bound_deg
    nu = scenario.earth.schuler_frequency_rad_s
    n = got['t_s'].size
    assert np.abs(got['omega_rad_s'] - expected['omega_rad_s'][:n]).max() < omega_bound_nu * nu
    assert np.array_equal(got['status'], expected['status'][:n])


def cruise_100hz(n: int):
    """n samples of a steady 20 kn cruise due north at 60 deg N, 100 Hz, exact."""
    v, lat, r = 20.0 * KNOT_MPS, math.radians(60.0), 6_371_000.0
    for k in range(n):
        yield MotionSample(EPOCH_NS + k * 10_000_000, lat + v * k * 0.01 / r, 0.1, v, 0.0, 0.0)


def short_labels_follower() -> LiveFollower:
    """A follower on the 100 Hz cruise whose labels are final after 1 s (min_segment_s 1 s instead of 10 s),
    so that output, and forgetting, start after 100 samples instead of 1000."""
    scenario = live_scenario(SHORT[0][0], {'duration_s': 0.0})
    config = motion_config(scenario.parameter_dict)
    labels = dataclasses.replace(config.live.labels, min_segment_s=1.0)
    return LiveFollower(scenario, dataclasses.replace(config, live=dataclasses.replace(config.live, labels=labels)))


MEMORY_N = 300
MEMORY_MARGIN_BYTES = 16_384


def test_steady_input_keeps_what_a_window_needs_not_every_sample():
    """Memory (tracemalloc, allocations made by Python code: numpy's and scipy's own allocation sites, whose
    cache of small buffers is bounded, are left out) after N and after 4N samples of 100 Hz cruise, polled
    after each, differs by less than 16 kB; keeping every sample it would grow by about 0.75 kB a sample,
    0.68 MB over the 3N (measured)."""
    follower = short_labels_follower()
    used = memory_after(follower, cruise_100hz(4 * MEMORY_N), MEMORY_N)
    assert abs(used[1] - used[0]) < MEMORY_MARGIN_BYTES


def memory_after(follower: LiveFollower, samples, n: int, polled=lambda sample: None) -> list:
    """Memory (tracemalloc) after n and after 4n of ``samples`` offered, blocks() polled after each, then
    ``polled(sample)``; allocations by numpy's and scipy's own sites, whose cache of small buffers is
    bounded, and by this file (the samples, the tests' counting) are left out."""
    filters = [tracemalloc.Filter(False, '*/numpy/*'), tracemalloc.Filter(False, '*/scipy/*'),
               tracemalloc.Filter(False, tracemalloc.__file__), tracemalloc.Filter(False, __file__)]
    used = []
    tracemalloc.start()
    try:
        for count in (n, 4 * n):
            for s in itertools.islice(samples, count - follower.accepted):
                follower.offer(s, arrival(s))
                follower.blocks(arrival(s))
                polled(s)
            gc.collect()
            snapshot = tracemalloc.take_snapshot().filter_traces(filters)
            used.append(sum(stat.size for stat in snapshot.statistics('filename')))
    finally:
        tracemalloc.stop()
    assert follower.accepted == 4 * n
    return used


def test_forgetting_does_not_change_a_bit():
    """The follower polled after each 100 Hz sample forgets as it goes; one polled once at the end has
    forgotten nothing before it: the same blocks, bit for bit."""
    trimmed, fresh = short_labels_follower(), short_labels_follower()
    each, once = [], []
    for s in cruise_100hz(MEMORY_N):
        assert trimmed.offer(s, arrival(s)) is None and fresh.offer(s, arrival(s)) is None
        each += trimmed.blocks(arrival(s))
    # Kept: from the last fixed knot's window start (1 s back) to the newest sample (1 s ahead).
    assert trimmed._estimator.times_s.offset >= MEMORY_N - 2 * 100 - 5 and fresh._estimator.times_s.offset == 0
    once += fresh.blocks(arrival(s))
    a, b = columns(each), columns(once)
    assert a['t_s'].size >= 15   # 10 Hz out: the first 2 of the 3 s
    assert all(np.array_equal(a[f], b[f], equal_nan=a[f].dtype.kind == 'f') for f in a)


def turn_100hz(n: int):
    """n samples of a steady 1 deg/s starboard turn from the start, 10 kn at 45 deg N, 100 Hz (flat-Earth steps)."""
    v, rate, r = 10.0 * KNOT_MPS, math.radians(1.0), 6_371_000.0
    lat, lon = math.radians(45.0), 0.1
    for k in range(n):
        heading = math.fmod(rate * k * 0.01, 2.0 * math.pi)
        yield MotionSample(EPOCH_NS + k * 10_000_000, lat, lon, v, heading, heading)
        lat += v * math.cos(heading) * 0.01 / r
        lon += v * math.sin(heading) * 0.01 / (r * math.cos(lat))


# 20 s of the turn: past its first verdict (checkpoint 10 s, fixed a lag later). N and 4N samples are
# both whole checkpoints into the turn, so what is kept between checkpoints is at the same point.
TURN_N = 2000
TURN_WINDOW_S = 10.0   # knots read are counted per checkpoint interval of the turn


@pytest.fixture(scope='module')
def long_turn():
    """(memory at N and at 4N samples, knots read per poll in each 10 s of the turn, turn verdicts): a follower
    fed 4N samples of the 100 Hz turn, polled after each."""
    scenario = live_scenario(SHORT[0][0], {'duration_s': 0.0})
    follower = LiveFollower(scenario, motion_config(scenario.parameter_dict))
    estimator = follower._estimator
    reads = {'now': 0}
    cubics, knot_values = estimator.cubics, estimator.knot_values

    def counted_cubics(first, last):
        reads['now'] += last - first + 1
        return cubics(first, last)

    def counted_knot_values(first, stop):
        reads['now'] += stop - first
        return knot_values(first, stop)

    estimator.cubics, estimator.knot_values = counted_cubics, counted_knot_values
    per_window = {}   # window -> (knots read, most in one poll)

    def polled(sample):
        window = math.floor((sample.stamp_ns - EPOCH_NS) * 1e-9 / TURN_WINDOW_S)
        total, most = per_window.get(window, (0, 0))
        per_window[window] = (total + reads['now'], max(most, reads['now']))
        reads['now'] = 0

    used = memory_after(follower, turn_100hz(4 * TURN_N), TURN_N, polled)
    return used, per_window, dict(follower._verdicts)


def test_memory_stays_flat_on_a_long_turn(long_turn):
    """Memory after N and after 4N samples of the 100 Hz turn differs by less than 16 kB (9 kB measured): a
    turn's verdicts keep running extremes and sums, not its knots from its start (kept, they grew by 1.8 MB
    over the 3N, measured)."""
    used, _, verdicts = long_turn
    assert verdicts and all(steady for steady, _, _ in verdicts.values())   # Floquet's verdicts were judged
    assert abs(used[1] - used[0]) < MEMORY_MARGIN_BYTES


def test_work_per_poll_does_not_grow_with_the_turn(long_turn):
    """The knots read (cubics and knot values) in the turn's third 10 s and in its last, in all and in the
    poll that reads most: the same within 5 % (4564 and 4578 knots, 1017 and 1026 in one poll, measured: the
    checkpoints fall on slightly different knots). Reading the turn from its start at each checkpoint, they
    grew by 1000 knots every 10 s (5163 to 10177, 1616 to 6625). The second 10 s holds the first verdict,
    which sets up the sums from the turn's start."""
    _, per_window, _ = long_turn
    early, late = per_window[2], per_window[max(per_window)]
    assert max(per_window) == 7   # the 80 s of the turn
    assert late[0] <= 1.05 * early[0] and late[1] <= 1.05 * early[1]

"""The causal estimator: exact scripted input gives the scripted compass; fixed pieces never change.

The scripted route of a scenario is sampled (exact: the simulator's own ShipMotion values)
and fed sample by sample; the route of the fixed pieces is integrated as in
tests/motion/test_equivalence.py and compared with the scripted run at every sample.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from gyrocompass_sim.motion.live_estimator import (LiveEstimator, LiveEstimatorConfig, Tail, hermite_coefficients,
                                                   window_derivative)
from gyrocompass_sim.motion.samples import MotionSample
from tests.motion.test_equivalence import EXACT_BOUND_DEG, heading_error_difference_deg, run, scripted
from tests.motion.tracks import EPOCH_NS, scripted_track

# A turn, a straight run and a speed change at 1 Hz in full; at 10 Hz the first 1500 s (the turn starts at 600 s).
CASES = [
    ('turn_180_then_speed_change.yaml', {}, 1.0, 1.0),
    ('turn_180_then_speed_change.yaml', {}, 1.0, 0.0),
    ('port_circulation_1dps.yaml', {}, 1.0, 2.0),
    ('imo_speed_change.yaml', {}, 1.0, 1.0),
    ('turn_180_then_speed_change.yaml', {'publish_rate_hz': 10.0, 'duration_s': 1500.0}, 10.0, 1.0),
]


def fed(samples, lag_s: float = 1.0, earth=None) -> LiveEstimator:
    estimator = LiveEstimator(LiveEstimatorConfig(lag_s=lag_s), *(() if earth is None else (earth,)))
    for s in samples:
        estimator.add(s)
    return estimator


def live_scenario(scenario, track, lag_s: float):
    route = fed(track.samples(), lag_s, scenario.earth).route()
    return dataclasses.replace(scenario, route=route, start=route.start,
                               duration_s=min(scenario.end_time_s, route.maneuvers_duration_s))


@pytest.mark.parametrize('name, overrides, rate_hz, lag_s', CASES,
                         ids=[f'{n[:-5]}-{r:g}Hz-lag{lag:g}' for n, _, r, lag in CASES])
def test_exact_input_gives_the_scripted_heading_error_and_status(name, overrides, rate_hz, lag_s):
    scenario = scripted(name, **overrides)
    expected = run(scenario)
    got = run(live_scenario(scenario, scripted_track(scenario, rate_hz), lag_s))
    n = got['t_s'].size
    # The fixed pieces end within a window of the last sample.
    assert got['t_s'][-1] >= expected['t_s'][-1] - 2.0 * lag_s - 2.0 / rate_hz
    assert heading_error_difference_deg(got, expected).max() < EXACT_BOUND_DEG
    assert np.array_equal(got['status'], expected['status'][:n])


def test_outputs_carry_the_stamps_of_the_motion_they_come_from():
    """The true heading at each input stamp is the input's: the lag delays the output, it does not shift it."""
    scenario = scripted('turn_180_then_speed_change.yaml', duration_s=1500.0)
    track = scripted_track(scenario, 1.0)
    got = run(live_scenario(scenario, track, 2.0))
    on_input = np.isin(np.round(got['t_s'] * 1e9).astype(np.int64), track.stamp_ns - EPOCH_NS)
    heading_at_input = np.interp(got['t_s'][on_input], track.t_s, np.unwrap(track.heading_rad))
    assert on_input.sum() > 1000
    assert np.abs(np.unwrap(got['true_heading_rad'][on_input]) - heading_at_input).max() < 1e-9


@pytest.fixture(scope='module')
def turn_track():
    scenario = scripted('turn_180_then_speed_change.yaml', duration_s=900.0)
    return scripted_track(scenario, 1.0)


@pytest.mark.parametrize('stop', [5, 50, 601, 777])
def test_fixed_pieces_never_change_whatever_arrives_later(turn_track, stop):
    """The motion after ``stop`` samples is, bit for bit, the start of the motion after all of them."""
    samples = list(turn_track.samples())
    early, final = fed(samples[:stop]).motion(), fed(samples).motion()
    m = early.breaks_s.size
    assert np.array_equal(early.breaks_s, final.breaks_s[:m])
    for part in ('v_north', 'v_east', 'heading'):
        assert np.array_equal(getattr(early, part).coefficients, getattr(final, part).coefficients[:, :m - 1])


@pytest.mark.parametrize('lag_s, spacing_s, expected_knots', [
    (0.0, 1.0, 8),   # a knot needs its next sample and one after it: 10 samples fix knots 0..7
    (1.0, 1.0, 8),
    (2.0, 1.0, 7),
    (2.5, 0.5, 4),   # 10 samples 0.5 s apart span 4.5 s; knot k needs a sample after t_k + 2.5 s
])
def test_a_knot_is_fixed_once_a_sample_later_than_its_window_has_arrived(lag_s, spacing_s, expected_knots):
    samples = [MotionSample(EPOCH_NS + round(k * spacing_s * 1e9), 0.9, 0.1, 5.0, 0.0, 0.0) for k in range(10)]
    estimator = fed(samples, lag_s)
    assert estimator.knots_fixed == expected_knots
    assert estimator.fixed_until_ns == samples[expected_knots - 1].stamp_ns


@pytest.mark.parametrize('coefficients', [(0.5, -0.2, 0.03, -0.001), (3.0, 0.0, 0.0, 0.0), (0.0, 1.0, 0.0, 2e-4)])
def test_a_cubic_input_is_reproduced_exactly(coefficients):
    """The window's least-squares cubic reproduces a cubic, so the Hermite pieces are the cubic itself.

    From knot 1 on: knot 0's window holds only itself and the two samples after it (a quadratic fit).
    """
    p = np.polynomial.Polynomial(coefficients)
    t = np.arange(0.0, 20.0, 1.0)
    samples = [MotionSample(EPOCH_NS + round(x * 1e9), 0.9, 0.1, 10.0, 0.0, float(p(x))) for x in t]
    heading = fed(samples, 2.0).motion().heading
    x = np.linspace(heading.breaks_s[1], heading.breaks_s[-1], 301)
    value, rate = heading.value_and_rate(x)
    assert np.abs(value - p(x)).max() < 1e-9
    assert np.abs(rate - p.deriv()(x)).max() < 1e-9


def test_hermite_piece_meets_its_end_values_and_slopes():
    a, b, c, d = hermite_coefficients(2.0, 1.0, -3.0, 0.5, 4.0)
    f = np.polynomial.Polynomial([d, c, b, a])
    assert f(0.0) == pytest.approx(1.0) and f(2.0) == pytest.approx(-3.0)
    assert f.deriv()(0.0) == pytest.approx(0.5) and f.deriv()(2.0) == pytest.approx(4.0)


def test_window_derivative_of_a_line_is_its_slope():
    t = np.array([10.0, 11.0, 12.5])
    assert window_derivative(t, 3.0 - 0.25 * t, 11.0) == pytest.approx(-0.25)


def test_course_wraps_through_north_without_a_jump():
    courses = np.radians([358.0, 359.0, 0.0, 1.0, 2.0, 3.0])
    samples = [MotionSample(EPOCH_NS + k * 1_000_000_000, 0.9, 0.1, 5.0, float(c)) for k, c in enumerate(courses)]
    heading = fed(samples).motion().heading
    value, rate = heading.value_and_rate(heading.breaks_s)
    assert np.allclose(rate, math.radians(1.0))
    assert value[-1] - value[0] == pytest.approx(math.radians(1.0) * heading.breaks_s[-1])


@pytest.mark.parametrize('dt_ns', [0, -1])
def test_a_stamp_not_after_the_last_is_refused(dt_ns):
    estimator = fed([MotionSample(EPOCH_NS, 0.9, 0.1, 5.0, 0.0)])
    with pytest.raises(ValueError, match='not after the last'):
        estimator.add(MotionSample(EPOCH_NS + dt_ns, 0.9, 0.1, 5.0, 0.0))


def test_knot_values_are_the_savitzky_golay_smoother_of_the_samples():
    """At 1 Hz with lag_s 5.5 an interior window holds 11 samples (not 5: t_j - t_k from ns stamps may
    round either side of a whole second), and the value of the least-squares cubic
    at its centre weighs them (-36, 9, 44, 69, 84, 89, 84, 69, 44, 9, -36) / 429 (Savitzky & Golay (1964),
    the quadratic/cubic table): an impulse in the heading comes back as those weights."""
    size_rad, impulse = 1e-3, 30
    samples = [MotionSample(EPOCH_NS + k * 1_000_000_000, 0.9, 0.1, 5.0, 0.0, size_rad if k == impulse else 0.0)
               for k in range(60)]
    values = fed(samples, 5.5).motion().heading.coefficients[3]
    weights = np.array([-36, 9, 44, 69, 84, 89, 84, 69, 44, 9, -36]) / 429.0
    assert np.abs(values[impulse - 5:impulse + 6] / size_rad - weights).max() < 1e-9
    assert np.abs(values[:impulse - 5]).max() == 0.0


@pytest.mark.parametrize('lag_s, rate_hz', [(1.0, 1.0), (5.0, 1.0), (1.0, 100.0)])
def test_forgetting_knots_keeps_the_bits_of_the_rest(turn_track, lag_s, rate_hz):
    """An estimator told after every sample to forget all but its last fixed knot keeps only a window
    of samples, and its pieces are bit for bit those of one that keeps everything."""
    samples = list(turn_track.samples())[550:700]
    if rate_hz != 1.0:   # the same motion resampled: 100 Hz stamps, values held between the 1 Hz ones
        samples = [dataclasses.replace(s, stamp_ns=EPOCH_NS + round(k * 1e9 / rate_hz)) for k, s in enumerate(samples)]
    keeping, forgetting = fed([], lag_s), fed([], lag_s)
    pieces, done = [], 0
    for s in samples:
        keeping.add(s)
        forgetting.add(s)
        n = forgetting.knots_fixed
        if n - 1 > done:
            pieces += zip(*[c.coefficients.T for c in forgetting.cubics(done, n - 1)])
            forgetting.forget_before(n - 1)
            done = n - 1
    # From the last fixed knot's window start, (k - 1) - lag_s rate, to the newest sample, at most
    # k + lag_s rate + 1, with one more for times from ns stamps rounding either way.
    assert len(forgetting._samples._items) <= 2 * lag_s * rate_hz + 4
    assert len(forgetting._values[0]._items) == 1
    final = keeping.cubics(0, keeping.knots_fixed - 1)
    assert len(pieces) == keeping.knots_fixed - 1
    assert all(np.array_equal(p, f.coefficients[:, i]) for i, piece in enumerate(pieces) for p, f in zip(piece, final))


@pytest.mark.parametrize('index, readable', [(2, False), (3, False), (5, True), (6, True), (9, True), (-1, True)])
def test_a_tail_reads_what_it_keeps_and_refuses_what_it_forgot(index, readable):
    """Items 0..9, 3 and 5 pinned (before they exist), dropped before 6, then all pins but 5 let go:
    5 stays readable, 3 does not."""
    tail = Tail()
    tail.pin(3)
    tail.pin(5)
    tail.extend(range(10))
    tail.drop_before(6)
    tail.unpin_except({5, 7})
    if readable:
        assert tail[index] == index % 10 and len(tail) == 10
    else:
        with pytest.raises(IndexError, match='forgotten'):
            tail[index]


@pytest.mark.parametrize('first, stop', [(0, 1), (10, 300), (299, 299)])
def test_knot_values_are_what_the_pieces_from_those_knots_start_with(turn_track, first, stop):
    """knot_values: the values and slopes at knots first..stop-1 are, bit for bit, the cubics' two lowest
    coefficients there (f(0) = y0, f'(0) = d0 of each piece); knots forgotten are refused."""
    estimator = fed(list(turn_track.samples())[:400])
    values, slopes = estimator.knot_values(first, stop)
    pieces = estimator.cubics(first, stop + 1)
    assert values.shape == slopes.shape == (3, stop - first)
    assert all(np.array_equal(values[c], p.coefficients[3, :-1]) and np.array_equal(slopes[c], p.coefficients[2, :-1])
               for c, p in enumerate(pieces))
    estimator.forget_before(first + 1)
    with pytest.raises(ValueError, match='fixed and kept'):
        estimator.knot_values(first, stop)

"""GPX without speed and course, as a phone or a chart plotter writes it: the velocity over ground from the fixes.

A scripted route (an hour's cruise north at 20 kn, a 180 deg turn at 1 deg/s, a cruise, a
speed change to 10 kn in 2 min, a cruise) sampled at 1 Hz is written as GPX with the
positions rounded to 1e-7 deg, as phones write them, and neither speed nor course; what
the reader derives (motion.track_file.ground_velocity) is compared with the scripted speed
and course at every fix. The bound of each fix adds the error terms of the central
difference that ground_velocity's docstring states:

- rounding: each coordinate is off by at most e = 0.5e-7 deg (5.6 mm north, 5.6 cos(lat) mm
  east); the difference is off by at most |e| / h (h = 1 s), twice that at the first and last fix;
- truncation on a turn at rate w and speed v: h^2 |d3x/dt3| / 6 = h^2 v w^2 / 6 (0.5 mm/s);
- where a segment starts or ends within h of the fix, the acceleration jumps by the
  segment's own (v w on the turn, dv/dt on the speed change: every segment here joins a
  cruise), which adds at most |jump| h / 4 (45 mm/s at the turn, 11 mm/s at the speed change).

A velocity off by dv turns the course by at most asin(dv / v).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from gyrocompass_sim.motion.estimator import EstimatorConfig, measured_route
from gyrocompass_sim.motion.track_file import MIN_COURSE_SPEED_MPS, ground_velocity, parse_track
from gyrocompass_sim.physics.angles import wrap_pi
from gyrocompass_sim.physics.motion import SegmentKind
from gyrocompass_sim.sim.params import KNOT_MPS
from gyrocompass_sim.sim.scenario import load_scenario
from tests.motion.tracks import EPOCH_NS, scripted_track, straight, write_gpx

CONFIG = Path(__file__).resolve().parents[2] / 'config'
DECIMALS = 7
STEP_S = 1.0


@pytest.fixture(scope='module')
def voyage():
    """The scenario and its track at 1 Hz, to the end of the speed change and 10 min beyond."""
    scenario = load_scenario(CONFIG / 'turn_180_then_speed_change.yaml',
                             {'publish_rate_hz': 1.0, 'duration_s': 8100.0, 'epoch_s': EPOCH_NS / 1e9})
    return scenario, scripted_track(scenario, 1.0 / STEP_S)


def bound_mps(scenario, track) -> tuple:
    """(rounding, truncation): the two terms of the bound on |derived - scripted velocity| at each fix
    (module docstring)."""
    earth_m_per_deg = scenario.earth.radius_m * math.pi / 180.0
    e = 0.5 * 10.0 ** -DECIMALS * earth_m_per_deg * np.hypot(1.0, np.cos(track.latitude_rad))
    rounding = e / STEP_S
    rounding[[0, -1]] *= 2.0
    t = track.t_s
    truncation = np.zeros(t.shape)
    for planned in scenario.route.planned:
        segment = planned.segment
        end_s = planned.start_time_s + segment.duration_s
        if segment.kind == SegmentKind.TURN:
            w, v = abs(segment.turn_rate_rad_s), planned.start.speed_mps
            on_turn = (t >= planned.start_time_s - STEP_S) & (t <= end_s + STEP_S)
            truncation[on_turn] += STEP_S ** 2 * v * w * w / 6.0
            jump = v * w
        elif segment.kind == SegmentKind.ACCELERATE:
            jump = abs(segment.end_speed_mps - planned.start.speed_mps) / segment.duration_s
        else:
            continue
        for edge in (planned.start_time_s, end_s):
            near = np.abs(t - edge) <= STEP_S
            truncation[near] += jump * STEP_S / 4.0
    return rounding, truncation


def test_a_gpx_without_speed_and_course_gives_the_scripted_velocity_within_the_rounding_bound(voyage, tmp_path):
    scenario, track = voyage
    path = tmp_path / 'phone.gpx'
    write_gpx(track, path, velocity=False, decimals=DECIMALS)
    read = parse_track(path.read_bytes(), str(path), 'gpx')
    assert read.rejections == () and len(read.track) == len(track)
    got = read.track
    rounding, truncation = bound_mps(scenario, track)
    bound = rounding + truncation
    speed_error = np.abs(got.speed_mps - track.speed_mps)
    course_error = np.abs(wrap_pi(got.course_rad - track.course_rad))
    assert np.all(speed_error <= bound)
    assert np.all(course_error <= np.arcsin(np.minimum(1.0, bound / track.speed_mps)))
    # The positions were rounded, and the rounding term is what the cruises use of the bound.
    cruising = truncation == 0.0
    assert speed_error[cruising].max() > 0.2 * rounding[cruising].min()
    assert np.all(np.isnan(got.heading_rad))


def test_the_derived_track_plays_through_the_estimator_with_its_turn_and_speed_change(voyage, tmp_path):
    scenario, track = voyage
    path = tmp_path / 'phone.gpx'
    write_gpx(track, path, velocity=False, decimals=DECIMALS)
    read = parse_track(path.read_bytes(), str(path), 'gpx')
    route = measured_route(read.track, EstimatorConfig(smoothing_time_s=10.0), scenario.earth)
    kinds = [p.segment.kind for p in route.planned]
    assert SegmentKind.TURN in kinds and SegmentKind.ACCELERATE in kinds


def test_with_speed_and_course_given_nothing_is_derived(voyage, tmp_path):
    _, track = voyage
    path = tmp_path / 'plotter.gpx'
    write_gpx(track, path)
    got = parse_track(path.read_bytes(), str(path), 'gpx').track
    assert np.allclose(got.speed_mps, track.speed_mps, rtol=0.0, atol=1e-11)
    assert np.allclose(wrap_pi(got.course_rad - track.course_rad), 0.0, rtol=0.0, atol=1e-12)


@pytest.mark.parametrize('speed_kn', [0.0, 0.3])
def test_below_the_course_speed_the_derived_course_is_not_trusted_and_the_fix_is_kept(tmp_path, speed_kn):
    """A moored or drifting ship: the course is NaN (noise there, the estimator's rule), no fix is rejected."""
    track = straight(30, speed_kn=speed_kn, course_deg=70.0)
    path = tmp_path / 'moored.gpx'
    write_gpx(track, path, velocity=False, decimals=DECIMALS)
    read = parse_track(path.read_bytes(), str(path), 'gpx')
    assert read.rejections == () and len(read.track) == 30
    assert np.all(read.track.speed_mps < MIN_COURSE_SPEED_MPS)
    assert np.all(np.isnan(read.track.course_rad))
    assert np.allclose(read.track.speed_mps, speed_kn * KNOT_MPS, rtol=0.0, atol=0.02)


def test_uneven_steps_are_exact_on_a_uniformly_accelerated_path():
    """The three-point difference for uneven steps is exact on a quadratic path (float64 positions of
    0.17 rad hold 2e-10 m, so 1e-8 m/s is their resolution over the shortest step)."""
    t_s = np.array([0.0, 0.7, 2.0, 2.4, 4.0, 6.5])
    v0, a = 3.0, 0.2                                    # northward, m/s and m/s^2
    r = 6_371_000.0
    north_m = v0 * t_s + 0.5 * a * t_s ** 2
    speed, course = ground_velocity(EPOCH_NS + np.round(t_s * 1e9).astype(np.int64),
                                    math.radians(10.0) + north_m / r, np.full(t_s.size, 0.3), r)
    inner = slice(1, -1)
    assert np.allclose(speed[inner], (v0 + a * t_s)[inner], rtol=0.0, atol=1e-8)
    assert np.allclose(course[inner], 0.0, rtol=0.0, atol=1e-8)
    # The first and last fix take the one-sided difference, off by a h / 2.
    assert speed[0] == pytest.approx(v0 + a * t_s[1] / 2.0, abs=1e-8)
    assert speed[-1] == pytest.approx(v0 + a * (t_s[-1] + t_s[-2]) / 2.0, abs=1e-8)


def test_a_step_that_does_not_advance_in_time_leaves_the_two_fixes_about_it_without_a_velocity():
    stamps = EPOCH_NS + np.array([0, 1, 1, 2, 3], dtype=np.int64) * 1_000_000_000
    lat = math.radians(45.0) + np.arange(5) * 1e-6
    speed, _ = ground_velocity(stamps, lat, np.zeros(5))
    assert np.isnan(speed[1]) and np.isnan(speed[2])
    assert np.all(np.isfinite(speed[[0, 3, 4]]))

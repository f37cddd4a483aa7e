"""The live follower: measured motion, sample by sample, to the compass's sample blocks.

ROS- and socket-free: the node hands over each MotionSample with its arrival time
(a monotonic clock's ns) and polls for the SampleBlocks that have become final; they
are the simulator's own (:meth:`gyrocompass_sim.sim.simulator.Simulator.block`: the
same sampling of Koshlyakov (1962), eqs. (1.3)-(1.7), the corrector and the heading
noise), so MessageFactory encodes them unchanged. Samples fall at t_k = k /
publish_rate_hz s after the epoch, the first accepted sample's stamp.

Rules:

1. **A growing route.** The causal estimator (:mod:`gyrocompass_sim.motion.live_estimator`)
   fixes one cubic piece per input sample. The fixed pieces are cut into spans, each from
   a knot to the first knot in a later publish interval (floor(t publish_rate_hz) larger:
   one knot interval while the input is no faster than the output), and each span is one
   segment of the integrator's route: its DOP853 solver has t_bound = the span's last knot
   and the next starts there from its state, with the same first-order form
   (_first_order_rhs), v_N, v_E and their exact derivatives from the pieces, continuous
   across input samples. Which solver steps are taken depends only on the knots, never on
   how samples were grouped into offer() calls or when blocks() was called: same bits.
   A sample is emitted once its span is closed.
2. **Causal segment labels.** The file estimator labels knot intervals (``interval_kinds``)
   and merges runs shorter than min_segment_s into the run before (the first run, if short,
   into the one after). A run's label is final once the run has lasted min_segment_s or
   has ended; a sample is emitted only once its interval's label is final. So output is
   delayed (up to min_segment_s after a change of label), never shifted: every block
   carries the stamps of the motion it comes from, and every label emitted is the label
   ``interval_kinds`` gives over the whole route at the end.
3. **Stability verdicts.** Frozen-time everywhere: a sample with |Omega| >= nu is UNSTABLE
   (Koshlyakov (1962), (2.3)). On a turn, also Floquet's verdict (``analyse_turn``) on the
   steady turn of the measured mean rate and speed so far, while the rate stays steady: the
   turn's checkpoints fall every TURN_VERDICT_EVERY_S of it; the samples of knot intervals
   starting in [n, n + 1) checkpoints after the turn's start (at least 1) take the verdict
   at checkpoint n, judged on the knots from RAMP_LAGS lag_s after the turn's start to
   RAMP_LAGS lag_s before the checkpoint (where the estimator's window has the turn's
   ramps in it); the turn is steady there when the rate of turn at every knot stays within
   STEADY_FRACTION of the mean rate, and only then does Floquet's verdict apply. Those knots
   are read once, as the checkpoints pass them (_TurnSums: the first knot's time, heading and
   position, running extremes of the rate, the sum of the speeds), so a circulation of any
   length costs the same per checkpoint and keeps no knots behind the last one. The
   scripted mode's growth verdict on a finite cruise or speed change needs the segment's
   whole duration, which live input does not know: live, those segments have the
   frozen-time verdict of the open-ended cruise.
4. **Hold on stale input.** After motion.timeout_s of arrival time with no accepted
   sample, the last motion is held: synthetic samples at the last input spacing, stamps =
   last stamp + elapsed arrival time - timeout_s, constant velocity and heading, the
   position dead reckoned, are fed to the estimator, so headings keep coming at the
   publish rate, timeout_s + the estimator's lag behind real time, and ``holding`` is
   True. (Held after a turn, the motion changes label: like any change of label that
   delays output by up to min_segment_s.) Running timeout_s behind lets input that
   returns with stamps up to timeout_s late land after the held motion; it is screened
   against the last real sample and continues from the held motion, and a sample whose
   stamp is not after the held motion is rejected with a reason.
5. **Refusals.** As the scripted mode refuses a route: a sample at |latitude| >= 89.9 deg,
   or where V = R U cos(phi) + v_E falls below 1 % of R U (alpha* = v_N / V singular), is
   rejected with a reason, and the follower goes on.

Measured (tests/motion/test_live_follow.py, the shipped scenarios shortened): exact input
gives the scripted heading error within 2.0e-3 deg at 1 Hz and 2.7e-3 deg at 10 Hz (the
window's cubic smooths the corners where a turn starts and ends), bound 0.01 deg, with the
same status. 1 Hz input with
GNSS-like noise (0.05 kn, 0.2 deg, 3 m; a 660 s route with a turn and a speed change,
seeds 1-5) gives at most 0.024 deg of heading error difference and 0.54 nu of Omega
difference at lag_s 1 (three samples a window: no smoothing), 0.012 deg and 0.20 nu at
lag_s 5 (the window's least-squares cubic smooths; the table for lag_s 1-20 is in
:mod:`gyrocompass_sim.motion.live_estimator`); bounds 0.05 deg and 0.8 nu, 0.02 deg and
0.3 nu. Memory: spans are forgotten once emitted, knots once no later block reads them
(a turn's from the last checkpoint judged; the first knot of every run is kept), so steady
100 Hz input keeps a window's worth: memory after 300 and after 1200 samples differs by less
than 16 kB (0.75 kB a sample if every one were kept); on a 100 Hz turn, after 20 s and after
80 s, by 9 kB (1.8 MB while a turn's verdicts read it from its start), and the knots read
per 10 s of the turn stay at about 4500 (they grew by 1000 every 10 s).
offer() + blocks() per sample of 100 Hz input in steady cruise, 10 Hz out (samples 2000-4000):
median 0.47 to 0.54 ms, p99 2.2 to 3.0 ms of the thread's CPU time, on 2 cores shared by
five busy processes; the p99 is the polls that emit: Simulator.block takes 1.4 ms a call,
0.86 ms of it the integrator's new solver and steps over the span. On a steady 1 deg/s turn
(100 Hz in, 10 Hz out, polls from 40 s to 620 s): median 0.47 ms, p99 2.2 ms, max 9.5 ms, the
same as in cruise but for the polls at a checkpoint (one in 1000), 5 to 10 ms, 2 ms of it
analyse_turn; reading the turn from its start at each checkpoint would cost 0.41 s there
600 s into the turn. The poll at which a run's label becomes final emits the samples its
label held back (rule 2: up to min_segment_s of them, 100 at 10 Hz) at once, 36 to 74 ms
(one with a 36 ms full collection of Python's garbage collector in it): a delay by design.
"""

from __future__ import annotations

import bisect
import dataclasses
import math

import numpy as np

from gyrocompass_sim.motion.config import MotionConfig
from gyrocompass_sim.motion.estimator import interval_kinds
from gyrocompass_sim.motion.live_estimator import Tail
from gyrocompass_sim.motion.live_input import LiveInput
from gyrocompass_sim.motion.samples import MotionSample
from gyrocompass_sim.physics.angles import wrap_2pi
from gyrocompass_sim.physics.earth import Earth
from gyrocompass_sim.physics.measured_route import MeasuredMotion, MeasuredSegment, longitudes_at_knots
from gyrocompass_sim.physics.motion import (MAX_ABS_LATITUDE_RAD, MIN_EASTWARD_SPEED_FRACTION_OF_RU,
                                            PlannedSegment, Segment, SegmentKind, ShipState, carried,
                                            eastward_inertial_speed)
from gyrocompass_sim.physics.stability_floquet import UNSTABLE as UNSTABLE_VERDICT, analyse_turn
from gyrocompass_sim.sim.params import ConfigError, MotionSource
from gyrocompass_sim.sim.scenario import Scenario
from gyrocompass_sim.sim.simulator import BLOCK_S, UNSTABLE, KoshlyakovGyro, SampleBlock, Simulator

TURN_VERDICT_EVERY_S = 10.0
RAMP_LAGS = 2.0
STEADY_FRACTION = 0.1


@dataclasses.dataclass(frozen=True)
class LiveSegment(MeasuredSegment):
    """A stretch of one labelled segment of live motion, with the turn verdict of its samples.

    ``motion`` covers the knot intervals of the stretch only; ``segment.duration_s`` is inf
    (live input does not know when a segment will end).
    """

    floquet_judged: bool = False
    turn_unstable: bool = False
    t_s: np.ndarray | None = None

    def kinematics(self, tau_s):
        """At the stretch's own sample times ``t_s`` (tau_s = t_s - start_time_s): start_time_s + tau_s need
        not give t_s back bit for bit, and the knot interval a time falls in must not depend on the stretch.
        Without ``t_s``, at start_time_s + tau_s (within the stretch's knots)."""
        if self.t_s is None:
            return super().kinematics(tau_s)
        return self.motion.kinematics(self.t_s)


class KnotRoute:
    """The fixed spans of live motion, one segment each: the route the integrator steps along.

    ``planned[i]`` is span i; those before :meth:`drop_before` are forgotten.
    """

    def __init__(self, start: ShipState, earth: Earth):
        self.start = start
        self.earth = earth
        self.planned = _Pieces()

    @property
    def maneuvers_duration_s(self) -> float:
        """The end of the fixed motion, s."""
        return self.planned.end_time_s


class LabelledRoute:
    """The labelled segments of live motion emitted so far: what MessageFactory reads of a route.

    ``planned[i]`` is segment i (its kind, start and index; its duration inf, as live input
    does not know when a segment will end), from the first block that has a sample of it.
    """

    def __init__(self, start: ShipState, earth: Earth):
        self.start = start
        self.earth = earth
        self.planned: list = []
        self.maneuvers_duration_s = 0.0

    def segment_at(self, t_s: float) -> MeasuredSegment:
        """The segment in progress at ``t_s`` (s), among those emitted."""
        k = bisect.bisect_right([p.start_time_s for p in self.planned], t_s) - 1
        return self.planned[max(k, 0)]


class _Pieces(Tail):
    """The spans: a Tail that knows where the last one ends."""

    def __init__(self):
        super().__init__()
        self.end_time_s = 0.0

    def append(self, piece: MeasuredSegment) -> None:
        super().append(piece)
        self.end_time_s = piece.end_time_s


class _KnotwiseStates:
    """The integrator's states_at over several spans (``times_s``: their starts): one call per span, joined."""

    def __init__(self, integrator, times_s: Tail):
        self.integrator = integrator
        self.times_s = times_s

    def states_at(self, t_s: np.ndarray) -> np.ndarray:
        a = bisect.bisect_right(self.times_s, t_s[0], lo=self.times_s.offset)
        b = bisect.bisect_right(self.times_s, t_s[-1], lo=a)
        cuts = np.searchsorted(t_s, self.times_s[a:b], side='left')
        parts = [p for p in np.split(t_s, cuts) if p.size]
        return np.concatenate([self.integrator.states_at(p) for p in parts], axis=1)


class _LiveGyro(KoshlyakovGyro):
    """KoshlyakovGyro on live motion: Floquet's verdict where a LiveSegment has one, else frozen-time (2.3)."""

    def __init__(self, scenario: Scenario, times_s: Tail):
        super().__init__(scenario)
        self.integrator = _KnotwiseStates(self.integrator, times_s)

    def _periodic_unstable(self, planned: LiveSegment) -> bool:
        return planned.turn_unstable

    def _status(self, planned, x, big_v, omega, t) -> np.ndarray:
        status = super()._status(planned, x, big_v, omega, t)
        if planned.floquet_judged:
            return status
        return np.where(np.abs(omega) >= self.nu, UNSTABLE, status).astype(np.uint8)


class _TurnSums:
    """What rule 3's verdicts read of one turn's judged knots, kept as they are passed: the turn is judged
    on knots a..b (b growing checkpoint by checkpoint), and only a's time, heading and position, the
    extremes of the rate of turn at a..b-1 and the sum of the speeds there are needed, so each knot is read
    once and none need be kept behind b.

    Args:
        a: the first judged knot.
        t_s: its time, s.
        state: its (latitude, longitude, wrapped heading) and 0 speed (the mean speed replaces it).
        psi_rad: its unwrapped heading, rad.
    """

    def __init__(self, a: int, t_s: float, state: ShipState, psi_rad: float):
        self.a = a
        self.t_s = t_s
        self.state = state
        self.psi_rad = psi_rad
        self.b = a                  # knots a..b-1 are summed
        self.rate_min = math.inf
        self.rate_max = -math.inf
        self.speed_sum = 0.0

    def advance(self, b: int, values: np.ndarray, slopes: np.ndarray) -> None:
        """Add knots self.b..b-1, whose (values, slopes) are given (LiveEstimator.knot_values)."""
        if values.shape[1]:
            self.rate_min = min(self.rate_min, float(np.min(slopes[2])))
            self.rate_max = max(self.rate_max, float(np.max(slopes[2])))
            self.speed_sum += float(np.sum(np.hypot(values[0], values[1])))
        self.b = b

    def max_rate_deviation(self, mean_rate: float) -> float:
        """max |rate - mean_rate| over the knots summed: the same bits as over every rate (rounding is
        monotone, so the extremes of rate - mean_rate are those of the extreme rates)."""
        return max(abs(self.rate_max - mean_rate), abs(self.rate_min - mean_rate))


class CausalLabels:
    """The labels of knot intervals as they become final (rule 2 of the module docstring).

    Fed the raw label of each knot interval in order (``add``); the merge is that of
    :func:`gyrocompass_sim.motion.estimator.interval_kinds`, done as runs close. It reads the
    times of the runs' first knots and of the open run's last, never those in between.


    Args:
        times_s: the knot times (a Tail: runs keep their first knot's time pinned there).
        min_segment_s: runs shorter than this merge into a neighbour, s.
        pin: called with the first knot of each raw run as it opens (the knots a run's label reads later).
    """

    def __init__(self, times_s: Tail, min_segment_s: float, pin=None):
        self.times_s = times_s
        self.min_segment_s = min_segment_s
        self._pin = pin
        self._merged: list = []     # [label, first interval, end interval) of merged runs of closed raw runs
        self._settled = False       # whether the first merged run can no longer be absorbed by the second
        self._open: list | None = None   # the raw run still going on

    def _long(self, i: int, j: int) -> bool:
        return self.times_s[j] - self.times_s[i] >= self.min_segment_s

    def _merge(self, merged: list, settled: bool, run: list) -> bool:
        label, i, j = run
        if merged and (not self._long(i, j) or merged[-1][0] == label):
            merged[-1][2] = j
            return settled
        if len(merged) == 1 and not settled:
            if not self._long(0, merged[0][2]):
                merged.pop()
                i = 0
            settled = True
        merged.append([label, i, j])
        return settled

    def add(self, label: str) -> None:
        """The raw label of the next knot interval."""
        if self._open is not None and self._open[0] == label:
            self._open[2] += 1
            return
        i = self._open[2] if self._open is not None else 0
        if self._open is not None:
            self._settled = self._merge(self._merged, self._settled, self._open)
        if self._pin is not None:
            self._pin(i)
        self._open = [label, i, i + 1]

    def reads(self) -> set:
        """The knots whose times the labels may still read: the open run's start, and 0 until the first
        run is settled."""
        out = {self._open[1]} if self._open is not None else set()
        return out if self._settled else out | {0}

    def final(self) -> tuple:
        """(F, runs): intervals 0..F-1 have final labels; runs [label, first, end) cover them, in order."""
        if self._open is None:
            return 0, []
        merged = [list(r) for r in self._merged]
        label, s, e = self._open
        if self._long(s, e):
            self._merge(merged, self._settled, [label, s, e])
            return e, merged
        if merged and (self._settled or len(merged) > 1 or self._long(0, merged[0][2])):
            return s, merged
        return 0, []


class LiveFollower:
    """Live motion samples in, the compass's final sample blocks out (see the module docstring).

    Args:
        scenario: validated, motion.source ros or nmea, model koshlyakov.
        config: the motion parameters (``motion_config(scenario.parameter_dict)``).
        earth: the Earth model (default: the scenario's).

    Raises:
        ConfigError: one line, for a scenario that cannot follow live motion.
    """

    def __init__(self, scenario: Scenario, config: MotionConfig, earth: Earth | None = None):
        if config.source not in (MotionSource.ROS, MotionSource.NMEA):
            raise ConfigError(f'parameter motion.source = {config.source.value!r}: live input needs '
                              "motion.source 'ros' or 'nmea'")
        if scenario.model != 'koshlyakov':
            raise ConfigError(f'parameter model = {scenario.model!r}: only koshlyakov follows a moving ship')
        self.earth = earth if earth is not None else scenario.earth
        self._base = scenario
        self.config = config
        self._input = LiveInput(config.live, config.timeout_s, self.earth)
        self._estimator = self._input.estimator
        self._labels_config = config.live.labels
        self._times = self._estimator.times_s
        self._lat = Tail()        # phi at each knot, rad
        self._lon = Tail()        # lambda at each knot, rad
        self._labels = CausalLabels(self._times, self._labels_config.min_segment_s, self._pin)
        self._rate_hz = scenario.publish_rate_hz
        self._last_k = (math.floor(scenario.duration_s * self._rate_hz + 1e-9) if scenario.duration_s > 0.0
                        else math.inf)
        self._route: KnotRoute | None = None
        self._labelled: LabelledRoute | None = None
        self._scenario: Scenario | None = None
        self._sim: Simulator | None = None
        self._pieces_done = 0     # knot intervals labelled
        self._span_first = 0      # the first knot of the span not yet closed
        self._span_starts = Tail()     # t of each closed span's first knot, s
        # interval_kinds with no merging: each knot interval's own label.
        self._raw_labels = dataclasses.replace(self._labels_config, min_segment_s=0.0)
        self._next_k = 0
        self._verdicts: dict = {}
        self._turn_sums: dict = {}    # (run index, first knot) -> _TurnSums of a turn being judged
        self._last_real: MotionSample | None = None
        self._hold_step_ns = round(1e9 / self._rate_hz)
        self._held = 0          # synthetic samples fed since the last real one
        self._holding = False
        self._refused = 0

    # -- input ---------------------------------------------------------------------------------

    @property
    def accepted(self) -> int:
        """Samples accepted so far."""
        return self._input.accepted

    @property
    def rejected(self) -> int:
        """Samples rejected so far."""
        return self._input.rejected + self._refused

    @property
    def epoch_ns(self) -> int | None:
        """The first accepted sample's stamp, ns; None before it."""
        first = self._estimator.first
        return first.stamp_ns if first is not None else None

    @property
    def holding(self) -> bool:
        """Whether the last motion is held (input stale, rule 4)."""
        return self._holding

    def stale(self, now_ns: int) -> bool:
        """Whether no sample has been accepted for motion.timeout_s of arrival time before ``now_ns``."""
        return self._input.stale(now_ns)

    def offer(self, sample: MotionSample, arrival_ns: int) -> str | None:
        """Screen ``sample`` (arrived at ``arrival_ns``) and feed it to the estimator; why it was rejected, or None."""
        self._hold_until(arrival_ns)
        reason = self._refusal(sample)
        if reason is not None:
            self._refused += 1
            return reason
        last = self._last_real
        reason = self._input.offer(sample, arrival_ns)
        if reason is None:
            if last is not None and not self._held:
                self._hold_step_ns = min(sample.stamp_ns - last.stamp_ns, self._input.timeout_ns)
            self._last_real = sample
            self._held = 0
            self._holding = False
        return reason

    def _refusal(self, s: MotionSample) -> str | None:
        """Rules 4 and 5: a stamp inside the held motion, or a route the scripted mode would refuse."""
        last_ns = self._estimator.last_stamp_ns
        if self._held and s.stamp_ns <= last_ns:
            return f'stamp not after the held motion already fed ({(last_ns - s.stamp_ns) * 1e-9:.3f} s before its end)'
        if not (math.isfinite(s.latitude_rad) and math.isfinite(s.speed_mps)):
            return None
        if abs(s.latitude_rad) >= MAX_ABS_LATITUDE_RAD:
            return f'latitude {math.degrees(s.latitude_rad):.2f} deg: |latitude| must stay below 89.9 deg'
        v_east = s.speed_mps * math.sin(s.course_rad) if math.isfinite(s.course_rad) else 0.0
        big_v = float(eastward_inertial_speed(s.latitude_rad, v_east, self.earth))
        v_min = MIN_EASTWARD_SPEED_FRACTION_OF_RU * self.earth.radius_m * self.earth.rotation_rate_rad_s
        if big_v < v_min:
            return (f'V = R U cos(phi) + v_E = {big_v:.2f} m/s, below {v_min:.2f} m/s: the eastward motion cancels '
                    "the Earth's rotation")
        return None

    def _hold_until(self, now_ns: int) -> None:
        """Rule 4: feed the held motion up to ``now_ns`` if the input is stale."""
        last = self._last_real
        if last is None or not self._input.stale(now_ns):
            return
        self._holding = True
        # The held motion runs timeout_s behind real time, so that input returning with stamps up to
        # timeout_s late still lands after it.
        until_ns = last.stamp_ns + (now_ns - self._input.last_arrival_ns) - self._input.timeout_ns
        course = last.course_rad if math.isfinite(last.course_rad) else 0.0
        v_north, v_east = last.speed_mps * math.cos(course), last.speed_mps * math.sin(course)
        while last.stamp_ns + (self._held + 1) * self._hold_step_ns <= until_ns:
            self._held += 1
            lat, lon = carried(last.latitude_rad, last.longitude_rad, v_north, v_east,
                               self._held * self._hold_step_ns * 1e-9, self.earth)
            self._estimator.add(MotionSample(last.stamp_ns + self._held * self._hold_step_ns, lat, lon,
                                             last.speed_mps, last.course_rad, last.heading_rad))

    # -- the route -----------------------------------------------------------------------------

    @property
    def scenario(self) -> Scenario:
        """The scenario on the live route so far (what MessageFactory needs); the given one before any motion.

        Its route is the LabelledRoute of the segments emitted so far, growing as blocks are emitted.
        """
        return self._scenario if self._scenario is not None else self._base

    def _take_pieces(self) -> None:
        """The newly fixed knot intervals: their raw labels to the labels, and every span they close onto
        the integrator's route (a span: from a knot to the first knot in a later publish interval)."""
        last = self._estimator.knots_fixed - 1
        done = self._pieces_done
        if last <= done:
            return
        v_north, v_east, heading = self._estimator.cubics(done, last)
        motion = MeasuredMotion(v_north, v_east, heading, self._estimator_start())
        for label in interval_kinds(v_north.breaks_s, motion, self._raw_labels):
            self._labels.add(label)
        self._pieces_done = last
        rate = self._rate_hz
        for j in range(done + 1, last + 1):
            if math.floor(self._times[j] * rate) > math.floor(self._times[self._span_first] * rate):
                self._close_span(self._span_first, j)
                self._span_first = j

    def _estimator_start(self) -> ShipState:
        first = self._estimator.first
        return ShipState(first.latitude_rad, first.longitude_rad, 0.0, first.speed_mps)

    def _close_span(self, a: int, b: int) -> None:
        """Knots a..b as one segment of the integrator's route, and the position at its knots."""
        v_north, v_east, heading = self._estimator.cubics(a, b)
        if a == 0:
            self._lat.append(self._estimator.first.latitude_rad)
            self._lon.append(self._estimator.first.longitude_rad)
        start = ShipState(self._lat[a], self._lon[a], float(wrap_2pi(heading.coefficients[3, 0])),
                          math.hypot(v_north.coefficients[3, 0], v_east.coefficients[3, 0]))
        motion = MeasuredMotion(v_north, v_east, heading, start)
        lat = motion.latitudes_at_knots(self.earth)
        self._lat.extend(lat[1:].tolist())
        self._lon.extend(longitudes_at_knots(motion, lat, self.earth)[1:].tolist())
        t0, t1 = self._times[a], self._times[b]
        span = MeasuredSegment(len(self._span_starts), Segment(SegmentKind.CRUISE, _duration(t0, t1)), t0, start,
                               motion)
        self._span_starts.append(t0)
        if self._route is None:
            self._start_route(start, span)
        else:
            self._route.planned.append(span)

    def _start_route(self, start: ShipState, span: MeasuredSegment) -> None:
        self._route = KnotRoute(start, self.earth)
        self._route.planned.append(span)
        self._labelled = LabelledRoute(start, self.earth)
        self._scenario = dataclasses.replace(self._base, route=self._labelled, start=start, segments=())
        # The simulator runs open-ended on the spans: the follower itself stops at duration_s.
        self._sim = Simulator(dataclasses.replace(self._base, route=self._route, start=start, segments=(),
                                                  duration_s=0.0))
        self._sim.gyro = _LiveGyro(self._sim.scenario, self._span_starts)

    # -- the output ----------------------------------------------------------------------------

    def blocks(self, now_ns: int) -> list[SampleBlock]:
        """Every SampleBlock whose samples are now final, in order, each sample once (``now_ns``: monotonic ns).

        Raises SimulationDiverged, as the scripted mode does, when the compass leaves the small-motion model.
        """
        self._hold_until(now_ns)
        self._take_pieces()
        final, runs = self._labels.final()
        if min(final, self._span_first) == 0:
            return []
        end_k = min(self._first_k_from(self._times[min(final, self._span_first)]), self._last_k + 1)
        out = []
        run_index = 0
        while self._next_k < end_k:
            k0 = self._next_k
            t0 = k0 / self._rate_hz
            i0 = bisect.bisect_right(self._times, t0, lo=self._times.offset) - 1
            while runs[run_index][2] <= i0:
                run_index += 1
            label, first, end = runs[run_index]
            stop_s = min(self._times[end], (math.floor(t0 / BLOCK_S) + 1) * BLOCK_S)
            verdict = (False, False, 0.0)
            if label == SegmentKind.TURN.value:
                judged = self._turn_verdict(run_index, first, i0, end)
                if judged is None:
                    break   # its checkpoint is not fixed yet
                verdict, until = judged
                stop_s = min(stop_s, self._times[until])
            k1 = min(max(self._first_k_from(stop_s), k0 + 1), end_k)
            out.append(self._block(run_index, label, first, verdict, k0, k1))
            self._next_k = k1
        self._forget(final, runs)
        return out

    def _pin(self, k: int) -> None:
        """Keep knot k's time and position for good: the first knot of a run (its start, its length)."""
        for part in (self._times, self._lat, self._lon):
            part.pin(k)

    def _forget(self, final: int, runs: list) -> None:
        """Forget what no later block reads: spans before the one of the last sample emitted, and knots
        before the first of: the next sample's knot, the first knot whose label is not final (a run may
        start there), and the first knot of a turn the next sample may fall in (its verdicts read the
        turn from its start). Runs' first knots stay pinned."""
        last_t = (self._next_k - 1) / self._rate_hz
        span = bisect.bisect_right(self._span_starts, last_t, lo=self._span_starts.offset) - 1
        self._route.planned.drop_before(span)
        self._span_starts.drop_before(span)
        i_next = bisect.bisect_right(self._times, self._next_k / self._rate_hz, lo=self._times.offset) - 1
        keep = min(i_next, final, self._pieces_done, self._span_first)
        index = next((j for j, r in enumerate(runs) if r[2] > i_next), len(runs) - 1)
        label, first, _ = runs[index]
        if label == SegmentKind.TURN.value:
            sums = self._turn_sums.get((index, first))
            keep = min(keep, sums.b if sums is not None else first)
        self._estimator.forget_before(keep)   # it keeps the times its windows still need
        self._lat.drop_before(keep)
        self._lon.drop_before(keep)
        # Later blocks read the first knots of this run and those after it.
        pinned = self._labels.reads() | {r[1] for r in runs[index:]}
        for part in (self._times, self._lat, self._lon):
            part.unpin_except(pinned)
        # The segments before the next sample's are done: so are their turn verdicts.
        self._verdicts = {key: v for key, v in self._verdicts.items() if key[0] >= index}
        self._turn_sums = {key: v for key, v in self._turn_sums.items() if key[0] >= index}

    def _first_k_from(self, t_s: float) -> int:
        """The first sample number k with k / rate >= t_s."""
        k = max(math.ceil(t_s * self._rate_hz) - 1, 0)
        while k / self._rate_hz < t_s:
            k += 1
        return k

    def _block(self, index: int, label: str, first: int, verdict: tuple, k0: int, k1: int) -> SampleBlock:
        judged, turn_unstable, turn_rate_rad_s = verdict
        ks = np.arange(k0, k1, dtype=np.uint64)
        t = ks / self._rate_hz
        a = bisect.bisect_right(self._times, t[0], lo=self._times.offset) - 1
        b = bisect.bisect_right(self._times, t[-1], lo=a)
        v_north, v_east, heading = self._estimator.cubics(a, b)
        motion = MeasuredMotion(v_north, v_east, heading, ShipState(self._lat[a], self._lon[a], 0.0, 0.0))
        planned = LiveSegment(index, Segment(label, math.inf, turn_rate_rad_s), self._times[first],
                              ShipState(self._lat[first], self._lon[first], 0.0, 0.0), motion, judged, turn_unstable, t)
        if index == len(self._labelled.planned):
            self._labelled.planned.append(dataclasses.replace(planned, t_s=None))
        self._labelled.maneuvers_duration_s = float(t[-1])
        return self._sim.block(planned, ks, t)

    def _turn_verdict(self, index: int, first: int, i: int, end: int) -> tuple | None:
        """((steady, Floquet says UNSTABLE, mean rate), the knot where the next checkpoint's verdict takes over)
        for knot interval i of the turn starting at knot ``first``; None while the checkpoint is not fixed."""
        n = max(1, math.floor((self._times[i] - self._times[first]) / TURN_VERDICT_EVERY_S))
        key = (index, n)
        if key not in self._verdicts:
            checkpoint = self._checkpoint(index, first, n)
            if checkpoint is None:
                return None
            # Samples come in order: no later one reads an earlier checkpoint of this turn.
            self._verdicts = {k: v for k, v in self._verdicts.items() if k[0] != index or k[1] > n}
            self._verdicts[key] = self._floquet(index, first, checkpoint)
        following = self._checkpoint(index, first, n + 1)
        return self._verdicts[key], min(following if following is not None else end, end)

    def _checkpoint(self, index: int, first: int, n: int) -> int | None:
        """The first knot n checkpoints after knot ``first`` (run ``index``); None if not fixed yet."""
        t_first = self._times[first]
        # Knots before the last judged one (forgotten) all come before the checkpoint being sought.
        sums = self._turn_sums.get((index, first))
        lo = sums.b if sums is not None else first
        j = bisect.bisect_left(self._times, n * TURN_VERDICT_EVERY_S, lo=lo, key=lambda t: t - t_first)
        return j if j < self._estimator.knots_fixed else None

    def _floquet(self, index: int, first: int, checkpoint: int) -> tuple:
        """(steady, Floquet says UNSTABLE on the steady turn of the mean rate and speed judged at ``checkpoint``,
        that mean rate); not steady: (False, False, the mean rate)."""
        ramp_s = RAMP_LAGS * self.config.live.lag_s
        key = (index, first)
        sums = self._turn_sums.get(key)
        if sums is None:
            a = bisect.bisect_left(self._times, self._times[first] + ramp_s, lo=first)
            lo = first
        else:
            a, lo = sums.a, sums.b
        b = bisect.bisect_right(self._times, self._times[checkpoint] - ramp_s, lo=lo, hi=checkpoint + 1) - 1
        if b - a < 1:
            return False, False, 0.0
        if sums is None:
            values, _ = self._estimator.knot_values(a, a + 1)
            psi_a = float(values[2, 0])
            sums = _TurnSums(a, self._times[a], ShipState(self._lat[a], self._lon[a], float(wrap_2pi(psi_a)), 0.0),
                             psi_a)
            self._turn_sums[key] = sums
        sums.advance(b, *self._estimator.knot_values(sums.b, b))
        heading = self._estimator.cubics(b - 1, b)[2]
        psi_b = float(heading.value_and_rate(heading.breaks_s[-1])[0])
        mean_rate = (psi_b - sums.psi_rad) / (self._times[b] - sums.t_s)
        steady = (abs(mean_rate) >= self._labels_config.turn_rate_rad_s
                  and sums.max_rate_deviation(mean_rate) <= STEADY_FRACTION * abs(mean_rate))
        if not steady:
            return False, False, mean_rate
        turn = PlannedSegment(index, Segment(SegmentKind.TURN, self._times[b] - sums.t_s, mean_rate), sums.t_s,
                              dataclasses.replace(sums.state, speed_mps=sums.speed_sum / (b - a)))
        analysis = analyse_turn(turn, self.earth.schuler_frequency_rad_s, self._base.gyro.damping, self.earth)
        return True, analysis.verdict == UNSTABLE_VERDICT, mean_rate


def _duration(t0_s: float, t1_s: float) -> float:
    """t1 - t0, nudged so that t0 + duration == t1 exactly: the integrator's segment ends on the next knot."""
    d = t1_s - t0_s
    while t0_s + d < t1_s:
        d = math.nextafter(d, math.inf)
    while t0_s + d > t1_s:
        d = math.nextafter(d, -math.inf)
    return d

"""The causal estimator for live input: motion samples, one by one, to cubic pieces fixed for good.

Samples arrive in time order. v_N = v cos(course), v_E = v sin(course) and the unwrapped
true heading are each reconstructed as cubic Hermite pieces with a knot at every sample:

- the value and the derivative at knot k are those at t_k of the least-squares polynomial
  of degree min(3, n - 1) through the n samples of the window centred on t_k: every
  sample with |t_j - t_k| <= ``lag_s``, and always the neighbours k - 1 and k + 1 (a
  local polynomial, Savitzky-Golay, smoother with a fixed lag; with more than four
  samples in the window it averages the noise, and it reproduces a cubic exactly);
- the piece over [t_{k-1}, t_k] is therefore fixed once a sample later than
  max(t_k + lag_s, t_{k+1}) has arrived, and never changes afterwards.

So v_N, v_E and the heading are C1 (their rates, hence Omega of Koshlyakov (1962),
eq. (1.5), continuous), the route up to the last fixed knot does not depend on later
samples, and feeding the same samples in any grouping gives the same bits. The output
lags the input by the window (lag_s, at least one sample spacing); the pieces keep
the samples' times, so the lag delays the output and does not shift it.

The window must hold more than four samples to smooth: at 1 Hz input lag_s 1 s gives
three (the quadratic through them, no smoothing). Measured on the follower
(tests/motion/test_live_follow.py: 1 Hz input with GNSS-like noise, 0.05 kn, 0.2 deg,
3 m, on a 660 s route with a 180 deg turn and a speed change, seeds 1-5), the largest
differences from the scripted compass, heading error / Omega:

=======  ==================  ==============
lag_s    heading error, deg  Omega, nu
=======  ==================  ==============
1        0.017 - 0.024       0.46 - 0.54
5        0.008 - 0.012       0.10 - 0.20
10       0.009 - 0.013       0.08 - 0.22
20       0.017 - 0.019       0.07 - 0.08
=======  ==================  ==============

(At lag_s 20 the cubic spans the turn's ends and the heading error grows with the bias.)
The wider window costs accuracy on exact input where the rate of turn jumps: on the
follower's 90 deg turns (1 Hz and 10 Hz) the heading error differs from the scripted one by
at most 2.7e-3 deg at lag_s 1, 5.2e-3 deg at 2, 7.8e-3 deg at 3, 0.013 deg at 5 and
0.027 deg at 10.

Memory: a sample is kept while a window still needs it, a knot until the consumer calls
``forget_before`` past it (the follower does, as it emits); the first knots of the runs
the consumer pins stay readable. So steady input at any rate keeps a window's worth.

The heading is HDT/THS/HDG where the sample gives it; otherwise the course over ground
stands in, except below ``min_course_speed_mps`` where the last heading is held (the
rule of :func:`gyrocompass_sim.motion.estimator.true_heading_samples`, causal).
"""

from __future__ import annotations

from dataclasses import dataclass
import bisect
import math

import numpy as np

from gyrocompass_sim.motion.estimator import EstimatorConfig, interval_kinds
from gyrocompass_sim.motion.samples import MotionSample
from gyrocompass_sim.physics.angles import wrap_2pi, wrap_pi
from gyrocompass_sim.physics.earth import EARTH, Earth
from gyrocompass_sim.physics.measured_route import MeasuredMotion, MeasuredRoute, PiecewiseCubic
from gyrocompass_sim.physics.motion import ShipState


@dataclass(frozen=True)
class LiveEstimatorConfig:
    """The causal estimator's settings (SI).

    Attributes:
        lag_s: half-width of the smoothing window, s, >= 0; the output lags the input by this
            (at least by one sample spacing).
        labels: the rules that label knot intervals turn / accelerate / cruise (its smoothing_time_s is unused).
    """

    lag_s: float = 1.0
    labels: EstimatorConfig = EstimatorConfig()


def hermite_coefficients(h_s: float, y0: float, y1: float, d0: float, d1: float) -> tuple:
    """The cubic on [0, h] with f(0) = y0, f(h) = y1, f'(0) = d0, f'(h) = d1, highest power first.

    Units: y in the unit of f, d in that unit per s, h in s. Returns (a, b, d0, y0) with
    f(x) = a x^3 + b x^2 + d0 x + y0.
    """
    a = (2.0 * (y0 - y1) + h_s * (d0 + d1)) / h_s ** 3
    b = (3.0 * (y1 - y0) - h_s * (2.0 * d0 + d1)) / h_s ** 2
    return a, b, d0, y0


def window_fit(t_s: np.ndarray, y: np.ndarray, centre_s: float) -> tuple:
    """(values, derivatives) at ``centre_s`` of the least-squares polynomials of degree min(3, n - 1)
    through (t_s, y): t_s shape (n,), y shape (n, m), one polynomial per column; each result shape (m,).

    The local polynomial (Savitzky-Golay) smoother of Savitzky & Golay (1964), on any spacing:
    with more than degree + 1 samples the fit averages the noise; on a cubic it is exact.
    """
    x = t_s - centre_s
    degree = min(3, x.size - 1)
    scale = max(float(np.max(np.abs(x))), 1e-9)
    coefficients = np.polynomial.polynomial.polyfit(x / scale, y, degree)
    if degree == 0:
        return coefficients[0], np.zeros_like(coefficients[0])
    return coefficients[0], coefficients[1] / scale


def window_derivative(t_s: np.ndarray, y: np.ndarray, centre_s: float) -> float:
    """d/dt at ``centre_s`` of the least-squares polynomial of degree min(3, n - 1) through (t_s, y), shape (n,)."""
    return float(window_fit(t_s, np.asarray(y, dtype=float)[:, None], centre_s)[1][0])


class Tail:
    """A list that forgets its head: item i (an absolute index) stays readable until ``drop_before(j > i)``,
    except the indices pinned with ``pin``, which stay readable for good.

    Reading a forgotten index raises IndexError, so a bisection over forgotten items fails loudly:
    bisect with ``lo=tail.offset`` (or later).
    """

    def __init__(self):
        self._items: list = []
        self.offset = 0
        self._pinned: set = set()
        self._kept: dict = {}

    def __len__(self) -> int:
        return self.offset + len(self._items)

    def __getitem__(self, i):
        if isinstance(i, slice):
            start, stop, _ = i.indices(len(self))
            if start < self.offset and start < stop:
                raise IndexError(f'items from {start} are forgotten (kept from {self.offset})')
            return self._items[start - self.offset:stop - self.offset]
        if i < 0:
            i += len(self)
        if i < self.offset:
            if i in self._kept:
                return self._kept[i]
            raise IndexError(f'item {i} is forgotten (kept from {self.offset})')
        return self._items[i - self.offset]

    def append(self, item) -> None:
        self._items.append(item)

    def extend(self, items) -> None:
        self._items.extend(items)

    def pin(self, i: int) -> None:
        """Keep item i readable after it is dropped (it need not exist yet)."""
        if i >= self.offset:
            self._pinned.add(i)

    def unpin_except(self, indices: set) -> None:
        """Of the pinned items already dropped, let go all but those at ``indices``."""
        self._kept = {j: item for j, item in self._kept.items() if j in indices}

    def drop_before(self, i: int) -> None:
        """Forget the items before index i (those already forgotten stay so)."""
        cut = min(max(i - self.offset, 0), len(self._items))
        for j in [j for j in self._pinned if j < self.offset + cut]:
            self._kept[j] = self._items[j - self.offset]
            self._pinned.discard(j)
        del self._items[:cut]
        self.offset += cut


class LiveEstimator:
    """Accumulates motion samples and fixes cubic pieces as their windows fill.

    Times are s since the first sample's stamp. ``add`` takes samples with strictly
    increasing stamps (the caller screens the input) and returns how many knots it fixed.
    Samples are kept while a window still needs them and knots until ``forget_before``
    (a consumer that reads the pieces once calls it; without it every knot stays).
    """

    def __init__(self, config: LiveEstimatorConfig = LiveEstimatorConfig(), earth: Earth = EARTH):
        self.config = config
        self.earth = earth
        self.first: MotionSample | None = None
        self._t = Tail()          # s since the first stamp, of every sample (= knot)
        self._stamp_ns = Tail()
        self._samples = Tail()    # (v_N, v_E, unwrapped heading) of each sample
        self._values = [Tail(), Tail(), Tail()]  # the smoothed values at the knots fixed so far
        self._slopes = [Tail(), Tail(), Tail()]  # derivatives at the knots fixed so far
        self._heading: float = math.nan
        self._start_heading_rad: float = math.nan
        self._keep_from = 0       # knots before this may be forgotten
        self._window_lo = 0       # the first sample of the window of the knot fixed last

    @property
    def knots_fixed(self) -> int:
        """Knots whose value and derivative are fixed; the pieces between them (knots_fixed - 1) are final."""
        return len(self._slopes[0])

    @property
    def fixed_until_ns(self) -> int | None:
        """The stamp up to which the motion is final, ns; None before the first piece."""
        return self._stamp_ns[self.knots_fixed - 1] if self.knots_fixed >= 2 else None

    def _heading_of(self, sample: MotionSample) -> float:
        heading = sample.heading_rad
        if not math.isfinite(heading):
            if sample.speed_mps >= self.config.labels.min_course_speed_mps and math.isfinite(sample.course_rad):
                heading = sample.course_rad
            elif math.isfinite(self._heading):
                return self._heading
            else:
                heading = sample.course_rad if math.isfinite(sample.course_rad) else 0.0
        if not math.isfinite(self._heading):
            return float(heading)
        return self._heading + wrap_pi(heading - self._heading)

    def add(self, sample: MotionSample) -> int:
        """Take the next sample; the number of knots it fixed. ValueError if its stamp is not after the last."""
        if self.first is None:
            self.first = sample
        elif sample.stamp_ns <= self._stamp_ns[-1]:
            raise ValueError(f'stamp {sample.stamp_ns} ns is not after the last ({self._stamp_ns[-1]} ns)')
        t = (sample.stamp_ns - self.first.stamp_ns) * 1e-9
        course = sample.course_rad if math.isfinite(sample.course_rad) else 0.0
        self._heading = self._heading_of(sample)
        self._t.append(t)
        self._stamp_ns.append(sample.stamp_ns)
        self._samples.append((sample.speed_mps * math.cos(course), sample.speed_mps * math.sin(course),
                              self._heading))
        fixed = 0
        while self._window_complete(self.knots_fixed):
            self._fix(self.knots_fixed)
            fixed += 1
        self._trim()
        return fixed

    def forget_before(self, k: int) -> None:
        """Knots before k are no longer read (cubics from k on only): forget them and their samples."""
        self._keep_from = max(self._keep_from, k)
        self._trim()

    def _trim(self) -> None:
        # The next knot's window starts no earlier than the last one's: samples before it are done with.
        samples = min(self._window_lo, max(self.knots_fixed - 1, 0))
        self._samples.drop_before(samples)
        knots = min(self._keep_from, max(self.knots_fixed - 1, 0))
        for part in (*self._values, *self._slopes):
            part.drop_before(knots)
        self._t.drop_before(min(samples, knots))
        self._stamp_ns.drop_before(min(samples, knots, len(self._stamp_ns) - 1))

    def _window(self, k: int) -> tuple:
        """[lo, hi) of the samples in knot k's window."""
        t, tk, lag = self._t, self._t[k], self.config.lag_s
        # Bisection on the same comparisons a scan would make (t_k - t_j <= lag, t_j - t_k <= lag):
        # the times increase, so each holds on one contiguous run next to k. Windows only move
        # forward, so the search starts at the last one's start.
        lo = bisect.bisect_left(t, -lag, self._window_lo, k, key=lambda x: -(tk - x))
        hi = bisect.bisect_right(t, lag, k + 1, len(t), key=lambda x: x - tk)
        return min(lo, max(k - 1, 0)), min(max(hi, k + 2), len(t))

    def _window_complete(self, k: int) -> bool:
        """Whether knot k's window can no longer grow: a sample after it has arrived."""
        if k + 1 >= len(self._t):
            return False
        _, hi = self._window(k)
        return hi < len(self._t)

    def _fix(self, k: int) -> None:
        lo, hi = self._window(k)
        self._window_lo = lo
        values, slopes = window_fit(np.array(self._t[lo:hi]), np.array(self._samples[lo:hi]), self._t[k])
        for part, value in zip(self._values, values.tolist()):
            part.append(value)
        for part, slope in zip(self._slopes, slopes.tolist()):
            part.append(slope)
        if k == 0:
            self._start_heading_rad = self._values[2][0]

    @property
    def times_s(self) -> list:
        """The knot times so far, s since the first sample's stamp (read only)."""
        return self._t

    @property
    def last_stamp_ns(self) -> int | None:
        """The stamp of the last sample taken, ns; None before the first."""
        return self._stamp_ns[-1] if self._stamp_ns else None

    def _cubic(self, component: int, first: int, last: int) -> PiecewiseCubic:
        # One slice of each Tail (cubics() checked that none of first..last is forgotten), not an indexing per
        # knot: a span of a few knots is asked for at every input.
        t = self._t[first:last + 1]
        y, d = self._values[component][first:last + 1], self._slopes[component][first:last + 1]
        c = np.array([hermite_coefficients(t[i + 1] - t[i], y[i], y[i + 1], d[i], d[i + 1])
                      for i in range(last - first)])
        return PiecewiseCubic(np.array(t), np.ascontiguousarray(c.T))

    def cubics(self, first: int, last: int) -> tuple:
        """(v_N, v_E, heading) as PiecewiseCubics over the fixed knots first..last (first < last < knots_fixed),
        none of them forgotten."""
        kept = self._values[0].offset
        if not kept <= first < last < self.knots_fixed:
            raise ValueError(f'knots {first}..{last}: only {kept}..{self.knots_fixed - 1} are fixed and kept')
        return tuple(self._cubic(component, first, last) for component in range(3))

    def knot_values(self, first: int, stop: int) -> tuple:
        """(values, slopes) of (v_N, v_E, heading) at the fixed knots first..stop-1, each of shape (3, n), none
        of them forgotten: what the pieces from those knots start with (cubics' two lowest coefficients)."""
        kept = self._values[0].offset
        if not kept <= first <= stop <= self.knots_fixed:
            raise ValueError(f'knots {first}..{stop - 1}: only {kept}..{self.knots_fixed - 1} are fixed and kept')
        return (np.array([part[first:stop] for part in self._values]),
                np.array([part[first:stop] for part in self._slopes]))

    def motion(self) -> MeasuredMotion | None:
        """The motion over the fixed pieces; None before the first piece is fixed."""
        n = self.knots_fixed
        if n < 2 or self.first is None:
            return None
        start = ShipState(self.first.latitude_rad, self.first.longitude_rad,
                          float(wrap_2pi(self._start_heading_rad)), self.first.speed_mps)
        return MeasuredMotion(*self.cubics(0, n - 1), start)

    def route(self) -> MeasuredRoute | None:
        """The fixed motion as a route, labelled by the rules of the file estimator; None before the first piece."""
        motion = self.motion()
        if motion is None:
            return None
        return MeasuredRoute(motion, tuple(interval_kinds(motion.breaks_s, motion, self.config.labels)), self.earth)

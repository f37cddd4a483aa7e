"""The causal estimator for live input: motion samples, one by one, to cubic pieces fixed for good.

Samples arrive in time order. v_N = v cos(course), v_E = v sin(course) and the unwrapped
true heading are each reconstructed as cubic Hermite pieces with a knot at every sample:

- the value at knot k is the sample's;
- the derivative at knot k is that of the least-squares polynomial of degree
  min(3, n - 1) through the n samples of the window centred on t_k: every sample with
  |t_j - t_k| <= ``lag_s``, and always the neighbours k - 1 and k + 1;
- the piece over [t_{k-1}, t_k] is therefore fixed once a sample later than
  max(t_k + lag_s, t_{k+1}) has arrived, and never changes afterwards.

So v_N, v_E and the heading are C1 (their rates, hence Omega of Koshlyakov (1962),
eq. (1.5), continuous), the route up to the last fixed knot does not depend on later
samples, and feeding the same samples in any grouping gives the same bits. The output
lags the input by the window (lag_s, at least one sample spacing); the pieces keep
the samples' times, so the lag delays the output and does not shift it.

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
        lag_s: half-width of the derivative window, s, >= 0; the output lags the input by this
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


def window_derivative(t_s: np.ndarray, y: np.ndarray, centre_s: float) -> float:
    """d/dt at ``centre_s`` of the least-squares polynomial of degree min(3, n - 1) through (t_s, y), shape (n,)."""
    x = t_s - centre_s
    degree = min(3, x.size - 1)
    scale = max(float(np.max(np.abs(x))), 1e-9)
    coefficients = np.polynomial.polynomial.polyfit(x / scale, y, degree)
    return float(coefficients[1]) / scale


class LiveEstimator:
    """Accumulates motion samples and fixes cubic pieces as their windows fill.

    Times are s since the first sample's stamp. ``add`` takes samples with strictly
    increasing stamps (the caller screens the input) and returns how many knots it fixed.
    """

    def __init__(self, config: LiveEstimatorConfig = LiveEstimatorConfig(), earth: Earth = EARTH):
        self.config = config
        self.earth = earth
        self.first: MotionSample | None = None
        self._t: list = []          # s since the first stamp
        self._stamp_ns: list = []
        self._y: list = [[], [], []]  # v_N, v_E, unwrapped heading
        self._slopes: list = [[], [], []]  # derivatives at the knots fixed so far
        self._heading: float = math.nan

    @property
    def knots_fixed(self) -> int:
        """Knots whose derivative is fixed; the pieces between them (knots_fixed - 1) are final."""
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
        self._y[0].append(sample.speed_mps * math.cos(course))
        self._y[1].append(sample.speed_mps * math.sin(course))
        self._y[2].append(self._heading)
        fixed = 0
        while self._window_complete(self.knots_fixed):
            self._fix(self.knots_fixed)
            fixed += 1
        return fixed

    def _window(self, k: int) -> tuple:
        """[lo, hi) of the samples in knot k's window."""
        t, tk, lag = self._t, self._t[k], self.config.lag_s
        # Bisection on the same comparisons a scan would make (t_k - t_j <= lag, t_j - t_k <= lag):
        # the times increase, so each holds on one contiguous run next to k.
        lo = bisect.bisect_left(t, -lag, 0, k, key=lambda x: -(tk - x))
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
        t = np.array(self._t[lo:hi])
        for y, slopes in zip(self._y, self._slopes):
            slopes.append(window_derivative(t, np.array(y[lo:hi]), self._t[k]))

    @property
    def times_s(self) -> list:
        """The knot times so far, s since the first sample's stamp (read only)."""
        return self._t

    @property
    def last_stamp_ns(self) -> int | None:
        """The stamp of the last sample taken, ns; None before the first."""
        return self._stamp_ns[-1] if self._stamp_ns else None

    def _cubic(self, component: int, first: int, last: int) -> PiecewiseCubic:
        t, y, d = self._t, self._y[component], self._slopes[component]
        c = np.array([hermite_coefficients(t[i + 1] - t[i], y[i], y[i + 1], d[i], d[i + 1])
                      for i in range(first, last)])
        return PiecewiseCubic(np.array(t[first:last + 1]), np.ascontiguousarray(c.T))

    def cubics(self, first: int, last: int) -> tuple:
        """(v_N, v_E, heading) as PiecewiseCubics over the fixed knots first..last (first < last < knots_fixed)."""
        if not 0 <= first < last < self.knots_fixed:
            raise ValueError(f'knots {first}..{last}: only 0..{self.knots_fixed - 1} are fixed')
        return tuple(self._cubic(component, first, last) for component in range(3))

    def motion(self) -> MeasuredMotion | None:
        """The motion over the fixed pieces; None before the first piece is fixed."""
        n = self.knots_fixed
        if n < 2 or self.first is None:
            return None
        start = ShipState(self.first.latitude_rad, self.first.longitude_rad,
                          float(wrap_2pi(self._y[2][0])), self.first.speed_mps)
        return MeasuredMotion(*self.cubics(0, n - 1), start)

    def route(self) -> MeasuredRoute | None:
        """The fixed motion as a route, labelled by the rules of the file estimator; None before the first piece."""
        motion = self.motion()
        if motion is None:
            return None
        return MeasuredRoute(motion, tuple(interval_kinds(motion.breaks_s, motion, self.config.labels)), self.earth)

"""A route reconstructed from measured motion: v_N(t), v_E(t) and the heading as piecewise cubics.

The scripted :class:`~gyrocompass_sim.physics.motion.Route` knows its velocity in closed
form within each segment. A measured route knows it as piecewise cubic polynomials (the
estimator of :mod:`gyrocompass_sim.motion.estimator` fits them), and answers the same
questions: the segment in progress at time t, and the :class:`Kinematics` there, with the
rates dv_N/dt, dv_E/dt the exact derivatives of the reconstructed velocity. The
integrator then integrates the same first-order form of Koshlyakov (1962), eqs. (1.4),
(1.7), with Omega of eq. (1.5) on it.

Segments here are runs of knot intervals of one kind: ``turn`` where the reconstructed
rate of turn stays above a threshold for long enough, ``accelerate`` where the speed
changes, ``cruise`` otherwise. They group samples for the stability verdict (Floquet on a
steady turn) and for the ShipMotion's segment fields; the velocity is continuous across them.
"""

from __future__ import annotations

from dataclasses import dataclass
import bisect
import math

import numpy as np

from gyrocompass_sim.physics.angles import wrap_2pi, wrap_pi
from gyrocompass_sim.physics.earth import EARTH, Earth
from gyrocompass_sim.physics.motion import (MAX_ABS_LATITUDE_RAD, MIN_EASTWARD_SPEED_FRACTION_OF_RU, Kinematics,
                                            PlannedSegment, RouteError, Segment, SegmentKind, ShipState,
                                            eastward_inertial_speed)


@dataclass(frozen=True)
class PiecewiseCubic:
    """f(t) = sum_j c[j, i] (t - breaks[i])^(3 - j) on [breaks[i], breaks[i + 1]], scipy PPoly's layout.

    Attributes:
        breaks_s: knot times, s, shape (m + 1,), increasing.
        coefficients: shape (4, m), highest power first, in the unit of f per s^power.
    """

    breaks_s: np.ndarray
    coefficients: np.ndarray

    def interval(self, t_s) -> np.ndarray:
        """Index of the knot interval of each time (clipped to the first and last)."""
        i = np.searchsorted(self.breaks_s, t_s, side='right') - 1
        # The same indices as np.clip at half its cost: the live follower asks for one time at a time.
        return np.minimum(np.maximum(i, 0), self.breaks_s.size - 2)

    def value_and_rate(self, t_s) -> tuple:
        """(f, f') at ``t_s`` (array or scalar)."""
        t = np.asarray(t_s, dtype=float)
        i = self.interval(t)
        x = t - self.breaks_s[i]
        c = self.coefficients[:, i]
        value = ((c[0] * x + c[1]) * x + c[2]) * x + c[3]
        rate = (3.0 * c[0] * x + 2.0 * c[1]) * x + c[2]
        return value, rate

    def partial_integral(self, t_s) -> np.ndarray:
        """The integral of f from the start of each time's knot interval to the time."""
        t = np.asarray(t_s, dtype=float)
        i = self.interval(t)
        x = t - self.breaks_s[i]
        c = self.coefficients[:, i]
        return ((c[0] * x / 4.0 + c[1] / 3.0) * x + c[2] / 2.0) * x * x + c[3] * x

    def integral(self) -> np.ndarray:
        """The integral of f from breaks[0] to each knot, exact, shape (m + 1,)."""
        h = np.diff(self.breaks_s)
        c = self.coefficients
        pieces = ((c[0] * h / 4.0 + c[1] / 3.0) * h + c[2] / 2.0) * h * h + c[3] * h
        return np.concatenate(([0.0], np.cumsum(pieces)))


@dataclass(frozen=True)
class MeasuredMotion:
    """The reconstructed motion: velocity components and true heading as piecewise cubics in t.

    Attributes:
        v_north, v_east: m/s, on the same knots.
        heading: true heading, unwrapped, rad (its rate is the rate of turn, rad/s).
        start: the position (and heading, speed) at breaks[0].
    """

    v_north: PiecewiseCubic
    v_east: PiecewiseCubic
    heading: PiecewiseCubic
    start: ShipState

    @property
    def breaks_s(self) -> np.ndarray:
        return self.v_north.breaks_s

    def kinematics(self, t_s) -> Kinematics:
        """Velocity, heading and their rates at times ``t_s`` (s), each an array of ``t_s``'s shape."""
        vn, dvn = self.v_north.value_and_rate(t_s)
        ve, dve = self.v_east.value_and_rate(t_s)
        psi, rate = self.heading.value_and_rate(t_s)
        speed = np.hypot(vn, ve)
        with np.errstate(invalid='ignore', divide='ignore'):
            accel = np.where(speed > 0.0, (vn * dvn + ve * dve) / speed, 0.0)
        return Kinematics(heading_rad=wrap_2pi(psi), speed_mps=speed, v_north_mps=vn, v_east_mps=ve,
                          rate_of_turn_rad_s=rate, acceleration_mps2=accel, dv_north_mps2=dvn, dv_east_mps2=dve)

    def latitudes_at_knots(self, earth: Earth = EARTH) -> np.ndarray:
        """phi at each knot, rad: phi0 + (1/R) int v_N dt, exact for the cubic v_N."""
        return self.start.latitude_rad + self.v_north.integral() / earth.radius_m

    def latitude_rad(self, t_s, earth: Earth = EARTH) -> np.ndarray:
        """phi at times ``t_s`` (s, array or scalar), rad: phi0 + (1/R) int v_N dt, exact for the cubic v_N."""
        t = np.asarray(t_s, dtype=float)
        f = self.v_north
        i = f.interval(t)
        return self.start.latitude_rad + (f.integral()[i] + f.partial_integral(t)) / earth.radius_m


@dataclass(frozen=True)
class MeasuredSegment:
    """A run of knot intervals of one kind on a measured route; answers what a PlannedSegment answers.

    Attributes:
        index: 0-based index on the route.
        segment: its kind and duration (turn rate and end speed: the means over the segment).
        start_time_s: when it starts, s.
        start: the ship's state then.
        motion: the route's reconstructed motion.
    """

    index: int
    segment: Segment
    start_time_s: float
    start: ShipState
    motion: MeasuredMotion

    @property
    def end_time_s(self) -> float:
        return self.start_time_s + self.segment.duration_s

    @property
    def turn_rate_rad_s(self) -> float:
        return self.segment.turn_rate_rad_s if self.segment.kind == SegmentKind.TURN else 0.0

    def kinematics(self, tau_s) -> Kinematics:
        """Kinematics at segment-local times ``tau_s`` (s)."""
        return self.motion.kinematics(self.start_time_s + np.asarray(tau_s, dtype=float))

    def latitude_rad(self, tau_s, earth: Earth = EARTH) -> np.ndarray:
        """phi at segment-local times ``tau_s`` (s), rad."""
        return self.motion.latitude_rad(self.start_time_s + np.asarray(tau_s, dtype=float), earth)

    def steady_turn(self) -> PlannedSegment:
        """The scripted turn with this segment's mean rate of turn and speed: what the Floquet verdict judges."""
        turn = Segment(SegmentKind.TURN, self.segment.duration_s, self.segment.turn_rate_rad_s)
        return PlannedSegment(self.index, turn, self.start_time_s, self.start)


def longitudes_at_knots(motion: MeasuredMotion, latitudes_rad: np.ndarray, earth: Earth = EARTH) -> np.ndarray:
    """lambda at each knot of ``motion``, rad, from its start: lambda' = v_E / (R cos phi), Simpson's rule on each
    knot interval; ``latitudes_rad`` is phi at the knots (MeasuredMotion.latitudes_at_knots)."""
    b = motion.breaks_s
    mid = 0.5 * (b[:-1] + b[1:])
    phi_mid = motion.latitude_rad(mid, earth)
    ve_knot = motion.v_east.value_and_rate(b)[0]
    ve_mid = motion.v_east.value_and_rate(mid)[0]
    r = earth.radius_m
    lat = latitudes_rad
    f0, f1, fm = ve_knot[:-1] / (r * np.cos(lat[:-1])), ve_knot[1:] / (r * np.cos(lat[1:])), ve_mid / (
        r * np.cos(phi_mid))
    pieces = np.diff(b) * (f0 + 4.0 * fm + f1) / 6.0
    return motion.start.longitude_rad + np.concatenate(([0.0], np.cumsum(pieces)))


class MeasuredRoute:
    """A measured motion cut into segments; the interface of :class:`~gyrocompass_sim.physics.motion.Route`.

    Times are s since the first sample (breaks[0] = 0). After the last knot the motion
    is held: the velocity and heading of the last knot, extrapolated by the last cubic
    only within its interval.

    Args:
        motion: the reconstructed motion.
        kinds: the kind of each knot interval ('cruise', 'turn', 'accelerate'), length m.
        earth: the Earth model.
    """

    def __init__(self, motion: MeasuredMotion, kinds: tuple, earth: Earth = EARTH):
        self.earth = earth
        self.motion = motion
        self.start = motion.start
        breaks = motion.breaks_s
        if breaks[0] != 0.0:
            raise ValueError('a measured route starts at t = 0')
        lat = motion.latitudes_at_knots(earth)
        lon = longitudes_at_knots(motion, lat, earth)
        kin = motion.kinematics(breaks)
        planned: list[MeasuredSegment] = []
        i = 0
        m = breaks.size - 1
        while i < m:
            j = i + 1
            while j < m and kinds[j] == kinds[i]:
                j += 1
            t0, t1 = float(breaks[i]), float(breaks[j])
            mean_rate = float(motion.heading.value_and_rate(t1)[0] - motion.heading.value_and_rate(t0)[0]) / (t1 - t0)
            state = ShipState(float(lat[i]), float(wrap_pi(lon[i])),
                              float(kin.heading_rad[i]), float(kin.speed_mps[i]))
            kind = SegmentKind(kinds[i])
            segment = Segment(kind, t1 - t0, mean_rate if kind == SegmentKind.TURN else 0.0, float(kin.speed_mps[j]))
            planned.append(MeasuredSegment(len(planned), segment, t0, state, motion))
            i = j
        self.planned = tuple(planned)
        self._starts = [p.start_time_s for p in self.planned]

    @property
    def maneuvers_duration_s(self) -> float:
        """The end of the measured motion, s."""
        return float(self.motion.breaks_s[-1])

    def segment_at(self, t_s: float) -> MeasuredSegment:
        """The segment in progress at ``t_s`` (a boundary belongs to the later segment)."""
        k = bisect.bisect_right(self._starts, t_s) - 1
        return self.planned[max(k, 0)]

    def check(self, until_s: float, step_s: float = 10.0) -> None:
        """Refuse the route where the scripted one would be refused: |phi| >= 89.9 deg or V < 1 % of R U.

        Koshlyakov (1962), eq. (1.5): alpha* = v_N / V is singular at V = 0. Checked at
        every knot. Raises RouteError naming the time and the value.
        """
        b = self.motion.breaks_s
        b = b[b <= until_s]
        lat = self.motion.latitudes_at_knots(self.earth)[:b.size]
        kin = self.motion.kinematics(b)
        polar = np.abs(lat) >= MAX_ABS_LATITUDE_RAD
        if polar.any():
            k = int(np.argmax(polar))
            raise RouteError(f'the measured motion reaches latitude {math.degrees(lat[k]):.2f} deg at '
                             f't = {b[k]:.0f} s: |latitude| must stay below 89.9 deg')
        v_min = MIN_EASTWARD_SPEED_FRACTION_OF_RU * self.earth.radius_m * self.earth.rotation_rate_rad_s
        big_v = eastward_inertial_speed(lat, kin.v_east_mps, self.earth)
        weak = big_v < v_min
        if weak.any():
            k = int(np.argmax(weak))
            raise RouteError(f'the measured motion at latitude {math.degrees(lat[k]):.2f} deg, t = {b[k]:.0f} s: '
                             f'V = R U cos(phi) + v_E = {big_v[k]:.2f} m/s, below {v_min:.2f} m/s; the eastward '
                             'motion cancels the Earth\'s rotation and the compass loses its directive force')

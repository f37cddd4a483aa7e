"""The ship's motion: a route of segments, and the kinematic quantities of Koshlyakov (1962), eqs. (1.5), (4.1).

A route is a start state and a sequence of segments (``cruise``, ``turn``,
``accelerate``). Within a segment the velocity is known in closed form; the
position on the sphere is integrated (phi' = v_N / R, lambda' = v_E / (R cos phi)).

Heading convention: true heading psi, 0 = north, clockwise positive, so
v_N = v cos psi and v_E = v sin psi; a positive rate of turn is to starboard.
Koshlyakov's circulation (4.1) is a left (port) turn, psi = psi0 - omega t.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
import math

import numpy as np
from scipy.integrate import solve_ivp

from gyrocompass_sim.physics.angles import wrap_2pi, wrap_pi
from gyrocompass_sim.physics.earth import EARTH, Earth

# Below this eastward inertial speed V the compass has no usable directive force
# and alpha* = v_N / V is near its singularity; 1 % of R U is 4.6 m/s.
MIN_EASTWARD_SPEED_FRACTION_OF_RU = 0.01
# |latitude| at or beyond this is refused: cos(phi) -> 0 and lambda' diverges.
MAX_ABS_LATITUDE_RAD = math.radians(89.9)


class SegmentKind(StrEnum):
    """The kind of a manoeuvre segment. A StrEnum: its value is the word the parameter files
    use and the messages carry (ShipMotion.segment_kind), and it compares equal to it."""

    CRUISE = 'cruise'
    TURN = 'turn'
    ACCELERATE = 'accelerate'


class RouteError(ValueError):
    """A route on which the model does not hold (near the poles, V near zero)."""


@dataclass(frozen=True)
class ShipState:
    """Where the ship is and how it moves, at one instant.

    Attributes:
        latitude_rad: phi, rad, north positive.
        longitude_rad: lambda, rad, east positive.
        heading_rad: psi, true heading, rad, 0 = north, clockwise.
        speed_mps: v, speed over ground, m/s, >= 0.
    """

    latitude_rad: float
    longitude_rad: float
    heading_rad: float
    speed_mps: float


@dataclass(frozen=True)
class Segment:
    """One manoeuvre segment.

    Attributes:
        kind: CRUISE (constant speed and course), TURN (constant speed and rate of
            turn) or ACCELERATE (constant course, speed ramped linearly); a str naming one
            is taken as that SegmentKind, any other raises ValueError.
        duration_s: length of the segment, s, > 0 (``inf`` for the open-ended cruise
            that follows the last segment).
        turn_rate_rad_s: rate of turn, rad/s, positive = starboard (turn only).
        end_speed_mps: speed at the end of the segment, m/s (accelerate only; cruise
            and turn keep the speed they start with).
    """

    kind: SegmentKind
    duration_s: float
    turn_rate_rad_s: float = 0.0
    end_speed_mps: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, 'kind', SegmentKind(self.kind))


@dataclass(frozen=True)
class Kinematics:
    """Velocity and its rate within a segment; every field an array of the same shape.

    Attributes:
        heading_rad: true heading psi, rad, wrapped to [0, 2 pi).
        speed_mps: speed v, m/s.
        v_north_mps, v_east_mps: velocity components, m/s.
        rate_of_turn_rad_s: psi', rad/s, positive = starboard.
        acceleration_mps2: v', m/s^2.
        dv_north_mps2, dv_east_mps2: time derivatives of the velocity components, m/s^2.
    """

    heading_rad: np.ndarray
    speed_mps: np.ndarray
    v_north_mps: np.ndarray
    v_east_mps: np.ndarray
    rate_of_turn_rad_s: np.ndarray
    acceleration_mps2: np.ndarray
    dv_north_mps2: np.ndarray
    dv_east_mps2: np.ndarray


@dataclass(frozen=True)
class PlannedSegment:
    """A segment placed on the route: when it starts and the ship's state then."""

    index: int
    segment: Segment
    start_time_s: float
    start: ShipState

    @property
    def end_time_s(self) -> float:
        return self.start_time_s + self.segment.duration_s

    @property
    def acceleration_mps2(self) -> float:
        """Constant along-track acceleration of an ``accelerate`` segment, m/s^2."""
        if self.segment.kind != SegmentKind.ACCELERATE:
            return 0.0
        return (self.segment.end_speed_mps - self.start.speed_mps) / self.segment.duration_s

    @property
    def turn_rate_rad_s(self) -> float:
        return self.segment.turn_rate_rad_s if self.segment.kind == SegmentKind.TURN else 0.0

    def kinematics(self, tau_s) -> Kinematics:
        """Closed-form velocity at segment-local times ``tau_s`` (s, array or scalar).

        Koshlyakov (1962), eq. (4.1) for a turn (with psi = psi0 + r tau, r > 0 to
        starboard); a linear speed ramp for ``accelerate``.
        """
        tau = np.asarray(tau_s, dtype=float)
        rate = self.turn_rate_rad_s
        accel = self.acceleration_mps2
        psi = self.start.heading_rad + rate * tau
        speed = self.start.speed_mps + accel * tau
        cos_psi, sin_psi = np.cos(psi), np.sin(psi)
        v_n, v_e = speed * cos_psi, speed * sin_psi
        return Kinematics(
            heading_rad=wrap_2pi(psi),
            speed_mps=speed,
            v_north_mps=v_n,
            v_east_mps=v_e,
            rate_of_turn_rad_s=np.full_like(tau, rate),
            acceleration_mps2=np.full_like(tau, accel),
            dv_north_mps2=accel * cos_psi - rate * v_e,
            dv_east_mps2=accel * sin_psi + rate * v_n,
        )

    def position_rate(self, tau_s: float, latitude_rad: float, earth: Earth = EARTH):
        """(phi', lambda') in rad/s at segment-local time ``tau_s`` and latitude phi."""
        psi = self.start.heading_rad + self.turn_rate_rad_s * tau_s
        speed = self.start.speed_mps + self.acceleration_mps2 * tau_s
        return (speed * math.cos(psi) / earth.radius_m,
                speed * math.sin(psi) / (earth.radius_m * math.cos(latitude_rad)))


def carried(latitude_rad: float, longitude_rad: float, v_north_mps: float, v_east_mps: float, dt_s: float,
            earth: Earth = EARTH) -> tuple:
    """The position (phi, lambda), rad, ``dt_s`` s later at constant (v_N, v_E) m/s: one midpoint step of
    phi' = v_N / R, lambda' = v_E / (R cos phi), the position equations of Koshlyakov (1962), eq. (1.5)'s ship;
    lambda in (-pi, pi]."""
    latitude = latitude_rad + v_north_mps * dt_s / earth.radius_m
    middle = 0.5 * (latitude + latitude_rad)
    return latitude, float(wrap_pi(longitude_rad + v_east_mps * dt_s / (earth.radius_m * math.cos(middle))))


def eastward_inertial_speed(latitude_rad, v_east_mps, earth: Earth = EARTH):
    """V = R U cos(phi) + v_E, m/s: Koshlyakov (1962), eqs. (1.2)-(1.5).

    The eastward speed of the ship in inertial space; the directive force of the
    compass is proportional to it. Broadcasts over array arguments.
    """
    return earth.radius_m * earth.rotation_rate_rad_s * np.cos(latitude_rad) + v_east_mps


def speed_deviation(latitude_rad, v_north_mps, v_east_mps, earth: Earth = EARTH):
    """alpha* = v_N / (R U cos(phi) + v_E), rad: Koshlyakov (1962), eq. (1.5).

    The steady-state error of the compass on the present motion; positive means the
    compass reads high (indicated - true = +alpha*), as on a northbound ship.
    """
    return v_north_mps / eastward_inertial_speed(latitude_rad, v_east_mps, earth)


def speed_deviation_rate(latitude_rad, v_north_mps, v_east_mps, dv_north_mps2, dv_east_mps2,
                         earth: Earth = EARTH):
    """d(alpha*)/dt, rad/s, in closed form: the derivative of Koshlyakov (1962), eq. (1.5).

    With V = R U cos(phi) + v_E and phi' = v_N / R, V' = -U sin(phi) v_N + v_E', so
    d(alpha*)/dt = (v_N' V - v_N V') / V^2.
    """
    big_v = eastward_inertial_speed(latitude_rad, v_east_mps, earth)
    dbig_v = -earth.rotation_rate_rad_s * np.sin(latitude_rad) * v_north_mps + dv_east_mps2
    return (dv_north_mps2 * big_v - v_north_mps * dbig_v) / (big_v * big_v)


def omega_rad_s(latitude_rad, v_north_mps, v_east_mps, dv_north_mps2, dv_east_mps2,
                earth: Earth = EARTH):
    """Omega = U sin(phi) + (v_E / R) tan(phi) + d(alpha*)/dt, rad/s: Koshlyakov (1962), eq. (1.5).

    The rate at which the compass's reference frame turns about the vertical; the
    frozen-time stability condition is |Omega| < nu, eq. (2.3).
    """
    return (earth.rotation_rate_rad_s * np.sin(latitude_rad)
            + v_east_mps / earth.radius_m * np.tan(latitude_rad)
            + speed_deviation_rate(latitude_rad, v_north_mps, v_east_mps,
                                   dv_north_mps2, dv_east_mps2, earth))


def _integrate_position(planned: PlannedSegment, duration_s: float, earth: Earth) -> tuple:
    """Latitude and longitude (rad) after ``duration_s`` of the segment."""
    if duration_s == 0.0 or planned.start.speed_mps == 0.0 and planned.acceleration_mps2 == 0.0:
        return planned.start.latitude_rad, planned.start.longitude_rad

    def rhs(tau, y):
        return planned.position_rate(tau, y[0], earth)

    sol = solve_ivp(rhs, (0.0, duration_s), [planned.start.latitude_rad, planned.start.longitude_rad],
                    method='DOP853', rtol=1e-12, atol=1e-15)
    return float(sol.y[0, -1]), float(sol.y[1, -1])


# Grid points of Route.check evaluated at once.
CHECK_PIECE_POINTS = 100_000


class Route:
    """A start state and segments, planned: each segment knows when it starts and from where.

    After the last segment the ship cruises on, at the speed and course it ended
    with, for as long as the run lasts.

    Args:
        start: the ship's state at t = 0.
        segments: the manoeuvres, in order.
        earth: the Earth model.
    """

    def __init__(self, start: ShipState, segments: tuple = (), earth: Earth = EARTH):
        self.earth = earth
        self.start = start
        self.segments = tuple(segments)
        planned = []
        t0, state = 0.0, start
        for index, segment in enumerate(self.segments + (Segment(SegmentKind.CRUISE, math.inf),)):
            p = PlannedSegment(index, segment, t0, state)
            planned.append(p)
            if math.isinf(segment.duration_s):
                break
            end = p.kinematics(segment.duration_s)
            lat, lon = _integrate_position(p, segment.duration_s, earth)
            state = ShipState(lat, float(wrap_pi(lon)),
                              float(end.heading_rad), float(end.speed_mps))
            t0 = p.end_time_s
        self.planned = tuple(planned)

    @property
    def maneuvers_duration_s(self) -> float:
        """Time at which the last manoeuvre ends, s (0 without manoeuvres)."""
        return self.planned[-1].start_time_s

    def segment_at(self, t_s: float) -> PlannedSegment:
        """The segment in progress at time ``t_s`` (a boundary belongs to the later segment)."""
        for p in reversed(self.planned):
            if t_s >= p.start_time_s:
                return p
        return self.planned[0]

    def check(self, until_s: float, step_s: float = 10.0) -> None:
        """Refuse a route on which the model does not hold, before any run starts.

        Raises RouteError naming the segment and the latitude where |phi| reaches
        89.9 deg or V = R U cos(phi) + v_E falls below 1 % of R U (Koshlyakov (1962),
        eq. (1.5): alpha* = v_N / V is singular at V = 0).

        Each segment is sampled every ``step_s`` s, at most CHECK_PIECE_POINTS points at a
        time (memory stays flat on a segment of 1e8 s). A cruise keeps its course and speed:
        its latitude is monotone (phi' = v cos(psi) / R) and v_E constant, so |phi| and V
        take their extremes at its two ends, and the grid is walked only to place a failure.
        """
        v_min = MIN_EASTWARD_SPEED_FRACTION_OF_RU * self.earth.radius_m * self.earth.rotation_rate_rad_s
        for p in self.planned:
            if p.start_time_s > until_s:
                break
            length = min(p.segment.duration_s, until_s - p.start_time_s)
            latitude = self._latitude_function(p, length)
            ends = np.array([0.0, length])
            if p.segment.kind == SegmentKind.CRUISE and self._failure(p, ends, latitude, v_min) is None:
                continue
            n = max(2, math.ceil(length / step_s) + 1)
            spacing = length / (n - 1)
            for first in range(0, n, CHECK_PIECE_POINTS):
                tau = np.arange(first, min(first + CHECK_PIECE_POINTS, n), dtype=float) * spacing
                if first + CHECK_PIECE_POINTS >= n:
                    tau[-1] = length
                failure = self._failure(p, tau, latitude, v_min)
                if failure is not None:
                    raise RouteError(failure)

    def _failure(self, p: PlannedSegment, tau: np.ndarray, latitude, v_min: float) -> str | None:
        """What fails first at the points ``tau`` (s into the segment), or None."""
        lat = latitude(tau)
        kin = p.kinematics(tau)
        big_v = eastward_inertial_speed(lat, kin.v_east_mps, self.earth)
        name = f'segment {p.index} ({p.segment.kind})'
        polar = np.abs(lat) >= MAX_ABS_LATITUDE_RAD
        if polar.any():
            k = int(np.argmax(polar))
            return (f'{name} reaches latitude {math.degrees(lat[k]):.2f} deg at '
                    f't = {p.start_time_s + tau[k]:.0f} s: |latitude| must stay below 89.9 deg')
        weak = big_v < v_min
        if weak.any():
            k = int(np.argmax(weak))
            return (f'{name} at latitude {math.degrees(lat[k]):.2f} deg, t = {p.start_time_s + tau[k]:.0f} s: '
                    f'V = R U cos(phi) + v_E = {big_v[k]:.2f} m/s, below {v_min:.2f} m/s; the eastward motion '
                    'cancels the Earth\'s rotation and the compass loses its directive force')
        return None

    def _latitude_function(self, p: PlannedSegment, length: float):
        """phi(tau), rad, on [0, length] s into the segment; held at the band once it leaves it."""
        if p.start.speed_mps == 0.0 and p.acceleration_mps2 == 0.0:
            return lambda tau: np.full_like(tau, p.start.latitude_rad)

        def rhs(t, y):
            return p.position_rate(t, y[0], self.earth)[:1]

        # The latitude leaves the valid band only gradually; the check stops at the band.
        def leaves_band(t, y):
            return MAX_ABS_LATITUDE_RAD - abs(y[0])
        leaves_band.terminal = True  # type: ignore[attr-defined]  # solve_ivp reads event attributes
        sol = solve_ivp(rhs, (0.0, length), [p.start.latitude_rad], method='DOP853',
                        rtol=1e-10, atol=1e-13, dense_output=True, events=leaves_band)

        def latitude(tau):
            lat = sol.sol(np.minimum(tau, sol.t[-1]))[0]
            if sol.status == 1:
                lat[tau >= sol.t[-1]] = math.copysign(MAX_ABS_LATITUDE_RAD, lat[-1])
            return lat
        return latitude

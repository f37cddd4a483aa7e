"""A scenario to a stream of sample blocks: time, the ship's motion, the compass state, the outputs.

Samples fall at t_k = k / publish_rate_hz. A block holds the samples of one segment
within one stretch of BLOCK_S seconds of simulation time; the integrators do not
depend on how samples are grouped, so the live node and the batch mode see the
same numbers. Everything here is plain numpy: the ROS messages are built in
:mod:`gyrocompass_sim.wire.messages`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
import math

import numpy as np

from gyrocompass_sim.sim.corrector import CorrectorConfig, Corrector
from gyrocompass_sim.sim.noise import HeadingNoise
from gyrocompass_sim.physics import koshlyakov, motion
from gyrocompass_sim.physics.angles import wrap_2pi, wrap_pi
from gyrocompass_sim.physics.koshlyakov_integrator import KoshlyakovIntegrator
from gyrocompass_sim.physics.measured_route import MeasuredSegment
from gyrocompass_sim.physics.stability_floquet import UNSTABLE as UNSTABLE_VERDICT, analyse_turn
from gyrocompass_sim.physics.stability_segment import GROWTH_LIMIT, segment_growth
from gyrocompass_sim.sim.scenario import Scenario

BLOCK_S = 60.0

SETTLING, SETTLED, UNSTABLE = 0, 1, 2  # the constants of gyrocompass_msgs/msg/Heading

# Beyond this azimuth amplitude the small-motion model of Koshlyakov does not hold.
LINEAR_MODEL_LIMIT_RAD = math.pi / 2


class SimulationDiverged(RuntimeError):
    """The model left its range of validity (an unstable configuration, Omega > nu)."""


@dataclass(frozen=True)
class SampleBlock:
    """A block of n consecutive samples of one segment; every array has shape (n,).

    Angles in rad, speeds in m/s, rates in rad/s, times in s. ``indicated_heading_rad`` is
    the sensitive element's raw reading (true + alpha* + alpha); the corrector subtracts
    ``correction_rad`` from it (``corrected_heading_rad``, ``residual_error_rad`` = corrected
    - true), and ``published_heading_rad`` is that with the heading noise
    (``heading_noise_rad``) and the display quantisation. ``corrector_speed_mps`` and
    ``corrector_latitude_rad`` are the corrector's inputs (NaN in mode none).
    """

    sequence: np.ndarray
    t_s: np.ndarray
    segment_index: int
    segment_kind: str
    segment_time_s: np.ndarray
    latitude_rad: np.ndarray
    longitude_rad: np.ndarray
    true_heading_rad: np.ndarray
    speed_mps: np.ndarray
    v_north_mps: np.ndarray
    v_east_mps: np.ndarray
    rate_of_turn_rad_s: np.ndarray
    acceleration_mps2: np.ndarray
    speed_deviation_rad: np.ndarray
    eastward_speed_mps: np.ndarray
    omega_rad_s: np.ndarray
    alpha_rad: np.ndarray
    beta_rad: np.ndarray
    gamma_rad: np.ndarray
    alpha1_mps: np.ndarray
    delta1_mps: np.ndarray
    alpha_rate_rad_s: np.ndarray
    beta_rate_rad_s: np.ndarray
    p_alpha: np.ndarray
    p_beta: np.ndarray
    hamiltonian_j: np.ndarray
    indicated_heading_rad: np.ndarray
    heading_error_rad: np.ndarray
    published_heading_rad: np.ndarray
    heading_variance_rad2: float
    indicated_rate_of_turn_rad_s: np.ndarray
    status: np.ndarray
    corrector_mode: int
    corrector_speed_mps: np.ndarray
    corrector_latitude_rad: np.ndarray
    correction_rad: np.ndarray
    correction_rate_rad_s: np.ndarray
    corrected_heading_rad: np.ndarray
    residual_error_rad: np.ndarray
    published_rate_of_turn_rad_s: np.ndarray
    heading_noise_rad: np.ndarray

    def __len__(self) -> int:
        return self.t_s.size

    def tail(self, start: int) -> 'SampleBlock':
        """The samples from position ``start`` on, as a block of their own."""
        n = len(self)
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        cut: dict = {name: value[start:] for name, value in values.items()
                     if isinstance(value, np.ndarray) and value.shape == (n,)}
        return replace(self, **cut)


class Simulator:
    """Iterates the sample blocks of a scenario, from t = 0 to its end (forever if it has none)."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.earth = scenario.earth
        self.route = scenario.route
        self.dt_s = 1.0 / scenario.publish_rate_hz
        self.nu = self.earth.schuler_frequency_rad_s
        self.noise = HeadingNoise(scenario.noise, self.dt_s, scenario.seed)
        self.corrector = Corrector(scenario.corrector, self.earth)
        self._next_k = 0
        self.gyro = KoshlyakovGyro(scenario) if scenario.model == 'koshlyakov' else NonlinearGyro(scenario)

    @property
    def sample_count(self) -> float:
        """Number of samples in the run (inf for an open-ended run)."""
        end = self.scenario.end_time_s
        return math.floor(end * self.scenario.publish_rate_hz + 1e-9) + 1 if math.isfinite(end) else math.inf

    def __iter__(self):
        while self._next_k < self.sample_count:
            yield self.next_block()

    def next_block(self) -> SampleBlock:
        """The next block: the samples of the current segment up to the next multiple of BLOCK_S."""
        rate = self.scenario.publish_rate_hz
        k0 = self._next_k
        t0 = k0 / rate
        planned = self.route.segment_at(t0)
        block_end = min((math.floor(t0 / BLOCK_S) + 1) * BLOCK_S, planned.end_time_s)
        k1 = max(k0 + 1, math.ceil(block_end * rate - 1e-9))
        k1 = int(min(k1, self.sample_count))
        ks = np.arange(k0, k1, dtype=np.uint64)
        t = ks / rate
        self._next_k = k1
        return self.block(planned, ks, t)

    def block(self, planned: motion.PlannedSegment, ks: np.ndarray, t: np.ndarray) -> SampleBlock:
        """The samples of sequence numbers ``ks`` at times ``t`` (s, increasing, within ``planned``), corrected."""
        kin = planned.kinematics(t - planned.start_time_s)
        g = self.gyro.sample(planned, kin, t)
        alpha_star_rate = motion.speed_deviation_rate(g['latitude_rad'], kin.v_north_mps, kin.v_east_mps,
                                                      kin.dv_north_mps2, kin.dv_east_mps2, self.earth)
        indicated = wrap_2pi(kin.heading_rad + g['speed_deviation_rad'] + g['alpha_rad'])
        raw = SampleBlock(
            sequence=ks, t_s=t, segment_index=planned.index, segment_kind=planned.segment.kind,
            segment_time_s=t - planned.start_time_s, latitude_rad=g['latitude_rad'],
            longitude_rad=wrap_pi(g['longitude_rad']), true_heading_rad=kin.heading_rad, speed_mps=kin.speed_mps,
            v_north_mps=kin.v_north_mps, v_east_mps=kin.v_east_mps, rate_of_turn_rad_s=kin.rate_of_turn_rad_s,
            acceleration_mps2=kin.acceleration_mps2, speed_deviation_rad=g['speed_deviation_rad'],
            eastward_speed_mps=g['eastward_speed_mps'], omega_rad_s=g['omega_rad_s'], alpha_rad=g['alpha_rad'],
            beta_rad=g['beta_rad'], gamma_rad=g['gamma_rad'], alpha1_mps=g['alpha1_mps'],
            delta1_mps=g['delta1_mps'], alpha_rate_rad_s=g['alpha_rate_rad_s'], beta_rate_rad_s=g['beta_rate_rad_s'],
            p_alpha=g['p_alpha'], p_beta=g['p_beta'], hamiltonian_j=g['hamiltonian_j'],
            indicated_heading_rad=indicated, heading_error_rad=wrap_pi(indicated - kin.heading_rad),
            heading_variance_rad2=self.noise.variance_rad2,
            indicated_rate_of_turn_rad_s=kin.rate_of_turn_rad_s + alpha_star_rate + g['alpha_rate_rad_s'],
            status=g['status'], heading_noise_rad=self.noise.draw(t.size), published_heading_rad=_EMPTY,
            corrector_mode=0, corrector_speed_mps=_EMPTY, corrector_latitude_rad=_EMPTY, correction_rad=_EMPTY,
            correction_rate_rad_s=_EMPTY, corrected_heading_rad=_EMPTY, residual_error_rad=_EMPTY,
            published_rate_of_turn_rad_s=_EMPTY,  # filled in by _corrected
        )
        return self._corrected(raw)

    def set_corrector(self, config: CorrectorConfig) -> None:
        """New corrector entries (a crew re-entering speed or latitude): they apply from the next block,
        or from any sample on through :meth:`recorrect`."""
        self.corrector.config = config

    def recorrect(self, block: SampleBlock, start: int) -> SampleBlock:
        """The samples of ``block`` from position ``start`` on, corrected with the present corrector."""
        return self._corrected(block.tail(start))

    def _corrected(self, block: SampleBlock) -> SampleBlock:
        """The corrector's fields and the published heading and rate of turn of a block."""
        c = self.corrector.correct(block.t_s, block.speed_mps, block.acceleration_mps2, block.true_heading_rad,
                                   block.rate_of_turn_rad_s, block.latitude_rad, block.v_north_mps)
        corrected = wrap_2pi(block.indicated_heading_rad - c.correction_rad)
        return replace(block, corrector_mode=self.corrector.config.mode.code, corrector_speed_mps=c.speed_mps,
                       corrector_latitude_rad=c.latitude_rad, correction_rad=c.correction_rad,
                       correction_rate_rad_s=c.correction_rate_rad_s, corrected_heading_rad=corrected,
                       residual_error_rad=wrap_pi(corrected - block.true_heading_rad),
                       published_rate_of_turn_rad_s=block.indicated_rate_of_turn_rad_s - c.correction_rate_rad_s,
                       published_heading_rad=self.noise.publish(corrected, block.heading_noise_rad))


_EMPTY = np.empty(0)


class KoshlyakovGyro:
    """The gyrohorizon-compass of Koshlyakov (1962) along the route: eqs. (1.3)-(1.7)."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.earth = scenario.earth
        self.nu = self.earth.schuler_frequency_rad_s
        first = scenario.route.planned[0]
        big_v0 = float(motion.eastward_inertial_speed(first.start.latitude_rad,
                                                      first.kinematics(0.0).v_east_mps, self.earth))
        gyro = scenario.gyro
        x0 = koshlyakov.initial_state(gyro.initial_alpha_rad, gyro.initial_beta_rad, gyro.initial_gamma_rad,
                                      big_v0, self.earth.gravity_mps2)
        self._amplitude0 = float(koshlyakov.deviation_amplitude_rad(x0[:, None], big_v0, self.nu)[0])
        self.integrator = KoshlyakovIntegrator(scenario.route, gyro.damping, x0, scenario.end_time_s, self.earth)
        self._turn_unstable: dict[int, bool] = {}
        self._segment_unstable: dict[int, bool] = {}

    def _periodic_unstable(self, planned: motion.PlannedSegment) -> bool:
        """On a turn the periodic (Floquet) verdict decides, computed once per segment."""
        if planned.index not in self._turn_unstable:
            # A measured turn is judged as the steady turn of its mean rate and speed.
            turn = planned.steady_turn() if isinstance(planned, MeasuredSegment) else planned
            analysis = analyse_turn(turn, self.nu, self.scenario.gyro.damping, self.earth)
            self._turn_unstable[planned.index] = analysis.verdict == UNSTABLE_VERDICT
        return self._turn_unstable[planned.index]

    def _growth_unstable(self, planned: motion.PlannedSegment) -> bool:
        """Off a turn, a finite segment is UNSTABLE when its transition matrix can double a swing."""
        if planned.index not in self._segment_unstable:
            growth = segment_growth(planned, self.nu, self.scenario.gyro.damping, self.earth)
            self._segment_unstable[planned.index] = growth >= GROWTH_LIMIT
        return self._segment_unstable[planned.index]

    def sample(self, planned: motion.PlannedSegment, kin: motion.Kinematics, t: np.ndarray) -> dict:
        """The compass's quantities at times ``t`` of one segment, arrays of shape (n,)."""
        earth = self.earth
        y = self.integrator.states_at(t)
        x, lat = y[:4], y[4]
        big_v = motion.eastward_inertial_speed(lat, kin.v_east_mps, earth)
        omega = motion.omega_rad_s(lat, kin.v_north_mps, kin.v_east_mps, kin.dv_north_mps2, kin.dv_east_mps2,
                                   earth)
        ang = koshlyakov.angles(x, big_v, earth.gravity_mps2)
        # alpha = alpha1 / V, so alpha' = (alpha1' - alpha V') / V with alpha1' = P + Omega delta1.
        dbig_v = -earth.rotation_rate_rad_s * np.sin(lat) * kin.v_north_mps + kin.dv_east_mps2
        nan = np.full(t.size, math.nan)
        return {
            'latitude_rad': lat, 'longitude_rad': y[5], 'eastward_speed_mps': big_v, 'omega_rad_s': omega,
            'speed_deviation_rad': kin.v_north_mps / big_v,
            'alpha_rad': ang.alpha, 'beta_rad': ang.beta, 'gamma_rad': ang.gamma,
            'alpha1_mps': x[0], 'delta1_mps': x[2],
            'alpha_rate_rad_s': (x[1] + omega * x[2] - ang.alpha * dbig_v) / big_v,
            'beta_rate_rad_s': -x[0] / earth.radius_m + omega * x[3] / earth.gravity_mps2,
            'p_alpha': nan, 'p_beta': nan, 'hamiltonian_j': nan,
            'status': self._status(planned, x, big_v, omega, t),
        }

    def _status(self, planned, x, big_v, omega, t) -> np.ndarray:
        amplitude = koshlyakov.deviation_amplitude_rad(x, big_v, self.nu)
        limit = max(LINEAR_MODEL_LIMIT_RAD, 2.0 * self._amplitude0)
        bad = ~np.isfinite(amplitude) | (amplitude > limit)
        if bad.any():
            k = int(np.argmax(bad))
            raise SimulationDiverged(
                f'the gyrocompass diverged at t = {t[k]:.1f} s on segment {planned.index} '
                f'({planned.segment.kind}): azimuth amplitude {math.degrees(amplitude[k]):.1f} deg, '
                f'|Omega|/nu = {abs(omega[k]) / self.nu:.2f}; the small-motion model no longer holds')
        status = np.where(amplitude <= self.scenario.gyro.settled_amplitude_rad, SETTLED, SETTLING)
        if planned.segment.kind == motion.SegmentKind.TURN:
            if self._periodic_unstable(planned):
                status[:] = UNSTABLE
        elif math.isfinite(planned.segment.duration_s):
            # A finite segment off a turn: the growth over its duration decides (stability_segment.py).
            if self._growth_unstable(planned):
                status[:] = UNSTABLE
        else:
            # The open-ended cruise holds its (constant) Omega for ever: the frozen-time verdict (2.3).
            status = np.where(np.abs(omega) >= self.nu, UNSTABLE, status)
        return status.astype(np.uint8)


class NonlinearGyro:
    """The gimbaled gyrocompass of Bashirov (1983) on a fixed base: the full (2.4) or the averaged (4.9)-(4.12).

    Published in the same terms as the linear model: alpha is the heading error the
    spin axis makes (Bashirov's alpha, positive west: heading = true + alpha); gamma,
    alpha1 and delta1 have no counterpart and are NaN.
    """

    def __init__(self, scenario: Scenario):
        from gyrocompass_sim.physics.bashirov import BashirovModel
        from gyrocompass_sim.physics.bashirov_averaged import BashirovAveragedModel
        cls = BashirovModel if scenario.model == 'bashirov' else BashirovAveragedModel
        nl = scenario.nonlinear
        assert nl is not None, 'a nonlinear model comes with its NonlinearConfig'
        self.scenario = scenario
        self.earth = scenario.earth
        self.latitude_rad = scenario.start.latitude_rad
        self.model = cls(nl.parameters, self.latitude_rad, nl.initial, scenario.earth, rtol=nl.rtol)
        # The swing is undamped; its amplitude is judged against the small-amplitude frequency.
        self.slow_frequency_rad_s = self.model.system.small_amplitude_slow_frequency

    def sample(self, planned: motion.PlannedSegment, kin: motion.Kinematics, t: np.ndarray) -> dict:
        out = self.model.advance(t)
        earth = self.earth
        lat = np.full(t.size, self.latitude_rad)
        nan = np.full(t.size, math.nan)
        alpha, alpha_rate = out['heading_error'], -out['alpha_rate']
        amplitude = np.hypot(alpha, alpha_rate / self.slow_frequency_rad_s)
        status = np.where(amplitude <= self.scenario.gyro.settled_amplitude_rad, SETTLED, SETTLING)
        return {
            'latitude_rad': lat, 'longitude_rad': np.full(t.size, self.scenario.start.longitude_rad),
            'eastward_speed_mps': motion.eastward_inertial_speed(lat, 0.0, earth),
            'omega_rad_s': earth.rotation_rate_rad_s * np.sin(lat), 'speed_deviation_rad': np.zeros(t.size),
            'alpha_rad': alpha, 'beta_rad': out['beta'], 'gamma_rad': nan, 'alpha1_mps': nan, 'delta1_mps': nan,
            'alpha_rate_rad_s': alpha_rate, 'beta_rate_rad_s': out['beta_rate'],
            'p_alpha': -out['p_alpha'], 'p_beta': out['p_beta'], 'hamiltonian_j': out['hamiltonian'],
            'status': status.astype(np.uint8),
        }

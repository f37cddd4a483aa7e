"""Parameters to a frozen, validated scenario in SI units (parameter files: sim.parameter_file).

The one place where degrees and knots become radians and m/s, and where the
cross-parameter rules are checked (array lengths, what each segment kind allows,
the route's validity), so the node, the batch CLI and the sweeps refuse the same
things with the same words.
"""

from __future__ import annotations

from dataclasses import dataclass
import hashlib
import json
import math
from typing import TYPE_CHECKING



from gyrocompass_sim.sim import params
from gyrocompass_sim.sim.corrector import CorrectorConfig, CorrectorMode, InputErrors
from gyrocompass_sim.sim.parameter_file import read_parameter_file
from gyrocompass_sim.sim.params import KNOT_MPS, ConfigError, ParameterError
from gyrocompass_sim.physics.earth import EARTH, Earth
from gyrocompass_sim.physics.koshlyakov import Damping
from gyrocompass_sim.physics.motion import (MIN_EASTWARD_SPEED_FRACTION_OF_RU, Route, RouteError, Segment,
                                           SegmentKind, ShipState)

if TYPE_CHECKING:  # at run time imported only when a run needs it (numba)
    from gyrocompass_sim.physics.bashirov import BashirovInitialConditions, BashirovParameters

MANEUVER_ARRAYS = ('maneuvers.kinds', 'maneuvers.durations_s', 'maneuvers.turn_rates_dps',
                   'maneuvers.speeds_kn')


@dataclass(frozen=True)
class GyroConfig:
    """The compass's damping and initial state (SI)."""

    damping: Damping
    initial_alpha_rad: float
    initial_beta_rad: float
    initial_gamma_rad: float
    settled_amplitude_rad: float


@dataclass(frozen=True)
class NoiseConfig:
    """Noise on the published heading: white, a Gauss-Markov bias, and quantisation (SI)."""

    heading_stddev_rad: float
    bias_stddev_rad: float
    bias_correlation_time_s: float
    quantization_rad: float


@dataclass(frozen=True)
class NmeaSettings:
    """NMEA 0183 output: sentence sets per second (0 = none), talker ID, and an optional UDP target."""

    rate_hz: float
    talker_id: str
    udp_host: str
    udp_port: int


@dataclass(frozen=True)
class NonlinearConfig:
    """The gyrocompass of Bashirov (1983): its physical parameters, start and tolerance.

    ``initial`` has its azimuth positive east, as Bashirov's module takes it.
    """

    parameters: BashirovParameters
    initial: BashirovInitialConditions
    rtol: float


BASHIROV_FIELDS = ('rotor_polar_inertia_kgm2', 'rotor_equatorial_inertia_kgm2', 'rotor_speed_rpm',
                   'casing_inertia_kgm2', 'gimbal_inertia_kgm2', 'mass_kg', 'pendulum_offset_m')


def _nonlinear(v: dict) -> NonlinearConfig:
    """The nonlinear model's configuration; imported only when a run needs it (numba)."""
    from gyrocompass_sim.physics.bashirov import BashirovInitialConditions, BashirovParameters
    try:
        parameters = BashirovParameters(**{f: v[f'bashirov.{f}'] for f in BASHIROV_FIELDS})
        # gyro.initial_azimuth_error_deg is the heading error, indicated - true, for every
        # model; the spin axis then points that far west of the meridian (Bashirov's alpha).
        initial = BashirovInitialConditions(azimuth_rad=-math.radians(v['gyro.initial_azimuth_error_deg']),
                                            tilt_rad=math.radians(v['gyro.initial_tilt_beta_deg']),
                                            nutation='excited' if v['bashirov.nutation'] == 'excited' else 'none')
    except ValueError as err:
        raise ConfigError(f'parameter {err}') from None
    return NonlinearConfig(parameters, initial, v['bashirov.rtol'])


@dataclass(frozen=True, eq=False)
class Scenario:
    """Everything one run needs, validated, in SI units.

    ``parameters`` holds every parameter value (defaults included) as the user would
    write it, sorted by name: it is what goes into a bag, and what the hash covers.
    """

    model: str
    publish_rate_hz: float
    real_time_factor: float
    duration_s: float
    seed: int
    frame_id: str
    epoch_s: float
    qos: str
    wait_for_subscribers: int
    publish_ship: bool
    start: ShipState
    segments: tuple
    gyro: GyroConfig
    noise: NoiseConfig
    nmea: NmeaSettings
    corrector: CorrectorConfig
    nonlinear: NonlinearConfig | None
    route: Route
    earth: Earth
    parameters: tuple

    @property
    def parameter_dict(self) -> dict:
        return dict(self.parameters)

    @property
    def end_time_s(self) -> float:
        """When the run ends: ``duration_s``, else the end of the last manoeuvre; inf if neither."""
        if self.duration_s > 0.0:
            return self.duration_s
        return self.route.maneuvers_duration_s if self.segments else math.inf

    def config_hash(self) -> str:
        """SHA-256 of the full parameter set: two runs with the same hash are the same run."""
        text = json.dumps(self.parameters, sort_keys=True, separators=(',', ':'))
        return hashlib.sha256(text.encode()).hexdigest()


def _segments(values: dict, start_speed_mps: float) -> tuple:
    kinds = values['maneuvers.kinds']
    lengths = {name: len(values[name]) for name in MANEUVER_ARRAYS}
    optional = ('maneuvers.turn_rates_dps', 'maneuvers.speeds_kn')
    for name in MANEUVER_ARRAYS[1:]:
        if lengths[name] != len(kinds) and not (name in optional and lengths[name] == 0):
            raise ParameterError(name, list(values[name]),
                                 'maneuvers.kinds, maneuvers.durations_s, maneuvers.turn_rates_dps and '
                                 'maneuvers.speeds_kn must have the same length (got '
                                 + ', '.join(str(lengths[n]) for n in MANEUVER_ARRAYS) + ')')
    segments, speed = [], start_speed_mps
    for i, kind in enumerate(map(SegmentKind, kinds)):
        rate_dps = values['maneuvers.turn_rates_dps'][i] if lengths['maneuvers.turn_rates_dps'] else 0.0
        end_kn = values['maneuvers.speeds_kn'][i] if lengths['maneuvers.speeds_kn'] else speed / KNOT_MPS
        if kind == SegmentKind.TURN and rate_dps == 0.0:
            raise ParameterError(f'maneuvers.turn_rates_dps[{i}]', rate_dps, 'a turn needs a non-zero rate')
        if kind != SegmentKind.TURN and rate_dps != 0.0:
            raise ParameterError(f'maneuvers.turn_rates_dps[{i}]', rate_dps,
                                 f'must be 0 for a {kind} segment (only a turn turns)')
        if kind != SegmentKind.ACCELERATE and abs(end_kn * KNOT_MPS - speed) > 1e-9:
            raise ParameterError(f'maneuvers.speeds_kn[{i}]', end_kn,
                                 f'a {kind} keeps its speed ({speed / KNOT_MPS:g} kn); '
                                 "change speed with an 'accelerate' segment")
        end_mps = end_kn * KNOT_MPS if kind == SegmentKind.ACCELERATE else speed
        segments.append(Segment(kind, values['maneuvers.durations_s'][i], math.radians(rate_dps), end_mps))
        speed = end_mps
    return tuple(segments)


def corrector_config(v: dict, earth: Earth = EARTH) -> CorrectorConfig:
    """The corrector's configuration from validated values (SI).

    A manual entry must leave the corrector's alpha* finite on every course: the entered
    speed due west must not cancel the Earth's rotation at the entered latitude
    (V = R U cos(phi) - v above 1 % of R U, as the route is held to).
    """
    speed_mps = v['corrector.speed_kn'] * KNOT_MPS
    latitude_rad = math.radians(v['corrector.latitude_deg'])
    ru = earth.radius_m * earth.rotation_rate_rad_s
    mode = CorrectorMode(v['corrector.mode'])
    westward_v = ru * math.cos(latitude_rad) - speed_mps
    if mode is CorrectorMode.MANUAL and westward_v < MIN_EASTWARD_SPEED_FRACTION_OF_RU * ru:
        raise ParameterError('corrector.speed_kn', v['corrector.speed_kn'],
                             f"at corrector.latitude_deg = {v['corrector.latitude_deg']:g} a westward course "
                             "would cancel the Earth's rotation (V = R U cos(phi) - v below 1 % of R U); "
                             'the correction would be singular')
    errors = InputErrors(speed_bias_mps=v['corrector.log_speed_bias_kn'] * KNOT_MPS,
                         speed_scale_error=v['corrector.log_scale_error_pct'] / 100.0,
                         latency_s=v['corrector.log_latency_s'], update_rate_hz=v['corrector.log_update_rate_hz'],
                         latitude_error_rad=math.radians(v['corrector.gnss_latitude_error_deg']))
    return CorrectorConfig(mode, speed_mps, latitude_rad, errors)


def scenario_from_parameters(values: dict, earth: Earth = EARTH) -> Scenario:
    """Validate parameter values (defaults fill the rest) into a Scenario.

    Raises ConfigError (one line, naming the parameter, the value and what is allowed).
    """
    v = params.validate(values)
    start = ShipState(math.radians(v['start.latitude_deg']), math.radians(v['start.longitude_deg']),
                      math.radians(v['start.heading_deg']), v['start.speed_kn'] * KNOT_MPS)
    segments = _segments(v, start.speed_mps)
    if v['model'] != 'koshlyakov' and (start.speed_mps != 0.0 or segments):
        raise ParameterError('model', v['model'], 'the nonlinear models have a fixed base: '
                             'start.speed_kn must be 0 and maneuvers empty')
    try:
        params.validate_talker_id(v['nmea.talker_id'])
    except ValueError as err:
        raise ConfigError(f'parameter {err}') from None
    route = Route(start, segments, earth)
    scenario = Scenario(
        model=v['model'], publish_rate_hz=v['publish_rate_hz'], real_time_factor=v['real_time_factor'],
        duration_s=v['duration_s'], seed=v['seed'], frame_id=v['frame_id'], epoch_s=v['epoch_s'],
        qos=v['qos'], wait_for_subscribers=v['wait_for_subscribers'],
        publish_ship=v['publish_ship'], start=start, segments=segments,
        gyro=GyroConfig(Damping(v['gyro.damping_b1'], v['gyro.damping_b2']),
                        math.radians(v['gyro.initial_azimuth_error_deg']),
                        math.radians(v['gyro.initial_tilt_beta_deg']),
                        math.radians(v['gyro.initial_tilt_gamma_deg']),
                        math.radians(v['gyro.settled_amplitude_deg'])),
        noise=NoiseConfig(math.radians(v['noise.heading_stddev_deg']), math.radians(v['noise.bias_stddev_deg']),
                          v['noise.bias_correlation_time_s'], math.radians(v['noise.quantization_deg'])),
        nmea=NmeaSettings(v['nmea.rate_hz'], v['nmea.talker_id'], v['nmea.udp_host'], v['nmea.udp_port']),
        corrector=corrector_config(v, earth),
        nonlinear=_nonlinear(v) if v['model'] != 'koshlyakov' else None,
        route=route, earth=earth,
        parameters=tuple(sorted((k, list(x) if isinstance(x, tuple) else x) for k, x in v.items())),
    )
    until = scenario.end_time_s if math.isfinite(scenario.end_time_s) else route.maneuvers_duration_s
    try:
        route.check(until)
    except RouteError as err:
        raise ConfigError(f'route refused: {err}') from None
    return scenario


def load_scenario(path, overrides: dict | None = None, earth: Earth = EARTH,
                  node: str = '/gyrocompass_node') -> Scenario:
    """A Scenario from the sections of a parameter file that apply to ``node`` (a fully qualified
    node name: ``/gyro2/gyrocompass_node`` for a compass in ``/gyro2``), with optional overrides by
    parameter name."""
    values = read_parameter_file(path, node)
    values.update(overrides or {})
    return scenario_from_parameters(values, earth)

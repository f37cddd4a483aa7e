"""The parameter table: every ROS parameter of the simulation, its type, default, unit and range.

One table serves the node (which declares each entry with a ParameterDescriptor),
the batch CLI and the sweeps (which read parameter YAML files), and validation.
Degrees and knots appear here, at the boundary; :mod:`gyrocompass_sim.sim.scenario`
turns the values into SI dataclasses.
"""

from __future__ import annotations

from dataclasses import dataclass
import enum
import math
import re

from gyrocompass_sim.physics.motion import SegmentKind

DOUBLE, INTEGER, STRING, BOOL = 'double', 'integer', 'string', 'bool'
DOUBLE_ARRAY, STRING_ARRAY = 'double_array', 'string_array'


# The most characters of a value an error line shows.
MAX_SHOWN_CHARS = 80
# The longest string parameter value (a path's PATH_MAX); frame_id has a smaller limit of its own:
# it goes into three messages a sample.
MAX_STRING_CHARS = 4096
MAX_FRAME_ID_CHARS = 256


def _shortened(text: str) -> str:
    return text if len(text) <= MAX_SHOWN_CHARS else f'{text[:MAX_SHOWN_CHARS - 3]}... ({len(text)} characters)'


class ConfigError(ValueError):
    """A configuration that cannot run; the message is one line saying what is wrong."""


class ParameterError(ConfigError):
    """A parameter value outside what is allowed; the message is one line naming it."""

    def __init__(self, name: str, value, allowed: str):
        shown = name if isinstance(name, str) and name.isprintable() and len(name) <= MAX_SHOWN_CHARS \
            else _shortened(repr(name))
        super().__init__(f'parameter {shown} = {_shortened(repr(value))}: {allowed}')
        self.name = name
        self.value = value
        self.allowed = allowed


@dataclass(frozen=True)
class ParamSpec:
    """One parameter.

    Attributes:
        name: the ROS parameter name, dotted (``start.latitude_deg``).
        kind: one of DOUBLE, INTEGER, STRING, BOOL, DOUBLE_ARRAY, STRING_ARRAY.
        default: its default value.
        unit: the unit, '' if none.
        description: one line.
        min_value, max_value: the closed range of a number (or of each element).
        choices: the allowed strings, or () for any.
        exclusive_min, exclusive_max: True if min_value, max_value themselves are not allowed.
        read_only: True if it cannot change once the node runs.
        max_chars: the longest string (or string element) allowed.
    """

    name: str
    kind: str
    default: object
    unit: str
    description: str
    min_value: float = -math.inf
    max_value: float = math.inf
    choices: tuple = ()
    exclusive_min: bool = False
    exclusive_max: bool = False
    read_only: bool = True
    max_chars: int = MAX_STRING_CHARS

    def allowed(self) -> str:
        """The allowed range in words, for error messages and descriptors."""
        if self.choices:
            return 'must be one of ' + ', '.join(repr(c) for c in self.choices)
        if self.kind in (DOUBLE, INTEGER, DOUBLE_ARRAY):
            each = 'each element ' if self.kind == DOUBLE_ARRAY else ''
            lower = '(' if self.exclusive_min else '['
            upper = ')' if self.exclusive_max else ']'
            unit = f' {self.unit}' if self.unit else ''
            return f'{each}must be a finite number in {lower}{self.min_value:g}, {self.max_value:g}{upper}{unit}'
        if self.kind == BOOL:
            return 'must be true or false'
        return f'must be a {self.kind.replace("_", " ")}'

    def check(self, value):
        """Return ``value`` converted to this parameter's type, or raise ParameterError."""
        if self.kind == BOOL:
            if not isinstance(value, bool):
                raise ParameterError(self.name, value, self.allowed())
            return value
        if self.kind == STRING:
            if not isinstance(value, str) or (self.choices and value not in self.choices):
                raise ParameterError(self.name, value, self.allowed())
            self._length(value, value)
            return value
        if self.kind == STRING_ARRAY:
            if isinstance(value, str) or not isinstance(value, (list, tuple)):
                raise ParameterError(self.name, value, 'must be a list of strings')
            for item in value:
                if not isinstance(item, str) or (self.choices and item not in self.choices):
                    raise ParameterError(self.name, value, self.allowed())
                self._length(item, value)
            return tuple(value)
        if self.kind == DOUBLE_ARRAY:
            if isinstance(value, (str, bytes)) or not isinstance(value, (list, tuple)):
                raise ParameterError(self.name, value, 'must be a list of numbers')
            return tuple(self._number(v, value) for v in value)
        if self.kind == INTEGER:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ParameterError(self.name, value, 'must be an integer')
            self._range(value, value)
            return value
        return self._number(value, value)

    def _length(self, text: str, whole) -> None:
        if len(text) > self.max_chars:
            raise ParameterError(self.name, whole, f'at most {self.max_chars} characters')

    def _number(self, v, whole):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ParameterError(self.name, whole, self.allowed())
        v = float(v)
        self._range(v, whole)
        return v

    def _range(self, v, whole):
        too_big = v >= self.max_value if self.exclusive_max else v > self.max_value
        too_small = v <= self.min_value if self.exclusive_min else v < self.min_value
        if not math.isfinite(v) or too_small or too_big:
            raise ParameterError(self.name, whole, self.allowed())


def _p(name, kind, default, unit, description, **kw) -> ParamSpec:
    return ParamSpec(name, kind, default, unit, description, **kw)


MODELS = ('koshlyakov', 'bashirov', 'bashirov_averaged')


class MotionSource(enum.Enum):
    """Where the ship's motion comes from."""

    SCRIPTED = 'scripted'   # the maneuvers.* segments
    ROS = 'ros'             # live ROS input: nav_msgs/Odometry (with NavSatFix) or gyrocompass_msgs/ShipMotion
    NMEA = 'nmea'           # live NMEA 0183 over UDP
    TRACK = 'track'         # a track file (NMEA log, CSV, GPX; in the batch mode also a bag's /ship/motion)


QOS_CHOICES = ('reliable', 'sensor_data')
LIVE_INPUTS = ('odometry', 'ship_motion')
CORRECTOR_MODES = ('none', 'manual', 'auto')
KNOT_MPS = 1852.0 / 3600.0

PARAMETERS = (
    _p('model', STRING, 'koshlyakov', '', 'the gyrocompass model', choices=MODELS),
    _p('publish_rate_hz', DOUBLE, 10.0, 'Hz', 'rate of heading, imu, state and ship motion',
       min_value=0.01, max_value=1000.0),
    _p('real_time_factor', DOUBLE, 1.0, '', 'simulated seconds per wall second; 0 = as fast as possible',
       min_value=0.0, max_value=1e6, read_only=False),
    _p('duration_s', DOUBLE, 0.0, 's', 'length of the run; 0 = until stopped',
       min_value=0.0, max_value=1e8),
    _p('seed', INTEGER, 0, '', 'seed of the noise generator', min_value=0, max_value=2**63 - 1),
    _p('frame_id', STRING, 'gyrocompass', '', 'frame_id of the heading, imu and state messages',
       max_chars=MAX_FRAME_ID_CHARS),
    _p('epoch_s', DOUBLE, 0.0, 's', 'simulation time at the start, since the Unix epoch; -1 = the wall '
       'clock at start-up', min_value=-1.0, max_value=4e9),
    _p('qos', STRING, 'reliable', '', 'QoS of the published topics', choices=QOS_CHOICES),
    _p('wait_for_subscribers', INTEGER, 0, '', 'subscribers to wait for on every published topic (up to 30 s) '
       'before the first sample', min_value=0, max_value=1000),
    _p('publish_ship', BOOL, True, '', 'publish the ship: /ship/motion, and /clock when it is published; '
       'false for a second compass aboard a ship another compass publishes'),
    _p('start.latitude_deg', DOUBLE, 45.0, 'deg', 'latitude at the start, north positive',
       min_value=-89.9, max_value=89.9, exclusive_min=True, exclusive_max=True),
    _p('start.longitude_deg', DOUBLE, 0.0, 'deg', 'longitude at the start, east positive',
       min_value=-180.0, max_value=180.0),
    _p('start.heading_deg', DOUBLE, 0.0, 'deg', 'true heading at the start, clockwise from north',
       min_value=0.0, max_value=360.0, exclusive_max=True),
    _p('start.speed_kn', DOUBLE, 0.0, 'kn', 'speed over ground at the start', min_value=0.0, max_value=100.0),
    _p('gyro.damping_b1', DOUBLE, 2.5e-4, '1/s', 'dissipation b1 of Koshlyakov (1.7)',
       min_value=0.0, max_value=1.0),
    _p('gyro.damping_b2', DOUBLE, 2.5e-4, '1/s', 'dissipation b2 of Koshlyakov (1.7)',
       min_value=0.0, max_value=1.0),
    _p('gyro.initial_azimuth_error_deg', DOUBLE, 0.0, 'deg',
       'heading error at switch-on, indicated - true, off the equilibrium (0 = settled); bashirov: '
       'the spin axis from the meridian, positive west',
       min_value=-170.0, max_value=170.0),
    _p('gyro.initial_tilt_beta_deg', DOUBLE, 0.0, 'deg', 'beta(0): initial tilt about the east axis',
       min_value=-10.0, max_value=10.0),
    _p('gyro.initial_tilt_gamma_deg', DOUBLE, 0.0, 'deg', 'gamma(0): initial tilt about the north axis',
       min_value=-10.0, max_value=10.0),
    _p('gyro.settled_amplitude_deg', DOUBLE, 0.25, 'deg',
       'status is SETTLED while the free-oscillation amplitude stays below this', min_value=0.0,
       max_value=90.0),
    _p('maneuvers.kinds', STRING_ARRAY, [], '', 'segment kinds, in order',
       choices=tuple(kind.value for kind in SegmentKind)),
    _p('maneuvers.durations_s', DOUBLE_ARRAY, [], 's', 'segment durations', min_value=1e-3, max_value=1e8),
    _p('maneuvers.turn_rates_dps', DOUBLE_ARRAY, [], 'deg/s',
       'rate of turn of each segment, negative = port (0 unless a turn)', min_value=-30.0, max_value=30.0),
    _p('maneuvers.speeds_kn', DOUBLE_ARRAY, [], 'kn', 'speed at the end of each segment',
       min_value=0.0, max_value=100.0),
    _p('noise.heading_stddev_deg', DOUBLE, 0.0, 'deg', 'white noise on the published heading',
       min_value=0.0, max_value=10.0),
    _p('noise.bias_stddev_deg', DOUBLE, 0.0, 'deg', 'stationary stddev of the Gauss-Markov heading bias',
       min_value=0.0, max_value=10.0),
    _p('noise.bias_correlation_time_s', DOUBLE, 3600.0, 's', 'correlation time of the Gauss-Markov bias',
       min_value=1e-3, max_value=1e9),
    _p('noise.quantization_deg', DOUBLE, 0.0, 'deg', 'resolution of the published heading; 0 = none',
       min_value=0.0, max_value=10.0),

    _p('corrector.mode', STRING, 'auto', '',
       "speed and latitude correction of every output: 'none' = the raw indicated heading, 'manual' = "
       "from corrector.speed_kn and corrector.latitude_deg, 'auto' = from the ship's log and GNSS",
       choices=CORRECTOR_MODES, read_only=False),
    _p('corrector.speed_kn', DOUBLE, 0.0, 'kn', 'manual mode: the speed the crew entered',
       min_value=0.0, max_value=100.0, read_only=False),
    _p('corrector.latitude_deg', DOUBLE, 0.0, 'deg', 'manual mode: the latitude the crew entered, north positive',
       min_value=-89.9, max_value=89.9, exclusive_min=True, exclusive_max=True, read_only=False),
    _p('corrector.log_speed_bias_kn', DOUBLE, 0.0, 'kn', 'auto mode: added to the log\'s speed',
       min_value=-10.0, max_value=10.0),
    _p('corrector.log_scale_error_pct', DOUBLE, 0.0, '%', 'auto mode: scale error of the log (5 = reads 5 % high)',
       min_value=-50.0, max_value=50.0),
    _p('corrector.log_latency_s', DOUBLE, 0.0, 's', 'auto mode: age of the log\'s reading when it is used',
       min_value=0.0, max_value=3600.0),
    _p('corrector.log_update_rate_hz', DOUBLE, 0.0, 'Hz', 'auto mode: refresh rate of the log\'s reading; '
       '0 = every sample', min_value=0.0, max_value=100.0),
    _p('corrector.gnss_latitude_error_deg', DOUBLE, 0.0, 'deg', 'auto mode: added to the GNSS latitude',
       min_value=-5.0, max_value=5.0),

    _p('nmea.rate_hz', DOUBLE, 1.0, 'Hz', 'rate of the NMEA 0183 sentences; 0 = none',
       min_value=0.0, max_value=100.0),
    _p('nmea.talker_id', STRING, 'HE', '', 'NMEA talker ID (HE = north-seeking gyro)'),
    _p('nmea.udp_host', STRING, '', '', 'host to send NMEA datagrams to; empty = no UDP'),
    _p('nmea.udp_port', INTEGER, 10110, '', 'UDP port of the NMEA datagrams', min_value=1, max_value=65535),
    _p('motion.source', STRING, 'scripted', '', 'where the ship\'s motion comes from',
       choices=tuple(m.value for m in MotionSource)),
    _p('motion.track_file', STRING, '', '', 'the track file (NMEA log, CSV, GPX) that motion.source track follows'),
    _p('motion.smoothing_time_s', DOUBLE, 0.0, 's', 'tau of the smoothing spline on measured motion; '
       '0 = interpolate the samples', min_value=0.0, max_value=3600.0),
    _p('motion.lag_s', DOUBLE, 1.0, 's', 'half-width of the causal estimator\'s window on live motion; '
       'the output lags the input by it (at least one sample spacing)', min_value=0.0, max_value=60.0),
    _p('motion.nmea_bind_host', STRING, '127.0.0.1', '', 'address the NMEA 0183 UDP input binds to '
       '(motion.source nmea); another than 127.0.0.1 must be asked for'),
    _p('motion.nmea_bind_port', INTEGER, 10110, '', 'UDP port of the NMEA 0183 input', min_value=1, max_value=65535),
    _p('motion.timeout_s', DOUBLE, 2.0, 's', 'live motion older than this is stale: the compass holds the '
       'last motion and says so', min_value=0.01, max_value=3600.0),
    _p('motion.input', STRING, 'odometry', '', 'the message motion.source ros follows',
       choices=LIVE_INPUTS),
    _p('motion.odometry_topic', STRING, 'odom', '', 'nav_msgs/Odometry topic (motion.input odometry), '
       'relative to the node\'s namespace'),
    _p('motion.navsatfix_topic', STRING, 'fix', '', 'sensor_msgs/NavSatFix topic of the position beside the '
       'Odometry; empty = integrate it from start.*'),
    _p('motion.ship_motion_topic', STRING, 'ship/motion', '', 'gyrocompass_msgs/ShipMotion topic '
       '(motion.input ship_motion), relative to the node\'s namespace'),
    _p('motion.world_frame', STRING, 'odom', '', 'header.frame_id the Odometry must have (ENU, REP-105)'),
    _p('motion.child_frame', STRING, 'base_link', '', 'child_frame_id the Odometry must have (the body, FLU)'),
    _p('bashirov.rotor_polar_inertia_kgm2', DOUBLE, 1.0e-3, 'kg m^2', 'C: polar moment of inertia of the rotor',
       min_value=1e-9, max_value=1e3),
    _p('bashirov.rotor_equatorial_inertia_kgm2', DOUBLE, 0.6e-3, 'kg m^2',
       'A: equatorial moment of inertia of the rotor', min_value=1e-9, max_value=1e3),
    _p('bashirov.rotor_speed_rpm', DOUBLE, 20000.0, 'rpm', 'spin rate of the rotor', min_value=1.0,
       max_value=1e6),
    _p('bashirov.casing_inertia_kgm2', DOUBLE_ARRAY, [2.5e-3, 2.0e-3, 2.5e-3], 'kg m^2',
       "A1', A2', A3': principal moments of inertia of the casing", min_value=0.0, max_value=1e3),
    _p('bashirov.gimbal_inertia_kgm2', DOUBLE_ARRAY, [1.6e-3, 3.2e-3, 1.6e-3], 'kg m^2',
       'A1, A2, A3: principal moments of inertia of the outer gimbal', min_value=0.0, max_value=1e3),
    _p('bashirov.mass_kg', DOUBLE, 2.0, 'kg', 'M: mass of the pendulous sensitive element',
       min_value=1e-6, max_value=1e4),
    _p('bashirov.pendulum_offset_m', DOUBLE, 3.2e-3, 'm',
       'l: offset of the centre of mass below the suspension point', min_value=1e-9, max_value=10.0),
    _p('bashirov.nutation', STRING, 'none', '',
       "'none': start on the slow motion; 'excited': released at rest, which excites nutation",
       choices=('none', 'excited')),
    _p('bashirov.rtol', DOUBLE, 1e-10, '', 'relative tolerance of the nonlinear integrator',
       min_value=1e-14, max_value=1e-3),
)

PARAMETERS_BY_NAME = {p.name: p for p in PARAMETERS}


def validate(values: dict) -> dict:
    """Every parameter checked and converted: the defaults, overridden by ``values``.

    Raises ParameterError for an unknown name or a value outside its range.
    """
    out = {}
    for name, value in values.items():
        spec = PARAMETERS_BY_NAME.get(name)
        if spec is None:
            raise ParameterError(name, value, 'unknown parameter')
        out[name] = spec.check(value)
    for spec in PARAMETERS:
        out.setdefault(spec.name, spec.check(spec.default))
    return out


_TALKER_RE = re.compile(r'[A-Z0-9]{2}')


def validate_talker_id(talker_id: object) -> str:
    """Return ``talker_id`` if it is exactly two upper-case letters or digits, else ValueError."""
    if not isinstance(talker_id, str) or not _TALKER_RE.fullmatch(talker_id):
        raise ValueError(
            f'nmea.talker_id = {talker_id!r}: must be exactly two upper-case letters or digits')
    return talker_id

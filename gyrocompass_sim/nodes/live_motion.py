"""gyrocompass_node's live motion input (``motion.source`` ros or nmea): messages or datagrams -> LiveFollower.

``motion.source ros`` subscribes, by relative (remappable) names, to either
``nav_msgs/Odometry`` (REP-105: pose in the ENU world frame ``motion.world_frame``, twist in
the body frame ``motion.child_frame``; the position from the latest ``sensor_msgs/NavSatFix``
with a fix, carried to the Odometry's stamp by its velocity, or integrated from ``start.*``
when ``motion.navsatfix_topic`` is empty) or ``gyrocompass_msgs/ShipMotion`` (another
compass's ship, a replayed bag's /ship/motion). ``motion.source nmea`` reads NMEA 0183
datagrams from a non-blocking UDP socket that a 100 Hz timer of the executor polls.

Every sample is offered to the LiveFollower with its arrival time (the monotonic clock);
what it rejects is logged in one rate-limited line and the node goes on. The sample blocks
the follower makes final go out through the node's MessageFactory path at once (from the
callback that made them final) and from a timer while the input is stale and the follower
holds the last motion. ``/diagnostics`` carries the input's state at 1 Hz.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import re
import struct
import time

from diagnostic_msgs.msg import DiagnosticArray
from gyrocompass_msgs.msg import GyroState, ShipMotion
from nav_msgs.msg import Odometry
from sensor_msgs.msg import NavSatFix, NavSatStatus

from gyrocompass_sim.motion.config import motion_config
from gyrocompass_sim.motion.live_follow import LiveFollower
from gyrocompass_sim.motion.nmea_udp import NmeaUdpReceiver
from gyrocompass_sim.motion.odometry import odometry_sample
from gyrocompass_sim.motion.samples import MotionSample
from gyrocompass_sim.physics.angles import wrap_2pi
from gyrocompass_sim.physics.motion import carried
from gyrocompass_sim.sim import params, topics
from gyrocompass_sim.sim.scenario import Scenario
from gyrocompass_sim.sim.stamps import ns_from_sec_nanosec, stamp_to_ns
from gyrocompass_sim.wire.cdr import ENCAPSULATION, string_at
from gyrocompass_sim.wire.messages import diagnostic_array

NMEA_POLL_HZ = 100.0     # the UDP socket is read this often (a datagram waits at most 10 ms)
HOLD_PUMP_HZ = 20.0      # while stale, held samples go out at least this often
DIAGNOSTICS_HZ = 1.0
THROTTLE_S = 5.0         # each kind of rejection, and a stale input, is logged at most this often
STATUS_NAME = 'motion input'
# The constants of gyrocompass_msgs/GyroState.motion_input.
MOTION_OWN, MOTION_LIVE, MOTION_HOLDING = GyroState.MOTION_OWN, GyroState.MOTION_LIVE, GyroState.MOTION_HOLDING
# diagnostic_msgs/DiagnosticStatus levels.
OK, WARN = 0, 1


def ship_motion_sample(msg) -> MotionSample:
    """The MotionSample of a gyrocompass_msgs/ShipMotion: its stamp, position, speed, v_N/v_E course and heading."""
    course = float(wrap_2pi(math.atan2(msg.v_east, msg.v_north))) if math.hypot(msg.v_east, msg.v_north) > 0.0 \
        else math.nan
    return MotionSample(stamp_to_ns(msg.header.stamp), msg.latitude, msg.longitude, msg.speed, course, msg.heading)


def odometry_parts(msg) -> tuple:
    """(stamp_ns, orientation (x, y, z, w), body velocity (v_x, v_y) m/s) of a nav_msgs/Odometry."""
    q = msg.pose.pose.orientation
    v = msg.twist.twist.linear
    return stamp_to_ns(msg.header.stamp), (q.x, q.y, q.z, q.w), (v.x, v.y)


# nav_msgs/Odometry in CDR after its two frame strings (8-aligned from the end of the header): pose.pose's
# position (3 doubles) and orientation (4), pose.covariance (36), then twist.twist.linear (3), angular (3)
# and twist.covariance (36).
_STAMP = struct.Struct('<iI')
_ORIENTATION = struct.Struct('<4d')
_LINEAR_XY = struct.Struct('<2d')
_ORIENTATION_AT, _LINEAR_AT, _ODOMETRY_TAIL = 3 * 8, (7 + 36) * 8, (7 + 36 + 6 + 36) * 8


def odometry_cdr_parts(data: bytes) -> tuple:
    """(frame_id, child_frame_id, stamp_ns, orientation (x, y, z, w), body velocity (v_x, v_y) m/s) of a
    nav_msgs/Odometry from its CDR (little endian, XCDR1, as rmw writes it), read without building the message.

    Raises ValueError (one line) for other data: another encapsulation, or too few bytes.
    """
    if data[:2] != ENCAPSULATION[:2]:
        raise ValueError(f'not little-endian CDR (encapsulation {data[:2].hex()})')
    if len(data) < 12:
        raise ValueError(f'{len(data)} bytes are too few for an Odometry')
    sec, nanosec = _STAMP.unpack_from(data, 4)
    frame_id, offset = string_at(data, 12)
    child_frame_id, offset = string_at(data, offset)
    offset += -(offset - len(ENCAPSULATION)) % 8
    if len(data) < offset + _ODOMETRY_TAIL:
        raise ValueError(f'{len(data)} bytes are too few for an Odometry with these frame ids')
    return (frame_id, child_frame_id, ns_from_sec_nanosec(sec, nanosec), _ORIENTATION.unpack_from(data, offset +
            _ORIENTATION_AT), _LINEAR_XY.unpack_from(data, offset + _LINEAR_AT))


class Throttle:
    """At most one log line per kind of message every ``period_s``; the kind is the text without its numbers
    and quoted values, so that 'speed 150.0 kn' and 'speed 160.2 kn' are one kind, a NaN and a backwards
    stamp two. rclpy's ``throttle_duration_sec`` would hold back every reason of one call site at once."""

    _VARYING = re.compile(r"'[^']*'|\*[0-9A-Fa-f]{2}|[-+]?[0-9][0-9.]*")

    def __init__(self, period_s: float = THROTTLE_S) -> None:
        self.period_ns = round(period_s * 1e9)
        self._last_ns: dict = {}

    def due(self, text: str, now_ns: int) -> bool:
        """Whether a line of ``text``'s kind may be logged at ``now_ns`` (monotonic); if so, that is noted."""
        kind = self._VARYING.sub('#', text)
        last = self._last_ns.get(kind)
        if last is not None and now_ns - last < self.period_ns:
            return False
        self._last_ns[kind] = now_ns
        return True


@dataclass
class _Position:
    """The position that goes with an Odometry: the last fix (or the dead-reckoned point) and its stamp."""

    stamp_ns: int
    latitude_rad: float
    longitude_rad: float


@dataclass(frozen=True)
class InputState:
    """What /diagnostics says about the motion input (``diagnostic_array`` reads these fields)."""

    level: int
    text: str
    values: tuple
    stamp_ns: int


class LiveMotion:
    """The live input of one gyrocompass_node: subscriptions or socket, the follower, and what it makes final.

    Args:
        node: the GyrocompassNode (its logger, its scenario, its ``publish_live_blocks``).
        scenario: the node's scenario (``motion.source`` ros or nmea).
        values: the node's parameter values.
        qos: the input subscriptions' QoS profile.

    Raises ConfigError (one line) for a scenario the follower refuses, an input topic that
    is the node's own /ship/motion, or an NMEA address that cannot be bound.
    """

    def __init__(self, node, scenario: Scenario, values: dict, qos) -> None:
        self.node = node
        self.log = node.get_logger()
        self.source = params.MotionSource(values['motion.source'])
        self.follower = LiveFollower(scenario, motion_config(scenario.parameter_dict))
        self.earth = scenario.earth
        self.values = values
        self.qos = qos
        self.world_frame = values['motion.world_frame']
        self.child_frame = values['motion.child_frame']
        self.input_name = ''
        self._fix: _Position | None = None
        self._reckoned: _Position | None = None
        self._start = scenario.start
        self._was_stale = False
        self.refused = 0
        self.throttle = Throttle()
        self.receiver = None
        self.diag_pub = node.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, 10)
        self.status_prefix = topics.status_prefix(node.get_namespace(), node.get_name())
        if self.source is params.MotionSource.ROS and values['motion.input'] == 'ship_motion' and \
                scenario.publish_ship and node.resolve_topic_name(values['motion.ship_motion_topic']) == topics.MOTION:
            raise params.ConfigError(f'parameter motion.ship_motion_topic: {topics.MOTION} is this node\'s own '
                                     'output; set publish_ship false, or follow another topic')
        if self.source is params.MotionSource.NMEA:
            host, port = values['motion.nmea_bind_host'], values['motion.nmea_bind_port']
            self.receiver = NmeaUdpReceiver(host, port)
            self.input_name = f'NMEA 0183 on udp://{host}:{self.receiver.port}'

    def start(self) -> None:
        """Subscribe (or start polling the socket), and start the hold and diagnostics timers."""
        node = self.node
        if self.receiver is not None:
            node.create_timer(1.0 / NMEA_POLL_HZ, self._poll_nmea)
        elif self.values['motion.input'] == 'ship_motion':
            sub = node.create_subscription(ShipMotion, self.values['motion.ship_motion_topic'], self._on_ship_motion,
                                           self.qos)
            self.input_name = f'ShipMotion on {sub.topic_name}'
        else:
            # Raw: only the stamp, frames, orientation and velocity are read (odometry_cdr_parts), at a
            # fraction of the cost of building the whole message with its two covariances.
            sub = node.create_subscription(Odometry, self.values['motion.odometry_topic'], self._on_odometry,
                                           self.qos, raw=True)
            self.input_name = f'Odometry on {sub.topic_name}'
            fix_topic = self.values['motion.navsatfix_topic']
            if fix_topic:
                fix = node.create_subscription(NavSatFix, fix_topic, self._on_fix, self.qos)
                self.input_name += f' with NavSatFix on {fix.topic_name}'
            else:
                self.input_name += ', the position integrated from start.*'
        node.create_timer(1.0 / HOLD_PUMP_HZ, self._pump)
        node.create_timer(1.0 / DIAGNOSTICS_HZ, self._publish_diagnostics)
        self.log.info(f'following {self.input_name}')

    # ---- inputs ------------------------------------------------------------------------

    def _on_fix(self, msg) -> None:
        if msg.status.status < NavSatStatus.STATUS_FIX or not (math.isfinite(msg.latitude)
                                                               and math.isfinite(msg.longitude)):
            self._warn(f'NavSatFix without a usable fix (status {msg.status.status}, latitude {msg.latitude}, '
                       f'longitude {msg.longitude}): ignored')
            return
        self._fix = _Position(stamp_to_ns(msg.header.stamp), math.radians(msg.latitude), math.radians(msg.longitude))

    def _on_odometry(self, data: bytes) -> None:
        arrival_ns = time.monotonic_ns()
        try:
            frame_id, child_frame_id, stamp_ns, orientation, body_velocity = odometry_cdr_parts(data)
        except ValueError as e:
            self.refused += 1
            self._warn(f'Odometry rejected: {e}', 'undecodable')
            return
        if frame_id != self.world_frame or child_frame_id != self.child_frame:
            self.refused += 1
            self._warn(f'Odometry rejected: frame_id {frame_id!r}, child_frame_id '
                       f'{child_frame_id!r}; motion.world_frame is {self.world_frame!r}, '
                       f'motion.child_frame {self.child_frame!r}', f'frame {frame_id} {child_frame_id}')
            return
        base = self._fix if self.values['motion.navsatfix_topic'] else self._reckoned
        if base is None and not self.values['motion.navsatfix_topic']:
            base = _Position(stamp_ns, self._start.latitude_rad, self._start.longitude_rad)
        if base is None:
            self.refused += 1
            self._reject(stamp_ns, 'no NavSatFix with a fix yet')
            return
        heading_only = odometry_sample(stamp_ns, orientation, body_velocity, base.latitude_rad, base.longitude_rad)
        v_north = heading_only.speed_mps * math.cos(heading_only.course_rad) if heading_only.speed_mps > 0 else 0.0
        v_east = heading_only.speed_mps * math.sin(heading_only.course_rad) if heading_only.speed_mps > 0 else 0.0
        latitude, longitude = carried(base.latitude_rad, base.longitude_rad, v_north, v_east,
                                      (stamp_ns - base.stamp_ns) * 1e-9, self.earth)
        sample = MotionSample(stamp_ns, latitude, longitude, heading_only.speed_mps, heading_only.course_rad,
                              heading_only.heading_rad)
        if self._offer(sample, arrival_ns) and not self.values['motion.navsatfix_topic']:
            self._reckoned = _Position(stamp_ns, latitude, longitude)

    def _on_ship_motion(self, msg) -> None:
        self._offer(ship_motion_sample(msg), time.monotonic_ns())

    def _poll_nmea(self) -> None:
        samples, reasons = self.receiver.receive()
        now_ns = time.monotonic_ns()
        for reason in reasons:
            self.refused += 1
            self._warn(f'{self.input_name}: sentence rejected: {reason} ({self.rejected} rejected so far)',
                       reason.split('...: ', 1)[-1])
        for sample in samples:
            self._offer(sample, now_ns)

    def _offer(self, sample: MotionSample, arrival_ns: int) -> bool:
        """Offer ``sample`` to the follower and publish what it made final; whether it was accepted."""
        reason = self.follower.offer(sample, arrival_ns)
        if reason is not None:
            self._reject(sample.stamp_ns, reason)
            return False
        self._pump()
        return True

    @property
    def rejected(self) -> int:
        """Samples rejected: by the follower, and before it (a frame mismatch, no fix yet, a bad sentence)."""
        return self.follower.rejected + self.refused

    def _reject(self, stamp_ns: int, reason: str) -> None:
        self._warn(f'{self.input_name}: sample stamped {stamp_ns * 1e-9:.3f} s rejected: {reason} '
                   f'({self.rejected} rejected so far)', reason)

    def _warn(self, line: str, kind: str | None = None) -> None:
        """Log ``line`` unless a line of its kind (``kind``, default the line) was logged within THROTTLE_S."""
        if self.throttle.due(line if kind is None else kind, time.monotonic_ns()):
            self.log.warning(line)

    # ---- outputs -----------------------------------------------------------------------

    def _pump(self) -> None:
        """Publish the blocks the follower has made final; log the input going stale and coming back."""
        now_ns = time.monotonic_ns()
        stale = self.follower.epoch_ns is not None and self.follower.stale(now_ns)
        if stale and not self._was_stale:
            timeout_s = self.values['motion.timeout_s']
            self.throttle.due('stale', now_ns)  # the repeats below come THROTTLE_S after this line
            self.log.warning(f'{self.input_name}: no sample for motion.timeout_s = {timeout_s:g} s; holding the last '
                             'motion')
        elif stale:
            self._warn(f'{self.input_name}: still stale, holding the last motion', 'stale')
        elif self._was_stale:
            self.log.info(f'{self.input_name}: input is back; following it again')
        self._was_stale = stale
        blocks = self.follower.blocks(now_ns)
        if blocks:
            self.node.publish_live_blocks(self.follower, blocks, MOTION_HOLDING if self.follower.holding
                                          else MOTION_LIVE)

    def state(self, now_ns: int, stamp_ns: int) -> InputState:
        """The input's state for /diagnostics: OK while following, WARN before the first sample and while stale."""
        f = self.follower
        values = (('source', self.input_name), ('accepted', str(f.accepted)), ('rejected', str(self.rejected)),
                  ('holding', 'true' if f.holding else 'false'))
        if f.epoch_ns is None:
            return InputState(WARN, 'waiting for the first motion sample', values, stamp_ns)
        if f.stale(now_ns) or f.holding:
            return InputState(WARN, f'stale: no sample for {self.values["motion.timeout_s"]:g} s, holding the last '
                              'motion', values, stamp_ns)
        return InputState(OK, 'following', values, stamp_ns)

    def _publish_diagnostics(self) -> None:
        now_ns = time.monotonic_ns()
        stamp_ns = self.node.get_clock().now().nanoseconds
        hardware_id = self.node.scenario.frame_id
        self.diag_pub.publish(diagnostic_array(self.state(now_ns, stamp_ns), self.status_prefix, hardware_id,
                                               STATUS_NAME))

    def close(self) -> None:
        if self.receiver is not None:
            self.receiver.close()

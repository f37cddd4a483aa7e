"""Sample blocks to ROS messages: the one place that builds messages.

The live node publishes these objects and the batch mode serialises the same
objects, so both emit the same bytes for the same scenario and seed.
"""

from __future__ import annotations

import math
import struct
from typing import TYPE_CHECKING

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from gyrocompass_msgs.msg import GyroState, Heading, ShipMotion, StabilityReport
from sensor_msgs.msg import Imu
from std_msgs.msg import Header, String

from gyrocompass_sim import topics
from gyrocompass_sim.nmea import NmeaScheduler, heading_sentences
from gyrocompass_sim.noise import VARIANCE_FLOOR_RAD2
from gyrocompass_sim.scenario import Scenario
from gyrocompass_sim.simulator import UNSTABLE, SampleBlock
from gyrocompass_sim.stability_monitor import STATUS_NAME
from gyrocompass_sim.stability_report import MESSAGE_FIELDS

if TYPE_CHECKING:
    from gyrocompass_sim import stability_report
    from gyrocompass_sim.stability_monitor import MonitorOutput

EARTH_FRAME = 'earth'


def stamp_ns(epoch_ns: int, sequence: int, rate_hz: float) -> int:
    """Stamp of sample k, ns: exact integer arithmetic, so no float drift over long runs."""
    return epoch_ns + round(sequence * 1e9 / rate_hz)


def to_time(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def quaternion_enu(heading_rad: float, beta_rad: float, gamma_rad: float) -> tuple:
    """Orientation (x, y, z, w) of the compass frame in ENU (REP-103).

    Yaw = pi/2 - heading (heading clockwise from north, yaw counter-clockwise from
    east); the indicated horizon is tilted by beta about the east axis and gamma
    about the north axis: q = q_east(beta) * q_north(gamma) * q_up(yaw).
    """
    yaw = math.pi / 2.0 - heading_rad
    cb, sb = math.cos(beta_rad / 2.0), math.sin(beta_rad / 2.0)
    cg, sg = math.cos(gamma_rad / 2.0), math.sin(gamma_rad / 2.0)
    cy, sy = math.cos(yaw / 2.0), math.sin(yaw / 2.0)
    # q_east(beta) * q_north(gamma) = (sb cg, cb sg, sb sg, cb cg) as (x, y, z, w).
    x1, y1, z1, w1 = sb * cg, cb * sg, sb * sg, cb * cg
    # ... * q_up(yaw) = (0, 0, sy, cy)
    return (x1 * cy + y1 * sy, y1 * cy - x1 * sy, z1 * cy + w1 * sy, w1 * cy - z1 * sy)


class MessageFactory:
    """Builds the messages of every sample of a block, in publishing order."""

    def __init__(self, scenario: Scenario, epoch_ns: int):
        self.scenario = scenario
        self.epoch_ns = epoch_ns
        self.rate_hz = scenario.publish_rate_hz
        self.frame_id = scenario.frame_id
        self._nmea = NmeaScheduler(scenario.nmea.rate_hz) if scenario.nmea.rate_hz > 0.0 else None
        self._talker_id = scenario.nmea.talker_id

    def messages(self, block: SampleBlock):
        """Yield (topic, message, stamp_ns) for every sample of ``block``, sample by sample."""
        c = {name: getattr(block, name).tolist() for name in (
            'sequence', 't_s', 'segment_time_s', 'latitude_rad', 'longitude_rad', 'true_heading_rad',
            'speed_mps', 'v_north_mps', 'v_east_mps', 'rate_of_turn_rad_s', 'acceleration_mps2',
            'speed_deviation_rad', 'eastward_speed_mps', 'omega_rad_s', 'alpha_rad', 'beta_rad', 'gamma_rad',
            'alpha1_mps', 'delta1_mps', 'alpha_rate_rad_s', 'beta_rate_rad_s', 'p_alpha', 'p_beta',
            'hamiltonian_j', 'indicated_heading_rad', 'heading_error_rad', 'published_heading_rad',
            'indicated_rate_of_turn_rad_s', 'status')}
        model = self.scenario.model
        # The nonlinear models have no dissipation of Koshlyakov's kind: NaN says so.
        b1, b2 = ((self.scenario.gyro.damping.b1_per_s, self.scenario.gyro.damping.b2_per_s)
                  if model == 'koshlyakov' else (math.nan, math.nan))
        nu = self.scenario.earth.schuler_frequency_rad_s
        variance = block.heading_variance_rad2
        segment_duration = self.scenario.route.planned[block.segment_index].segment.duration_s
        for i, seq in enumerate(c['sequence']):
            ns = stamp_ns(self.epoch_ns, seq, self.rate_hz)
            stamp = to_time(ns)
            heading = Heading()
            heading.header.stamp = stamp
            heading.header.frame_id = self.frame_id
            heading.heading = c['published_heading_rad'][i]
            heading.variance = variance
            heading.rate_of_turn = c['indicated_rate_of_turn_rad_s'][i]
            heading.status = c['status'][i]
            yield topics.HEADING, heading, ns

            yield topics.IMU, self._imu(stamp, c, i, variance), ns

            state = GyroState()
            state.header.stamp = stamp
            state.header.frame_id = self.frame_id
            state.sequence = seq
            state.model = model
            state.true_heading = c['true_heading_rad'][i]
            state.indicated_heading = c['indicated_heading_rad'][i]
            state.heading_error = c['heading_error_rad'][i]
            state.speed_deviation = c['speed_deviation_rad'][i]
            state.alpha = c['alpha_rad'][i]
            state.beta = c['beta_rad'][i]
            state.gamma = c['gamma_rad'][i]
            state.alpha1 = c['alpha1_mps'][i]
            state.delta1 = c['delta1_mps'][i]
            state.eastward_speed = c['eastward_speed_mps'][i]
            state.omega = c['omega_rad_s'][i]
            state.schuler_frequency = nu
            state.damping_b1 = b1
            state.damping_b2 = b2
            state.alpha_rate = c['alpha_rate_rad_s'][i]
            state.beta_rate = c['beta_rate_rad_s'][i]
            state.p_alpha = c['p_alpha'][i]
            state.p_beta = c['p_beta'][i]
            state.hamiltonian = c['hamiltonian_j'][i]
            yield topics.STATE, state, ns

            ship = ShipMotion()
            ship.header.stamp = stamp
            ship.header.frame_id = EARTH_FRAME
            ship.sequence = seq
            ship.latitude = c['latitude_rad'][i]
            ship.longitude = c['longitude_rad'][i]
            ship.heading = c['true_heading_rad'][i]
            ship.speed = c['speed_mps'][i]
            ship.v_north = c['v_north_mps'][i]
            ship.v_east = c['v_east_mps'][i]
            ship.rate_of_turn = c['rate_of_turn_rad_s'][i]
            ship.acceleration = c['acceleration_mps2'][i]
            ship.segment_index = block.segment_index
            ship.segment_kind = block.segment_kind
            ship.segment_time = c['segment_time_s'][i]
            ship.segment_duration = segment_duration
            yield topics.MOTION, ship, ns

            if self._nmea is not None and self._nmea.due(ns - self.epoch_ns):
                for sentence in heading_sentences(c['published_heading_rad'][i],
                                                  c['indicated_rate_of_turn_rad_s'][i], self._talker_id,
                                                  valid=c['status'][i] != UNSTABLE):
                    yield topics.NMEA, String(data=sentence), ns

    def _imu(self, stamp: Time, c: dict, i: int, variance: float) -> Imu:
        imu = Imu()
        imu.header.stamp = stamp
        imu.header.frame_id = self.frame_id
        x, y, z, w = quaternion_enu(c['published_heading_rad'][i], c['beta_rad'][i], c['gamma_rad'][i])
        imu.orientation.x, imu.orientation.y, imu.orientation.z, imu.orientation.w = x, y, z, w
        # The tilts carry no noise: their variance is the simulation's own precision.
        imu.orientation_covariance[0] = VARIANCE_FLOOR_RAD2
        imu.orientation_covariance[4] = VARIANCE_FLOOR_RAD2
        imu.orientation_covariance[8] = variance
        # The ship is level in this simulator: its angular velocity is the turn rate about
        # the up axis (ENU z, counter-clockwise positive, so minus the rate of turn).
        imu.angular_velocity.z = -c['indicated_rate_of_turn_rad_s'][i]
        imu.angular_velocity_covariance[0] = VARIANCE_FLOOR_RAD2
        imu.angular_velocity_covariance[4] = VARIANCE_FLOOR_RAD2
        imu.angular_velocity_covariance[8] = VARIANCE_FLOOR_RAD2
        imu.linear_acceleration_covariance[0] = -1.0  # not produced (REP-145)
        return imu


def stability_report_message(report: stability_report.StabilityReport) -> StabilityReport:
    """StabilityReport.msg of a report (header: the report's stamp and frame_id)."""
    # Fields through the constructor (the default one builds every array only to replace
    # it), read with getattr: message_fields()'s dataclasses.asdict deep-copies, 10x the cost.
    fields = {name: getattr(report, name) for name in MESSAGE_FIELDS}
    return StabilityReport(header=Header(stamp=to_time(report.stamp_ns), frame_id=report.frame_id), **fields)


def diagnostic_array(output: MonitorOutput, node_name: str, hardware_id: str) -> DiagnosticArray:
    """The /diagnostics message of a monitor output, by diagnostic_updater's conventions.

    One status, named ``"<node name>: gyrocompass stability"``, with ``hardware_id`` set;
    the array is stamped with the time of the report.
    """
    status = DiagnosticStatus(level=bytes([output.level]), name=f'{node_name}: {STATUS_NAME}',
                              message=output.text, hardware_id=hardware_id,
                              values=[KeyValue(key=k, value=v) for k, v in output.values])
    array = DiagnosticArray(status=[status])
    array.header.stamp = to_time(output.stamp_ns)
    return array


# ---- CDR of the stability messages, straight from the report ---------------------------
#
# The batch mode writes a report and a diagnostic array every simulated second; through
# rclpy objects and serialize_message they would cost it more than all four sample
# messages of that second together. These encoders write the same CDR (XCDR1, little
# endian, the layout of the message definitions, read from the generated classes) with
# the alignment padding zeroed, which is the canonical form the bag checks compare
# (rclpy leaves padding bytes uninitialised). tests/test_batch.py holds them to
# deserialize_message and to serialize_message's canonical bytes.

_ENCAPSULATION = b'\x00\x01\x00\x00'  # CDR, little endian
_PRIMITIVES = {'double': ('d', 8), 'float': ('f', 4), 'boolean': ('?', 1), 'octet': ('B', 1),
               'uint8': ('B', 1), 'int8': ('b', 1), 'uint16': ('H', 2), 'int16': ('h', 2),
               'uint32': ('I', 4), 'int32': ('i', 4), 'uint64': ('Q', 8), 'int64': ('q', 8)}
_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')


def _put_string(buf: bytearray, text: str) -> None:
    data = text.encode()
    buf += bytes(-(len(buf) - 4) % 4)
    buf += _U32.pack(len(data) + 1)
    buf += data
    buf += b'\x00'


def _put_header(buf: bytearray, ns: int, frame_id: str) -> None:
    buf += _STAMP.pack(*divmod(ns, 1_000_000_000))  # offset 0: aligned
    _put_string(buf, frame_id)


class _FlatLayout:
    """The CDR writer of a message type whose fields (after ``header``) are strings,
    primitives and fixed arrays of primitives: runs of fixed-size fields are packed by
    one struct each, compiled per start offset modulo 8 (their padding depends on it)."""

    def __init__(self, message_class: type):
        self.parts = []  # ('string', name) or ('run', names, [(code, size, count)])
        for name, kind in message_class.get_fields_and_field_types().items():
            if name == 'header':
                if self.parts:
                    raise ValueError('header must come first')
                continue
            base, _, count = kind.partition('[')
            if kind == 'string':
                self.parts.append(('string', name))
            elif base in _PRIMITIVES and (not count or count[:-1].isdigit()):
                code, size = _PRIMITIVES[base]
                n = int(count[:-1]) if count else 0
                if not self.parts or self.parts[-1][0] != 'run':
                    self.parts.append(('run', [], []))
                self.parts[-1][1].append(name)
                self.parts[-1][2].append((code, size, n))
            else:
                raise ValueError(f'{message_class.__name__}.{name}: {kind} is not a flat field')
        self._structs = {}

    def _struct(self, i: int, offset: int) -> struct.Struct:
        key = (i, offset % 8)
        st = self._structs.get(key)
        if st is None:
            fmt, off = '<', offset
            for code, size, n in self.parts[i][2]:
                pad = -off % size
                fmt += 'x' * pad + code * max(n, 1)
                off += pad + size * max(n, 1)
            st = self._structs[key] = struct.Struct(fmt)
        return st

    def encode(self, stamp_ns: int, frame_id: str, obj) -> bytes:
        buf = bytearray(_ENCAPSULATION)
        _put_header(buf, stamp_ns, frame_id)
        for i, part in enumerate(self.parts):
            if part[0] == 'string':
                _put_string(buf, getattr(obj, part[1]))
                continue
            values = []
            for name, (_, _, n) in zip(part[1], part[2]):
                value = getattr(obj, name)
                if n:
                    if len(value) != n:
                        raise ValueError(f'{name} has {len(value)} values, not {n}')
                    values.extend(value)
                else:
                    values.append(value)
            buf += self._struct(i, len(buf) - 4).pack(*values)
        return bytes(buf)


_STABILITY_REPORT_LAYOUT = _FlatLayout(StabilityReport)


def stability_report_cdr(report: stability_report.StabilityReport) -> bytes:
    """``serialize_message(stability_report_message(report))``, padding zeroed, at a fraction of the cost."""
    return _STABILITY_REPORT_LAYOUT.encode(report.stamp_ns, report.frame_id, report)


def diagnostic_array_cdr(output: MonitorOutput, node_name: str, hardware_id: str) -> bytes:
    """``serialize_message(diagnostic_array(output, node_name, hardware_id))``, padding zeroed."""
    buf = bytearray(_ENCAPSULATION)
    _put_header(buf, output.stamp_ns, '')
    buf += bytes(-(len(buf) - 4) % 4)
    buf += _U32.pack(1)                  # one DiagnosticStatus
    buf.append(output.level)             # byte level: no alignment
    _put_string(buf, f'{node_name}: {STATUS_NAME}')
    _put_string(buf, output.text)
    _put_string(buf, hardware_id)
    buf += bytes(-(len(buf) - 4) % 4)
    buf += _U32.pack(len(output.values))
    for key, value in output.values:
        _put_string(buf, key)
        _put_string(buf, value)
    return bytes(buf)

"""Sample blocks to ROS messages: the one place that maps samples to messages.

The live node publishes the bytes made here and the batch mode writes them, so
both emit the same bytes for the same scenario and seed. The sample messages are
serialized a block at a time (:mod:`gyrocompass_sim.wire.cdr`); the stability messages,
one a report, by the encoders at the end of this module.
"""

from __future__ import annotations

from dataclasses import dataclass
import itertools
import math
import struct
from typing import TYPE_CHECKING

import numpy as np

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from gyrocompass_msgs.msg import GyroState, Heading, ShipMotion, StabilityReport
from sensor_msgs.msg import Imu
from std_msgs.msg import Header

from gyrocompass_sim.sim import topics
from gyrocompass_sim.wire.cdr import ENCAPSULATION, BlockEncoder, leaf_fields, put_string, string_cdr
from gyrocompass_sim.wire.nmea import NmeaScheduler, heading_sentences
from gyrocompass_sim.sim.noise import VARIANCE_FLOOR_RAD2
from gyrocompass_sim.sim.scenario import Scenario
from gyrocompass_sim.sim.simulator import UNSTABLE, SampleBlock
from gyrocompass_sim.sim.stamps import ns_to_sec_nanosec, sample_stamps_ns
from gyrocompass_sim.stability.monitor import STATUS_NAME, MotionInput, StateInput
from gyrocompass_sim.stability.report import MESSAGE_FIELDS

if TYPE_CHECKING:
    from gyrocompass_sim.stability import report as stability_report
    from gyrocompass_sim.stability.monitor import MonitorOutput

EARTH_FRAME = 'earth'


def to_time(ns: int) -> Time:
    """The builtin_interfaces/Time of a stamp in ns."""
    sec, nanosec = ns_to_sec_nanosec(ns)
    return Time(sec=sec, nanosec=nanosec)


def quaternion_enu(heading_rad, beta_rad, gamma_rad) -> tuple:
    """Orientation (x, y, z, w) of the compass frame in ENU (REP-103); floats or arrays of one shape.

    Yaw = pi/2 - heading (heading clockwise from north, yaw counter-clockwise from
    east); the indicated horizon is tilted by beta about the east axis and gamma
    about the north axis: q = q_east(beta) * q_north(gamma) * q_up(yaw).
    """
    yaw = np.pi / 2.0 - np.asarray(heading_rad, dtype=float)
    cb, sb = np.cos(np.asarray(beta_rad) / 2.0), np.sin(np.asarray(beta_rad) / 2.0)
    cg, sg = np.cos(np.asarray(gamma_rad) / 2.0), np.sin(np.asarray(gamma_rad) / 2.0)
    cy, sy = np.cos(yaw / 2.0), np.sin(yaw / 2.0)
    # q_east(beta) * q_north(gamma) = (sb cg, cb sg, sb sg, cb cg) as (x, y, z, w).
    x1, y1, z1, w1 = sb * cg, cb * sg, sb * sg, cb * cg
    # ... * q_up(yaw) = (0, 0, sy, cy)
    return (x1 * cy + y1 * sy, y1 * cy - x1 * sy, z1 * cy + w1 * sy, w1 * cy - z1 * sy)


@dataclass(frozen=True)
class EncodedBlock:
    """The serialized messages of a block's n samples (CDR, padding zeroed), by topic.

    ``nmea`` maps a sample's position in the block to the sentences due at it; ``names``
    are the compass's topics (without /ship/motion when it does not publish it).
    """

    stamps_ns: list
    heading: list
    imu: list
    state: list
    motion: list
    nmea: dict
    names: topics.CompassTopics = topics.ROOT

    def sample_records(self, i: int) -> list:
        """[(topic, CDR bytes, stamp_ns)] of the sample at position ``i``, in publishing order."""
        ns = self.stamps_ns[i]
        names = self.names
        records = [(names.heading, self.heading[i], ns), (names.imu, self.imu[i], ns),
                   (names.state, self.state[i], ns)]
        if names.motion is not None:
            records.append((names.motion, self.motion[i], ns))
        for sentence in self.nmea.get(i, ()):
            records.append((names.nmea, string_cdr(sentence), ns))
        return records

    def records(self):
        """(topic, CDR bytes, stamp_ns) of every sample in publishing order: sample by sample, heading first."""
        for i in range(len(self.stamps_ns)):
            yield from self.sample_records(i)


_HEADING = BlockEncoder(Heading)
_IMU = BlockEncoder(Imu)
_STATE = BlockEncoder(GyroState)
_MOTION = BlockEncoder(ShipMotion)


class MessageFactory:
    """Serializes the messages of every sample of a block: the one place that maps samples to messages.

    The live node publishes these bytes and the batch mode writes them, so both emit
    the same bytes for the same scenario and seed by construction. The stability
    monitor is fed the same values (:meth:`monitor_inputs`).
    """

    def __init__(self, scenario: Scenario, epoch_ns: int, namespace: str = topics.ROOT_NAMESPACE):
        self.scenario = scenario
        self.names = topics.compass_topics(namespace, scenario.publish_ship)
        self.epoch_ns = epoch_ns
        self.rate_hz = scenario.publish_rate_hz
        self.frame_id = scenario.frame_id
        # GyroState.motion_input: MOTION_OWN; the live node sets MOTION_LIVE or MOTION_HOLDING per block.
        self.motion_input = 0
        self._nmea = NmeaScheduler(scenario.nmea.rate_hz) if scenario.nmea.rate_hz > 0.0 else None
        self._talker_id = scenario.nmea.talker_id
        model = scenario.model
        # The nonlinear models have no dissipation of Koshlyakov's kind: NaN says so.
        self._damping = ((scenario.gyro.damping.b1_per_s, scenario.gyro.damping.b2_per_s)
                         if model == 'koshlyakov' else (math.nan, math.nan))

    def messages(self, block: SampleBlock):
        """Yield (topic, CDR bytes, stamp_ns) for every sample of ``block``, sample by sample."""
        return self.encode(block).records()

    def encode(self, block: SampleBlock, nmea_due: list | None = None) -> EncodedBlock:
        """Every message of ``block``, serialized a topic at a time.

        ``nmea_due``: the positions whose NMEA sentences are due, when the block is the rest of
        one already encoded (the schedule has moved past it); None = ask the schedule.
        """
        n = len(block)
        ns = sample_stamps_ns(self.epoch_ns, block.sequence, self.rate_hz)
        sec, nanosec = ns_to_sec_nanosec(ns)
        stamp = {'header.stamp.sec': sec, 'header.stamp.nanosec': nanosec}
        own_frame = {'header.frame_id': self.frame_id}
        variance = block.heading_variance_rad2
        heading = _HEADING.encode(n, {**stamp, 'heading': block.published_heading_rad, 'variance': variance,
                                      'rate_of_turn': block.published_rate_of_turn_rad_s,
                                      'status': block.status}, own_frame)
        imu = _IMU.encode(n, {**stamp, **self._imu_columns(block, variance)}, own_frame)
        state = _STATE.encode(n, {**stamp, **self._state_columns(block), 'motion_input': self.motion_input},
                              {**own_frame, 'model': self.scenario.model})
        motion = _MOTION.encode(n, {**stamp, **self._motion_columns(block)},
                                {'header.frame_id': EARTH_FRAME, 'segment_kind': block.segment_kind})
        stamps = ns.tolist()
        return EncodedBlock(stamps, heading, imu, state, motion, self._sentences(block, stamps, nmea_due), self.names)

    def monitor_inputs(self, block: SampleBlock) -> tuple:
        """([StateInput], [MotionInput]) of every sample: what stability_node reads from the
        messages of :meth:`encode`, taken from the same columns."""
        n = len(block)
        stamps = sample_stamps_ns(self.epoch_ns, block.sequence, self.rate_hz).tolist()
        return (_inputs(StateInput, n, {**self._state_columns(block), 'stamp_ns': stamps,
                                        'frame_id': self.frame_id, 'model': self.scenario.model}),
                _inputs(MotionInput, n, {**self._motion_columns(block), 'stamp_ns': stamps,
                                         'segment_kind': block.segment_kind}))

    def _state_columns(self, block: SampleBlock) -> dict:
        b1, b2 = self._damping
        return {'sequence': block.sequence, 'true_heading': block.true_heading_rad,
                'indicated_heading': block.indicated_heading_rad, 'heading_error': block.heading_error_rad,
                'speed_deviation': block.speed_deviation_rad, 'alpha': block.alpha_rad, 'beta': block.beta_rad,
                'gamma': block.gamma_rad, 'alpha1': block.alpha1_mps, 'delta1': block.delta1_mps,
                'eastward_speed': block.eastward_speed_mps, 'omega': block.omega_rad_s,
                'schuler_frequency': self.scenario.earth.schuler_frequency_rad_s, 'damping_b1': b1, 'damping_b2': b2,
                'alpha_rate': block.alpha_rate_rad_s, 'beta_rate': block.beta_rate_rad_s, 'p_alpha': block.p_alpha,
                'p_beta': block.p_beta, 'hamiltonian': block.hamiltonian_j, 'corrector_mode': block.corrector_mode,
                'corrector_speed': block.corrector_speed_mps, 'corrector_latitude': block.corrector_latitude_rad,
                'correction': block.correction_rad, 'corrected_heading': block.corrected_heading_rad,
                'residual_error': block.residual_error_rad}

    def _motion_columns(self, block: SampleBlock) -> dict:
        return {'sequence': block.sequence, 'latitude': block.latitude_rad, 'longitude': block.longitude_rad,
                'heading': block.true_heading_rad, 'speed': block.speed_mps, 'v_north': block.v_north_mps,
                'v_east': block.v_east_mps, 'rate_of_turn': block.rate_of_turn_rad_s,
                'acceleration': block.acceleration_mps2, 'segment_index': block.segment_index,
                'segment_time': block.segment_time_s,
                'segment_duration': self.scenario.route.planned[block.segment_index].segment.duration_s}

    @staticmethod
    def _imu_columns(block: SampleBlock, variance: float) -> dict:
        x, y, z, w = quaternion_enu(block.published_heading_rad, block.beta_rad, block.gamma_rad)
        floor = VARIANCE_FLOOR_RAD2
        return {'orientation.x': x, 'orientation.y': y, 'orientation.z': z, 'orientation.w': w,
                # The tilts carry no noise: their variance is the simulation's own precision.
                'orientation_covariance': (floor, 0.0, 0.0, 0.0, floor, 0.0, 0.0, 0.0, variance),
                # The ship is level in this simulator: its angular velocity is the turn rate about
                # the up axis (ENU z, counter-clockwise positive, so minus the rate of turn).
                'angular_velocity.z': -block.published_rate_of_turn_rad_s,
                'angular_velocity_covariance': (floor, 0.0, 0.0, 0.0, floor, 0.0, 0.0, 0.0, floor),
                'linear_acceleration_covariance': (-1.0,) + (0.0,) * 8}  # not produced (REP-145)

    def _sentences(self, block: SampleBlock, stamps: list, due: list | None) -> dict:
        if self._nmea is None:
            return {}
        if due is None:
            due = [i for i, ns in enumerate(stamps) if self._nmea.due(ns - self.epoch_ns)]
        heading, rate, status = (block.published_heading_rad.tolist(), block.published_rate_of_turn_rad_s.tolist(),
                                 block.status.tolist())
        return {i: heading_sentences(heading[i], rate[i], self._talker_id, valid=status[i] != UNSTABLE) for i in due}


def _inputs(cls, n: int, columns: dict) -> list:
    """n ``cls`` tuples from columns (arrays of shape (n,), lists, or one value for all)."""
    fields = [columns[name] for name in cls._fields]
    fields = [c.tolist() if isinstance(c, np.ndarray) else c if isinstance(c, list) else itertools.repeat(c, n)
              for c in fields]
    return list(map(cls._make, zip(*fields)))


def stability_report_message(report: stability_report.StabilityReport) -> StabilityReport:
    """StabilityReport.msg of a report (header: the report's stamp and frame_id)."""
    # Fields through the constructor (the default one builds every array only to replace
    # it), read with getattr: message_fields()'s dataclasses.asdict deep-copies, 10x the cost.
    fields = {name: getattr(report, name) for name in MESSAGE_FIELDS}
    return StabilityReport(header=Header(stamp=to_time(report.stamp_ns), frame_id=report.frame_id), **fields)


def diagnostic_array(output: MonitorOutput, node_name: str, hardware_id: str,
                     status_name: str = STATUS_NAME) -> DiagnosticArray:
    """The /diagnostics message of a monitor output, by diagnostic_updater's conventions.

    One status, named ``"<node name>: <status_name>"`` (default ``gyrocompass stability``),
    with ``hardware_id`` set; the array is stamped with the time of the report. ``output``
    is anything with ``level``, ``text``, ``values`` ((key, value) strings) and ``stamp_ns``.
    """
    status = DiagnosticStatus(level=bytes([output.level]), name=f'{node_name}: {status_name}',
                              message=output.text, hardware_id=hardware_id,
                              values=[KeyValue(key=k, value=v) for k, v in output.values])
    array = DiagnosticArray(status=[status])
    array.header.stamp = to_time(output.stamp_ns)
    return array


# ---- CDR of the stability messages, straight from the report ---------------------------
#
# The batch mode writes a report and a diagnostic array every simulated second; through
# rclpy objects and serialize_message they would cost it more than all four sample
# messages of that second together. These encoders write the same CDR with the
# alignment padding zeroed: the report by the block encoder (a block of one), the
# diagnostic array, whose status is a sequence, by hand. tests/test_batch.py holds them
# to deserialize_message and to serialize_message's canonical bytes.

_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')


def _put_header(buf: bytearray, ns: int, frame_id: str) -> None:
    buf += _STAMP.pack(*ns_to_sec_nanosec(ns))  # offset 0: aligned
    put_string(buf, frame_id)


_STABILITY_REPORT = BlockEncoder(StabilityReport)
_REPORT_LEAVES = leaf_fields(StabilityReport)
_REPORT_STRINGS = tuple(path for path, base, _ in _REPORT_LEAVES if base == 'string' and path != 'header.frame_id')
_REPORT_VALUES = tuple(path for path, base, _ in _REPORT_LEAVES if base != 'string' and not path.startswith('header.'))


def stability_report_cdr(report: stability_report.StabilityReport) -> bytes:
    """``serialize_message(stability_report_message(report))``, padding zeroed, at a fraction of the cost."""
    sec, nanosec = ns_to_sec_nanosec(report.stamp_ns)
    columns = {'header.stamp.sec': sec, 'header.stamp.nanosec': nanosec}
    for name in _REPORT_VALUES:
        value = getattr(report, name)
        columns[name] = value if not isinstance(value, tuple) else np.array(value)[np.newaxis]
    strings = {'header.frame_id': report.frame_id, **{name: getattr(report, name) for name in _REPORT_STRINGS}}
    return _STABILITY_REPORT.encode(1, columns, strings)[0]


def diagnostic_array_cdr(output: MonitorOutput, node_name: str, hardware_id: str) -> bytes:
    """``serialize_message(diagnostic_array(output, node_name, hardware_id))``, padding zeroed."""
    buf = bytearray(ENCAPSULATION)
    _put_header(buf, output.stamp_ns, '')
    buf += bytes(-(len(buf) - 4) % 4)
    buf += _U32.pack(1)                  # one DiagnosticStatus
    buf.append(output.level)             # byte level: no alignment
    put_string(buf, f'{node_name}: {STATUS_NAME}')
    put_string(buf, output.text)
    put_string(buf, hardware_id)
    buf += bytes(-(len(buf) - 4) % 4)
    buf += _U32.pack(len(output.values))
    for key, value in output.values:
        put_string(buf, key)
        put_string(buf, value)
    return bytes(buf)

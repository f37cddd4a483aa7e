"""Topic names and types of the simulation graph: one table for the nodes, the batch mode and the bags.

A compass's own topics have names relative to its node's namespace (``gyrocompass/heading``
...), so ``-r __ns:=/gyro2`` moves all of them to ``/gyro2/gyrocompass/...``; in the root
namespace they are today's absolute names (``/gyrocompass/heading``). ``/ship/motion``,
``/clock`` and ``/diagnostics`` are absolute, as the ROS conventions place them: one ship,
one clock and one diagnostics bus for every compass of the graph.
"""

from __future__ import annotations

from dataclasses import dataclass
import re

ROOT_NAMESPACE = '/'

# Relative to the node's namespace.
HEADING_RELATIVE = 'gyrocompass/heading'
IMU_RELATIVE = 'gyrocompass/imu'
STATE_RELATIVE = 'gyrocompass/state'
NMEA_RELATIVE = 'gyrocompass/nmea'
STABILITY_RELATIVE = 'gyrocompass/stability'
# heading_monitor's outputs: std_msgs/Float64, heading A - heading B in rad, wrapped to (-pi, pi];
# std_msgs/String, its $--ALR sentences.
HEADING_DIFFERENCE_RELATIVE = 'heading_monitor/difference'
HEADING_MONITOR_NMEA_RELATIVE = 'heading_monitor/nmea'

# Absolute.
MOTION = '/ship/motion'
DIAGNOSTICS = '/diagnostics'
CLOCK = '/clock'
# Each recorder_node's acknowledgement of what it has on disk (gyrocompass_msgs/RecorderWritten),
# which gyrocompass_node paces itself by when it runs faster than real time; never recorded.
RECORDER_WRITTEN = '/gyrocompass/recorder/written'
RECORDER_WRITTEN_TYPE = 'gyrocompass_msgs/msg/RecorderWritten'

HEADING_TYPE = 'gyrocompass_msgs/msg/Heading'
IMU_TYPE = 'sensor_msgs/msg/Imu'
STATE_TYPE = 'gyrocompass_msgs/msg/GyroState'
MOTION_TYPE = 'gyrocompass_msgs/msg/ShipMotion'
NMEA_TYPE = 'std_msgs/msg/String'

# A namespace as rcl accepts it: absolute, tokens of letters, digits and underscores that do
# not start with a digit, no empty token, no trailing slash (the root '/' aside).
_NAMESPACE_RE = re.compile(r'/|(/[A-Za-z_][A-Za-z0-9_]*)+')


def check_namespace(namespace: str) -> str:
    """``namespace`` if it is a valid absolute ROS namespace; ValueError (one line) otherwise."""
    if not isinstance(namespace, str) or not _NAMESPACE_RE.fullmatch(namespace) or '__' in namespace:
        raise ValueError(f'namespace {namespace!r} is not a valid ROS namespace (absolute, tokens of letters, '
                         'digits and single underscores, not starting with a digit, no trailing slash)')
    return namespace


def resolve(relative: str, namespace: str = ROOT_NAMESPACE) -> str:
    """The absolute name of a relative topic name under ``namespace`` (as rcl expands it)."""
    return '/' + relative if namespace == ROOT_NAMESPACE else f'{namespace}/{relative}'


def namespace_of(node_name: str) -> str:
    """The namespace of a fully qualified node name: ``/gyro2/gyrocompass_node`` -> ``/gyro2``."""
    head = node_name.rstrip('/').rsplit('/', 1)[0]
    return head or ROOT_NAMESPACE


def status_prefix(namespace: str, node_name: str) -> str:
    """The node part of a diagnostic status name: the fully qualified name without its leading slash.

    ``stability_node`` in the root namespace (diagnostic_updater's ``"<node name>: <task>"``),
    ``gyro2/stability_node`` under ``/gyro2``: two compasses' statuses stay apart on /diagnostics.
    """
    return resolve(node_name, namespace)[1:]


@dataclass(frozen=True)
class CompassTopics:
    """The absolute topic names of one compass, under its namespace.

    ``motion`` is None for a compass that does not publish /ship/motion (a second compass
    on a ship whose motion the first one publishes).
    """

    namespace: str
    heading: str
    imu: str
    state: str
    nmea: str
    stability: str
    motion: str | None

    @property
    def simulation(self) -> dict:
        """Topic -> ROS type name of what the compass publishes, in the order of a sample."""
        out = {self.heading: HEADING_TYPE, self.imu: IMU_TYPE, self.state: STATE_TYPE}
        if self.motion is not None:
            out[self.motion] = MOTION_TYPE
        out[self.nmea] = NMEA_TYPE
        return out


def compass_topics(namespace: str = ROOT_NAMESPACE, publish_motion: bool = True) -> CompassTopics:
    """The topics of the compass whose nodes run in ``namespace``."""
    check_namespace(namespace)
    return CompassTopics(namespace, resolve(HEADING_RELATIVE, namespace), resolve(IMU_RELATIVE, namespace),
                         resolve(STATE_RELATIVE, namespace), resolve(NMEA_RELATIVE, namespace),
                         resolve(STABILITY_RELATIVE, namespace), MOTION if publish_motion else None)


ROOT = compass_topics()
HEADING = ROOT.heading
IMU = ROOT.imu
STATE = ROOT.state
NMEA = ROOT.nmea
STABILITY = ROOT.stability

# Topic -> ROS type name, in the order the simulation publishes a sample (the root compass).
SIMULATION_TOPICS = {
    HEADING: HEADING_TYPE,
    IMU: IMU_TYPE,
    STATE: STATE_TYPE,
    MOTION: MOTION_TYPE,
    NMEA: NMEA_TYPE,
}
# Topic -> ROS type name of what the stability monitor publishes.
STABILITY_TOPICS = {
    STABILITY: 'gyrocompass_msgs/msg/StabilityReport',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
}

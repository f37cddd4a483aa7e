"""``recorder_node``: records the simulation's topics into a rosbag2 (Jazzy) MCAP bag.

Subscriptions are raw: the serialized bytes go to the bag as they arrive, nothing is
deserialized. A topic is subscribed once a publisher of it is seen on the graph (polled with
``get_topic_names_and_types``), with a QoS matched to the publishers' offers as rosbag2 does
(reliable only if every publisher is reliable and ``qos`` is ``reliable``; transient local only
if every publisher is), and the offered profiles and the type hash the publishers announce go
into the bag. Topics named in ``topics`` are recorded, and every topic that appears under one of
``discover_prefixes``.

Log time (the MCAP log time, rosbag2's ``recv_timestamp``) is the receive time on the node's
clock: wall time, or simulation time from ``/clock`` when the node runs with
``use_sim_time:=true``. The publish time is the DDS source timestamp of the message.

The parameters of ``config_node`` (default ``/gyrocompass_node``), fetched from its parameter
services once it is seen, go into the bag as the ``gyrocompass_sim.config`` metadata record; for
each namespace NS of ``compass_namespaces``, every topic under ``NS/gyrocompass/`` is recorded and
the parameters of ``NS/gyrocompass_node`` go into the record ``gyrocompass_sim.config@NS``.

The bag flushes its chunk in progress at least every ``flush_interval_s`` (of log time, and of
wall time on a timer, also when log time is simulation time that stands still) and every
``RECORDER_CHUNK_MESSAGES`` messages, so a killed recorder loses at most that of what it had
received; SIGINT and SIGTERM finish the bag (summary, footer, metadata.yaml) and exit with
status 0. After every chunk it hands to the OS it publishes on
``/gyrocompass/recorder/written`` what it has on disk (per topic, the publication sequence number
of the newest message written), by which gyrocompass_node running faster than real time keeps
within a window of the disk (gyrocompass_sim.nodes.written_watermark): so what a kill loses is
bounded in what was published, too.

Example::

    ros2 run gyrocompass_sim recorder_node --ros-args -p output:=runs/demo \\
        -p split.max_duration_s:=600.0
"""

from __future__ import annotations

from dataclasses import dataclass
import datetime
import functools
import sys
import time
import uuid
import warnings
from pathlib import Path
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.signals import SignalHandlerOptions

from gyrocompass_sim.sim import topics as topic_names
from gyrocompass_sim.sim import params
from gyrocompass_sim.nodes.written_watermark import RECORDER_CHUNK_MESSAGES, written_qos
from gyrocompass_sim.nodes.ros_parameters import (ROS_OWN_PARAMETERS, declare_and_read, init_node, init_ros,
                                                  node_creation_error)
from gyrocompass_sim.sim.params import ConfigError
from gyrocompass_sim.bag import qos as qos_mod
from gyrocompass_sim.bag.errors import BagError
from gyrocompass_sim.bag.reader import message_class
from gyrocompass_sim.bag.writer import BagWriter, nanoseconds
from gyrocompass_sim.processes import StopSignals

NODE_NAME = 'recorder_node'
DEFAULT_TOPICS = (topic_names.HEADING, topic_names.IMU, topic_names.STATE,
                  topic_names.STABILITY, topic_names.NMEA, topic_names.MOTION,
                  topic_names.DIAGNOSTICS)
DEFAULT_PREFIXES = ('/gyrocompass/', '/heading_monitor/')
CONFIG_NODE_NAME = 'gyrocompass_node'  # the node of each compass namespace whose parameters are stored
QOS_CHOICES = ('reliable', 'sensor_data')
# Deep enough that a burst from an unpaced publisher waits in the queue rather than being lost.
SUBSCRIPTION_DEPTH = 1000
_MAX_SPLIT_BYTES = 2**62
# How long a stop signal may wait for the executor to return to Python.
_SIGNAL_LATENCY_S = 0.1
# After a stop signal, the messages DDS had received by then (queued in keep-all readers,
# which a faster-than-real-time publisher fills) are taken, and later ones left: each
# topic's recording ends with what had arrived at the signal. The drain ends once no
# earlier message has come for _DRAIN_QUIET_S, after at most _DRAIN_MAX_S.
_DRAIN_QUIET_S = 0.2
_DRAIN_MAX_S = 20.0


_P = params.ParamSpec
PARAMETERS = (
    _P('topics', params.STRING_ARRAY, list(DEFAULT_TOPICS), '', 'topics to record (absolute names); each is '
       'subscribed once a publisher of it appears'),
    _P('discover_prefixes', params.STRING_ARRAY, list(DEFAULT_PREFIXES), '', 'also record every topic whose name '
       "starts with one of these (an empty string disables an entry; [''] disables all)"),
    _P('output', params.STRING, '', '', 'bag directory to create; must not exist or be empty; '
       "'' = rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory"),
    _P('split.max_bytes', params.INTEGER, 0, 'bytes', 'start a new file once the current one holds this many '
       'bytes; 0 = never', min_value=0, max_value=_MAX_SPLIT_BYTES),
    _P('split.max_duration_s', params.DOUBLE, 0.0, 's', 'start a new file once the current one spans this much '
       'log time; 0 = never', min_value=0.0, max_value=1e9),
    _P('flush_interval_s', params.DOUBLE, 1.0, 's', 'end the chunk in progress at least this often: a killed '
       'recorder loses at most this much', min_value=0.01, max_value=1.0),
    _P('discovery_period_s', params.DOUBLE, 0.1, 's', 'how often the graph is polled for new topics and '
       'publishers', min_value=0.05, max_value=10.0),
    _P('qos', params.STRING, 'reliable', '', "requested reliability: 'reliable' (best effort only for topics "
       "whose publishers are not all reliable) or 'sensor_data' (always best effort)", choices=QOS_CHOICES),
    _P('config_node', params.STRING, '/gyrocompass_node', '', "node whose parameters are stored in the bag as "
       "the simulation's configuration; '' = none"),
    _P('compass_namespaces', params.STRING_ARRAY, [], '', 'namespaces of further compasses (e.g. /gyro2): '
       'every topic under NS/gyrocompass/ is recorded, and the parameters of NS/gyrocompass_node are stored '
       'as that compass\'s configuration'),
)


@dataclass(frozen=True)
class RecorderConfig:
    """The recorder's parameters, checked (see PARAMETERS for their meaning and units)."""

    topics: tuple
    discover_prefixes: tuple
    output: str
    split_max_bytes: int
    split_max_duration_s: float
    flush_interval_s: float
    discovery_period_s: float
    qos: str
    config_node: str
    compass_namespaces: tuple

    @classmethod
    def from_values(cls, values: dict) -> 'RecorderConfig':
        """From parameter values by name; raises params.ParameterError (one line), also for a
        topic or a config_node that is no valid ROS name (before any bag is created)."""
        checked = {spec.name.replace('.', '_'): spec.check(values[spec.name]) for spec in PARAMETERS}
        for topic in checked['topics']:
            _check_name('topics', list(checked['topics']), topic if topic.startswith('/') else '/' + topic)
        node = checked['config_node'].rstrip('/')
        if node:
            _check_name('config_node', checked['config_node'], f'{node if node.startswith("/") else "/" + node}'
                        '/list_parameters')
        for namespace in checked['compass_namespaces']:
            try:
                topic_names.check_namespace(namespace)
            except ValueError as err:
                raise params.ParameterError('compass_namespaces', list(checked['compass_namespaces']),
                                            str(err)) from None
        return cls(**checked)


def _check_name(parameter: str, value: object, name: str) -> None:
    """ParameterError naming ``parameter`` unless ``name`` is a valid absolute ROS topic/service name."""
    from rclpy.exceptions import InvalidTopicNameException
    from rclpy.validate_full_topic_name import validate_full_topic_name

    try:
        validate_full_topic_name(name)
    except InvalidTopicNameException as err:
        reason = str(err).splitlines()[0].split(': ', 1)[-1].rstrip(':')
        raise params.ParameterError(parameter, value, f'{name!r} is no valid ROS name ({reason})') from None


def _default_output() -> str:
    # As ros2 bag record: rosbag2_YYYY_MM_DD-HH_MM_SS in the working directory.
    return datetime.datetime.now().strftime('rosbag2_%Y_%m_%d-%H_%M_%S')


class RecorderNode(Node):
    """Subscribes raw to the configured topics and writes what arrives into a bag."""

    def __init__(self) -> None:
        init_node(self, NODE_NAME)
        config = RecorderConfig.from_values(declare_and_read(self, PARAMETERS))
        self._wanted = {self._absolute(t) for t in config.topics if t}
        self._prefixes = tuple(p for p in config.discover_prefixes if p) + tuple(
            topic_names.resolve('gyrocompass/', ns) for ns in config.compass_namespaces)
        self._prefer_reliable = config.qos == 'reliable'
        output = Path(config.output or _default_output())
        config_nodes = ([config.config_node.rstrip('/')] if config.config_node else []) + [
            topic_names.resolve(CONFIG_NODE_NAME, ns) for ns in config.compass_namespaces]
        self.writer = BagWriter(
            output, split_max_bytes=config.split_max_bytes,
            split_max_duration_ns=nanoseconds(config.split_max_duration_s),
            flush_interval_ns=nanoseconds(config.flush_interval_s),
            chunk_max_messages=RECORDER_CHUNK_MESSAGES)
        self._recorded: dict[str, Any] = {}
        # The recorders' acknowledgements describe the recording, not the run.
        self._skipped: set[str] = {topic_names.RECORDER_WRITTEN}
        self._flush_interval_s = config.flush_interval_s
        # Two recorders may share a node name; their acknowledgements must not.
        self._identity = f'{self.get_fully_qualified_name()}#{uuid.uuid4().hex[:12]}'
        self._pending_sequences: dict[str, int] = {}  # of the messages in the chunk in progress
        self._chunk_started_s: float | None = None  # monotonic time of its first message
        self._written_sequences: dict[str, int] = {}  # of the newest message on disk, per topic
        self._written_pub = self.create_publisher(message_class(topic_names.RECORDER_WRITTEN_TYPE),
                                                  topic_names.RECORDER_WRITTEN, written_qos())
        self._announce_written()
        self._configs = {name: _ConfigRequest(name) for name in dict.fromkeys(config_nodes)}
        self._now_ns = self.get_clock().now
        self._stopped_at_ns: int | None = None  # system time of the stop signal
        self._discover()
        # On the steady clock: with use_sim_time the node's clock stands still until /clock
        # comes, and topics must be found before that.
        self._poll_timer = self.create_timer(
            min(config.discovery_period_s, config.flush_interval_s / 2), self._on_timer,
            clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'recording to {output} (topics {sorted(self._wanted)}, '
                               f'prefixes {list(self._prefixes)})')

    @staticmethod
    def _absolute(name: str) -> str:
        return name if name.startswith('/') else '/' + name

    # --- graph discovery ------------------------------------------------------------------

    def _on_timer(self) -> None:
        # Log time may be simulation time, which runs faster than the wall clock or stands still
        # (a paused or waiting node): the chunk in progress also ends a flush interval of wall
        # time after its first message.
        ended = self.writer.flush_if_due(self._now_ns().nanoseconds)
        if not ended and self._chunk_started_s is not None and not self.writer.closed and \
                time.monotonic() - self._chunk_started_s >= self._flush_interval_s:
            self.writer.flush()
            ended = True
        if ended:
            self._announce_written()
        self._discover()
        for request in self._configs.values():
            if request.state == 'waiting':
                self._request_config(request)

    def _selected(self, name: str) -> bool:
        return name in self._wanted or any(name.startswith(p) for p in self._prefixes)

    def _discover(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if name in self._recorded or name in self._skipped or not self._selected(name):
                continue
            if len(types) != 1:
                self.get_logger().warning(f'not recording {name}: it has several types {types}')
                self._skipped.add(name)
                continue
            publishers = self.get_publishers_info_by_topic(name)
            if not publishers:
                continue  # only subscribers so far; the QoS to match is not known yet
            self._subscribe(name, types[0], publishers)

    def _subscribe(self, name: str, type_name: str, publishers: list) -> None:
        offers = [qos_mod.from_rclpy(p.qos_profile) for p in publishers]
        announced = str(publishers[0].topic_type_hash)
        try:
            msg_type = message_class(type_name)
            self.writer.add_topic(name, type_name, offers,
                                  type_hash=announced if announced.startswith('RIHS01_')
                                  and announced != 'RIHS01_' + '0' * 64 else None)
        except BagError as err:
            self.get_logger().warning(f'not recording {name}: {err}')
            self._skipped.add(name)
            return
        request = qos_mod.request_for_offers(offers, prefer_reliable=self._prefer_reliable,
                                             depth=SUBSCRIPTION_DEPTH)
        self._recorded[name] = self.create_subscription(
            msg_type, name, functools.partial(self._on_message, name), request, raw=True)
        self.get_logger().info(f'recording {name} ({type_name}, '
                               f'{request.reliability.name.lower()})')

    def _on_message(self, topic: str, data: bytes, info: dict) -> None:
        if self._stopped_at_ns is not None and info.get('received_timestamp', 0) > self._stopped_at_ns:
            return  # arrived after the stop signal: the recording has ended
        chunks = self.writer.chunks_ended
        on_disk = self.writer.write(topic, data, self._now_ns().nanoseconds,
                                    info.get('source_timestamp') or None)
        sequence = info.get('publication_sequence_number', 0)
        if on_disk:
            self._pending_sequences[topic] = sequence
        if self.writer.chunks_ended != chunks:  # a chunk or file ended: all before this message is on disk
            self._announce_written()
        if not on_disk:
            self._pending_sequences[topic] = sequence
            if self._chunk_started_s is None:
                self._chunk_started_s = time.monotonic()

    def _announce_written(self) -> None:
        """Publish what is on disk now: the messages of the chunk just ended join what was."""
        self._written_sequences.update(self._pending_sequences)
        self._pending_sequences.clear()
        self._chunk_started_s = None
        msg = self._written_pub.msg_type(recorder=self._identity,
                                         flush_interval_s=self._flush_interval_s,
                                         topics=list(self._written_sequences),
                                         sequences=list(self._written_sequences.values()))
        self._written_pub.publish(msg)

    def stop_at(self, system_time_ns: int) -> None:
        """From now on, take only messages DDS received before ``system_time_ns`` (the stop signal)."""
        self._stopped_at_ns = system_time_ns

    # --- the simulation's configuration ---------------------------------------------------

    def _request_config(self, request: _ConfigRequest) -> None:
        if request.clients is None:
            request.clients = (self.create_client(ListParameters, f'{request.node}/list_parameters'),
                               self.create_client(GetParameters, f'{request.node}/get_parameters'))
        list_client, _ = request.clients
        if not list_client.service_is_ready():
            return
        request.state = 'requested'
        list_client.call_async(ListParameters.Request()).add_done_callback(
            functools.partial(self._got_names, request))

    def _got_names(self, request: _ConfigRequest, future: Any) -> None:
        response = future.result()
        if response is None:
            request.state = 'waiting'
            return
        names = sorted(n for n in response.result.names if n not in ROS_OWN_PARAMETERS)
        _, get_client = request.clients
        get_client.call_async(GetParameters.Request(names=names)).add_done_callback(
            functools.partial(self._got_values, request, names))

    def _got_values(self, request: _ConfigRequest, names: list[str], future: Any) -> None:
        response = future.result()
        if response is None or len(response.values) != len(names):
            request.state = 'waiting'
            return
        config = {}
        for name, value in zip(names, response.values):
            if value.type == ParameterType.PARAMETER_NOT_SET:
                continue
            plain = parameter_value_to_python(value)
            config[name] = plain.tolist() if hasattr(plain, 'tolist') else (
                list(plain) if isinstance(plain, tuple) else plain)
        if self.writer.closed:
            return
        self.writer.set_config(config, topic_names.namespace_of(request.node))
        request.state = 'stored'
        self.get_logger().info(f'stored {len(config)} parameters of {request.node}')

    # --- end ------------------------------------------------------------------------------

    def close_bag(self) -> None:
        """Finish the bag: summary, footer, metadata.yaml."""
        if self.writer.closed:
            return
        meta = self.writer.close()
        self.get_logger().info(f'wrote {meta.message_count} messages on '
                               f'{sum(1 for t in meta.topics if t.message_count)} topics to '
                               f'{self.writer.bag_dir} ({len(meta.files)} file(s))')


class _ConfigRequest:
    """Where the parameters of one compass's node stand: waiting for its services, requested, stored."""

    def __init__(self, node: str) -> None:
        self.node = node
        self.state = 'waiting'
        self.clients: tuple[Any, Any] | None = None


def main(args: list[str] | None = None) -> int:
    """Entry point of ``ros2 run gyrocompass_sim recorder_node``."""
    # First: a signal during start-up still ends the run cleanly. rclpy's own handlers would
    # raise KeyboardInterrupt wherever the main thread is, possibly halfway through writing a
    # message into the chunk in progress; these only set a flag, checked between callbacks.
    stop = StopSignals().install()
    try:
        init_ros(args, signal_handler_options=SignalHandlerOptions.NO)
    except ConfigError as err:
        print(f'{NODE_NAME}: error: {err}', file=sys.stderr)
        return 2
    # rclpy's EventsExecutor (rclpy 7.1) never returns from spin() on SIGINT/SIGTERM and its
    # spin_once() fails, so the single-threaded executor is used.
    executor = SingleThreadedExecutor()
    node = None
    status = 0
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings('ignore', message='Failed to fini rosout publisher', category=RuntimeWarning)
            node = RecorderNode()
        executor.add_node(node)
        while not stop.requested and rclpy.ok():
            executor.spin_once(timeout_sec=_SIGNAL_LATENCY_S)
        # Take what had arrived when the signal came, then finish the bag.
        node.stop_at(stop.requested_at_ns or time.time_ns())
        give_up = time.monotonic() + _DRAIN_MAX_S
        quiet_since, count = time.monotonic(), node.writer.message_count
        while rclpy.ok() and time.monotonic() - quiet_since < _DRAIN_QUIET_S and time.monotonic() < give_up:
            executor.spin_once(timeout_sec=_DRAIN_QUIET_S / 10)
            if node.writer.message_count != count:
                quiet_since, count = time.monotonic(), node.writer.message_count
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (BagError, ConfigError, OSError) as err:
        print(f'{NODE_NAME}: error: {err}', file=sys.stderr)
        status = 2
    except Exception as err:  # noqa: BLE001 - rclpy's parameter exceptions among others
        message = str(err).strip().splitlines()
        line = node_creation_error(err, args) or (message[0] if message else type(err).__name__)
        print(f'{NODE_NAME}: error: {line}', file=sys.stderr)
        status = 2
    finally:
        if node is not None:
            try:
                node.close_bag()
            except (BagError, OSError) as err:
                print(f'{NODE_NAME}: error: cannot finish the bag: {err}', file=sys.stderr)
                status = 1
            executor.remove_node(node)
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
    return status


if __name__ == '__main__':
    sys.exit(main())

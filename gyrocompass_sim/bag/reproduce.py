"""Check (b) of ``gyrocompass check``: re-run the simulation from the configuration a bag holds.

Every recorded message of the simulation's own topics (heading, imu, state, ship motion,
NMEA) is compared with the one the simulator makes again for the same sample. The
simulation stamps its messages itself (epoch + k / rate), so even a bag recorded from a
live graph compares exactly: the tolerance is zero on these topics. Bytes are compared
as they are, then, where they differ, in canonical form (alignment padding zeroed, which
Fast CDR leaves uninitialised and Fast DDS pads on the wire). A sample the recorder did
not receive is reported as lost. The stability node's reports are stamped by a live
timer and are checked separately (check (c)).
"""

from __future__ import annotations

from collections import deque
import math

from rclpy.serialization import serialize_message

from gyrocompass_sim import topics
from gyrocompass_sim.bag.check import EmbeddedDecoder
from gyrocompass_sim.bag.reader import BagReader
from gyrocompass_sim.messages import MessageFactory
from gyrocompass_sim.params import ConfigError
from gyrocompass_sim.scenario import scenario_from_parameters
from gyrocompass_sim.simulator import SimulationDiverged, Simulator

MAX_LISTED = 10


def _stamp_ns(recorded, decoder: EmbeddedDecoder) -> int:
    """The header stamp; for a message without a header (NMEA), the time it was logged.

    The node publishes /clock before a sample's messages, so a recorder on simulation time
    logs them at their sample's stamp, as the batch mode does.
    """
    message, _ = decoder.decode(recorded.data)
    header = getattr(message, 'header', None)
    if header is None:
        return recorded.log_time_ns
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def _decoders(bag: BagReader, names) -> dict:
    summary = bag.files[0].summary
    out = {}
    for channel in summary.channels.values():
        if channel.topic in names and channel.topic not in out:
            schema = summary.schemas[channel.schema_id]
            out[channel.topic] = EmbeddedDecoder(schema.name, schema.data.decode('utf-8'))
    return out


def _first_state(bag: BagReader, decoder: EmbeddedDecoder):
    for m in bag.messages([topics.STATE]):
        state, _ = decoder.decode(m.data)
        return state
    return None


class _Recorded:
    """The recorded messages of each compared topic, taken in bag order as they are needed."""

    def __init__(self, bag: BagReader, names):
        self._it = bag.messages(list(names))
        self.queues = {name: deque() for name in names}

    def head(self, topic: str):
        queue = self.queues[topic]
        while not queue:
            m = next(self._it, None)
            if m is None:
                return None
            self.queues[m.topic].append(m)
        return queue[0]


def reproduction_differences(bag: BagReader) -> list[str]:
    """Differences between the bag's simulation messages and a re-run of its configuration."""
    config = bag.config
    if config is None:
        return ['the bag holds no gyrocompass_sim.config record: nothing to re-run']
    names = [t for t in topics.SIMULATION_TOPICS if t in bag.topics]
    if topics.STATE not in names:
        return [f'the bag holds no {topics.STATE}: the run cannot be placed in time']
    try:
        scenario = scenario_from_parameters(config)
    except ConfigError as err:
        return [f'the embedded configuration does not run: {err}']
    decoders = _decoders(bag, names)
    first = _first_state(bag, decoders[topics.STATE])
    rate = scenario.publish_rate_hz
    first_ns = first.header.stamp.sec * 1_000_000_000 + first.header.stamp.nanosec
    # The stamps are epoch + round(k / rate): the first state fixes the epoch.
    epoch_ns = first_ns - round(first.sequence * 1e9 / rate)
    recorded = _Recorded(bag, names)
    differences, lost, compared = [], {t: 0 for t in names}, {t: 0 for t in names}
    started = {t: False for t in names}
    factory = MessageFactory(scenario, epoch_ns)
    simulator = Simulator(scenario)
    try:
        for block in simulator:
            if all(recorded.head(t) is None for t in names):
                break
            for topic, msg, ns in factory.messages(block):
                if topic not in decoders:
                    continue
                head = recorded.head(topic)
                if head is None:
                    continue
                decoder = decoders[topic]
                head_ns = _stamp_ns(head, decoder)
                data = head.data
                if head_ns > ns:  # the recorder did not get this one (or started later)
                    if started[topic]:
                        lost[topic] += 1
                    continue
                started[topic] = True
                recorded.queues[topic].popleft()
                compared[topic] += 1
                if head_ns < ns:
                    differences.append(f'{topic}: a message stamped {head_ns} ns that the re-run does not make')
                    continue
                expected = serialize_message(msg)
                if data != expected and decoder.canonical(data) != decoder.canonical(expected):
                    differences.append(f'{topic}: the message stamped {ns} ns differs from the re-run')
                if len(differences) > MAX_LISTED:
                    differences.append('... (more differences not listed)')
                    return differences
    except SimulationDiverged as err:
        differences.append(f'the re-run stopped: {err}')
    for topic in names:
        if recorded.head(topic) is not None:
            left = len(recorded.queues[topic])
            differences.append(f'{topic}: {left} or more recorded messages lie beyond the re-run')
        if lost[topic]:
            differences.append(f'{topic}: {lost[topic]} messages of the run are missing from the bag (lost)')
        if compared[topic] == 0 and not math.isinf(scenario.end_time_s):
            differences.append(f'{topic}: no message could be compared')
    return differences

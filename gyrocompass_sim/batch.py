"""The headless batch mode: a scenario simulated straight into a bag, as fast as the machine allows.

The messages come from the same Simulator and MessageFactory as the live node's, and
are serialised with rclpy's CDR encoder, so a bag from here holds the same bytes as a
recording of the node. Log and publish times are the simulation stamps.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from pathlib import Path
import time

from rclpy.serialization import serialize_message

from gyrocompass_sim import topics
from gyrocompass_sim.bag import qos as bag_qos
from gyrocompass_sim.bag.writer import BagWriter
from gyrocompass_sim.messages import MessageFactory
from gyrocompass_sim.scenario import Scenario
from gyrocompass_sim.simulator import Simulator

RUN_RECORD_NAME = 'gyrocompass_sim.run'

# What the live node offers, as rosbag2 would record it (keep_last 1000, reliable, volatile).
NODE_QOS = {'reliable': bag_qos.QosProfile(history='keep_last', depth=1000),
            'sensor_data': bag_qos.QosProfile(history='keep_last', depth=5, reliability='best_effort')}


@dataclass(frozen=True)
class BatchResult:
    """What a batch run wrote."""

    bag_dir: Path
    message_count: int
    sample_count: int
    simulated_s: float
    wall_s: float


def run_record(scenario: Scenario, epoch_ns: int) -> dict:
    """The metadata record that lets a bag be re-run exactly: the resolved epoch and the hash."""
    return {'epoch_ns': str(epoch_ns), 'config_hash': scenario.config_hash(), 'model': scenario.model}


def resolve_epoch_ns(scenario: Scenario) -> int:
    """Simulation time at t = 0, ns: ``epoch_s``, or the wall clock now for -1."""
    return time.time_ns() if scenario.epoch_s < 0.0 else round(scenario.epoch_s * 1e9)


def run_to_bag(scenario: Scenario, bag_dir: Path, epoch_ns: int, progress=None) -> BatchResult:
    """Simulate ``scenario`` to its end into a new bag at ``bag_dir``.

    Args:
        scenario: a scenario with a finite end time.
        bag_dir: the bag directory to create (must not exist or be empty).
        epoch_ns: simulation time at t = 0.
        progress: called with the number of new samples after each block, or None.
    """
    if not math.isfinite(scenario.end_time_s):
        raise ValueError('the scenario has no end: set duration_s or give --duration')
    wall0 = time.perf_counter()
    simulator = Simulator(scenario)
    factory = MessageFactory(scenario, epoch_ns)
    qos = NODE_QOS[scenario.qos]
    samples = 0
    with BagWriter(bag_dir, config=scenario.parameter_dict,
                   metadata_records={RUN_RECORD_NAME: run_record(scenario, epoch_ns)}) as writer:
        for name, type_name in topics.SIMULATION_TOPICS.items():
            if name != topics.NMEA or scenario.nmea.rate_hz > 0.0:
                writer.add_topic(name, type_name, qos)
        write = writer.write
        for block in simulator:
            for topic, msg, ns in factory.messages(block):
                write(topic, serialize_message(msg), ns, ns)
            samples += len(block)
            if progress is not None:
                progress(len(block))
        count = writer.message_count
    return BatchResult(Path(bag_dir), count, samples, samples / scenario.publish_rate_hz,
                       time.perf_counter() - wall0)

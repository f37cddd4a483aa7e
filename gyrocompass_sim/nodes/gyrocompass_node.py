"""``gyrocompass_node``: the simulated gyrocompass, publishing heading, imu, state and ship motion.

Parameters (see gyrocompass_sim.sim.params) -> a validated Scenario (on the measured route
of ``motion.track_file`` for ``motion.source`` track) -> the Simulator -> MessageFactory ->
publishers. Stamps are simulation time: the epoch (a track's first fix) plus k / rate.
With real_time_factor 1 samples go out on the wall clock; with 0 as fast as the
subscribers take them (the node waits for reliable subscribers to acknowledge, and for every
recorder to have on disk all but a window of what it published: nodes/written_watermark.py).
With ``motion.source`` ros or nmea the live input paces the run instead
(gyrocompass_sim.nodes.live_motion): the epoch is the first accepted sample's stamp, and
each block the LiveFollower makes final goes out through the same MessageFactory path.
"""

from __future__ import annotations

import gc
import sys
import time

from rclpy.duration import Duration
from rclpy.node import Node
from rcl_interfaces.msg import SetParametersResult
from rosgraph_msgs.msg import Clock

from gyrocompass_sim.bag.reader import message_class
from gyrocompass_sim.sim import params

from gyrocompass_sim.sim import topics
from gyrocompass_sim.wire.cdr import string_of_cdr
from gyrocompass_sim.wire.messages import MessageFactory, to_time
from gyrocompass_sim.nodes.qos_profiles import PACING_SAMPLES, receiver_qos, topic_qos, use_fast_heartbeat
from gyrocompass_sim.nodes.entry import run_node, stop_requested
from gyrocompass_sim.nodes.live_motion import LiveMotion
from gyrocompass_sim.nodes.ros_parameters import declare_and_read, init_node
from gyrocompass_sim.nodes.written_watermark import RecorderPacing
from gyrocompass_sim.wire.nmea import UdpSender
from gyrocompass_sim.motion.follow import follow_track_file
from gyrocompass_sim.sim.scenario import Scenario, scenario_from_parameters
from gyrocompass_sim.sim.simulator import SimulationDiverged, Simulator
from gyrocompass_sim.sim.stamps import resolve_epoch_ns

NODE_NAME = 'gyrocompass_node'
# real_time_factor and the corrector's mode and manual entries; the rest define the run.
RUNTIME_PARAMETERS = tuple(p.name for p in params.PARAMETERS if not p.read_only)
ACK_TIMEOUT_S = 5.0
MATCH_TIMEOUT_S = 30.0
ACK_TIMEOUT_AFTER_STALL_S = 0.05


class GyrocompassNode(Node):
    """Publishes the simulation on gyrocompass/* under its namespace, /ship/motion unless another compass does,
    and /clock when needed."""

    def __init__(self):
        init_node(self, NODE_NAME)
        self._values = declare_and_read(self, params.PARAMETERS)
        self.scenario: Scenario = scenario_from_parameters(self._values)
        source = params.MotionSource(self._values['motion.source'])
        live = source in (params.MotionSource.ROS, params.MotionSource.NMEA)
        track_epoch_ns = None
        if source is params.MotionSource.TRACK:
            # The track's motion in place of the maneuvers; the run starts at its first fix.
            followed = follow_track_file(self.scenario)
            for line in followed.read.summary():
                self.get_logger().warning(line)
            self.scenario, track_epoch_ns = followed.scenario, followed.epoch_ns
        self.real_time_factor = self.scenario.real_time_factor
        self.add_on_set_parameters_callback(self._on_set_parameters)

        s = self.scenario
        self.epoch_ns = resolve_epoch_ns(s.epoch_s) if track_epoch_ns is None else track_epoch_ns
        # Simulation time follows the wall clock only when it starts now and runs at 1x (a track's never).
        # A second compass aboard a ship another compass publishes takes that compass's clock.
        # Live input brings its own time (the wall clock, or the /clock of the simulator that moves the ship).
        self.publish_clock = s.publish_ship and not live and (track_epoch_ns is not None
                                                              or not (s.epoch_s < 0.0 and s.real_time_factor == 1.0))
        self.reliable = s.qos == 'reliable'
        qos = topic_qos(s.qos)
        # Created by their relative names (the motion's is absolute), so that the node's namespace
        # moves them; keyed by the resolved names, which the messages of MessageFactory carry.
        self.factory_names = names = topics.compass_topics(self.get_namespace(), s.publish_ship)
        relative = {names.heading: topics.HEADING_RELATIVE, names.imu: topics.IMU_RELATIVE,
                    names.state: topics.STATE_RELATIVE, topics.MOTION: topics.MOTION,
                    names.nmea: topics.NMEA_RELATIVE}
        msg_types = dict(names.simulation)  # without /ship/motion when another compass publishes the ship
        if s.nmea.rate_hz <= 0.0:  # no sentences: no topic, and nothing to wait for on it
            del msg_types[names.nmea]
        self.pubs = {name: self.create_publisher(message_class(t), relative[name], qos)
                     for name, t in msg_types.items()}
        self.clock_pub = self.create_publisher(Clock, topics.CLOCK, topic_qos('reliable')) \
            if self.publish_clock else None
        self.udp = UdpSender(s.nmea.udp_host, s.nmea.udp_port) if s.nmea.udp_host and s.nmea.rate_hz > 0 else None
        self.published = {name: 0 for name in self.pubs}
        self._corrector_changed = False
        self._ack_timeout_s = ACK_TIMEOUT_S
        self._recorder_pacing = RecorderPacing(self, stop_requested)
        self._since_ack = 0
        self._acked_at = time.monotonic()
        # Live input: the follower runs the model, and the factory waits for the first sample's stamp.
        self.live = LiveMotion(self, s, self._values, receiver_qos(s.qos)) if live else None
        self.simulator = None if live else Simulator(s)
        self.factory = None if live else MessageFactory(s, self.epoch_ns, self.get_namespace())
        self.get_logger().info(
            f'model {s.model}, {s.publish_rate_hz:g} Hz, real_time_factor {s.real_time_factor:g}, '
            f'duration {s.duration_s:g} s, {len(s.segments)} manoeuvre segment(s), config {s.config_hash()[:12]}')

    def _on_set_parameters(self, changes) -> SetParametersResult:
        values = dict(self._values)
        for p in changes:
            if p.name not in RUNTIME_PARAMETERS:
                return SetParametersResult(successful=False, reason=f'{p.name} is read-only while the node runs')
            values[p.name] = p.value
        try:
            scenario = scenario_from_parameters(values)
        except params.ConfigError as err:
            return SetParametersResult(successful=False, reason=str(err))
        if self.simulator is None and scenario.corrector != self.scenario.corrector:
            return SetParametersResult(successful=False, reason='corrector.* are fixed while the node follows live '
                                       'motion')
        self._values = values
        self.real_time_factor = scenario.real_time_factor
        if self.simulator is not None and scenario.corrector != self.simulator.corrector.config:
            self.simulator.set_corrector(scenario.corrector)
            self._corrector_changed = True
        return SetParametersResult(successful=True)

    def run(self, executor) -> None:
        """Publish sample after sample until the end of the run or shutdown.

        The executor is spun while waiting for a sample's time, so parameter services
        are answered between samples without a second thread.
        """
        self._wait_for_matching(executor)
        if self.live is not None:
            self.live.start()
            # What start-up made (modules, the node, the scenario) lives as long as the process: out of the
            # collector's sight, a full collection no longer walks it in the middle of an input's callback.
            gc.collect()
            gc.freeze()
            while self.context.ok() and not stop_requested():
                executor.spin_once(timeout_sec=0.1)
            return
        wall0 = time.monotonic()
        sim_t0 = 0.0
        rtf = self.real_time_factor
        since_ack = 0
        for block in self.simulator:
            encoded = self.factory.encode(block)
            i = 0
            while i < len(block):
                if self._corrector_changed:
                    # New entries apply from this sample on: the rest of the block is corrected again.
                    self._corrector_changed = False
                    block = self.simulator.recorrect(block, i)
                    encoded = self.factory.encode(block, nmea_due=[k - i for k in encoded.nmea if k >= i])
                    i = 0
                ns = encoded.stamps_ns[i]
                t = (ns - self.epoch_ns) * 1e-9
                if self.real_time_factor != rtf:  # re-anchor the pacing at a runtime change
                    rtf, wall0, sim_t0 = self.real_time_factor, time.monotonic(), t
                if rtf > 0.0:
                    deadline = wall0 + (t - sim_t0) / rtf
                    while (delay := deadline - time.monotonic()) > 0.0:
                        executor.spin_once(timeout_sec=delay)
                    if self._corrector_changed:
                        continue
                elif since_ack >= PACING_SAMPLES:
                    executor.spin_once(timeout_sec=0.0)
                    self._wait_for_subscribers()
                    if self.reliable:  # an acknowledgement is not a write: also wait for the recorders' disks
                        self._recorder_pacing.wait(executor, self.published[self.factory_names.heading],
                                                   self.published)
                    since_ack = 0
                since_ack += 1
                if not self._publish_sample(encoded.sample_records(i)):
                    return
                i += 1
        self._wait_for_subscribers()

    def publish_live_blocks(self, follower, blocks, motion_input: int) -> None:
        """Publish the samples of ``blocks``, newly final in ``follower``; GyroState.motion_input says how current.

        When PACING_SAMPLES samples have gone out faster than twice real time (a burst, or input
        replayed faster than real time) the node waits for reliable subscribers to acknowledge, so
        input that arrives faster than they take it is held in the input's queue, not dropped here;
        input at its real rate is not held up by acknowledgements (they come with the heartbeats).
        """
        if self.factory is None:
            self.epoch_ns = follower.epoch_ns
            # The follower's scenario: its route holds the segments emitted so far, and grows in place.
            self.factory = MessageFactory(follower.scenario, follower.epoch_ns, self.get_namespace())
        self.factory.motion_input = motion_input
        for block in blocks:
            encoded = self.factory.encode(block)
            for i in range(len(block)):
                if self._since_ack >= PACING_SAMPLES:
                    now = time.monotonic()
                    if now - self._acked_at < 0.5 * PACING_SAMPLES / follower.scenario.publish_rate_hz:
                        self._wait_for_subscribers()
                    self._since_ack, self._acked_at = 0, time.monotonic()
                self._since_ack += 1
                if not self._publish_sample(encoded.sample_records(i)):
                    return

    def _publish_sample(self, records) -> bool:
        """Publish one sample's messages (and its /clock); False once the node is shut down."""
        for topic, data, ns in records:
            if not self.context.ok() or stop_requested():
                return False
            try:
                if topic == self.factory_names.heading and self.clock_pub is not None:
                    self.clock_pub.publish(Clock(clock=to_time(ns)))
                self.pubs[topic].publish(data)
            except RuntimeError:  # rcl's RCLError, when the context shut down under the publish
                if not self.context.ok():  # shut down by a signal between check and publish
                    return False
                raise
            self.published[topic] += 1
            if topic == self.factory_names.nmea and self.udp is not None:
                self.udp.send(string_of_cdr(data))
        return True

    def _wait_for_matching(self, executor) -> None:
        """Hold the first sample until every topic has ``wait_for_subscribers`` subscribers."""
        wanted = self.scenario.wait_for_subscribers
        deadline = time.monotonic() + MATCH_TIMEOUT_S
        while self.context.ok() and not stop_requested() and \
                min(p.get_subscription_count() for p in self.pubs.values()) < wanted:
            if time.monotonic() > deadline:
                counts = {name: p.get_subscription_count() for name, p in self.pubs.items()}
                self.get_logger().warning(f'subscribers {counts} after {MATCH_TIMEOUT_S:g} s, '
                                          f'not {wanted} each; starting anyway')
                return
            executor.spin_once(timeout_sec=0.05)

    def _wait_for_subscribers(self) -> None:
        """Wait until reliable subscribers hold everything sent, so none is outrun.

        A subscriber that stops acknowledging must not stall the run: after a timeout the
        wait shrinks to a token one (that subscriber may lose messages) until every
        subscriber has caught up again, which restores the full wait.
        """
        if not self.reliable:
            return
        deadline = time.monotonic() + self._ack_timeout_s
        for pub in self.pubs.values():
            left = max(deadline - time.monotonic(), 0.0)
            try:
                acked = pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
            except RuntimeError:  # rcl's RCLError, as above
                if not self.context.ok():
                    return
                raise
            if not acked:
                if self._ack_timeout_s > ACK_TIMEOUT_AFTER_STALL_S:
                    self.get_logger().warning(
                        f'a subscriber of {pub.topic_name} did not acknowledge within {self._ack_timeout_s:g} s; '
                        'not waiting for it until it catches up (it may lose messages)')
                    self._ack_timeout_s = ACK_TIMEOUT_AFTER_STALL_S
                return
        if self._ack_timeout_s < ACK_TIMEOUT_S:
            self.get_logger().info('every subscriber has caught up; pacing by acknowledgements again')
            self._ack_timeout_s = ACK_TIMEOUT_S

    def destroy_node(self):
        if self.udp is not None:
            self.udp.close()
        if getattr(self, 'live', None) is not None:
            self.live.close()
        super().destroy_node()


def main(args=None) -> int:
    """Entry point of ``ros2 run gyrocompass_sim gyrocompass_node``."""
    use_fast_heartbeat()
    return run_node(NODE_NAME, GyrocompassNode, args, body=lambda node, executor: node.run(executor),
                    failures=(SimulationDiverged,))


if __name__ == '__main__':
    sys.exit(main())

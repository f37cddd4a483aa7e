"""Benchmark: how long after an Odometry message is sent the heading it produces arrives, at 100 Hz input.

The run: ``gyrocompass_node`` following ``nav_msgs/Odometry`` on /odom (``motion.source ros``, the
position integrated from ``start.*``, ``publish_rate_hz`` 100 = the input's rate, NMEA off), and
the receiver of :mod:`bench.common` in another process on the node's topics and on /odom itself
(raw, reliable KEEP_ALL, wall-clock receive times). This process publishes an Odometry every
10 ms for ``DURATION_S`` seconds, stamped with the wall clock at the moment it is sent, on the
route of a ship turning at 1 deg/s.

Which input produced which heading: the causal estimator makes the motion final up to a
sample once a later input has filled that sample's window (``motion.lag_s``), so a heading
is produced by the input whose arrival made it final. The same inputs are offered here to
a LiveFollower of the same scenario afterwards, which gives for every heading sample the
input that released it. Most inputs release one heading; the one that settles the first
segment label (after min_segment_s, 10 s) releases the ten seconds before it at once. Per
input that released headings, latency = the arrival of the last heading it released - its
send time (both wall clock, one machine): a burst counts once, at its end. ``value`` counts
the steady state, the inputs sent from START_UP_DRAIN_S after that first release on; the
start-up's own figures are reported beside it (``start_up``).

``value`` = p99 of that latency, ms (goal <= 5 ms). The baseline, measured in the same run:
the p99 of the plain transport, the same Odometry messages' receive time at the receiver
minus their send time. ``ratio`` = baseline p99 / follow p99 (1 would mean the compass adds
nothing to the transport).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
import tempfile
import time

INPUT_HZ = 100.0
DURATION_S = float(os.environ.get('BENCH_FOLLOW_LATENCY_S', '45'))
# The start-up: until the first segment label settles (min_segment_s after the first input) the
# node holds every heading back; the input that settles it releases them all, and the backlog
# that leaves takes a few seconds to drain. Steady state is counted from this long after it.
START_UP_DRAIN_S = 5.0
GOAL_MS = 5.0
ODOM = '/odom'
SPEED_MPS = 10.0
TURN_RATE_RAD_S = math.radians(1.0)
NODE_PARAMETERS = {'publish_rate_hz': INPUT_HZ, 'publish_ship': False, 'nmea.rate_hz': 0.0, 'wait_for_subscribers': 1,
                   'motion.source': 'ros', 'motion.odometry_topic': ODOM, 'motion.navsatfix_topic': '',
                   'start.latitude_deg': 55.0, 'start.heading_deg': 0.0, 'start.speed_kn': SPEED_MPS * 3600 / 1852}


def odometry(stamp_ns: int, t_s: float):
    """The Odometry of the turning ship at t_s (REP-105: yaw = pi/2 - heading; the velocity along the body x)."""
    from nav_msgs.msg import Odometry

    from gyrocompass_sim.sim.stamps import ns_to_sec_nanosec

    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = (int(x) for x in ns_to_sec_nanosec(stamp_ns))
    msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
    yaw = math.pi / 2 - TURN_RATE_RAD_S * t_s
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    msg.twist.twist.linear.x = SPEED_MPS
    return msg


def send(duration_s: float) -> list:
    """Publish Odometry at INPUT_HZ on the wall clock; the send stamps, ns."""
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.node import Node

    from bench import common
    from gyrocompass_sim.nodes.qos_profiles import topic_qos

    common.use_private_domain()
    context = rclpy.context.Context()
    rclpy.init(context=context)
    try:
        node = Node('bench_odometry_sender', context=context)
        pub = node.create_publisher(Odometry, ODOM, topic_qos('reliable'))
        deadline = time.monotonic() + 60.0
        while pub.get_subscription_count() < 2:  # the node and the receiver
            if time.monotonic() > deadline:
                raise RuntimeError('the node and the receiver did not subscribe to /odom within 60 s')
            time.sleep(0.05)
        time.sleep(0.5)
        stamps = []
        start = time.monotonic()
        t0_ns = None
        for k in range(int(duration_s * INPUT_HZ)):
            while (delay := start + k / INPUT_HZ - time.monotonic()) > 0:
                time.sleep(delay)
            now_ns = time.time_ns()
            t0_ns = now_ns if t0_ns is None else t0_ns
            pub.publish(odometry(now_ns, (now_ns - t0_ns) * 1e-9))
            stamps.append(now_ns)
        pub.wait_for_all_acked(rclpy.duration.Duration(seconds=5))
        return stamps
    finally:
        context.try_shutdown()


def released_by(stamps_ns: list, params_file: Path) -> dict:
    """For every output sequence, the index of the input whose offer made it final (a LiveFollower, offline)."""
    from gyrocompass_sim.motion.config import motion_config
    from gyrocompass_sim.motion.odometry import odometry_sample
    from gyrocompass_sim.motion.live_follow import LiveFollower
    from gyrocompass_sim.nodes.live_motion import odometry_parts
    from gyrocompass_sim.sim.scenario import load_scenario

    scenario = load_scenario(params_file)
    follower = LiveFollower(scenario, motion_config(scenario.parameter_dict))
    out = {}
    for i, stamp_ns in enumerate(stamps_ns):
        ns, orientation, velocity = odometry_parts(odometry(stamp_ns, (stamp_ns - stamps_ns[0]) * 1e-9))
        # The first sample is at start.*; later positions only feed the screening, which a turn at 10 m/s passes.
        if follower.offer(odometry_sample(ns, orientation, velocity, scenario.start.latitude_rad,
                                          scenario.start.longitude_rad), stamp_ns) is None:
            for block in follower.blocks(stamp_ns):
                for seq in block.sequence.tolist():
                    out[seq] = i
    return out


def run() -> dict:
    from bench import common
    from gyrocompass_sim.processes import stop_process

    common.use_private_domain()
    with tempfile.TemporaryDirectory(prefix='bench_follow_') as tmp:
        tmp = Path(tmp)
        out = tmp / 'receiver.json'
        ready = tmp / 'ready'
        argv = common.receiver_argv(out, (*common.NODE_TOPICS, ODOM), keep_times=(common.HEADING, ODOM),
                                    clock='wall', idle_timeout_s=60.0, ready=ready,
                                    types={ODOM: 'nav_msgs/msg/Odometry'})
        receiver = common.start(argv, log=tmp / 'receiver.log')
        params_file = common.write_params_file(tmp / 'follow.yaml', NODE_PARAMETERS)
        node = None
        try:
            if not common.wait_for_file(ready, 60.0, receiver):
                raise RuntimeError(f'the receiver did not start: {(tmp / "receiver.log").read_text()[-500:]}')
            node = common.start([common.executable('gyrocompass_node'), *common.ros_args(params_file)],
                                log=tmp / 'node.log')
            sent = send(DURATION_S)
            time.sleep(1.5)
        finally:
            if node is not None:
                stop_process(node)
            receiver.wait(timeout=60.0)
            stop_process(receiver)
        data = json.loads(out.read_text())
        heading, odom = data[common.HEADING], data[ODOM]
        release = released_by(sent, params_file)
    epoch_ns = sent[0]
    done_ns: dict = {}  # input -> arrival of the last heading it released
    for recv_ns, stamp_ns in zip(heading['recv_ns'], heading['stamps_ns']):
        seq = round((stamp_ns - epoch_ns) * INPUT_HZ * 1e-9)  # stamps are epoch + k / rate
        i = release.get(seq)
        if i is not None:
            done_ns[i] = max(done_ns.get(i, 0), recv_ns)
    if not release:
        raise RuntimeError('the follower released no heading')
    counted_from = sent[min(release.values())] + int(START_UP_DRAIN_S * 1e9)
    follow_ms = [(done_ns[i] - sent[i]) * 1e-6 for i in sorted(done_ns) if sent[i] >= counted_from]
    start_up_ms = [(done_ns[i] - sent[i]) * 1e-6 for i in sorted(done_ns) if sent[i] < counted_from]
    transport_ms = [(r - s) * 1e-6 for r, s in zip(odom['recv_ns'], odom['stamps_ns']) if s >= counted_from]
    if not follow_ms or not transport_ms:
        raise RuntimeError(f'nothing to measure: {len(follow_ms)} headings, {len(transport_ms)} odometry messages')
    p = common.percentile
    value, baseline = p(follow_ms, 99), p(transport_ms, 99)

    def stats(x):
        return {'p50_ms': round(p(x, 50), 3), 'p99_ms': round(p(x, 99), 3), 'max_ms': round(max(x), 3),
                'count': len(x)}

    return {'follow_latency': {
        'value': round(value, 3), 'unit': 'ms (p99, Odometry sent -> the heading it produces received, 100 Hz)',
        'ratio': round(baseline / value, 3),
        'ratio_meaning': 'p99 transport latency of the same Odometry messages / p99 follow latency '
                         '(1: the compass adds nothing to the transport)',
        'baseline': round(baseline, 3), 'baseline_meaning': 'p99 Odometry send -> receive in another process, '
                                                            'ms, same run',
        'goal_ms': GOAL_MS, 'meets_goal': value <= GOAL_MS, 'input_hz': INPUT_HZ, 'duration_s': DURATION_S,
        'inputs_sent': len(sent), 'headings_received': heading['count'], 'follow': stats(follow_ms),
        'transport': stats(transport_ms), 'start_up': stats(start_up_ms) if start_up_ms else {},
        'start_up_meaning': 'the inputs from the first release (the first segment label settled) to '
                            f'{START_UP_DRAIN_S:g} s after it, not in value',
        'summary': f'steady state, {len(follow_ms)} inputs that released headings at 100 Hz: latency p50/p99/max '
                   f'{p(follow_ms, 50):.3g}/{value:.3g}/{max(follow_ms):.3g} ms (goal <= {GOAL_MS:g}); transport '
                   f'alone p50/p99 {p(transport_ms, 50):.3g}/{baseline:.3g} ms; start-up (the first label settling, '
                   f'{len(start_up_ms)} inputs) p99 {p(start_up_ms, 99):.3g} ms',
    }}


if __name__ == '__main__':
    print(json.dumps(run(), indent=2))

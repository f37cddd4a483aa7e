"""``gyrocompass replay BAG``: publish a recorded bag again, as ``ros2 bag play`` does.

The recorded serialized messages are published unchanged (raw CDR bytes), on their topics,
with the QoS their publishers offered (the first recorded profile, keep last
:data:`PUBLISHER_DEPTH`: discovery does not record the history), at their recorded log-time
spacing divided by ``--rate``. ``--clock HZ`` (``--clock`` alone: 40 Hz, as ros2 bag play)
publishes ``/clock`` with the playback position in the bag's log time, so that nodes run with
``use_sim_time:=true`` follow the bag. ``--start-offset S`` starts S seconds (of bag time) after
the first message; ``--loop`` plays again from there until interrupted; ``--delay S`` waits S
seconds of wall time before each pass; ``--wait-for-subscribers`` does not start before every
replayed topic has a matched subscriber (so that nothing is published into the void while
discovery is still under way).

Exit status: 0 at the end of the bag or when stopped by SIGINT/SIGTERM; 2 on bad input (one
line on stderr): a file that is not a readable ROS 2 bag (damaged bytes anywhere in a file whose
writer stored a data-section CRC, as this package's writer does, included), a metadata.yaml
that disagrees with its files (counts, files, time range, version) or names a path outside the
bag directory, a topic the bag does not hold, a type that is not installed.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

_PROG = 'gyrocompass replay'
DEFAULT_CLOCK_HZ = 40.0  # ros2 bag play's --clock without a value
PUBLISHER_DEPTH = 1000  # deep enough that a fast replay does not overwrite unacknowledged data
_MAX_SLEEP_S = 0.05  # longest sleep between checks for a stop signal
_ACK_TIMEOUT_S = 5.0


def _positive(text: str) -> float:
    value = float(text)
    if not value > 0.0 or value == float('inf'):
        raise argparse.ArgumentTypeError(f'{text} is not a positive number')
    return value


def _non_negative(text: str) -> float:
    value = float(text)
    if not value >= 0.0 or value == float('inf'):
        raise argparse.ArgumentTypeError(f'{text} is not a non-negative number')
    return value


def register(subparsers) -> None:
    """Add the ``replay`` subcommand to the ``gyrocompass`` command line."""
    parser = subparsers.add_parser(
        'replay', help='publish a recorded bag again, with its timing and QoS',
        description='Publish the messages of a bag unchanged, on their topics, with their '
                    'recorded timing (scaled by --rate) and QoS, like ros2 bag play.',
        epilog='Exit status: 0 = played (or stopped by a signal), 2 = bad input.')
    parser.add_argument('bag', metavar='BAG',
                        help='a rosbag2 directory (metadata.yaml and *.mcap) or one .mcap file')
    parser.add_argument('--rate', type=_positive, default=1.0,
                        help='playback speed: 2 plays twice as fast (default 1)')
    parser.add_argument('--loop', action='store_true', help='play again and again')
    parser.add_argument('--start-offset', type=_non_negative, default=0.0, metavar='S',
                        help='start S seconds of bag time after the first message')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC',
                        help='replay only these topics (default: all)')
    parser.add_argument('--clock', type=_non_negative, nargs='?', const=DEFAULT_CLOCK_HZ,
                        default=0.0, metavar='HZ',
                        help=f'publish /clock at HZ (default without HZ: {DEFAULT_CLOCK_HZ:g}); '
                             'not published unless given')
    parser.add_argument('--delay', type=_non_negative, default=0.0, metavar='S',
                        help='wait S seconds of wall time before each pass (default 0)')
    parser.add_argument('--wait-for-subscribers', action='store_true',
                        help='start only once every replayed topic has a matched subscriber')
    parser.set_defaults(func=run)


class _Stop(Exception):
    """SIGINT or SIGTERM arrived."""


class Player:
    """Publishes a bag's messages on a node, paced by the wall clock."""

    def __init__(self, bag, node, topics: set[str] | None, rate: float, clock_hz: float,
                 start_offset_s: float, stop) -> None:
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock

        from gyrocompass_sim.bag.qos import to_rclpy_offer
        from gyrocompass_sim.bag.reader import message_class
        from gyrocompass_sim.sim import topics as topic_names
        from gyrocompass_sim.wire.messages import to_time  # imported here, not while playing

        self.bag = bag
        self.topics = topics
        self.rate = rate
        self._stop = stop  # processes.StopSignals, installed
        self._clock_period_s = 1.0 / clock_hz if clock_hz > 0.0 else None
        self._clock_message = Clock
        self._to_time = to_time
        self.publishers = {}
        for info in bag.metadata.topics:
            if topics is not None and info.name not in topics:
                continue
            qos = to_rclpy_offer(info.offered_qos_profiles, default_depth=PUBLISHER_DEPTH)
            self.publishers[info.name] = node.create_publisher(
                message_class(info.type), info.name, qos)
        self.clock_publisher = node.create_publisher(
            Clock, topic_names.CLOCK, QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                        durability=DurabilityPolicy.VOLATILE)) \
            if self._clock_period_s else None
        self.start_ns = bag.metadata.starting_time_ns + round(start_offset_s * 1e9)
        self.published = 0

    @property
    def stop_requested(self) -> bool:
        """SIGINT or SIGTERM has arrived."""
        return self._stop.requested

    def _publish_clock(self, bag_ns: int) -> None:
        self.clock_publisher.publish(self._clock_message(clock=self._to_time(bag_ns)))

    def _wait(self, wall0: float, target_ns: int) -> None:
        """Sleep until the bag time ``target_ns`` is due, publishing /clock meanwhile."""
        deadline = wall0 + (target_ns - self.start_ns) * 1e-9 / self.rate
        while True:
            if self.stop_requested:
                raise _Stop
            now = time.monotonic()
            if self._clock_period_s is not None and now >= self._next_clock:
                bag_ns = self.start_ns + round((now - wall0) * self.rate * 1e9)
                self._publish_clock(min(bag_ns, target_ns))
                self._next_clock = max(self._next_clock + self._clock_period_s, now)
            remaining = deadline - now
            if remaining <= 0.0:
                return
            step = min(remaining, _MAX_SLEEP_S)
            if self._clock_period_s is not None:
                step = min(step, max(self._next_clock - now, 0.0))
            time.sleep(step)

    def wait_for_subscribers(self) -> None:
        """Return once every publisher (but /clock's) has a matched subscription."""
        while not all(p.get_subscription_count() for p in self.publishers.values()):
            if self.stop_requested:
                raise _Stop
            time.sleep(_MAX_SLEEP_S)

    def play_once(self, delay_s: float) -> None:
        """One pass over the bag, from the start offset to the end."""
        pause_until = time.monotonic() + delay_s
        while time.monotonic() < pause_until:
            if self.stop_requested:
                raise _Stop
            time.sleep(min(_MAX_SLEEP_S, max(pause_until - time.monotonic(), 0.0)))
        wall0 = time.monotonic()
        self._next_clock = wall0
        publishers = self.publishers
        for message in self.bag.messages(self.topics, start_ns=self.start_ns):
            self._wait(wall0, message.log_time_ns)
            publishers[message.topic].publish(message.data)
            self.published += 1
        if self.clock_publisher is not None and self.published:
            self._publish_clock(max(self.start_ns, self.bag.metadata.starting_time_ns
                                    + self.bag.metadata.duration_ns))

    def wait_for_acks(self) -> None:
        """Let reliable subscribers take the last messages before the process ends."""
        from rclpy.duration import Duration

        for publisher in self.publishers.values():
            publisher.wait_for_all_acked(Duration(seconds=_ACK_TIMEOUT_S))


def run(args: argparse.Namespace) -> int:
    """Replay ``args.bag``; the exit status as in the module docstring."""
    from gyrocompass_sim.bag.errors import BagError
    from gyrocompass_sim.bag.reader import BagReader

    try:
        bag = BagReader(Path(args.bag))  # verified: a damaged bag is refused before anything is published
    except (BagError, OSError) as error:
        print(f'{_PROG}: error: {error}', file=sys.stderr)
        return 2
    with bag:
        try:
            topics = bag.check_topics(args.topics)
            duration_s = bag.metadata.duration_ns * 1e-9
            if args.start_offset > duration_s:
                raise BagError(f'--start-offset {args.start_offset:g} s is past the end of the '
                               f'bag ({duration_s:g} s long)')
        except BagError as error:
            print(f'{_PROG}: error: {error}', file=sys.stderr)
            return 2
        return _play(bag, topics, args)


def _play(bag, topics: set[str] | None, args: argparse.Namespace) -> int:
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from gyrocompass_sim.bag.errors import BagError
    from gyrocompass_sim.processes import StopSignals

    # From before rclpy starts: a signal while the node and its publishers are being made ends
    # the replay as one while it plays does (status 0), not by SIGTERM's default action.
    stop = StopSignals().install()
    rclpy.init(args=[], signal_handler_options=SignalHandlerOptions.NO)
    node = None
    player = None
    try:
        node = rclpy.create_node('gyrocompass_replay')
        player = Player(bag, node, topics, args.rate, args.clock, args.start_offset, stop)
        if args.wait_for_subscribers:
            player.wait_for_subscribers()
        while True:
            published = player.published
            player.play_once(args.delay)
            if not args.loop or player.published == published:
                break
        player.wait_for_acks()
    except _Stop:
        pass
    except (BagError, OSError) as error:
        print(f'{_PROG}: error: {error}', file=sys.stderr)
        return 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        stop.restore()
    return 0

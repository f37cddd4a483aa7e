"""What the recorders have on disk, and gyrocompass_node's wait for it when it runs faster than real time.

A DDS acknowledgement means "received by the subscriber's process", not "written": a recorder
whose keep-all queues hold thousands of samples acknowledges all of them, and a ``kill -9``
loses them. So recorder_node also acknowledges at the application level: after every chunk
it hands to the OS it publishes, on :data:`~gyrocompass_sim.sim.topics.RECORDER_WRITTEN`
(latched), the DDS publication sequence number of the newest message of each topic that is in
a complete chunk. Fast DDS numbers a writer's samples 1, 2, ..., so the count of messages a
publisher has sent is the sequence number of its last one; this holds the node to its topics
only while it is their one publisher, as a compass is of its own (``/ship/motion`` has one too:
the compass that publishes the ship).

gyrocompass_node, when it paces itself by acknowledgements (``real_time_factor`` 0, reliable),
notes at every pacing point (every ``PACING_SAMPLES`` samples) how many messages of each topic
it has published, and before the next ``PACING_SAMPLES`` waits until every recorder it hears
from holds on disk

* everything it had published ``WINDOW_SAMPLES`` samples before: at most ``WINDOW_SAMPLES +
  PACING_SAMPLES`` published samples are ever off a recorder's disk (110 s simulated at 10 Hz);
* everything it had published a quarter of the recorder's ``flush_interval_s`` F before the
  wait began: what waits in a slow recorder's queues is at most F/4 of publishing, which it
  takes about as long again to write, so a message is on disk about F/2, a pacing step and a
  chunk after it was published (at most F in ``tests/faults/test_recorder_kill.py``).

The recorder ends a chunk at the latest every ``RECORDER_CHUNK_MESSAGES`` messages, less than
the messages of one pacing step, so that each step is on disk once the next one has reached
the recorder: the node never waits for a chunk that waits for more messages.

A recorder whose acknowledgement does not advance for ``STALL_TIMEOUT_S`` while the node waits
for it (killed, or hung) is no longer waited for, with one line, until it catches up again; one
that leaves the graph is forgotten, with one line.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Mapping
import time

from gyrocompass_sim.nodes.qos_profiles import PACING_SAMPLES
from gyrocompass_sim.sim import topics

WINDOW_SAMPLES = 10 * PACING_SAMPLES
RECORDER_CHUNK_MESSAGES = 2 * PACING_SAMPLES
STALL_TIMEOUT_S = 5.0
# How often a waiting node looks at the graph for recorders that have left.
_GRAPH_POLL_S = 0.5
_WAIT_STEP_S = 0.01


class WrittenWatermarks:
    """Per recorder, the newest checkpoint of published samples it holds all of on disk (ROS-free).

    A recorder lags when it misses a checkpoint older than ``window_samples`` samples, or one
    taken more than a quarter of its flush interval ago: the first bounds what a kill of it
    loses in simulated time, the second in wall time, when the recorder is slow.

    Args:
        window_samples: how many samples a publisher may run ahead of a recorder's disk.
    """

    def __init__(self, window_samples: int = WINDOW_SAMPLES) -> None:
        if window_samples <= 0:
            raise ValueError('window_samples must be > 0')
        self.window_samples = window_samples
        self._written: dict[str, dict[str, int]] = {}
        self._wall_window_s: dict[str, float] = {}
        # (samples published, messages published per topic, monotonic time), oldest first: the
        # newest no later than a window before the newest checkpoint, and all after it.
        self._checkpoints: deque[tuple[int, dict[str, int], float]] = deque()

    @property
    def recorders(self) -> frozenset[str]:
        """The recorders heard from."""
        return frozenset(self._written)

    def update(self, recorder: str, topic_names: Iterable[str], sequences: Iterable[int],
               flush_interval_s: float) -> None:
        """A recorder's acknowledgement: per topic, the sequence number of its newest message on disk."""
        self._written[recorder] = {name: int(seq) for name, seq in zip(topic_names, sequences)}
        self._wall_window_s[recorder] = flush_interval_s / 4

    def forget(self, recorder: str) -> None:
        """Stop tracking a recorder (it left the graph)."""
        self._written.pop(recorder, None)
        self._wall_window_s.pop(recorder, None)

    def checkpoint(self, samples: int, published: Mapping[str, int], now_s: float) -> None:
        """Note that by ``now_s`` (monotonic) ``samples`` samples, ``published[topic]`` messages of
        each topic, have gone out."""
        self._checkpoints.append((samples, dict(published), now_s))
        while len(self._checkpoints) > 1 and self._checkpoints[1][0] <= samples - self.window_samples:
            self._checkpoints.popleft()

    def _covered(self, recorder: str) -> int:
        """Index (in the checkpoints kept) of the newest one the recorder has on disk; -1 for none."""
        written = self._written[recorder]
        for k in range(len(self._checkpoints) - 1, -1, -1):
            published = self._checkpoints[k][1]
            if all(count <= written[name] for name, count in published.items() if name in written):
                return k
        return -1

    def written_samples(self, recorder: str) -> int | None:
        """How many samples the recorder has all on disk, at the newest checkpoint it covers;
        None if it covers none of those kept."""
        k = self._covered(recorder)
        return self._checkpoints[k][0] if k >= 0 else None

    def lagging(self, now_s: float) -> list[str]:
        """The recorders that miss a checkpoint a window of samples older than the newest, or
        one taken more than a quarter of their flush interval before ``now_s``."""
        if not self._checkpoints:
            return []
        newest = self._checkpoints[-1][0]
        by_samples = 0 if self._checkpoints[0][0] <= newest - self.window_samples else -1
        out = []
        for recorder in sorted(self._written):
            required = by_samples
            for k in range(len(self._checkpoints) - 1, required, -1):
                if self._checkpoints[k][2] <= now_s - self._wall_window_s[recorder]:
                    required = k
                    break
            if self._covered(recorder) < required:
                out.append(recorder)
        return out


def written_qos():
    """Latched and reliable: a late subscriber gets each recorder's newest acknowledgement."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


class RecorderPacing:
    """gyrocompass_node's side: subscribes to the acknowledgements and waits for lagging recorders.

    Args:
        node: the publishing node (its logger, graph and context are used).
        stop_requested: True once the node must end; the wait ends with it.
    """

    def __init__(self, node, stop_requested) -> None:
        self._node = node
        self._stop_requested = stop_requested
        self._marks = WrittenWatermarks()
        self._subscription = None
        self._heard = 0
        self._ignored: set[str] = set()

    def _on_written(self, msg) -> None:
        self._heard += 1
        self._marks.update(msg.recorder, msg.topics, msg.sequences, msg.flush_interval_s)

    def wait(self, executor, samples: int, published: Mapping[str, int]) -> None:
        """Before the next samples: wait until every recorder heard from holds all but a window of them."""
        if self._subscription is None:
            from gyrocompass_sim.bag.reader import message_class

            # Many recorders' acknowledgements may queue between two pacing points; each is the whole state.
            qos = written_qos()
            qos.depth = 100
            self._subscription = self._node.create_subscription(
                message_class(topics.RECORDER_WRITTEN_TYPE), topics.RECORDER_WRITTEN, self._on_written, qos)
        # What is waited for is fixed when the wait starts: the recorder must not have to end the
        # chunk in progress, which it does only as more messages come or after a flush interval.
        started = time.monotonic()
        self._marks.checkpoint(samples, published, started)
        self._take_queued(executor)
        lagging = self._lagging(started)
        if not lagging:
            return
        graph_checked = started
        while lagging and self._node.context.ok() and not self._stop_requested():
            now = time.monotonic()
            if now - graph_checked >= _GRAPH_POLL_S:
                graph_checked = now
                self._forget_departed()
            elif now - started >= STALL_TIMEOUT_S:
                self._node.get_logger().warning(
                    f'recorder {", ".join(lagging)} did not write what the node waits for within '
                    f'{STALL_TIMEOUT_S:g} s; not waiting for it until it catches up (it may lose more when killed)')
                self._ignored.update(lagging)
                return
            executor.spin_once(timeout_sec=_WAIT_STEP_S)
            lagging = self._lagging(started)

    def _take_queued(self, executor) -> None:
        # The callbacks the executor has ready, up to a bound: acknowledgements come in bursts.
        for _ in range(32):
            heard = self._heard
            executor.spin_once(timeout_sec=0.0)
            if self._heard == heard:
                return

    def _lagging(self, now_s: float) -> list[str]:
        lagging = self._marks.lagging(now_s)
        for recorder in sorted(self._ignored - set(lagging)):
            self._ignored.discard(recorder)
            self._node.get_logger().info(f'recorder {recorder} has caught up; pacing by what it has written again')
        return [r for r in lagging if r not in self._ignored]

    def _forget_departed(self) -> None:
        present = {topics.resolve(p.node_name, p.node_namespace)
                   for p in self._node.get_publishers_info_by_topic(topics.RECORDER_WRITTEN)}
        for recorder in sorted(r for r in self._marks.recorders if r.split('#', 1)[0] not in present):
            self._marks.forget(recorder)
            self._ignored.discard(recorder)
            self._node.get_logger().warning(f'recorder {recorder} left the graph; not waiting for it')

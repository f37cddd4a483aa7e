"""What the ROS tests share: a test's own rclpy node spun in a thread, a node-under-test harness, a refused start-up.

- :class:`SpunNode`: a node in a context and a ROS domain of its own, spun in a thread.
- :class:`PeerHarness`: the closing and waiting of a harness that spins a node under test and
  a peer on one executor in the test's thread.
- :func:`refused_at_start_up`: an executable's bad input ends it with exit 2 and one line.
"""

from __future__ import annotations

import os
import subprocess
import threading
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor


class SpunNode:
    """One node for a whole test module, spun in a background thread.

    A new DDS participant per test is avoided on purpose: participants created one after the
    other in a process get ever higher participant ids, beyond the range of ports that
    localhost-only discovery announces to. ``transport_env`` (the domain, loopback only,
    UDP) is in the environment only while the participant is created, which is when Fast
    DDS reads it. Hold ``lock`` to create or destroy entities while the thread spins.
    """

    def __init__(self, name: str, domain_id: int, transport_env: dict, parameters: dict | None = None) -> None:
        self.context = rclpy.Context()
        saved = {k: os.environ.get(k) for k in transport_env}
        os.environ.update(transport_env)
        try:
            rclpy.init(context=self.context, domain_id=domain_id)
            self.node = rclpy.create_node(name, context=self.context)
        finally:
            for key, value in saved.items():
                if value is None:
                    os.environ.pop(key, None)
                else:
                    os.environ[key] = value
        for parameter, value in (parameters or {}).items():
            self.node.declare_parameter(parameter, value)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            with self.lock:
                self.executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


class PeerHarness:
    """The node under test (``node``) and a test peer (``peer``) on one executor, in a context of their own.

    A subclass creates ``context``, ``node``, ``peer`` and ``executor``; this closes them and
    spins the executor until a condition holds.
    """

    context: rclpy.Context
    node: rclpy.node.Node
    peer: rclpy.node.Node
    executor: SingleThreadedExecutor

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.peer.destroy_node()
        rclpy.shutdown(context=self.context)

    def wait_for(self, predicate, timeout_s: float = 5.0) -> bool:
        """Spin until ``predicate()`` is true (True) or ``timeout_s`` has passed (False)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)
            if predicate():
                return True
        return False


def refused_at_start_up(command: list, executable: str, env: dict, timeout_s: float = 60.0) -> str:
    """Run ``command``, assert that it ends with exit 2 and one line ``EXECUTABLE: error: ...`` on
    stderr, and return what follows ``error:`` on that line."""
    done = subprocess.run([str(c) for c in command], env=env, capture_output=True, text=True, timeout=timeout_s)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2, done.stderr
    prefix = f'{executable}: error: '
    assert len(lines) == 1 and lines[0].startswith(prefix), lines
    return lines[0][len(prefix):]

"""A test's own rclpy node, in a context and a ROS domain of its own, spun in a thread."""

from __future__ import annotations

import os
import threading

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

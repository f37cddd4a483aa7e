"""``make demo``: the default scenario through the ROS graph, faster than real time.

Starts ``gyrocompass_node`` (resolved as ``ros2 run`` would: the ament index, then
``lib/gyrocompass_sim/``) with ``config/default.yaml`` at real_time_factor 0, and a
subscriber in another process that prints what it received.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from ament_index_python.packages import get_package_prefix, get_package_share_directory

DEMO_OVERRIDES = ('real_time_factor:=0.0', 'publish_rate_hz:=2.0', 'wait_for_subscribers:=1')


def executable(name: str) -> str:
    return os.path.join(get_package_prefix('gyrocompass_sim'), 'lib', 'gyrocompass_sim', name)


def main() -> int:
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    config = Path(get_package_share_directory('gyrocompass_sim')) / 'config' / 'default.yaml'
    print(f'demo: {config.name}: a moored ship at 45 N, switched on 10 deg off the meridian, '
          'six hours of settling, published at 2 Hz as fast as the subscriber takes it')
    listener = subprocess.Popen([sys.executable, '-m', 'gyrocompass_sim.nodes.summary_listener'])
    node_args = [executable('gyrocompass_node'), '--ros-args', '--params-file', str(config)]
    for override in DEMO_OVERRIDES:
        node_args += ['-p', override]
    started = time.monotonic()
    node = subprocess.run(node_args)
    if node.returncode != 0:
        listener.terminate()
    status = listener.wait(timeout=120)
    print(f'demo: gyrocompass_node exited {node.returncode} after {time.monotonic() - started:.1f} s')
    return node.returncode or status


if __name__ == '__main__':
    sys.exit(main())

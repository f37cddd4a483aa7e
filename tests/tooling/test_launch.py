"""``ros2 launch`` of the package's launch files: the graph runs, records, and stops cleanly.

Three launches serve every test: gyrocompass.launch.py with record:=true on a short run
(params_file, record, output; the bag passes ``gyrocompass check``), its XML twin under a
namespace on wall time (namespace, use_sim_time), and replay.launch.py on that bag.
"""

from __future__ import annotations

import re
import signal
import subprocess
import time
from pathlib import Path

import pytest
import yaml

from gyrocompass_sim.processes import stop_group
from tests.test_processes import descendants, survivors
from tests.tooling.conftest import run_ros2

RATE_HZ = 5.0  # not default.yaml's 10 Hz
SIM_S = 60.0
PARAMS = {'gyrocompass_node': {'ros__parameters': {
    'publish_rate_hz': RATE_HZ, 'real_time_factor': 0.0, 'duration_s': SIM_S, 'wait_for_subscribers': 1,
    'seed': 3}}}
TIMEOUT_S = 120.0


def wait_for_text(log: Path, pattern: str, timeout_s: float = TIMEOUT_S) -> re.Match:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        found = re.search(pattern, log.read_text())
        if found:
            return found
        time.sleep(0.25)
    raise AssertionError(f'no {pattern!r} in the launch output within {timeout_s:g} s:\n{log.read_text()}')


class Launch:
    """``ros2 launch ARGS`` in a process group of its own, its output in a file."""

    def __init__(self, ros2: str, tmp: Path, *args: str) -> None:
        self.log = tmp / f'launch-{args[0]}.log'
        with open(self.log, 'w') as out:
            self.proc = subprocess.Popen([ros2, 'launch', 'gyrocompass_sim', *args], stdout=out,
                                         stderr=subprocess.STDOUT, process_group=0, cwd=tmp)

    def interrupt(self) -> int:
        """Ctrl-C: SIGINT to ros2 launch alone (launch forwards it to every process)."""
        self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(timeout=60)
        finally:
            stop_group(self.proc, signal.SIGKILL, timeout_s=5.0)  # nothing may be left; if it were, it goes

    @property
    def text(self) -> str:
        return self.log.read_text()


def finished_cleanly(text: str, names) -> None:
    for name in names:
        assert re.search(rf'\[{name}-\d+\]: process has finished cleanly', text), (name, text)
    assert 'Traceback' not in text and 'exit code' not in text, text


@pytest.fixture(scope='module')
def recorded(ros2, tmp_path_factory):
    """gyrocompass.launch.py record:=true on a 60 s run at real_time_factor 0, then Ctrl-C."""
    tmp = tmp_path_factory.mktemp('launch')
    params_file = tmp / 'short.yaml'
    params_file.write_text(yaml.safe_dump(PARAMS))
    bag = tmp / 'bag'
    launch = Launch(ros2, tmp, 'gyrocompass.launch.py', 'record:=true', f'output:={bag}',
                    f'params_file:={params_file}')
    try:
        wait_for_text(launch.log, r'\[gyrocompass_node-\d+\]: process has finished cleanly')
        use_sim_time = run_ros2(ros2, 'param', 'get', '--no-daemon', '--spin-time', '5', '/stability_node',
                                'use_sim_time').stdout.strip()
    finally:
        status = launch.interrupt()
    return {'status': status, 'text': launch.text, 'bag': bag, 'use_sim_time': use_sim_time}


def test_launch_records_a_bag_that_check_passes_and_stops_cleanly(recorded):
    assert recorded['status'] == 0, recorded['text']
    finished_cleanly(recorded['text'], ('gyrocompass_node', 'stability_node', 'recorder_node'))
    check = subprocess.run(['gyrocompass', 'check', str(recorded['bag'])], capture_output=True, text=True,
                           timeout=300, check=False)
    assert check.returncode == 0, check.stdout + check.stderr


def test_params_file_and_use_sim_time_reach_the_nodes(recorded):
    assert re.search(rf'\[gyrocompass_node\]: model koshlyakov, {RATE_HZ:g} Hz, real_time_factor 0, '
                     rf'duration {SIM_S:g} s', recorded['text']), recorded['text']
    assert recorded['use_sim_time'] == 'Boolean value is: True'


def test_xml_twin_puts_every_node_under_the_namespace_on_wall_time(ros2, tmp_path):
    launch = Launch(ros2, tmp_path, 'gyrocompass.launch.xml', 'namespace:=ship1', 'use_sim_time:=false',
                    'record:=true', f'output:={tmp_path / "bag"}')
    try:
        wait_for_text(launch.log, r'\[ship1\.gyrocompass_node\]: model')
        wait_for_text(launch.log, r'\[ship1\.recorder_node\]: recording to')
        wanted = {'/ship1/gyrocompass_node', '/ship1/stability_node', '/ship1/recorder_node'}
        deadline = time.monotonic() + 30.0  # discovery on a loaded machine: one listing may miss a node
        nodes: list = []
        while not wanted <= set(nodes) and time.monotonic() < deadline:
            nodes = run_ros2(ros2, 'node', 'list', '--no-daemon', '--spin-time', '3').stdout.split()
        sim_time = run_ros2(ros2, 'param', 'get', '--no-daemon', '--spin-time', '5', '/ship1/recorder_node',
                            'use_sim_time').stdout.strip()
        # config/default.yaml's section /**/gyrocompass_node applies under the namespace (the default is 0).
        duration = run_ros2(ros2, 'param', 'get', '--no-daemon', '--spin-time', '5', '/ship1/gyrocompass_node',
                            'duration_s').stdout.strip()
    finally:
        status = launch.interrupt()
    assert wanted <= set(nodes), nodes
    assert sim_time == 'Boolean value is: False'
    assert duration == 'Double value is: 21600.0'
    assert status == 0, launch.text
    finished_cleanly(launch.text, ('gyrocompass_node', 'stability_node', 'recorder_node'))


def test_both_files_declare_the_same_arguments(ros2):
    def arguments(name):
        out = run_ros2(ros2, 'launch', 'gyrocompass_sim', name, '--show-args')
        assert out.returncode == 0, out.stderr
        return re.findall(r"^    '(\w+)':\n        (.+)$", out.stdout, flags=re.MULTILINE)

    python = arguments('gyrocompass.launch.py')
    assert [name for name, _ in python] == ['params_file', 'use_sim_time', 'namespace', 'record', 'output']
    assert arguments('gyrocompass.launch.xml') == python


def test_replay_launch_reports_on_simulation_time_and_ends_with_the_bag(ros2, recorded, tmp_path):
    # The first report past 0 s: before the first /clock a node on simulation time reads 0.
    echo = subprocess.Popen([ros2, 'topic', 'echo', '--once', '--no-daemon', '--filter', 'm.header.stamp.sec > 0',
                             '/gyrocompass/stability', 'gyrocompass_msgs/msg/StabilityReport'],
                            stdout=subprocess.PIPE, text=True)
    launch = Launch(ros2, tmp_path, 'replay.launch.py', f'bag:={recorded["bag"]}', 'rate:=5.0')
    try:
        status = launch.proc.wait(timeout=TIMEOUT_S)
        report, _ = echo.communicate(timeout=30)
    finally:
        stop_group(launch.proc, signal.SIGINT)
        echo.kill()
    assert status == 0, launch.text
    finished_cleanly(launch.text, ('replay', 'stability_node'))
    stamp = yaml.safe_load(report.split('\n---')[0])['header']['stamp']
    assert 0 < stamp['sec'] <= SIM_S  # the bag's simulation time, not the wall clock


@pytest.mark.parametrize('launch_file', ['gyrocompass.launch.py', 'gyrocompass.launch.xml'])
def test_no_node_outlives_ros2_launch_stopped_by_sigterm(ros2, tmp_path, launch_file):
    launch = Launch(ros2, tmp_path, launch_file, 'record:=true', f'output:={tmp_path / "bag"}')
    try:
        wait_for_text(launch.log, r'\[recorder_node\]: recording to')
        tree = descendants(launch.proc.pid)
        assert len(tree) >= 3, tree
        launch.proc.send_signal(signal.SIGTERM)  # upstream launch then exits without stopping them
        launch.proc.wait(timeout=30)
        deadline = time.monotonic() + 30.0
        while survivors(tree) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert survivors(tree) == []
    finally:
        stop_group(launch.proc, signal.SIGKILL, timeout_s=5.0)

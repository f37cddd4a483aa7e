"""Bad parameters that rclpy or the OS refuse deep inside a node's start-up end in one line naming the
parameter and exit status 2, never a traceback: an unresolvable NMEA host, a use_sim_time that is not
a boolean, an input_depth that is not an integer, a scenario_file that is not a string, a topic or
config_node of recorder_node that is no valid ROS name (refused before its bag is created), a list
parameter given as []; a
``--params-file`` that is no parameter file, or has no section for the node, for every node."""

import os
from pathlib import Path
import subprocess

import pytest

REPO = Path(__file__).resolve().parents[2]
LIB = REPO / 'install/gyrocompass_sim/lib/gyrocompass_sim'

pytestmark = pytest.mark.skipif(not (LIB / 'gyrocompass_node').exists(), reason='the colcon workspace is not built')

CASES = [
    ('gyrocompass_node', ['nmea.udp_host:=no.such.host.invalid'], 'parameter nmea.udp_host'),
    ('gyrocompass_node', ['use_sim_time:=foo'], 'parameter use_sim_time'),
    pytest.param('recorder_node', ['use_sim_time:=3'], 'parameter use_sim_time', marks=pytest.mark.soak),
    ('recorder_node', ["topics:=['bad topic!!']"], "'/bad topic!!' is no valid ROS name"),
    ('recorder_node', ['config_node:=not a node'], 'parameter config_node'),
    ('stability_node', ['input_depth:=1.5'], 'parameter input_depth = 1.5: must be an integer'),
    ('stability_node', ['scenario_file:=123'], 'parameter scenario_file = 123: must be a string'),
    # rcl reads [] as an untyped (unset) value, which rclpy's declaration of overrides raises on.
    ('gyrocompass_node', ['maneuvers.kinds:=[]'], 'given as an empty list ([])'),
]


def case_id(case) -> str:
    node, overrides, _ = case.values if hasattr(case, 'values') else case
    return f'{node} {overrides[0]}'


@pytest.mark.parametrize('node, overrides, message', CASES, ids=[case_id(c) for c in CASES])
def test_a_bad_parameter_is_one_line_and_exit_2(tmp_path, node, overrides, message):
    argv = [str(LIB / node), '--ros-args', '-p', 'duration_s:=1.0'] if node == 'gyrocompass_node' else \
        [str(LIB / node), '--ros-args']
    if node == 'recorder_node':
        argv += ['-p', f'output:={tmp_path / "bag"}']
    for override in overrides:
        argv += ['-p', override]
    result = subprocess.run(argv, capture_output=True, text=True, timeout=60, env=dict(os.environ), cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    assert 'Traceback' not in result.stderr, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr  # no log line of rclpy's before it
    last = lines[-1]
    assert last.startswith(f'{node}: error: ') and message in last, result.stderr
    assert not (tmp_path / 'bag').exists()


def start(node, tmp_path, *ros_args):
    argv = [str(LIB / node), '--ros-args', *ros_args]
    if node == 'recorder_node':
        argv += ['-p', f'output:={tmp_path / "bag"}']
    return subprocess.run(argv, capture_output=True, text=True, timeout=60, env=dict(os.environ), cwd=tmp_path)


def test_use_sim_time_foo_in_a_params_file_is_exactly_one_line(tmp_path):
    (tmp_path / 'p.yaml').write_text('/**:\n  ros__parameters:\n    use_sim_time: foo\n')
    result = start('stability_node', tmp_path, '--params-file', str(tmp_path / 'p.yaml'))
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "parameter use_sim_time = 'foo': must be true or false" in lines[0], result.stderr



def test_an_empty_list_in_a_params_file_is_exactly_one_line(tmp_path):
    (tmp_path / 'p.yaml').write_text('/**/gyrocompass_node:\n  ros__parameters:\n    maneuvers.kinds: []\n')
    result = start('gyrocompass_node', tmp_path, '-p', 'duration_s:=1.0', '--params-file', str(tmp_path / 'p.yaml'))
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and 'given as an empty list ([])' in lines[0], result.stderr

NODES = ('gyrocompass_node', 'stability_node', 'recorder_node', 'heading_monitor')
# kind: (the file's bytes, what the line says about it)
BAD_FILES = {
    'binary': (bytes(range(256)) * 4, 'is not valid YAML: not UTF-8 text'),
    'another node': (b'other_node:\n  ros__parameters:\n    seed: 1\n', 'no ros__parameters section applies to'),
    'not YAML': (b'/**:\n  ros__parameters: [1, 2\n', 'is not valid YAML'),
    'empty': (b'', 'expected a mapping of node names to ros__parameters'),
}
# The file is read as YAML before rclpy starts (nodes.ros_parameters.init_ros: run_node's and
# recorder_node's own main), its sections are matched against each node's name once it has one.
# make test keeps the section check for each node and one file that is not YAML text.
BAD_CASES = [(node, 'another node') for node in NODES] + [('gyrocompass_node', 'binary')] + [
    pytest.param(node, kind, marks=pytest.mark.soak, id=f'{node} {kind}')
    for node, kind in (('recorder_node', 'binary'), ('stability_node', 'not YAML'), ('heading_monitor', 'empty'))]


@pytest.mark.parametrize('node, kind', BAD_CASES,
                         ids=[c.id if hasattr(c, 'id') else f'{c[0]} {c[1]}' for c in BAD_CASES])
def test_a_params_file_that_is_not_for_the_node_is_one_line_and_exit_2(tmp_path, node, kind):
    text, message = BAD_FILES[kind]
    path = tmp_path / 'params.yaml'
    path.write_bytes(text)
    result = start(node, tmp_path, '--params-file', str(path))
    assert result.returncode == 2, result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f'{node}: error: {path}') and message in lines[0], result.stderr
    assert not (tmp_path / 'bag').exists()


def test_the_package_configuration_applies_to_the_node_in_a_namespace(tmp_path):
    # /**/gyrocompass_node: the node under -r __ns:=/gyro2 (as ros2 launch namespace:=gyro2 starts it) finds it.
    result = start('gyrocompass_node', tmp_path, '-r', '__ns:=/gyro2', '--params-file',
                   str(REPO / 'config/default.yaml'), '-p', 'duration_s:=1.0', '-p', 'real_time_factor:=0.0')
    assert result.returncode == 0, result.stderr

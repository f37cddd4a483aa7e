"""The physics core, and everything below the ROS adapters, imports no rclpy."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'gyrocompass_sim'
CORE = sorted(p for p in (PACKAGE / 'physics').glob('*.py'))
# Below the adapters: the modules the batch mode and the CLI build on without a graph.
ROS_FREE = CORE + [PACKAGE / name for name in ('params.py', 'scenario.py', 'simulator.py', 'noise.py', 'nmea.py',
                                              'report.py', 'plot.py', 'stability_report.py',
                                              'stability_monitor.py', 'bag/recheck_stability.py', 'cdr.py',
                                              'processes.py')]


def imported_modules(path: Path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module


@pytest.mark.parametrize('path', ROS_FREE, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_module_does_not_import_ros(path):
    ros = [m for m in imported_modules(path) if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py', 'rcl_interfaces')
           or m.endswith('_msgs') or '_msgs.' in m]
    assert not ros, f'{path.name} imports {ros}'


def test_core_imports_with_rclpy_unavailable():
    # The import graph, not only the text: with rclpy made unimportable the core still loads.
    modules = ['gyrocompass_sim.physics.' + p.stem for p in CORE if p.stem != '__init__']
    code = ('import sys; sys.modules["rclpy"] = None\n'
            + ''.join(f'import {m}\n' for m in modules)
            + 'import gyrocompass_sim.simulator, gyrocompass_sim.scenario\n'
            + 'assert "rclpy" not in [k for k, v in sys.modules.items() if v is not None]\n')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr

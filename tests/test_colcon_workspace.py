"""A plain ``colcon build`` in a workspace that holds this repository, as the README describes it.

colcon does not crawl into a folder that is itself a package, so the workspace links
msg_defs beside the repository (src/gyrocompass_msgs); then ``colcon build`` with no
arguments finds and builds both packages.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def workspace(tmp_path):
    src = tmp_path / 'src'
    src.mkdir()
    (src / 'gyrocompass_sim').symlink_to(REPO)
    (src / 'gyrocompass_msgs').symlink_to(REPO / 'msg_defs')
    return tmp_path


def colcon(workspace, *args):
    env = dict(os.environ)
    # Only the ROS underlay (the venv), not this checkout's install/, so the build is on its own.
    venv = Path(sys.prefix)
    env['AMENT_PREFIX_PATH'] = str(venv)
    env['CMAKE_PREFIX_PATH'] = str(venv)
    env.pop('COLCON_PREFIX_PATH', None)
    return subprocess.run([str(venv / 'bin' / 'colcon'), '--log-base', str(workspace / 'log'), *args],
                          cwd=workspace, env=env, capture_output=True, text=True, timeout=600)


def test_plain_colcon_finds_both_packages(workspace):
    listed = colcon(workspace, 'list', '--names-only')
    assert listed.returncode == 0, listed.stderr
    assert listed.stdout.split() == ['gyrocompass_msgs', 'gyrocompass_sim']


def test_plain_colcon_build_builds_and_installs_both(workspace):
    built = colcon(workspace, 'build', '--event-handlers', 'console_direct-', '--cmake-args', '-DBUILD_TESTING=OFF')
    assert built.returncode == 0, built.stdout[-3000:] + built.stderr[-3000:]
    install = workspace / 'install'
    assert (install / 'gyrocompass_sim' / 'lib' / 'gyrocompass_sim' / 'gyrocompass_node').is_file()
    assert list((install / 'gyrocompass_msgs').rglob('gyrocompass_msgs_s__rosidl_typesupport_c*.so'))

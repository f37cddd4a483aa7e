"""Scenario and sweep files for the sweep tests, written into the test's tmp_path."""

import textwrap

import pytest

# A turn after ten minutes on a southerly course: stability points cost ~10-20 ms each.
TURN_BASE = """\
gyrocompass_node:
  ros__parameters:
    publish_rate_hz: 0.1
    duration_s: 2040.0
    seed: 3
    start:
      latitude_deg: 60.0
      heading_deg: 180.0
      speed_kn: 20.0
    maneuvers:
      kinds: [cruise, turn]
      durations_s: [600.0, 1440.0]
      turn_rates_dps: [0.0, -1.0]
      speeds_kn: [20.0, 20.0]
"""

# The settling scenario, coarsely sampled: it settles (about 3.6 h) and runs on long enough
# for the settle point (ten readings over 3 h), a run costs ~0.1 s.
SETTLING_BASE = """\
gyrocompass_node:
  ros__parameters:
    publish_rate_hz: 0.05
    duration_s: 36000.0
    seed: 1
    start:
      latitude_deg: 45.0
    gyro:
      initial_azimuth_error_deg: 10.0
    noise:
      heading_stddev_deg: 0.05
      bias_stddev_deg: 0.1
      bias_correlation_time_s: 1800.0
"""


@pytest.fixture
def write_sweep(tmp_path):
    """write_sweep(text, base=TURN_BASE) -> path of a SWEEP.yaml whose base is base.yaml beside it."""

    def write(text, base=TURN_BASE, name='sweep.yaml'):
        (tmp_path / 'base.yaml').write_text(base)
        path = tmp_path / name
        path.write_text(textwrap.dedent(text))
        return path

    return write

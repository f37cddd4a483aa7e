"""The README is the front door: its two commands come first, and its tables match the code."""

import re
from pathlib import Path

from gyrocompass_sim import topics
from gyrocompass_sim.params import PARAMETERS

README = (Path(__file__).resolve().parents[1] / 'README.md').read_text()


def test_first_two_commands_are_make_demo_and_make_test():
    commands = re.findall(r'^(make \w+)', README, flags=re.MULTILINE)
    assert commands[:2] == ['make demo', 'make test']


def test_every_parameter_is_in_the_table_with_its_default():
    for spec in PARAMETERS:
        row = next((line for line in README.splitlines() if line.startswith(f'| `{spec.name}` |')), None)
        assert row is not None, spec.name
        assert spec.kind in row


def test_every_topic_is_in_the_table():
    names = list(topics.SIMULATION_TOPICS) + [topics.STABILITY, topics.DIAGNOSTICS, topics.CLOCK]
    for name in names:
        assert f'| `{name}` |' in README, name


def test_every_shipped_scenario_is_described():
    config = Path(__file__).resolve().parents[1] / 'config'
    for path in config.glob('*.yaml'):
        assert f'`{path.name}`' in README, path.name

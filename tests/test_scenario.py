"""Parameters to a Scenario: every bad input is refused with one line naming what is wrong."""

import math

import pytest

from gyrocompass_sim.sim.params import PARAMETERS, ConfigError
from gyrocompass_sim.sim.scenario import load_scenario, read_parameter_file, scenario_from_parameters

TURN = {'start.speed_kn': 10.0, 'maneuvers.kinds': ['cruise', 'turn'], 'maneuvers.durations_s': [60.0, 60.0],
        'maneuvers.turn_rates_dps': [0.0, 1.0], 'maneuvers.speeds_kn': [10.0, 10.0]}

BAD = [
    ('unequal arrays', {**TURN, 'maneuvers.durations_s': [60.0]}, r'maneuvers\.durations_s.*same length'),
    ('unknown segment kind', {**TURN, 'maneuvers.kinds': ['cruise', 'loop']}, r"maneuvers\.kinds.*'loop'"),
    ('latitude at 89.9', {'start.latitude_deg': 89.9}, r'start\.latitude_deg = 89\.9.*\(-89\.9, 89\.9\)'),
    ('latitude beyond -89.9', {'start.latitude_deg': -89.95}, r'start\.latitude_deg'),
    ('negative speed', {'start.speed_kn': -1.0}, r'start\.speed_kn = -1\.0'),
    ('negative damping', {'gyro.damping_b2': -1e-4}, r'gyro\.damping_b2 = -0\.0001'),
    ('NaN', {'gyro.damping_b1': math.nan}, r'gyro\.damping_b1 = nan.*finite'),
    ('infinity', {'start.heading_deg': math.inf}, r'start\.heading_deg = inf'),
    ('unknown model', {'model': 'anschuetz'}, r"model = 'anschuetz'.*koshlyakov"),
    ('unknown parameter', {'start.latitude': 10.0}, r'start\.latitude = 10\.0: unknown parameter'),
    ('string for a number', {'publish_rate_hz': 'fast'}, r'publish_rate_hz'),
    ('turn without a rate', {**TURN, 'maneuvers.turn_rates_dps': [0.0, 0.0]}, r'turn_rates_dps\[1\].*non-zero'),
    ('speed change in a turn', {**TURN, 'maneuvers.speeds_kn': [10.0, 5.0]}, r"speeds_kn\[1\].*'accelerate'"),
    ('V cancelled near the pole', {'start.latitude_deg': 88.8, 'start.heading_deg': 270.0, 'start.speed_kn': 20.0},
     r'route refused: segment 0 \(cruise\) at latitude 88\.80 deg.*directive force'),
    ('sailing into the pole', {'start.latitude_deg': 89.5, 'start.speed_kn': 30.0, 'duration_s': 7200.0},
     r'route refused: segment 0 \(cruise\) reaches latitude 89\.9'),
    ('a moving nonlinear model', {'model': 'bashirov', 'start.speed_kn': 5.0}, r'fixed base'),
    ('bad talker id', {'nmea.talker_id': 'he'}, r'nmea\.talker_id'),
]


@pytest.mark.parametrize('values,match', [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_input_is_refused_in_one_line(values, match):
    with pytest.raises(ConfigError, match=match) as info:
        scenario_from_parameters(values)
    assert '\n' not in str(info.value)


def test_defaults_are_valid_and_in_their_own_ranges():
    scenario = scenario_from_parameters({})
    assert scenario.model == 'koshlyakov'
    assert {name for name, _ in scenario.parameters} == {p.name for p in PARAMETERS}


def test_units_become_si():
    s = scenario_from_parameters({'start.latitude_deg': 60.0, 'start.speed_kn': 20.0,
                                  'gyro.initial_azimuth_error_deg': 10.0})
    assert s.start.latitude_rad == pytest.approx(math.pi / 3)
    assert s.start.speed_mps == pytest.approx(20.0 * 1852.0 / 3600.0)
    assert s.gyro.initial_alpha_rad == pytest.approx(math.radians(10.0))


def test_the_hash_changes_with_any_parameter():
    a, b = scenario_from_parameters({'seed': 1}), scenario_from_parameters({'seed': 2})
    assert a.config_hash() != b.config_hash()
    assert a.config_hash() == scenario_from_parameters({'seed': 1}).config_hash()


def test_parameter_file_sections_and_nesting(tmp_path):
    f = tmp_path / 'p.yaml'
    f.write_text('/**:\n  ros__parameters:\n    seed: 3\n'
                 'gyrocompass_node:\n  ros__parameters:\n    start:\n      latitude_deg: 12\n')
    assert read_parameter_file(f) == {'seed': 3, 'start.latitude_deg': 12}
    assert load_scenario(f).start.latitude_rad == pytest.approx(math.radians(12.0))


def test_a_section_for_the_node_in_every_namespace_is_read(tmp_path):
    # /**/gyrocompass_node is what rcl applies to /gyro2/gyrocompass_node as well as to /gyrocompass_node.
    f = tmp_path / 'p.yaml'
    f.write_text('/**:\n  ros__parameters:\n    seed: 3\n'
                 '/**/gyrocompass_node:\n  ros__parameters:\n    seed: 4\n    publish_ship: false\n'
                 'other_node:\n  ros__parameters:\n    seed: 5\n')
    assert read_parameter_file(f) == {'seed': 4, 'publish_ship': False}
    assert load_scenario(f).publish_ship is False


@pytest.mark.parametrize('text,match', [('[1, 2', 'not valid YAML'), ('- a\n- b\n', 'expected a mapping'),
                                        ('other_node:\n  ros__parameters:\n    seed: 1\n', 'no ros__parameters')])
def test_bad_parameter_files(tmp_path, text, match):
    f = tmp_path / 'p.yaml'
    f.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_scenario(f)


def test_missing_parameter_file(tmp_path):
    with pytest.raises(ConfigError, match='cannot read'):
        load_scenario(tmp_path / 'nope.yaml')


def test_a_namespaced_section_is_read_for_the_compass_in_that_namespace(tmp_path):
    f = tmp_path / 'p.yaml'
    f.write_text('/gyro2/gyrocompass_node:\n  ros__parameters:\n    seed: 7\n')
    assert load_scenario(f, node='/gyro2/gyrocompass_node').seed == 7
    with pytest.raises(ConfigError, match='no ros__parameters section applies to /gyrocompass_node'):
        load_scenario(f)

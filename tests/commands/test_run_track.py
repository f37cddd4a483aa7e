"""``gyrocompass run CONFIG --track FILE --out BAG``: a voyage into a bag that check re-makes, bad input in one line."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from gyrocompass_sim.bag.reader import BagReader
from gyrocompass_sim.commands import cli
from gyrocompass_sim.sim.records import TRACK_RECORD_NAME
from gyrocompass_sim.sim.scenario import load_scenario
from tests.motion.tracks import EPOCH_NS, nmea_lines, scripted_track, straight, write_nmea

CONFIG = Path(__file__).resolve().parents[2] / 'config'


@pytest.fixture(scope='module')
def voyage(tmp_path_factory) -> Path:
    """Ten minutes at 1 Hz: cruise, a 90 deg starboard turn, cruise."""
    scenario = load_scenario(CONFIG / 'turn_180_then_speed_change.yaml', {
        'maneuvers.kinds': ['cruise', 'turn', 'cruise'], 'maneuvers.durations_s': [200.0, 90.0, 310.0],
        'maneuvers.turn_rates_dps': [0.0, 1.0, 0.0], 'maneuvers.speeds_kn': [20.0, 20.0, 20.0]})
    path = tmp_path_factory.mktemp('voyage') / 'voyage.nmea'
    write_nmea(scripted_track(scenario, 1.0), path)
    return path


@pytest.fixture(scope='module')
def track_bag(voyage, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp('bags') / 'voyage'
    assert cli.main(['run', str(CONFIG / 'follow_track.yaml'), '--track', str(voyage), '--out', str(out)]) == 0
    return out


def test_the_bag_embeds_the_track_and_starts_at_its_first_fix(track_bag, voyage):
    with BagReader(track_bag) as bag:
        record = bag.records[TRACK_RECORD_NAME]
        assert record['name'] == 'voyage.nmea'
        assert bag.config['motion.source'] == 'track'
        first = next(iter(bag.messages(['/gyrocompass/state'])))
        assert first.log_time_ns == EPOCH_NS
        last = list(bag.messages(['/gyrocompass/state']))[-1]
        assert last.log_time_ns == EPOCH_NS + 600 * 1_000_000_000


def test_check_re_makes_the_track_bag_from_its_embedded_configuration_and_track(track_bag, capsys):
    assert cli.main(['check', str(track_bag)]) == 0
    assert capsys.readouterr().out.strip().endswith('OK (structure, reproduction, stability)')


def test_the_same_track_gives_the_same_messages_bit_for_bit(track_bag, voyage, tmp_path):
    again = tmp_path / 'again'
    assert cli.main(['run', str(CONFIG / 'follow_track.yaml'), '--track', str(voyage), '--out', str(again)]) == 0
    assert _messages(again) == _messages(track_bag)


def _messages(bag_dir: Path) -> list:
    with BagReader(bag_dir) as bag:
        return [(m.topic, m.log_time_ns, m.data) for m in bag.messages()]


def run_error(capsys, *argv) -> str:
    assert cli.main(['run', *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert '\n' not in err and 'Traceback' not in err
    return err


def test_an_unreadable_line_stops_the_run_with_one_line_naming_file_and_line(voyage, tmp_path, capsys):
    bad = tmp_path / 'bad.nmea'
    lines = voyage.read_text().splitlines()
    lines[6] = 'garbage'
    bad.write_text('\n'.join(lines) + '\n')
    err = run_error(capsys, str(CONFIG / 'follow_track.yaml'), '--track', str(bad), '--out', str(tmp_path / 'b'))
    assert err.startswith(f'gyrocompass run: error: {bad}:7: not an NMEA 0183 sentence')
    assert not (tmp_path / 'b').exists()


def test_a_missing_track_file_is_one_line(tmp_path, capsys):
    err = run_error(capsys, str(CONFIG / 'follow_track.yaml'), '--track', str(tmp_path / 'none.nmea'),
                    '--out', str(tmp_path / 'b'))
    assert 'cannot read' in err and 'none.nmea' in err


def test_scripted_maneuvers_and_a_track_are_refused(voyage, tmp_path, capsys):
    err = run_error(capsys, str(CONFIG / 'turn_180_then_speed_change.yaml'), '--track', str(voyage),
                    '--out', str(tmp_path / 'b'))
    assert 'maneuvers.kinds must be empty' in err


def test_measured_motion_without_a_track_file_is_one_line(tmp_path, capsys):
    err = run_error(capsys, str(CONFIG / 'follow_track.yaml'), '--out', str(tmp_path / 'b'))
    assert err.endswith("motion.source is 'track': the batch mode follows measured motion only from a file; "
                        'give --track FILE (or motion.track_file)')


def test_rejected_sentences_are_warned_about_once_per_reason(voyage, tmp_path, capsys):
    lines = voyage.read_text().splitlines()
    for i in (10, 20, 30):
        lines[i] = lines[i][:-2] + ('00' if lines[i][-2:] != '00' else '11')
    bad = tmp_path / 'checksums.nmea'
    bad.write_text('\n'.join(lines) + '\n')
    assert cli.main(['run', str(CONFIG / 'follow_track.yaml'), '--track', str(bad), '--out', str(tmp_path / 'b'),
                     '--duration', '60']) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f'gyrocompass run: warning: {bad}: 3 lines rejected (bad checksum), first at line 11']


def test_a_route_toward_the_pole_is_refused_as_the_scripted_mode_refuses_it(tmp_path, capsys):
    path = tmp_path / 'pole.nmea'
    path.write_text('\n'.join(nmea_lines(straight(200, speed_kn=20.0, latitude_deg=89.895))) + '\n')
    err = run_error(capsys, str(CONFIG / 'follow_track.yaml'), '--track', str(path), '--out', str(tmp_path / 'b'))
    assert 'route refused' in err and '89.9 deg' in err


def test_plot_of_a_track_bag_takes_its_segments_from_the_stream(track_bag, tmp_path, capsys):
    out = tmp_path / 'voyage.png'
    assert cli.main(['plot', str(track_bag), '-o', str(out)]) == 0
    assert out.stat().st_size > 0
    assert 'the run followed measured motion: segments from /ship/motion' in capsys.readouterr().err


def test_plot_of_a_track_bag_names_the_track_and_draws_its_rate_of_turn_in_deg_per_s(track_bag):
    from gyrocompass_sim.analysis import run_figure
    from gyrocompass_sim.commands import plot

    data = plot.load_run(track_bag)
    assert data.title == 'voyage — track voyage.nmea'
    figure = run_figure.build_figure(data)
    assert figure.get_suptitle().startswith('voyage — track voyage.nmea\n')
    timeline = next(ax for ax in figure.axes if ax.get_label() == run_figure.TIMELINE_PANEL)
    rate_axes = [ax for ax in figure.axes if ax.get_ylabel().startswith('rate of turn')]
    assert [ax.get_ylabel() for ax in rate_axes] == ['rate of turn (deg/s)']
    (line,) = rate_axes[0].get_lines()
    # The curve is the recorded rate in deg/s: the 90 deg starboard turn at 1 deg/s peaks there.
    assert np.degrees(np.nanmax(data.motion.rate_of_turn_rad_s)) == pytest.approx(1.0, abs=0.05)
    assert np.allclose(line.get_ydata(), np.degrees(data.motion.rate_of_turn_rad_s))
    assert rate_axes[0].get_shared_x_axes().joined(rate_axes[0], timeline)
    # The turn's label: its mean rate, whose product with its length is the change of heading over
    # it (a sum of the rate over its samples, off by at most a sample's step times the peak rate),
    # not the rate where the segment starts, on the spline's rise.
    (turn,) = [s for s in data.spans if s.kind == 'turn']
    t, heading = data.motion.t_s, np.unwrap(data.motion.heading_rad)
    change_deg = math.degrees(np.interp(turn.end_s, t, heading) - np.interp(turn.start_s, t, heading))
    step_s = float(np.max(np.diff(t)))
    assert math.degrees(turn.rate_of_turn_rad_s * (turn.end_s - turn.start_s)) == pytest.approx(
        change_deg, abs=step_s * np.degrees(np.nanmax(np.abs(data.motion.rate_of_turn_rad_s))))
    assert change_deg > 80.0


def test_plot_of_a_scripted_bag_draws_no_rate_of_turn_and_names_its_configuration(tmp_path):
    from gyrocompass_sim.analysis import run_figure
    from gyrocompass_sim.bag.batch import run_to_bag
    from gyrocompass_sim.commands import plot

    scenario = load_scenario(CONFIG / 'port_circulation_1dps.yaml', {'duration_s': 900.0, 'publish_rate_hz': 1.0})
    run_to_bag(scenario, tmp_path / 'turn', 0)
    data = plot.load_run(tmp_path / 'turn')
    assert data.track == '' and 'configuration' in data.title
    figure = run_figure.build_figure(data)
    assert not [ax for ax in figure.axes if ax.get_ylabel().startswith('rate of turn')]


def _errors_and_status(bag_dir: Path) -> tuple:
    with BagReader(bag_dir) as bag:
        errors = {m.log_time_ns: s.heading_error for m, s in bag.deserialized(['/gyrocompass/state'])}
        status = {m.log_time_ns: h.status for m, h in bag.deserialized(['/gyrocompass/heading'])}
    return errors, status


def test_a_run_follows_the_ship_motion_of_another_run_s_bag(tmp_path, capsys):
    """ShipMotion at 10 Hz from a scripted run's bag: the same heading error within 0.01 deg, the same status."""
    config = tmp_path / 'turn.yaml'
    config.write_text((CONFIG / 'turn_180_then_speed_change.yaml').read_text().replace(
        '[3600.0, 180.0, 3600.0, 120.0, 3600.0]', '[300.0, 180.0, 300.0, 120.0, 300.0]'))
    # Exact input is followed with tau = 0 (follow_track.yaml smooths a receiver's noise with 10 s).
    exact = tmp_path / 'exact.yaml'
    exact.write_text((CONFIG / 'follow_track.yaml').read_text().replace('smoothing_time_s: 10.0',
                                                                           'smoothing_time_s: 0.0'))
    scripted_bag, followed_bag = tmp_path / 'scripted', tmp_path / 'followed'
    assert cli.main(['run', str(config), '--out', str(scripted_bag)]) == 0
    assert cli.main(['run', str(exact), '--track', str(scripted_bag), '--out', str(followed_bag)]) == 0
    with BagReader(followed_bag) as bag:
        assert bag.records[TRACK_RECORD_NAME]['name'] == 'scripted.csv'
    expected, expected_status = _errors_and_status(scripted_bag)
    got, got_status = _errors_and_status(followed_bag)
    assert got.keys() == expected.keys()
    assert max(abs(math.degrees(got[k] - expected[k])) for k in got) < 0.01
    assert got_status == expected_status


def test_a_bag_without_ship_motion_is_one_line(tmp_path, capsys):
    (tmp_path / 'empty').mkdir()
    err = run_error(capsys, str(CONFIG / 'follow_track.yaml'), '--track', str(tmp_path / 'empty'),
                    '--out', str(tmp_path / 'b'))
    assert err.startswith('gyrocompass run: error: cannot read') and 'empty' in err

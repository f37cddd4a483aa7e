"""Track files: what is read, what is rejected with a reason, and what stops the run naming the line."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gyrocompass_sim.motion.samples import MotionSample, TrackError
from gyrocompass_sim.motion.track_file import parse_track, read_track, screen
from gyrocompass_sim.sim.params import KNOT_MPS
from tests.motion.tracks import EPOCH_NS, nmea_lines, straight

S = 1_000_000_000


def nmea(lines) -> bytes:
    return ('\n'.join(lines) + '\n').encode()


def test_any_talker_id_is_read():
    lines = [line.replace('$GP', '$GN', 1) for line in nmea_lines(straight())]
    from gyrocompass_sim.wire.nmea import checksum
    fixed = [f'{line[:line.rfind("*")]}*{checksum(line[1:line.rfind("*")])}' for line in lines]
    read = parse_track(nmea(fixed), 'x.nmea', 'nmea')
    assert len(read.track) == 5 and read.rejections == ()


@pytest.mark.parametrize('edit, reason', [
    (lambda s: s[:-2] + ('00' if s[-2:] != '00' else '11'), 'bad checksum'),
    (lambda s: s.replace(',A,', ',V,', 1), "RMC status 'V': no valid fix"),
], ids=['bad-checksum', 'rmc-status-v'])
def test_a_bad_sentence_is_rejected_with_its_line_and_the_rest_is_used(edit, reason):
    lines = nmea_lines(straight(), heading='')
    if reason != 'bad checksum':
        from gyrocompass_sim.wire.nmea import checksum
        body = edit(lines[2][1:lines[2].rfind('*')])
        lines[2] = f'${body}*{checksum(body)}'
    else:
        lines[2] = edit(lines[2])
    read = parse_track(nmea(lines), 'x.nmea', 'nmea')
    assert len(read.track) == 4
    assert [r.line for r in read.rejections] == [3]
    assert read.rejections[0].reason.startswith(reason)
    assert read.summary() == [f'x.nmea: 1 line rejected ({reason}), first at line 3']


def test_a_moored_ship_s_empty_course_is_no_rejection():
    """Receivers leave the RMC course empty at zero speed; the sample is kept, its velocity zero."""
    from gyrocompass_sim.wire.nmea import checksum
    lines = []
    for k in range(5):
        body = f'GPRMC,00000{k}.00,A,4500.00000,N,01000.00000,E,0.00,,161226,,,A'
        lines.append(f'${body}*{checksum(body)}')
    read = parse_track(nmea(lines), 'x.nmea', 'nmea')
    assert len(read.track) == 5 and read.rejections == ()
    assert np.all(read.track.speed_mps == 0.0) and np.all(np.isnan(read.track.course_rad))


def test_a_line_that_is_no_sentence_stops_the_read_naming_the_file_and_line():
    lines = nmea_lines(straight())
    lines.insert(3, 'hello')
    with pytest.raises(TrackError, match=r'^x\.nmea:4: not an NMEA 0183 sentence'):
        parse_track(nmea(lines), 'x.nmea', 'nmea')


def test_undecodable_bytes_stop_the_read_naming_the_line():
    data = nmea(nmea_lines(straight())) + b'\xff\xfe\n'
    with pytest.raises(TrackError, match=r'^x\.nmea:11: not text'):
        parse_track(data, 'x.nmea', 'nmea')


@pytest.mark.parametrize('text, match', [
    ('time,lat\n1,2\n', r'^x\.csv:1: the header must name'),
    ('time,latitude_deg,longitude_deg,speed_kn,course_deg\n0,45,10,10\n', r'^x\.csv:2: 4 fields'),
    ('time,latitude_deg,longitude_deg,speed_kn,course_deg\n0,45,10,10,0\nnoon,45,10,10,0\n', r'^x\.csv:3: time'),
], ids=['header', 'fields', 'time'])
def test_a_bad_csv_stops_the_read_naming_the_line(text, match):
    with pytest.raises(TrackError, match=match):
        parse_track(text.encode(), 'x.csv', 'csv')


def test_a_gpx_point_without_time_stops_the_read_naming_its_line():
    text = ('<gpx version="1.0">\n<trk><trkseg>\n'
            '<trkpt lat="45" lon="10"><speed>1</speed><course>0</course></trkpt>\n'
            '</trkseg></trk></gpx>\n')
    with pytest.raises(TrackError, match=r'^x\.gpx:3: trkpt without time'):
        parse_track(text.encode(), 'x.gpx', 'gpx')


@pytest.mark.parametrize('stamp', ['2026-12-16T00:00:01Z', '2026-12-16T00:00:01', '2026-12-16T01:00:01+01:00'],
                         ids=['utc', 'no-zone', 'offset'])
def test_a_gpx_time_is_utc_also_without_its_z(stamp):
    text = ('<gpx version="1.0"><trk><trkseg>'
            '<trkpt lat="45" lon="10"><time>2026-12-16T00:00:00Z</time><speed>0</speed></trkpt>'
            f'<trkpt lat="45" lon="10"><time>{stamp}</time><speed>0</speed></trkpt>'
            '</trkseg></trk></gpx>')
    track = parse_track(text.encode(), 'x.gpx', 'gpx').track
    assert track.stamp_ns.tolist() == [EPOCH_NS, EPOCH_NS + S]


def test_malformed_gpx_names_the_line():
    with pytest.raises(TrackError, match=r'^x\.gpx:2: not well-formed XML'):
        parse_track(b'<gpx>\n<trk></gpx>\n', 'x.gpx', 'gpx')


def test_an_unknown_suffix_and_a_missing_file_are_one_line_each(tmp_path):
    with pytest.raises(TrackError, match=r"unknown track format '\.kml'"):
        read_track(tmp_path / 'v.kml')
    with pytest.raises(TrackError, match=r'^cannot read .*v\.nmea: No such file'):
        read_track(tmp_path / 'v.nmea')


def test_fewer_than_two_usable_samples_is_an_error():
    with pytest.raises(TrackError, match='1 usable motion samples'):
        parse_track(nmea(nmea_lines(straight(1))), 'x.nmea', 'nmea')


def sample(k: int, **kw) -> MotionSample:
    s = next(iter(straight(10).samples())) if k == 0 else list(straight(10).samples())[k]
    return MotionSample(**{**s.__dict__, **kw})


@pytest.mark.parametrize('bad, reason', [
    (dict(speed_mps=math.nan), 'a field is NaN or inf'),
    (dict(latitude_rad=math.inf), 'a field is NaN or inf'),
    (dict(stamp_ns=EPOCH_NS + S), "stamp not after"),
    (dict(stamp_ns=EPOCH_NS), "stamp not after"),
    (dict(latitude_rad=math.radians(45.1)), 'position jump'),
    (dict(speed_mps=120 * KNOT_MPS), 'speed 120.0 kn'),
], ids=['nan', 'inf', 'repeated-stamp', 'backwards-stamp', 'jump', 'speed'])
def test_screening_rejects_what_no_ship_does(bad, reason):
    samples = [(k + 1, sample(k)) for k in range(4)]
    samples[2] = (3, sample(2, **bad))
    kept, rejections = screen(samples)
    assert len(kept) == 3
    assert [r.line for r in rejections] == [3] and rejections[0].reason.startswith(reason)

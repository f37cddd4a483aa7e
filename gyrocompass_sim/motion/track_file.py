"""Track files to a screened Track: an NMEA 0183 log, a CSV, or GPX, chosen by the file's suffix.

- ``.nmea``, ``.log``, ``.txt``: one sentence a line (see :mod:`nmea_input`); blank lines
  and lines starting with ``#`` are skipped.
- ``.csv``: a header naming the columns ``time``, ``latitude_deg``, ``longitude_deg``,
  ``speed_kn``, ``course_deg`` and optionally ``heading_deg``; ``time`` is seconds since
  the Unix epoch or ISO 8601 with a zone (``2026-12-16T18:00:00Z``).
- ``.gpx``: ``trkpt`` elements with ``lat``, ``lon`` and ``<time>`` (UTC, as the GPX schema
  says, also where the ``Z`` is left out); the GPX 1.0 ``<speed>``
  (m/s) and ``<course>`` (deg) children, and ``<heading>`` (deg), are optional, in any
  namespace (so also a GPX 1.1 extension's). A point without speed or course, as phones and
  chart plotters write them, gets the velocity over ground of :func:`ground_velocity`: central
  differences of the positions about it.

A file that cannot be read, or one that is not of its format, raises TrackError naming
the file and the line. Sentences and samples that are merely unusable are rejected, each
with its line and reason (see :func:`screen`), and the rest are used.
"""

from __future__ import annotations

from dataclasses import dataclass
import datetime
import math
from pathlib import Path

import numpy as np

from gyrocompass_sim.motion import nmea_input
from gyrocompass_sim.motion.estimator import EstimatorConfig
from gyrocompass_sim.motion.samples import MotionSample, Track, TrackError
from gyrocompass_sim.physics.angles import wrap_2pi, wrap_pi
from gyrocompass_sim.physics.earth import EARTH
from gyrocompass_sim.sim.params import KNOT_MPS

NMEA_SUFFIXES = ('.nmea', '.log', '.txt')
# No ship makes 100 kn (the scripted mode's maximum speed); a faster sample or jump is refused.
MAX_SPEED_MPS = 100.0 * KNOT_MPS
# Below this speed the course over ground is noise (the estimator's default threshold).
MIN_COURSE_SPEED_MPS = EstimatorConfig().min_course_speed_mps


@dataclass(frozen=True)
class Rejection:
    """One input line that was not used, and why."""

    line: int
    reason: str


@dataclass(frozen=True)
class ReadTrack:
    """What a track file gave: the screened track and the rejected lines."""

    track: Track
    rejections: tuple

    def summary(self) -> list:
        """One line per reason: how many, and the first line it happened on."""
        by_reason = {}
        for r in self.rejections:
            key = r.reason.split(' (')[0]
            count, first = by_reason.get(key, (0, r.line))
            by_reason[key] = (count + 1, first)
        return [f'{self.track.source}: {n} line{"s" if n > 1 else ""} rejected ({reason}), first at line {first}'
                for reason, (n, first) in by_reason.items()]


def _lines(data: bytes, path: str, encoding: str):
    for number, raw in enumerate(data.splitlines(), start=1):
        try:
            yield number, raw.decode(encoding)
        except UnicodeDecodeError:
            raise TrackError(f'{path}:{number}: not text (undecodable bytes)') from None


def read_nmea_log(data: bytes, path: str) -> tuple:
    """(samples with their line numbers, rejections) of an NMEA 0183 log."""
    assembler = nmea_input.NmeaAssembler()
    samples, rejections, epoch_line = [], [], None
    for number, text in _lines(data, path, 'ascii'):
        text = text.strip()
        if not text or text.startswith('#'):
            continue
        if not text.startswith(('$', '!')):
            raise TrackError(f'{path}:{number}: not an NMEA 0183 sentence: {text[:40]!r}')
        try:
            sentence = nmea_input.parse(text)
            done = assembler.feed(sentence)
        except nmea_input.SentenceError as err:
            rejections.append(Rejection(number, str(err)))
            continue
        # A sample is numbered by the line of the timed sentence that opened its epoch.
        samples.extend((epoch_line, s) for s in done)
        if sentence.formatter in nmea_input.TIMED and (done or epoch_line is None):
            epoch_line = number
    samples.extend((epoch_line, s) for s in assembler.flush())
    return samples, rejections


def _csv_time_ns(text: str, zone_default: datetime.tzinfo | None = None) -> int:
    """ns since the Unix epoch of seconds or ISO 8601; a time without a zone takes ``zone_default``, or is refused."""
    try:
        return round(float(text) * 1e9)
    except ValueError:
        pass
    try:
        stamp = datetime.datetime.fromisoformat(text.replace('Z', '+00:00'))
    except ValueError:
        raise ValueError(f'time {text!r} is neither seconds nor ISO 8601') from None
    if stamp.tzinfo is None and zone_default is not None:
        stamp = stamp.replace(tzinfo=zone_default)
    if stamp.tzinfo is None:
        raise ValueError(f'time {text!r} has no time zone')
    since = stamp - datetime.datetime(1970, 1, 1, tzinfo=datetime.timezone.utc)
    return (since.days * 86_400 + since.seconds) * 1_000_000_000 + since.microseconds * 1000


CSV_COLUMNS = ('time', 'latitude_deg', 'longitude_deg', 'speed_kn', 'course_deg')


def read_csv(data: bytes, path: str) -> tuple:
    """(samples with their line numbers, rejections) of a CSV track."""
    lines = iter(_lines(data, path, 'utf-8'))
    header, number = None, 1
    for number, text in lines:  # noqa: B007 (number is the header's line after the loop)
        if text.strip() and not text.startswith('#'):
            header = [h.strip() for h in text.split(',')]
            break
    if header is None or any(c not in header for c in CSV_COLUMNS):
        raise TrackError(f'{path}:{number if header else 1}: the header must name the columns '
                         + ', '.join(CSV_COLUMNS) + ' (heading_deg optional)')
    col = {name: header.index(name) for name in header}
    samples = []
    for number, text in lines:
        if not text.strip() or text.startswith('#'):
            continue
        cells = [c.strip() for c in text.split(',')]
        if len(cells) != len(header):
            raise TrackError(f'{path}:{number}: {len(cells)} fields, the header has {len(header)}')
        try:
            stamp = _csv_time_ns(cells[col['time']])
            lat, lon, kn, course = (float(cells[col[c]]) for c in CSV_COLUMNS[1:])
            heading = float(cells[col['heading_deg']]) if 'heading_deg' in col and cells[col['heading_deg']] \
                else math.nan
        except ValueError as err:
            raise TrackError(f'{path}:{number}: {err}') from None
        samples.append((number, MotionSample(stamp, math.radians(lat), math.radians(lon), kn * KNOT_MPS,
                                             math.radians(course), math.radians(heading))))
    return samples, []


def read_gpx(data: bytes, path: str) -> tuple:
    """(samples with their line numbers, rejections) of a GPX track."""
    from xml.parsers import expat
    points, stack, point = [], [], None
    text_parts = []
    parser = expat.ParserCreate()

    def local(name: str) -> str:
        return name.rsplit(':', 1)[-1]

    def start(name, attrs):
        nonlocal point
        stack.append(local(name))
        text_parts.clear()
        if local(name) == 'trkpt':
            point = {'line': parser.CurrentLineNumber, 'lat': attrs.get('lat'), 'lon': attrs.get('lon')}

    def end(name):
        nonlocal point
        tag = stack.pop()
        if point is not None and tag in ('time', 'speed', 'course', 'heading'):
            point[tag] = ''.join(text_parts).strip()
        if tag == 'trkpt' and point is not None:
            points.append(_gpx_point(path, point))
            point = None
        text_parts.clear()

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = text_parts.append
    try:
        parser.Parse(data, True)
    except expat.ExpatError as err:
        raise TrackError(f'{path}:{err.lineno}: not well-formed XML ({expat.ErrorString(err.code)})') from None
    return _gpx_samples(points), []


def _gpx_point(path: str, point: dict) -> tuple:
    """(line, stamp_ns, lat, lon, speed, course, heading) of a trkpt, in ns, rad and m/s; NaN for a
    speed, course or heading it does not give."""
    line = point['line']
    missing = [k for k in ('lat', 'lon', 'time') if not point.get(k)]
    if missing:
        raise TrackError(f'{path}:{line}: trkpt without ' + ', '.join(missing))
    try:
        # GPX times are UTC by the schema (xsd:dateTime, "not local time"), with or without the Z.
        stamp = _csv_time_ns(point['time'], datetime.timezone.utc)
        lat, lon, speed, course, heading = (float(point[k]) if point.get(k) else math.nan
                                            for k in ('lat', 'lon', 'speed', 'course', 'heading'))
    except ValueError as err:
        raise TrackError(f'{path}:{line}: {err}') from None
    return line, stamp, math.radians(lat), math.radians(lon), speed, math.radians(course), math.radians(heading)


def _gpx_samples(points: list) -> list:
    """The numbered samples of the parsed trkpts, the velocity over ground derived where a point lacks it."""
    if not points:
        return []
    lines, stamps = [p[0] for p in points], np.array([p[1] for p in points], dtype=np.int64)
    lat, lon, speed, course, heading = (np.array([p[k] for p in points], dtype=float) for k in range(2, 7))
    derived_speed, derived_course = ground_velocity(stamps, lat, lon)
    speed = np.where(np.isnan(speed), derived_speed, speed)
    course = np.where(np.isnan(course), derived_course, course)
    return [(lines[i], MotionSample(int(stamps[i]), float(lat[i]), float(lon[i]), float(speed[i]),
                                    float(course[i]), float(heading[i]))) for i in range(len(points))]


def ground_velocity(stamp_ns, latitude_rad, longitude_rad, radius_m: float = EARTH.radius_m) -> tuple:
    """(speed m/s, course rad in [0, 2 pi)) over ground at each fix, from the fixes either side of it.

    The displacements d-, d+ from the fix before to this one and from this one to the next,
    in the local north-east plane of the fix (north R dlat, east R cos(lat) dlon, R the
    sphere's radius of physics.earth), give the velocity by the three-point central
    difference for uneven steps h-, h+:

        v = (h-^2 d+ + h+^2 d-) / (h- h+ (h- + h+)),

    exact on a quadratic path. Its error is h^2 |d3x/dt3| / 6 on a smooth path, at most
    |jump of the acceleration| h / 4 where the acceleration jumps between the neighbours
    (where a turn starts), and a rounding e of the positions adds up to e / h (2 e / h at
    the first and the last fix, which take the one-sided difference). Below
    MIN_COURSE_SPEED_MPS the course is NaN: there it is noise (the estimator's rule, and
    :func:`rejection` accepts it). A step that does not increase in time gives NaN.

    Args:
        stamp_ns: (n,) int, ns.
        latitude_rad, longitude_rad: (n,) rad.
        radius_m: the Earth's radius, m.

    Returns:
        (speed, course), each (n,).
    """
    t = (np.asarray(stamp_ns, dtype=np.int64) - int(stamp_ns[0])) * 1e-9
    lat = np.asarray(latitude_rad, dtype=float)
    lon = np.asarray(longitude_rad, dtype=float)
    n = t.size
    if n < 2:
        return np.full(n, math.nan), np.full(n, math.nan)
    i = np.arange(n)
    before, after = np.maximum(i - 1, 0), np.minimum(i + 1, n - 1)
    h_minus, h_plus = t - t[before], t[after] - t
    d_minus = _north_east(lat, lon, i, before, i, radius_m)
    d_plus = _north_east(lat, lon, i, i, after, radius_m)
    with np.errstate(divide='ignore', invalid='ignore'):
        central = (h_minus ** 2 * d_plus + h_plus ** 2 * d_minus) / (h_minus * h_plus * (h_minus + h_plus))
        v = np.where((h_minus > 0.0) & (h_plus > 0.0), central, math.nan)
        v[:, 0] = d_plus[:, 0] / h_plus[0] if h_plus[0] > 0.0 else math.nan
        v[:, -1] = d_minus[:, -1] / h_minus[-1] if h_minus[-1] > 0.0 else math.nan
    speed = np.hypot(v[0], v[1])
    course = np.where(speed >= MIN_COURSE_SPEED_MPS, wrap_2pi(np.arctan2(v[1], v[0])), math.nan)
    return speed, course


def _north_east(lat, lon, at, a, b, radius_m: float) -> np.ndarray:
    """(north, east) of fixes ``b`` from fixes ``a``, m, in the local plane of fixes ``at``; shape (2, n)."""
    return np.array((radius_m * (lat[b] - lat[a]), radius_m * np.cos(lat[at]) * wrap_pi(lon[b] - lon[a])))


def _distance_m(a: MotionSample, b: MotionSample) -> float:
    h = (math.sin((b.latitude_rad - a.latitude_rad) / 2) ** 2
         + math.cos(a.latitude_rad) * math.cos(b.latitude_rad) * math.sin((b.longitude_rad - a.longitude_rad) / 2) ** 2)
    return 2.0 * EARTH.radius_m * math.asin(min(1.0, math.sqrt(h)))


def rejection(sample: MotionSample, last: MotionSample | None) -> str | None:
    """Why no ship makes ``sample`` after the last kept sample ``last``, or None if it is usable.

    Rejected: a field that is NaN or inf (the heading may be NaN: none given; so may the
    course below MIN_COURSE_SPEED_MPS, where receivers leave it empty); a stamp that does
    not increase; a speed, or a jump from the last kept position, faster than
    MAX_SPEED_MPS; |latitude| > 90 deg.
    """
    s = sample
    course_ok = math.isfinite(s.course_rad) or (math.isnan(s.course_rad) and 0.0 <= s.speed_mps
                                                 < MIN_COURSE_SPEED_MPS)
    fields = (s.latitude_rad, s.longitude_rad, s.speed_mps)
    if not all(math.isfinite(v) for v in fields) or not course_ok or math.isinf(s.heading_rad):
        return 'a field is NaN or inf'
    if abs(s.latitude_rad) > math.pi / 2:
        return 'latitude beyond 90 deg'
    if s.speed_mps < 0.0 or s.speed_mps > MAX_SPEED_MPS:
        return f'speed {s.speed_mps / KNOT_MPS:.1f} kn (no ship makes it)'
    if last is not None and s.stamp_ns <= last.stamp_ns:
        return 'stamp not after the previous sample\'s (backwards or repeated)'
    if last is not None and _distance_m(last, s) > MAX_SPEED_MPS * (s.stamp_ns - last.stamp_ns) * 1e-9 + 50.0:
        return 'position jump (faster than 100 kn from the previous fix)'
    return None


def screen(numbered: list) -> tuple:
    """Keep the samples a ship can make (see :func:`rejection`); (kept samples, rejections), in input order."""
    kept: list = []
    rejections = []
    for line, s in numbered:
        reason = rejection(s, kept[-1] if kept else None)
        if reason is None:
            kept.append(s)
        else:
            rejections.append(Rejection(line, reason))
    return kept, rejections


def track_format(path) -> str:
    """'nmea', 'csv' or 'gpx', from the suffix; TrackError for any other."""
    suffix = Path(path).suffix.lower()
    if suffix in NMEA_SUFFIXES:
        return 'nmea'
    if suffix in ('.csv', '.gpx'):
        return suffix[1:]
    raise TrackError(f'{path}: unknown track format {suffix!r} (use .nmea/.log/.txt, .csv or .gpx)')


READERS = {'nmea': read_nmea_log, 'csv': read_csv, 'gpx': read_gpx}


def read_track(path) -> ReadTrack:
    """The screened track of a file; TrackError if it cannot be read or holds fewer than 2 usable samples."""
    fmt = track_format(path)
    try:
        data = Path(path).read_bytes()
    except OSError as err:
        raise TrackError(f'cannot read {path}: {err.strerror}') from None
    return parse_track(data, str(path), fmt)


def parse_track(data: bytes, path: str, fmt: str) -> ReadTrack:
    """The screened track of a file's bytes in format ``fmt`` ('nmea', 'csv', 'gpx'); ``path`` names it."""
    numbered, rejections = READERS[fmt](data, path)
    kept, screened = screen(numbered)
    rejections = tuple(sorted(rejections + screened, key=lambda r: r.line))
    if len(kept) < 2:
        raise TrackError(f'{path}: {len(kept)} usable motion samples; a track needs at least 2')
    track = Track.of(kept, source=path)
    return ReadTrack(track, rejections)


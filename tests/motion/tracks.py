"""Tracks for the tests: a scripted route sampled as measured motion, and written as NMEA, CSV and GPX."""

from __future__ import annotations

import datetime
import math

import numpy as np

from gyrocompass_sim.motion.samples import Track
from gyrocompass_sim.sim.params import KNOT_MPS
from gyrocompass_sim.sim.simulator import Simulator
from gyrocompass_sim.wire.nmea import checksum

EPOCH_NS = 1_797_379_200_000_000_000  # 2026-12-16 00:00:00 UTC


def scripted_track(scenario, rate_hz: float, epoch_ns: int = EPOCH_NS) -> Track:
    """The scripted motion of ``scenario`` at t = k / rate_hz (exact, from the simulator's ShipMotion fields).

    ``rate_hz`` must divide the scenario's publish rate.
    """
    every = round(scenario.publish_rate_hz / rate_hz)
    assert math.isclose(every * rate_hz, scenario.publish_rate_hz)
    fields = ('sequence', 'latitude_rad', 'longitude_rad', 'speed_mps', 'v_north_mps', 'v_east_mps',
              'true_heading_rad')
    parts = {f: [] for f in fields}
    for block in Simulator(scenario):
        keep = block.sequence % every == 0
        for f in fields:
            parts[f].append(getattr(block, f)[keep])
    cat = {f: np.concatenate(v) for f, v in parts.items()}
    stamp = epoch_ns + (cat['sequence'] // every).astype(np.int64) * round(1e9 / rate_hz)
    course = np.mod(np.arctan2(cat['v_east_mps'], cat['v_north_mps']), 2.0 * math.pi)
    return Track(stamp, cat['latitude_rad'], cat['longitude_rad'], cat['speed_mps'], course,
                 cat['true_heading_rad'], source='scripted')


def noisy(track: Track, seed: int, speed_kn: float = 0.05, course_deg: float = 0.2, position_m: float = 3.0,
          heading_deg: float = 0.0) -> Track:
    """``track`` with white Gaussian noise of the given standard deviations."""
    rng = np.random.default_rng(seed)
    n = len(track)
    r = 6_371_000.0
    return Track(track.stamp_ns,
                 track.latitude_rad + rng.normal(0.0, position_m / r, n),
                 track.longitude_rad + rng.normal(0.0, position_m / r, n) / np.cos(track.latitude_rad),
                 np.abs(track.speed_mps + rng.normal(0.0, speed_kn * KNOT_MPS, n)),
                 track.course_rad + rng.normal(0.0, math.radians(course_deg), n),
                 track.heading_rad + rng.normal(0.0, math.radians(heading_deg), n),
                 source='noisy')


def straight(n: int = 5, speed_kn: float = 10.0, course_deg: float = 0.0, latitude_deg: float = 45.0) -> Track:
    """n samples 1 s apart due ``course_deg`` at ``speed_kn`` from ``latitude_deg`` 10 E (flat-Earth steps)."""
    v = speed_kn * KNOT_MPS
    d = v * np.arange(n) / 6_371_000.0
    c = math.radians(course_deg)
    return Track(EPOCH_NS + np.arange(n, dtype=np.int64) * 1_000_000_000, math.radians(latitude_deg) + d * math.cos(c),
                 math.radians(10.0) + d * math.sin(c) / math.cos(math.radians(latitude_deg)), np.full(n, v),
                 np.full(n, c), np.full(n, c))


def _sentence(body: str) -> str:
    return f'${body}*{checksum(body)}'


def _utc(stamp_ns: int) -> datetime.datetime:
    return datetime.datetime(1970, 1, 1, tzinfo=datetime.timezone.utc) + datetime.timedelta(
        microseconds=stamp_ns // 1000)


def _lat(rad: float, decimals: int) -> tuple:
    d = math.degrees(abs(rad))
    return f'{int(d):02d}{(d - int(d)) * 60.0:0{decimals + 3}.{decimals}f}', 'N' if rad >= 0 else 'S'


def _lon(rad: float, decimals: int) -> tuple:
    d = math.degrees(abs(rad))
    return f'{int(d):03d}{(d - int(d)) * 60.0:0{decimals + 3}.{decimals}f}', 'E' if rad >= 0 else 'W'


def nmea_lines(track: Track, style: str = 'rmc', talker: str = 'GP', heading: str = 'HDT',
               receiver: bool = False) -> list:
    """The track as NMEA 0183 sentences: ``rmc`` (RMC + heading) or ``gga`` (GGA, VTG, ZDA + heading).

    Speeds and courses carry more decimals than a receiver gives, so that the track is
    exact; ``receiver`` gives a receiver's (minutes to 1e-5, 0.01 kn, 0.1 deg).
    """
    out = []
    fine = 5 if receiver else 9
    for s in track.samples():
        when = _utc(s.stamp_ns)
        hms = when.strftime('%H%M%S') + f'.{when.microsecond // 10000:02d}'
        lat, ns = _lat(s.latitude_rad, 5 if receiver else 8)
        lon, ew = _lon(s.longitude_rad, 5 if receiver else 8)
        kn = f'{s.speed_mps / KNOT_MPS:.{2 if receiver else 9}f}'
        cog = f'{math.degrees(s.course_rad) % 360.0:.{1 if receiver else 9}f}'
        if style == 'rmc':
            out.append(_sentence(f'{talker}RMC,{hms},A,{lat},{ns},{lon},{ew},{kn},{cog},{when:%d%m%y},,,A'))
        else:
            out.append(_sentence(f'{talker}GGA,{hms},{lat},{ns},{lon},{ew},1,08,0.9,10.0,M,45.0,M,,'))
            out.append(_sentence(f'{talker}VTG,{cog},T,,M,{kn},N,{float(kn) * 1.852:.{fine}f},K,A'))
            out.append(_sentence(f'{talker}ZDA,{hms},{when:%d},{when:%m},{when:%Y},00,00'))
        if math.isfinite(s.heading_rad) and heading:
            hdg = f'{math.degrees(s.heading_rad) % 360.0:.{1 if receiver else fine}f}'
            out.append(_sentence(f'HE{heading},{hdg},T' if heading == 'HDT' else f'HE{heading},{hdg},A'))
    return out


def write_nmea(track: Track, path, **kw) -> None:
    path.write_text('\n'.join(nmea_lines(track, **kw)) + '\n')


def write_csv(track: Track, path) -> None:
    rows = ['time,latitude_deg,longitude_deg,speed_kn,course_deg,heading_deg']
    for s in track.samples():
        rows.append(f'{s.stamp_ns / 1e9:.9f},{math.degrees(s.latitude_rad):.12f},{math.degrees(s.longitude_rad):.12f},'
                    f'{s.speed_mps / KNOT_MPS:.12f},{math.degrees(s.course_rad):.12f},'
                    f'{math.degrees(s.heading_rad):.12f}')
    path.write_text('\n'.join(rows) + '\n')


def write_gpx(track: Track, path, velocity: bool = True, decimals: int = 12) -> None:
    """The track as GPX 1.0; ``velocity`` False leaves out speed and course, as a phone does, and
    ``decimals`` rounds the positions (in degrees)."""
    points = []
    for s in track.samples():
        when = _utc(s.stamp_ns).strftime('%Y-%m-%dT%H:%M:%S.%fZ')
        lat, lon = math.degrees(s.latitude_rad), math.degrees(s.longitude_rad)
        over_ground = (f'<course>{math.degrees(s.course_rad):.12f}</course><speed>{s.speed_mps:.12f}</speed>'
                       if velocity else '')
        points.append(f'      <trkpt lat="{lat:.{decimals}f}" lon="{lon:.{decimals}f}">'
                      f'<time>{when}</time>{over_ground}</trkpt>')
    path.write_text('<?xml version="1.0" encoding="UTF-8"?>\n'
                    '<gpx version="1.0" creator="tests" xmlns="http://www.topografix.com/GPX/1/0">\n'
                    '  <trk><trkseg>\n' + '\n'.join(points) + '\n  </trkseg></trk>\n</gpx>\n')

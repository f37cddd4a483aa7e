"""``gyrocompass stability CONFIG.yaml [--json]``: the stability report of every segment of a scenario.

The same report ``stability_node`` publishes (gyrocompass_sim.stability.report), for
every segment of the scenario in the parameter file, at the segment's first instant:
the frozen-time verdict (Koshlyakov (1962), eqs. (2.2)-(2.3): |Omega| < nu at every instant)
and, on a turn, the periodic one (Floquet multipliers of the monodromy over one
period; the averaged exponents of (4.4)-(4.6)). The measured fields are NaN: there is
no signal offline.

Exit status: 0 if every segment is stable, 1 if one is not (unstable or only neutral),
2 on bad input (one line on stderr).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

_PROG = 'gyrocompass stability'


def register(subparsers) -> None:
    """Add the ``stability`` subcommand to the ``gyrocompass`` command line."""
    parser = subparsers.add_parser(
        'stability', help='frozen-time and Floquet stability of every segment of a scenario',
        description='Frozen-time (Hurwitz, Koshlyakov (1962), eqs. (2.2)-(2.3)) and periodic (Floquet, averaged '
                    '(4.4)-(4.6)) stability of the gyrohorizon-compass on every segment of a scenario.',
        epilog='Exit status: 0 = every segment stable, 1 = a segment is not, 2 = bad input.')
    parser.add_argument('config', metavar='CONFIG.yaml', help="a parameter file (the gyrocompass_node's)")
    parser.add_argument('--json', action='store_true',
                        help='print {"segments": [...]}, one object per segment keyed by the field names of '
                             'gyrocompass_msgs/msg/StabilityReport (NaN and infinity as null)')
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the reports; the exit status as in the module docstring."""
    from gyrocompass_sim.sim.params import ConfigError
    from gyrocompass_sim.sim.scenario import load_scenario
    from gyrocompass_sim.stability.report import scenario_reports

    try:
        scenario = load_scenario(args.config)
        source = scenario.parameter_dict['motion.source']
        if source != 'scripted':
            raise ConfigError(f'{args.config}: motion.source is {source!r}: the segments of measured motion '
                              'are known only once it is followed (gyrocompass run --track, then plot)')
        reports = scenario_reports(scenario)
    except (ConfigError, ValueError) as err:
        print(f'{_PROG}: error: {str(err).splitlines()[0] if str(err) else type(err).__name__}', file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps({'segments': [r.to_json() for r in reports]}, indent=2, allow_nan=False))
    else:
        print(format_table(scenario, reports))
    return 0 if all(r.stable for r in reports) else 1


def _num(x: float, fmt: str) -> str:
    if isinstance(x, float) and math.isnan(x):
        return '-'
    if isinstance(x, float) and math.isinf(x):
        return 'inf'
    return format(x, fmt)


COLUMNS = (
    ('seg', '>3'), ('kind', '<10'), ('start_s', '>9'), ('dur_s', '>8'), ('max|W|/nu', '>9'),
    ('margin/nu', '>9'), ('frozen', '>8'), ('T_s', '>8'), ('max|rho|', '>10'), ('Re_k_1/s', '>11'),
    ('avg_Re_1/s', '>11'), ('avg_err', '>9'), ('verdict', '>9'), ('tau_s', '>8'), ('period_s', '>8'),
)


def format_table(scenario, reports) -> str:
    """One row per segment; ``-`` where a field does not apply. Rates in 1/s, times in s.

    The columns are Koshlyakov (1962), eqs. (2.2)-(2.3) at frozen time and the Floquet
    exponents of (1.7) on a turn, beside the averaged ones of (4.4)-(4.6).
    """
    header = ' '.join(format(name, spec) for name, spec in COLUMNS)
    lines = [header, '-' * len(header)]
    for planned, r in zip(scenario.route.planned, reports):
        slowest_re = max(r.floquet_exponents_real) if r.periodic else math.nan
        avg_re = max(r.averaged_exponents_real) if r.periodic else math.nan
        rho = max(r.floquet_multipliers_abs) if r.periodic else math.nan
        cells = (
            str(r.segment_index), r.segment_kind, _num(planned.start_time_s, '.0f'),
            _num(float(planned.segment.duration_s), '.0f'), _num(r.max_omega_ratio, '.4f'),
            _num(r.margin / r.schuler_frequency, '.4f'), r.frozen_verdict, _num(r.period_s, '.1f'),
            _num(rho, '.6f'), _num(slowest_re, '.4e'), _num(avg_re, '.4e'), _num(r.averaging_error, '.1e'),
            r.verdict, _num(1.0 / r.predicted_decay_rate if r.predicted_decay_rate > 0.0 else math.inf, '.0f'),
            _num(r.predicted_period_s, '.0f'),
        )
        lines.append(' '.join(format(c, spec) for c, (_, spec) in zip(cells, COLUMNS)))
    lines.append('')
    lines.append(f'model {scenario.model}; nu = {scenario.earth.schuler_frequency_rad_s:.6e} rad/s; '
                 f'b1 = {scenario.gyro.damping.b1_per_s:g} 1/s, b2 = {scenario.gyro.damping.b2_per_s:g} 1/s')
    lines.append('frozen: Hurwitz verdict of (2.2) at every instant of the segment (a turn: over min(duration, T)); '
                 'verdict: Floquet on a turn, frozen elsewhere.')
    lines.append('Re_k: largest real part of the Floquet exponents; avg: that predicted by averaging (4.4)-(4.6) '
                 'with the mean Omega; tau_s, period_s: predicted decay time and period of the slowest mode.')
    return '\n'.join(lines)

"""The figure of one simulated run, built from arrays.

Panels, each where its data is there:

- the heading error (indicated - true) with the speed deviation alpha* of Koshlyakov (1962),
  eq. (1.5), and the predicted decay envelope alpha*(t) +- A(t): A(t0) is the free-oscillation
  amplitude of the first sample, and A decays at each segment's slowest rate (the roots of
  (2.2), or the Floquet exponents on a turn); for the nonlinear model the predicted swing
  +-alpha0 of the slow motion (Bashirov (1983), sec. 5) instead, as that model has no damping;
- the manoeuvre timeline: the segments shaded by kind, heading and speed (when the ship moves);
- the tilts beta, gamma of the sensitive element;
- on turns, the Floquet multipliers against the unit circle (Koshlyakov (1962), eq. (1.7));
- for the nonlinear model, the phase portrait (phi1, n) over the level curves of the first
  integral (4.8), as in Bashirov's Fig. 3, and the path of the spin axis on the unit sphere,
  as in Figs. 4-6.

matplotlib through :class:`matplotlib.figure.Figure` and the Agg canvas only, no pyplot (no
global state, no display). No ROS: :mod:`gyrocompass_sim.commands.plot` reads the bags.
SI units and radians in the data; degrees, arcminutes, knots and minutes only on the axes.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import textwrap
from typing import TYPE_CHECKING

import numpy as np

from gyrocompass_sim.sim.params import KNOT_MPS
from gyrocompass_sim.physics.angles import wrap_pi
from gyrocompass_sim.physics.motion import SegmentKind

if TYPE_CHECKING:  # physics.bashirov_periods imports numba: only where a nonlinear run is drawn
    from gyrocompass_sim.physics.bashirov_periods import SlowOrbit

ARCMIN_PER_RAD = 60.0 * 180.0 / math.pi
NONLINEAR_MODELS = ('bashirov', 'bashirov_averaged')
KIND_COLOURS = {SegmentKind.TURN: '#f4a582', SegmentKind.ACCELERATE: '#92c5de'}
FIGURE_WIDTH_IN = 14.0
DPI = 100

# Panel titles: tests and the command's summary refer to the panels by these names.
HEADING_PANEL = 'heading error'
TIMELINE_PANEL = 'manoeuvres'
TILT_PANEL = 'tilts'
FLOQUET_PANEL = 'Floquet multipliers'
STABILITY_TABLE_PANEL = 'stability table'
PHASE_PANEL = 'phase portrait'
SPHERE_PANEL = 'spin axis on the sphere'
# The unit of the rate of turn is the one of the turns' labels (+1°/s).
RATE_OF_TURN_LABEL = 'rate of turn (deg/s)'


# --------------------------------------------------------------------------------------
# The data of a figure.
# --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class StateSeries:
    """``/gyrocompass/state`` as arrays of shape (n,), in time order.

    Attributes:
        model: ``koshlyakov``, ``bashirov`` or ``bashirov_averaged``.
        t_s: simulation time since the start of the run, s.
        heading_error_rad: indicated - true heading, rad.
        speed_deviation_rad: alpha*, rad (0 or NaN where the model has none).
        alpha_rad: the sensitive element's azimuth (koshlyakov: from its equilibrium;
            bashirov: of the spin axis from the meridian, positive east), rad.
        beta_rad, gamma_rad: tilts (bashirov: beta is the spin axis's elevation), rad.
        amplitude_rad: the free-oscillation amplitude in azimuth
            (:func:`gyrocompass_sim.physics.koshlyakov.free_oscillation_amplitude_rad`), rad; NaN
            where the model has none.
        correction_rad: the correction the compass's corrector applied, rad (None: unknown).
        residual_error_rad: corrected - true heading, rad, what the outputs carry (None: unknown).
    """

    model: str
    t_s: np.ndarray
    heading_error_rad: np.ndarray
    speed_deviation_rad: np.ndarray
    alpha_rad: np.ndarray
    beta_rad: np.ndarray
    gamma_rad: np.ndarray
    amplitude_rad: np.ndarray
    correction_rad: np.ndarray | None = None
    residual_error_rad: np.ndarray | None = None


@dataclass(frozen=True)
class MotionSeries:
    """``/ship/motion`` as arrays of shape (n,), in time order: t_s (s, since the start of
    the run), heading_rad (true, clockwise from north), speed_mps, rate_of_turn_rad_s
    (positive to starboard; None: not read)."""

    t_s: np.ndarray
    heading_rad: np.ndarray
    speed_mps: np.ndarray
    rate_of_turn_rad_s: np.ndarray | None = None


@dataclass(frozen=True)
class SegmentSpan:
    """One manoeuvre segment as far as the run saw it: [start_s, end_s) in run time, s."""

    index: int
    kind: str
    start_s: float
    end_s: float
    rate_of_turn_rad_s: float = 0.0
    start_speed_mps: float = 0.0
    end_speed_mps: float = 0.0


@dataclass(frozen=True)
class SegmentStability:
    """What the stability analysis predicts for one segment (StabilityReport.msg's fields).

    Attributes:
        index: the segment's index.
        decay_rate_per_s: the slowest decay rate, 1/s (``predicted_decay_rate``).
        verdict: ``stable``, ``neutral`` or ``unstable``.
        period_s: T of a turn, s; NaN otherwise.
        multipliers: the Floquet multipliers of a turn, complex; () otherwise.
        averaged_multipliers: exp(k T) of the exponents k that averaging predicts.
    """

    index: int
    decay_rate_per_s: float
    verdict: str
    period_s: float = math.nan
    multipliers: tuple = ()
    averaged_multipliers: tuple = ()

    @classmethod
    def from_report(cls, report) -> 'SegmentStability':
        """From a :class:`gyrocompass_sim.stability.report.StabilityReport` (or a
        StabilityReport message): multipliers rho = exp(k T) from the exponents k, exactly
        as the analysis forms them (Floquet exponents are log(rho) / T of the monodromy of
        Koshlyakov (1962), eq. (1.7), over the turn's period T)."""
        verdict = getattr(report, 'verdict', None) or ('stable' if report.stable else 'unstable')
        if not report.periodic:
            return cls(int(report.segment_index), float(report.predicted_decay_rate), verdict)
        period = float(report.period_s)

        def rho(real, imag):
            return tuple(complex(np.exp(complex(re, im) * period)) for re, im in zip(real, imag))

        return cls(int(report.segment_index), float(report.predicted_decay_rate), verdict, period,
                   rho(report.floquet_exponents_real, report.floquet_exponents_imag),
                   rho(report.averaged_exponents_real, report.averaged_exponents_imag))


@dataclass(frozen=True)
class SlowMotionField:
    """The level curves of Bashirov (1983), eq. (4.8) about its equilibria (nutation left out),
    as the phase portrait draws them.

    Attributes:
        orbit: a :class:`gyrocompass_sim.physics.bashirov_periods.SlowOrbit`, which computes
            the levels (``depth_at``, ``separatrix_depth``, ``has_saddle``, R+ and n+-).
        predicted_swing_rad: the azimuth amplitude alpha0 of the recorded orbit (pi if it
            rotates; NaN if unknown).
    """

    orbit: SlowOrbit
    predicted_swing_rad: float = math.nan

    @classmethod
    def from_orbit(cls, orbit: SlowOrbit, predicted_swing_rad: float = math.nan) -> 'SlowMotionField':
        """From a :class:`gyrocompass_sim.physics.bashirov_periods.SlowOrbit`."""
        return cls(orbit, predicted_swing_rad)


@dataclass(frozen=True)
class RunFigureData:
    """Everything the figure shows. ``title`` names the run (bag, configuration hash, or the
    track it followed); ``subtitle`` the scenario's key parameters; ``notes`` what could not be
    drawn and why; ``track`` the name of the track file a followed run was made from ('' for a
    scripted run), whose measured rate of turn the manoeuvre timeline then draws."""

    title: str
    subtitle: str
    state: StateSeries
    motion: MotionSeries | None = None
    spans: tuple = ()
    stability: tuple = ()
    slow_motion: SlowMotionField | None = None
    notes: tuple = ()
    track: str = ''

    @property
    def nonlinear(self) -> bool:
        return self.state.model in NONLINEAR_MODELS and bool(np.isfinite(self.state.beta_rad).any())

    @property
    def ship_moves(self) -> bool:
        if self.motion is None or not self.motion.t_s.size:
            return False
        return len(self.spans) > 1 or bool(np.nanmax(self.motion.speed_mps) > 0.0)

    @property
    def turns_with_multipliers(self) -> tuple:
        return tuple(s for s in self.stability if s.multipliers)


# --------------------------------------------------------------------------------------
# Computations on the arrays.
# --------------------------------------------------------------------------------------

def segment_spans(t_s, segment_index, segment_kind, speed_mps=None, rate_of_turn_rad_s=None) -> tuple:
    """The segments seen on the motion stream: runs of equal ``segment_index``.

    A segment ends where the next one starts (its first sample, which gives its end speed);
    the last one at the last sample, and one that starts there is left out. Its rate of turn
    is the mean over its samples (a scripted turn's one rate; for a measured turn the rate
    whose product with the length is the turn's change of heading). Arrays of shape (n,), in
    time order; ``segment_kind`` a sequence of str.
    """
    t = np.asarray(t_s, dtype=float)
    index = np.asarray(segment_index)
    if not t.size:
        return ()
    starts = np.concatenate(([0], np.flatnonzero(np.diff(index) != 0) + 1))
    ends = np.concatenate((starts[1:], [t.size]))
    spans = []
    for i, j in zip(starts, ends):
        last = min(j, t.size - 1)     # the next segment's first sample: where this one ended
        if t[last] <= t[i]:
            continue                  # a segment that only starts at the last sample
        # The mean over the segment: a measured turn's rate still rises where the segment starts,
        # and the mean times the length is the segment's change of heading, as its label says.
        rate = float(np.mean(rate_of_turn_rad_s[i:j])) if rate_of_turn_rad_s is not None else 0.0
        v0 = float(speed_mps[i]) if speed_mps is not None else 0.0
        v1 = float(speed_mps[last]) if speed_mps is not None else 0.0
        spans.append(SegmentSpan(int(index[i]), str(segment_kind[i]), float(t[i]), float(t[last]), rate, v0, v1))
    return tuple(spans)


def predicted_amplitude_rad(t_s, t0_s: float, amplitude0_rad: float, spans, stability) -> np.ndarray:
    """A(t) = A0 exp(-int_{t0}^{t} lambda(s) ds), rad, at times ``t_s`` (shape (n,)).

    lambda is each segment's slowest decay rate (piecewise constant over ``spans``, matched
    to ``stability`` by segment index): the roots of Koshlyakov (1962), eq. (2.2), or the
    Floquet exponents on a turn. NaN before t0, and from the first segment without a rate on.
    """
    t = np.asarray(t_s, dtype=float)
    rates = {s.index: s.decay_rate_per_s for s in stability}
    out = np.full(t.shape, math.nan)
    exponent = 0.0     # int lambda dt from t0 to the start of the span in hand
    for span in spans:
        if span.end_s <= t0_s:
            continue
        rate = rates.get(span.index, math.nan)
        if not math.isfinite(rate):
            break
        lo = max(span.start_s, t0_s)
        inside = (t >= lo) & (t <= span.end_s)
        out[inside] = amplitude0_rad * np.exp(-(exponent + rate * (t[inside] - lo)))
        exponent += rate * (span.end_s - lo)
    return out




def break_wraps(x, jump: float):
    """x as float with NaN put where consecutive values jump by more than ``jump``, so that
    a line plot of a wrapped angle is not drawn across the wrap."""
    x = np.asarray(x, dtype=float).copy()
    if x.size > 1:
        x[1:][np.abs(np.diff(x)) > jump] = math.nan
    return x


def time_scale(duration_s: float) -> tuple[float, str]:
    """(seconds per unit, unit) for the time axis: minutes up to 3 h, hours beyond."""
    return (60.0, 'min') if duration_s <= 3.0 * 3600.0 else (3600.0, 'h')


def angle_scale(max_abs_rad: float) -> tuple[float, str]:
    """(units per rad, unit): arcminutes below 1 deg, degrees from there."""
    if math.isfinite(max_abs_rad) and max_abs_rad < math.radians(1.0):
        return ARCMIN_PER_RAD, 'arcmin'
    return math.degrees(1.0), 'deg'


# --------------------------------------------------------------------------------------
# Titles.
# --------------------------------------------------------------------------------------

def format_duration(seconds: float) -> str:
    """90 s, 3 min, 2.5 h."""
    if not math.isfinite(seconds):
        return 'open-ended'
    if seconds < 120.0:
        return f'{seconds:.0f} s'
    if seconds < 2.0 * 3600.0:
        return f'{seconds / 60.0:.3g} min'
    return f'{seconds / 3600.0:.3g} h'


def _latitude(lat_rad: float) -> str:
    deg = math.degrees(lat_rad)
    return f'{abs(deg):.1f}°{"N" if deg >= 0.0 else "S"}'


def describe_manoeuvres(spans) -> str:
    """'cruise 60 min → turn +1°/s 3 min (+180°) → ...'; the open-ended end left out."""
    parts = []
    for s in spans:
        length = s.end_s - s.start_s
        if s.kind == SegmentKind.TURN:
            rate = math.degrees(s.rate_of_turn_rad_s)
            parts.append(f'turn {rate:+.3g}°/s {format_duration(length)} ({rate * length:+.0f}°)')
        elif s.kind == SegmentKind.ACCELERATE:
            parts.append(f'accelerate {s.start_speed_mps / KNOT_MPS:.3g} → '
                         f'{s.end_speed_mps / KNOT_MPS:.3g} kn in {format_duration(length)}')
        else:
            parts.append(f'{s.kind} {format_duration(length)}')
    return ' → '.join(parts)


def describe_scenario(scenario, name: str, config_hash: str, shown_spans=()) -> tuple[str, str]:
    """(title, subtitle) naming a run of a :class:`gyrocompass_sim.sim.scenario.Scenario`:
    the bag's name and configuration hash; the model, start, damping, initial error and
    the manoeuvres (those of ``shown_spans``, the segments the recording reached)."""
    title = f'{name} — configuration {config_hash[:12]}'
    start = scenario.start
    gyro = scenario.gyro
    if scenario.model in NONLINEAR_MODELS:
        values = scenario.parameter_dict
        gyro_parameters = scenario.nonlinear.parameters
        h = gyro_parameters.angular_momentum
        g_nm = gyro_parameters.pendulosity(scenario.earth)
        parts = [f'model {scenario.model}', f'fixed base at {_latitude(start.latitude_rad)}',
                 f'h = {h:.3g} kg m²/s, G = {g_nm:.3g} N m',
                 f'start: azimuth {math.degrees(gyro.initial_alpha_rad):+.3g}°, '
                 f'elevation {math.degrees(gyro.initial_beta_rad):+.3g}°',
                 f'nutation {values.get("bashirov.nutation", "?")}']
        return title, ' · '.join(parts)
    b1, b2 = gyro.damping.b1_per_s, gyro.damping.b2_per_s
    damping = f'b1 = b2 = {b1:.3g} 1/s' if b1 == b2 else f'b1 = {b1:.3g}, b2 = {b2:.3g} 1/s'
    speed_kn = start.speed_mps / KNOT_MPS
    where = (f'{_latitude(start.latitude_rad)}, heading {math.degrees(start.heading_rad):.0f}°, '
             f'{speed_kn:.3g} kn' if speed_kn > 0.0 else f'moored at {_latitude(start.latitude_rad)}')
    parts = [f'model {scenario.model}', where, damping,
             f'initial azimuth error {math.degrees(gyro.initial_alpha_rad):+.3g}°']
    if not scenario.segments or not shown_spans:
        return title, ' · '.join(parts + ['no manoeuvres'])
    manoeuvres = describe_manoeuvres(shown_spans)
    if shown_spans[-1].end_s < scenario.route.maneuvers_duration_s:
        manoeuvres += ' … (the recording ends here)'
    return title, ' · '.join(parts) + '\nmanoeuvres: ' + manoeuvres


def describe_trace(state: StateSeries, motion: MotionSeries | None, spans, name: str,
                   latitude_rad: float, track: str = '') -> tuple[str, str]:
    """(title, subtitle) of a run from the streams alone: one whose bag holds no configuration,
    or one that followed the track file ``track`` (the title names it)."""
    title = f'{name} — track {track}' if track else f'{name} — no configuration recorded'
    parts = [f'model {state.model}', f'start at {_latitude(latitude_rad)}']
    if motion is not None and motion.t_s.size:
        parts.append(f'{motion.speed_mps[0] / KNOT_MPS:.3g} kn, heading {math.degrees(motion.heading_rad[0]):.0f}°')
    subtitle = ' · '.join(parts)
    if len(spans) > 1:
        subtitle += '\nmanoeuvres: ' + describe_manoeuvres(spans)
    return title, subtitle


# --------------------------------------------------------------------------------------
# The figure.
# --------------------------------------------------------------------------------------

def panel_names(data: RunFigureData) -> list[str]:
    """The panels :func:`build_figure` draws for ``data``, in order."""
    names = [HEADING_PANEL]
    if data.ship_moves:
        names.append(TIMELINE_PANEL)
    names.append(TILT_PANEL)
    if data.turns_with_multipliers:
        names += [FLOQUET_PANEL, STABILITY_TABLE_PANEL]
    if data.nonlinear:
        names += [PHASE_PANEL, SPHERE_PANEL]
    return names


def build_figure(data: RunFigureData):
    """The multi-panel figure of a run (see the module docstring), on an Agg canvas.

    Returns a :class:`matplotlib.figure.Figure`; each panel's axes has ``label`` set to
    its name in :func:`panel_names`.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    names = panel_names(data)
    time_panels = [n for n in names if n in (HEADING_PANEL, TIMELINE_PANEL, TILT_PANEL)]
    extra = [n for n in names if n not in time_panels]
    heights = {HEADING_PANEL: 3.4, TIMELINE_PANEL: 2.3, TILT_PANEL: 2.3}
    rows = [heights[n] for n in time_panels] + ([5.0] if extra else [])
    fig = Figure(figsize=(FIGURE_WIDTH_IN, sum(rows) + 1.2), dpi=DPI, layout='constrained')
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(len(rows), 1, height_ratios=rows)
    subtitle = data.subtitle + ''.join(f'\nnote: {note}' for note in data.notes)
    fig.suptitle(data.title + '\n' + _wrap(subtitle), fontsize=12)

    t = data.state.t_s
    duration = float(t[-1] - min(t[0], 0.0)) if t.size else 0.0
    scale = time_scale(duration)
    first = None
    for row, name in enumerate(time_panels):
        ax = fig.add_subplot(grid[row], sharex=first, label=name)
        first = first or ax
        {HEADING_PANEL: _heading_panel, TIMELINE_PANEL: _timeline_panel,
         TILT_PANEL: _tilt_panel}[name](ax, data, scale)
        _mark_segments(ax, data.spans, scale)
        ax.grid(True, alpha=0.3)
        if row < len(time_panels) - 1:
            ax.tick_params(labelbottom=False)
        else:
            ax.set_xlabel(f'time since switch-on ({scale[1]})')
    if t.size:
        first.set_xlim(t[0] / scale[0], t[-1] / scale[0])
    if extra:
        _extra_row(fig, grid[len(time_panels)], extra, data)
    return fig


def write_figure(fig, path) -> None:
    """Save ``fig`` (its format from the file's suffix); OSError if it cannot be written."""
    fig.savefig(path, dpi=DPI)


def _wrap(text: str, width: int = 150) -> str:
    return '\n'.join(textwrap.fill(line, width) for line in text.splitlines())


def _mark_segments(ax, spans, scale) -> None:
    for span in spans:
        colour = KIND_COLOURS.get(span.kind)
        if colour is not None:
            ax.axvspan(span.start_s / scale[0], span.end_s / scale[0], color=colour, alpha=0.35, lw=0,
                       zorder=0)


def _heading_panel(ax, data: RunFigureData, scale) -> None:
    state = data.state
    t = state.t_s / scale[0]
    ax.plot(t, np.degrees(state.heading_error_rad), color='C0', lw=1.2,
            label='raw error = indicated − true')
    alpha_star = np.degrees(state.speed_deviation_rad)
    has_alpha_star = bool(np.isfinite(alpha_star).any() and np.nanmax(np.abs(alpha_star)) > 0.0)
    if has_alpha_star:
        ax.plot(t, alpha_star, color='C1', lw=1.4, ls='--', label='α*: speed deviation, Koshlyakov (1.5)')
    centre = np.where(np.isfinite(alpha_star), alpha_star, 0.0)
    title = 'Heading error'
    corrected = state.correction_rad is not None and bool(np.any(state.correction_rad != 0.0))
    if corrected:
        ax.plot(t, np.degrees(state.correction_rad), color='C2', lw=1.4, ls=':', gid='correction',
                label="applied correction (the corrector's α*)")
        ax.plot(t, np.degrees(state.residual_error_rad), color='C3', lw=1.2, gid='residual',
                label='residual = corrected − true (the outputs)')
        title = 'Raw heading error, applied correction, residual'
    if data.nonlinear:
        swing = data.slow_motion.predicted_swing_rad if data.slow_motion else math.nan
        if math.isfinite(swing) and swing < math.pi:
            for sign in (1.0, -1.0):
                ax.axhline(sign * math.degrees(swing), color='0.3', lw=1.0, ls=':',
                           label=(f'predicted swing ±{math.degrees(swing):.3g}° (Bashirov (4.8), '
                                  'no damping)') if sign > 0 else None)
        title += ' of the nonlinear model (heading error = −α, the spin axis\'s azimuth)'
    else:
        envelope = _envelope(data)
        if envelope is not None:
            amplitude, label = envelope
            lower, upper = centre - np.degrees(amplitude), centre + np.degrees(amplitude)
            ax.fill_between(t, lower, upper, color='0.5', alpha=0.18, lw=0, label=label)
            ax.plot(t, upper, color='0.35', lw=0.8, gid='envelope upper')
            ax.plot(t, lower, color='0.35', lw=0.8, gid='envelope lower')
        title += ', speed deviation α* and the predicted decay envelope' if has_alpha_star else \
            ' and the predicted decay envelope'
    ax.set_title(title, loc='left', fontsize=11)
    ax.set_ylabel('heading error (deg)')
    ax.legend(loc='upper right', fontsize=9, framealpha=0.85)


def _envelope(data: RunFigureData):
    """(A(t) rad, legend label), or None when there is no amplitude or no decay rate."""
    state = data.state
    if not state.t_s.size or not data.stability or not data.spans:
        return None
    a0 = float(state.amplitude_rad[0])
    if not math.isfinite(a0):
        return None
    amplitude = predicted_amplitude_rad(state.t_s, float(state.t_s[0]), a0, data.spans, data.stability)
    if not np.isfinite(amplitude).any():
        return None
    shown = {s.index for s in data.spans}
    taus = [1.0 / s.decay_rate_per_s / 60.0 for s in data.stability
            if s.index in shown and s.decay_rate_per_s > 0.0]
    if not taus:
        tau = 'no decay'
    elif max(taus) - min(taus) <= 0.02 * max(taus):
        tau = f'τ = {np.mean(taus):.3g} min'
    else:
        tau = f'τ = {min(taus):.3g}–{max(taus):.3g} min by segment'
    return amplitude, f'α* ± A₀·exp(−t/τ), A₀ = {math.degrees(a0):.3g}°, {tau} (slowest root of (2.2) / Floquet)'


def _timeline_panel(ax, data: RunFigureData, scale) -> None:
    from matplotlib.patches import Patch

    motion = data.motion
    t = motion.t_s / scale[0]
    heading = break_wraps(np.degrees(motion.heading_rad), 180.0)
    lines = ax.plot(t, heading, color='C0', lw=1.3, label='true heading (deg)')
    ax.set_ylim(-5.0, 365.0)
    ax.set_yticks((0, 90, 180, 270, 360))
    ax.set_ylabel('true heading (deg)')
    speed_ax = ax.twinx()
    lines += speed_ax.plot(t, motion.speed_mps / KNOT_MPS, color='C2', lw=1.3, label='speed (kn)')
    speed_ax.set_ylabel('speed over ground (kn)')
    top = float(np.nanmax(motion.speed_mps)) / KNOT_MPS
    speed_ax.set_ylim(0.0, max(1.0, 1.15 * top))
    rate = motion.rate_of_turn_rad_s
    if data.track and rate is not None and np.isfinite(rate).any():
        # A track's turns are where its measured rate is, not scripted segments: draw the rate.
        rate_ax = ax.twinx()
        rate_ax.spines['right'].set_position(('axes', 1.06))
        rate_dps = np.degrees(rate)
        lines += rate_ax.plot(t, rate_dps, color='C4', lw=1.0, label=f'{RATE_OF_TURN_LABEL}, + starboard')
        rate_ax.set_ylabel(RATE_OF_TURN_LABEL)
        peak = max(float(np.nanmax(np.abs(rate_dps))), 0.01)
        rate_ax.set_ylim(-1.15 * peak, 1.15 * peak)
    kinds = [k for k in KIND_COLOURS if any(s.kind == k for s in data.spans)]
    handles = lines + [Patch(color=KIND_COLOURS[k], alpha=0.5, label=f'{k} segment') for k in kinds]
    ax.legend(handles=handles, loc='upper right', fontsize=9, framealpha=0.85)
    ax.set_title('Manoeuvres: segments by kind, true heading and speed', loc='left', fontsize=11)
    x0, x1 = t[0], t[-1]
    for span in data.spans:
        if span.kind == SegmentKind.CRUISE:
            continue
        centre = 0.5 * (max(span.start_s, motion.t_s[0]) + min(span.end_s, motion.t_s[-1])) / scale[0]
        text = (f'{math.degrees(span.rate_of_turn_rad_s):+.3g}°/s' if span.kind == SegmentKind.TURN
                else f'{span.start_speed_mps / KNOT_MPS:.3g}→{span.end_speed_mps / KNOT_MPS:.3g} kn')
        if x0 <= centre <= x1:
            ax.annotate(f'{span.index}: {span.kind} {text}', (centre, 1.0), xycoords=('data', 'axes fraction'),
                        xytext=(0, -3), textcoords='offset points', ha='center', va='top', fontsize=8.5,
                        bbox=dict(boxstyle='round,pad=0.2', fc='white', ec=KIND_COLOURS[span.kind], alpha=0.9))


def _tilt_panel(ax, data: RunFigureData, scale) -> None:
    state = data.state
    t = state.t_s / scale[0]
    series = [(state.beta_rad, 'β' + (': elevation of the spin axis' if data.nonlinear else ': about the east axis')),
              (state.gamma_rad, 'γ: about the north axis')]
    series = [(x, label) for x, label in series if np.isfinite(x).any()]
    peak = max((float(np.nanmax(np.abs(x))) for x, _ in series), default=0.0)
    factor, unit = angle_scale(peak)
    for k, (x, label) in enumerate(series):
        ax.plot(t, factor * x, color=f'C{3 + k}', lw=1.2, label=label)
    ax.set_ylabel(f'{"elevation" if data.nonlinear else "tilt"} ({unit})')
    ax.set_title('Tilts of the sensitive element' if not data.nonlinear
                 else 'Elevation of the spin axis above the horizon', loc='left', fontsize=11)
    if series:
        ax.legend(loc='upper right', fontsize=9, framealpha=0.85)


def _extra_row(fig, cell, names, data: RunFigureData) -> None:
    sub = cell.subgridspec(1, len(names), width_ratios=[1.6 if n == STABILITY_TABLE_PANEL else 1.0
                                                          for n in names])
    for k, name in enumerate(names):
        ax = fig.add_subplot(sub[0, k], label=name)
        {FLOQUET_PANEL: _floquet_panel, STABILITY_TABLE_PANEL: _stability_table_panel,
         PHASE_PANEL: _phase_panel, SPHERE_PANEL: _sphere_panel}[name](ax, data)


def _span_label(span: SegmentSpan | None, index: int) -> str:
    if span is None or span.kind != SegmentKind.TURN:
        return f'segment {index}'
    return f'segment {index}: turn {math.degrees(span.rate_of_turn_rad_s):+.3g}°/s'


def _floquet_panel(ax, data: RunFigureData) -> None:
    spans = {s.index: s for s in data.spans}
    theta = np.linspace(0.0, 2.0 * math.pi, 721)
    ax.plot(np.cos(theta), np.sin(theta), color='k', lw=1.0, label='unit circle |ρ| = 1')
    ax.axhline(0.0, color='0.6', lw=0.6)
    ax.axvline(0.0, color='0.6', lw=0.6)
    for k, s in enumerate(data.turns_with_multipliers):
        rho = np.array(s.multipliers)
        colour = f'C{k % 10}'
        ax.plot(rho.real, rho.imag, 'o', color=colour, ms=7,
                label=f'{_span_label(spans.get(s.index), s.index)}, T = {s.period_s / 60.0:.3g} min: '
                      f'max |ρ| = {np.max(np.abs(rho)):.4f}, {s.verdict}')
        if s.averaged_multipliers:
            avg = np.array(s.averaged_multipliers)
            ax.plot(avg.real, avg.imag, 'o', mfc='none', mec='k', ms=11, mew=0.8,
                    label='averaging (4.4)-(4.6), exp(kT)' if k == 0 else None)
    ax.set_aspect('equal')
    ax.set_xlim(-1.2, 1.2)
    ax.set_ylim(-1.2, 1.2)
    _floquet_zoom(ax, data.turns_with_multipliers)
    ax.set_xlabel('Re ρ (1)')
    ax.set_ylabel('Im ρ (1)')
    ax.set_title('Floquet multipliers of the turns\n(monodromy of (1.7) over T; stable inside the circle)',
                 fontsize=11)
    ax.legend(loc='lower left', fontsize=8, framealpha=0.9)
    ax.grid(True, alpha=0.3)


def _floquet_zoom(ax, turns) -> None:
    """An inset on the multipliers of the upper half-plane (the others are their conjugates),
    wide enough to hold the unit circle beside them: how far inside it they lie is the point."""
    rho = np.concatenate([np.array(s.multipliers) for s in turns])
    upper = rho[rho.imag >= 0.0]
    if not upper.size:
        return
    gap = float(1.0 - np.min(np.abs(upper)))
    spread = float(max(np.ptp(upper.real), np.ptp(upper.imag)))
    half = max(0.6 * spread, 1.6 * abs(gap), 0.01)
    centre = complex(np.mean(upper.real), np.mean(upper.imag))
    inset = ax.inset_axes((0.14, 0.30, 0.40, 0.40))
    theta = np.linspace(0.0, 2.0 * math.pi, 20001)
    inset.plot(np.cos(theta), np.sin(theta), color='k', lw=1.0)
    for k, s in enumerate(turns):
        r = np.array(s.multipliers)
        inset.plot(r.real, r.imag, 'o', color=f'C{k % 10}', ms=6)
        if s.averaged_multipliers:
            a = np.array(s.averaged_multipliers)
            inset.plot(a.real, a.imag, 'o', mfc='none', mec='k', ms=10, mew=0.8)
    inset.set_xlim(centre.real - half, centre.real + half)
    inset.set_ylim(centre.imag - half, centre.imag + half)
    inset.set_aspect('equal')
    inset.tick_params(labelsize=7)
    inset.grid(True, alpha=0.3)
    ax.indicate_inset_zoom(inset, edgecolor='0.4')


def _stability_table_panel(ax, data: RunFigureData) -> None:
    ax.set_axis_off()
    spans = {s.index: s for s in data.spans}
    rows = []
    for s in data.stability:
        span = spans.get(s.index)
        if span is None:
            continue
        tau = f'{1.0 / s.decay_rate_per_s / 60.0:.1f}' if s.decay_rate_per_s > 0.0 else '∞'
        rho = f'{np.max(np.abs(s.multipliers)):.4f}' if s.multipliers else '–'
        rows.append((str(s.index), span.kind, f'{span.start_s / 60.0:.1f}', format_duration(span.end_s - span.start_s),
                     tau, rho, s.verdict))
    table = ax.table(cellText=rows, colLabels=('seg', 'kind', 'start (min)', 'length', 'τ (min)', 'max |ρ|',
                                               'verdict'), loc='upper center', cellLoc='center')
    table.auto_set_font_size(False)
    table.set_fontsize(9)
    table.scale(1.0, 1.35)
    ax.set_title('Stability per segment: τ = 1 / slowest decay rate\n(frozen-time roots of (2.2); '
                 'Floquet exponents on a turn)', fontsize=11)


def _phase_grid(field: SlowMotionField, n_traj=None):
    """(phi1, n) grid over [-pi, pi] x the n-range of the separatrix (and of the trajectory)."""
    orbit = field.orbit
    depth_sep = orbit.separatrix_depth
    x = min(1.0, max(0.0, -depth_sep / (2.0 * orbit.r_plus)))
    half = 2.0 * math.asin(math.sqrt(x)) if x > 0.0 else math.radians(1.0)
    lo, hi = orbit.n_plus - 1.35 * half, orbit.n_plus + 1.35 * half
    if n_traj is not None and np.isfinite(n_traj).any():
        pad = 0.1 * (hi - lo)
        lo, hi = min(lo, np.nanmin(n_traj) - pad), max(hi, np.nanmax(n_traj) + pad)
    lo, hi = max(lo, -0.5 * math.pi + 1e-6), min(hi, 0.5 * math.pi - 1e-6)
    phi1 = np.linspace(-math.pi, math.pi, 361)
    n = np.linspace(lo, hi, 241)
    pp, nn = np.meshgrid(phi1, n)
    return phi1, n, orbit.depth_at(pp, nn), depth_sep


def _contour_levels(depth, depth_sep):
    """Levels inside the separatrix (oscillations) and outside it (rotations)."""
    inside = depth_sep * np.array((0.1, 0.3, 0.55, 0.8))
    lowest = float(np.min(depth))
    outside = depth_sep + (lowest - depth_sep) * np.array((0.15, 0.4, 0.7)) if lowest < depth_sep else np.array(())
    return np.sort(inside), np.sort(outside)


def _phase_panel(ax, data: RunFigureData) -> None:
    state = data.state
    phi1 = -wrap_pi(state.alpha_rad)   # Bashirov's phi1 is positive west
    n = state.beta_rad
    field = data.slow_motion
    if field is not None:
        p, nn, depth, depth_sep = _phase_grid(field, n)
        inside, outside = _contour_levels(depth, depth_sep)
        px, ny = np.degrees(p), np.degrees(nn)
        ax.contour(px, ny, depth, levels=inside, colors='0.45', linewidths=0.8, linestyles='solid')
        if outside.size:
            ax.contour(px, ny, depth, levels=outside, colors='0.45', linewidths=0.8, linestyles='dashed')
        ax.contour(px, ny, depth, levels=[depth_sep], colors='k', linewidths=2.0, linestyles='solid')
        ax.plot([], [], color='k', lw=2.0, label='separatrix' if field.orbit.has_saddle else 'orbit through the zenith')
        ax.plot([], [], color='0.45', lw=0.8, label='levels of (4.8): oscillations')
        if outside.size:
            ax.plot([], [], color='0.45', lw=0.8, ls='--', label='levels of (4.8): rotations')
        ax.plot(0.0, math.degrees(field.orbit.n_plus), 'o', color='k', ms=6, label='stable equilibrium (0, n₊)')
        if field.orbit.has_saddle:
            ax.plot((-180.0, 180.0), [math.degrees(field.orbit.n_minus)] * 2, 'x', color='k', ms=8, mew=2,
                    label='saddle (±180°, n₋)')
        ax.set_ylim(ny[0], ny[-1])
    ax.plot(np.degrees(break_wraps(phi1, math.pi)), np.degrees(n), color='C0', lw=2.2, label='simulated (−α, β)')
    ax.plot(np.degrees(phi1[:1]), np.degrees(n[:1]), 's', color='C0', ms=6, label='start')
    ax.set_xlim(-180.0, 180.0)
    ax.set_xticks(np.arange(-180, 181, 60))
    ax.set_xlabel('φ₁ = −α: azimuth of the spin axis (deg, positive west)')
    ax.set_ylabel('n = β: elevation of the spin axis (deg)')
    ax.set_title('Phase portrait (φ₁, n) of the slow motion\n(Bashirov (4.8)-(4.10), Fig. 3)', fontsize=11)
    ax.legend(loc='upper right', fontsize=7.5, framealpha=0.9)
    ax.grid(True, alpha=0.3)


def _exaggeration(max_elevation_rad: float) -> float:
    """A round factor that makes elevations of up to ``max_elevation_rad`` reach about 40 deg
    on the sphere (1 if they already are large)."""
    target = math.radians(40.0)
    if not math.isfinite(max_elevation_rad) or max_elevation_rad <= 0.0 or max_elevation_rad >= 0.5 * target:
        return 1.0
    raw = target / max_elevation_rad
    steps = [m * 10.0 ** e for e in range(0, 7) for m in (1.0, 2.0, 5.0)]
    return max(s for s in steps if s <= raw)


def orthographic(xyz, view_azimuth_rad: float, view_elevation_rad: float) -> np.ndarray:
    """(x right, y up, depth towards the viewer) of points xyz (3, n) in (east, north, up)
    seen from far away in the direction (azimuth clockwise from north, elevation): the
    orthographic projection; a point of the unit sphere is in front where depth >= 0."""
    az, el = view_azimuth_rad, view_elevation_rad
    towards = np.array((math.sin(az) * math.cos(el), math.cos(az) * math.cos(el), math.sin(el)))
    right = np.array((-math.cos(az), math.sin(az), 0.0))
    up = np.cross(towards, right)
    basis = np.array((right, up, towards))
    return basis @ np.asarray(xyz, dtype=float)


SPHERE_VIEW_RAD = (math.radians(35.0), math.radians(25.0))


def _sphere_line(ax, xyz, **style) -> None:
    """A curve on the unit sphere: solid where in front, faint and dotted behind."""
    x, y, depth = orthographic(xyz, *SPHERE_VIEW_RAD)
    front = depth >= 0.0
    label = style.pop('label', None)
    ax.plot(np.where(front, x, np.nan), np.where(front, y, np.nan), label=label, **style)
    hidden = dict(style, lw=0.6 * style.get('lw', 1.0), alpha=0.25, ls=':')
    ax.plot(np.where(front, np.nan, x), np.where(front, np.nan, y), **hidden)


def _sphere_panel(ax, data: RunFigureData) -> None:
    state = data.state
    field = data.slow_motion
    curves = []
    if field is not None:
        import contourpy

        p, nn, depth, depth_sep = _phase_grid(field, state.beta_rad)
        inside, outside = _contour_levels(depth, depth_sep)
        generator = contourpy.contour_generator(p, nn, depth)
        for level, style in [(depth_sep, dict(color='k', lw=1.8))] + [
                (lv, dict(color='0.45', lw=0.8)) for lv in inside] + [
                (lv, dict(color='0.45', lw=0.8, ls='--')) for lv in outside]:
            curves += [(line[:, 0], line[:, 1], style) for line in generator.lines(level)]
    elevations = [np.nanmax(np.abs(state.beta_rad))] + [np.max(np.abs(n)) for _, n, _ in curves]
    k = _exaggeration(float(np.nanmax(elevations)))

    from gyrocompass_sim.physics.bashirov import spin_axis_enu

    def on_sphere(alpha_east, n):
        return spin_axis_enu(alpha_east, np.clip(k * np.asarray(n), -0.5 * math.pi, 0.5 * math.pi))

    u = np.linspace(0.0, 2.0 * math.pi, 721)
    ax.plot(np.cos(u), np.sin(u), color='k', lw=1.0)                             # the outline
    _sphere_line(ax, np.array((np.cos(u), np.sin(u), 0.0 * u)), color='0.3', lw=1.0, ls=(0, (5, 3)),
                 label='horizontal plane ξη, meridian plane ηζ')
    _sphere_line(ax, np.array((0.0 * u, np.cos(u), np.sin(u))), color='0.3', lw=1.0, ls=(0, (5, 3)))
    for phi1, n, style in curves:
        _sphere_line(ax, on_sphere(-phi1, n), **dict(style))
    if field is not None:
        ax.plot([], [], color='k', lw=1.8, label='separatrix' if field.orbit.has_saddle else 'orbit through the zenith')
    path = on_sphere(state.alpha_rad, state.beta_rad)
    _sphere_line(ax, path, color='C0', lw=2.2, label='spin axis (simulated)')
    x0, y0, _ = orthographic(path[:, :1], *SPHERE_VIEW_RAD)
    ax.plot(x0, y0, 's', color='C0', ms=6, label='start')
    for text, point in (('N', (0, 1, 0)), ('E', (1, 0, 0)), ('S', (0, -1, 0)), ('W', (-1, 0, 0)),
                        ('zenith', (0, 0, 1))):
        x, y, d = orthographic(np.array(point, dtype=float)[:, None], *SPHERE_VIEW_RAD)
        ax.annotate(text, (x[0], y[0]), xytext=(0, -4), textcoords='offset points', fontsize=9, ha='center',
                    va='top', color='k' if d[0] >= 0.0 else '0.6')
    ax.set_aspect('equal')
    ax.set_xlim(-1.15, 1.15)
    ax.set_ylim(-1.15, 1.15)
    ax.set_axis_off()
    scale = f'; elevation drawn ×{k:g}' if k > 1.0 else ''
    ax.set_title(f'Spin axis on the unit sphere (Bashirov Figs. 4–6)\northographic view from azimuth '
                 f'{math.degrees(SPHERE_VIEW_RAD[0]):.0f}°, elevation {math.degrees(SPHERE_VIEW_RAD[1]):.0f}°'
                 f'{scale}', fontsize=11)
    ax.legend(loc='center left', bbox_to_anchor=(0.98, 0.5), fontsize=8, framealpha=0.9)

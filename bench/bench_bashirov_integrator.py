"""Benchmark: one slow period of Bashirov's gyrocompass (the full equations (2.4)), rtol 1e-10.

The problem: the default (realistic) gyrocompass, C = 1e-3 kg m^2 at 20 000 rpm, at 45 deg,
released at rest 60 deg east of the meridian ('excited' nutation, ~547 rad/s), integrated
for one slow period (5.1) (about 90 min) at rtol 1e-10, atol = 1e-10 * (1, 1, h, h),
outputs at 10 Hz in blocks of 600, as the simulator asks for them.

The baseline: scipy's solve_ivp(method='DOP853') with a Python right-hand side (math
module, the same formulas) and dense output at the same 10 Hz times, on the same problem
and tolerances, for a shortened interval (the first 120 s), scaled up to the period by
the project's own step counts on the two intervals (the same algorithm takes the same
steps: both counts on the short interval are reported). Each wall time is the best of REPEATS runs.
Scaling by simulated time instead
would flatter the project: the first minute, with the step size still settling, has
about twice the step density of the rest.
"""

import math
import time

import numpy as np
from scipy.integrate import DOP853, solve_ivp

from gyrocompass_sim.physics.bashirov import (BashirovInitialConditions, BashirovModel,
                                              BashirovParameters, bashirov_system,
                                              initial_state)
from gyrocompass_sim.physics.bashirov_periods import slow_period_quadrature

LATITUDE_RAD = math.radians(45.0)
AZIMUTH_RAD = math.radians(60.0)
RTOL = 1e-10
BLOCK = 600
RATE_HZ = 10.0
BASELINE_INTERVAL_S = 120.0
REPEATS = 3   # the best of a few runs: the 2 cores are shared, and load only ever slows a run


def _python_rhs(system):
    """Bashirov (1983) eq. (2.4) with H of (2.3), as plain Python (math module)."""
    h, I1, I2, I3 = system.h, system.I1, system.I2, system.I3
    A1, A2, A3, G, u2, u3 = system.A1, system.A2, system.A3, system.G, system.u2, system.u3
    sin, cos = math.sin, math.cos

    def rhs(t, y):
        alpha, beta, p_a, p_b = y
        sa, ca, s, c = sin(alpha), cos(alpha), sin(beta), cos(beta)
        d = I2 - I3
        iB = 1.0 / (A3 + I2 * s * s + I3 * c * c)
        Bp = 2.0 * d * s * c
        Bpp = 2.0 * d * (c * c - s * s)
        w = p_a - h * s
        Bp_iB = Bp * iB
        dD_da = sa * ca * (A1 - A2 - (I2 * c * c + I3 * s * s) + 0.25 * Bp * Bp_iB)
        dH_da = -p_b * u2 * ca + h * u2 * sa * c + 0.5 * Bp_iB * u2 * sa * w - u2 * u2 * dD_da
        dD_db = 0.5 * ca * ca * (-Bp - 0.25 * (2.0 * Bp * Bpp * iB - Bp * Bp_iB * Bp_iB))
        dH_db = (-w * h * c * iB - 0.5 * w * w * Bp_iB * iB + G * s + h * u2 * ca * s
                 - 0.5 * u2 * ca * ((Bpp * iB - Bp_iB * Bp_iB) * w - Bp_iB * h * c)
                 - u2 * u2 * dD_db)
        return [w * iB - u3 - 0.5 * Bp_iB * u2 * ca, p_b / I1 - u2 * sa, -dH_da, -dH_db]

    return rhs


def _run_project(params, initial, duration_s):
    model = BashirovModel(params, LATITUDE_RAD, initial, rtol=RTOL)
    t = np.arange(0.0, duration_s, 1.0 / RATE_HZ)
    t0 = time.perf_counter()
    for i in range(0, t.size, BLOCK):
        model.advance(t[i:i + BLOCK])
    return time.perf_counter() - t0, model.stats['steps']


def run() -> dict:
    params = BashirovParameters()
    initial = BashirovInitialConditions(azimuth_rad=AZIMUTH_RAD, nutation='excited')
    system = bashirov_system(params, LATITUDE_RAD)
    period_s = slow_period_quadrature(system, -AZIMUTH_RAD, 0.0)

    t0 = time.perf_counter()
    BashirovModel(params, LATITUDE_RAD, initial, rtol=RTOL).advance(np.array([0.0, 1.0]))
    first_call_s = time.perf_counter() - t0   # numba compile, or loading it from the cache

    wall_s, steps = min(_run_project(params, initial, period_s) for _ in range(REPEATS))
    wall_short_s, steps_short = min(_run_project(params, initial, BASELINE_INTERVAL_S)
                                    for _ in range(REPEATS))

    y0 = initial_state(system, initial)
    atol = RTOL * np.array([1.0, 1.0, system.h, system.h])
    t_eval = np.arange(0.0, BASELINE_INTERVAL_S, 1.0 / RATE_HZ)
    base_wall_s = math.inf
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        sol = solve_ivp(_python_rhs(system), (0.0, t_eval[-1]), y0, method='DOP853',
                        rtol=RTOL, atol=atol, t_eval=t_eval)
        base_wall_s = min(base_wall_s, time.perf_counter() - t0)
    if not sol.success:
        raise RuntimeError(f'baseline failed: {sol.message}')
    # solve_ivp does not report its steps (nfev includes the dense-output stages): count
    # them by driving scipy's DOP853 over the same interval, untimed.
    solver = DOP853(_python_rhs(system), 0.0, y0, t_eval[-1], rtol=RTOL, atol=atol)
    base_steps = 0
    while solver.status == 'running':
        solver.step()
        base_steps += 1
    base_scaled_s = base_wall_s * steps / steps_short

    return {'bashirov_integrator': {
        'value': wall_s,
        'unit': 's',
        'ratio': base_scaled_s / wall_s,
        'ratio_meaning': ('wall time of scipy solve_ivp(DOP853) with a Python right-hand side, '
                          'scaled to one slow period, over the wall time of the compiled '
                          'integrator (BashirovModel) for that period; same problem, rtol, '
                          'atol and 10 Hz outputs'),
        'baseline': {
            'method': "scipy.integrate.solve_ivp(method='DOP853'), Python right-hand side",
            'interval_s': float(t_eval[-1]),
            'wall_s': base_wall_s,
            'steps': base_steps,
            'nfev': int(sol.nfev),
            'steps_per_s': base_steps / base_wall_s,
            'scaled_wall_s': base_scaled_s,
            'scaled_by_time_wall_s': base_wall_s * period_s / t_eval[-1],
        },
        'steps_per_s': steps / wall_s,
        'steps': steps,
        'slow_period_s': period_s,
        'simulated_s_per_wall_s': period_s / wall_s,
        'first_call_s': first_call_s,
        'project_steps_on_baseline_interval': steps_short,
        'project_wall_on_baseline_interval_s': wall_short_s,
        'rtol': RTOL,
        'repeats': REPEATS,
    }}


if __name__ == '__main__':
    import json

    print(json.dumps(run(), indent=2))

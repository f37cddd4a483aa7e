"""Decay rate and period from samples: exact on noiseless data, within the Cramer-Rao bound with noise."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gyrocompass_sim.physics import signal_estimates as se
from gyrocompass_sim.physics.earth import EARTH
from gyrocompass_sim.physics.koshlyakov import Damping, state_rate
from gyrocompass_sim.physics.stability_frozen import frozen_analysis

NU = EARTH.schuler_frequency_rad_s
U = EARTH.rotation_rate_rad_s
B = 2.5e-4
SCHULER_S = 2.0 * math.pi / NU


def damped(t, amplitude, decay, omega, phase, offset):
    return amplitude * np.exp(-decay * t) * np.cos(omega * t + phase) + offset


def crb_std(t, amplitude, decay, omega, phase, noise_std):
    """Cramer-Rao standard deviations of (decay, omega) for damped() in white Gaussian noise."""
    e = np.exp(-decay * t)
    c, s = np.cos(omega * t + phase), np.sin(omega * t + phase)
    jac = np.stack([-t * amplitude * e * c, -t * amplitude * e * s, e * c, -amplitude * e * s, np.ones_like(t)],
                   axis=1)
    cov = np.linalg.inv(jac.T @ jac) * noise_std ** 2
    return math.sqrt(cov[0, 0]), math.sqrt(cov[1, 1])


@pytest.mark.parametrize('decay,period_s,dt_s,periods,phase,offset', [
    (B, SCHULER_S, 10.0, 4.0, 0.3, 0.1),
    (B * 0.2, SCHULER_S, 60.0, 2.0, -2.0, 0.0),
    (1e-3, 600.0, 1.0, 1.6, 1.0, -0.5),
    (0.0, SCHULER_S, 20.0, 3.0, 0.0, 0.0),
    (-1e-4, SCHULER_S, 20.0, 3.0, 0.5, 0.0),   # a growing oscillation is measured too
])
def test_noiseless_real_signal_within_one_percent(decay, period_s, dt_s, periods, phase, offset):
    t = np.arange(0.0, periods * period_s, dt_s)
    y = damped(t, 2.0, decay, 2.0 * math.pi / period_s, phase, offset)
    est = se.estimate_oscillation(t, y, min_periods=1.5)
    assert est.valid, est.reason
    assert est.period_s == pytest.approx(period_s, rel=0.01)
    # the decay rate to 1 % of itself, or of the frequency for (nearly) undamped swings
    assert abs(est.decay_rate_per_s - decay) <= 0.01 * max(abs(decay), 0.01 * 2.0 * math.pi / period_s)


def model_state(latitude_deg, damping, t):
    """alpha1 + i delta1 of (1.7) on a fixed base, Omega = U sin(phi), from an initial azimuth error."""
    omega = U * math.sin(math.radians(latitude_deg))
    big_v = EARTH.radius_m * U * math.cos(math.radians(latitude_deg))
    x0 = np.array([big_v * math.radians(2.0), 0.0, 0.0, 0.0])
    sol = solve_ivp(lambda _, x: state_rate(x, omega, NU, damping), (0.0, t[-1]), x0, method='DOP853',
                    rtol=1e-11, atol=1e-12, t_eval=t)
    return sol.y[0] + 1j * sol.y[2], omega


@pytest.mark.parametrize('latitude_deg,b1,b2', [(45.0, B, B), (75.0, 1e-4, 3e-4), (10.0, 5e-5, 5e-5)])
def test_model_state_gives_the_slowest_root_of_2_2(latitude_deg, b1, b2):
    # For b1 = b2, z = alpha1 + i delta1 carries the two modes with frequencies nu - Omega
    # and -(nu + Omega): two complex exponentials. For b1 != b2 the modes are not
    # circular and each brings its conjugate too: four. The one left at the end of the
    # window decays slowest: the root of (2.2) with the largest real part.
    damping = Damping(b1, b2)
    t = np.arange(0.0, 3.0 * SCHULER_S, 10.0)
    z, omega = model_state(latitude_deg, damping, t)
    est = se.estimate_oscillation(t, z, n_modes=2 if b1 == b2 else 4, offset=False)
    slow = frozen_analysis(omega, NU, damping)
    assert est.valid, est.reason
    assert est.decay_rate_per_s == pytest.approx(slow.slowest_decay_rate_per_s, rel=0.01)
    assert est.period_s == pytest.approx(slow.damped_period_s, rel=0.01)


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_noisy_real_signal_within_four_cramer_rao_deviations(seed):
    # White noise of 5 % of the initial amplitude. The soft-L1 fit is close to the
    # least-squares (maximum-likelihood) one on Gaussian data, so its error should be
    # within 4 Cramer-Rao standard deviations (a 6e-5 two-sided chance for an efficient
    # estimator). One deviation is 1.1 % of b and 0.2 % of nu here, so the stated
    # tolerance is 4.5 % on the decay rate and 0.8 % on the period; over 60 seeds the
    # errors had a spread of 0.93 and 0.99 deviations, the largest 2.1 and 2.9.
    amplitude, phase, noise = 2.0, 0.7, 0.1
    t = np.arange(0.0, 4.0 * SCHULER_S, 10.0)
    rng = np.random.default_rng(seed)
    y = damped(t, amplitude, B, NU, phase, 0.05) + noise * rng.standard_normal(t.size)
    est = se.estimate_oscillation(t, y)
    s_decay, s_omega = crb_std(t, amplitude, B, NU, phase, noise)
    assert est.valid, est.reason
    assert abs(est.decay_rate_per_s - B) <= 4.0 * s_decay, (s_decay / B)
    assert abs(2.0 * math.pi / est.period_s - NU) <= 4.0 * s_omega, (s_omega / NU)
    # and the fit's own standard errors are honest: within a factor 2 of the bound
    assert 0.5 * s_decay <= est.decay_rate_stderr <= 2.0 * s_decay


@pytest.mark.parametrize('seed', [4, 5])
def test_outliers_are_tolerated(seed):
    # 3 % of the samples hit by spikes of +-10x the amplitude on top of the noise: a
    # plain least-squares fit is wrecked (checked below); the screened, soft-L1 one
    # stays within 5 Cramer-Rao deviations of the noise alone (the spikes cost a
    # little efficiency: they remove 3 % of the information and soft-L1 is ~95 %
    # efficient on the rest).
    amplitude, phase, noise = 2.0, -1.2, 0.1
    t = np.arange(0.0, 4.0 * SCHULER_S, 10.0)
    rng = np.random.default_rng(seed)
    y = damped(t, amplitude, B, NU, phase, 0.0) + noise * rng.standard_normal(t.size)
    hit = rng.choice(t.size, int(0.03 * t.size), replace=False)
    y[hit] += rng.choice([-20.0, 20.0], hit.size)
    est = se.estimate_oscillation(t, y)
    s_decay, s_omega = crb_std(t, amplitude, B, NU, phase, noise)
    assert est.valid, est.reason
    assert est.outliers >= 0.9 * hit.size
    assert abs(est.decay_rate_per_s - B) <= 5.0 * s_decay
    assert abs(2.0 * math.pi / est.period_s - NU) <= 5.0 * s_omega
    # Least squares from the same seed, for contrast:
    from scipy.optimize import least_squares
    model = se._Model(t / t[-1], y / 1.0, 1, True)
    p0 = np.array([B * t[-1], NU * t[-1], amplitude * math.cos(phase), -amplitude * math.sin(phase), 0.0])
    plain = least_squares(model.residual, p0, jac=model.jacobian).x
    assert abs(plain[0] / t[-1] - B) > 5.0 * s_decay


def test_irregular_sampling_with_gaps():
    rng = np.random.default_rng(7)
    t = np.sort(rng.uniform(0.0, 3.0 * SCHULER_S, 1200))
    t = t[(t < 4000.0) | (t > 5000.0)]   # a gap of 1000 s
    y = damped(t, 1.0, B, NU, 0.2, 0.0)
    est = se.estimate_oscillation(t, y)
    assert est.valid, est.reason
    assert est.decay_rate_per_s == pytest.approx(B, rel=0.01)
    assert est.period_s == pytest.approx(SCHULER_S, rel=0.01)


def test_nan_until_one_and_a_half_periods():
    t = np.arange(0.0, 1.2 * SCHULER_S, 10.0)
    est = se.estimate_oscillation(t, damped(t, 1.0, B, NU, 0.0, 0.0), min_periods=1.5)
    assert math.isnan(est.decay_rate_per_s) and math.isnan(est.period_s)
    assert 'periods' in est.reason
    longer = np.arange(0.0, 1.6 * SCHULER_S, 10.0)
    assert se.estimate_oscillation(longer, damped(longer, 1.0, B, NU, 0.0, 0.0), min_periods=1.5).valid


def test_nan_for_pure_noise_and_for_too_few_samples():
    rng = np.random.default_rng(11)
    t = np.arange(0.0, 4.0 * SCHULER_S, 10.0)
    assert not se.estimate_oscillation(t, rng.standard_normal(t.size)).valid
    assert not se.estimate_oscillation(t[:8], np.cos(NU * t[:8])).valid
    assert not se.estimate_oscillation([], []).valid


def test_matrix_pencil_recovers_exact_exponents():
    lam = np.array([complex(-1e-3, 0.05), complex(-2e-3, -0.08), complex(-5e-4, 0.0)])
    dt = 2.0
    n = np.arange(300)
    y = (np.exp(np.outer(n * dt, lam)) @ np.array([1.0, 0.5 - 0.2j, 0.3])).astype(complex)
    got = se.matrix_pencil(y, dt, 3)
    # exact data: rounding only, ~1e-12 of the largest rate
    assert min(np.max(np.abs(np.sort_complex(got) - np.sort_complex(lam))), 1.0) < 1e-12

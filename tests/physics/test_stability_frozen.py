"""Frozen-time stability, Koshlyakov (1962) eqs. (2.1)-(2.4), against the system matrix and closed forms."""

import cmath
import itertools
import math

import numpy as np
import pytest

from gyrocompass_sim.physics import stability_frozen as sf
from gyrocompass_sim.physics.earth import EARTH
from gyrocompass_sim.physics.koshlyakov import Damping, system_matrix

NU = EARTH.schuler_frequency_rad_s
U = EARTH.rotation_rate_rad_s
B_DEFAULT = 2.5e-4

# (Omega / nu, b1, b2): b1 = b2 and b1 != b2, tiny, typical and overdamped dissipation.
CASES = [
    (0.0, B_DEFAULT, B_DEFAULT),
    (0.04, B_DEFAULT, B_DEFAULT),
    (0.5, 1e-4, 6e-4),
    (0.9, 1e-9, 1e-9),
    (0.3, 2e-3, 1e-5),
    (1.5, B_DEFAULT, 1e-4),
    (3.0, 1e-9, 1e-9),
    (-0.7, 3e-4, 3e-5),
]


def hurwitz_matrix_determinants(a):
    """Leading principal minors of the 4x4 Hurwitz matrix of a4 D^4 + a3 D^3 + a2 D^2 + a1 D + a0."""
    a4, a3, a2, a1, a0 = a
    h = np.array([[a3, a1, 0.0, 0.0],
                  [a4, a2, a0, 0.0],
                  [0.0, a3, a1, 0.0],
                  [0.0, a4, a2, a0]])
    return np.array([np.linalg.det(h[:k, :k]) for k in range(1, 5)])


@pytest.mark.parametrize('ratio,b1,b2', CASES)
def test_coefficients_are_the_characteristic_polynomial_of_the_system_matrix(ratio, b1, b2):
    damping = Damping(b1, b2)
    a = sf.characteristic_coefficients(ratio * NU, NU, damping)
    expected = np.poly(system_matrix(ratio * NU, NU, damping))
    # np.poly goes through eigenvalues: its error is ~1e-15 of the largest term of each coefficient.
    scale = np.array([1.0, NU, NU ** 2, NU ** 3, NU ** 4]) * max(1.0, abs(ratio)) ** 4
    np.testing.assert_allclose(a / scale, expected.real / scale, rtol=0, atol=1e-12)


def assert_same_roots(actual, expected, atol):
    """Equal as multisets, up to atol: the best of the 24 pairings."""
    best = min(np.max(np.abs(np.asarray(actual)[list(p)] - expected))
               for p in itertools.permutations(range(4)))
    assert best <= atol, (actual, expected)


@pytest.mark.parametrize('ratio,b1,b2', CASES)
def test_polynomial_roots_are_the_eigenvalues_of_the_system_matrix(ratio, b1, b2):
    damping = Damping(b1, b2)
    a = sf.characteristic_coefficients(ratio * NU, NU, damping)
    poly_roots = np.roots(a / NU ** np.arange(5)) * NU
    eig = np.linalg.eigvals(system_matrix(ratio * NU, NU, damping))
    # Distinct roots agree to ~1e-15 |D|; the double root at Omega = 0, b1 = b2 is split
    # by the polynomial solver by ~sqrt(eps) |D| ~ 1.5e-8 |D|.
    double = ratio == 0.0 and b1 == b2
    atol = (1e-7 if double else 1e-11) * NU * max(1.0, abs(ratio))
    assert_same_roots(poly_roots, eig, atol)
    assert_same_roots(sf.characteristic_roots(ratio * NU, NU, damping), eig, 1e-11 * NU * max(1.0, abs(ratio)))


@pytest.mark.parametrize('ratio,b1,b2', CASES)
def test_factored_hurwitz_determinants_equal_the_determinants_of_the_hurwitz_matrix(ratio, b1, b2):
    damping = Damping(b1, b2)
    a4, a3, a2, a1, a0 = a = sf.characteristic_coefficients(ratio * NU, NU, damping)
    direct = hurwitz_matrix_determinants(a)
    factored = sf.hurwitz_determinants(ratio * NU, NU, damping)
    # The determinants in expanded form cancel: their rounding error is ~1e-15 of the sum
    # of the magnitudes of the expansion's terms (checked with 1e-12 of it).
    d3_terms = abs(a3 * a2 * a1) + abs(a4 * a1 * a1) + abs(a3 * a3 * a0)
    term_size = np.array([abs(a3), abs(a3 * a2) + abs(a4 * a1), d3_terms, abs(a0) * d3_terms])
    assert np.all(np.abs(factored - direct) <= 1e-12 * term_size)


def test_closed_form_roots_for_equal_damping():
    # b1 = b2 = b: alpha1 + i delta1 ~ exp(D t) with D = -b - i Omega +- sqrt(b^2 - nu^2 + 2 i b Omega),
    # the rotation (3.2) of the averaged (3.5) with constant Omega; the other two roots are the conjugates.
    b, omega = B_DEFAULT, U * math.sin(math.radians(60.0))
    disc = cmath.sqrt(complex(b * b - NU * NU, 2.0 * b * omega))
    zs = [-b - 1j * omega + disc, -b - 1j * omega - disc]
    expected = sf.sort_roots(zs + [z.conjugate() for z in zs])
    roots = sf.characteristic_roots(omega, NU, Damping(b, b))
    np.testing.assert_allclose(roots, expected, rtol=0, atol=1e-12 * NU)


@pytest.mark.parametrize('ratio', [0.0, 0.01, 0.2, 0.6, 0.95, 0.999, -0.5])
@pytest.mark.parametrize('b1,b2', [(1e-9, 1e-9), (B_DEFAULT, B_DEFAULT), (1e-4, 8e-4), (5e-3, 2e-6),
                                   (1e-9, 1e-3)])
def test_stable_for_omega_below_nu_with_any_positive_damping(ratio, b1, b2):
    a = sf.frozen_analysis(ratio * NU, NU, Damping(b1, b2))
    assert a.verdict == sf.STABLE
    assert np.all(a.hurwitz > 0.0)
    assert np.all(a.roots.real < 0.0)
    assert a.margin_rad_s == pytest.approx(NU * (1.0 - abs(ratio)))


@pytest.mark.parametrize('ratio', [1.001, 1.5, 4.0, -2.0])
@pytest.mark.parametrize('b1,b2', [(1e-9, 1e-9), (1e-9, 0.0), (B_DEFAULT, B_DEFAULT), (3e-4, 1e-9)])
def test_unstable_for_omega_above_nu_with_the_smallest_damping(ratio, b1, b2):
    a = sf.frozen_analysis(ratio * NU, NU, Damping(b1, b2))
    assert a.verdict == sf.UNSTABLE
    assert a.hurwitz[2] < 0.0
    assert a.roots[0].real > 0.0
    assert a.decay_time_constant_s == math.inf


@pytest.mark.parametrize('ratio', [1.5, 3.0])
def test_growth_rate_for_tiny_equal_damping_is_b_times_omega_over_nu_minus_one(ratio):
    # First order in b of the closed form above: Re D = -b (1 - |Omega| / nu) for the slow pair.
    b = 1e-9
    a = sf.frozen_analysis(ratio * NU, NU, Damping(b, b))
    assert a.roots[0].real == pytest.approx(b * (ratio - 1.0), rel=1e-6)


@pytest.mark.parametrize('ratio', [0.3, 2.0])
def test_no_dissipation_is_neutral_not_asymptotically_stable(ratio):
    # (2.5): roots +-i (nu + Omega), +-i (nu - Omega): on the axis, Kelvin's "temporary" stability for Omega > nu.
    a = sf.frozen_analysis(ratio * NU, NU, Damping(0.0, 0.0))
    assert a.verdict == sf.NEUTRAL
    np.testing.assert_allclose(np.sort(np.abs(a.roots.imag)), NU * np.sort([abs(1 - ratio)] * 2 + [1 + ratio] * 2),
                               rtol=1e-12)
    assert np.max(np.abs(a.roots.real)) < 1e-12 * NU


def test_decay_time_constant_and_damped_period_of_the_slowest_root():
    b, omega = B_DEFAULT, U * math.sin(math.radians(45.0))
    a = sf.frozen_analysis(omega, NU, Damping(b, b))
    slow = a.roots[0]
    assert a.decay_time_constant_s == pytest.approx(-1.0 / slow.real)
    assert a.damped_period_s == pytest.approx(2.0 * math.pi / abs(slow.imag))
    # To first order in b the slow pair decays at b (1 - Omega / nu) with frequency ~ nu - Omega.
    assert a.decay_time_constant_s == pytest.approx(1.0 / (b * (1.0 - omega / NU)), rel=(b / NU) ** 2)
    assert a.damped_period_s == pytest.approx(2.0 * math.pi / (math.sqrt(NU ** 2 - b ** 2) - omega), rel=1e-3)


def test_fixed_base_criterion_2_7_holds_at_every_latitude():
    # U sin(phi) < nu (2.7): the ratio is at most U / nu = 0.059, at the pole.
    ratios = [sf.frozen_analysis(U * math.sin(math.radians(lat)), NU, Damping(B_DEFAULT, B_DEFAULT))
              for lat in (0.0, 45.0, 89.9)]
    assert all(a.verdict == sf.STABLE for a in ratios)
    assert ratios[-1].margin_rad_s / NU == pytest.approx(1.0 - U / NU, rel=1e-6)


def test_interval_verdict_is_decided_by_the_extremes():
    d = Damping(B_DEFAULT, B_DEFAULT)
    assert sf.frozen_verdict_over(0.1 * NU, 0.8 * NU, NU, d) == sf.STABLE
    assert sf.frozen_verdict_over(0.1 * NU, 1.2 * NU, NU, d) == sf.UNSTABLE
    # One undamped swing and Omega passing through zero: the p + Omega^2 factor vanishes.
    assert sf.frozen_verdict_over(0.0, 0.5 * NU, NU, Damping(B_DEFAULT, 0.0)) == sf.NEUTRAL

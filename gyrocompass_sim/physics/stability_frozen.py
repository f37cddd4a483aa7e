"""Frozen-time stability of the gyrohorizon-compass: Koshlyakov (1962), eqs. (2.1)-(2.4).

With Omega held constant, the damped small motions (2.1) have the characteristic
equation (2.2),

    D^4 + 2 (b1 + b2) D^3 + 2 (2 b1 b2 + nu^2 + Omega^2) D^2
        + 2 (b1 + b2) (nu^2 - Omega^2) D + (nu^2 - Omega^2)^2 = 0,

and the Hurwitz criterion gives asymptotic stability exactly when |Omega| < nu (2.3),
for any b1, b2 > 0. Expanding the Hurwitz determinants of (2.2) with s = b1 + b2,
p = b1 b2 and L = nu^2 - Omega^2 gives them in factored form, free of cancellation:

    Delta1 = 2 s
    Delta2 = 2 s (4 p + nu^2 + 3 Omega^2)
    Delta3 = 16 s^2 L (p + Omega^2)
    Delta4 = L^2 Delta3 = 16 s^2 L^3 (p + Omega^2)

so with s > 0 their signs are those of L and of p + Omega^2: the paper's (2.3), and
the degenerate case Omega = 0 with one of b1, b2 zero (an undamped, uncoupled swing).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from gyrocompass_sim.physics.koshlyakov import Damping, system_matrix

STABLE = 'stable'
NEUTRAL = 'neutral'     # on the boundary: no root to the right, but not every Delta > 0 (e.g. b1 = b2 = 0)
UNSTABLE = 'unstable'
VERDICTS = (STABLE, NEUTRAL, UNSTABLE)


def worst_verdict(*verdicts: str) -> str:
    """The least stable of the verdicts (unstable > neutral > stable)."""
    return max(verdicts, key=VERDICTS.index)


def characteristic_coefficients(omega_rad_s: float, nu_rad_s: float, damping: Damping) -> np.ndarray:
    """Coefficients (a4, a3, a2, a1, a0) of Koshlyakov (1962), eq. (2.2), highest power first.

    Units: a4 = 1, a3 in 1/s, a2 in 1/s^2, a1 in 1/s^3, a0 in 1/s^4. Shape (5,).
    """
    b1, b2 = damping.b1_per_s, damping.b2_per_s
    nu2, w2 = nu_rad_s * nu_rad_s, omega_rad_s * omega_rad_s
    return np.array((1.0,
                     2.0 * (b1 + b2),
                     2.0 * (2.0 * b1 * b2 + nu2 + w2),
                     2.0 * (b1 + b2) * (nu2 - w2),
                     (nu2 - w2) ** 2))


def hurwitz_determinants(omega_rad_s: float, nu_rad_s: float, damping: Damping) -> np.ndarray:
    """Hurwitz determinants Delta1..Delta4 of Koshlyakov (1962), eq. (2.2), shape (4,).

    In the factored form of the module docstring (units 1/s, 1/s^3, 1/s^6, 1/s^10),
    so that their signs are exact even for b ~ 1e-9 or Omega ~ nu.
    """
    s = damping.b1_per_s + damping.b2_per_s
    p = damping.b1_per_s * damping.b2_per_s
    nu2, w2 = nu_rad_s * nu_rad_s, omega_rad_s * omega_rad_s
    big_l = nu2 - w2
    d3 = 16.0 * s * s * big_l * (p + w2)
    return np.array((2.0 * s, 2.0 * s * (4.0 * p + nu2 + 3.0 * w2), d3, big_l * big_l * d3))


def sort_roots(roots) -> np.ndarray:
    """Roots ordered slowest first: real part descending, then imaginary part descending."""
    roots = np.asarray(roots, dtype=complex)
    return roots[np.lexsort((-roots.imag, -roots.real))]


def characteristic_roots(omega_rad_s: float, nu_rad_s: float, damping: Damping) -> np.ndarray:
    """The four roots D of Koshlyakov (1962), eq. (2.2), 1/s (complex), slowest first.

    (2.2) is the characteristic polynomial of the system matrix A(Omega) (tests check
    both the coefficients and the roots), and the roots are computed as its
    eigenvalues, in the balanced variables (alpha1, P/nu, delta1, Q/nu): unlike the
    polynomial's roots they stay accurate where (2.2) has a double root (Omega = 0 with
    b1 = b2, where the two swings uncouple), which a polynomial solver splits by
    sqrt(machine eps) |D|.
    """
    scale = nu_rad_s if nu_rad_s > 0.0 else 1.0
    d = np.array((1.0, 1.0 / scale, 1.0, 1.0 / scale))
    a = system_matrix(omega_rad_s, nu_rad_s, damping) * (d[:, None] / d[None, :])
    return sort_roots(np.linalg.eigvals(a))


def frozen_verdict(omega_rad_s: float, nu_rad_s: float, damping: Damping) -> str:
    """Asymptotic stability of (2.1) at constant Omega: Koshlyakov (1962), eqs. (2.2)-(2.4).

    ``stable`` when every Hurwitz determinant is positive (2.3). A negative one means a
    root to the right of the imaginary axis (Hurwitz-stable polynomials have positive
    determinants, so their limits cannot have a negative one): ``unstable``, as (2.4)
    with any dissipation. |Omega| = nu exactly gives a double root D = 0: ``unstable``.
    Otherwise no root lies to the right but some lie on the imaginary axis: ``neutral``
    (no dissipation, where the gyroscopic stabilisation of Omega > nu is Kelvin's
    "temporary" one; or Omega = 0 with one of b1, b2 zero).
    """
    d = hurwitz_determinants(omega_rad_s, nu_rad_s, damping)
    if np.all(d > 0.0):
        return STABLE
    if np.any(d < 0.0):
        return UNSTABLE
    if abs(omega_rad_s) == nu_rad_s:
        return UNSTABLE
    return NEUTRAL


@dataclass(frozen=True)
class FrozenAnalysis:
    """The frozen-time analysis at one Omega: Koshlyakov (1962), eqs. (2.2)-(2.3).

    Attributes:
        omega_rad_s: Omega, rad/s.
        nu_rad_s: nu = sqrt(g / R), rad/s.
        coefficients: (a4, a3, a2, a1, a0) of (2.2).
        hurwitz: Delta1..Delta4, shape (4,).
        roots: the four roots of (2.2), 1/s, complex, slowest first.
        verdict: ``stable``, ``neutral`` or ``unstable``.
        margin_rad_s: nu - |Omega|, rad/s: positive inside the criterion (2.3).
        decay_time_constant_s: 1 / (slowest decay rate), s; inf if the slowest root does not decay.
        damped_period_s: 2 pi / |Im| of the slowest root, s; inf for a real slowest root.
    """

    omega_rad_s: float
    nu_rad_s: float
    coefficients: np.ndarray
    hurwitz: np.ndarray
    roots: np.ndarray
    verdict: str
    margin_rad_s: float
    decay_time_constant_s: float
    damped_period_s: float

    @property
    def stable(self) -> bool:
        return self.verdict == STABLE

    @property
    def slowest_decay_rate_per_s(self) -> float:
        """-max Re(root), 1/s: positive when every mode decays."""
        return float(-self.roots[0].real)


def decay_time_constant_s(slowest_root: complex) -> float:
    """1 / (-Re root), s; inf when the root does not decay."""
    rate = -slowest_root.real
    return 1.0 / rate if rate > 0.0 else math.inf


def damped_period_s(slowest_root: complex) -> float:
    """2 pi / |Im root|, s; inf for a real root."""
    w = abs(slowest_root.imag)
    return 2.0 * math.pi / w if w > 0.0 else math.inf


def frozen_analysis(omega_rad_s: float, nu_rad_s: float, damping: Damping) -> FrozenAnalysis:
    """Coefficients, Hurwitz determinants, roots and verdict of Koshlyakov (1962), eq. (2.2).

    Args:
        omega_rad_s: Omega of eq. (1.5), rad/s, held constant.
        nu_rad_s: nu = sqrt(g / R), rad/s.
        damping: b1, b2 of eq. (1.7), 1/s, >= 0 (b1 != b2 allowed).
    """
    omega_rad_s, nu_rad_s = float(omega_rad_s), float(nu_rad_s)
    roots = characteristic_roots(omega_rad_s, nu_rad_s, damping)
    return FrozenAnalysis(
        omega_rad_s=omega_rad_s,
        nu_rad_s=nu_rad_s,
        coefficients=characteristic_coefficients(omega_rad_s, nu_rad_s, damping),
        hurwitz=hurwitz_determinants(omega_rad_s, nu_rad_s, damping),
        roots=roots,
        verdict=frozen_verdict(omega_rad_s, nu_rad_s, damping),
        margin_rad_s=nu_rad_s - abs(omega_rad_s),
        decay_time_constant_s=decay_time_constant_s(roots[0]),
        damped_period_s=damped_period_s(roots[0]),
    )


def frozen_verdict_over(omega_min_abs_rad_s: float, omega_max_abs_rad_s: float, nu_rad_s: float,
                        damping: Damping) -> str:
    """The frozen-time verdict at every instant of an interval on which min |Omega| and max |Omega| are known.

    By the factored Hurwitz determinants the verdict depends on |Omega| only, worsens
    as |Omega| grows (the factor L = nu^2 - Omega^2) and as it shrinks to 0 (the factor
    b1 b2 + Omega^2), so the two extremes decide it.
    """
    return worst_verdict(frozen_verdict(omega_max_abs_rad_s, nu_rad_s, damping),
                         frozen_verdict(omega_min_abs_rad_s, nu_rad_s, damping))

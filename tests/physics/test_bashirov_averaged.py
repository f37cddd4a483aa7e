"""Bashirov (1983) sec. 4: the averaged equations (4.9)-(4.10) from the Hamiltonian (4.3),
the integral (4.8), the nutation of (4.12), and the averaged model against the full one."""

import dataclasses
import math

import numpy as np
import pytest

from gyrocompass_sim.physics.bashirov import (BashirovInitialConditions, BashirovModel,
                                              BashirovParameters, bashirov_system)
from gyrocompass_sim.physics.bashirov_averaged import (
    BashirovAveragedModel, averaged_rates, decompose, first_integral, nutation_amplitude,
    nutation_frequency, nutation_invariant, reconstruct, slow_frequency_omega1)
from gyrocompass_sim.physics.bashirov_periods import (nutation_frequency_from_trace,
                                                      slow_period_quadrature, tilt_range)

LAT = math.radians(45.0)
DEFAULT = BashirovParameters()
SYSTEM = bashirov_system(DEFAULT, LAT)
ALPHA0 = math.radians(60.0)
RELEASED = BashirovInitialConditions(azimuth_rad=ALPHA0, nutation='excited')
# I2 != I3 and a nutation, so that h1(n) and B(n) vary: every term of (4.3)-(4.10) counts.
UNEVEN = dataclasses.replace(SYSTEM, I2=0.6 * SYSTEM.I3)
N_BIG = 5e-8


def inertia_correction(system):
    """B G / (2 h^2): the lengthening of the slow period by the element's inertia, which
    (4.9)-(4.10) drop (see test_bashirov_periods.inertia_correction)."""
    return float(system.B(0.0)) * system.G / (2.0 * system.h ** 2)


def K(J1, phi1, J2, s):
    """Bashirov (1983) eq. (4.3) without eps^3 K2, in the time tau = t h / C."""
    B = s.A3 + s.I3 + (s.I2 - s.I3) * J1 ** 2
    r = np.sqrt(1.0 - J1 ** 2)
    return (J2 * s.C * r / np.sqrt(s.I1 * B) - s.epsilon_sq * (
        math.cos(s.latitude_rad) * np.cos(phi1) * r + J1 * math.sin(s.latitude_rad)) - s.a * r)


@pytest.mark.parametrize('phi1,n', [(0.3, 0.02), (-2.0, -0.4), (1.2, 0.9)])
def test_averaged_equations_are_hamiltons_equations_of_4_3(phi1, n):
    # (4.4)-(4.5) from K of (4.3) with J1 = sin n and J2 = N / (2 sqrt(I1)) (the action of
    # the nutation in the scaled variables (2.6), see bashirov_averaged's docstring);
    # central differences with step 1e-6: error ~1e-12 of the rates.
    s = UNEVEN
    J1, J2 = math.sin(n), N_BIG / (2.0 * math.sqrt(s.I1))
    d = 1e-6
    dphi1_dtau = (K(J1 + d, phi1, J2, s) - K(J1 - d, phi1, J2, s)) / (2 * d)
    dJ1_dtau = -(K(J1, phi1 + d, J2, s) - K(J1, phi1 - d, J2, s)) / (2 * d)
    dtheta_dtau = (K(J1, phi1, J2 + d * J2, s) - K(J1, phi1, J2 - d * J2, s)) / (2 * d * J2)
    to_seconds = s.h / s.C
    rates = averaged_rates(phi1, n, s, N_BIG)
    assert rates[0] == pytest.approx(to_seconds * dphi1_dtau, rel=1e-7)
    assert rates[1] == pytest.approx(to_seconds * dJ1_dtau / math.cos(n), rel=1e-7)  # (4.9)
    assert rates[2] == pytest.approx(to_seconds * dtheta_dtau, rel=1e-7)            # omega2
    assert rates[2] == pytest.approx(nutation_frequency(n, s), rel=1e-15)


@pytest.mark.parametrize('n', [0.05, -0.3, 0.8])
def test_omega1_of_4_5_is_the_derivative_of_k0(n):
    s = UNEVEN
    J1, J2 = math.sin(n), N_BIG / (2.0 * math.sqrt(s.I1))
    d = 1e-6

    def K0(j1):
        B = s.A3 + s.I3 + (s.I2 - s.I3) * j1 ** 2
        return J2 * s.C * math.sqrt((1 - j1 ** 2) / (s.I1 * B))

    omega1 = s.h / s.C * (K0(J1 + d) - K0(J1 - d)) / (2 * d)
    assert slow_frequency_omega1(n, N_BIG, s) == pytest.approx(omega1, rel=1e-7)
    assert slow_frequency_omega1(n, 0.0, s) == 0.0


def test_first_integral_4_8_holds_along_the_averaged_motion():
    # (4.8) is the integral of (4.9)-(4.10): along an integration at rtol 1e-12 it stays
    # within 1e-9 of k1, the range of h2 over the orbits: errors of ~1e-12 rad in
    # (phi1, n) move E by ~a 1e-12 = 6e-10 k1 (h2 itself is ~a = 580 k1).
    params = dataclasses.replace(DEFAULT, casing_inertia_kgm2=(2.5e-3, 1.0e-3, 2.5e-3))
    ic = BashirovInitialConditions(azimuth_rad=2.0, tilt_rad=0.03, nutation='excited')
    model = BashirovAveragedModel(params, LAT, ic, rtol=1e-12)
    s, N = model.system, model.nutation_invariant
    assert N > 0.0
    out = model.advance(np.linspace(0.0, 20_000.0, 401))
    h2 = first_integral(-out['slow_alpha'], out['slow_beta'], s, N)
    assert np.ptp(out['slow_beta']) > 0.05                 # the orbit really is travelled
    assert np.max(np.abs(h2 - h2[0])) < 1e-9 * s.k1


@pytest.mark.parametrize('theta', [0.0, 1.0, -2.5])
def test_decompose_inverts_reconstruct(theta):
    s = SYSTEM
    N = float(nutation_invariant(2e-4, 0.05, s))
    state = reconstruct(-0.8, 0.05, theta, s, N)
    phi1, n, th, N2 = decompose(*state, s)
    # first order in the nutation amplitude: the slow rates at the centre versus at the
    # nutating point differ by ~amplitude * d(rate)/d(angle), a relative 1e-4 here
    assert phi1 == pytest.approx(-0.8, abs=1e-10)
    assert n == pytest.approx(0.05, abs=1e-10)
    assert math.remainder(th - theta, 2 * math.pi) == pytest.approx(0.0, abs=1e-6)
    assert N2 == pytest.approx(N, rel=1e-6)


def test_nutation_amplitude_follows_4_12():
    s = UNEVEN
    a0 = float(nutation_amplitude(0.0, N_BIG, s))
    for n in (0.3, -0.7):
        expected = a0 * (1.0 / math.cos(n) * math.sqrt(s.B(0.0) / s.B(n))) ** 0.5
        assert nutation_amplitude(n, N_BIG, s) == pytest.approx(expected, rel=1e-14)


# --------------------------------------------------------------------------------------
# Against the full equations.
# --------------------------------------------------------------------------------------

def test_averaged_model_agrees_with_the_full_one_over_a_slow_period():
    # The realistic compass released at rest 60 deg east. The averaged model drops the
    # inertia correction B G / (2 h^2) (3.4e-5) of the period, so its phase drifts by
    # 2 pi (t/T) times that: the azimuths part by at most that times the amplitude (and
    # the tilts, times the tilt half-range), 20 % margin, plus 1e-6 for the nutation.
    # With the averaged clock slowed by that correction, they agree to 5e-6 rad.
    s = SYSTEM
    period = slow_period_quadrature(s, -ALPHA0, 0.0)
    t = np.arange(0.0, period, 1.0)
    full = BashirovModel(DEFAULT, LAT, RELEASED).advance(t)
    avg = BashirovAveragedModel(DEFAULT, LAT, RELEASED).advance(t)
    corr = inertia_correction(s)
    drift = 2.0 * math.pi * t / period * corr
    n1, n2 = tilt_range(s, -ALPHA0, 0.0)
    assert np.all(np.abs(full['alpha'] - avg['alpha']) <= 1.2 * drift * 1.05 + 1e-6)
    assert np.all(np.abs(full['beta'] - avg['beta']) <= 1.2 * drift * 0.5 * (n2 - n1) + 1e-6)
    assert np.max(np.abs(full['alpha'] - avg['alpha'])) > 0.5 * drift[-1]   # the drift is real
    slowed = BashirovAveragedModel(DEFAULT, LAT, RELEASED).advance(t / (1.0 + corr))
    assert np.max(np.abs(full['alpha'] - slowed['alpha'])) < 5e-6
    assert np.max(np.abs(full['beta'] - slowed['beta'])) < 5e-6
    rel_h = np.abs(full['hamiltonian'] - slowed['hamiltonian']) / (s.h * s.u2)
    assert np.max(rel_h) < 1e-3       # the same slow orbit: energy level within 1e-3 of h u2


@pytest.fixture(scope='module')
def released_window():
    """The first 0.2 s after release at rest, sampled at 10 kHz (18 samples per nutation
    period). rtol 1e-13: at the simulator's 1e-10 the integrator resolves the slow motion
    but not the 1e-7-rad nutation (its local error control reaches ~1e-10 rad), which
    it gradually damps and dephases."""
    t = np.arange(0.0, 0.2, 1e-4)
    full = BashirovModel(DEFAULT, LAT, RELEASED, rtol=1e-13).advance(t)
    avg = BashirovAveragedModel(DEFAULT, LAT, RELEASED).advance(t)
    return t, full, avg


def test_nutation_of_4_12_matches_the_full_trace(released_window):
    # Release at rest excites a nutation of ~1.2e-7 rad; (4.12) with the amplitude and
    # phase of bashirov_averaged.decompose must reproduce it to 2 % (first order in the
    # nutation, and in omega_slow / omega2 ~ 1e-5; the frequency error 3e-5 costs 2e-3
    # rad of phase in 0.2 s).
    t, full, avg = released_window
    for key, slow in (('alpha', 'slow_alpha'), ('beta', 'slow_beta')):
        nutation = np.max(np.abs(full[key] - avg[slow]))
        assert 5e-8 < nutation < 5e-7
        assert np.max(np.abs(full[key] - avg[key])) < 0.02 * nutation
    for key in ('alpha_rate', 'beta_rate'):
        scale = np.max(np.abs(full[key]))
        assert np.max(np.abs(full[key] - avg[key])) < 0.02 * scale


def test_nutation_frequency_in_the_trace_is_omega2_of_4_12(released_window):
    # (4.12) neglects the O(a) correction of the nutation frequency, which the same
    # characteristic equation as for the slow period puts at +B G / (2 h^2) (3.4e-5):
    # the trace must show omega2 (1 + that) to 10 % of the correction.
    t, full, _ = released_window
    omega2 = float(nutation_frequency(np.mean(full['beta']), SYSTEM))
    corr = inertia_correction(SYSTEM)
    for key in ('alpha', 'beta'):
        measured = nutation_frequency_from_trace(t, full[key])
        assert abs(measured / omega2 - 1.0) < 1e-4
        assert measured / omega2 - 1.0 == pytest.approx(corr, rel=0.1)


def test_start_on_the_slow_motion_has_no_nutation(released_window):
    # 'none' starts on the first-order slow manifold: what is left is ~1e-13 rad against
    # the ~1e-7 rad that release at rest excites; the bound is 1e-3 of the latter.
    t, excited, _ = released_window
    quiet = BashirovModel(DEFAULT, LAT, dataclasses.replace(RELEASED, nutation='none'),
                          rtol=1e-13).advance(t)
    tc = (t - t.mean()) / 0.1

    def ripple(x):
        return np.max(np.abs(x - np.polyval(np.polyfit(tc, x, 6), tc)))

    for key in ('alpha', 'beta'):
        assert ripple(excited[key]) > 5e-8
        assert ripple(quiet[key]) < 1e-3 * ripple(excited[key])

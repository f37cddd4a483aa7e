"""The compiled DOP853 integrator: against scipy's DOP853, against its numpy fallback,
resumable and deterministic."""

import math

import numpy as np
import pytest
from scipy.integrate import DOP853, solve_ivp

from gyrocompass_sim.physics import integrate
from gyrocompass_sim.physics.bashirov import (BashirovInitialConditions, BashirovModel,
                                              BashirovParameters, bashirov_system,
                                              initial_state)
from gyrocompass_sim.physics.bashirov_averaged import BashirovAveragedModel

LAT = math.radians(45.0)
SYSTEM = bashirov_system(BashirovParameters(), LAT)
Y0 = initial_state(SYSTEM, BashirovInitialConditions(azimuth_rad=math.radians(60.0)))
ATOL = 1e-10 * np.array([1.0, 1.0, SYSTEM.h, SYSTEM.h])


def scipy_rhs(t, y):
    return integrate.eom_full(y[0], y[1], y[2], y[3], SYSTEM.vector)


def test_takes_the_same_steps_as_scipys_dop853():
    # Same tableau, error norm and step control as scipy's DOP853: from the same first
    # step the two walk the same step sequence. Not to the bit: the error estimate is a
    # difference of stages ~1e-12 of their size, so the ulp-level differences of numpy's
    # dot products move each step size by ~1e-12 relative. After 400 steps the times
    # agree to 1e-9 and the states to the local error of the last step (1e-12).
    h0 = 1e-4
    ref = DOP853(scipy_rhs, 0.0, Y0, 1e9, rtol=1e-10, atol=ATOL, first_step=h0)
    for _ in range(400):
        ref.step()
    ours = integrate.Dop853(integrate.MODEL_FULL, SYSTEM.vector, 0.0, Y0, 1e-10, ATOL,
                            first_step_s=h0)
    y = ours.advance(np.array([ref.t * (1.0 - 1e-9)]))[0]
    assert ours.steps == 400
    assert ours.t_s == pytest.approx(ref.t, rel=1e-9)
    y = ours.advance(np.array([ref.t]))[0]
    assert np.allclose(y[:2], ref.y[:2], rtol=0.0, atol=1e-12)
    assert np.allclose(y[2:], ref.y[2:], rtol=0.0, atol=1e-12 * SYSTEM.h)


def test_dense_output_matches_scipys_dense_output():
    # solve_ivp's t_eval uses the same 7th-order DOP853 interpolant (Hairer's contd8).
    # scipy's end of the interval lies beyond the last output, so that it does not clip
    # the step holding it (ours never clips).
    t = np.linspace(0.0, 2.0, 301)
    sol = solve_ivp(scipy_rhs, (0.0, 3.0), Y0, method='DOP853', rtol=1e-10, atol=ATOL,
                    t_eval=t, first_step=1e-4)
    ours = integrate.Dop853(integrate.MODEL_FULL, SYSTEM.vector, 0.0, Y0, 1e-10, ATOL,
                            first_step_s=1e-4)
    Y = ours.advance(t)
    assert np.allclose(Y[:, :2], sol.y[:2].T, rtol=0.0, atol=1e-13)
    assert np.allclose(Y[:, 2:], sol.y[2:].T, rtol=0.0, atol=1e-13 * SYSTEM.h)


@pytest.mark.parametrize('model_cls,duration_s', [(BashirovModel, 1.5),
                                                  (BashirovAveragedModel, 3.0e4)])
def test_compiled_and_numpy_fallback_agree(model_cls, duration_s):
    # One algorithm, two executions: the same steps, and the same numbers up to the
    # last-bit differences numba's and numpy's sin/cos may have (1e-13 of the state).
    ic = BashirovInitialConditions(azimuth_rad=math.radians(60.0), tilt_rad=0.01)
    t = np.linspace(0.0, duration_s, 41)
    fast = model_cls(BashirovParameters(), LAT, ic, backend='compiled')
    slow = model_cls(BashirovParameters(), LAT, ic, backend='numpy')
    a, b = fast.advance(t), slow.advance(t)
    assert fast.stats == slow.stats
    assert fast.stats['steps'] > 20
    for key in a:
        scale = np.max(np.abs(a[key]))
        assert np.allclose(a[key], b[key], rtol=0.0, atol=1e-13 * scale), key


@pytest.mark.parametrize('model_cls', [BashirovModel, BashirovAveragedModel])
def test_split_calls_give_the_bits_of_one_call(model_cls):
    # The integrator steps freely and keeps the last step's interpolant, so how the
    # simulator blocks its sample times cannot change a bit.
    ic = BashirovInitialConditions(azimuth_rad=-1.2, nutation='excited')
    t = np.arange(0.0, 120.0, 0.1)
    one = model_cls(BashirovParameters(), LAT, ic).advance(t)
    split = model_cls(BashirovParameters(), LAT, ic)
    parts = [split.advance(t[i:i + 97]) for i in range(0, t.size, 97)]
    for key in one:
        assert np.array_equal(one[key], np.concatenate([p[key] for p in parts])), key


def test_same_calls_same_bits():
    ic = BashirovInitialConditions(azimuth_rad=0.7, tilt_rad=-0.02, nutation='none')
    t = np.arange(0.0, 30.0, 0.1)
    a = BashirovModel(BashirovParameters(), LAT, ic).advance(t)
    b = BashirovModel(BashirovParameters(), LAT, ic).advance(t)
    for key in a:
        assert np.array_equal(a[key], b[key]), key


def test_a_time_before_the_last_step_is_refused():
    d = integrate.Dop853(integrate.MODEL_FULL, SYSTEM.vector, 0.0, Y0, 1e-10, ATOL)
    d.advance(np.array([10.0]))
    with pytest.raises(RuntimeError, match='before the last step'):
        d.advance(np.array([1.0]))


def test_step_limit_is_reported():
    d = integrate.Dop853(integrate.MODEL_FULL, SYSTEM.vector, 0.0, Y0, 1e-10, ATOL)
    with pytest.raises(RuntimeError, match='step limit'):
        d.advance(np.array([100.0]), max_steps=10)


def test_unknown_backend_is_refused():
    with pytest.raises(ValueError, match="backend = 'gpu'"):
        integrate.Dop853(integrate.MODEL_FULL, SYSTEM.vector, 0.0, Y0, 1e-10, ATOL,
                         backend='gpu')

"""Exact sampled simulation of continuous periodic systems."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from periodic import ContinuousPeriodicSystem, InvalidArgumentError
from periodic.simulation.continuous import forced_response_continuous, white_noise_response_continuous


def _periodic_scalar():
    return ContinuousPeriodicSystem(
        lambda t: np.reshape(-1.0 - 0.5 * np.cos(2 * np.pi * np.asarray(t)), np.shape(t) + (1, 1)),
        lambda t: np.reshape(1.0 + 0.3 * np.sin(2 * np.pi * np.asarray(t)), np.shape(t) + (1, 1)),
        period=1.0,
    )


def test_forced_response_matches_an_independent_integrator(rng):
    sys = _periodic_scalar()
    steps = 20
    u = rng.standard_normal((60, 1))
    t, x, y = forced_response_continuous(sys, u, steps=steps, x0=[0.5])

    def rhs(s, xs):
        k = min(int(s * steps + 1e-12), u.shape[0] - 1)
        return sys.A(s) @ xs + sys.B(s) @ u[k]

    ref = solve_ivp(rhs, (0, t[-1]), [0.5], t_eval=t, method="DOP853", rtol=1e-12, atol=1e-14, max_step=1 / steps)
    np.testing.assert_allclose(x[:, 0], ref.y[0], rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(y[:, 0], x[:-1, 0])  # C = I, D = 0


def test_white_noise_stationary_variance_ou_process():
    """dx = -a x dt + dw with intensity W: stationary variance W / (2 a) (closed form)."""
    a, W = 2.0, 3.0
    sys = ContinuousPeriodicSystem(-a * np.eye(1), np.eye(1), period=1.0)
    _, x = white_noise_response_continuous(sys, steps=10, periods=4000, intensity=W * np.eye(1), rng=11)
    var = x[1000:, 0].var()
    assert var == pytest.approx(W / (2 * a), rel=0.05)  # ~40k correlated samples: a few % spread


def test_bad_arguments():
    sys = _periodic_scalar()
    with pytest.raises(InvalidArgumentError) as info:
        white_noise_response_continuous(sys, steps=0, periods=1)
    assert info.value.argument == "steps"
    with pytest.raises(InvalidArgumentError) as info:
        forced_response_continuous(sys, np.zeros((4, 2)), steps=4)
    assert info.value.argument == "u"

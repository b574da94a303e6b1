"""Simulation of discrete periodic systems against closed forms and independent simulators.

References: the Markov parameters of the lifted system (products formed by
:func:`periodic.transforms.lifting.lift`), python-control's ``forced_response`` of the lifted LTI
system, the scalar closed form, and, for white noise, the forward periodic Lyapunov
solution (a statistical check with a batch-means error bar, seeded).
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from periodic import DiscretePeriodicSystem, InvalidArgumentError
from periodic.equations.discrete_lyapunov import periodic_lyapunov_forward
from periodic.transforms.lifting import lift
from periodic.simulation.discrete import simulate, white_noise_response


def _system(seed=0, N=3, n=3, m=2, p=2, radius=0.9):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((N, n, n))
    A = radius * A / np.linalg.norm(A, 2, axis=(1, 2))[:, None, None]
    return DiscretePeriodicSystem(
        A, rng.standard_normal((N, n, m)), rng.standard_normal((N, p, n)), rng.standard_normal((N, p, m))
    )


def test_impulse_response_equals_lifted_markov_parameters():
    s = _system()
    N, m, p = s.period, s.n_inputs, s.n_outputs
    L = lift(s)
    periods = 4
    for l in range(N):  # impulse at time l (phase l)
        for col in range(m):
            u = np.zeros((periods * N, m))
            u[l, col] = 1.0
            _, y = simulate(s, u)
            # Lifted: ybar_0 = Dbar ubar_0, ybar_j = Cbar Phi^{j-1} Bbar ubar_0.
            ubar = u[:N].reshape(-1)
            expected = [L.D @ ubar]
            state = L.B @ ubar
            for _ in range(1, periods):
                expected.append(L.C @ state)
                state = L.A @ state
            np.testing.assert_allclose(y.reshape(periods, N * p), np.array(expected), rtol=1e-12, atol=1e-14)


def test_forced_response_equals_python_control_on_lifted_system():
    s = _system(1, N=4)
    N, m, p = s.period, s.n_inputs, s.n_outputs
    rng = np.random.default_rng(2)
    periods = 6
    u = rng.standard_normal((periods * N, m))
    x0 = rng.standard_normal(s.n_states)
    x, y = simulate(s, u, x0=x0)
    resp = control.forced_response(lift(s), U=u.reshape(periods, N * m).T, X0=x0)
    np.testing.assert_allclose(y.reshape(periods, N * p), resp.outputs.T, rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(x[:-1:N], resp.states.T, rtol=1e-11, atol=1e-12)  # x_{jN}, j < periods


def test_scalar_free_response_closed_form():
    a = np.array([0.5, -2.0, 1.5])
    s = DiscretePeriodicSystem(a[:, None, None], np.zeros((3, 1, 1)), np.full((3, 1, 1), 2.0))
    x, y = simulate(s, np.zeros(7), x0=[1.0], k0=1)  # phases 1, 2, 0, 1, 2, 0, 1
    expected = np.cumprod(np.concatenate([[1.0], a[(1 + np.arange(7)) % 3]]))
    np.testing.assert_allclose(x[:, 0], expected, rtol=1e-15)
    np.testing.assert_allclose(y[:, 0], 2.0 * expected[:-1], rtol=1e-15)


def test_phase_k0_equals_shifted_system():
    s = _system(3, N=5)
    u = np.random.default_rng(4).standard_normal((13, s.n_inputs))
    x0 = np.ones(s.n_states)
    x1, y1 = simulate(s, u, x0=x0, k0=3)
    x2, y2 = simulate(s.shifted(3), u, x0=x0)
    x3, y3 = simulate(s, u, x0=x0, k0=3 + 2 * s.period)
    np.testing.assert_array_equal(x1, x2)
    np.testing.assert_array_equal(y1, y2)
    np.testing.assert_array_equal(x1, x3)
    np.testing.assert_array_equal(y1, y3)


def test_shapes_and_short_runs():
    s = _system(5, N=4, n=3, m=1, p=2)
    x, y = simulate(s, np.ones(2))  # (steps,) accepted for m = 1; fewer steps than N
    assert x.shape == (3, 3) and y.shape == (2, 2)
    x, y = simulate(s, np.zeros((0, 1)), x0=np.ones(3))
    assert x.shape == (1, 3) and y.shape == (0, 2)


def test_white_noise_covariance_matches_forward_dple():
    # Steady-state covariance of x_k at phase i is P_i, P_{i+1} = A_i P_i A_i^T + B_i W B_i^T.
    s = _system(6, N=3, n=2, m=2, p=1, radius=0.7)
    W = np.array([[2.0, 0.5], [0.5, 1.0]])
    N = s.period
    P = periodic_lyapunov_forward(s.A, s.B @ W @ s.B.transpose(0, 2, 1))
    burn, periods, batches = 60, 60_000, 20
    x, _, w = white_noise_response(s, N * (burn + periods), covariance=W, rng=np.random.default_rng(7))
    assert w.shape == (N * (burn + periods), 2)
    np.testing.assert_allclose(np.cov(w.T), W, rtol=0.03)
    for i in range(N):
        xi = x[N * burn + i : -1 : N][:periods]  # samples at phase i after the transient
        outer = np.einsum("ti,tj->tij", xi, xi).reshape(batches, -1, 2, 2).mean(axis=1)
        estimate = outer.mean(axis=0)
        stderr = outer.std(axis=0, ddof=1) / np.sqrt(batches)  # batch means absorb the correlation
        assert np.all(np.abs(estimate - P[i]) < 5.0 * stderr + 1e-12)
        assert np.linalg.norm(estimate - P[i]) < 0.03 * np.linalg.norm(P[i])


def test_white_noise_is_reproducible_and_accepts_scalar_covariance():
    s = _system(8, m=2)
    a = white_noise_response(s, 50, covariance=0.5, rng=123)
    b = white_noise_response(s, 50, covariance=0.5 * np.eye(2), rng=np.random.default_rng(123))
    for u, v in zip(a, b):
        np.testing.assert_array_equal(u, v)


@pytest.mark.parametrize(
    "call,name",
    [
        (lambda s: simulate(s.A, np.zeros((3, 2))), "system"),
        (lambda s: simulate(s, np.zeros((3, 3))), "u"),
        (lambda s: simulate(s, np.zeros(3)), "u"),
        (lambda s: simulate(s, np.full((3, 2), np.nan)), "u"),
        (lambda s: simulate(s, np.zeros((3, 2)), x0=np.zeros(2)), "x0"),
        (lambda s: simulate(s, np.zeros((3, 2)), x0=[np.inf, 0, 0]), "x0"),
        (lambda s: simulate(s, np.zeros((3, 2)), k0=0.5), "k0"),
        (lambda s: white_noise_response(s, -1, covariance=1.0, rng=0), "steps"),
        (lambda s: white_noise_response(s, 10, covariance=-1.0, rng=0), "covariance"),
        (lambda s: white_noise_response(s, 10, covariance=np.eye(3), rng=0), "covariance"),
        (lambda s: white_noise_response(s, 10, covariance=[[1.0, 0.5], [0.0, 1.0]], rng=0), "covariance"),
        (lambda s: white_noise_response(s, 10, covariance=[[1.0, 2.0], [2.0, 1.0]], rng=0), "covariance"),
        (lambda s: white_noise_response(s, 10, covariance=1.0, rng=None), "rng"),
    ],
)
def test_bad_arguments_are_named(call, name):
    with pytest.raises(InvalidArgumentError) as info:
        call(_system())
    assert info.value.argument == name

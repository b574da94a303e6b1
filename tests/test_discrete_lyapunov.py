"""Discrete periodic Lyapunov equations: closed forms, independent solvers, self-checks.

Reference values come from (i) scipy's LTI solver for an LTI system repeated N times,
(ii) the scalar closed form, (iii) a dense Kronecker solve of the whole cyclic system
(n^2 N unknowns, independent of both methods), and (iv) exact periodic coordinate
changes.  Every random matrix is drawn from a seeded generator.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from periodic import InvalidArgumentError, NumericalError, SelfCheckError
from periodic.equations import discrete_lyapunov as dl
from periodic.equations.discrete_lyapunov import (
    LyapunovReport,
    SingularLyapunovError,
    forward_residuals,
    periodic_lyapunov_forward,
    periodic_lyapunov_reverse,
)

METHODS = ("generator", "cyclic")


def _random_stable(rng, N, n, radius=0.9):
    A = rng.standard_normal((N, n, n))
    return radius * A / np.linalg.norm(A, 2, axis=(1, 2))[:, None, None]


def _gram(rng, N, n, m=2):
    B = rng.standard_normal((N, n, m))
    return B @ B.transpose(0, 2, 1)


def _orthogonal(rng, n):
    q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return q


def _dense_forward(A, G):
    """Solve S_{k+1} - A_k S_k A_k^T = G_k as one dense (N n^2)-by-(N n^2) system."""
    N, n, _ = A.shape
    q = n * n
    K = np.eye(N * q)
    for k in range(N):
        nxt = (k + 1) % N
        K[nxt * q : (nxt + 1) * q, k * q : (k + 1) * q] -= np.kron(A[k], A[k])  # row-major vec
    rhs = np.concatenate([G[(k - 1) % N].ravel() for k in range(N)])
    return np.linalg.solve(K, rhs).reshape(N, n, n)


def _relerr(X, Y):
    return np.linalg.norm(X - Y) / np.linalg.norm(Y)


@pytest.mark.parametrize("method", METHODS + ("auto",))
def test_lti_embedding_equals_scipy_at_every_k(method):
    # An LTI system repeated N times: S_k = the LTI solution of A S A^T - S + G = 0 for all k.
    rng = np.random.default_rng(0)
    n, N = 5, 4
    A1 = _random_stable(rng, 1, n)[0]
    G1 = _gram(rng, 1, n)[0]
    A, G = np.broadcast_to(A1, (N, n, n)), np.broadcast_to(G1, (N, n, n))
    S = periodic_lyapunov_forward(A, G, method=method)
    P = periodic_lyapunov_reverse(A, G, method=method)
    S_lti = sla.solve_discrete_lyapunov(A1, G1)  # A X A^T - X + G = 0
    P_lti = sla.solve_discrete_lyapunov(A1.T, G1)  # A^T X A - X + G = 0
    for k in range(N):
        assert _relerr(S[k], S_lti) < 1e-12
        assert _relerr(P[k], P_lti) < 1e-12


@pytest.mark.parametrize("method", METHODS)
def test_scalar_closed_form(method):
    # s_{k+1} = a_k^2 s_k + g_k  =>  s_0 = sum_j (prod_{i>j} a_i^2) g_j / (1 - prod_i a_i^2);
    # p_k = a_k^2 p_{k+1} + q_k  =>  p_0 = sum_j (prod_{i<j} a_i^2) q_j / (1 - prod_i a_i^2).
    a = np.array([0.5, 1.7, -0.8, 0.3, 1.1])
    g = np.array([1.0, 0.2, 3.0, 0.5, 2.0])
    N = a.size
    a2 = a**2
    s0 = sum(np.prod(a2[j + 1 :]) * g[j] for j in range(N)) / (1 - np.prod(a2))
    p0 = sum(np.prod(a2[:j]) * g[j] for j in range(N)) / (1 - np.prod(a2))
    S = periodic_lyapunov_forward(a[:, None, None], g[:, None, None], method=method)
    P = periodic_lyapunov_reverse(a[:, None, None], g[:, None, None], method=method)
    assert S[0, 0, 0] == pytest.approx(s0, rel=1e-14)
    assert P[0, 0, 0] == pytest.approx(p0, rel=1e-14)
    for k in range(N):  # the recursions themselves
        assert S[(k + 1) % N, 0, 0] == pytest.approx(a2[k] * S[k, 0, 0] + g[k], rel=1e-14)
        assert P[k, 0, 0] == pytest.approx(a2[k] * P[(k + 1) % N, 0, 0] + g[k], rel=1e-14)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("radius", [0.9, 1.6])
def test_against_dense_kronecker_solve(method, radius):
    # radius 1.6: an unstable (but non-singular) monodromy; the equation is still uniquely solvable.
    rng = np.random.default_rng(1)
    N, n = 4, 3
    A = _random_stable(rng, N, n, radius)
    G = _gram(rng, N, n)
    Q = _gram(rng, N, n)
    S_ref = _dense_forward(A, G)
    # Reverse P_k = A_k^T P_{k+1} A_k + Q_k, through the dense solver of the reversed, transposed data.
    Pr = _dense_forward(A[::-1].transpose(0, 2, 1), Q[::-1])
    P_ref = Pr[(N - np.arange(N)) % N]
    S = periodic_lyapunov_forward(A, G, method=method)
    P = periodic_lyapunov_reverse(A, Q, method=method)
    assert _relerr(S, S_ref) < 1e-11
    assert _relerr(P, P_ref) < 1e-11
    R = P - A.transpose(0, 2, 1) @ np.roll(P, -1, axis=0) @ A - Q
    assert np.linalg.norm(R) < 1e-12 * np.linalg.norm(P)


def test_generator_and_cyclic_agree_on_benign_cases():
    rng = np.random.default_rng(2)
    for N, n in [(1, 4), (2, 3), (7, 6)]:
        A = _random_stable(rng, N, n)
        G = _gram(rng, N, n)
        Sg, rg = periodic_lyapunov_forward(A, G, method="generator", return_info=True)
        Sc, rc = periodic_lyapunov_forward(A, G, method="cyclic", return_info=True)
        assert _relerr(Sc, Sg) < 1e-12
        assert rg.max_residual < 1e-14 and rc.max_residual < 1e-14
        Pg = periodic_lyapunov_reverse(A, G, method="generator")
        Pc = periodic_lyapunov_reverse(A, G, method="cyclic")
        assert _relerr(Pc, Pg) < 1e-12


@pytest.mark.parametrize("method", METHODS)
def test_report_gives_residual_of_every_equation(method):
    rng = np.random.default_rng(3)
    N, n = 6, 4
    A = _random_stable(rng, N, n)
    G = _gram(rng, N, n)
    S, report = periodic_lyapunov_forward(A, G, method=method, return_info=True)
    assert isinstance(report, LyapunovReport) and report.method == method and report.fallback is None
    assert report.residuals.shape == (N,)
    np.testing.assert_allclose(report.residuals, forward_residuals(A, G, S), rtol=1e-12, atol=1e-30)
    assert report.max_residual < 1e-14
    assert report.asymmetry < 1e-14
    np.testing.assert_array_equal(S, S.transpose(0, 2, 1))
    assert np.all(np.linalg.eigvalsh(S) > 0)  # stable system, G > 0 on the reachable space
    with pytest.raises(ValueError):
        report.residuals[0] = 1.0  # read-only
    # Reverse: residual k belongs to P_k = A_k^T P_{k+1} A_k + Q_k.
    P, rrep = periodic_lyapunov_reverse(A, G, method=method, return_info=True)
    At = A.transpose(0, 2, 1)
    Pn = np.roll(P, -1, axis=0)
    fro = lambda X: np.linalg.norm(X, axis=(1, 2))  # noqa: E731
    own = fro(P - At @ Pn @ A - G) / (fro(P) + fro(A) ** 2 * fro(Pn) + fro(G))
    np.testing.assert_allclose(rrep.residuals, own, rtol=1e-8, atol=1e-30)


def _ill_conditioned(seed, scale):
    """N = 3, A_k = T_{k+1} Ab_k T_k^{-1} with T_0 = T_2 = I and cond(T_1) = scale.

    A_0 and A_1 have norms ~ sqrt(scale); their product A_1 A_0 = Ab_1 Ab_0 has norm < 1,
    so forming it cancels ~log10(scale) digits.  G_k = T_{k+1} Gb_k T_{k+1}^T.
    """
    rng = np.random.default_rng(seed)
    N, n = 3, 4
    Ab = _random_stable(rng, N, n, 0.9)
    T = [np.eye(n) for _ in range(N + 1)]
    T[1] = _orthogonal(rng, n) @ np.diag(np.logspace(np.log10(scale) / 2, -np.log10(scale) / 2, n)) @ _orthogonal(rng, n)
    A = np.array([T[k + 1] @ Ab[k] @ np.linalg.inv(T[k]) for k in range(N)])
    Gb = _gram(rng, N, n)
    G = np.array([T[k + 1] @ Gb[k] @ T[k + 1].T for k in range(N)])
    return A, 0.5 * (G + G.transpose(0, 2, 1))


@pytest.mark.parametrize("seed,scale", [(0, 1e10), (1, 1e10), (2, 1e12)])
def test_ill_conditioned_factors_cyclic_keeps_residual_small(seed, scale):
    A, G = _ill_conditioned(seed, scale)
    norms = np.linalg.norm(A, 2, axis=(1, 2))
    assert 1e4 < norms[:2].min() and norms.max() < 1e6
    _, gen = periodic_lyapunov_forward(A, G, method="generator", tol=np.inf, return_info=True)
    _, cyc = periodic_lyapunov_forward(A, G, method="cyclic", return_info=True)
    # Measured: generator 1e-2 .. 5e-1 on the wrap-around equation k = N-1, cyclic <= 2e-14.
    assert cyc.max_residual < 1e-12
    assert gen.residuals[:-1].max() < 1e-14  # the recursion equations hold by construction...
    assert gen.residuals[-1] > 1e-4  # ...the wrap-around one does not
    _, auto = periodic_lyapunov_forward(A, G, return_info=True)
    assert auto.method == "cyclic" and "generator" in auto.fallback and auto.max_residual < 1e-12
    with pytest.raises(SelfCheckError, match="equation k=2"):
        periodic_lyapunov_forward(A, G, method="generator")


def test_auto_refuses_unaffordable_fallback(monkeypatch):
    A, G = _ill_conditioned(0, 1e10)
    monkeypatch.setattr(dl, "CYCLIC_MEMORY_LIMIT", 0)
    with pytest.raises(SelfCheckError, match="GB"):
        periodic_lyapunov_forward(A, G)


@pytest.mark.parametrize("method", METHODS + ("auto",))
@pytest.mark.parametrize(
    "A",
    [
        np.array([np.diag([2.0, 0.3]), np.diag([1.0, 1.0 / 0.6])]),  # mu = 2 and 0.5
        np.array([[[0.0, -1.0], [1.0, 0.0]]] * 3),  # rotation by 90 deg: |mu| = 1, mu * conj(mu) = 1
        np.array([[[-1.0]], [[1.0]]]),  # mu = -1, mu^2 = 1
    ],
    ids=["reciprocal-pair", "unit-circle", "minus-one"],
)
def test_reciprocal_multipliers_raise(method, A):
    N, n, _ = A.shape
    G = np.broadcast_to(np.eye(n), (N, n, n))
    with pytest.raises(SingularLyapunovError, match="reciprocal") as info:
        periodic_lyapunov_forward(A, G, method=method)
    assert isinstance(info.value, NumericalError)
    with pytest.raises(SingularLyapunovError):
        periodic_lyapunov_reverse(A, G, method=method)


@pytest.mark.parametrize("method", METHODS + ("auto",))
def test_overflowing_solution_raises_instead_of_returning_inf(method):
    # s_{k+1} = a_k^2 s_k + 1 with a_0 = a_1 = 1e100: s_2 ~ 1e400 is not representable
    # (the data and the multiplier 0.5 are harmless).
    A = np.array([[[1e100]], [[1e100]], [[0.5e-200]]])
    G = np.ones((3, 1, 1))
    with pytest.raises(NumericalError):
        periodic_lyapunov_forward(A, G, method=method, tol=np.inf)


def test_zero_state_dimension():
    S, report = periodic_lyapunov_forward(np.zeros((3, 0, 0)), np.zeros((3, 0, 0)), return_info=True)
    assert S.shape == (3, 0, 0) and report.max_residual == 0.0


_GOOD_A = np.broadcast_to(0.5 * np.eye(2), (3, 2, 2))
_GOOD_G = np.broadcast_to(np.eye(2), (3, 2, 2))


@pytest.mark.parametrize(
    "A,G,kwargs,name",
    [
        (np.eye(2), _GOOD_G, {}, "A"),  # 2-D
        (np.zeros((3, 2, 3)), _GOOD_G, {}, "A"),  # non-square
        (np.where(np.eye(2) > 0, np.nan, 0.0)[None].repeat(3, 0), _GOOD_G, {}, "A"),  # NaN
        (_GOOD_A.astype(complex), _GOOD_G, {}, "A"),  # complex
        ([[[1.0], [2.0, 3.0]]], _GOOD_G, {}, "A"),  # ragged
        (np.zeros((0, 2, 2)), np.zeros((0, 2, 2)), {}, "A"),  # N = 0
        (_GOOD_A, np.ones((2, 2, 2)), {}, "G"),  # wrong period
        (_GOOD_A, np.ones((3, 3, 3)), {}, "G"),  # wrong size
        (_GOOD_A, np.array([[[1.0, 2.0], [0.0, 1.0]]] * 3), {}, "G"),  # not symmetric
        (_GOOD_A, np.full((3, 2, 2), np.inf), {}, "G"),  # inf
        (_GOOD_A, _GOOD_G, {"method": "schur"}, "method"),
        (_GOOD_A, _GOOD_G, {"tol": -1.0}, "tol"),
        (_GOOD_A, _GOOD_G, {"tol": "small"}, "tol"),
    ],
)
def test_bad_arguments_are_named(A, G, kwargs, name):
    with pytest.raises(InvalidArgumentError) as info:
        periodic_lyapunov_forward(A, G, **kwargs)
    assert info.value.argument == name
    expected = "Q" if name == "G" else name
    with pytest.raises(InvalidArgumentError) as info:
        periodic_lyapunov_reverse(A, G, **kwargs)
    assert info.value.argument == expected

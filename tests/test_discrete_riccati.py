"""Tests of periodic/discrete_riccati.py against independent solutions.

Independent references used here:

* the lifted *cyclic* DARE: ``scipy.linalg.solve_discrete_are`` on the Nn-dimensional cyclic
  reformulation (Bittanti & Colaneri, Automatica 36, 2000), whose stabilizing solution is
  block diagonal with block k equal to P_k (control) or Sigma_k (filter);
* ``scipy.linalg.solve_discrete_are`` on an LTI plant embedded with period N;
* plain backward iteration of the recursion (``method="iteration"``: no pencil, no QZ);
* Floquet multipliers from an explicitly formed monodromy (small N only).

All random data come from seeded ``np.random.default_rng`` generators.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.linalg as sla

from periodic.equations.discrete_riccati import (
    RiccatiFilterSolution,
    RiccatiSolution,
    periodic_riccati,
    periodic_riccati_filter,
)
from periodic.errors import ConvergenceError, InvalidArgumentError, NotStabilizingError
from periodic.linalg.reduction import pencil_log_eigenvalues


# -- plants and references ------------------------------------------------------------------


def tr(X):
    return np.swapaxes(X, -1, -2)


def plant_with_multipliers(rng, N, n, m, radii):
    """A_k = T_{k+1} D T_k^{-1} (T_N = T_0): the monodromy is similar to D^N, so the Floquet
    multipliers have exactly the moduli ``radii`` (one per 2x2 rotation block, or per 1x1
    block for an odd last state)."""
    blocks = []
    used = 0
    for r in radii:
        theta = rng.uniform(0.2, 2.5) / N
        g = r ** (1.0 / N)
        if n - used >= 2:
            blocks.append(g * np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]]))
        else:
            blocks.append(np.array([[g]]))
        used += blocks[-1].shape[0]
    D = sla.block_diag(*blocks)
    assert D.shape == (n, n)
    T = np.eye(n) + 0.4 * rng.standard_normal((N, n, n)) / np.sqrt(n)
    A = np.stack([T[(k + 1) % N] @ D @ np.linalg.inv(T[k]) for k in range(N)])
    B = rng.standard_normal((N, n, m))
    return A, B


def weights(rng, N, n, m, state_scale=1.0):
    """Q = C1'C1, R = D12'D12, S = C1'D12 (a jointly PSD weight with S != 0)."""
    p = n + m
    C1 = state_scale * rng.standard_normal((N, p, n))
    D12 = rng.standard_normal((N, p, m))
    return tr(C1) @ C1, tr(D12) @ D12, tr(C1) @ D12


def random_problem(seed, N, n, m):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((N, n, n))
    B = rng.standard_normal((N, n, m))
    return (A, B) + weights(rng, N, n, m)


def cyclic(X):
    """Nr x Nc block matrix with X_j at block (j+1 mod N, j)."""
    N, r, c = X.shape
    Z = np.zeros((N * r, N * c))
    for j in range(N):
        i = (j + 1) % N
        Z[i * r : (i + 1) * r, j * c : (j + 1) * c] = X[j]
    return Z


def diagonal_blocks(X, N, n):
    blocks = np.stack([X[k * n : (k + 1) * n, k * n : (k + 1) * n] for k in range(N)])
    off = X - sla.block_diag(*blocks)
    return blocks, np.linalg.norm(off) / np.linalg.norm(X)


def cyclic_dare(A, B, Q, R, S):
    """Control PDARE from the lifted cyclic DARE; block k of its solution is P_k because
    (cA' P cA)_{kk} = A_k' P_{k+1} A_k for P = blkdiag(P_0..P_{N-1})."""
    N, n, _ = A.shape
    X = sla.solve_discrete_are(cyclic(A), cyclic(B), sla.block_diag(*Q), sla.block_diag(*R), s=sla.block_diag(*S))
    P, off = diagonal_blocks(X, N, n)
    assert off < 1e-10, "the cyclic DARE solution should be block diagonal"
    return P


def cyclic_filter_dare(A, C, Q, R, S):
    """Filter PDARE from the lifted cyclic DARE of (cA', blkdiag(C)'): block k+1 of the
    equation holds A_k Sigma_k A_k' + Q_k, so Q enters as blkdiag(Q_{N-1}, Q_0, ...) and
    S_k sits at block (k+1, k)."""
    N, n, _ = A.shape
    X = sla.solve_discrete_are(
        cyclic(A).T,
        sla.block_diag(*C).T,
        sla.block_diag(*np.roll(Q, 1, axis=0)),
        sla.block_diag(*R),
        s=cyclic(S),
    )
    Sigma, off = diagonal_blocks(X, N, n)
    assert off < 1e-10
    return Sigma


def rel(X, Y):
    return float(np.max(np.linalg.norm(X - Y, axis=(-2, -1)) / np.linalg.norm(Y, axis=(-2, -1))))


def monodromy_spectral_radius(A):
    Phi = np.eye(A.shape[1])
    for a in A:
        Phi = a @ Phi
    return float(np.max(np.abs(np.linalg.eigvals(Phi))))


# -- control form -----------------------------------------------------------------------------


@pytest.mark.parametrize("N,n,m", [(1, 3, 1), (2, 4, 2), (3, 3, 1), (5, 4, 2), (6, 2, 1), (4, 5, 3)])
def test_matches_lifted_cyclic_dare(N, n, m):
    A, B, Q, R, S = random_problem(10 * N + n + m, N, n, m)
    sol = periodic_riccati(A, B, Q, R, S)
    P_ref = cyclic_dare(A, B, Q, R, S)
    assert rel(sol.P, P_ref) < 1e-10
    K_ref = -np.linalg.solve(R + tr(B) @ np.roll(P_ref, -1, 0) @ B, tr(B) @ np.roll(P_ref, -1, 0) @ A + tr(S))
    assert np.max(np.abs(sol.K - K_ref)) < 1e-9 * max(1.0, np.max(np.abs(K_ref)))
    assert sol.max_residual < 1e-12
    assert sol.spectral_radius == pytest.approx(monodromy_spectral_radius(A + B @ sol.K), rel=1e-9)
    assert sol.split.pairing_error < 1e-10
    assert sol.sweeps <= 2


def test_lti_plant_embedded_as_periodic_equals_scipy_dare():
    rng = np.random.default_rng(7)
    n, m, N = 4, 2, 6
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    C1 = rng.standard_normal((n + m, n))
    D12 = rng.standard_normal((n + m, m))
    Q, R, S = C1.T @ C1, D12.T @ D12, C1.T @ D12
    P_ref = sla.solve_discrete_are(A, B, Q, R, s=S)
    sol = periodic_riccati(np.broadcast_to(A, (N, n, n)), B, Q, R, S)
    assert sol.P.shape == (N, n, n) and sol.K.shape == (N, m, n)
    assert rel(sol.P, np.broadcast_to(P_ref, (N, n, n))) < 1e-11
    K_ref = -np.linalg.solve(R + B.T @ P_ref @ B, B.T @ P_ref @ A + S.T)
    assert np.allclose(sol.K, K_ref, rtol=1e-10, atol=1e-10)
    # Closed-loop multipliers are the N-th powers of the DARE closed-loop eigenvalues.
    mu = np.sort(np.abs(np.linalg.eigvals(A + B @ K_ref)) ** N)
    assert np.allclose(np.sort(np.abs(sol.closed_loop_multipliers)), mu, rtol=1e-8, atol=1e-14)


def test_reduction_agrees_with_iteration():
    A, B, Q, R, S = random_problem(3, 5, 4, 2)
    red = periodic_riccati(A, B, Q, R, S)
    it = periodic_riccati(A, B, Q, R, S, method="iteration")
    assert it.method == "iteration" and it.split is None and it.sweeps > 2
    assert rel(red.P, it.P) < 1e-10
    assert np.allclose(red.K, it.K, rtol=1e-9, atol=1e-10)


def test_open_loop_unstable_plant():
    rng = np.random.default_rng(11)
    N, n, m = 4, 5, 2
    A, B = plant_with_multipliers(rng, N, n, m, radii=[3.0, 0.5, 1.8])
    assert monodromy_spectral_radius(A) == pytest.approx(3.0, rel=1e-8)
    Q, R, S = weights(rng, N, n, m)
    sol = periodic_riccati(A, B, Q, R, S)
    assert rel(sol.P, cyclic_dare(A, B, Q, R, S)) < 1e-10
    assert sol.spectral_radius < 1


def test_lightly_damped_plant():
    rng = np.random.default_rng(5)
    N, n, m = 6, 4, 1
    A, B = plant_with_multipliers(rng, N, n, m, radii=[0.997, 0.993])
    assert monodromy_spectral_radius(A) > 0.99
    Q, R, S = weights(rng, N, n, m, state_scale=1e-3)  # cheap state weight: the closed loop stays slow
    sol = periodic_riccati(A, B, Q, R, S)
    assert sol.spectral_radius > 0.99
    assert rel(sol.P, cyclic_dare(A, B, Q, R, S)) < 1e-9
    assert sol.max_residual < 1e-12
    it = periodic_riccati(A, B, Q, R, S, method="iteration")
    assert it.sweeps > 500  # the slow contraction that the reduction avoids
    assert rel(it.P, sol.P) < 1e-8
    with pytest.raises(ConvergenceError):
        periodic_riccati(A, B, Q, R, S, method="iteration", max_sweeps=20)


def test_long_period():
    rng = np.random.default_rng(200)
    N, n, m = 200, 3, 1
    A, B = plant_with_multipliers(rng, N, n, m, radii=[40.0, 0.2])
    Q, R, S = weights(rng, N, n, m)
    sol = periodic_riccati(A, B, Q, R, S)
    assert sol.max_residual < 1e-12
    it = periodic_riccati(A, B, Q, R, S, method="iteration")
    assert rel(sol.P, it.P) < 1e-10
    # Moving the time origin by s samples moves the solution by s samples.
    s = 73
    idx = (np.arange(N) + s) % N
    shifted = periodic_riccati(A[idx], B[idx], Q[idx], R[idx], S[idx])
    assert rel(shifted.P, sol.P[idx]) < 1e-10


def test_multipliers_beyond_one_pencil_fall_back_to_sweeps():
    """N = 1000 random steps: the multipliers span about e^(+-600), more than one 2n x 2n
    pencil resolves; for this seed the QZ split miscounts (5 "stable" eigenvalues).  The
    split is flagged unreliable, the sweeps start from P_N = 0 (the closed loop contracts by
    ~e^(-600) per period) and the result still passes every check.  (Most seeds are split
    correctly even at this length.)"""
    rng = np.random.default_rng(0)
    N, n = 1000, 4
    A = rng.standard_normal((N, n, n))
    B = rng.standard_normal((N, n, 1))
    Q, R = np.eye(n), np.eye(1)
    sol = periodic_riccati(A, B, Q, R)
    assert not sol.split.used and sol.split.n_stable != n
    assert sol.max_residual < 1e-12
    it = periodic_riccati(A, B, Q, R, method="iteration")
    assert rel(sol.P, it.P) < 1e-12


@pytest.mark.parametrize("q,r", [(1e6, 1.0), (1.0, 1e8), (1e-6, 1.0), (1.0, 1e-8)])
def test_badly_scaled_weights(q, r):
    rng = np.random.default_rng(61)
    N, n, m = 10, 4, 2
    A = rng.standard_normal((N, n, n))
    B = rng.standard_normal((N, n, m))
    Q = np.broadcast_to(q * np.eye(n), (N, n, n))
    R = np.broadcast_to(r * np.eye(m), (N, m, m))
    sol = periodic_riccati(A, B, Q, R)
    assert sol.max_residual < 1e-12
    # Reference: backward iteration (the cyclic DARE itself loses block-diagonality, ~1e-7
    # off-diagonal, at R = 1e8).
    assert rel(sol.P, periodic_riccati(A, B, Q, R, method="iteration").P) < 1e-10


def test_singular_input_weight_via_extended_pencil():
    """R = 0 (cheap control) is fine as long as [B; S; R] has full column rank."""
    rng = np.random.default_rng(21)
    N, n, m = 3, 3, 1
    A = rng.standard_normal((N, n, n))
    B = rng.standard_normal((N, n, m))
    Q = np.broadcast_to(np.eye(n), (N, n, n))
    R = np.zeros((N, m, m))
    sol = periodic_riccati(A, B, Q, R)
    assert rel(sol.P, cyclic_dare(A, B, Q, R, np.zeros((N, n, m)))) < 1e-10
    assert sol.split.pairing_error < 1e-10


def test_pencil_matches_textbook_symplectic_pencil_and_closed_loop():
    """The deflated extended pencil has the eigenvalues of the R^{-1} pencil
    L = [[Abar, 0], [-Qbar, I]], M = [[I, G], [0, Abar']], and its n stable ones are the
    closed-loop multipliers."""
    A, B, Q, R, S = random_problem(4, 4, 3, 2)
    Rinv = np.linalg.inv(R)
    Abar = A - B @ Rinv @ tr(S)
    Qbar = Q - S @ Rinv @ tr(S)
    G = B @ Rinv @ tr(B)
    I, Z = np.broadcast_to(np.eye(3), A.shape), np.zeros(A.shape)
    L = np.block([[Abar, Z], [-Qbar, I]])
    M = np.block([[I, G], [Z, tr(Abar)]])
    textbook = np.sort(pencil_log_eigenvalues(L, M).real)
    sol = periodic_riccati(A, B, Q, R, S)
    assert np.allclose(np.sort(sol.split.log_eigenvalues.real), textbook, atol=1e-9)
    assert np.allclose(
        np.sort(sol.split.log_eigenvalues.real[:3]), np.sort(sol.closed_loop_log_multipliers.real), atol=1e-9
    )


def test_constant_weights_broadcast():
    A, B, Q, R, S = random_problem(8, 3, 2, 1)
    sol = periodic_riccati(A, B, np.eye(2), 2.0 * np.eye(1), 0.1 * np.ones((2, 1)))
    ref = cyclic_dare(A, B, np.broadcast_to(np.eye(2), (3, 2, 2)), np.full((3, 1, 1), 2.0), np.full((3, 2, 1), 0.1))
    assert rel(sol.P, ref) < 1e-10


def test_result_is_immutable():
    sol = periodic_riccati(*random_problem(1, 2, 2, 1))
    assert isinstance(sol, RiccatiSolution)
    with pytest.raises(dataclasses.FrozenInstanceError):
        sol.P = None
    with pytest.raises(ValueError):
        sol.P[0, 0, 0] = 1.0


# -- no stabilizing solution ------------------------------------------------------------------


def _uncontrollable_unstable(seed):
    rng = np.random.default_rng(seed)
    N, n = 3, 3
    A = rng.standard_normal((N, n, n))
    A[:, -1, :] = 0.0
    A[:, -1, -1] = 1.3  # the last state is unstable and no input reaches it
    B = rng.standard_normal((N, n, 1))
    B[:, -1, :] = 0.0
    return A, B, np.eye(n), np.eye(1)


@pytest.mark.parametrize("method", ["reduction", "iteration"])
def test_non_stabilizable_plant_raises(method):
    with pytest.raises(NotStabilizingError):
        periodic_riccati(*_uncontrollable_unstable(30), method=method)


def test_uncontrollable_unit_circle_mode_raises():
    rng = np.random.default_rng(31)
    N, th = 3, 0.3
    A = np.zeros((N, 4, 4))
    A[:, :2, :2] = rng.standard_normal((N, 2, 2))
    A[:, :2, 2:] = rng.standard_normal((N, 2, 2))
    A[:, 2:, 2:] = [[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]]
    B = np.zeros((N, 4, 1))
    B[:, :2, :] = rng.standard_normal((N, 2, 1))
    with pytest.raises(NotStabilizingError, match="unit circle"):
        periodic_riccati(A, B, np.eye(4), np.eye(1))


def test_unweighted_unstable_mode():
    """An unstable mode that Q does not see: the stabilizing solution exists (reduction finds
    it, as the cyclic DARE does); iteration from P = 0 converges to the non-stabilizing
    minimal solution, which the closed-loop check rejects."""
    rng = np.random.default_rng(32)
    N, n = 3, 3
    A = rng.standard_normal((N, n, n)) * 0.3
    A[:, :-1, -1] = 0.0
    A[:, -1, -1] = 1.5  # unstable, and it does not drive the weighted states
    B = rng.standard_normal((N, n, 1))
    Q = np.broadcast_to(np.diag([1.0, 1.0, 0.0]), (N, n, n))
    R = np.ones((N, 1, 1))
    sol = periodic_riccati(A, B, Q, R)
    assert rel(sol.P, cyclic_dare(A, B, Q, R, np.zeros((N, n, 1)))) < 1e-9
    with pytest.raises(NotStabilizingError):
        periodic_riccati(A, B, Q, R, method="iteration")


# -- filter form ------------------------------------------------------------------------------


def random_filter_problem(seed, N, n, p, w):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((N, n, n))
    C = rng.standard_normal((N, p, n))
    B1 = rng.standard_normal((N, n, w))
    D21 = rng.standard_normal((N, p, w))
    return A, C, B1 @ tr(B1), D21 @ tr(D21), B1 @ tr(D21)


@pytest.mark.parametrize("N,n,p", [(1, 3, 1), (3, 3, 2), (4, 4, 1), (6, 2, 2)])
def test_filter_matches_lifted_cyclic_dare(N, n, p):
    A, C, Q, R, S = random_filter_problem(100 + N, N, n, p, n + p)
    sol = periodic_riccati_filter(A, C, Q, R, S)
    assert isinstance(sol, RiccatiFilterSolution)
    Sigma_ref = cyclic_filter_dare(A, C, Q, R, S)
    assert rel(sol.Sigma, Sigma_ref) < 1e-10
    H = R + C @ Sigma_ref @ tr(C)
    L_ref = tr(np.linalg.solve(H, C @ Sigma_ref @ tr(A) + tr(S)))
    M_ref = tr(np.linalg.solve(H, C @ Sigma_ref))
    assert np.allclose(sol.L, L_ref, rtol=1e-9, atol=1e-10)
    assert np.allclose(sol.M, M_ref, rtol=1e-9, atol=1e-10)
    assert sol.spectral_radius == pytest.approx(monodromy_spectral_radius(A - sol.L @ C), rel=1e-9)
    assert sol.max_residual < 1e-12


def test_filter_duality_index_map():
    """Sigma_k = P~_{-k mod N} for the control problem with data X~_j = X_{-j-1 mod N}
    (A~ = A', B~ = C'), and the dual gain is K~_j = -L_k'."""
    N = 5
    A, C, Q, R, S = random_filter_problem(55, N, 3, 2, 4)
    filt = periodic_riccati_filter(A, C, Q, R, S)
    k_of_j = (-np.arange(N) - 1) % N  # dual step j uses the data of filter step k = -j-1
    ctrl = periodic_riccati(tr(A[k_of_j]), tr(C[k_of_j]), Q[k_of_j], R[k_of_j], S[k_of_j])
    assert rel(filt.Sigma, ctrl.P[(-np.arange(N)) % N]) < 1e-12
    assert np.allclose(ctrl.K, -tr(filt.L[k_of_j]), atol=1e-10)
    assert np.allclose(filt.spectral_radius, ctrl.spectral_radius, rtol=1e-10)


def test_filter_lti_and_iteration():
    rng = np.random.default_rng(9)
    n, p, N = 3, 1, 4
    A = rng.standard_normal((n, n))
    C = rng.standard_normal((p, n))
    Q, R = np.eye(n), np.eye(p)
    Sigma_ref = sla.solve_discrete_are(A.T, C.T, Q, R)
    for method in ("reduction", "iteration"):
        sol = periodic_riccati_filter(np.broadcast_to(A, (N, n, n)), C, Q, R, method=method)
        assert rel(sol.Sigma, np.broadcast_to(Sigma_ref, (N, n, n))) < 1e-10


def test_filter_non_detectable_raises():
    A, B, Q, R = _uncontrollable_unstable(40)
    with pytest.raises(NotStabilizingError):
        periodic_riccati_filter(tr(A), tr(B), Q, R)


# -- argument checking ------------------------------------------------------------------------


def _good():
    A, B, Q, R, S = random_problem(0, 3, 2, 1)
    return dict(A=A, B=B, Q=Q, R=R, S=S)


def _bad(key, value):
    args = _good()
    args[key] = value(args[key])
    return args


@pytest.mark.parametrize(
    "args,name",
    [
        (_bad("A", lambda a: a[:, :, :1]), "A"),
        (_bad("A", lambda a: a[0, 0]), "A"),
        (_bad("A", lambda a: np.where(np.eye(2, dtype=bool), np.nan, a)), "A"),
        (_bad("A", lambda a: a + 1j), "A"),
        (_bad("A", lambda a: [[[1.0, 2.0], [3.0]]]), "A"),
        (_bad("B", lambda b: b[:, :1, :]), "B"),
        (_bad("B", lambda b: np.concatenate([b, b[:1]])), "B"),
        (_bad("B", lambda b: b[:, :, :0]), "B"),
        (_bad("Q", lambda q: q[:, :1, :1]), "Q"),
        (_bad("Q", lambda q: q + np.array([[0.0, 1.0], [0.0, 0.0]])), "Q"),
        (_bad("Q", lambda q: np.where(q > 0, np.inf, q)), "Q"),
        (_bad("R", lambda r: np.ones((3, 2, 2))), "R"),
        (_bad("R", lambda r: "abc"), "R"),
        (_bad("S", lambda s: s[:, :1, :]), "S"),
        (_bad("S", lambda s: s * np.nan), "S"),
    ],
)
def test_invalid_arguments_are_named(args, name):
    with pytest.raises(InvalidArgumentError) as info:
        periodic_riccati(**args)
    assert info.value.argument == name


@pytest.mark.parametrize(
    "kwargs,name",
    [({"method": "newton"}, "method"), ({"max_sweeps": 0}, "max_sweeps"), ({"tol": -1.0}, "tol")],
)
def test_invalid_options_are_named(kwargs, name):
    with pytest.raises(InvalidArgumentError) as info:
        periodic_riccati(**_good(), **kwargs)
    assert info.value.argument == name


def test_input_with_neither_cost_nor_effect():
    args = _good()
    args["B"] = np.concatenate([args["B"], np.zeros((3, 2, 1))], axis=2)
    args["R"] = sla.block_diag(args["R"][0], 0.0)
    args["S"] = np.zeros((3, 2, 2))
    with pytest.raises(InvalidArgumentError) as info:
        periodic_riccati(**args)
    assert info.value.argument == "R"


@pytest.mark.parametrize(
    "change,name",
    [
        (lambda d: d.update(C=d["C"][:, :, :1]), "C"),
        (lambda d: d.update(R=np.ones((3, 2, 2))), "R"),
        (lambda d: d.update(S=d["S"][:, :, :0]), "S"),
    ],
)
def test_filter_invalid_arguments_are_named(change, name):
    A, C, Q, R, S = random_filter_problem(1, 3, 2, 1, 2)
    args = dict(A=A, C=C, Q=Q, R=R, S=S)
    change(args)
    with pytest.raises(InvalidArgumentError) as info:
        periodic_riccati_filter(**args)
    assert info.value.argument == name

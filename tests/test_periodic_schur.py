"""Tests of periodic.linalg.periodic_schur: the periodic real Schur decomposition.

Every expected value is either known in closed form (factors built as
A_k = Q_{k+1} C_k Q_k^T with orthogonal Q_k, Q_K = Q_0, so that the product is
Q_0 (C_{K-1} ... C_0) Q_0^T and its eigenvalues are those of a product of triangular or
block-diagonal cores) or computed by an independent method (np.linalg.eigvals or
scipy.linalg.schur of an explicitly formed, well-conditioned product).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import linear_sum_assignment

import periodic.linalg.periodic_schur as ps
from periodic.errors import ConvergenceError, InvalidArgumentError, SelfCheckError
from periodic.linalg.periodic_schur import (
    PeriodicSchur,
    periodic_log_eigenvalues,
    periodic_schur,
    reorder_periodic_schur,
    schur_residual,
)

EPS = np.finfo(float).eps

# The 4x4 matrix of SLICOT-Reference issue 3 (MB03WD returns wrong Schur vectors, without
# an error flag, when it is repeated P >= 18 times).
SLICOT_ISSUE_3 = np.array(
    [
        [1.5, -0.7, 3.5, -0.7],
        [1.0, 0.0, 2.0, 3.0],
        [1.5, -0.7, 2.5, -0.3],
        [1.0, 0.0, 2.0, 1.0],
    ]
)


# -- helpers ------------------------------------------------------------------------------


def random_orthogonal(rng, n):
    q, r = np.linalg.qr(rng.standard_normal((n, n)))
    return q * np.sign(np.diag(r))


def conjugated(rng, cores):
    """A_k = Q_{k+1} C_k Q_k^T (Q_K = Q_0): the product is Q_0 C_{K-1}...C_0 Q_0^T."""
    K, n = len(cores), cores.shape[1]
    Q = [random_orthogonal(rng, n) for _ in range(K)]
    Q.append(Q[0])
    return np.stack([Q[k + 1] @ cores[k] @ Q[k].T for k in range(K)])


def explicit_product(A):
    P = np.eye(A.shape[1])
    for factor in A:
        P = factor @ P
    return P


def rotation(theta):
    return np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])


def wrap(angle):
    """Angle difference wrapped to (-pi, pi]."""
    return np.angle(np.exp(1j * np.asarray(angle)))


def diagonal_logs(diagonals):
    """Closed form: log of the products of the diagonal entries (one column per eigenvalue)."""
    d = np.asarray(diagonals)
    negative = np.count_nonzero(d < 0, axis=0) % 2
    return np.sum(np.log(np.abs(d)), axis=0) + 1j * np.pi * negative


def assert_logs_match(got, expected, rtol, angle_tol=1e-10):
    """Match two sets of log-eigenvalues one to one and compare them.

    Real parts (log moduli) agree to ``rtol * max(1, |expected|)``, arguments to
    ``angle_tol`` modulo 2*pi.
    """
    got, expected = np.asarray(got), np.asarray(expected)
    assert got.shape == expected.shape
    cost = np.abs(got.real[:, None] - expected.real[None, :]) + np.abs(
        wrap(got.imag[:, None] - expected.imag[None, :])
    )
    rows, cols = linear_sum_assignment(cost)
    g, e = got[rows], expected[cols]
    np.testing.assert_array_less(
        np.abs(g.real - e.real), rtol * np.maximum(1.0, np.abs(e.real)) + 1e-300
    )
    np.testing.assert_array_less(np.abs(wrap(g.imag - e.imag)), angle_tol)


def assert_eigenvalues_match(got_logs, reference, rtol):
    """Match exp(got_logs) one to one with reference eigenvalues, relative error rtol."""
    mu = np.exp(np.asarray(got_logs))
    cost = np.abs(mu[:, None] - reference[None, :])
    rows, cols = linear_sum_assignment(cost)
    rel = np.abs(mu[rows] - reference[cols]) / np.abs(reference[cols])
    assert rel.max() <= rtol, rel


def assert_periodic_schur_form(A, S, residual_tol=None):
    """Exact zero structure, consistent blocks, small residual and orthogonality."""
    K, n, _ = A.shape
    assert S.T.shape == (K, n, n) and S.Z.shape == (K, n, n)
    assert S.log_eigenvalues.shape == (n,)
    assert not np.isnan(S.T).any() and not np.isnan(S.Z).any()
    assert not np.isnan(S.log_eigenvalues).any()
    # The blocks tile the diagonal; 2x2 blocks only for complex pairs.
    position = 0
    allowed = np.zeros((n, n), dtype=bool)
    for start, size in S.blocks:
        assert start == position and size in (1, 2)
        if size == 2:
            allowed[start + 1, start] = True
            assert S.T[0, start + 1, start] != 0
            pair = S.log_eigenvalues[start:start + 2]
            assert pair[0].imag > 0 and pair[1] == np.conj(pair[0])
        position += size
    assert position == n
    lower = np.tril(np.ones((n, n), dtype=bool), -1)
    assert np.all(S.T[1:][:, lower] == 0.0), "triangular factors must be exactly triangular"
    assert np.all(S.T[0][lower & ~allowed] == 0.0), "T[0] must be exactly quasi-triangular"
    tol = 100 * n * EPS if residual_tol is None else residual_tol
    assert schur_residual(A, S) <= tol
    assert S.residual <= tol


# -- accuracy: stiff products (closed form) -----------------------------------------------


def stiff_diagonals(rng, K, n):
    """Diagonal entries in [1e-5, 2]: eigenvalue i has all its K entries of one magnitude."""
    base = np.logspace(-5, np.log10(2.0), n)[rng.permutation(n)]
    d = np.clip(base * np.exp(0.1 * rng.standard_normal((K, n))), 1e-5, 2.0)
    return d * np.where(rng.random((K, n)) < 0.2, -1.0, 1.0)


def test_stiff_diagonalizable_product_closed_form():
    rng = np.random.default_rng(20240101)
    K, n = 40, 8
    d = stiff_diagonals(rng, K, n)
    A = conjugated(rng, np.stack([np.diag(dk) for dk in d]))
    expected = diagonal_logs(d)
    # The product's eigenvalues span about 1e-200 .. 1e12.
    assert expected.real.min() < np.log(1e-190) and expected.real.max() > np.log(1e10)
    S = periodic_schur(A)
    assert_periodic_schur_form(A, S)
    assert_logs_match(S.log_eigenvalues, expected, rtol=1e-12)
    assert_logs_match(periodic_log_eigenvalues(A), expected, rtol=1e-12)


def test_stiff_non_normal_product_closed_form():
    # U_k = (I + N_k) D_k, N_k strictly upper triangular: the product of the U_k is upper
    # triangular, its eigenvalues are the products of the diagonals.
    rng = np.random.default_rng(20240102)
    K, n = 40, 8
    d = stiff_diagonals(rng, K, n)
    N = 0.5 * np.triu(rng.standard_normal((K, n, n)), 1)
    U = (np.eye(n) + N) * d[:, None, :]
    A = conjugated(rng, U)
    expected = diagonal_logs(d)
    assert expected.real.min() < np.log(1e-190)
    S = periodic_schur(A)
    assert_periodic_schur_form(A, S)
    assert_logs_match(S.log_eigenvalues, expected, rtol=1e-12)


def test_stiff_complex_pairs_closed_form():
    # Cores blockdiag(r1 R(t1), r2 R(t2), d): eigenvalues prod(r) exp(+-i sum(t)) and prod(d).
    rng = np.random.default_rng(20240103)
    K = 40
    r = np.stack([np.full(K, 1.5), np.full(K, 2e-5)]) * np.exp(0.05 * rng.standard_normal((2, K)))
    t = rng.uniform(0.1, 0.3, (2, K))
    d = rng.uniform(0.3, 0.9, K)
    cores = np.stack(
        [
            sla.block_diag(r[0, k] * rotation(t[0, k]), r[1, k] * rotation(t[1, k]), [[d[k]]])
            for k in range(K)
        ]
    )
    A = conjugated(rng, cores)
    angles = wrap(t.sum(axis=1))
    assert np.all(np.abs(np.sin(angles)) > 0.1)  # genuinely complex pairs
    modulus = np.log(r).sum(axis=1)
    expected = np.concatenate(
        [modulus + 1j * angles, modulus - 1j * angles, [np.log(d).sum()]]
    )
    S = periodic_schur(A)
    assert_periodic_schur_form(A, S)
    assert sorted(size for _, size in S.blocks) == [1, 2, 2]
    assert_logs_match(S.log_eigenvalues, expected, rtol=1e-12)


def test_long_period_of_500_factors_closed_form():
    rng = np.random.default_rng(20240104)
    K, n = 500, 4
    d = rng.uniform(0.5, 2.0, (K, n)) * np.array([1.6, 1.2, 0.8, 0.6])
    N = 0.3 * np.triu(rng.standard_normal((K, n, n)), 1)
    A = conjugated(rng, (np.eye(n) + N) * d[:, None, :])
    S = periodic_schur(A)
    assert_periodic_schur_form(A, S)
    assert_logs_match(S.log_eigenvalues, diagonal_logs(d), rtol=1e-12)


def test_graded_long_product_closed_form():
    # A_0 = U_0 G^T, A_{K-1} = G U_{K-1}, A_k = U_k otherwise (U_k upper triangular, G
    # orthogonal): the product is similar to U_{K-1}...U_0, eigenvalues = products of the
    # diagonals.  The leading diagonal entries 1e-5 make the first column of the shift
    # polynomial numerically e_1 (a do-nothing Francis step); unshifted steps take over.
    rng = np.random.default_rng(20240107)
    K, n = 500, 5
    d = np.array([1e-5, 1.0, 0.5, 2.0, 1.5]) * np.exp(0.1 * rng.standard_normal((K, n)))
    U = np.triu(rng.standard_normal((K, n, n)), 1) + d[:, :, None] * np.eye(n)
    G = random_orthogonal(rng, n)
    A = U.copy()
    A[0], A[K - 1] = U[0] @ G.T, G @ U[K - 1]
    S = periodic_schur(A)
    assert_periodic_schur_form(A, S)
    assert_logs_match(S.log_eigenvalues, diagonal_logs(d), rtol=1e-12)


def test_eigenvalues_beyond_the_floating_point_range():
    # Eigenvalues 1e+400, 3**400 and 1e-400 (closed form); only one of them is a float.
    rng = np.random.default_rng(20240105)
    K = 400
    A = conjugated(rng, np.stack([np.diag([10.0, -0.5, 0.1])] * K))
    expected = K * np.log([10.0, 0.5, 0.1]) + 0j
    np.testing.assert_allclose(periodic_log_eigenvalues(A).real, expected.real, rtol=1e-13)


@pytest.mark.parametrize("scale", [2.0**-900, 1e-150, 1e150, 2.0**900])
def test_scaled_factors_shift_the_logs(scale):
    # log eig(prod(s A_k)) = log eig(prod A_k) + K log s, also near under/overflow.
    rng = np.random.default_rng(20240106)
    A = rng.standard_normal((6, 5, 5))
    base = periodic_log_eigenvalues(A)
    scaled = periodic_log_eigenvalues(A * scale)
    np.testing.assert_allclose(scaled.real, base.real + 6 * np.log(scale), rtol=1e-14)
    np.testing.assert_allclose(scaled.imag, base.imag, atol=1e-12)


# -- accuracy: independent methods --------------------------------------------------------


@pytest.mark.parametrize("K, n, seed", [(1, 6, 1), (2, 5, 2), (3, 4, 3), (5, 6, 4), (4, 8, 5)])
def test_random_factors_match_eigvals_of_explicit_product(K, n, seed):
    # Moderately conditioned factors, short products: forming the product is accurate.
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((K, n, n)) + 2.0 * np.eye(n)
    S = periodic_schur(A)
    assert_periodic_schur_form(A, S)
    reference = np.linalg.eigvals(explicit_product(A))
    assert_eigenvalues_match(S.log_eigenvalues, reference, rtol=1e-10)
    # Liouville: sum log|mu| = sum_k log|det A_k|.
    logdet = sum(np.linalg.slogdet(a)[1] for a in A)
    assert abs(S.log_eigenvalues.real.sum() - logdet) <= 1e-12 * max(1.0, abs(logdet))


def test_single_factor_is_the_real_schur_form():
    # K = 1: an ordinary real Schur decomposition; compare with LAPACK's (scipy.linalg.schur).
    rng = np.random.default_rng(20240107)
    A = rng.standard_normal((1, 9, 9))
    S = periodic_schur(A)
    assert_periodic_schur_form(A, S)
    np.testing.assert_allclose(S.Z[0].T @ A[0] @ S.Z[0], S.T[0], atol=1e-13)
    T_ref, _ = sla.schur(A[0], output="real")
    n_pairs_ref = np.count_nonzero(np.abs(np.diag(T_ref, -1)) > 0)
    assert sum(size == 2 for _, size in S.blocks) == n_pairs_ref
    assert_eigenvalues_match(S.log_eigenvalues, sla.eigvals(T_ref), rtol=1e-12)


def test_order_one():
    # n = 1: the eigenvalue is the product of the scalars (closed form).
    rng = np.random.default_rng(20240108)
    a = rng.uniform(0.1, 3.0, 7) * np.array([1, -1, 1, 1, -1, -1, 1])
    A = a[:, None, None]
    S = periodic_schur(A)
    assert_periodic_schur_form(A, S)
    assert S.blocks == ((0, 1),)
    np.testing.assert_allclose(S.log_eigenvalues.real, np.log(np.abs(a)).sum(), rtol=1e-14)
    assert S.log_eigenvalues[0].imag == np.pi  # three negative factors
    np.testing.assert_array_equal(np.abs(S.Z), 1.0)


def test_order_two_complex_and_real():
    rng = np.random.default_rng(20240109)
    # Rotations by 0.4 rad scaled by 1.1: product 1.1**3 exp(+-1.2 i) (closed form).
    A = conjugated(rng, np.stack([1.1 * rotation(0.4)] * 3))
    S = periodic_schur(A)
    assert_periodic_schur_form(A, S)
    assert S.blocks == ((0, 2),)
    assert_logs_match(S.log_eigenvalues, 3 * np.log(1.1) + np.array([1.2j, -1.2j]), rtol=1e-14)
    # Real eigenvalues of a random product: the 2x2 block is split (independent: eigvals).
    B = rng.standard_normal((3, 2, 2)) + np.diag([3.0, 0.5])
    reference = np.linalg.eigvals(explicit_product(B))
    assert np.isreal(reference).all()
    S = periodic_schur(B)
    assert_periodic_schur_form(B, S)
    assert S.blocks == ((0, 1), (1, 1))
    assert_eigenvalues_match(S.log_eigenvalues, reference, rtol=1e-12)


def test_real_negative_eigenvalues_have_argument_pi():
    # Closed form: the sign of a 1x1 eigenvalue is the parity of the negative entries.
    rng = np.random.default_rng(20240110)
    d = np.array([[2.0, -0.5, 3.0, -1.5], [0.5, -3.0, -2.0, 1.5], [-1.0, 2.5, -0.7, 0.4]])
    N = 0.3 * np.triu(rng.standard_normal((3, 4, 4)), 1)
    A = conjugated(rng, (np.eye(4) + N) * d[:, None, :])
    S = periodic_schur(A)
    assert_periodic_schur_form(A, S)
    assert [size for _, size in S.blocks] == [1, 1, 1, 1]
    logs = periodic_log_eigenvalues(A)
    expected = diagonal_logs(d)
    expected = expected[np.argsort(-expected.real)]
    np.testing.assert_allclose(logs.real, expected.real, rtol=1e-13, atol=1e-14)
    np.testing.assert_array_equal(logs.imag, expected.imag)  # exactly 0 or pi


def test_symplectic_product_has_reciprocal_eigenvalue_pairs():
    # Independent structural check: Cayley transforms (I - hH_k/2)^{-1} (I + hH_k/2) of
    # Hamiltonian H_k are symplectic, so the eigenvalues of their product come in pairs
    # (mu, 1/mu) and their product is 1.
    rng = np.random.default_rng(20240111)
    n, K = 4, 100
    factors = []
    for _ in range(K):
        a = 0.3 * rng.standard_normal((n, n)) + np.diag([3.0, 1.5, -0.6, 0.3])
        b = rng.standard_normal((n, 2))
        c = rng.standard_normal((2, n))
        H = np.block([[a, -b @ b.T], [-c.T @ c, -a.T]])
        factors.append(np.linalg.solve(np.eye(2 * n) - 0.05 * H, np.eye(2 * n) + 0.05 * H))
    A = np.stack(factors)
    S = periodic_schur(A)
    assert_periodic_schur_form(A, S)
    logs = periodic_log_eigenvalues(A)
    assert logs.real.max() > 20  # eigenvalues beyond 1e9 and below 1e-9
    scale = np.abs(logs.real).max()
    assert np.abs(logs.real + logs.real[::-1]).max() <= 1e-12 * scale
    assert abs(logs.real.sum()) <= 1e-12 * scale


@pytest.mark.parametrize("label, K, A", [
    ("cyclic permutation", 1, np.roll(np.eye(6), 1, axis=0)[None]),
    ("cyclic permutation, K = 5", 5, np.stack([np.roll(np.eye(6), 1, axis=0)] * 5)),
])
def test_unit_circle_spectra_that_need_exceptional_shifts(label, K, A):
    # Closed form: the cyclic shift C of order 6 has eigenvalues exp(2 pi i j / 6), so the
    # eigenvalues of C^K are exp(2 pi i j K / 6).
    S = periodic_schur(A)
    assert_periodic_schur_form(A, S)
    expected = 1j * wrap(2 * np.pi * np.arange(6) * K / 6)
    assert_logs_match(S.log_eigenvalues, expected, rtol=1e-13, angle_tol=1e-12)


def test_product_of_orthogonal_factors_lies_on_the_unit_circle():
    rng = np.random.default_rng(20240112)
    A = np.stack([random_orthogonal(rng, 6) for _ in range(50)])
    S = periodic_schur(A)
    assert_periodic_schur_form(A, S)
    np.testing.assert_allclose(S.log_eigenvalues.real, 0.0, atol=1e-13)


# -- long periods: the SLICOT MB03WD stress case ------------------------------------------


@pytest.mark.parametrize("P", [17, 18, 25, 50])
def test_slicot_issue_3_repeated_matrix(P):
    A = np.stack([SLICOT_ISSUE_3] * P)
    S = periodic_schur(A)
    assert_periodic_schur_form(A, S, residual_tol=20 * EPS)
    # Closed form via the log: eig(H^P) = eig(H)^P, eig(H) from LAPACK on the 4x4 H.
    expected = P * np.log(np.linalg.eigvals(SLICOT_ISSUE_3).astype(complex))
    assert_logs_match(S.log_eigenvalues, expected, rtol=1e-12)


# -- singular factors ---------------------------------------------------------------------


def assert_rounding_level_zeros(logs, A, c=100.0):
    """Each log-eigenvalue is -inf (exact zero) or at most log(c n eps prod_k |A_k|_2)."""
    n = A.shape[1]
    bound = math.log(c * n * EPS) + float(np.sum(np.log(np.linalg.norm(A, 2, axis=(1, 2)))))
    for z in logs:
        assert z.real == -np.inf or z.real <= bound, (z, bound)


@pytest.mark.parametrize("K, singular", [(1, 0), (3, 0), (3, 1), (3, 2), (5, 3)])
def test_singular_factor_gives_exact_zero_eigenvalue(K, singular):
    rng = np.random.default_rng(100 + 10 * K + singular)
    n = 5
    A = rng.standard_normal((K, n, n)) + 2.0 * np.eye(n)
    u, s, vt = np.linalg.svd(A[singular])
    s[-1] = 0.0
    A[singular] = u @ np.diag(s) @ vt
    S = periodic_schur(A)
    assert_periodic_schur_form(A, S)
    logs = periodic_log_eigenvalues(A)
    # u @ diag(s) @ vt with s[-1] = 0 is singular only up to rounding, so the zero
    # eigenvalue may come out as exactly zero (-inf log, when the factor is deflated) or
    # as a rounding-level value.  Backward stability of the periodic QR bounds it: the
    # computed eigenvalues are exact for factors A_k + E_k, |E_k| <= c n eps |A_k|, so the
    # zero moves by at most about c n eps prod_k |A_k| (c = 100 leaves room for the
    # eigenvalue's condition number, which is O(1) for these well-conditioned factors).
    assert_rounding_level_zeros(logs[-1:], A)
    assert np.isfinite(logs[:-1]).all()
    # The nonzero eigenvalues: eigvals of the explicit product (independent), whose
    # eigenvalue of smallest modulus is the rounding-level image of the zero.
    reference = np.linalg.eigvals(explicit_product(A))
    reference = reference[np.argsort(np.abs(reference))][1:]
    assert_eigenvalues_match(logs[:-1], reference, rtol=1e-10)


def test_zero_and_rank_deficient_factors():
    rng = np.random.default_rng(20240113)
    A = rng.standard_normal((4, 5, 5))
    A[2] = 0.0
    S = periodic_schur(A)
    assert_periodic_schur_form(A, S)
    assert np.all(S.log_eigenvalues == complex(-np.inf, 0.0))
    # Every factor of rank n - 2: two exact zeros; the rest match eigvals (independent).
    A = rng.standard_normal((4, 5, 5))
    for k in range(4):
        u, s, vt = np.linalg.svd(A[k])
        s[-2:] = 0.0
        A[k] = u @ np.diag(s) @ vt
    S = periodic_schur(A)
    assert_periodic_schur_form(A, S)
    logs = periodic_log_eigenvalues(A)
    assert_rounding_level_zeros(logs[-2:], A)  # singular up to rounding: see the test above
    assert np.isfinite(logs[:-2]).all()
    reference = np.linalg.eigvals(explicit_product(A))
    reference = reference[np.argsort(np.abs(reference))][2:]
    assert_eigenvalues_match(logs[:-2], reference, rtol=1e-10)


def test_nilpotent_factors():
    A = np.stack([np.triu(np.ones((4, 4)), 1)] * 3)  # the product is zero
    S = periodic_schur(A)
    assert_periodic_schur_form(A, S)
    assert np.all(np.isneginf(S.log_eigenvalues.real))


# -- interface ----------------------------------------------------------------------------


def test_sorted_log_eigenvalues_and_principal_branch():
    rng = np.random.default_rng(20240114)
    logs = periodic_log_eigenvalues(rng.standard_normal((4, 7, 7)))
    assert np.all(np.diff(logs.real) <= 0)
    assert np.all((logs.imag > -np.pi) & (logs.imag <= np.pi))


def test_without_schur_vectors_gives_the_same_form():
    rng = np.random.default_rng(20240115)
    A = rng.standard_normal((6, 5, 5))
    with_z = periodic_schur(A)
    without = periodic_schur(A, compute_z=False)
    assert without.Z is None and without.residual is None
    np.testing.assert_array_equal(without.T, with_z.T)
    np.testing.assert_array_equal(without.log_eigenvalues, with_z.log_eigenvalues)
    assert without.blocks == with_z.blocks and without.sweeps == with_z.sweeps
    with pytest.raises(InvalidArgumentError) as info:
        schur_residual(A, without)
    assert info.value.argument == "result"


def test_result_is_immutable():
    S = periodic_schur(np.random.default_rng(1).standard_normal((3, 4, 4)))
    with pytest.raises(AttributeError):
        S.sweeps = 0
    for array in (S.T, S.Z, S.log_eigenvalues):
        with pytest.raises(ValueError):
            array[0] = 0.0


@pytest.mark.parametrize(
    "A",
    [
        np.ones((3, 3)),
        np.ones((2, 3, 4)),
        np.ones((0, 2, 2)),
        np.ones((2, 0, 0)),
        np.full((2, 2, 2), np.nan),
        np.full((2, 2, 2), np.inf),
        np.ones((2, 2, 2)) * 1j,
        [[[1.0, 2.0]], [[1.0]]],
        np.array([[["a"]]]),
    ],
    ids=["2-d", "non-square", "K=0", "n=0", "nan", "inf", "complex", "ragged", "text"],
)
def test_invalid_factors_are_rejected(A):
    with pytest.raises(InvalidArgumentError) as info:
        periodic_schur(A)
    assert info.value.argument == "A"
    with pytest.raises(InvalidArgumentError):
        periodic_log_eigenvalues(A)


@pytest.mark.parametrize("max_sweeps", [0, -3, 2.5, True, "10"])
def test_invalid_max_sweeps(max_sweeps):
    with pytest.raises(InvalidArgumentError) as info:
        periodic_schur(np.ones((2, 3, 3)), max_sweeps=max_sweeps)
    assert info.value.argument == "max_sweeps"


def test_convergence_error_when_the_sweep_limit_is_reached():
    A = np.random.default_rng(20240116).standard_normal((3, 8, 8))
    with pytest.raises(ConvergenceError):
        periodic_schur(A, max_sweeps=2)


def test_schur_residual_detects_wrong_schur_vectors():
    # The MB03WD failure mode: a plausible T with a wrong Z.
    rng = np.random.default_rng(20240117)
    A = np.stack([SLICOT_ISSUE_3] * 20)
    S = periodic_schur(A)
    Z = S.Z.copy()
    Z[7] = random_orthogonal(rng, 4)
    tampered = PeriodicSchur(S.T, Z, S.log_eigenvalues, S.blocks, S.sweeps, None)
    assert schur_residual(A, tampered) > 0.1


def test_self_check_raises_on_a_bad_decomposition(monkeypatch):
    # Corrupt the orthogonal transformations slightly: the a-posteriori check must refuse.
    good = ps._orthogonal_factor
    monkeypatch.setattr(ps, "_orthogonal_factor", lambda B: good(B) * (1 + 1e-9))
    with pytest.raises(SelfCheckError):
        periodic_schur(np.random.default_rng(3).standard_normal((4, 5, 5)))


# -- reordering ---------------------------------------------------------------------------


def inside_unit_circle(logs):
    return logs.real < 0


def assert_reordered(A, original, reordered, select, rtol=1e-10):
    """Valid periodic Schur form, selected eigenvalues first, same spectrum, invariance."""
    assert_periodic_schur_form(A, reordered)
    chosen = select(reordered.log_eigenvalues)
    m = int(np.count_nonzero(chosen))
    assert chosen[:m].all() and not chosen[m:].any()
    assert_logs_match(reordered.log_eigenvalues, original.log_eigenvalues, rtol=rtol)
    # Periodic invariant subspaces: A_k Z_k[:, :m] = Z_{k+1}[:, :m] T_k[:m, :m].
    Z, T = reordered.Z, reordered.T
    for k in range(len(A)):
        lhs = A[k] @ Z[k][:, :m]
        rhs = Z[(k + 1) % len(A)][:, :m] @ T[k][:m, :m]
        assert np.linalg.norm(lhs - rhs) <= 100 * A.shape[1] * EPS * np.linalg.norm(A[k])
    return m


@pytest.mark.parametrize("K, seed", [(1, 1), (3, 2)])
def test_reorder_matches_sorted_schur_of_the_explicit_product(K, seed):
    # Independent: scipy.linalg.schur(P, sort="iuc") of the formed product (short, moderately
    # conditioned) spans the same invariant subspace as Z_0[:, :m].
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((K, 8, 8)) + (np.eye(8) if K > 1 else 0.0)
    S = periodic_schur(A)
    R = reorder_periodic_schur(S, inside_unit_circle)
    m = assert_reordered(A, S, R, inside_unit_circle)
    _, Z_ref, sdim = sla.schur(explicit_product(A), output="real", sort="iuc")
    assert 0 < m == sdim < 8
    assert np.max(sla.subspace_angles(R.Z[0][:, :m], Z_ref[:, :sdim])) <= 1e-10


def test_reorder_stiff_products_keeps_relative_accuracy():
    # Closed form as in the stiff tests; swaps of 1x1 and 2x2 blocks in both directions.
    rng = np.random.default_rng(20240201)
    K, n = 40, 8
    d = stiff_diagonals(rng, K, n)
    A = conjugated(rng, np.stack([np.diag(dk) for dk in d]))
    S = periodic_schur(A)
    for select in (lambda logs: logs.real < -200, lambda logs: logs.real > -200):
        R = reorder_periodic_schur(S, select)
        assert_reordered(A, S, R, select)
        assert_logs_match(R.log_eigenvalues, diagonal_logs(d), rtol=1e-12)
    K = 40
    r = np.stack([np.full(K, 1.5), np.full(K, 2e-5)]) * np.exp(0.05 * rng.standard_normal((2, K)))
    t = rng.uniform(0.1, 0.3, (2, K))
    cores = np.stack(
        [
            sla.block_diag(r[0, k] * rotation(t[0, k]), [[0.5]], r[1, k] * rotation(t[1, k]))
            for k in range(K)
        ]
    )
    A = conjugated(rng, cores)
    modulus, angles = np.log(r).sum(axis=1), wrap(t.sum(axis=1))
    expected = np.concatenate([modulus + 1j * angles, modulus - 1j * angles, [K * np.log(0.5)]])
    S = periodic_schur(A)
    selections = (
        lambda logs: logs.real < -100,
        lambda logs: logs.imag == 0,
        lambda logs: logs.real < 0,
    )
    for select in selections:
        R = reorder_periodic_schur(S, select)
        assert_reordered(A, S, R, select)
        assert_logs_match(R.log_eigenvalues, expected, rtol=1e-12)


def test_reorder_selects_complex_pairs_as_a_whole():
    rng = np.random.default_rng(20240202)
    A = rng.standard_normal((4, 7, 7))
    S = periodic_schur(A)
    R = reorder_periodic_schur(S, lambda logs: logs.imag > 0)
    n_complex = int(np.count_nonzero(S.log_eigenvalues.imag != 0))
    assert n_complex >= 2
    assert np.all(R.log_eigenvalues[:n_complex].imag != 0)
    assert_reordered(A, S, R, lambda logs: logs.imag != 0)


def test_reorder_long_period_and_without_schur_vectors():
    A = np.stack([SLICOT_ISSUE_3] * 25)  # odd power: two negative real eigenvalues
    S = periodic_schur(A)
    negative = lambda logs: np.abs(logs.imag) == np.pi  # noqa: E731
    R = reorder_periodic_schur(S, negative)
    assert assert_reordered(A, S, R, negative) == 2
    bare = reorder_periodic_schur(periodic_schur(A, compute_z=False), negative)
    assert bare.Z is None and bare.residual is None
    np.testing.assert_array_equal(bare.T, R.T)


def test_reorder_with_a_boolean_mask_and_trivial_selections():
    rng = np.random.default_rng(20240203)
    A = rng.standard_normal((3, 5, 5)) + 2.0 * np.eye(5)
    S = periodic_schur(A)
    for mask in (np.zeros(5, bool), np.ones(5, bool)):
        R = reorder_periodic_schur(S, mask)
        np.testing.assert_array_equal(R.T, S.T)
    last = np.zeros(5, bool)
    last[-1] = True
    R = reorder_periodic_schur(S, last)
    assert_periodic_schur_form(A, R)
    assert R.log_eigenvalues[0] == S.log_eigenvalues[-1] or abs(
        R.log_eigenvalues[0] - S.log_eigenvalues[-1]
    ) <= 1e-12 * max(1.0, abs(S.log_eigenvalues[-1]))


def test_reorder_rejects_a_swap_that_does_not_decouple(monkeypatch):
    # A perturbed periodic Sylvester solution leaves blocks below the diagonal: the swap
    # must be refused, not silently accepted.
    rng = np.random.default_rng(20240204)
    A = rng.standard_normal((3, 5, 5))
    S = periodic_schur(A)
    low = S.log_eigenvalues.real < np.median(S.log_eigenvalues.real)
    assert not low[: np.count_nonzero(low)].all()  # a swap is needed
    solve = ps._solve_cyclic
    monkeypatch.setattr(ps, "_solve_cyclic", lambda *args: solve(*args) * (1 + 1e-6))
    with pytest.raises(SelfCheckError):
        reorder_periodic_schur(S, lambda logs: logs.real < np.median(logs.real))


@pytest.mark.parametrize("select", [np.ones(4, bool), np.ones(5), lambda logs: logs.real])
def test_reorder_invalid_selection(select):
    S = periodic_schur(np.random.default_rng(4).standard_normal((2, 5, 5)))
    with pytest.raises(InvalidArgumentError) as info:
        reorder_periodic_schur(S, select)
    assert info.value.argument == "select"
    with pytest.raises(InvalidArgumentError) as info:
        reorder_periodic_schur("not a result", np.ones(5, bool))
    assert info.value.argument == "result"

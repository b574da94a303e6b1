r"""Periodic real Schur decomposition of a matrix product, without forming the product.

Given K real square factors :math:`A_0, \dots, A_{K-1}` (an array of shape (K, n, n)),
the periodic Schur decomposition (Bojanczyk, Golub & Van Dooren 1992) computes
orthogonal :math:`Z_0, \dots, Z_{K-1}` (with :math:`Z_K := Z_0`) such that

.. math::

    T_k = Z_{k+1}^T A_k Z_k, \qquad k = 0, \dots, K-1,

where :math:`T_0` is upper quasi-triangular (1-by-1 blocks, and 2-by-2 blocks for
complex-conjugate pairs only) and :math:`T_1, \dots, T_{K-1}` are upper triangular.
Then :math:`Z_0^T (A_{K-1}\cdots A_1 A_0) Z_0 = T_{K-1}\cdots T_1 T_0` is a real Schur
form of the product, and its eigenvalues are products of diagonal (block) entries.

Every step is an orthogonal transformation applied to the factors one at a time, so
each computed :math:`T_k` is the exact transform of :math:`A_k + E_k` with
:math:`\|E_k\| = O(\varepsilon\|A_k\|)` (factor-wise backward stability).  This is what
keeps the relative accuracy of tiny eigenvalues of products whose eigenvalues span
hundreds of orders of magnitude, which an explicitly formed product, or a reduction to a
single matrix pencil (:mod:`periodic.linalg.reduction`), loses.

Algorithm (Kressner 2005, ch. 3):

1. Periodic Hessenberg-triangular reduction: Householder reflectors, column by column,
   make :math:`T_1, \dots, T_{K-1}` upper triangular and :math:`T_0` upper Hessenberg.
2. Periodic QR algorithm: implicit double-shift Francis steps on the formal product
   :math:`\Pi = T_0 T_{K-1} \cdots T_1` (Hessenberg times triangular).  The shifts are the
   eigenvalues of the trailing 2-by-2 block of :math:`\Pi` and the first column of
   :math:`(\Pi-\sigma_1)(\Pi-\sigma_2)` is formed from small blocks of the factors,
   renormalized with the scale kept in log space, so nothing overflows.  The bulge is
   chased through all K factors: in each triangular factor a 3-by-3 QR restores the
   triangle, in :math:`T_0` a reflector annihilates the bulge column.
3. Deflation.  A subdiagonal entry of :math:`T_0` is set to zero when
   :math:`|t_{i,i-1}| \le \varepsilon(|t_{i-1,i-1}| + |t_{ii}|)` (the LAPACK ``dlahqr``
   test, applied to the factor, not to the product).  A diagonal entry of a triangular
   factor with :math:`|t_{jj}| \le \varepsilon\|A_k\|_F` is set to zero -- the product is
   then singular -- and is deflated exactly by two Givens sweeps (a QR sweep from the top
   and an RQ sweep from the bottom of the active window), which split off a 1-by-1 block
   whose eigenvalue is exactly zero.  2-by-2 blocks with real eigenvalues are split with
   single-shift steps.  The 2-by-2 blocks of complex pairs are not normalized further:
   the block of :math:`T_0` is a full 2-by-2 matrix, those of the other factors are
   upper triangular.

The factors are first scaled by powers of two (exactly) to unit size, and the
eigenvalues are returned as complex logarithms computed from the diagonal blocks in
log space: eigenvalues like 1e-300 or 1e+400 are representable, and a singular factor
gives a zero eigenvalue with logarithm :math:`-\infty`.  (A factor whose condition
number exceeds about 1/eps counts as singular: normwise backward stability cannot
resolve it.)

:func:`reorder_periodic_schur` moves selected eigenvalues to the top by swapping adjacent
diagonal blocks directly through a periodic Sylvester equation (Granat, Kågström &
Kressner 2007), which gives the periodic invariant subspaces needed by
structure-preserving periodic Riccati solvers.

Because a silently wrong Schur basis is worse than an error (SLICOT ``MB03WD`` returns
wrong Schur vectors for periods of 18 and more without raising a flag), every
decomposition with Schur vectors is checked a posteriori (:func:`schur_residual`).

References
----------
A. Bojanczyk, G. Golub, P. Van Dooren, "The periodic Schur decomposition: algorithms
and applications", Proc. SPIE 1770 (1992) 31-42.

J. J. Hench, A. J. Laub, "Numerical solution of the discrete-time periodic Riccati
equation", IEEE Trans. Automat. Control 39 (1994) 1197-1210.

D. Kressner, "Numerical Methods and Software for General and Structured Eigenvalue
Problems", PhD thesis, TU Berlin, 2004; and "Numerical Methods for General and
Structured Eigenvalue Problems", LNCSE 46, Springer, 2005, ch. 3.

R. Granat, B. Kågström, D. Kressner, "Computing periodic deflating subspaces
associated with a specified set of eigenvalues", BIT 47 (2007) 763-791.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from periodic.errors import ConvergenceError, InvalidArgumentError, SelfCheckError

__all__ = [
    "PeriodicSchur",
    "periodic_schur",
    "periodic_log_eigenvalues",
    "schur_residual",
    "reorder_periodic_schur",
]

_EPS = np.finfo(float).eps
_SAFE_MIN = np.finfo(float).tiny
#: A periodic Schur form is accepted when its residual is below this many n*eps.
_SELF_CHECK_FACTOR = 1e3
#: Every this many sweeps without deflation, an exceptional shift breaks cycles.
_EXCEPTIONAL_PERIOD = 10


@dataclass(frozen=True)
class PeriodicSchur:
    r"""Periodic real Schur form :math:`T_k = Z_{k+1}^T A_k Z_k` (k = 0..K-1, Z_K = Z_0).

    Attributes
    ----------
    T : ndarray, shape (K, n, n)
        ``T[0]`` is upper quasi-triangular, ``T[1:]`` are upper triangular; the zeros
        below the (quasi-)diagonal are exact.
    Z : ndarray, shape (K, n, n), or None
        The orthogonal Schur bases (``None`` if computed with ``compute_z=False``).
    log_eigenvalues : ndarray, complex, shape (n,)
        :math:`\log\mu_i` of the eigenvalues of :math:`A_{K-1}\cdots A_0` in the order of
        the diagonal of T (a complex pair as (+imag, -imag)); imaginary part in
        :math:`(-\pi, \pi]`, real part :math:`-\infty` for an exact zero eigenvalue.
    blocks : tuple of (start, size)
        The diagonal blocks of ``T[0]``, in order; size 2 only for complex pairs.
    sweeps : int
        Number of QR sweeps (bulge chases through all K factors) used.
    residual : float or None
        :func:`schur_residual` of the result (``None`` without Schur vectors).
    """

    T: np.ndarray
    Z: np.ndarray | None
    log_eigenvalues: np.ndarray
    blocks: tuple[tuple[int, int], ...]
    sweeps: int
    residual: float | None


def periodic_schur(
    A, *, compute_z: bool = True, max_sweeps: int | None = None
) -> PeriodicSchur:
    r"""Periodic real Schur decomposition of :math:`A_{K-1}\cdots A_1 A_0`.

    Computes orthogonal :math:`Z_0, \dots, Z_{K-1}` and

    .. math::

        T_k = Z_{k+1}^T A_k Z_k \quad (Z_K := Z_0), \qquad
        Z_0^T (A_{K-1}\cdots A_0) Z_0 = T_{K-1}\cdots T_0,

    with :math:`T_0` upper quasi-triangular and :math:`T_1, \dots, T_{K-1}` upper
    triangular, by a periodic Hessenberg-triangular reduction followed by the periodic
    implicit double-shift QR algorithm.  The product is never formed.

    Parameters
    ----------
    A : array_like, shape (K, n, n)
        The real factors :math:`A_0, \dots, A_{K-1}` (K >= 1).
    compute_z : bool, optional
        Accumulate the Schur bases Z (default).  Without them the a-posteriori residual
        check cannot be made; only the structure of T is checked.
    max_sweeps : int, optional
        Limit on the total number of QR sweeps; default ``30 * max(10, n)``.

    Returns
    -------
    PeriodicSchur

    Raises
    ------
    InvalidArgumentError
        If ``A`` is not a finite real array of shape (K, n, n), or ``max_sweeps`` is not
        a positive integer.
    ConvergenceError
        If the QR iteration needs more than ``max_sweeps`` sweeps.
    SelfCheckError
        If the residual :func:`schur_residual` exceeds ``1e3 * n * eps``.

    Notes
    -----
    The eigenvalues :math:`\mu_i` are computed in log space from the diagonal blocks:
    :math:`\log\mu_i = \sum_k \log|T_k[i,i]| + i\pi\,(\text{number of negative entries})`
    for a 1-by-1 block, and for a 2-by-2 block from the product of the K diagonal blocks,
    renormalized after each multiplication.

    A diagonal entry of a triangular factor that is negligible,
    :math:`|t_{jj}| \le \varepsilon\|A_k\|_F`, is set to zero (a perturbation within the
    backward error): the eigenvalue is then reported as exactly zero.

    References
    ----------
    Bojanczyk, Golub & Van Dooren, Proc. SPIE 1770 (1992); Kressner, Springer LNCSE 46
    (2005), ch. 3.

    Examples
    --------
    >>> import numpy as np
    >>> from periodic.linalg.periodic_schur import periodic_schur, schur_residual
    >>> A = np.random.default_rng(0).standard_normal((5, 3, 3))
    >>> S = periodic_schur(A)
    >>> bool(schur_residual(A, S) < 1e-13)
    True
    >>> mu = np.sort_complex(np.exp(S.log_eigenvalues))
    >>> P = A[4] @ A[3] @ A[2] @ A[1] @ A[0]
    >>> bool(np.allclose(mu, np.sort_complex(np.linalg.eigvals(P))))
    True
    """
    A = _validate_factors(A)
    K, n, _ = A.shape
    if max_sweeps is None:
        max_sweeps = 30 * max(10, n)
    elif (
        isinstance(max_sweeps, bool)
        or not isinstance(max_sweeps, (int, np.integer))
        or max_sweeps < 1
    ):
        raise InvalidArgumentError("max_sweeps", f"must be a positive integer, got {max_sweeps!r}")
    # Work on copies scaled by powers of two (exact) to norms near one, so that no
    # intermediate quantity can overflow or underflow; the scales enter the logs.
    exponents = np.frexp(np.max(np.abs(A), axis=(1, 2)))[1]
    scaled = np.ldexp(A, -exponents[:, None, None])
    qr = _PeriodicQR(scaled, compute_z)
    qr.hessenberg_triangular()
    blocks = qr.iterate(int(max_sweeps))
    qr.flush_negligible_diagonal(blocks)
    Z = qr.Z
    _check_structure(qr.T, blocks)
    residual = None
    if Z is not None:
        residual = _residual(scaled, qr.T, Z)
        tol = _SELF_CHECK_FACTOR * max(n, 1) * _EPS
        if not residual <= tol:
            raise SelfCheckError(
                f"periodic Schur residual {residual:.3e} exceeds {tol:.3e} "
                f"(K = {K}, n = {n}): the computed decomposition is not trustworthy"
            )
    logs = _log_eigenvalues(qr.T, blocks) + math.log(2.0) * float(np.sum(exponents))
    T = np.ldexp(qr.T, exponents[:, None, None])
    for array in (T, Z, logs):
        if array is not None:
            array.setflags(write=False)
    return PeriodicSchur(T, Z, logs, blocks, qr.sweeps, residual)


def periodic_log_eigenvalues(A) -> np.ndarray:
    r"""Complex logarithms of the eigenvalues of :math:`A_{K-1}\cdots A_1 A_0`.

    Parameters
    ----------
    A : array_like, shape (K, n, n)
        The real factors :math:`A_0, \dots, A_{K-1}`.

    Returns
    -------
    ndarray, complex, shape (n,)
        :math:`\log\mu_i`, sorted by decreasing real part (a complex pair with positive
        imaginary part first); imaginary part in :math:`(-\pi, \pi]`; real part
        :math:`-\infty` for an exact zero eigenvalue.

    Notes
    -----
    Computed from the periodic Schur form (:func:`periodic_schur`, self-checked) in log
    space, so the eigenvalues need not be representable as floating-point numbers and
    keep the relative accuracy that the factor-wise backward stability gives them.

    Examples
    --------
    >>> import numpy as np
    >>> from periodic.linalg.periodic_schur import periodic_log_eigenvalues
    >>> A = np.stack([np.diag([1e-5, 2.0])] * 100)    # eigenvalues 1e-500 and 2**100
    >>> logs = periodic_log_eigenvalues(A)
    >>> bool(np.allclose(logs.real, [100 * np.log(2.0), 100 * np.log(1e-5)]))
    True
    """
    logs = periodic_schur(A).log_eigenvalues
    order = np.lexsort((-logs.imag, -logs.real))
    return logs[order]


def schur_residual(A, result: PeriodicSchur) -> float:
    r"""A-posteriori check of a periodic Schur decomposition.

    .. math::

        \max\Bigl(\max_k \frac{\|Z_{k+1}^T A_k Z_k - T_k\|_F}{\|A_k\|_F},\;
                  \max_k \|Z_k^T Z_k - I\|_F\Bigr), \qquad Z_K := Z_0

    (a zero factor is measured absolutely).  For a backward-stable decomposition this is
    a modest multiple of n times the machine epsilon.

    Parameters
    ----------
    A : array_like, shape (K, n, n)
        The factors that were decomposed.
    result : PeriodicSchur
        A decomposition with Schur vectors.

    Returns
    -------
    float

    Raises
    ------
    InvalidArgumentError
        If the shapes disagree or ``result`` has no Schur vectors.
    """
    A = _validate_factors(A)
    if result.Z is None:
        raise InvalidArgumentError(
            "result", "has no Schur vectors (computed with compute_z=False)"
        )
    T, Z = np.asarray(result.T), np.asarray(result.Z)
    if T.shape != A.shape or Z.shape != A.shape:
        raise InvalidArgumentError(
            "result", f"T and Z must have the shape of A {A.shape}, got {T.shape} and {Z.shape}"
        )
    return _residual(A, T, Z)


def reorder_periodic_schur(result: PeriodicSchur, select) -> PeriodicSchur:
    r"""Reorder a periodic Schur form so that the selected eigenvalues come first.

    Computes orthogonal :math:`W_0, \dots, W_{K-1}` (:math:`W_K := W_0`) such that

    .. math::

        T'_k = W_{k+1}^T T_k W_k, \qquad Z'_k = Z_k W_k

    is again a periodic Schur form of the same factors, with the m selected eigenvalues
    in its leading m-by-m blocks.  The first m columns of the :math:`Z'_k` then span
    periodic invariant subspaces,
    :math:`A_k Z'_k[:, :m] = Z'_{k+1}[:, :m]\,T'_k[:m, :m]`, the building block of
    structure-preserving periodic Riccati solvers.

    Parameters
    ----------
    result : PeriodicSchur
        A periodic Schur form from :func:`periodic_schur` (with or without Z).
    select : callable or array_like of bool, shape (n,)
        A function of ``result.log_eigenvalues`` (diagonal order) returning a boolean
        array, e.g. ``lambda logs: logs.real < 0`` for the eigenvalues inside the unit
        circle; or that boolean array itself.  A complex pair is selected when either
        of its eigenvalues is.  The relative order of the selected (and of the other)
        blocks is kept.

    Returns
    -------
    PeriodicSchur
        The reordered form; ``sweeps`` is copied, ``residual`` is the residual of
        ``result`` plus that of the reordering (a bound for :func:`schur_residual`).

    Raises
    ------
    InvalidArgumentError
        If ``select`` does not give one boolean per eigenvalue.
    SelfCheckError
        If a swap is rejected (two blocks whose eigenvalues are too close to be
        separated stably) or the reordered form fails its residual check.

    Notes
    -----
    Adjacent diagonal blocks of sizes p and q are swapped directly (Granat, Kågström &
    Kressner 2007).  With :math:`T_k = [T^{11}_k, T^{12}_k; 0, T^{22}_k]` on the two
    blocks, the periodic Sylvester equation

    .. math::

        T^{11}_k X_k - X_{k+1} T^{22}_k = -T^{12}_k, \qquad X_K = X_0,

    makes :math:`T_k [X_k; I] = [X_{k+1}; I]\,T^{22}_k`, so with the QR factorizations
    :math:`[X_k; I] = Q_k R_k` the transformation :math:`Q_{k+1}^T T_k Q_k` is block upper
    triangular with the eigenvalues of the second block first.  The equation, a cyclic
    block-bidiagonal system of order Kpq, is solved by a structured orthogonal
    elimination in O(K) operations.  A swap is accepted only if the blocks it leaves
    below the diagonal are below :math:`100K\varepsilon\|T_k\|_F` (they are then set
    to zero); 2-by-2 blocks of the triangular factors are re-triangularized by Givens
    rotations.

    References
    ----------
    R. Granat, B. Kågström, D. Kressner, "Computing periodic deflating subspaces
    associated with a specified set of eigenvalues", BIT 47 (2007) 763-791.

    Examples
    --------
    >>> import numpy as np
    >>> from periodic.linalg.periodic_schur import periodic_schur, reorder_periodic_schur
    >>> A = np.random.default_rng(1).standard_normal((4, 5, 5))
    >>> S = reorder_periodic_schur(periodic_schur(A), lambda logs: logs.real < 0)
    >>> m = int(np.sum(S.log_eigenvalues.real < 0))
    >>> bool(np.all(S.log_eigenvalues[:m].real < 0))
    True
    """
    if not isinstance(result, PeriodicSchur):
        raise InvalidArgumentError("result", "must be a PeriodicSchur")
    T_in = np.asarray(result.T, dtype=float)
    K, n, _ = T_in.shape
    chosen = select(np.array(result.log_eigenvalues)) if callable(select) else select
    chosen = np.asarray(chosen)
    if chosen.shape != (n,) or chosen.dtype != bool:
        raise InvalidArgumentError(
            "select",
            f"must give one boolean per eigenvalue (shape ({n},)), "
            f"got {chosen.dtype} {chosen.shape}",
        )
    exponents = np.frexp(np.max(np.abs(T_in), axis=(1, 2)))[1]
    original = np.ldexp(T_in, -exponents[:, None, None])
    T = original.copy()
    W = np.broadcast_to(np.eye(n), T.shape).copy()
    order = [(size, bool(chosen[start:start + size].any())) for start, size in result.blocks]
    front = 0
    for j in range(len(order)):
        if not order[j][1]:
            continue
        for b in range(j, front, -1):  # bubble block j up to position `front`
            i = sum(size for size, _ in order[:b - 1])
            _swap_adjacent_blocks(T, W, i, order[b - 1][0], order[b][0])
            order[b - 1], order[b] = order[b], order[b - 1]
        front += 1
    starts = np.cumsum([0] + [size for size, _ in order[:-1]])
    blocks = tuple((int(start), size) for start, (size, _) in zip(starts, order))
    _check_structure(T, blocks)
    check = _residual(original, T, W)
    tol = _SELF_CHECK_FACTOR * n * _EPS
    if not check <= tol:
        raise SelfCheckError(f"reordering residual {check:.3e} exceeds {tol:.3e}")
    Z = None if result.Z is None else np.asarray(result.Z) @ W
    residual = None if result.residual is None else result.residual + check
    logs = _log_eigenvalues(T, blocks) + math.log(2.0) * float(np.sum(exponents))
    T = np.ldexp(T, exponents[:, None, None])
    for array in (T, Z, logs):
        if array is not None:
            array.setflags(write=False)
    return PeriodicSchur(T, Z, logs, blocks, result.sweeps, residual)


def _residual(A: np.ndarray, T: np.ndarray, Z: np.ndarray) -> float:
    Z_next = np.roll(Z, -1, axis=0)
    back = np.swapaxes(Z_next, 1, 2) @ A @ Z - T
    scale = _frobenius(A)
    scale = np.where(scale > 0, scale, 1.0)
    transform = np.max(_frobenius(back) / scale)
    eye = np.eye(A.shape[1])
    orthogonality = np.max(_frobenius(np.swapaxes(Z, 1, 2) @ Z - eye))
    return float(max(transform, orthogonality))


def _frobenius(M: np.ndarray) -> np.ndarray:
    """Frobenius norms over the last two axes, safe from overflow and underflow."""
    big = np.max(np.abs(M), axis=(-2, -1))
    safe = np.where(big > 0, big, 1.0)
    return big * np.linalg.norm(M / safe[..., None, None], axis=(-2, -1))


# ----------------------------------------------------------------------------------------
# Validation, small orthogonal transformations and scaled products


def _validate_factors(A, name: str = "A") -> np.ndarray:
    try:
        arr = np.asarray(A)
    except Exception as exc:  # ragged nested lists and the like
        raise InvalidArgumentError(name, f"cannot be read as an array ({exc})") from None
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise InvalidArgumentError(name, "must be a numeric array")
    if np.iscomplexobj(arr):
        raise InvalidArgumentError(name, "must be real")
    if arr.ndim != 3 or arr.shape[1] != arr.shape[2]:
        raise InvalidArgumentError(name, f"must have shape (K, n, n), got {arr.shape}")
    if arr.shape[0] < 1 or arr.shape[1] < 1:
        raise InvalidArgumentError(name, f"needs K >= 1 factors of size n >= 1, got {arr.shape}")
    arr = np.array(arr, dtype=float)
    if not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(name, "contains NaN or inf")
    return arr


def _orthogonal_factor(B: np.ndarray) -> np.ndarray:
    """Square orthogonal Q with Q^T B upper triangular (B has at most as many columns as rows)."""
    qr, tau, _, _ = lapack.dgeqrf(B)
    m, c = B.shape
    if c < m:
        square = np.zeros((m, m))
        square[:, :c] = qr
        qr = square
    Q, _, _ = lapack.dorgqr(qr, tau)
    return Q


def _rotation(a: float, b: float) -> np.ndarray:
    """Givens rotation G = [[c, -s], [s, c]] with G^T [a, b]^T = [r, 0]^T."""
    r = math.hypot(a, b)
    if r == 0.0:
        return np.eye(2)
    c, s = a / r, b / r
    return np.array([[c, -s], [s, c]])


def _scaled_product(M: np.ndarray) -> tuple[np.ndarray, float]:
    r"""``M[-1] @ ... @ M[0] = exp(log_scale) * P`` with :math:`\|P\|_F = 1` (or P = 0).

    Pairwise (tree) multiplication, every partial product renormalized, so neither
    overflow nor underflow can occur however long the product.
    """
    log_scale = 0.0
    while True:
        norms = np.linalg.norm(M, axis=(1, 2))
        if not np.all(norms > 0):
            return np.zeros(M.shape[1:]), -math.inf
        M = M / norms[:, None, None]
        log_scale += float(np.sum(np.log(norms)))
        if len(M) == 1:
            return M[0], log_scale
        head = M[: len(M) - len(M) % 2]
        M = np.concatenate([head[1::2] @ head[0::2], M[len(head):]])


def _block_product(T: np.ndarray, start: int, stop: int) -> tuple[np.ndarray, float]:
    """Scaled product of the diagonal blocks T[k][start:stop, start:stop]."""
    return _scaled_product(T[:, start:stop, start:stop])


def _eigenvalues_2x2(P: np.ndarray) -> tuple[complex, complex]:
    """Eigenvalues of a real 2-by-2 matrix (complex pair ordered +imag first)."""
    half_trace = 0.5 * (P[0, 0] + P[1, 1])
    disc = (0.5 * (P[0, 0] - P[1, 1])) ** 2 + P[0, 1] * P[1, 0]
    if disc < 0:
        root = math.sqrt(-disc)
        return complex(half_trace, root), complex(half_trace, -root)
    big = half_trace + math.copysign(math.sqrt(disc), half_trace)
    small = (P[0, 0] * P[1, 1] - P[0, 1] * P[1, 0]) / big if big != 0 else 0.0
    return complex(big), complex(small)


def _log(value: complex, log_scale: float) -> complex:
    """log(value) + log_scale with imaginary part in (-pi, pi] and log(0) = -inf."""
    if value == 0:
        return complex(-math.inf, 0.0)
    angle = math.atan2(value.imag, value.real)
    if angle == -math.pi:
        angle = math.pi
    return complex(math.log(abs(value)) + log_scale, angle)


def _log_eigenvalues(T: np.ndarray, blocks) -> np.ndarray:
    """Log-space eigenvalues of the product T[K-1] ... T[0] in diagonal order."""
    logs = np.empty(T.shape[1], dtype=complex)
    for start, size in blocks:
        if size == 1:
            d = T[:, start, start]
            if np.any(d == 0):
                logs[start] = complex(-math.inf, 0.0)
            else:
                negative = int(np.count_nonzero(d < 0)) % 2
                logs[start] = complex(float(np.sum(np.log(np.abs(d)))), math.pi * negative)
        else:
            P, log_scale = _block_product(T, start, start + 2)
            for i, mu in enumerate(_eigenvalues_2x2(P)):
                logs[start + i] = _log(mu, log_scale)
    return logs


def _check_structure(T: np.ndarray, blocks) -> None:
    """Raise SelfCheckError unless T has the exact periodic Schur zero pattern."""
    n = T.shape[1]
    lower = np.tril(np.ones((n, n), dtype=bool), -1)
    allowed = np.zeros((n, n), dtype=bool)
    for start, size in blocks:
        if size == 2:
            allowed[start + 1, start] = True
    if np.any(T[1:][:, lower]) or np.any(T[0][lower & ~allowed]):
        raise SelfCheckError("periodic Schur form has nonzero entries below its (quasi-)diagonal")


# ----------------------------------------------------------------------------------------
# The periodic QR algorithm


class _PeriodicQR:
    """In-place periodic Hessenberg reduction and QR iteration on copies of the factors.

    The transformation ``Z[k]`` acts on the columns of ``T[k]`` and on the rows of
    ``T[k-1]`` (of ``T[K-1]`` for k = 0); only the factors, never their product, are
    touched.
    """

    def __init__(self, A: np.ndarray, compute_z: bool):
        self.T = A.copy()
        self.K, self.n, _ = A.shape
        self.Z = np.broadcast_to(np.eye(self.n), A.shape).copy() if compute_z else None
        # Negligibility thresholds for diagonal entries of the triangular factors.
        self.tol = _EPS * np.linalg.norm(A, axis=(1, 2))
        self.sweeps = 0

    # -- phase 1 ---------------------------------------------------------------------

    def hessenberg_triangular(self) -> None:
        """Reduce T[0] to upper Hessenberg and T[1:] to upper triangular form."""
        T, Z, K, n = self.T, self.Z, self.K, self.n
        for j in range(n - 1):
            for k in range(1, K):
                Q = _orthogonal_factor(T[k, j:, j:j + 1])
                T[k, j:, j:] = Q.T @ T[k, j:, j:]
                T[k, j + 1:, j] = 0.0
                nxt = (k + 1) % K
                T[nxt, :, j:] = T[nxt, :, j:] @ Q
                if Z is not None:
                    Z[nxt, :, j:] = Z[nxt, :, j:] @ Q
            if j < n - 2:
                Q = _orthogonal_factor(T[0, j + 1:, j:j + 1])
                T[0, j + 1:, j:] = Q.T @ T[0, j + 1:, j:]
                T[0, j + 2:, j] = 0.0
                nxt = 1 % K
                T[nxt, :, j + 1:] = T[nxt, :, j + 1:] @ Q
                if Z is not None:
                    Z[nxt, :, j + 1:] = Z[nxt, :, j + 1:] @ Q

    # -- phase 2 ---------------------------------------------------------------------

    def iterate(self, max_sweeps: int) -> tuple[tuple[int, int], ...]:
        """Run the periodic QR algorithm; return the diagonal blocks (start, size)."""
        work = [(0, self.n - 1)]
        blocks = []
        while work:
            lo, hi = work.pop()
            its = 0
            while True:
                if lo == hi:
                    blocks.append((lo, 1))
                    break
                cuts = self._deflate(lo, hi)
                if cuts:
                    edges = [lo, *cuts, hi + 1]
                    work.extend((a, b - 1) for a, b in zip(edges[:-1], edges[1:]))
                    break
                if hi == lo + 1:
                    P, _ = _block_product(self.T, lo, lo + 2)
                    if _eigenvalues_2x2(P)[0].imag != 0:
                        blocks.append((lo, 2))
                        break
                    x = self._single_shift_vector(lo, alternate=its % 2 == 1)
                else:
                    exceptional = its > 0 and its % _EXCEPTIONAL_PERIOD == 0
                    x = self._double_shift_vector(lo, hi, exceptional)
                if self.sweeps >= max_sweeps:
                    raise ConvergenceError(
                        f"periodic QR algorithm did not converge in {max_sweeps} sweeps "
                        f"(active block {lo}..{hi})"
                    )
                self._sweep(lo, hi, x)
                self.sweeps += 1
                its += 1
        return tuple(sorted(blocks))

    def _deflate(self, lo: int, hi: int) -> list[int]:
        """Split points j (a new block starts at j) found in the window lo..hi.

        Zero diagonal entries of triangular factors are deflated first (each gives a
        1-by-1 block), then negligible subdiagonal entries of T[0] are set to zero.
        """
        T, idx = self.T, np.arange(lo, hi + 1)
        if self.K > 1:
            small = np.abs(T[1:, idx, idx]) <= self.tol[1:, None]
            if small.any():
                k, j = np.argwhere(small)[0]
                k, j = int(k) + 1, int(j) + lo
                T[k, j, j] = 0.0
                if j > lo:
                    self._zero_split_above(k, j, lo)
                if j < hi:
                    self._zero_split_below(k, j, hi)
                return [c for c in (j, j + 1) if lo < c <= hi]
        i = idx[1:]
        sub = np.abs(T[0, i, i - 1])
        local = np.abs(T[0, i - 1, i - 1]) + np.abs(T[0, i, i])
        local = np.where(local > 0, local, self.tol[0] / _EPS)
        cuts = i[sub <= np.maximum(_SAFE_MIN, _EPS * local)]
        T[0, cuts, cuts - 1] = 0.0
        return [int(c) for c in cuts]

    def _double_shift_vector(self, lo: int, hi: int, exceptional: bool) -> np.ndarray:
        r"""Direction of :math:`(\Pi-\sigma_1)(\Pi-\sigma_2)e_{lo}` (double-shift Francis step).

        With :math:`\Pi = T_0 R`, :math:`R = T_{K-1}\cdots T_1`, the shifts are the
        eigenvalues of the trailing 2-by-2 block of the active part of :math:`\Pi` (an ad
        hoc pair every few sweeps without deflation).  With
        :math:`r = \prod_{k \ge 1} T_k[lo, lo]`, :math:`\Pi e_{lo} = r\,T_0 e_{lo}` and
        :math:`\Pi^2 e_{lo} = r\,T_0 R\,T_0 e_{lo}`; the three terms are combined with their
        scales in log space.  If the result is numerically :math:`e_{lo}` (shifts far
        larger than the leading part of :math:`\Pi`, so the step would do nothing), zero
        shifts are used: an unshifted step, which separates eigenvalues of very different
        moduli quickly.
        """
        T = self.T
        log_r, sign_r = self._leading_diagonal_product(lo)
        top, rho = _block_product(T[1:], lo, lo + 2) if self.K > 1 else (np.eye(2), 0.0)
        t = T[0, lo:lo + 3, lo]
        square = T[0, lo:lo + 3, lo:lo + 2] @ (top @ t[:2])
        M, beta = self._trailing_block(lo, hi)
        if exceptional:
            w = max(abs(M[1, 0]), 0.5)
            h = 0.75 * w + M[1, 1]
            s, p = 2.0 * h, h * h + 0.4375 * w * w
        else:
            s, p = M[0, 0] + M[1, 1], M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
        logs = (log_r + rho, log_r + beta, 2.0 * beta)
        c2, c1, c0 = (math.exp(a - max(logs)) for a in logs)
        x = sign_r * (c2 * square - (c1 * s) * t)
        x[0] += c0 * p
        if np.linalg.norm(x[1:]) <= _EPS * abs(x[0]):
            return square
        return x

    def _single_shift_vector(self, lo: int, alternate: bool) -> np.ndarray:
        r"""Direction of :math:`(\Pi-\sigma)e_{lo}` for a 2-by-2 block with real eigenvalues.

        :math:`\sigma` is the eigenvalue closer to :math:`\Pi[lo+1, lo+1]` (the other one on
        alternate sweeps), so one exact-shift step splits the block; zero shift if the
        shifted vector is numerically :math:`e_{lo}`, as in :meth:`_double_shift_vector`.
        """
        log_r, sign_r = self._leading_diagonal_product(lo)
        t = self.T[0, lo:lo + 2, lo]
        M, beta = self._trailing_block(lo, lo + 1)
        mu = sorted((z.real for z in _eigenvalues_2x2(M)), key=lambda v: abs(v - M[1, 1]))
        sigma = mu[1] if alternate else mu[0]
        c1, c0 = (math.exp(a - max(log_r, beta)) for a in (log_r, beta))
        x = (sign_r * c1) * t
        x[0] -= c0 * sigma
        if abs(x[1]) <= _EPS * abs(x[0]):
            return t.copy()
        return x

    def _leading_diagonal_product(self, lo: int) -> tuple[float, float]:
        """log |r| and sign of r = prod_{k >= 1} T_k[lo, lo] (nonzero: zeros are deflated)."""
        d = self.T[1:, lo, lo]
        return float(np.sum(np.log(np.abs(d)))), float(np.prod(np.sign(d)))

    def _trailing_block(self, lo: int, hi: int) -> tuple[np.ndarray, float]:
        r"""``Pi[hi-1:hi+1, hi-1:hi+1] = exp(log_scale) * M`` with :math:`\|M\|_F = 1`."""
        T = self.T
        b = max(hi - 2, lo)
        if self.K > 1:
            R, log_scale = _block_product(T[1:], b, hi + 1)
        else:
            R, log_scale = np.eye(hi + 1 - b), 0.0
        M = T[0, hi - 1:hi + 1, b:hi + 1] @ R[:, -2:]
        scale = np.linalg.norm(M)
        if scale == 0:
            return M, -math.inf
        return M / scale, log_scale + math.log(scale)

    def _sweep(self, lo: int, hi: int, x: np.ndarray) -> None:
        """Chase the bulge started by the reflector of x from row lo down to row hi."""
        T, Z, K = self.T, self.Z, self.K
        for p in range(lo, hi):
            r = min(p + 3, hi + 1)
            if p == lo:
                Q = _orthogonal_factor(x[: r - p, None])
                T[0, p:r, lo:] = Q.T @ T[0, p:r, lo:]
            else:
                Q = _orthogonal_factor(T[0, p:r, p - 1:p])
                T[0, p:r, p - 1:] = Q.T @ T[0, p:r, p - 1:]
                T[0, p + 1:r, p - 1] = 0.0
            for k in range(1, K):
                T[k, :r, p:r] = T[k, :r, p:r] @ Q
                if Z is not None:
                    Z[k, :, p:r] = Z[k, :, p:r] @ Q
                Q = _orthogonal_factor(T[k, p:r, p:r])
                T[k, p:r, p:] = Q.T @ T[k, p:r, p:]
                block = T[k, p:r, p:r]
                block[_STRICT_LOWER[r - p]] = 0.0
            rows = min(r + 1, hi + 1)
            T[0, :rows, p:r] = T[0, :rows, p:r] @ Q
            if Z is not None:
                Z[0, :, p:r] = Z[0, :, p:r] @ Q

    # -- deflation of an exactly zero diagonal entry of a triangular factor ----------

    def _zero_split_above(self, k: int, j: int, lo: int) -> None:
        """Given T[k][j, j] == 0 (k >= 1), annihilate T[0][j, j-1] exactly.

        A Givens QR sweep over rows lo..j of T[0], each rotation chased through the
        triangular factors; the chase of the last rotation ends at T[k], whose zero
        diagonal entry absorbs it.  The right rotations on T[0] are applied after the
        sweep, as in an explicit zero-shift QR step.
        """
        T, Z, K = self.T, self.Z, self.K
        deferred = []
        for i in range(lo, j):
            G = _rotation(T[0, i, i], T[0, i + 1, i])
            T[0, i:i + 2, i:] = G.T @ T[0, i:i + 2, i:]
            T[0, i + 1, i] = 0.0
            for f in range(1, K):
                T[f, :i + 2, i:i + 2] = T[f, :i + 2, i:i + 2] @ G
                if Z is not None:
                    Z[f, :, i:i + 2] = Z[f, :, i:i + 2] @ G
                if f == k and i + 1 == j:
                    G = None
                    break
                G = _rotation(T[f, i, i], T[f, i + 1, i])
                T[f, i:i + 2, i:] = G.T @ T[f, i:i + 2, i:]
                T[f, i + 1, i] = 0.0
            if G is not None:
                if Z is not None:
                    Z[0, :, i:i + 2] = Z[0, :, i:i + 2] @ G
                deferred.append((i, G))
        for i, G in deferred:
            T[0, :i + 2, i:i + 2] = T[0, :i + 2, i:i + 2] @ G

    def _zero_split_below(self, k: int, j: int, hi: int) -> None:
        """Given T[k][j, j] == 0 (k >= 1), annihilate T[0][j+1, j] exactly.

        The mirror image of :meth:`_zero_split_above`: a Givens RQ sweep over columns
        j..hi of T[0] from the bottom, chased backwards through the triangular factors
        and absorbed by the zero of T[k]; the left rotations on T[0] are deferred.
        """
        T, Z, K = self.T, self.Z, self.K
        deferred = []
        for i in range(hi - 1, j - 1, -1):
            G = _rotation(T[0, i + 1, i + 1], -T[0, i + 1, i])
            T[0, :i + 2, i:i + 2] = T[0, :i + 2, i:i + 2] @ G
            T[0, i + 1, i] = 0.0
            if Z is not None:
                Z[0, :, i:i + 2] = Z[0, :, i:i + 2] @ G
            for f in range(K - 1, 0, -1):
                T[f, i:i + 2, i:] = G.T @ T[f, i:i + 2, i:]
                if f == k and i == j:
                    G = None
                    break
                G = _rotation(T[f, i + 1, i + 1], -T[f, i + 1, i])
                T[f, :i + 2, i:i + 2] = T[f, :i + 2, i:i + 2] @ G
                T[f, i + 1, i] = 0.0
                if Z is not None:
                    Z[f, :, i:i + 2] = Z[f, :, i:i + 2] @ G
            if G is not None:  # the rotation of Z_1, already accumulated
                deferred.append((i, G))
        for i, G in deferred:
            T[0, i:i + 2, i:] = G.T @ T[0, i:i + 2, i:]

    def flush_negligible_diagonal(self, blocks) -> None:
        """Set negligible diagonal entries of 1-by-1 blocks to zero (exact zero eigenvalue)."""
        T = self.T
        for start, size in blocks:
            if size == 1:
                d = T[:, start, start]
                d[np.abs(d) <= self.tol] = 0.0


# ----------------------------------------------------------------------------------------
# Reordering: direct swapping of adjacent diagonal blocks


def _swap_adjacent_blocks(T: np.ndarray, W: np.ndarray, i: int, p: int, q: int) -> None:
    """Swap the diagonal blocks of sizes p (at i) and q (at i + p) in place; accumulate W."""
    K = len(T)
    r, m = i + p + q, p * q
    T11, T12, T22 = T[:, i:i + p, i:i + p], T[:, i:i + p, i + p:r], T[:, i + p:r, i + p:r]
    # vec (column-major) of T11 X_k - X_{k+1} T22 = -T12.
    left = np.einsum("ab,kij->kaibj", np.eye(q), T11).reshape(K, m, m)
    right = np.einsum("kba,ij->kaibj", T22, np.eye(p)).reshape(K, m, m)
    rhs = -np.swapaxes(T12, 1, 2).reshape(K, m)
    try:
        x = _solve_cyclic(left, right, rhs)
    except np.linalg.LinAlgError:
        x = None
    if x is None or not np.all(np.isfinite(x)):
        raise SelfCheckError(
            f"cannot swap the diagonal blocks at {i} and {i + p}: "
            "their eigenvalues are too close to be separated"
        )
    X = np.swapaxes(x.reshape(K, q, p), 1, 2)
    basis = np.concatenate([X, np.broadcast_to(np.eye(q), (K, q, q))], axis=1)
    Q = np.linalg.qr(basis, mode="complete").Q
    T[:, :r, i:r] = T[:, :r, i:r] @ Q
    T[:, i:r, i:] = np.swapaxes(np.roll(Q, -1, axis=0), 1, 2) @ T[:, i:r, i:]
    W[:, :, i:r] = W[:, :, i:r] @ Q
    below = T[:, i + q:r, i:i + q]
    if np.any(_frobenius(below) > 100 * K * _EPS * _frobenius(T)):
        raise SelfCheckError(
            f"swap of the diagonal blocks at {i} and {i + p} rejected: "
            "their eigenvalues are too close to be separated stably"
        )
    below[...] = 0.0
    for start, size in ((i, q), (i + q, p)):
        if size == 2:
            _retriangularize_block(T, W, start)


def _solve_cyclic(A: np.ndarray, B: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Solve A_k x_k - B_k x_{k+1} = c_k (k = 0..K-1, x_K = x_0) by orthogonal elimination.

    Block row k couples x_k and x_{k+1}; the last one also x_0.  Eliminating x_0, x_1, ...
    in turn between block row k and a "spike" row (the last row, carrying a block in the
    current column and one in the last) leaves an upper block-triangular system with an
    extra last block column, solved backwards.
    """
    K, m, _ = A.shape
    if K == 1:
        return np.linalg.solve(A[0] - B[0], c[0])[None]
    # Row k after elimination: [R_k | F_k | G_k | r_k] acting on (x_k, x_{k+1}, x_{K-1}).
    done = np.empty((K - 1, m, 3 * m + 1))
    # Working pair: block row k on top, the spike (blocks in columns k and K-1) below.
    pair = np.zeros((2 * m, 3 * m + 1))
    pair[m:, :m], pair[m:, 2 * m:3 * m], pair[m:, -1] = -B[K - 1], A[K - 1], c[K - 1]
    for k in range(K - 1):
        pair[:m, :m], pair[:m, m:2 * m], pair[:m, -1] = A[k], -B[k], c[k]
        pair[:m, 2 * m:3 * m] = 0.0
        pair[m:, m:2 * m] = 0.0
        Q = _orthogonal_factor(pair[:, :m])
        rows = Q.T @ pair
        done[k] = rows[:m]
        pair[m:, :m] = rows[m:, m:2 * m]  # the spike moves on to column k + 1
        pair[m:, 2 * m:] = rows[m:, 2 * m:]
    x = np.empty((K, m))
    x[K - 1] = np.linalg.solve(pair[m:, :m] + pair[m:, 2 * m:3 * m], pair[m:, -1])
    for k in range(K - 2, -1, -1):
        R, F, G, r = done[k, :, :m], done[k, :, m:2 * m], done[k, :, 2 * m:3 * m], done[k, :, -1]
        x[k], info = lapack.dtrtrs(R, r - F @ x[k + 1] - G @ x[K - 1])
        if info != 0:
            raise np.linalg.LinAlgError("singular periodic Sylvester equation")
    return x


def _retriangularize_block(T: np.ndarray, W: np.ndarray, b: int) -> None:
    """Make the 2-by-2 diagonal block at b of T[1:] upper triangular (W_0 block fixed).

    Givens RQ steps from T[K-1] down to T[1]; the last rotation lands on the rows of
    T[0], whose block stays full (it carries the complex pair).
    """
    for k in range(len(T) - 1, 0, -1):
        G = _rotation(T[k, b + 1, b + 1], -T[k, b + 1, b])
        T[k, :b + 2, b:b + 2] = T[k, :b + 2, b:b + 2] @ G
        T[k, b + 1, b] = 0.0
        W[k, :, b:b + 2] = W[k, :, b:b + 2] @ G
        T[k - 1, b:b + 2, b:] = G.T @ T[k - 1, b:b + 2, b:]


_STRICT_LOWER = {m: np.tril_indices(m, -1) for m in (2, 3)}

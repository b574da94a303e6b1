r"""Stabilizing solutions of the discrete periodic Riccati difference equations.

Control form (backward in time; Brillante et al. 2016, eq. 3.10 with a cross term), indices mod N:

.. math::

    P_k = A_k^T P_{k+1} A_k + Q_k
          - (A_k^T P_{k+1} B_k + S_k)(R_k + B_k^T P_{k+1} B_k)^{-1}(B_k^T P_{k+1} A_k + S_k^T),

with the gain :math:`K_k = -(R_k + B_k^T P_{k+1} B_k)^{-1}(B_k^T P_{k+1} A_k + S_k^T)` of the
feedback ``u = K x`` (closed loop :math:`A_k + B_k K_k`, the studio's sign convention).

Filter form (forward in time; Brillante et al. 2016, eq. 3.9):

.. math::

    \Sigma_{k+1} = A_k \Sigma_k A_k^T + Q_k
          - (A_k \Sigma_k C_k^T + S_k)(R_k + C_k \Sigma_k C_k^T)^{-1}(A_k \Sigma_k C_k^T + S_k)^T,

solved through its dual control form (transpose, reverse time).

The structure-preserving method follows Hench & Laub (IEEE TAC 39(6), 1994) and Varga
(Numer. Linear Algebra Appl. 15, 2008): the N symplectic pencils of the periodic
Hamiltonian difference system are reduced orthogonally to one pencil whose stable deflating
subspace gives :math:`P_0`; the backward Riccati recursion, which is contractive towards
the stabilizing solution, then produces :math:`P_{N-1}, \dots, P_0`.  Existence and the
stabilizing property (stabilizability and detectability of the periodic pair) are
discussed in Bittanti & Colaneri, *Periodic Systems: Filtering and Control*, Springer 2009.

Every solution is checked before it is returned: the relative residual of each of the N
equations, :math:`R_k + B_k^T P_{k+1} B_k \succ 0`, and closed-loop Floquet multipliers
strictly inside the unit circle (P is symmetric by construction: every step is
symmetrized).  The structure of the pencil is reported as a self-check: the number of stable
eigenvalues, the symplectic pairing :math:`\mu \leftrightarrow 1/\mu`, the condition of the
stable basis and the asymmetry of the subspace solution before symmetrization.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Literal

import numpy as np
import scipy.linalg as sla

from periodic.errors import (
    ConvergenceError,
    InvalidArgumentError,
    NotStabilizingError,
    NumericalError,
    SelfCheckError,
)
from periodic.linalg.reduction import pencil_log_eigenvalues, reduce_periodic_pencil
from periodic.validation import positive_number as _positive

__all__ = [
    "SymplecticSplit",
    "RiccatiSolution",
    "RiccatiFilterSolution",
    "periodic_riccati",
    "periodic_riccati_filter",
]

_EPS = np.finfo(float).eps
# cond(U1) above this means the stable deflating subspace is not a graph [I; P]:
# a mode that no input reaches (or no weight sees) sits where P_0 should be.
_MAX_BASIS_CONDITION = 1e-3 / _EPS
_DEFAULT_SWEEPS = {"reduction": 10, "iteration": 100_000}

Method = Literal["reduction", "iteration"]


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class SymplecticSplit:
    r"""Self-check of the stable/unstable split of the periodic symplectic pencil.

    Attributes
    ----------
    log_eigenvalues : ndarray, complex, shape (2n,)
        :math:`\log\mu_i` of the formal product of the N symplectic pencils, sorted by
        increasing modulus; when the split is reliable the first n are the stable ones (the
        closed-loop multipliers).
    n_stable : int
        Number of eigenvalues inside the unit circle (n for a reliable split).
    pairing_error : float
        :math:`\max_i \chi(|\mu_i|, 1/|\mu_{2n+1-i}|)`, the chordal distance
        :math:`\chi(a, b) = |a-b|/\sqrt{(1+a^2)(1+b^2)}` between the i-th smallest
        modulus and the reciprocal of the i-th largest.  The pairing
        :math:`\mu \leftrightarrow 1/\mu` is exact in exact arithmetic, so this measures
        how well the reduction preserved the symplectic structure; the chordal metric is the
        one in which QZ is backward stable (zero and infinite eigenvalues included).
    basis_condition : float
        :math:`\kappa_2(U_1)` of the stable basis :math:`[U_1; U_2]`, :math:`P_0 = U_2 U_1^{-1}`
        (NaN when the split was not used).
    asymmetry : float
        :math:`\|P_0 - P_0^T\|_1 / \|P_0\|_1` of the subspace solution before
        symmetrization (NaN when the split was not used).
    used : bool
        Whether the subspace solution initialized the sweeps.  It is not used when the split is
        unreliable: ``n_stable != n``, a failed reordering, or a singular :math:`U_1`
        together with ``pairing_error > sqrt(eps)``.  This happens when the moduli of the
        multipliers span more than one 2n x 2n pencil can resolve (very long or very
        expansive periods).  The sweeps then start from :math:`P_N = 0`, which converges
        fast in exactly that regime (the closed loop contracts strongly), and the
        a-posteriori checks decide as always.
    """

    log_eigenvalues: np.ndarray
    n_stable: int
    pairing_error: float
    basis_condition: float
    asymmetry: float
    used: bool


@dataclass(frozen=True)
class RiccatiSolution:
    r"""Stabilizing N-periodic solution of the control-form periodic Riccati equation.

    Attributes
    ----------
    P : ndarray, shape (N, n, n)
        :math:`P_k`, symmetric.
    K : ndarray, shape (N, m, n)
        Gains of ``u = K x``; the closed loop is :math:`A_k + B_k K_k`.
    closed_loop_log_multipliers : ndarray, complex, shape (n,)
        Logarithms of the eigenvalues of :math:`(A+BK)_{N-1}\cdots(A+BK)_0`, computed from the
        factors (never the product), sorted by decreasing modulus.
    spectral_radius : float
        Spectral radius of the closed-loop monodromy (< 1).
    residuals : ndarray, shape (N,)
        Relative residual of equation k: :math:`\|P_k - \mathrm{rhs}_k\|_F` divided by the
        largest Frobenius norm among :math:`P_k`, :math:`A_k^TP_{k+1}A_k`, :math:`Q_k` and
        the correction term.
    method : str
        ``"reduction"`` or ``"iteration"``.
    sweeps : int
        Backward sweeps of the recursion around the period.
    time_s : float
        Wall-clock time of the call.
    split : SymplecticSplit or None
        Structure self-check of the pencil (``None`` for ``method="iteration"``).
    """

    P: np.ndarray
    K: np.ndarray
    closed_loop_log_multipliers: np.ndarray
    spectral_radius: float
    residuals: np.ndarray
    method: str
    sweeps: int
    time_s: float
    split: SymplecticSplit | None

    @property
    def closed_loop_multipliers(self) -> np.ndarray:
        """Floquet multipliers of the closed loop, :math:`\\exp` of the logarithms."""
        return np.exp(self.closed_loop_log_multipliers)

    @property
    def max_residual(self) -> float:
        """Largest relative residual over the N equations."""
        return float(np.max(self.residuals))


@dataclass(frozen=True)
class RiccatiFilterSolution:
    r"""Stabilizing N-periodic solution of the filter-form periodic Riccati equation.

    Attributes
    ----------
    Sigma : ndarray, shape (N, n, n)
        :math:`\Sigma_k`, the one-step prediction error covariance, symmetric.
    L : ndarray, shape (N, n, p)
        Predictor gains :math:`L_k = (A_k\Sigma_kC_k^T + S_k)(C_k\Sigma_kC_k^T + R_k)^{-1}`;
        the estimation error evolves with :math:`A_k - L_k C_k`.
    M : ndarray, shape (N, n, p)
        Current-estimator (filter) gains :math:`M_k = \Sigma_kC_k^T(C_k\Sigma_kC_k^T + R_k)^{-1}`.
    closed_loop_log_multipliers : ndarray, complex, shape (n,)
        Logarithms of the Floquet multipliers of :math:`A - L C`, by decreasing modulus.
    spectral_radius : float
        Spectral radius of the monodromy of :math:`A - L C` (< 1).
    residuals : ndarray, shape (N,)
        Relative residual of the equation giving :math:`\Sigma_{k+1}` (normalized as in
        :class:`RiccatiSolution`).
    method, sweeps, time_s, split
        As in :class:`RiccatiSolution` (``split`` refers to the dual control problem).
    """

    Sigma: np.ndarray
    L: np.ndarray
    M: np.ndarray
    closed_loop_log_multipliers: np.ndarray
    spectral_radius: float
    residuals: np.ndarray
    method: str
    sweeps: int
    time_s: float
    split: SymplecticSplit | None

    @property
    def closed_loop_multipliers(self) -> np.ndarray:
        """Floquet multipliers of :math:`A - L C`."""
        return np.exp(self.closed_loop_log_multipliers)

    @property
    def max_residual(self) -> float:
        """Largest relative residual over the N equations."""
        return float(np.max(self.residuals))


# -- validation -------------------------------------------------------------------------


def _as_matrix_sequence(name: str, value) -> np.ndarray:
    """A real finite array of shape (N, r, c) or (r, c); anything else names ``name``."""
    if value is None:
        raise InvalidArgumentError(name, "is required")
    try:
        arr = np.asarray(value)
    except Exception as exc:  # ragged nested sequences
        raise InvalidArgumentError(name, f"cannot be read as an array ({exc})") from None
    if arr.dtype == object or arr.dtype.kind not in "biufc":
        raise InvalidArgumentError(name, "must be a numeric array")
    if arr.dtype.kind == "c":
        if np.any(arr.imag != 0):
            raise InvalidArgumentError(name, "must be real")
        arr = arr.real
    arr = arr.astype(float)
    if arr.ndim not in (2, 3):
        raise InvalidArgumentError(name, f"must have shape (N, rows, cols) or (rows, cols), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(name, "contains NaN or inf")
    return arr


def _check_symmetric(name: str, X: np.ndarray) -> np.ndarray:
    gap = np.max(np.abs(X - np.swapaxes(X, 1, 2)), initial=0.0)
    scale = np.max(np.abs(X), initial=0.0)
    if gap > 100 * _EPS * max(scale, np.finfo(float).tiny):
        raise InvalidArgumentError(name, f"must be symmetric at every k (max |X - X^T| = {gap:.3g})")
    return 0.5 * (X + np.swapaxes(X, 1, 2))


def _equation_data(A, G, Q, R, S, *, filter_form: bool):
    """Validate and broadcast the data of one equation; errors name the user's argument.

    ``G`` is B (N, n, m) for the control form and C (N, p, n) for the filter form.  2-D
    arrays are constants; the period is that of A (or of the first 3-D argument).
    """
    gname = "C" if filter_form else "B"
    raw = {"A": A, gname: G, "Q": Q, "R": R}
    if S is not None:
        raw["S"] = S
    arrays = {name: _as_matrix_sequence(name, value) for name, value in raw.items()}
    periods = {name: a.shape[0] for name, a in arrays.items() if a.ndim == 3}
    N = periods.get("A", next(iter(periods.values()), 1))
    for name, Nk in periods.items():
        if Nk != N:
            raise InvalidArgumentError(name, f"has period {Nk}, but the other matrices have period {N}")
    if N < 1:
        raise InvalidArgumentError("A", "the period N must be at least 1")
    seq = {name: np.broadcast_to(a, (N,) + a.shape[-2:]) if a.ndim == 2 else a for name, a in arrays.items()}
    a, g = seq["A"], seq[gname]
    n = a.shape[1]
    if a.shape[2] != n:
        raise InvalidArgumentError("A", f"must be square at every k, got shape {a.shape[1:]}")
    if filter_form:
        if g.shape[2] != n:
            raise InvalidArgumentError("C", f"must have {n} columns (the state dimension), got {g.shape[2]}")
        q = g.shape[1]
    else:
        if g.shape[1] != n:
            raise InvalidArgumentError("B", f"must have {n} rows (the state dimension), got {g.shape[1]}")
        q = g.shape[2]
    if q < 1:
        raise InvalidArgumentError(gname, "must have at least one " + ("row" if filter_form else "column"))
    for name, shape in (("Q", (n, n)), ("R", (q, q)), ("S", (n, q))):
        if name in seq and seq[name].shape[1:] != shape:
            raise InvalidArgumentError(name, f"must have shape (N, {shape[0]}, {shape[1]}), got {seq[name].shape}")
    s = seq.get("S", np.zeros((N, n, q)))
    return a, g, _check_symmetric("Q", seq["Q"]), _check_symmetric("R", seq["R"]), s


def _sweep_limit(method: str, max_sweeps: int | None) -> int:
    if method not in _DEFAULT_SWEEPS:
        raise InvalidArgumentError("method", f"must be 'reduction' or 'iteration', got {method!r}")
    if max_sweeps is None:
        return _DEFAULT_SWEEPS[method]
    if isinstance(max_sweeps, bool) or int(max_sweeps) != max_sweeps or max_sweeps < 1:
        raise InvalidArgumentError("max_sweeps", f"must be a positive integer, got {max_sweeps!r}")
    return int(max_sweeps)



def _riccati_rhs(A, B, Q, R, S, X):
    r"""Batched :math:`A^TXA + Q - (A^TXB + S)(R + B^TXB)^{-1}(B^TXA + S^T)` and its parts.

    Returns the right-hand side, the scale used for relative residuals (largest Frobenius
    norm of the terms), the matrices :math:`H = R + B^TXB` and the gains
    :math:`K = -H^{-1}(B^TXA + S^T)`.
    """
    At = np.swapaxes(A, 1, 2)
    XA = X @ A
    XB = X @ B
    H = R + np.swapaxes(B, 1, 2) @ XB
    G = np.swapaxes(XB, 1, 2) @ A + np.swapaxes(S, 1, 2)
    try:
        K = -np.linalg.solve(H, G)
    except np.linalg.LinAlgError:
        raise NotStabilizingError("R + B^T P B is singular at the computed solution") from None
    AtXA = At @ XA
    correction = np.swapaxes(G, 1, 2) @ K
    rhs = AtXA + Q + correction
    scale = np.max(
        np.stack([np.linalg.norm(t, axis=(1, 2)) for t in (AtXA, Q, correction)]), axis=0
    )
    return rhs, scale, H, K


def _relative_residuals(lhs, rhs, scale) -> np.ndarray:
    denom = np.maximum(np.maximum(scale, np.linalg.norm(lhs, axis=(1, 2))), np.finfo(float).tiny)
    return np.linalg.norm(lhs - rhs, axis=(1, 2)) / denom


def _backward_sweep(A, B, Q, R, S, P_end):
    r"""One sweep :math:`P_{N-1}, \dots, P_0` of the recursion from :math:`P_N` = ``P_end``.

    Each step uses the closed-loop ("Joseph") form

    .. math:: P_k = (A_k+B_kK_k)^T P_{k+1} (A_k+B_kK_k) + Q_k + S_kK_k + K_k^TS_k^T + K_k^TR_kK_k,

    algebraically equal to the Riccati right-hand side at the optimal :math:`K_k`, and a sum
    of positive semidefinite terms whenever :math:`[[Q, S], [S^T, R]] \succeq 0`.
    """
    N, n, _ = A.shape
    P = np.empty((N, n, n))
    K = np.empty((N, B.shape[2], n))
    Pn = P_end
    for k in range(N - 1, -1, -1):
        a, b, s = A[k], B[k], S[k]
        PB = Pn @ b
        H = R[k] + b.T @ PB
        try:
            Kk = -np.linalg.solve(H, PB.T @ a + s.T)
        except np.linalg.LinAlgError:
            raise NumericalError(f"R + B^T P B is singular at k={k} during the backward recursion") from None
        Acl = a + b @ Kk
        SK = s @ Kk
        Pk = Acl.T @ Pn @ Acl + Q[k] + SK + SK.T + Kk.T @ R[k] @ Kk
        Pn = 0.5 * (Pk + Pk.T)
        P[k] = Pn
        K[k] = Kk
    return P, K


def _relative_change(new: np.ndarray, old: np.ndarray) -> float:
    return float(np.linalg.norm(new - old) / max(np.linalg.norm(new), np.finfo(float).tiny))


# -- the two methods ----------------------------------------------------------------------


def _symplectic_chain(A, B, Q, R, S):
    r"""The 2n x 2n pencils :math:`\tilde L_k [x_k; \lambda_k] = \tilde M_k [x_{k+1}; \lambda_{k+1}]`.

    The optimality conditions of the periodic LQ problem form the extended chain (Varga 2008)

    .. math::

        \begin{bmatrix} A_k & 0 & B_k \\ -Q_k & I & -S_k \\ S_k^T & 0 & R_k \end{bmatrix}
        \begin{bmatrix} x_k \\ \lambda_k \\ u_k \end{bmatrix}
        =
        \begin{bmatrix} I & 0 \\ 0 & A_k^T \\ 0 & -B_k^T \end{bmatrix}
        \begin{bmatrix} x_{k+1} \\ \lambda_{k+1} \end{bmatrix}.

    The m infinite eigenvalues per step (the column of :math:`u_k`) are deflated by an
    orthogonal row compression: with :math:`W_k = [B_k; -S_k; R_k] = Q_W [T; 0]`, the last
    2n rows of :math:`Q_W^T` times the chain no longer contain :math:`u_k`.  This needs
    only :math:`W_k` of full column rank, not :math:`R_k` invertible; when :math:`R_k \succ 0`
    the result is row-equivalent to the textbook pencil
    :math:`[[\bar A, 0], [-\bar Q, I]]`, :math:`[[I, G], [0, \bar A^T]]` with
    :math:`\bar A = A - BR^{-1}S^T`, :math:`\bar Q = Q - SR^{-1}S^T`, :math:`G = BR^{-1}B^T`.
    """
    N, n, m = B.shape
    eye = np.broadcast_to(np.eye(n), (N, n, n))
    zero = np.zeros((N, n, n))
    W = np.concatenate([B, -S, R], axis=1)
    Qw, Tw = np.linalg.qr(W, mode="complete")
    diag = np.abs(np.diagonal(Tw[:, :m, :], axis1=1, axis2=2))
    rank_tol = max(2 * n + m, 1) * _EPS * np.linalg.norm(W, axis=(1, 2))
    deficient = np.nonzero(np.min(diag, axis=1) <= rank_tol)[0]
    if deficient.size:
        raise InvalidArgumentError(
            "R",
            f"[B; S; R] is rank deficient at k={int(deficient[0])}: some input direction has "
            "neither cost nor effect, so R + B^T P B is singular for every P",
        )
    left = np.concatenate(
        [
            np.concatenate([A, zero], axis=2),
            np.concatenate([-Q, eye], axis=2),
            np.concatenate([np.swapaxes(S, 1, 2), np.zeros((N, m, n))], axis=2),
        ],
        axis=1,
    )
    right = np.concatenate(
        [
            np.concatenate([eye, zero], axis=2),
            np.concatenate([zero, np.swapaxes(A, 1, 2)], axis=2),
            np.concatenate([np.zeros((N, m, n)), -np.swapaxes(B, 1, 2)], axis=2),
        ],
        axis=1,
    )
    Zt = np.swapaxes(Qw[:, :, m:], 1, 2)
    return Zt @ left, Zt @ right


def _stable_subspace(A, B, Q, R, S, circle_tol: float):
    r""":math:`P_0` from the stable deflating subspace of the reduced symplectic pencil."""
    n = A.shape[1]
    Lc, Mc = _symplectic_chain(A, B, Q, R, S)
    red = reduce_periodic_pencil(Lc, Mc)
    s = float(red.log_scale)

    def log_moduli(alpha, beta):
        with np.errstate(divide="ignore"):
            return np.log(np.abs(alpha)) - np.log(np.abs(beta)) + s

    try:
        _, _, alpha, beta, _, Z = sla.ordqz(red.L, red.M, sort=lambda a, b: log_moduli(a, b) < 0, output="real")
    except ValueError:  # LAPACK tgsen could not reorder (eigenvalues too close to swap)
        alpha, beta = sla.eigvals(red.L, red.M, homogeneous_eigvals=True)
        Z = None
    if np.any((np.abs(alpha) == 0) & (np.abs(beta) == 0)):
        raise NotStabilizingError("the symplectic pencil is singular (a common null direction of L and M)")
    with np.errstate(divide="ignore"):
        logs = np.log(alpha.astype(complex)) - np.log(beta.astype(complex)) + s
    logs = logs.real + 1j * np.angle(np.exp(1j * logs.imag))
    moduli = logs.real
    if np.any(np.abs(moduli) <= circle_tol):
        worst = float(np.min(np.abs(moduli)))
        raise NotStabilizingError(
            "the symplectic pencil has eigenvalues on the unit circle (|log|mu|| = "
            f"{worst:.3g} <= {circle_tol:.3g}): the plant is not stabilizable or not detectable "
            "on the unit circle"
        )
    n_stable = int(np.count_nonzero(moduli < 0))
    order = np.argsort(moduli, kind="stable")
    small = np.exp(np.minimum(moduli[order][:n], 0.0))  # both in [0, 1]: no overflow
    reciprocal_large = np.exp(-np.maximum(moduli[order][::-1][:n], 0.0))
    pairing = float(
        np.max(np.abs(small - reciprocal_large) / np.sqrt((1 + small**2) * (1 + reciprocal_large**2)))
    )
    logs = _readonly(logs[order])
    if n_stable != n or Z is None:
        return None, SymplecticSplit(logs, n_stable, pairing, float("nan"), float("nan"), False)
    U1, U2 = Z[:n, :n], Z[n:, :n]
    basis_condition = float(np.linalg.cond(U1))
    if not basis_condition < _MAX_BASIS_CONDITION:
        if not pairing <= np.sqrt(_EPS):  # an unreliable split proves nothing
            return None, SymplecticSplit(logs, n_stable, pairing, basis_condition, float("nan"), False)
        raise NotStabilizingError(
            f"the stable deflating subspace is not a graph [I; P] (cond(U1) = {basis_condition:.3g}): "
            "the plant has an unstable mode that is not stabilizable"
        )
    P0 = np.linalg.solve(U1.T, U2.T).T
    asymmetry = float(np.linalg.norm(P0 - P0.T, 1) / max(np.linalg.norm(P0, 1), np.finfo(float).tiny))
    split = SymplecticSplit(logs, n_stable, pairing, basis_condition, asymmetry, True)
    return 0.5 * (P0 + P0.T), split


def _newton_correction(A, B, K, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    r"""Next :math:`P_N` from one sweep :math:`Y = F(X)` of the backward map F.

    The derivative of F at the current gains is :math:`E \mapsto \Phi^T E \Phi`, with
    :math:`\Phi = (A+BK)_{N-1}\cdots(A+BK)_0` the closed-loop monodromy; the Newton step
    solves the Stein equation :math:`D - \Phi^TD\Phi = Y - X` and returns X + D.  The
    product :math:`\Phi` is formed only as this Jacobian: its rounding errors slow the
    correction down but do not move the fixed point, which the sweeps and the residual check
    verify.  If :math:`\Phi` is not usable (overflow, non-finite step) the plain fixed-point
    update Y is returned.
    """
    Phi = np.eye(A.shape[1])
    for a, b, k in zip(A, B, K):
        Phi = (a + b @ k) @ Phi
    if not (np.all(np.isfinite(Phi)) and np.linalg.norm(Phi) < 1.0 / np.sqrt(_EPS)):
        return Y
    with warnings.catch_warnings():
        # near-marginal loops (an H-infinity level close to the norm) make this Stein equation
        # ill conditioned; the step is only an accelerator and its result is verified
        warnings.simplefilter("ignore", sla.LinAlgWarning)
        D = sla.solve_discrete_lyapunov(Phi.T, Y - X)
    if not np.all(np.isfinite(D)):
        return Y
    return X + 0.5 * (D + D.T)


def _solve_reduction(A, B, Q, R, S, max_sweeps: int, tol: float, circle_tol: float):
    r"""Subspace solution, then backward sweeps with Newton corrections of :math:`P_N`.

    Each sweep is verified, not trusted: the sweep with the smallest change of :math:`P_0`
    is returned, and a Newton step that makes the next sweep fail (singular
    :math:`R + B^TPB`) is replaced by the plain fixed-point update.
    """
    P0, split = _stable_subspace(A, B, Q, R, S, circle_tol)
    X = P0 if P0 is not None else np.zeros((A.shape[1],) * 2)
    plain = None
    best = None
    sweeps = 0
    while sweeps < max_sweeps:
        sweeps += 1
        try:
            P, K = _backward_sweep(A, B, Q, R, S, X)
        except NumericalError:
            if plain is None:
                raise
            X, plain = plain, None
            continue
        change = _relative_change(P[0], X)
        if best is None or change < best[0]:
            best = (change, P, K)
        if change <= tol:
            break
        plain = P[0]
        X = _newton_correction(A, B, K, X, plain)
    return best[1], best[2], sweeps, split


def _solve_iteration(A, B, Q, R, S, max_sweeps: int, tol: float):
    r"""Backward iteration from :math:`P_N = 0` until :math:`P_0` is periodic.

    The error contracts per period roughly by :math:`\rho(\Phi_{cl})^2`; with the observed
    ratio c of successive changes d, the remaining error is about :math:`d\,c/(1-c)`, and the
    iteration stops when :math:`d \le \mathrm{tol}\,(1 - c)` (or d reaches rounding level).
    """
    n = A.shape[1]
    P0 = np.zeros((n, n))
    previous = np.inf
    floor = 8 * n * _EPS  # relative change at rounding level
    for sweep in range(1, max_sweeps + 1):
        P, K = _backward_sweep(A, B, Q, R, S, P0)
        if not np.all(np.isfinite(P)) or np.linalg.norm(P[0]) > 1.0 / _EPS**4:
            raise NotStabilizingError(
                f"the backward Riccati iteration diverges (period {sweep}): the plant is not stabilizable"
            )
        change = _relative_change(P[0], P0)
        ratio = min(change / previous, 1.0) if previous > 0 else 0.0
        P0, previous = P[0], change
        if change <= max(tol * (1.0 - ratio), floor):
            return P, K, sweep, None
    raise ConvergenceError(
        f"the backward Riccati iteration did not converge in {max_sweeps} periods "
        f"(last relative change {previous:.3g}); the closed loop may be very lightly damped -- "
        "use method='reduction'"
    )


def _solve(A, B, Q, R, S, method: str, max_sweeps: int, tol: float, circle_tol: float):
    if method == "reduction":
        return _solve_reduction(A, B, Q, R, S, max_sweeps, tol, circle_tol)
    return _solve_iteration(A, B, Q, R, S, max_sweeps, tol)


# -- a-posteriori checks ------------------------------------------------------------------


def _check_definite(H: np.ndarray, label: str) -> None:
    lam_min = np.linalg.eigvalsh(H)[:, 0]
    scale = np.maximum(np.linalg.norm(H, 2, axis=(1, 2)), np.finfo(float).tiny)
    bad = np.nonzero(lam_min <= H.shape[1] * _EPS * scale)[0]
    if bad.size:
        raise NotStabilizingError(
            f"{label} is not positive definite at k={int(bad[0])} (smallest eigenvalue "
            f"{lam_min[bad[0]]:.3g}): the solution is not the stabilizing one"
        )


def _check_stable(Acl: np.ndarray, label: str) -> tuple[np.ndarray, float]:
    logs = pencil_log_eigenvalues(Acl)
    log_rho = float(np.max(logs.real))
    if not log_rho < 0:
        raise NotStabilizingError(
            f"the closed loop {label} is not stable (spectral radius of the monodromy "
            f"{np.exp(log_rho):.6g})"
        )
    return logs, float(np.exp(log_rho))


def _check_residuals(residuals: np.ndarray, residual_tol: float) -> None:
    worst = int(np.argmax(residuals))
    if not residuals[worst] <= residual_tol:
        raise SelfCheckError(
            f"relative residual {residuals[worst]:.3g} of equation k={worst} exceeds {residual_tol:.3g}"
        )


# -- public API ---------------------------------------------------------------------------


def periodic_riccati(
    A: np.ndarray,
    B: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray,
    S: np.ndarray | None = None,
    *,
    method: Method = "reduction",
    max_sweeps: int | None = None,
    tol: float = 1e-13,
    residual_tol: float = 1e-8,
    circle_tol: float = 1e-6,
) -> RiccatiSolution:
    r"""Stabilizing N-periodic solution of the control-form periodic Riccati equation.

    Solves, for k = 0..N-1 with :math:`P_N = P_0` (Brillante et al. 2016, eq. 3.10),

    .. math::

        P_k = A_k^T P_{k+1} A_k + Q_k - (A_k^T P_{k+1} B_k + S_k)
              (R_k + B_k^T P_{k+1} B_k)^{-1} (B_k^T P_{k+1} A_k + S_k^T),

    and returns the gain :math:`K_k = -(R_k + B_k^T P_{k+1} B_k)^{-1}(B_k^T P_{k+1} A_k + S_k^T)`
    of ``u = K x``; the closed loop :math:`A_k + B_k K_k` is stable.  For the LQ cost
    :math:`\sum_k x_k^TQ_kx_k + 2x_k^TS_ku_k + u_k^TR_ku_k` the optimal cost from
    :math:`x_0` is :math:`x_0^TP_0x_0`.

    Parameters
    ----------
    A : array_like, shape (N, n, n)
        State matrices of :math:`x_{k+1} = A_k x_k + B_k u_k`.  Any argument may also be a
        2-D constant matrix, repeated over the period.
    B : array_like, shape (N, n, m)
        Input matrices.
    Q : array_like, shape (N, n, n)
        State weights, symmetric (for an H2 problem :math:`C_{1}^TC_{1}`).
    R : array_like, shape (N, m, m)
        Input weights, symmetric (:math:`D_{12}^TD_{12}`).  Need not be invertible for
        ``method="reduction"``: only :math:`[B_k; S_k; R_k]` must have full column rank.
    S : array_like, shape (N, n, m), optional
        Cross weights (:math:`C_{1}^TD_{12}`); zero if omitted.
    method : {"reduction", "iteration"}
        ``"reduction"`` (default): structure-preserving.  The N symplectic pencils (see
        Notes) are reduced orthogonally to one 2n x 2n pencil
        (:func:`~periodic.linalg.reduction.reduce_periodic_pencil`), :func:`scipy.linalg.ordqz`
        orders its n stable eigenvalues first, :math:`P_0 = U_2U_1^{-1}` from the stable
        deflating subspace, then the recursion is swept backward around the period from
        :math:`P_N = P_0`; while :math:`P_0` is not reproduced, :math:`P_N` is corrected by
        a Newton step on the sweep map and swept again.  Cost :math:`O(N n^3)`.
        ``"iteration"``: backward iteration from :math:`P_N = 0` until periodic; a
        cross-check, slow when the closed loop is lightly damped (the error contracts by
        about :math:`\rho(\Phi_{cl})^2` per period).
    max_sweeps : int, optional
        Maximum backward sweeps over the period: sweeps (the first one plus Newton-corrected
        ones) for ``"reduction"`` (default 10; one or two are typical), periods for
        ``"iteration"`` (default 100000).
    tol : float
        Relative change of :math:`P_0` over one sweep at which sweeping stops (for
        ``"iteration"``, the estimated remaining error).
    residual_tol : float
        Largest accepted relative residual of any of the N equations.
    circle_tol : float
        Pencil eigenvalues with :math:`|\log|\mu|| \le` ``circle_tol`` (over the whole period)
        count as unit-circle eigenvalues: no stabilizing solution.  A unit-circle mode that
        the input cannot reach gives a defective pencil eigenvalue, which rounding moves off
        the circle by :math:`O(\sqrt{\epsilon})`, hence the default well above that.

    Returns
    -------
    RiccatiSolution
        P, K, closed-loop log-multipliers, spectral radius, per-equation residuals, method,
        sweeps, wall time and (for ``"reduction"``) the symplectic self-check.

    Raises
    ------
    InvalidArgumentError
        Wrong shapes, NaN/inf, non-symmetric Q or R, inconsistent periods, unknown method,
        or an input direction with no cost and no effect (``[B; S; R]`` rank deficient).
    NotStabilizingError
        No stabilizing solution: the plant is not stabilizable, or has unit-circle modes that
        the weights do not see (pencil eigenvalues on the unit circle), or the candidate fails
        :math:`R + B^TPB \succ 0` or closed-loop stability.
    SelfCheckError
        A residual exceeds ``residual_tol`` (for instance when ``max_sweeps`` sweeps could
        not reach a periodic solution from an unreliable split).
    ConvergenceError
        ``"iteration"`` did not converge in ``max_sweeps`` periods.

    Notes
    -----
    The Hamiltonian difference system of the LQ problem, with :math:`\lambda_k = P_kx_k` on
    the stable trajectories, is the chain
    :math:`\mathcal L_k [x_k; \lambda_k] = \mathcal M_k [x_{k+1}; \lambda_{k+1}]`; for
    :math:`R \succ 0`,

    .. math::

        \mathcal L_k = \begin{bmatrix} \bar A_k & 0 \\ -\bar Q_k & I \end{bmatrix},\quad
        \mathcal M_k = \begin{bmatrix} I & G_k \\ 0 & \bar A_k^T \end{bmatrix},\quad
        \bar A = A - BR^{-1}S^T,\ \bar Q = Q - SR^{-1}S^T,\ G = BR^{-1}B^T.

    The implementation uses the equivalent extended (3-block-row) pencil of Varga (2008)
    with the m infinite eigenvalues of each step deflated by an orthogonal QR compression,
    so :math:`R^{-1}` is never formed.  The eigenvalues of the formal product come in pairs
    :math:`\mu \leftrightarrow 1/\mu` (reported in ``split``); the n stable ones are the
    closed-loop multipliers.  Because each backward step is the Riccati map, whose
    linearization at the stabilizing solution is :math:`X \mapsto A_{cl}^TXA_{cl}`, the sweep
    damps errors in :math:`P_N` instead of amplifying them.

    References
    ----------
    J. J. Hench and A. J. Laub, "Numerical solution of the discrete-time periodic Riccati
    equation", IEEE Trans. Automat. Control 39(6):1197-1210, 1994.

    A. Varga, "On solving periodic Riccati equations", Numer. Linear Algebra Appl.
    15:809-835, 2008.

    S. Bittanti and P. Colaneri, *Periodic Systems: Filtering and Control*, Springer, 2009.

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> A = rng.standard_normal((4, 3, 3)); B = rng.standard_normal((4, 3, 1))
    >>> sol = periodic_riccati(A, B, np.eye(3), np.eye(1))
    >>> bool(sol.spectral_radius < 1 and sol.max_residual < 1e-10)
    True
    """
    t0 = time.perf_counter()
    A, B, Q, R, S = _equation_data(A, B, Q, R, S, filter_form=False)
    limit = _sweep_limit(method, max_sweeps)
    tol = _positive("tol", tol)
    residual_tol = _positive("residual_tol", residual_tol)
    circle_tol = _positive("circle_tol", circle_tol)
    P, _, sweeps, split = _solve(A, B, Q, R, S, method, limit, tol, circle_tol)
    P_next = np.roll(P, -1, axis=0)
    rhs, scale, H, K = _riccati_rhs(A, B, Q, R, S, P_next)
    _check_definite(H, "R + B^T P_{k+1} B")
    logs, rho = _check_stable(A + B @ K, "A + B K")
    residuals = _relative_residuals(P, rhs, scale)
    _check_residuals(residuals, residual_tol)
    return RiccatiSolution(
        P=_readonly(P),
        K=_readonly(K),
        closed_loop_log_multipliers=_readonly(logs),
        spectral_radius=rho,
        residuals=_readonly(residuals),
        method=method,
        sweeps=sweeps,
        time_s=time.perf_counter() - t0,
        split=split,
    )


def periodic_riccati_filter(
    A: np.ndarray,
    C: np.ndarray,
    Q: np.ndarray,
    R: np.ndarray,
    S: np.ndarray | None = None,
    *,
    method: Method = "reduction",
    max_sweeps: int | None = None,
    tol: float = 1e-13,
    residual_tol: float = 1e-8,
    circle_tol: float = 1e-6,
) -> RiccatiFilterSolution:
    r"""Stabilizing N-periodic solution of the filter-form periodic Riccati equation.

    Solves, for k = 0..N-1 with :math:`\Sigma_N = \Sigma_0` (Brillante et al. 2016, eq. 3.9),

    .. math::

        \Sigma_{k+1} = A_k\Sigma_kA_k^T + Q_k - (A_k\Sigma_kC_k^T + S_k)
                       (R_k + C_k\Sigma_kC_k^T)^{-1}(A_k\Sigma_kC_k^T + S_k)^T,

    the prediction-error covariance of the Kalman filter for
    :math:`x_{k+1} = A_kx_k + B_{1k}w_k`, :math:`y_k = C_kx_k + D_{21k}w_k` with
    :math:`Q = B_1B_1^T`, :math:`R = D_{21}D_{21}^T`, :math:`S = B_1D_{21}^T`.

    Parameters
    ----------
    A : array_like, shape (N, n, n)
    C : array_like, shape (N, p, n)
    Q : array_like, shape (N, n, n)
    R : array_like, shape (N, p, p)
    S : array_like, shape (N, n, p), optional
        As in the equation; 2-D constants are repeated over the period.
    method, max_sweeps, tol, residual_tol, circle_tol
        As in :func:`periodic_riccati` (applied to the dual problem).

    Returns
    -------
    RiccatiFilterSolution
        :math:`\Sigma`, the predictor gain
        :math:`L_k = (A_k\Sigma_kC_k^T + S_k)(C_k\Sigma_kC_k^T + R_k)^{-1}` (error dynamics
        :math:`A - LC`, stable), the current-estimator gain
        :math:`M_k = \Sigma_kC_k^T(C_k\Sigma_kC_k^T + R_k)^{-1}`, multipliers and checks.

    Raises
    ------
    InvalidArgumentError, NotStabilizingError, SelfCheckError, ConvergenceError
        As in :func:`periodic_riccati`, with "detectable" for "stabilizable".

    Notes
    -----
    Duality: with :math:`j = -k-1 \bmod N`, the data
    :math:`\tilde A_j = A_k^T`, :math:`\tilde B_j = C_k^T`, :math:`\tilde Q_j = Q_k`,
    :math:`\tilde R_j = R_k`, :math:`\tilde S_j = S_k` define a control-form equation whose
    stabilizing solution is :math:`\tilde P_j = \Sigma_{-j \bmod N}`: equation j of the dual,
    :math:`\tilde P_j = f(\tilde P_{j+1})`, is the transpose of the filter equation k because
    :math:`\tilde P_{j+1} = \Sigma_k` and :math:`\tilde P_j = \Sigma_{k+1}`.  The dual gain is
    :math:`\tilde K_j = -L_k^T` and the dual monodromy is the transpose of the monodromy of A.
    The checks (residuals, :math:`R + C\Sigma C^T \succ 0`, stability of :math:`A - LC`) are
    evaluated on the filter equation itself, in forward time, independently of the mapping.

    References
    ----------
    S. Bittanti and P. Colaneri, *Periodic Systems: Filtering and Control*, Springer, 2009
    (periodic Kalman filtering).

    A. Varga, "On solving periodic Riccati equations", Numer. Linear Algebra Appl.
    15:809-835, 2008.
    """
    t0 = time.perf_counter()
    A, C, Q, R, S = _equation_data(A, C, Q, R, S, filter_form=True)
    limit = _sweep_limit(method, max_sweeps)
    tol = _positive("tol", tol)
    residual_tol = _positive("residual_tol", residual_tol)
    circle_tol = _positive("circle_tol", circle_tol)
    N = A.shape[0]
    dual = (-np.arange(N) - 1) % N
    P, _, sweeps, split = _solve(
        np.swapaxes(A[dual], 1, 2),
        np.swapaxes(C[dual], 1, 2),
        Q[dual],
        R[dual],
        S[dual],
        method,
        limit,
        tol,
        circle_tol,
    )
    Sigma = P[(-np.arange(N)) % N]
    Sigma_next, scale, H, Kt = _riccati_rhs(
        np.swapaxes(A, 1, 2), np.swapaxes(C, 1, 2), Q, R, S, Sigma
    )
    _check_definite(H, "R + C Sigma_k C^T")
    L = -np.swapaxes(Kt, 1, 2)
    M = np.swapaxes(np.linalg.solve(H, C @ Sigma), 1, 2)
    logs, rho = _check_stable(A - L @ C, "A - L C")
    residuals = _relative_residuals(np.roll(Sigma, -1, axis=0), Sigma_next, scale)
    _check_residuals(residuals, residual_tol)
    return RiccatiFilterSolution(
        Sigma=_readonly(Sigma),
        L=_readonly(L),
        M=_readonly(M),
        closed_loop_log_multipliers=_readonly(logs),
        spectral_radius=rho,
        residuals=_readonly(residuals),
        method=method,
        sweeps=sweeps,
        time_s=time.perf_counter() - t0,
        split=split,
    )

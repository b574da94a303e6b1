r"""H-infinity norms (worst-case l2 / L2 gains) of periodic systems, with proved brackets.

Discrete time (DESIGN.md conventions, k = 0..N-1)::

    x_{k+1} = A_k x_k + B_k u_k,        y_k = C_k x_k + D_k u_k.

The l2-induced gain from u to y (zero initial state) equals the H-infinity norm of the
time-lifted LTI system :math:`G_L(z) = D_L + C_L(zI - \Phi)^{-1}B_L` (Bittanti & Colaneri
2009; lifting is an isometry of l2, so the gain is invariant).  An LTI system embedded
with any period N keeps its H-infinity norm (unlike the H2 norm, which gets
:math:`\sqrt N`).  :func:`discrete_hinf_norm` computes it with the level-set method of
Boyd & Balakrishnan (1990) and Bruinsma & Steinbuch (1990), evaluated in periodic,
structure-aware form:

* the level test at :math:`\gamma` is the periodic symplectic pencil chain
  :math:`\mathcal L_k(\gamma) z_k = \mathcal M_k(\gamma) z_{k+1}` (one 2n-dimensional relation
  per time step, :func:`level_pencil_chain`) reduced orthogonally to one pencil
  (:func:`periodic.linalg.reduction.reduce_periodic_pencil`): its eigenvalues
  :math:`e^{i\theta}` on the unit circle are exactly the lifted frequencies at which
  :math:`\gamma` is a singular value of :math:`G_L(e^{i\theta})`; neither the lifted
  symplectic pencil nor the long products :math:`\Phi = A_{N-1}\cdots A_0` enter the test;
* :math:`\sigma_{\max}(G_L(e^{i\theta}))` at the evaluation points comes from the banded LU
  factorization (partial pivoting) of the block-cyclic system of size N n that defines the
  steady state (:func:`lifted_frequency_response`), which needs no products of the
  :math:`A_k`.  Inside the iteration the lifted matrices formed by products are used
  instead when they reproduce the block-cyclic solve to 1e-12 at two test frequencies
  (hundreds of times cheaper for large N); the returned lower bound is always recomputed
  by the block-cyclic solve;
* the upper end of the bracket is proved by the periodic bounded-real lemma
  (:class:`BoundedRealCertificate`), the lower end is a singular value at a computed
  frequency, attained by a returned harmonic input (:class:`WorstCaseInput`).

Continuous time: see :func:`continuous_hinf_norm` (bisection on a monotone Riccati test
built from the Hamiltonian monodromy, and a harmonic input certificate) and
:func:`peak_gain` (the largest singular value of the harmonic transfer function on a
frequency grid).

References (full entries in REFERENCES.md): Boyd & Balakrishnan 1990; Bruinsma & Steinbuch
1990; Bittanti & Colaneri 2009; Colaneri 2000; Zhou, Doyle & Glover 1996; Zhou & Hagiwara
2002; Sandberg, Möllerstedt & Bernhardsson 2005; Varga & Van Dooren 2003.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
from scipy.optimize import minimize_scalar

from periodic.analysis.floquet import floquet
from periodic.equations.discrete_lyapunov import periodic_lyapunov_reverse
from periodic.equations.discrete_riccati import periodic_riccati
from periodic.errors import (
    ConvergenceError,
    InvalidArgumentError,
    NumericalError,
    SelfCheckError,
    UnstableSystemError,
)
from periodic.linalg.monodromy import default_intervals, factor_grid
from periodic.linalg.reduction import pencil_log_eigenvalues, reduce_periodic_pencil
from periodic.linalg.transition import magnus_factors, transition_factors
from periodic.systems import ContinuousPeriodicSystem, DiscretePeriodicSystem
from periodic.validation import finite_array, instance, integer, positive_number

__all__ = [
    "HinfNorm",
    "BoundedRealCertificate",
    "WorstCaseInput",
    "LevelTest",
    "hinf_norm",
    "discrete_hinf_norm",
    "continuous_hinf_norm",
    "lifted_frequency_response",
    "level_pencil_chain",
    "check_bounded_real",
    "hamiltonian_level_test",
    "peak_gain",
    "plot_peak_gain",
]

_EPS = np.finfo(float).eps
_TINY = np.finfo(float).tiny
_UNSTABLE = ("inf", "raise")


# -- results --------------------------------------------------------------------------------


@dataclass(frozen=True)
class WorstCaseInput:
    r"""A harmonic input that attains the lower bound (the lower certificate).

    Discrete time: the lifted input :math:`\bar u_j = U e^{i\theta j}`, i.e.
    :math:`u_{jN+k} = U_k e^{i\theta j}` (k = 0..N-1), produces the steady-state output
    :math:`y_{jN+k} = Y_k e^{i\theta j}` with :math:`\|Y\| = \text{gain}\,\|U\|`
    (:math:`\|U\| = 1`); its real part, windowed over many periods, has an output/input
    energy ratio that tends to ``gain``, so ``gain`` is a lower bound of the l2 gain.

    Continuous time: the Bloch wave :math:`u(t)` on one period (values at ``times``),
    continued by :math:`u(t + T) = e^{i\theta}u(t)`; ``gain`` is the ratio of the output to
    the input energy over one period of the steady-state (Bloch) response, computed by
    Gauss quadrature.

    Attributes
    ----------
    frequency : float
        :math:`\theta` in rad per period, in [0, pi] (discrete), or the Bloch frequency
        :math:`\theta/T` in rad per time unit, in [0, pi/T] (continuous).
    gain : float
        The output/input norm ratio attained (the certified lower bound).
    U : ndarray, complex, shape (N, m) (discrete) or (M, m) (continuous: u at ``times``)
    Y : ndarray, complex, shape (N, p) or (M, p)
    times : ndarray or None
        Continuous time: the quadrature nodes in [0, T] at which ``U``, ``Y`` are given.
    weights : ndarray or None
        Continuous time: the quadrature weights of ``times``.
    residual : float
        Relative residual of the computation that produced ``U`` (discrete: 0, the gain is
        a singular value computed by an SVD; continuous: residual of the quasi-periodic
        boundary-value solve, i.e. how exactly ``Y`` is the response to ``U``).
    """

    frequency: float
    gain: float
    U: np.ndarray
    Y: np.ndarray
    times: np.ndarray | None = None
    weights: np.ndarray | None = None
    residual: float = 0.0


@dataclass(frozen=True)
class BoundedRealCertificate:
    r"""A proof that the gain is at most ``level`` (periodic bounded-real lemma).

    Discrete time: symmetric :math:`X_k` (k = 0..N-1, :math:`X_N = X_0`) with

    .. math::

        R_k = \gamma^2 I - D_k^TD_k - B_k^TX_{k+1}B_k \succ 0, \qquad
        E_k = X_k - A_k^TX_{k+1}A_k - C_k^TC_k - L_k^TR_k^{-1}L_k \succeq 0,

    :math:`L_k = B_k^TX_{k+1}A_k + D_k^TC_k`, for an asymptotically stable :math:`A`.  With
    :math:`V_k = x_k^TX_kx_k`, completing the square gives
    :math:`V_{k+1} - V_k = \gamma^2|u_k|^2 - |y_k|^2 - x_k^TE_kx_k - |R_k^{1/2}(u_k - R_k^{-1}L_kx_k)|^2
    \le \gamma^2|u_k|^2 - |y_k|^2`; summing from :math:`x_0 = 0` (and :math:`x_k \to 0`,
    since A is stable and u is in l2) gives :math:`\|y\|^2 \le \gamma^2\|u\|^2`.  Both
    conditions are checked by eigenvalues of the computed matrices, with ``E_k`` required to
    exceed its own rounding bound: the inequality is verified, not just a small residual.

    Continuous time: the stabilizing T-periodic solution :math:`X(t)` of the H-infinity
    Riccati differential equation at level :math:`\gamma` (see :func:`continuous_hinf_norm`)
    at the grid times, with the checks listed in ``checks``.

    Attributes
    ----------
    level : float
        :math:`\gamma_u`, the proved upper bound.
    X : ndarray, shape (N, n, n) (discrete) or (K, n, n) (continuous, at ``grid[:-1]``)
    kind : str
    checks : dict
        Named scalar checks (all must hold for the certificate to be returned):
        discrete -- ``min_eig_R`` (relative to the size of its terms, > 0),
        ``inequality_margin`` (:math:`\min_k\lambda_{\min}(E_k)` over its rounding bound, > 1),
        ``min_eig_X``, ``residual`` (relative residual of the Riccati equation solved),
        ``epsilon`` (the margin :math:`\varepsilon I` added to :math:`C^TC` in the equation
        solved, so that the inequality holds strictly), ``closed_loop_spectral_radius``
        (worst-case closed loop :math:`A + BR^{-1}L`), ``open_loop_spectral_radius``;
        continuous -- see :class:`LevelTest`.
    grid : ndarray or None
        Continuous time: the sub-interval end points.
    """

    level: float
    X: np.ndarray
    kind: str
    checks: dict = field(default_factory=dict)
    grid: np.ndarray | None = None


@dataclass(frozen=True)
class HinfNorm:
    r"""The H-infinity norm of a periodic system with a proved bracket.

    Attributes
    ----------
    norm : float
        Best estimate.  Discrete: the attained peak (``lower``; the level-set iteration
        converges to the maximum of :math:`\sigma_{\max}` to rounding).  Continuous: the
        geometric mean of ``lower`` and ``upper``.  ``inf`` when the system is not
        asymptotically stable (see ``reason``).
    lower : float
        Proved lower bound, attained by ``worst_case_input``.
    upper : float
        Proved upper bound, the level of ``certificate``.
    peak_frequency : float
        Frequency of the worst-case input: lifted frequency in rad per period, in [0, pi]
        (discrete), or Bloch frequency in rad per time unit, in [0, pi/T] (continuous).
    iterations : int
        Level-set iterations (discrete) or level tests (continuous).
    method : str
    certificate : BoundedRealCertificate or None
    worst_case_input : WorstCaseInput or None
    time : {"discrete", "continuous"}
    reason : str or None
        Why the norm is infinite (not asymptotically stable), or how a degenerate case was
        settled (static gain, no inputs/outputs).
    time_s : float
        Wall-clock time of the call.
    details : dict
        Timings (``time_search_s``: level set or bisection, ``time_certificate_s``:
        verified upper bound, ``time_lower_s``) and the evaluation mode used.
    """

    norm: float
    lower: float
    upper: float
    peak_frequency: float
    iterations: int
    method: str
    certificate: BoundedRealCertificate | None
    worst_case_input: WorstCaseInput | None
    time: str
    reason: str | None = None
    time_s: float = 0.0
    details: dict = field(default_factory=dict)

    @property
    def relative_width(self) -> float:
        """``(upper - lower) / upper`` (0 for a zero norm, NaN for an infinite one)."""
        if not np.isfinite(self.upper):
            return float("nan")
        if self.upper == 0.0:
            return 0.0
        return (self.upper - self.lower) / self.upper

    def to_dict(self) -> dict:
        """JSON-ready summary: the ``analyze --hinf`` object of DESIGN.md.

        Keys ``norm``, ``lower``, ``upper`` (the proved bracket) and ``peak_frequency``;
        non-finite values become ``None`` and ``reason`` says why.  Also ``relative_width``,
        ``iterations``, ``method`` and ``certificate`` (its kind, level and checks).
        """

        def num(v):
            return float(v) if v is not None and np.isfinite(v) else None

        out = {
            "norm": num(self.norm),
            "lower": num(self.lower),
            "upper": num(self.upper),
            "peak_frequency": num(self.peak_frequency),
            "relative_width": num(self.relative_width),
            "iterations": int(self.iterations),
            "method": self.method,
            "certificate": None
            if self.certificate is None
            else {
                "kind": self.certificate.kind,
                "level": float(self.certificate.level),
                "checks": {k: num(v) for k, v in self.certificate.checks.items()},
            },
        }
        if self.reason is not None:
            out["reason"] = self.reason
        return out


# -- discrete: frequency response from the block-cyclic system --------------------------------


class _CyclicResponse:
    r""":math:`G_L(e^{i\theta})` from the block-cyclic steady-state equations (banded LU).

    For the lifted input :math:`\bar u_j = U z^j` the steady state is
    :math:`x_{jN+k} = X_k z^j` with

    .. math::

        z X_0 - A_{N-1}X_{N-1} = B_{N-1}U_{N-1},\qquad X_k - A_{k-1}X_{k-1} = B_{k-1}U_{k-1}
        \ (k = 1..N-1),\qquad Y_k = C_kX_k + D_kU_k.

    The N n x N n matrix is block bidiagonal plus one corner block.  Ordering the blocks
    around the ring as 0, N-1, 1, N-2, 2, ... ("folding" the cycle) puts every coupling
    within two block positions, so the matrix is banded with bandwidths below 3n; its LU
    factorization with partial pivoting (LAPACK ``gbsv``) is backward stable and costs
    :math:`O(N n^3)`.  Forming :math:`(zI - \Phi)^{-1}` instead needs the products
    :math:`\Phi`, :math:`C_k\Phi(k, 0)`, :math:`\Phi(N, l)B_l`, which lose digits when the
    factors are individually expanding or strongly non-normal (transient growth inside the
    period) even if :math:`G_L` itself is moderate: the cyclic system has the conditioning
    of the steady-state problem (the distance of z to the multipliers), not that of the
    products.
    """

    def __init__(self, A, B, C, D):
        N, n, _ = A.shape
        m, p = B.shape[2], C.shape[1]
        self.N, self.n, self.m, self.p = N, n, m, p
        self.C, self.D = C, D
        if n == 0:
            return
        # Folded block order: position of block k.
        order = np.empty(N, dtype=int)
        order[0::2] = np.arange((N + 1) // 2)
        order[1::2] = N - 1 - np.arange(N // 2)
        pos = np.empty(N, dtype=int)
        pos[order] = np.arange(N)
        a, b = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        rows, cols, vals = [], [], []
        for k in range(N):
            prev = (k - 1) % N
            rows.append(pos[k] * n + a.ravel())
            cols.append(pos[prev] * n + b.ravel())
            vals.append(-A[prev].ravel())
            if k > 0:
                rows.append(pos[k] * n + np.arange(n))
                cols.append(pos[k] * n + np.arange(n))
                vals.append(np.ones(n))
        rows, cols, vals = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
        self.lower = int(max(np.max(rows - cols), 0))
        self.upper = int(max(np.max(cols - rows), 0))
        size = N * n
        self.ab = np.zeros((self.lower + self.upper + 1, size), dtype=complex)
        np.add.at(self.ab, (self.upper + rows - cols, cols), vals)
        self.zpos = (np.full(n, self.upper), pos[0] * n + np.arange(n))
        rhs = np.zeros((N, n, N * m), dtype=complex)
        for k in range(N):
            prev = (k - 1) % N
            rhs[pos[k], :, prev * m : (prev + 1) * m] = B[prev]
        self.rhs = rhs.reshape(size, N * m)
        self.pos = pos

    def __call__(self, theta: float) -> np.ndarray:
        N, n, m, p = self.N, self.n, self.m, self.p
        G = np.zeros((N, p, N * m), dtype=complex)
        for k in range(N):
            G[k, :, k * m : (k + 1) * m] = self.D[k]
        if n:
            z = complex(np.cos(theta), np.sin(theta))
            ab = self.ab.copy()
            ab[self.zpos] += z
            X = _solve_banded(self.lower, self.upper, ab, self.rhs)
            X = X.reshape(N, n, N * m)[self.pos]
            G += np.einsum("kpn,knj->kpj", self.C, X)
        return G.reshape(N * p, N * m)

    def sigma(self, theta: float) -> float:
        return float(np.linalg.svd(self(theta), compute_uv=False)[0])

    def worst_case(self, theta: float) -> WorstCaseInput:
        G = self(theta)
        U, s, Vh = np.linalg.svd(G)
        v = Vh[0].conj()
        return WorstCaseInput(
            frequency=float(theta),
            gain=float(s[0]),
            U=_readonly(v.reshape(self.N, self.m)),
            Y=_readonly((G @ v).reshape(self.N, self.p)),
        )


def _lifted_matrices(A, B, C, D):
    r"""Lifted :math:`\Phi, B_L, C_L, D_L` by products (as in the lifting of Meyer & Burrus)."""
    N, n, _ = A.shape
    m, p = B.shape[2], C.shape[1]
    Bl = np.zeros((n, N * m))
    tail = np.eye(n)
    for l in range(N - 1, -1, -1):
        Bl[:, l * m : (l + 1) * m] = tail @ B[l]
        tail = tail @ A[l]
    Cl = np.zeros((N * p, n))
    head = np.eye(n)
    for i in range(N):
        Cl[i * p : (i + 1) * p] = C[i] @ head
        head = A[i] @ head
    Dl = np.zeros((N * p, N * m))
    for l in range(N):
        Dl[l * p : (l + 1) * p, l * m : (l + 1) * m] = D[l]
        response = B[l]
        for i in range(l + 1, N):
            Dl[i * p : (i + 1) * p, l * m : (l + 1) * m] = C[i] @ response
            response = A[i] @ response
    return tail, Bl, Cl, Dl


class _Evaluator:
    r"""Evaluation points of :math:`\sigma_{\max}(G_L(e^{i\theta}))` for the level-set iteration.

    The reference is the banded block-cyclic solve (:class:`_CyclicResponse`, no products).
    When the lifted matrices formed by products reproduce it to :math:`10^{-12}` (relative,
    at two test frequencies), the iteration evaluates with them instead
    (:math:`(zI - \Phi)^{-1}` of size n, hundreds of times cheaper for large N).  Products
    lose digits when the factors are individually expanding or strongly non-normal, and
    the test then keeps the banded solve.  Either way, the returned lower bound and its
    worst-case input are recomputed with the banded solve (:meth:`worst_case`).
    """

    def __init__(self, A, B, C, D):
        self.banded = _CyclicResponse(A, B, C, D)
        self.mode = "banded LU of the block-cyclic steady state"
        self.lifted = None
        N, n = A.shape[0], A.shape[1]
        if n == 0 or N == 1:
            return
        with np.errstate(all="ignore"):
            lifted = _lifted_matrices(A, B, C, D)
        if not all(np.all(np.isfinite(M)) for M in lifted):
            return
        self.lifted = lifted
        worst = 0.0
        for theta in (0.3, 2.1):
            G_ref = self.banded(theta)
            worst = max(worst, float(np.linalg.norm(self._lifted_response(theta) - G_ref) / max(np.linalg.norm(G_ref), _TINY)))
        if worst <= 1e-12:
            self.mode = f"lifted products (agree with the block-cyclic solve to {worst:.1e}); final value by the block-cyclic solve"
        else:
            self.lifted = None

    def _lifted_response(self, theta: float) -> np.ndarray:
        Phi, Bl, Cl, Dl = self.lifted
        z = complex(np.cos(theta), np.sin(theta))
        return Cl @ np.linalg.solve(z * np.eye(Phi.shape[0]) - Phi, Bl) + Dl

    def sigma(self, theta: float) -> float:
        if self.lifted is None:
            return self.banded.sigma(theta)
        return float(np.linalg.svd(self._lifted_response(theta), compute_uv=False)[0])

    def worst_case(self, theta: float) -> WorstCaseInput:
        return self.banded.worst_case(theta)


def lifted_frequency_response(system: DiscretePeriodicSystem, frequencies) -> np.ndarray:
    r"""Frequency response :math:`G_L(e^{i\theta})` of the lifted system, without products.

    Parameters
    ----------
    system : DiscretePeriodicSystem
    frequencies : array_like
        Lifted frequencies :math:`\theta` in rad per period.

    Returns
    -------
    ndarray, complex, shape (len(frequencies), N p, N m)
        Input block l is :math:`u_{jN+l}`, output block i is :math:`y_{jN+i}` (the block
        order of :func:`periodic.transforms.lifting.lift`).  Computed from the block-cyclic
        steady-state equations by a banded LU factorization (see :class:`_CyclicResponse`).
    """
    instance("system", system, DiscretePeriodicSystem, "a DiscretePeriodicSystem")
    theta = np.atleast_1d(finite_array("frequencies", frequencies)).ravel()
    resp = _CyclicResponse(*_discrete_data(system))
    return np.stack([resp(t) for t in theta]) if theta.size else np.zeros((0, system.period * system.n_outputs, system.period * system.n_inputs), complex)


# -- discrete: the level test --------------------------------------------------------------


def level_pencil_chain(A, B, C, D, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    r"""The periodic symplectic pencil chain of the level test at :math:`\gamma`.

    A lifted frequency :math:`e^{i\theta}` makes :math:`\gamma` a singular value of
    :math:`G_L(e^{i\theta})` iff the system and its adjoint have a joint Floquet solution with
    multiplier :math:`e^{i\theta}`:

    .. math::

        x_{k+1} = A_kx_k + B_ku_k,\quad
        \lambda_k = A_k^T\lambda_{k+1} + C_k^Ty_k,\quad
        \gamma^2u_k = B_k^T\lambda_{k+1} + D_k^Ty_k,\quad y_k = C_kx_k + D_ku_k,

    i.e. the extended chain (Zhou, Doyle & Glover 1996 for the LTI case; one block per step)

    .. math::

        \begin{bmatrix} A_k & 0 & B_k \\ -C_k^TC_k & I & -C_k^TD_k \\
        D_k^TC_k & 0 & D_k^TD_k - \gamma^2 I \end{bmatrix}
        \begin{bmatrix} x_k \\ \lambda_k \\ u_k \end{bmatrix}
        =
        \begin{bmatrix} I & 0 \\ 0 & A_k^T \\ 0 & -B_k^T \end{bmatrix}
        \begin{bmatrix} x_{k+1} \\ \lambda_{k+1} \end{bmatrix}.

    (It is the LQ chain of :mod:`periodic.equations.discrete_riccati` with
    :math:`Q = C^TC`, :math:`S = C^TD`, :math:`R = D^TD - \gamma^2I`.)  The m columns of
    :math:`u_k` are deflated by an orthogonal row compression (the last 2n rows of
    :math:`Q_W^T`, :math:`W_k = [B_k; -C_k^TD_k; D_k^TD_k - \gamma^2I] = Q_W[T; 0]`), leaving
    :math:`\mathcal L_k z_k = \mathcal M_k z_{k+1}` with :math:`z_k = [x_k; \lambda_k]`.  A
    Floquet solution with :math:`U = 0` would need a unit-circle multiplier of A, so for a
    stable A the unit-circle eigenvalues of the formal product are exactly the lifted
    frequencies at which :math:`\gamma` is a singular value.

    Parameters
    ----------
    A, B, C, D : ndarray, shapes (N, n, n), (N, n, m), (N, p, n), (N, p, m)
    gamma : float

    Returns
    -------
    L, M : ndarray, shape (N, 2n, 2n)
    """
    A, B, C, D = (np.asarray(x, dtype=float) for x in (A, B, C, D))
    N, n, m = B.shape
    Ct = np.swapaxes(C, 1, 2)
    Q = Ct @ C
    S = Ct @ D
    R = np.swapaxes(D, 1, 2) @ D - gamma**2 * np.eye(m)
    eye = np.broadcast_to(np.eye(n), (N, n, n))
    zero = np.zeros((N, n, n))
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
    if m == 0:
        return left, right
    W = np.concatenate([B, -S, R], axis=1)
    Qw, _ = np.linalg.qr(W, mode="complete")
    Zt = np.swapaxes(Qw[:, :, m:], 1, 2)
    return Zt @ left, Zt @ right


def _chain_log_eigenvalues(L, M) -> np.ndarray:
    """Complex logarithms of the eigenvalues of the formal product of the chain."""
    red = reduce_periodic_pencil(L, M)
    alpha, beta = sla.eigvals(red.L, red.M, homogeneous_eigvals=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        real = np.log(np.abs(alpha)) - np.log(np.abs(beta)) + float(red.log_scale)
        angle = np.angle(alpha * np.conj(beta))
    return real + 1j * angle


def _pairing_error(logs: np.ndarray) -> float:
    r"""Departure from the symplectic pairing :math:`\log|\mu| \leftrightarrow -\log|\mu|`.

    Over the eigenvalues with :math:`|\log|\mu|| < 10` (the far ones are resolved only in
    the chordal sense): the largest :math:`|r_i + r_{d+1-i}|` of the sorted log-moduli.  The
    reduction to one pencil is not structure preserving, and when the multipliers of the
    chain span many orders of magnitude the eigenvalues near the unit circle lose digits;
    this measures by how much.
    """
    r = np.sort(logs.real[np.isfinite(logs.real) & (np.abs(logs.real) < 10.0)])
    if r.size == 0:
        return 0.0
    return float(np.max(np.abs(r + r[::-1])))


def _circle_angles(logs: np.ndarray, circle_tol: float) -> np.ndarray:
    """Angles in [0, pi] of the eigenvalues within the (pairing-widened) circle tolerance."""
    tol = min(max(circle_tol, 4.0 * _pairing_error(logs)), 0.05)
    on = np.isfinite(logs.real) & (np.abs(logs.real) <= tol)
    return np.sort(np.abs(logs.imag[on]))


# -- discrete: the upper certificate -------------------------------------------------------


def _bounded_real_terms(A, B, C, D, gamma, X):
    """R_k, E_k and the rounding scale of E_k for the candidate X (all batched over k)."""
    N, n, m = B.shape
    Xn = np.roll(X, -1, axis=0)
    Bt = np.swapaxes(B, 1, 2)
    Dt = np.swapaxes(D, 1, 2)
    R = gamma**2 * np.eye(m) - Dt @ D - Bt @ Xn @ B
    R = 0.5 * (R + np.swapaxes(R, 1, 2))
    L = Bt @ Xn @ A + Dt @ C
    AXA = np.swapaxes(A, 1, 2) @ Xn @ A
    CC = np.swapaxes(C, 1, 2) @ C
    corr = np.swapaxes(L, 1, 2) @ np.linalg.solve(R, L) if m else np.zeros_like(AXA)
    E = X - AXA - CC - corr
    E = 0.5 * (E + np.swapaxes(E, 1, 2))
    fro = lambda T: np.linalg.norm(T, axis=(1, 2))  # noqa: E731
    scale = fro(X) + fro(AXA) + fro(CC) + fro(corr)
    scaleR = gamma**2 + fro(Dt @ D) + fro(Bt @ Xn @ B)
    return R, E, L, scale, scaleR


def check_bounded_real(system: DiscretePeriodicSystem, gamma: float, X) -> dict:
    r"""Check a discrete bounded-real certificate independently of how X was found.

    Parameters
    ----------
    system : DiscretePeriodicSystem
    gamma : float
    X : array_like, shape (N, n, n)
        Symmetric candidate (``X[k]`` is :math:`X_k`, :math:`X_N = X_0`).

    Returns
    -------
    dict
        ``min_eig_R`` -- :math:`\min_k\lambda_{\min}(R_k)` divided by the size of its terms;
        ``inequality_margin`` -- :math:`\min_k\lambda_{\min}(E_k)/\tau_k` with
        :math:`\tau_k = 8(n+m)\varepsilon\cdot(\|X_k\|_F + \|A_k^TX_{k+1}A_k\|_F + \|C_k^TC_k\|_F
        + \|L_k^TR_k^{-1}L_k\|_F)` the rounding bound of forming :math:`E_k`;
        ``min_eig_X``; ``open_loop_spectral_radius``; ``asymmetry`` (max entry of
        :math:`X - X^T`; the check uses the symmetric part, the only one
        :math:`x^TXx` sees); ``holds`` -- True when
        ``min_eig_R > 0``, ``inequality_margin > 1`` and A is stable, which proves
        :math:`\|G\|_{l_2\to l_2} \le \gamma` (:class:`BoundedRealCertificate`).
    """
    instance("system", system, DiscretePeriodicSystem, "a DiscretePeriodicSystem")
    gamma = positive_number("gamma", gamma)
    A, B, C, D = _discrete_data(system)
    X = finite_array("X", X)
    N, n = A.shape[0], A.shape[1]
    if X.shape != (N, n, n):
        raise InvalidArgumentError("X", f"must have shape ({N}, {n}, {n}), got {X.shape}")
    asymmetry = float(np.max(np.abs(X - np.swapaxes(X, 1, 2)), initial=0.0))
    X = 0.5 * (X + np.swapaxes(X, 1, 2))  # V = x^T X x sees only the symmetric part
    R, E, _, scale, scaleR = _bounded_real_terms(A, B, C, D, gamma, X)
    m = B.shape[2]
    tau = 8 * (n + m) * _EPS * np.maximum(scale, _TINY)
    min_R = float(np.min(np.linalg.eigvalsh(R)[:, 0] / scaleR)) if m else math.inf
    margin = float(np.min(np.linalg.eigvalsh(E)[:, 0] / tau)) if n else math.inf
    rho = _spectral_radius_discrete(system)
    return {
        "min_eig_R": min_R,
        "inequality_margin": margin,
        "min_eig_X": float(np.min(np.linalg.eigvalsh(X)[:, 0])) if n else 0.0,
        "open_loop_spectral_radius": rho,
        "asymmetry": asymmetry,
        "holds": bool(min_R > 0 and margin > 1 and rho < 1),
    }


def _riccati_candidate(A, B, C, D, gamma):
    r"""Stabilizing solution of the H-infinity Riccati equation at level gamma (or None).

    The equation :math:`X = A^TX^+A + C^TC + L^TR^{-1}L`,
    :math:`R = \gamma^2I - D^TD - B^TX^+B \succ 0`, is the control-form equation of
    :func:`periodic.equations.discrete_riccati.periodic_riccati` for :math:`P = -X` with
    :math:`Q = -C^TC`, :math:`S = -C^TD`, :math:`R_{LQ} = \gamma^2I - D^TD`: its checks
    :math:`R_{LQ} + B^TPB \succ 0` and "A + BK stable" are exactly :math:`R \succ 0` and
    stability of the worst-case closed loop.  Its residual tolerance is relaxed here
    (1e-5): near the norm the worst-case closed loop is almost marginal and the sweeps
    converge slowly; :func:`_newton_polish` then drives the residual to rounding level.
    """
    N, n, m = B.shape
    Ct = np.swapaxes(C, 1, 2)
    Q = Ct @ C
    Q = 0.5 * (Q + np.swapaxes(Q, 1, 2))
    Rlq = gamma**2 * np.eye(m) - np.swapaxes(D, 1, 2) @ D
    Rlq = 0.5 * (Rlq + np.swapaxes(Rlq, 1, 2))
    try:
        sol = periodic_riccati(A, B, -Q, Rlq, -(Ct @ D), circle_tol=1e-300, residual_tol=1e-5)
    except (NumericalError, InvalidArgumentError):
        return None
    return -np.asarray(sol.P)


def _newton_polish(A, B, C, D, gamma, X, epsilon, steps=4):
    r"""Newton steps on the Riccati equation with :math:`C^TC + \varepsilon I` (Kleinman form).

    With :math:`K = R^{-1}L` and :math:`A_{cl} = A + BK`, the derivative of
    :math:`F(X)_k = A_k^TX_{k+1}A_k + C_k^TC_k + \varepsilon I + L_k^TR_k^{-1}L_k - X_k` is
    :math:`\Delta \mapsto A_{cl,k}^T\Delta_{k+1}A_{cl,k} - \Delta_k` (the gain terms cancel), so a
    step solves the reverse periodic Lyapunov equation
    :math:`\Delta_k = A_{cl,k}^T\Delta_{k+1}A_{cl,k} + F(X)_k`
    (:func:`periodic.equations.discrete_lyapunov.periodic_lyapunov_reverse`).  Quadratic
    convergence near the stabilizing solution (the largest relative residual need not
    decrease at the first step); iteration stops at rounding level or when a step breaks
    :math:`R \succ 0`.  Returns the X with the smallest residual and that residual.
    """
    n = A.shape[1]

    def residual(Xc):
        R, E, L, scale, _ = _bounded_real_terms(A, B, C, D, gamma, Xc)
        F = -(E - epsilon * np.eye(n))
        return R, L, F, float(np.max(np.linalg.norm(F, axis=(1, 2)) / np.maximum(scale, _TINY)))

    R, L, F, res = residual(X)
    best = (res, X)
    for _ in range(steps):
        if res <= 4 * _EPS:
            break
        try:
            K = np.linalg.solve(R, L)
            Delta = periodic_lyapunov_reverse(A + B @ K, 0.5 * (F + np.swapaxes(F, 1, 2)), tol=1e-6)
        except (NumericalError, InvalidArgumentError, np.linalg.LinAlgError):
            break
        X = X + 0.5 * (Delta + np.swapaxes(Delta, 1, 2))
        R, L, F, res = residual(X)
        if not (np.isfinite(res) and np.all(np.linalg.eigvalsh(R)[:, 0] > 0)):
            break
        if res < best[0]:
            best = (res, X)
    res, X = best
    return X, res


def _discrete_certificate(A, B, C, D, gamma, rho_open):
    r"""A verified :class:`BoundedRealCertificate` at ``gamma``, or None.

    The stabilizing solution at level gamma is computed (:func:`_riccati_candidate`), then
    Newton-polished for the equation with :math:`C^TC + \varepsilon I`,
    :math:`\varepsilon = 16(n+m)\epsilon_{mach}\cdot` (size of the terms), twice the rounding
    bound :math:`\tau_k` of forming :math:`E_k`, so that
    :math:`E_k \succeq \varepsilon I - (\text{residual}) \succ \tau_k I` is verifiable; if the
    margin check fails, :math:`\varepsilon` is raised (x4, twice).  Near the norm the
    solution is very sensitive to :math:`\varepsilon` (the worst-case closed loop is almost
    marginal), which is why it is kept at rounding level.
    """
    N, n, m = B.shape
    X = _riccati_candidate(A, B, C, D, gamma)
    if X is None:
        return None
    _, _, _, scale, _ = _bounded_real_terms(A, B, C, D, gamma, X)
    epsilon = 16.0 * (n + m) * _EPS * float(np.max(scale))
    for _ in range(3):
        X, res = _newton_polish(A, B, C, D, gamma, X, epsilon, steps=6)
        R, E, L, scale, scaleR = _bounded_real_terms(A, B, C, D, gamma, X)
        tau = 8 * (n + m) * _EPS * np.maximum(scale, _TINY)
        min_R = float(np.min(np.linalg.eigvalsh(R)[:, 0] / scaleR))
        margin = float(np.min(np.linalg.eigvalsh(E)[:, 0] / tau))
        if min_R > 0 and margin > 1:
            Acl = A + B @ np.linalg.solve(R, L)
            rho_cl = float(np.exp(np.max(pencil_log_eigenvalues(Acl).real)))
            checks = {
                "min_eig_R": min_R,
                "inequality_margin": margin,
                "min_eig_X": float(np.min(np.linalg.eigvalsh(X)[:, 0])),
                "residual": res,
                "epsilon": epsilon,
                "closed_loop_spectral_radius": rho_cl,
                "open_loop_spectral_radius": rho_open,
            }
            return BoundedRealCertificate(
                level=float(gamma),
                X=_readonly(X),
                kind="discrete periodic bounded-real Riccati inequality (E_k >= 0, R_k > 0, A stable)",
                checks=checks,
            )
        epsilon *= 4.0
    return None


# -- discrete: the algorithm ---------------------------------------------------------------


def _refine_peak(sigma, gl: float, theta_l: float, bracket, logs_A: np.ndarray) -> tuple[float, float]:
    r"""Raise the attained gain by a local maximization of :math:`\sigma_{\max}` around :math:`\theta_{lb}`.

    Near the peak the two unit-circle eigenvalues of the level pencil coalesce into a
    double one, whose computed position is only accurate to about
    :math:`\sqrt{\epsilon_{mach}\,\kappa}`; on a sharp (lightly damped) peak the midpoint
    rule then stops with :math:`\gamma_{lb}` short of :math:`\gamma^\star` by more than rtol
    (measured: 1.1e-8 on the (28, 44) benchmark plant, where the level pencil placed the
    coalescing pair 1e-2 off the circle).  A bounded Brent search
    (:func:`scipy.optimize.minimize_scalar`) of :math:`-\sigma_{\max}(\theta)` on the last
    bracket of the level set (or, without one, on the half-distance to the nearest Floquet
    angle, at most 0.05 rad) repairs this; the result is kept only if it is larger, so the
    lower bound stays attained and the search never lowers it.
    """
    if bracket is None:
        others = np.abs(np.abs(logs_A.imag) - theta_l)
        others = others[others > 1e-12]
        half = min(0.05, 0.5 * float(np.min(others))) if others.size else 0.05
        bracket = (theta_l - half, theta_l + half)
    lo, hi = max(0.0, bracket[0]), min(math.pi, bracket[1])
    if not hi > lo:
        return gl, theta_l
    res = minimize_scalar(lambda t: -sigma(t), bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-13 * max(1.0, theta_l), "maxiter": 200})
    if -res.fun > gl:
        return float(-res.fun), float(res.x)
    return gl, theta_l


def discrete_hinf_norm(
    system: DiscretePeriodicSystem,
    *,
    rtol: float = 1e-9,
    max_iterations: int = 60,
    circle_tol: float = 1e-6,
    unstable: str = "inf",
) -> HinfNorm:
    r"""H-infinity norm (l2-induced gain) of a discrete periodic system, with a proved bracket.

    .. math::

        \gamma^\star = \sup_{u \in l_2,\ u \ne 0} \frac{\|y\|_{l_2}}{\|u\|_{l_2}}
        = \max_{\theta\in[0,\pi]} \sigma_{\max}\big(G_L(e^{i\theta})\big),\qquad x_0 = 0,

    where :math:`G_L` is the lifted transfer function (Bittanti & Colaneri 2009).

    Algorithm (level set; Boyd & Balakrishnan 1990, Bruinsma & Steinbuch 1990):

    1. :math:`\gamma_{lb} = \max\sigma_{\max}` at :math:`\theta = 0, \pi` and at the angles of
       the Floquet multipliers closest to the unit circle;
    2. at :math:`\gamma = (1 + 2\,\mathrm{rtol})\gamma_{lb}`, the unit-circle eigenvalues of the
       periodic symplectic pencil chain (:func:`level_pencil_chain`, reduced orthogonally,
       never lifted) are the frequencies :math:`\theta_i` where
       :math:`\sigma(G_L) = \gamma`; :math:`\sigma_{\max}` is evaluated at the midpoints of
       consecutive points of :math:`\{0, \theta_1, \dots, \pi\}` and the largest value becomes
       the new :math:`\gamma_{lb}`; this converges quadratically;
    3. it stops when the level has no unit-circle eigenvalue, or the midpoints no longer raise
       :math:`\gamma_{lb}` (by more than rtol/100: rounding near a tangency); a bounded Brent
       maximization of :math:`\sigma_{\max}` on the last bracket then raises
       :math:`\gamma_{lb}` to the local peak (:func:`_refine_peak`: near a sharp peak the
       coalescing pencil eigenvalues are only accurate to about :math:`\sqrt{\epsilon\kappa}`);
    4. the upper bound :math:`\gamma_u = (1 + w)\gamma_{lb}` with w = 2 rtol (the level just
       found free of unit-circle eigenvalues) is proved by :class:`BoundedRealCertificate`;
       if that fails, w is doubled (up to 1e-4), continuing the level set from any such level
       that still shows unit-circle eigenvalues.  Near the norm the worst-case closed loop
       is almost marginal and the Riccati solution ill conditioned: for high-gain, lightly
       damped plants whose multipliers span many orders of magnitude the first certificate
       that verifies may be at a few times 1e-8.

    Why the level test is sound although "no unit-circle eigenvalue at :math:`\gamma`" is
    not monotone in :math:`\gamma` (for :math:`G(z) = 0.1 + z^{-1}`, :math:`|G|` ranges over
    [0.9, 1.1], so there is none for any :math:`\gamma < 0.9` although
    :math:`\gamma^\star = 1.1`): every level tested lies above a value
    :math:`\gamma_{lb} = \sigma_{\max}(G_L(e^{i\theta_{lb}}))` that is attained, so if
    :math:`\gamma < \gamma^\star` the continuous function :math:`\sigma_{\max} - \gamma`
    changes sign on the circle and the pencil has a unit-circle eigenvalue.  The returned
    upper bound does not rely on this: it is the certificate.

    Parameters
    ----------
    system : DiscretePeriodicSystem
        All inputs and outputs (use ``performance_channel()`` for a generalized plant).
    rtol : float
        Relative tolerance of the level set (default 1e-9); the bracket's relative width is
        2 rtol unless the first certificate fails.  Must lie in (0, 0.01].
    max_iterations : int
        Level-set iterations (default 60; 3--8 are typical).
    circle_tol : float
        Pencil eigenvalues with :math:`|\log|\mu|| \le` ``circle_tol`` count as unit-circle
        ones (default 1e-6; widened to 4 times the measured departure from the symplectic
        pairing of the reduced pencil, at most 0.05).  A too large value only adds evaluation
        points; a too small one could hide a crossing, which the certificate then catches.
    unstable : {"inf", "raise"}
        Not asymptotically stable (spectral radius of the monodromy :math:`\ge 1`): return an
        infinite norm with ``reason`` (default; an unstable mode reached by the input and
        seen by the output makes the l2 gain infinite, and the command line prints null),
        or raise :class:`~periodic.errors.UnstableSystemError`.

    Returns
    -------
    HinfNorm
        With ``certificate`` (the :math:`X_k`, verified) and ``worst_case_input``.

    Raises
    ------
    InvalidArgumentError
        ``system`` is not a DiscretePeriodicSystem, or a bad option.
    UnstableSystemError
        With ``unstable="raise"`` for a system that is not asymptotically stable.
    SelfCheckError
        No certificate could be verified even at a relative width of 1e-4.

    Notes
    -----
    Static gain only (n = 0, or B = 0, or C = 0): :math:`G_L` is block lower triangular with
    the :math:`D_k` on the diagonal and :math:`C_i\Phi(i, l+1)B_l = 0` below, so the norm is
    :math:`\max_k\sigma_{\max}(D_k)`, exact at every frequency (lower = upper).
    """
    t0 = time.perf_counter()
    instance("system", system, DiscretePeriodicSystem, "a DiscretePeriodicSystem")
    rtol = positive_number("rtol", rtol)
    if rtol > 1e-2:
        raise InvalidArgumentError("rtol", f"must be at most 0.01, got {rtol}")
    max_iterations = integer("max_iterations", max_iterations, minimum=1)
    circle_tol = positive_number("circle_tol", circle_tol)
    if unstable not in _UNSTABLE:
        raise InvalidArgumentError("unstable", f"must be one of {_UNSTABLE}, got {unstable!r}")
    A, B, C, D = _discrete_data(system)
    N, n, m, p = system.period, system.n_states, system.n_inputs, system.n_outputs
    method = (
        "level set (Boyd & Balakrishnan 1990; Bruinsma & Steinbuch 1990) on the periodic symplectic "
        "pencil chain (orthogonal reduction); sigma_max by banded LU of the block-cyclic steady state; "
        "upper bound by the periodic bounded-real Riccati inequality"
    )
    if m == 0 or p == 0:
        return HinfNorm(0.0, 0.0, 0.0, 0.0, 0, "no inputs or no outputs", None, None, "discrete",
                        "the system has no inputs or no outputs: the gain is 0", time.perf_counter() - t0)
    if n == 0 or not np.any(B) or not np.any(C):
        return _static_discrete(A, B, C, D, t0)
    logs_A = pencil_log_eigenvalues(A)
    rho = float(np.exp(np.max(logs_A.real)))
    if not rho < 1.0:
        reason = f"not asymptotically stable (spectral radius of the monodromy {rho:.6g} >= 1)"
        if unstable == "raise":
            raise UnstableSystemError(f"system: {reason}; its l2 gain is not finite")
        return HinfNorm(math.inf, math.inf, math.inf, float("nan"), 0, method, None, None, "discrete",
                        reason, time.perf_counter() - t0)

    resp = _Evaluator(A, B, C, D)
    order = np.argsort(np.abs(logs_A.real))
    candidates = {0.0, math.pi}
    candidates.update(float(abs(logs_A.imag[i])) for i in order[: min(n, 10)])
    gl, theta_l = -1.0, 0.0
    for th in sorted(candidates):
        s = resp.sigma(th)
        if s > gl:
            gl, theta_l = s, th
    d_norm = max(float(np.linalg.norm(D[k], 2)) for k in range(N))

    def level_set(gl, theta_l, start_level=None):
        """Level-set iterations from gamma_lb = gl, then :func:`_refine_peak`.

        Returns (gl, theta_l, iterations)."""
        level = start_level
        bracket = None
        for it in range(1, max_iterations + 1):
            if level is None:
                level = max(gl, d_norm) * (1.0 + 2.0 * rtol)
            angles = _circle_angles(_chain_log_eigenvalues(*level_pencil_chain(A, B, C, D, level)), circle_tol)
            if angles.size == 0:
                break
            pts = np.unique(np.concatenate([[0.0], angles, [math.pi]]))
            mids = 0.5 * (pts[:-1] + pts[1:])
            values = np.array([resp.sigma(t) for t in mids])
            j = int(np.argmax(values))
            improved = values[j] > gl * (1.0 + 0.01 * rtol)
            if values[j] > gl:
                gl, theta_l, bracket = float(values[j]), float(mids[j]), (float(pts[j]), float(pts[j + 1]))
            if not improved:
                break
            level = None
        gl, theta_l = _refine_peak(resp.sigma, gl, theta_l, bracket, logs_A)
        return gl, theta_l, it

    gl, theta_l, iterations = level_set(gl, theta_l)
    t_search = time.perf_counter() - t0
    # Certificate levels: the level already seen free of unit-circle eigenvalues first,
    # then wider ones.  A level whose certificate fails but that shows crossings is below
    # gamma*: continue the level set from there.
    widths = [2.0 * rtol * 2.0**j for j in range(24) if 2.0 * rtol * 2.0**j <= 1e-4] or [1e-4]
    cert = None
    for width in widths:
        level = gl * (1.0 + width)
        cert = _discrete_certificate(A, B, C, D, level, rho)
        if cert is not None:
            break
        new_gl, new_theta, more = level_set(gl, theta_l, start_level=level)
        iterations += more
        if new_gl > gl:
            gl, theta_l = new_gl, new_theta
            cert = _discrete_certificate(A, B, C, D, gl * (1.0 + width), rho)
            if cert is not None:
                break
    if cert is None:
        raise SelfCheckError(
            f"no bounded-real certificate could be verified above the attained gain {gl:.12g} "
            "(up to a relative width of 1e-4): the Riccati equation at these levels is too ill conditioned"
        )
    t_cert = time.perf_counter() - t0 - t_search
    worst = resp.worst_case(theta_l)
    t_lower = time.perf_counter() - t0 - t_search - t_cert
    if worst.gain > cert.level:
        raise SelfCheckError(
            f"the attained gain {worst.gain:.15g} exceeds the certified level {cert.level:.15g}"
        )
    return HinfNorm(
        norm=worst.gain,
        lower=worst.gain,
        upper=cert.level,
        peak_frequency=float(theta_l),
        iterations=iterations,
        method=method,
        certificate=cert,
        worst_case_input=worst,
        time="discrete",
        time_s=time.perf_counter() - t0,
        details={"time_search_s": t_search, "time_certificate_s": t_cert, "time_lower_s": t_lower,
                 "evaluation": resp.mode},
    )


def _static_discrete(A, B, C, D, t0) -> HinfNorm:
    N, p, m = D.shape
    svals = [np.linalg.svd(D[k]) for k in range(N)]
    k = int(np.argmax([s[1][0] if s[1].size else 0.0 for s in svals]))
    U, s, Vh = svals[k]
    g = float(s[0]) if s.size else 0.0
    Uin = np.zeros((N, m), dtype=complex)
    Uin[k] = Vh[0].conj()
    Y = np.einsum("kpm,km->kp", D, Uin)
    worst = WorstCaseInput(0.0, g, _readonly(Uin), _readonly(Y))
    n = A.shape[1]
    cert = BoundedRealCertificate(
        level=g,
        X=_readonly(np.zeros((N, n, n))),
        kind="static gain: G_L is block diagonal in D_k (no path through the state); norm = max_k sigma_max(D_k) by SVD",
        checks={},
    )
    return HinfNorm(g, g, g, 0.0, 0, "static gain (SVD of the D_k)", cert, worst, "discrete",
                    "static gain only", time.perf_counter() - t0)


# -- continuous time -------------------------------------------------------------------------


@dataclass(frozen=True)
class LevelTest:
    r"""Result of the continuous level test at :math:`\gamma` (:func:`hamiltonian_level_test`).

    Attributes
    ----------
    gamma : float
    certified : bool
        The monotone test: True iff a stabilizing T-periodic solution :math:`X(t)` of the
        H-infinity Riccati differential equation at level :math:`\gamma` was found and
        verified (then :math:`\gamma \ge \gamma^\star`, a proof; False means
        :math:`\gamma \le \gamma^\star` up to the verification tolerances).
    unit_circle : bool
        The plain predicate "the Hamiltonian monodromy has an eigenvalue with
        :math:`|\log|\mu|| \le` ``circle_tol``".  Not monotone in :math:`\gamma` for periodic
        systems; reported for comparison only.
    min_log_modulus : float
        :math:`\min_i|\log|\mu_i||` over the 2n monodromy eigenvalues.
    n_stable : int
        Number of monodromy eigenvalues inside the unit circle.
    reason : str
        Which check decided (``"certified"`` when all passed).
    X : ndarray, shape (K, n, n), or None
        :math:`X(t_k)` at ``grid[:-1]`` when certified.
    grid : ndarray, shape (K+1,)
    checks : dict
        ``basis_condition`` (:math:`\kappa(U_1)` of the stable basis), ``asymmetry`` of
        :math:`X(0)` before symmetrization, ``periodicity`` (relative mismatch of
        :math:`X(0)` after one backward sweep over the period), ``escape_margin``
        (:math:`\min_k\tau_k/h_k`, > 1 proves that X does not escape between grid points),
        ``min_eig_X``, ``closed_loop_spectral_radius``, ``intervals``, ``steps``,
        ``factor_error`` (estimated relative error of the transition factors).
    """

    gamma: float
    certified: bool
    unit_circle: bool
    min_log_modulus: float
    n_stable: int
    reason: str
    X: np.ndarray | None
    grid: np.ndarray
    checks: dict = field(default_factory=dict)


class _Continuous:
    """Samples, grid and Hamiltonian of a continuous system (shared by the level tests)."""

    def __init__(self, system: ContinuousPeriodicSystem, intervals, integration_rtol):
        self.system = system
        self.n, self.m, self.p = system.n_states, system.n_inputs, system.n_outputs
        self.T = system.period
        self.rtol = integration_rtol
        if intervals is None:
            K = max(32, default_intervals(system.A, self.T))
        else:
            K = integer("intervals", intervals, minimum=1)
        self.set_grid(K)
        probe = np.linspace(0.0, self.T, 16 * max(K, 64) + 1)
        self.sigma_D = float(np.max(np.linalg.norm(system.D(probe), 2, axis=(1, 2)))) if self.m and self.p else 0.0
        self.zero_path = not (np.any(system.B(probe)) and np.any(system.C(probe)))
        self._scales: dict = {}

    def set_grid(self, K: int) -> None:
        self.K = int(K)  # the uniform count (doubled on refinement); the grid adds the breakpoints
        self.grid = factor_grid(self.T, self.K, self.system.breakpoints)
        self.steps = None

    def blocks(self, gamma: float, t):
        r""":math:`\bar A`, :math:`G`, :math:`\bar Q` of the Hamiltonian at the times t."""
        s = self.system
        A, B, C, D = s.A(t), s.B(t), s.C(t), s.D(t)
        m = self.m
        Dt = np.swapaxes(D, -1, -2)
        R = gamma**2 * np.eye(m) - Dt @ D
        DtC = Dt @ C
        RiDtC = np.linalg.solve(R, DtC)
        RiBt = np.linalg.solve(R, np.swapaxes(B, -1, -2))
        Abar = A + B @ RiDtC
        G = B @ RiBt
        Q = np.swapaxes(C, -1, -2) @ C + np.swapaxes(DtC, -1, -2) @ RiDtC
        G = 0.5 * (G + np.swapaxes(G, -1, -2))
        Q = 0.5 * (Q + np.swapaxes(Q, -1, -2))
        return Abar, G, Q

    def scaling(self, gamma: float):
        r"""Exact (power-of-two) scaling :math:`x = T\tilde x`, :math:`\lambda = \sigma T^{-1}\tilde\lambda`.

        T diagonal balances the mean :math:`|\bar A|` (LAPACK gebal), :math:`\sigma` equalizes
        the sizes of :math:`\sigma T^{-1}GT^{-1}` and :math:`\sigma^{-1}T\bar QT`.  The scaled
        Hamiltonian :math:`S^{-1}H_\gamma S`, :math:`S = \operatorname{diag}(T, \sigma T^{-1})`, has
        the same monodromy eigenvalues, its Riccati solution is
        :math:`\tilde X = \sigma^{-1}TXT` (the same equation with :math:`\tilde A = T^{-1}\bar AT`,
        :math:`\tilde G = \sigma T^{-1}GT^{-1}`, :math:`\tilde Q = \sigma^{-1}T\bar QT`), and
        mechanical plants (positions and velocities of very different sizes) no longer lose
        digits in the orthogonal reduction and the ordered QZ.
        """
        key = float(gamma)
        if key not in self._scales:
            t = np.linspace(0.0, self.T, 65)[:-1]
            Abar, G, Q = self.blocks(gamma, t)
            _, (d, _) = sla.matrix_balance(np.mean(np.abs(Abar), axis=0), permute=False, separate=True)
            dd = d[:, None] * d[None, :]
            g = float(np.mean(np.linalg.norm(G / dd, axis=(1, 2))))
            q = float(np.mean(np.linalg.norm(Q * dd, axis=(1, 2))))
            sigma = 2.0 ** round(0.5 * math.log2(q / g)) if g > 0 and q > 0 else 1.0
            if len(self._scales) > 64:
                self._scales.clear()
            self._scales[key] = (d, sigma)
        return self._scales[key]

    def scaled_blocks(self, gamma: float, t):
        """The blocks of the scaled Hamiltonian (see :meth:`scaling`)."""
        Abar, G, Q = self.blocks(gamma, t)
        d, sigma = self.scaling(gamma)
        dd = d[:, None] * d[None, :]
        return Abar * (d[None, :] / d[:, None]), sigma * G / dd, Q * dd / sigma

    def unscale_X(self, gamma: float, Xs: np.ndarray) -> np.ndarray:
        d, sigma = self.scaling(gamma)
        return sigma * Xs / (d[:, None] * d[None, :])

    def unscale_z(self, gamma: float, z: np.ndarray) -> np.ndarray:
        d, sigma = self.scaling(gamma)
        n = self.n
        out = np.array(z, copy=True)
        out[..., :n] *= d
        out[..., n:] *= sigma / d
        return out

    def hamiltonian(self, gamma: float):
        def H(t):
            Abar, G, Q = self.scaled_blocks(gamma, np.asarray(t, dtype=float))
            top = np.concatenate([Abar, G], axis=-1)
            bottom = np.concatenate([-Q, -np.swapaxes(Abar, -1, -2)], axis=-1)
            return np.concatenate([top, bottom], axis=-2)

        return H

    def factors(self, gamma: float):
        initial = max(1, self.steps // 2) if self.steps else 2
        tf = transition_factors(self.hamiltonian(gamma), self.grid, rtol=self.rtol, initial_steps=initial)
        self.steps = tf.steps
        return tf

    def escape_times(self, gamma: float, Xnorm: np.ndarray) -> np.ndarray:
        r"""Lower bounds :math:`\tau_k` of the backward escape time from :math:`X(t_{k+1})`.

        In the scaled coordinates of :meth:`scaling` (escape of :math:`\tilde X` is escape of
        X), with :math:`a, g, q` bounds of :math:`\|\tilde A\|, \|\tilde G\|, \|\tilde Q\|` on the
        sub-interval, :math:`\|\tilde X\|` grows backward at most like
        :math:`\dot y = gy^2 + 2ay + q`, whose solution from :math:`y_0 = \|X(t_{k+1})\|`
        stays finite for :math:`\tau = \int_{y_0}^\infty dy/(gy^2 + 2ay + q)`.  The bounds are
        maxima over 9 points per sub-interval, enlarged by 25 %.
        """
        K = self.grid.size - 1
        local = np.linspace(0.0, 1.0, 9)
        t = (self.grid[:-1, None] + np.diff(self.grid)[:, None] * local[None, :]).ravel()
        Abar, G, Q = self.scaled_blocks(gamma, t)
        nrm = lambda M: 1.25 * np.max(np.linalg.norm(M, 2, axis=(1, 2)).reshape(K, 9), axis=1)  # noqa: E731
        a, g, q = nrm(Abar), nrm(G), nrm(Q)
        y0 = np.asarray(Xnorm, dtype=float)
        tau = np.full(K, np.inf)
        for k in range(K):
            tau[k] = _escape_time(a[k], g[k], q[k], y0[k])
        return tau


def _escape_time(a: float, g: float, q: float, y0: float) -> float:
    r""":math:`\int_{y_0}^\infty dy/(gy^2 + 2ay + q)` for :math:`a, g, q, y_0 \ge 0`."""
    if g <= 0.0:
        return math.inf
    disc = a * a - g * q
    s = g * y0 + a
    if disc > 0:
        r = math.sqrt(disc)
        low = g * q / (a + r)  # = a - r without cancellation
        num, den = s + r, g * y0 + low
        return math.inf if den <= 0 else math.log(num / den) / (2.0 * r)
    if disc < 0:
        r = math.sqrt(-disc)
        return math.atan2(r, s) / r
    return math.inf if s <= 0 else 1.0 / s


def _cyclic_band(blocks: np.ndarray):
    r"""Banded storage of the cyclic matrix with I on the diagonal and :math:`-F_{k-1}` below.

    Row block k (k >= 1): :math:`w_k - F_{k-1}w_{k-1}`; row block 0: :math:`-F_{K-1}w_{K-1}`
    (the multiplier times the identity is added at the returned positions).  Blocks are
    ordered 0, K-1, 1, K-2, ... so the bandwidths are below 3d.
    """
    K, d, _ = blocks.shape
    order = np.empty(K, dtype=int)
    order[0::2] = np.arange((K + 1) // 2)
    order[1::2] = K - 1 - np.arange(K // 2)
    pos = np.empty(K, dtype=int)
    pos[order] = np.arange(K)
    a, b = np.meshgrid(np.arange(d), np.arange(d), indexing="ij")
    rows, cols, vals = [], [], []
    for k in range(K):
        prev = (k - 1) % K
        rows.append(pos[k] * d + a.ravel())
        cols.append(pos[prev] * d + b.ravel())
        vals.append(-blocks[prev].ravel())
        if k > 0:
            rows.append(pos[k] * d + np.arange(d))
            cols.append(pos[k] * d + np.arange(d))
            vals.append(np.ones(d))
    rows, cols, vals = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
    lower = int(max(np.max(rows - cols), 0))
    upper = int(max(np.max(cols - rows), 0))
    ab = np.zeros((lower + upper + 1, K * d), dtype=complex)
    np.add.at(ab, (upper + rows - cols, cols), vals)
    zpos = (np.full(d, upper), pos[0] * d + np.arange(d))
    return ab, zpos, pos, lower, upper


def _level_test(ctx: _Continuous, gamma: float, circle_tol: float, periodic_tol: float = 1e-8) -> LevelTest:
    n = ctx.n
    if not gamma > ctx.sigma_D * (1.0 + 1e-12):
        return LevelTest(float(gamma), False, False, float("nan"), 0,
                         "gamma <= max_t sigma_max(D(t)) <= gamma*", None, ctx.grid, {})
    K_initial = ctx.K
    for attempt in range(4):
        tf = ctx.factors(gamma)
        Psi = tf.factors
        red = reduce_periodic_pencil(Psi)
        s = float(red.log_scale)

        def stable(alpha, beta):
            with np.errstate(divide="ignore", invalid="ignore"):
                return (np.log(np.abs(alpha)) - np.log(np.abs(beta)) + s) < 0

        base = {"intervals": ctx.K, "steps": tf.steps, "factor_error": tf.error_estimate}
        try:
            _, _, alpha, beta, _, Z = sla.ordqz(red.L, red.M, sort=stable, output="real")
        except ValueError:
            alpha, beta = sla.eigvals(red.L, red.M, homogeneous_eigvals=True)
            Z = None
        with np.errstate(divide="ignore", invalid="ignore"):
            logmod = np.log(np.abs(alpha)) - np.log(np.abs(beta)) + s
        finite = np.isfinite(logmod)
        min_mod = float(np.min(np.abs(logmod[finite]))) if np.any(finite) else float("inf")
        unit = bool(min_mod <= circle_tol)
        n_stable = int(np.count_nonzero(logmod < 0))

        def fail(reason, **extra):
            return LevelTest(float(gamma), False, unit, min_mod, n_stable, reason, None, ctx.grid, {**base, **extra})

        if Z is None:
            return fail("the stable/unstable reordering of the monodromy pencil failed")
        if n_stable != n:
            return fail(f"{n_stable} monodromy eigenvalues inside the unit circle, not n = {n}")
        U1, U2 = Z[:n, :n], Z[n:, :n]
        basis = float(np.linalg.cond(U1))
        if not basis < 1e12:
            return fail("the stable subspace of the monodromy is not a graph [I; X]", basis_condition=basis)
        X0 = np.linalg.solve(U1.T, U2.T).T
        asym = float(np.linalg.norm(X0 - X0.T) / max(np.linalg.norm(X0), _TINY))
        if not asym <= 1e-6:
            return fail("the stable subspace is not Lagrangian (X(0) not symmetric)", basis_condition=basis,
                        asymmetry=asym)
        X0 = 0.5 * (X0 + X0.T)
        K = ctx.K
        eye = np.eye(n)
        periodicity = math.inf
        for _ in range(3):
            Xs = np.empty((K + 1, n, n))
            Xs[K] = X0
            ok = True
            for k in range(K - 1, -1, -1):
                Y = np.linalg.solve(Psi[k], np.vstack([eye, Xs[k + 1]]))
                Y1, Y2 = Y[:n], Y[n:]
                if not np.linalg.cond(Y1) < 1e12:
                    ok = False
                    break
                Xk = np.linalg.solve(Y1.T, Y2.T).T
                Xs[k] = 0.5 * (Xk + Xk.T)
            if not ok or not np.all(np.isfinite(Xs)):
                return fail("X(t) escapes inside the period (backward sweep singular)", basis_condition=basis)
            periodicity = float(np.linalg.norm(Xs[0] - Xs[K]) / max(np.linalg.norm(Xs[K]), _TINY))
            if periodicity <= periodic_tol:
                break
            X0 = Xs[0]
        if not periodicity <= periodic_tol:
            return fail("no periodic solution: the backward sweep does not reproduce X(0)",
                        basis_condition=basis, periodicity=periodicity)
        tau = ctx.escape_times(gamma, np.linalg.norm(Xs[1:], 2, axis=(1, 2)))
        margin = float(np.min(tau / np.diff(ctx.grid)))
        if not margin > 1.0:
            if attempt < 3:
                ctx.set_grid(2 * ctx.K)
                continue
            # Refining did not help: X(t) most likely escapes (passes through infinity) inside
            # a sub-interval, as it does at levels in a gap below gamma*.  Keep the coarse grid.
            ctx.set_grid(K_initial)
            return fail(f"X(t) may escape between grid points (comparison bound fails on K={K} intervals)",
                        basis_condition=basis, periodicity=periodicity, escape_margin=margin)
        lam = np.linalg.eigvalsh(Xs[:-1])  # scaled X: the same inertia as X
        min_eig = float(np.min(lam[:, 0]))
        if not min_eig >= -1e-8 * max(float(np.max(np.abs(lam))), _TINY):
            return fail("X(t) is not positive semidefinite", min_eig_X=min_eig)
        rho_cl = float(np.exp(np.max(logmod[logmod < 0])))
        checks = {
            **base,
            "basis_condition": basis,
            "asymmetry": asym,
            "periodicity": periodicity,
            "escape_margin": margin,
            "min_eig_X": min_eig,
            "closed_loop_spectral_radius": rho_cl,
        }
        Xout = ctx.unscale_X(gamma, Xs[:-1])
        checks["min_eig_X"] = float(np.min(np.linalg.eigvalsh(0.5 * (Xout + np.swapaxes(Xout, 1, 2)))[:, 0]))
        return LevelTest(float(gamma), True, unit, min_mod, n_stable, "certified", _readonly(Xout),
                         ctx.grid.copy(), checks)
    raise AssertionError("unreachable")  # pragma: no cover


def hamiltonian_level_test(
    system: ContinuousPeriodicSystem,
    gamma: float,
    *,
    intervals: int | None = None,
    integration_rtol: float = 1e-12,
    circle_tol: float = 1e-6,
) -> LevelTest:
    r"""The monotone level test of :func:`continuous_hinf_norm` at one level :math:`\gamma`.

    ``certified`` is True iff the H-infinity Riccati differential equation at level
    :math:`\gamma` has a stabilizing T-periodic solution (verified as described in
    :func:`continuous_hinf_norm`), i.e. iff :math:`\gamma > \gamma^\star` (for an
    asymptotically stable A, and :math:`\gamma > \sup_t\sigma_{\max}(D(t))`).
    ``unit_circle`` reports the plain, non-monotone predicate for comparison.

    Parameters
    ----------
    system : ContinuousPeriodicSystem
    gamma : float
    intervals : int, optional
        Number K of sub-intervals (transition factors) of the period.
    integration_rtol : float
        Relative accuracy of each transition factor (Magnus-6, step doubling).
    circle_tol : float
        Tolerance of the plain unit-circle predicate.
    """
    instance("system", system, ContinuousPeriodicSystem, "a ContinuousPeriodicSystem")
    gamma = positive_number("gamma", gamma)
    integration_rtol = positive_number("integration_rtol", integration_rtol)
    circle_tol = positive_number("circle_tol", circle_tol)
    if system.n_inputs == 0 or system.n_outputs == 0 or system.n_states == 0:
        raise InvalidArgumentError("system", "needs states, inputs and outputs for a Hamiltonian level test")
    return _level_test(_Continuous(system, intervals, integration_rtol), gamma, circle_tol)


def _harmonic_input(ctx: _Continuous, gamma: float, nodes: int = 8) -> WorstCaseInput | None:
    r"""A Bloch input from the unit-circle eigenvector of the Hamiltonian monodromy at gamma.

    The eigenvalue :math:`\mu` nearest to the unit circle is projected on it,
    :math:`\mu \to e^{i\theta}`; the quasi-periodic solution
    :math:`z(t_{k+1}) = \Psi_k z(t_k)`, :math:`z(T) = e^{i\theta}z(0)` is the near-null vector
    of the block-cyclic matrix of the chain (two steps of inverse iteration on its banded LU
    factorization, so nothing is propagated over a whole period), and it is continued to 8
    Gauss nodes inside every sub-interval.  With :math:`z = [x; \lambda]`, the input is
    :math:`u = R^{-1}(B^T\lambda + D^TCx)` and x is its Bloch response, so
    :math:`\|y\|/\|u\|` over one period (Gauss quadrature) is a gain of the fiber operator at
    Bloch frequency :math:`\theta/T`: a lower bound of the L2 gain, whatever the quality of
    the eigenvector, as long as the chain residual (reported) is small.
    """
    n, T = ctx.n, ctx.T
    tf = ctx.factors(gamma)
    Psi = tf.factors
    red = reduce_periodic_pencil(Psi)
    w, V = sla.eig(red.L, red.M)
    with np.errstate(divide="ignore", invalid="ignore"):
        logs = np.log(w.astype(complex)) + float(red.log_scale)
    finite = np.isfinite(logs)
    if not np.any(finite):
        return None
    j = int(np.argmin(np.where(finite, np.abs(logs.real), np.inf)))
    theta = float(logs[j].imag)
    mu = complex(np.cos(theta), np.sin(theta))
    K, d = Psi.shape[0], 2 * n
    ab0, zpos, pos, lower, upper = _cyclic_band(Psi)
    ab = ab0.copy()
    ab[zpos] += mu
    start = np.empty((K, d), dtype=complex)
    start[0] = V[:, j]
    for k in range(K - 1):
        start[k + 1] = Psi[k] @ start[k]
        start[k + 1] /= max(np.linalg.norm(start[k + 1]), _TINY)
    vec = np.empty(K * d, dtype=complex)
    for k in range(K):
        vec[pos[k] * d : (pos[k] + 1) * d] = start[k]
    try:
        for _ in range(2):
            vec = _solve_banded(lower, upper, ab, vec)
            vec /= np.linalg.norm(vec)
    except (np.linalg.LinAlgError, ValueError):
        return None
    # Residual of the chain relations z_{k+1} = Psi_k z_k, z_K = mu z_0.
    z = np.stack([vec[pos[k] * d : (pos[k] + 1) * d] for k in range(K)])
    nxt = np.roll(z, -1, axis=0)
    nxt[-1] = mu * z[0]
    res = np.einsum("kij,kj->ki", Psi, z) - nxt
    scale = max(float(np.max(np.linalg.norm(Psi, 2, axis=(1, 2)))), 1.0) * float(np.max(np.linalg.norm(z, axis=1)))
    residual = float(np.max(np.linalg.norm(res, axis=1)) / max(scale, _TINY))
    # Gauss nodes inside each sub-interval and the transitions to them.
    gx, gw = np.polynomial.legendre.leggauss(nodes)
    h = np.diff(ctx.grid)
    tnodes = ctx.grid[:-1, None] + 0.5 * h[:, None] * (gx[None, :] + 1.0)
    fine = np.concatenate([np.concatenate([ctx.grid[:-1, None], tnodes], axis=1).ravel(), [T]])
    steps = max(2, (ctx.steps or 4) // 2)
    Phi = magnus_factors(ctx.hamiltonian(gamma), fine, steps).reshape(K, nodes + 1, d, d)[:, :nodes]
    znodes = np.empty((K, nodes, d), dtype=complex)
    for k in range(K):
        cur = z[k]
        for i in range(nodes):
            cur = Phi[k, i] @ cur
            znodes[k, i] = cur
    tflat = tnodes.ravel()
    wflat = (0.5 * h[:, None] * gw[None, :]).ravel()
    zf = ctx.unscale_z(gamma, znodes.reshape(-1, d))
    s = ctx.system
    Bt, Ct, Dt = s.B(tflat), s.C(tflat), s.D(tflat)
    x, lam = zf[:, :n], zf[:, n:]
    R = gamma**2 * np.eye(ctx.m) - np.swapaxes(Dt, 1, 2) @ Dt
    rhs = np.einsum("kji,kj->ki", Bt, lam) + np.einsum("kji,kj->ki", Dt, np.einsum("kij,kj->ki", Ct, x))
    u = np.linalg.solve(R, rhs[..., None])[..., 0]
    y = np.einsum("kij,kj->ki", Ct, x) + np.einsum("kij,kj->ki", Dt, u)
    eu = float(np.sum(wflat * np.sum(np.abs(u) ** 2, axis=1)))
    ey = float(np.sum(wflat * np.sum(np.abs(y) ** 2, axis=1)))
    if not eu > 0:
        return None
    gain = math.sqrt(ey / eu)
    if theta < 0:
        u, y, theta = u.conj(), y.conj(), -theta
    norm_u = math.sqrt(eu / T)
    return WorstCaseInput(
        frequency=theta / T,
        gain=gain,
        U=_readonly(u / norm_u),
        Y=_readonly(y / norm_u),
        times=_readonly(tflat),
        weights=_readonly(wflat),
        residual=residual,
    )


def continuous_hinf_norm(
    system: ContinuousPeriodicSystem,
    *,
    rtol: float = 1e-8,
    intervals: int | None = None,
    integration_rtol: float = 1e-12,
    circle_tol: float = 1e-6,
    max_tests: int = 200,
    unstable: str = "inf",
) -> HinfNorm:
    r"""L2-induced gain of a continuous periodic system, with a proved bracket.

    .. math::

        \gamma^\star = \sup_{u\in L_2,\ u\ne 0}\frac{\|y\|_{L_2}}{\|u\|_{L_2}},\qquad
        \dot x = A(t)x + B(t)u,\ y = C(t)x + D(t)u,\ x(0) = 0.

    **Hamiltonian at level** :math:`\gamma` (:math:`\gamma > \sup_t\sigma_{\max}(D)`,
    :math:`R = \gamma^2I - D^TD \succ 0`; Zhou, Doyle & Glover 1996 for the LTI case):

    .. math::

        H_\gamma(t) = \begin{bmatrix} \bar A & BR^{-1}B^T \\ -\bar Q & -\bar A^T \end{bmatrix},
        \qquad \bar A = A + BR^{-1}D^TC,\quad \bar Q = C^T(I + DR^{-1}D^T)C,

    the generator of the system--adjoint pair with :math:`u = R^{-1}(B^T\lambda + D^TCx)`;
    for D = 0 it is :math:`[[A, BB^T/\gamma^2], [-C^TC, -A^T]]`.  Its monodromy
    :math:`\Psi_\gamma` is the product of transition factors on K sub-intervals
    (:func:`periodic.linalg.transition.transition_factors`, Magnus-6), never formed: the
    chain is reduced orthogonally (:func:`periodic.linalg.reduction.reduce_periodic_pencil`).
    A unit-circle eigenvalue :math:`e^{i\theta}` of :math:`\Psi_\gamma` means that
    :math:`\gamma` is a singular value of the fiber operator :math:`G_\theta` (the
    restriction of the system to Bloch waves :math:`u(t+T) = e^{i\theta}u(t)`), so
    :math:`\gamma \le \|G_\theta\| \le \gamma^\star`.

    **The monotone level test.**  The plain predicate "no unit-circle eigenvalue" is *not*
    monotone for periodic systems (PeriodicSystems.jl bisects on it): the singular values of
    :math:`G_\theta` are countably many branches, and a level :math:`\gamma < \gamma^\star`
    that lies in a gap between the ranges of the branches meets no singular value, so
    :math:`\Psi_\gamma` has no unit-circle eigenvalue although :math:`\gamma < \gamma^\star`
    (the Cantoni--Sandberg example in the tests shows such gaps).  The test used here
    (:func:`hamiltonian_level_test`) is the periodic bounded-real lemma (Colaneri 2000;
    Bittanti & Colaneri 2009): for an asymptotically stable A, :math:`\gamma > \gamma^\star`
    iff the Riccati differential equation

    .. math::

        -\dot X = \bar A^TX + X\bar A + XBR^{-1}B^TX + \bar Q

    has a stabilizing T-periodic solution.  Sufficiency is a dissipation argument: with
    :math:`V = x^TXx`, :math:`\dot V = \gamma^2|u|^2 - |y|^2 -
    |R^{1/2}(u - R^{-1}(B^TX + D^TC)x)|^2`, integrated from :math:`x(0) = 0` with
    :math:`x(t) \to 0`, gives :math:`\|y\| \le \gamma\|u\|` -- so a certified level is an upper
    bound, and a level below :math:`\gamma^\star` can never be certified.  The test is
    therefore exactly the indicator of :math:`\gamma \ge \gamma^\star` and hence monotone;
    bisection on it brackets :math:`\gamma^\star` correctly, whatever the gaps.

    **Verification of a certified level** (every item must hold): n monodromy eigenvalues
    inside the unit circle; their deflating subspace (ordered QZ of the reduced pencil) is a
    graph :math:`[I; X(0)]` with :math:`\kappa(U_1) < 10^{12}` and a symmetric
    :math:`X(0)` (a Lagrangian subspace: a mixed choice of unit-circle eigenvalues is not);
    :math:`X(t_k)` from the backward sweep :math:`[I; X_k] \sim \Psi_k^{-1}[I; X_{k+1}]`
    (contractive towards the stabilizing solution) reproduces :math:`X(0)` after one
    period to ``1e-8``; no escape between grid points (a comparison-ODE bound, see
    :class:`LevelTest`, the grid is refined if needed); :math:`X(t_k) \succeq 0`.

    **Lower bound**: the eigenvector of :math:`\Psi_\gamma` on the unit circle at the largest
    bisection level below :math:`\gamma^\star` gives a Bloch input whose computed
    output/input energy ratio is the lower bound (:class:`WorstCaseInput`, Gauss quadrature
    on the period).  If none is usable, the lower bound is :math:`\max_t\sigma_{\max}(D(t))`
    (always a lower bound of the L2 gain).

    Parameters
    ----------
    system : ContinuousPeriodicSystem
        All inputs and outputs (``performance_channel()`` for a generalized plant).
    rtol : float
        Relative width of the bisection bracket (default 1e-8).
    intervals : int, optional
        Number K of sub-intervals of the period (default from the frozen-time stiffness,
        at least 32; refined automatically where the escape bound needs it).
    integration_rtol : float
        Relative accuracy of each transition factor (default 1e-12).
    circle_tol : float
        Tolerance that marks a monodromy eigenvalue as on the unit circle (only used to
        pick the eigenvector of the lower-bound input and to report the plain predicate).
    max_tests : int
        Maximum number of level tests.
    unstable : {"inf", "raise"}
        As in :func:`discrete_hinf_norm`.

    Returns
    -------
    HinfNorm
        ``peak_frequency`` is the Bloch frequency :math:`\theta/T` of the worst-case input
        (rad per time unit, in [0, pi/T]); an LTI system's peak frequency appears folded
        into that band.  ``certificate.X`` holds :math:`X(t_k)`.

    Raises
    ------
    InvalidArgumentError, UnstableSystemError
        As in :func:`discrete_hinf_norm`.
    ConvergenceError
        No certified level was found (up to :math:`2^{60}` times the initial estimate), or
        ``max_tests`` was exhausted.
    """
    t0 = time.perf_counter()
    instance("system", system, ContinuousPeriodicSystem, "a ContinuousPeriodicSystem")
    rtol = positive_number("rtol", rtol)
    if rtol > 1e-2:
        raise InvalidArgumentError("rtol", f"must be at most 0.01, got {rtol}")
    integration_rtol = positive_number("integration_rtol", integration_rtol)
    circle_tol = positive_number("circle_tol", circle_tol)
    max_tests = integer("max_tests", max_tests, minimum=4)
    if unstable not in _UNSTABLE:
        raise InvalidArgumentError("unstable", f"must be one of {_UNSTABLE}, got {unstable!r}")
    n, m, p = system.n_states, system.n_inputs, system.n_outputs
    method = (
        "bisection on the periodic bounded-real Riccati test (Hamiltonian monodromy from Magnus-6 "
        "transition factors, orthogonal reduction, ordered QZ, backward sweep); lower bound by a Bloch "
        "input from the unit-circle eigenvector"
    )
    if m == 0 or p == 0:
        return HinfNorm(0.0, 0.0, 0.0, 0.0, 0, "no inputs or no outputs", None, None, "continuous",
                        "the system has no inputs or no outputs: the gain is 0", time.perf_counter() - t0)
    ctx = _Continuous(system, intervals, integration_rtol)
    if n == 0 or ctx.zero_path:
        g = ctx.sigma_D
        return HinfNorm(g, g, g, 0.0, 0, "static gain: sup_t sigma_max(D(t)) on a fine grid", None, None,
                        "continuous", "static gain only (no path through the state)", time.perf_counter() - t0)
    rho = float(floquet(system, intervals=intervals, rtol=integration_rtol).spectral_radius)
    if not rho < 1.0:
        reason = f"not asymptotically stable (spectral radius of the monodromy {rho:.6g} >= 1)"
        if unstable == "raise":
            raise UnstableSystemError(f"system: {reason}; its L2 gain is not finite")
        return HinfNorm(math.inf, math.inf, math.inf, float("nan"), 0, method, None, None, "continuous",
                        reason, time.perf_counter() - t0)
    T = system.period
    H = max(0, min(22, (600 // n - 1) // 2))  # keep the harmonic state space below ~600
    _, sig = peak_gain(system, np.linspace(0.0, math.pi / T, 17), harmonics=min(6, H), state_harmonics=H)
    estimate = max(float(np.max(sig)), ctx.sigma_D, _TINY)
    tests = 0
    below: list[LevelTest] = []

    def test(g):
        nonlocal tests
        tests += 1
        if tests > max_tests:
            raise ConvergenceError(f"no bracket of relative width {rtol:g} within {max_tests} level tests")
        r = _level_test(ctx, g, circle_tol)
        if not r.certified:
            below.append(r)
        return r

    floor = ctx.sigma_D * (1.0 + 1e-12)
    hi = max(1.05 * estimate, 1.01 * floor, _TINY)
    hi_test = test(hi)
    lo = max(0.95 * estimate, floor) if estimate > floor else floor
    doublings = 0
    while not hi_test.certified:
        lo = hi
        hi *= 2.0
        doublings += 1
        if doublings > 60:
            raise ConvergenceError("no certified level found below 2^60 times the initial estimate")
        hi_test = test(hi)
    if lo > floor and lo < hi:
        while True:
            r = test(lo)
            if not r.certified:
                break
            hi, hi_test = lo, r
            lo = max(floor, 0.8 * lo)
            if lo == floor:
                break
    while (hi - lo) > rtol * hi:
        mid = math.sqrt(lo * hi) if lo > 0 else 0.5 * (lo + hi)
        r = test(mid)
        if r.certified:
            hi, hi_test = mid, r
        else:
            lo = mid
    t_search = time.perf_counter() - t0
    # Lower bound: a Bloch input from the largest failed levels with a unit-circle eigenvalue.
    worst = None
    for r in sorted(below, key=lambda r: -r.gamma)[:4]:
        if not r.gamma > floor:
            continue
        cand = _harmonic_input(ctx, r.gamma)
        if cand is not None and cand.residual <= 1e-8 and cand.gain <= hi * (1.0 + 1e-9):
            worst = cand
            break
    if worst is not None:
        lower = min(worst.gain, hi)
        peak = worst.frequency
    else:
        lower, peak = ctx.sigma_D, float("nan")
    cert = BoundedRealCertificate(
        level=float(hi),
        X=hi_test.X,
        kind="continuous periodic bounded-real lemma: stabilizing T-periodic solution of the H-infinity "
        "Riccati differential equation (verified on the grid, escape-free between grid points)",
        checks=dict(hi_test.checks),
        grid=_readonly(hi_test.grid),
    )
    return HinfNorm(
        norm=math.sqrt(lower * hi) if lower > 0 else 0.5 * hi,
        lower=float(lower),
        upper=float(hi),
        peak_frequency=float(peak),
        iterations=tests,
        method=method,
        certificate=cert,
        worst_case_input=worst,
        time="continuous",
        time_s=time.perf_counter() - t0,
        details={"time_search_s": t_search, "time_lower_s": time.perf_counter() - t0 - t_search,
                 "level_tests": tests, "intervals": ctx.K},
    )


# -- harmonic transfer function, dispatch, plot ---------------------------------------------


def _fourier(f, T: float, M: int) -> np.ndarray:
    """Fourier coefficients c_q (index q mod M) of a T-periodic matrix function, by the FFT."""
    t = np.arange(M) * (T / M)
    return np.fft.fft(np.asarray(f(t), dtype=float), axis=0) / M


def _toeplitz(coeffs: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """Block Toeplitz matrix [c_{k-l}] for k in rows, l in cols."""
    M, r, c = coeffs.shape
    idx = (rows[:, None] - cols[None, :]) % M
    return coeffs[idx].transpose(0, 2, 1, 3).reshape(rows.size * r, cols.size * c)


def peak_gain(system, frequencies=None, *, harmonics: int = 4, state_harmonics: int | None = None):
    r"""Largest singular value of the (harmonic) transfer function on a frequency grid.

    Discrete system: :math:`\sigma_{\max}(G_L(e^{i\theta}))` of the lifted transfer function
    (equivalent to the discrete harmonic transfer function up to a unitary change of
    signal basis), at lifted frequencies :math:`\theta` in rad per period (default 256
    points in :math:`[0, \pi]`); exact (banded LU of the block-cyclic steady state).  Its
    maximum is the H-infinity norm.

    Continuous system: :math:`\sigma_{\max}` of the harmonic transfer function
    :math:`\mathcal G(j\omega)` (Sandberg, Möllerstedt & Bernhardsson 2005; Zhou & Hagiwara
    2002) compressed to the input and output harmonics :math:`\omega + k\omega_0`,
    :math:`|k| \le` ``harmonics`` (:math:`\omega_0 = 2\pi/T`):

    .. math::

        \mathcal G_h(j\omega) = \mathcal D + \mathcal C\,(j(\omega + \omega_0\mathcal K) - \mathcal A)^{-1}\mathcal B,

    with the block Toeplitz matrices :math:`\mathcal A = [A_{k-l}]` etc. of the Fourier
    coefficients of A(t), B(t), C(t), D(t) (FFT of samples) and the state truncated at
    ``state_harmonics`` (default ``harmonics + 20``).  Frequencies in rad per time unit
    (default 129 points in :math:`[0, \omega_0/2]`, all Bloch frequencies).  A compression
    of the fiber operator, so the curve lies below the L2 gain up to the state truncation
    error and tends to it as ``harmonics`` grows; for an LTI system and ``harmonics=0`` it is
    :math:`\sigma_{\max}(G(j\omega))`.

    Returns
    -------
    frequencies, sigma : ndarray
        The grid and :math:`\sigma_{\max}` at each point.
    """
    if isinstance(system, DiscretePeriodicSystem):
        theta = np.linspace(0.0, math.pi, 256) if frequencies is None else np.atleast_1d(finite_array("frequencies", frequencies)).ravel()
        resp = _CyclicResponse(*_discrete_data(system))
        return theta, np.array([resp.sigma(t) for t in theta])
    instance("system", system, ContinuousPeriodicSystem, "a DiscretePeriodicSystem or ContinuousPeriodicSystem")
    h = integer("harmonics", harmonics, minimum=0)
    H = h + 20 if state_harmonics is None else integer("state_harmonics", state_harmonics, minimum=h)
    T = system.period
    w0 = 2.0 * math.pi / T
    omega = np.linspace(0.0, w0 / 2.0, 129) if frequencies is None else np.atleast_1d(finite_array("frequencies", frequencies)).ravel()
    n, m, p = system.n_states, system.n_inputs, system.n_outputs
    if m == 0 or p == 0:
        return omega, np.zeros(omega.size)
    M = max(128, 1 << int(math.ceil(math.log2(8 * H + 8))))
    kh = np.arange(-h, h + 1)
    kH = np.arange(-H, H + 1)
    Dt = _toeplitz(_fourier(system.D, T, M), kh, kh)
    if n == 0:
        s = np.linalg.svd(Dt, compute_uv=False)[0]
        return omega, np.full(omega.size, s)
    At = _toeplitz(_fourier(system.A, T, M), kH, kH)
    Bt = _toeplitz(_fourier(system.B, T, M), kH, kh)
    Ct = _toeplitz(_fourier(system.C, T, M), kh, kH)
    shift = np.repeat(kH * w0, n)
    out = np.empty(omega.size)
    for i, w in enumerate(omega):
        Gm = Dt + Ct @ np.linalg.solve(np.diag(1j * (w + shift)) - At, Bt)
        out[i] = np.linalg.svd(Gm, compute_uv=False)[0]
    return omega, out


def hinf_norm(system, **options) -> HinfNorm:
    """H-infinity norm of a periodic system: :func:`discrete_hinf_norm` or :func:`continuous_hinf_norm`."""
    if isinstance(system, DiscretePeriodicSystem):
        return discrete_hinf_norm(system, **options)
    if isinstance(system, ContinuousPeriodicSystem):
        return continuous_hinf_norm(system, **options)
    raise InvalidArgumentError(
        "system", f"must be a DiscretePeriodicSystem or ContinuousPeriodicSystem, got {type(system).__name__}"
    )


def plot_peak_gain(system, frequencies=None, *, norm: HinfNorm | None = None, ax=None, **options):
    """Plot :func:`peak_gain` (matplotlib is imported only here); returns the axes.

    ``norm`` (an :class:`HinfNorm`) adds its proved bracket and peak frequency; other
    keyword options go to :func:`peak_gain`.
    """
    import matplotlib.pyplot as plt

    freq, sigma = peak_gain(system, frequencies, **options)
    if ax is None:
        _, ax = plt.subplots()
    ax.semilogy(freq, sigma, label="sigma_max")
    if norm is not None and np.isfinite(norm.upper):
        ax.axhline(norm.upper, color="k", lw=0.8, ls="--", label=f"H-inf upper {norm.upper:.6g}")
        ax.axhline(norm.lower, color="k", lw=0.8, ls=":", label=f"H-inf lower {norm.lower:.6g}")
        if np.isfinite(norm.peak_frequency):
            ax.axvline(norm.peak_frequency, color="r", lw=0.8)
    discrete = isinstance(system, DiscretePeriodicSystem)
    ax.set_xlabel("lifted frequency [rad/period]" if discrete else "frequency [rad/time]")
    ax.set_ylabel("largest singular value")
    ax.legend()
    return ax


# -- shared helpers --------------------------------------------------------------------------


def _solve_banded(lower: int, upper: int, ab: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``scipy.linalg.solve_banded`` with the bandwidths clipped to the matrix size.

    A band wider than the matrix (e.g. one state, one time step) has only zero entries
    outside it; older SciPy (1.11) fails on such a band instead of ignoring it, and on any
    1-by-1 system, which is solved here directly.
    """
    size = ab.shape[1]
    if size == 1:
        return np.asarray(b) / ab[upper, 0]
    lo, up = min(lower, size - 1), min(upper, size - 1)
    return sla.solve_banded((lo, up), ab[upper - up : upper + lo + 1], b, check_finite=False)


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a



def _discrete_data(system: DiscretePeriodicSystem):
    return (np.asarray(system.A), np.asarray(system.B), np.asarray(system.C), np.asarray(system.D))


def _spectral_radius_discrete(system: DiscretePeriodicSystem) -> float:
    if system.n_states == 0:
        return 0.0
    return float(floquet(system).spectral_radius)

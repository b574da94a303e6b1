r"""Stabilizing periodic solution of the continuous periodic Riccati differential equation.

The control-form PRDE of Camino & Santos 2018, Lemma 6 (Colaneri, Kybernetika 36, 2000, Part II):

.. math::

    -\dot X = A^T X + X A + Q - (X B + S) R^{-1} (B^T X + S^T),\qquad X(t+T) = X(t),

with :math:`Q = C_z^T C_z`, :math:`R = D_{zu}^T D_{zu} \succ 0`, :math:`S = C_z^T D_{zu}`;
the optimal periodic gain is :math:`K(t) = -R^{-1}(B^T X + S^T)` (``u = K x``, closed loop
:math:`A + B K`).

Method (multiple shooting on the Hamiltonian; Varga, "On solving periodic differential
matrix equations with applications to periodic system norms computation", CDC-ECC 2005):

1. with :math:`\bar A = A - B R^{-1} S^T`, :math:`\bar Q = Q - S R^{-1} S^T`,
   :math:`G = B R^{-1} B^T`, the Hamiltonian
   :math:`H = \begin{bmatrix}\bar A & -G \\ -\bar Q & -\bar A^T\end{bmatrix}` has transition
   matrices :math:`\Psi_i` on M sub-intervals (Magnus-6, exactly symplectic steps);
2. a periodic Schur decomposition of the factors, reordered so that the n multipliers
   inside the unit circle come first (:mod:`periodic.linalg.periodic_schur`; no product is
   formed, so widely spread multipliers of stiff plants keep their digits), gives the
   stable invariant subspace :math:`[U_1; U_2]` of the Hamiltonian monodromy at t = 0,
   :math:`X(0) = U_2 U_1^{-1}`;
3. :math:`X(t_i)` on the grid by the backward linear-fractional recursion
   :math:`[U_1; U_2] = \Psi_i^{-1}[I; X(t_{i+1})]`, the direction in which the stabilizing
   solution is attracting; one lap of the period must reproduce :math:`X(0)`;
4. between grid points X(t) is the trigonometric interpolant of the uniform samples
   (X is smooth and T-periodic, so this converges geometrically) -- or, for a system
   with switching times (``breakpoints``), where X is continuous but its derivative
   jumps, a piecewise Chebyshev interpolant on the segments between them (the grid is
   then Chebyshev--Lobatto points of each segment); its accuracy is
   verified by the residual of the differential equation in integrated form on every
   grid interval (5-point Gauss quadrature of the right-hand side on the interpolant),
   which is free of the noise amplification of a differentiated interpolant.

Checks before returning: no multiplier on the unit circle (else
:class:`NotStabilizingError`), exactly n inside and the pairing :math:`\mu\leftrightarrow 1/\mu`
(else :class:`SelfCheckError`), the lap consistency, symmetry, the ODE residual, and the
closed-loop multipliers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from periodic.errors import InvalidArgumentError, NotStabilizingError, SelfCheckError
from periodic.linalg.monodromy import continuous_log_multipliers, factor_grid
from periodic.linalg.periodic_schur import periodic_schur, reorder_periodic_schur
from periodic.systems import ContinuousPeriodicSystem, PeriodicFunction
from periodic.linalg.transition import transition_factors

__all__ = [
    "TrigonometricInterpolant",
    "PiecewiseChebyshevInterpolant",
    "chebyshev_segment_grid",
    "ContinuousRiccatiSolution",
    "continuous_periodic_riccati",
]


class TrigonometricInterpolant:
    r"""T-periodic matrix function from M uniform samples (M even or odd).

    :math:`X(t) = \sum_{|k| \le M/2} c_k e^{i k \omega t}`, :math:`\omega = 2\pi/T`,
    with the Nyquist term split symmetrically when M is even.  Vectorized over t.
    """

    def __init__(self, samples: np.ndarray, period: float):
        samples = np.asarray(samples, dtype=float)
        self.period = float(period)
        self.M = samples.shape[0]
        self.shape = samples.shape[1:]
        coef = np.fft.fft(samples, axis=0) / self.M
        k = np.fft.fftfreq(self.M, d=1.0 / self.M)
        if self.M % 2 == 0:
            # split the Nyquist coefficient between +M/2 and -M/2 (real interpolant)
            nyq = self.M // 2
            coef = np.concatenate([coef, coef[nyq : nyq + 1] / 2.0], axis=0)
            coef[nyq] /= 2.0
            k = np.concatenate([k, [nyq]])
            k[nyq] = -nyq
        self._coef = coef
        self._k = k

    def _eval(self, t, derivative: bool) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        w = 2.0 * np.pi / self.period
        phase = np.exp(1j * w * np.multiply.outer(t.reshape(-1), self._k))  # (P, M')
        weights = phase * (1j * w * self._k) if derivative else phase
        out = np.tensordot(weights, self._coef, axes=(1, 0)).real
        return out.reshape(t.shape + self.shape)

    def __call__(self, t) -> np.ndarray:
        return self._eval(t, False)

    def derivative(self, t) -> np.ndarray:
        """Exact time derivative of the interpolant."""
        return self._eval(t, True)


def _clenshaw_curtis(N: int) -> np.ndarray:
    """Clenshaw--Curtis weights of the N+1 Chebyshev--Lobatto points on [-1, 1] (Trefethen 2000, ``clencurt``)."""
    theta = np.pi * np.arange(N + 1) / N
    w = np.zeros(N + 1)
    v = np.ones(N - 1)
    inner = theta[1:-1]
    if N % 2 == 0:
        w[0] = w[N] = 1.0 / (N * N - 1)
        for k in range(1, N // 2):
            v -= 2.0 * np.cos(2 * k * inner) / (4 * k * k - 1)
        v -= np.cos(N * inner) / (N * N - 1)
    else:
        w[0] = w[N] = 1.0 / (N * N)
        for k in range(1, (N - 1) // 2 + 1):
            v -= 2.0 * np.cos(2 * k * inner) / (4 * k * k - 1)
    w[1:-1] = 2.0 * v / N
    return w


def chebyshev_segment_grid(period: float, breakpoints, samples: int) -> tuple[np.ndarray, list[tuple[int, int]]]:
    r"""Grid for a T-periodic function that is smooth between switching times.

    The period is cut at 0 and at every breakpoint into segments :math:`[\alpha_j, \beta_j]`;
    each gets :math:`N_j = \max(8, \lceil M(\beta_j - \alpha_j)/T\rceil)` intervals between
    Chebyshev--Lobatto points :math:`\tfrac{\alpha+\beta}{2} - \tfrac{\beta-\alpha}{2}\cos(\pi k/N_j)`.

    Returns
    -------
    grid : ndarray
        Increasing, from 0 to T, segment end points shared.
    segments : list of (start, stop)
        Index ranges into ``grid`` (inclusive of both ends) of each segment.
    """
    cuts = np.union1d([0.0, float(period)], np.asarray(breakpoints, dtype=float))
    points = [np.zeros(1)]
    segments = []
    start = 0
    for alpha, beta in zip(cuts[:-1], cuts[1:]):
        N = max(8, int(np.ceil(samples * (beta - alpha) / period)))
        x = 0.5 * (alpha + beta) - 0.5 * (beta - alpha) * np.cos(np.pi * np.arange(N + 1) / N)
        x[0], x[-1] = alpha, beta
        points.append(x[1:])
        segments.append((start, start + N))
        start += N
    return np.concatenate(points), segments


class PiecewiseChebyshevInterpolant:
    r"""T-periodic matrix function, polynomial on each segment between switching times.

    On each segment (see :func:`chebyshev_segment_grid`) the samples at the
    Chebyshev--Lobatto points are interpolated by the barycentric formula (weights
    :math:`(-1)^k`, halved at the ends; Berrut & Trefethen 2004), which
    converges geometrically for a function analytic on the segment -- as the solution of a
    Riccati equation with piecewise-analytic coefficients is -- whereas a trigonometric
    interpolant of a function with kinks converges only like :math:`M^{-2}`.  At a
    breakpoint the value of the segment that starts there is used (right-continuous).
    Vectorized over t.  ``quadrature_weights`` are the Clenshaw--Curtis weights of the
    grid: :math:`\frac1T\int_0^T f\,dt \approx \sum_i w_i f(t_i)` over ``grid[:-1]``.
    """

    def __init__(self, samples: np.ndarray, grid: np.ndarray, segments, period: float):
        samples = np.asarray(samples, dtype=float)
        self.period = float(period)
        self.grid = np.asarray(grid, dtype=float)
        self.segments = [(int(a), int(b)) for a, b in segments]
        self.shape = samples.shape[1:]
        self._samples = samples
        self._starts = np.array([self.grid[a] for a, _ in self.segments])
        full = np.zeros(self.grid.size)
        self._bary = []
        self._diff = []
        for a, b in self.segments:
            N = b - a
            w = (-1.0) ** np.arange(N + 1)
            w[0] *= 0.5
            w[-1] *= 0.5
            self._bary.append(w)
            half = 0.5 * (self.grid[b] - self.grid[a])
            full[a : b + 1] += half * _clenshaw_curtis(N)
            self._diff.append(self._differentiation(self.grid[a : b + 1], w))
        full[0] += full[-1]
        self.quadrature_weights = full[:-1] / self.period

    @staticmethod
    def _differentiation(x: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Barycentric differentiation matrix on the nodes x."""
        dx = x[:, None] - x[None, :]
        np.fill_diagonal(dx, 1.0)
        D = (w[None, :] / w[:, None]) / dx
        np.fill_diagonal(D, 0.0)
        np.fill_diagonal(D, -np.sum(D, axis=1))
        return D

    def _eval(self, t, derivative: bool) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        flat = np.mod(t.reshape(-1), self.period)
        seg = np.clip(np.searchsorted(self._starts, flat, side="right") - 1, 0, len(self.segments) - 1)
        out = np.empty((flat.size,) + self.shape)
        for j, (a, b) in enumerate(self.segments):
            idx = np.nonzero(seg == j)[0]
            if idx.size == 0:
                continue
            x = self.grid[a : b + 1]
            f = self._samples[a : b + 1].reshape(b - a + 1, -1)
            if derivative:
                f = self._diff[j] @ f
            w = self._bary[j]
            d = flat[idx, None] - x[None, :]
            exact = d == 0.0
            d = np.where(exact, 1.0, d)
            c = w[None, :] / d
            val = (c @ f) / np.sum(c, axis=1)[:, None]
            hit = np.nonzero(np.any(exact, axis=1))[0]
            if hit.size:
                val[hit] = f[np.argmax(exact[hit], axis=1)]
            out[idx] = val.reshape((idx.size,) + self.shape)
        return out.reshape(t.shape + self.shape)

    def __call__(self, t) -> np.ndarray:
        return self._eval(t, False)

    def derivative(self, t) -> np.ndarray:
        """Time derivative of the interpolant (differentiation matrix on each segment)."""
        return self._eval(t, True)


@dataclass(frozen=True)
class ContinuousRiccatiSolution:
    """Stabilizing T-periodic PRDE solution with its checks.

    Attributes
    ----------
    grid : ndarray (M+1,)
        Grid over one period: uniform, or -- for a system with breakpoints --
        Chebyshev--Lobatto points on each segment between switching times
        (:func:`chebyshev_segment_grid`).
    X : ndarray (M+1, n, n)
        The solution on the grid (``X[M] == X[0]``).
    interpolant : TrigonometricInterpolant or PiecewiseChebyshevInterpolant
        X(t) for any t.
    residual : float
        Max relative residual of the integrated differential equation over the grid
        intervals.
    lap_error : float
        ||X(0) from one backward lap - X(0) from the QZ|| / ||X(0)||.
    pairing_error : float
        Max deviation of |log mu_i + log mu_{2n+1-i}| of the Hamiltonian multipliers.
    closed_loop_spectral_radius : float
        Of the monodromy of A + B K.
    """

    grid: np.ndarray
    X: np.ndarray
    interpolant: TrigonometricInterpolant
    gain: PeriodicFunction
    residual: float
    lap_error: float
    pairing_error: float
    closed_loop_spectral_radius: float
    time_s: float
    details: dict = field(default_factory=dict)
    weights: np.ndarray | None = None

    @property
    def quadrature_weights(self) -> np.ndarray:
        r"""Weights :math:`w_i` on ``grid[:-1]`` with :math:`\frac1T\int_0^T f\,dt \approx \sum_i w_i f(t_i)`.

        :math:`1/M` on a uniform grid (the trapezoidal rule, spectrally accurate for a
        smooth periodic f); the Clenshaw--Curtis weights of each segment for a system
        with breakpoints.  The optimal cost is
        :math:`J^2 = \sum_i w_i \operatorname{tr}(B_1^TX B_1)(t_i)`.
        """
        if self.weights is not None:
            return self.weights
        M = self.grid.size - 1
        return np.full(M, 1.0 / M)

    def period_mean(self, values: np.ndarray) -> np.ndarray:
        r""":math:`\frac1T\int_0^T f\,dt` from the values ``f(grid[:-1])`` (first axis)."""
        return np.tensordot(self.quadrature_weights, np.asarray(values, dtype=float), axes=(0, 0))


def _weights(system: ContinuousPeriodicSystem):
    """Q, R, S as vectorized callables from the z = C1 x + D12 u channel."""
    blocks = system.blocks()
    C1, D12, B2 = blocks["C1"], blocks["D12"], blocks["B2"]

    def Q(t):
        c = C1(t)
        return np.swapaxes(c, -1, -2) @ c

    def R(t):
        d = D12(t)
        return np.swapaxes(d, -1, -2) @ d

    def S(t):
        return np.swapaxes(C1(t), -1, -2) @ D12(t)

    return B2, Q, R, S


def _integrated_residual(interp, grid, A, B2, Q, R, S) -> float:
    r"""Residual of the PRDE in integrated form, free of derivative noise.

    On each grid interval, :math:`X(t_i) - X(t_{i+1}) - \int_{t_i}^{t_{i+1}} f(X)\,dt` with
    :math:`f(X) = A^TX + XA + Q - (XB+S)R^{-1}(B^TX+S^T)` evaluated on the interpolant by
    5-point Gauss quadrature, relative to :math:`\int \|A^TX + XA\| + \|Q\| + \|quad\|`.
    """
    x, w = np.polynomial.legendre.leggauss(5)
    h = np.diff(grid)
    nodes = grid[:-1, None] + 0.5 * h[:, None] * (x[None, :] + 1.0)
    t = nodes.reshape(-1)
    Xt = interp(t)
    a, b, q, r, s = A(t), B2(t), Q(t), R(t), S(t)
    XB_S = Xt @ b + s
    quad = XB_S @ np.linalg.solve(r, np.swapaxes(XB_S, -1, -2))
    lin = np.swapaxes(a, -1, -2) @ Xt + Xt @ a
    f = (lin + q - quad).reshape(nodes.shape + Xt.shape[-2:])
    size = (
        np.linalg.norm(lin, axis=(-2, -1)) + np.linalg.norm(q, axis=(-2, -1)) + np.linalg.norm(quad, axis=(-2, -1))
    ).reshape(nodes.shape)
    weights = 0.5 * h[:, None] * w[None, :]
    integral = np.einsum("ij,ijkl->ikl", weights, f)
    scale = np.sum(weights * size, axis=1)
    ends = interp(grid)
    res = ends[:-1] - ends[1:] - integral
    return float(np.max(np.linalg.norm(res, axis=(-2, -1)) / scale))


def continuous_periodic_riccati(
    system: ContinuousPeriodicSystem,
    *,
    samples: int = 128,
    rtol: float = 1e-12,
    residual_tol: float = 1e-9,
    lap_tol: float = 1e-12,
    max_laps: int = 60,
    pairing_tol: float = 1e-6,
) -> ContinuousRiccatiSolution:
    r"""Stabilizing periodic solution of the control PRDE of a generalized plant.

    Parameters
    ----------
    system : ContinuousPeriodicSystem
        Generalized plant with ``ncon`` controls; the weights come from the performance
        channel: :math:`Q = C_1^TC_1`, :math:`R = D_{12}^TD_{12}`, :math:`S = C_1^TD_{12}`.
    samples : int
        M, uniform grid points for X(t) (and the trigonometric interpolant).  For a
        system with breakpoints, about M Chebyshev--Lobatto points spread over the
        segments between switching times (at least 8 intervals each), and a piecewise
        polynomial interpolant (:class:`PiecewiseChebyshevInterpolant`).
    rtol : float
        Relative accuracy of the Hamiltonian transition matrices.
    residual_tol : float
        Largest accepted relative residual of the integrated differential equation.
    lap_tol, max_laps : float, int
        Refinement: backward laps of the period are repeated (the stabilizing solution
        attracts in backward time) until X(0) changes by less than ``lap_tol`` relative.
    pairing_tol : float
        Largest accepted deviation from the Hamiltonian pairing log mu_i = -log mu_{2n+1-i}
        (relative to the largest |log mu|).

    Returns
    -------
    ContinuousRiccatiSolution

    Raises
    ------
    InvalidArgumentError
        No controls, or :math:`D_{12}` without full column rank (R singular).
    NotStabilizingError
        The Hamiltonian monodromy has eigenvalues on the unit circle (not stabilizable /
        detectable), or the result does not stabilize.
    SelfCheckError
        Residual, lap consistency or symmetry checks fail.
    """
    if not isinstance(system, ContinuousPeriodicSystem):
        raise InvalidArgumentError("system", f"must be a ContinuousPeriodicSystem, got {type(system).__name__}")
    if system.ncon == 0:
        raise InvalidArgumentError("system", "has no control inputs (ncon = 0)")
    samples = int(samples)
    if samples < 8:
        raise InvalidArgumentError("samples", f"must be at least 8, got {samples}")
    t_start = time.perf_counter()
    n, T = system.n_states, system.period
    B2, Q, R, S = _weights(system)
    probe = np.linspace(0.0, T, 33)
    rmin = np.min(np.linalg.eigvalsh(R(probe)))
    if rmin <= 1e-12 * max(1.0, float(np.max(np.abs(R(probe))))):
        raise InvalidArgumentError("D12", "must have full column rank at every t (R = D12'D12 must be positive definite)")

    def hamiltonian(t):
        a, b, q, r, s = system.A(t), B2(t), Q(t), R(t), S(t)
        rinv_st = np.linalg.solve(r, np.swapaxes(s, -1, -2))
        rinv_bt = np.linalg.solve(r, np.swapaxes(b, -1, -2))
        abar = a - b @ rinv_st
        qbar = q - s @ rinv_st
        g = b @ rinv_bt
        out = np.empty(a.shape[:-2] + (2 * n, 2 * n))
        out[..., :n, :n] = abar
        out[..., :n, n:] = -g
        out[..., n:, :n] = -qbar
        out[..., n:, n:] = -np.swapaxes(abar, -1, -2)
        return out

    switching = bool(system.breakpoints)
    if switching:
        grid, segments = chebyshev_segment_grid(T, system.breakpoints, samples)
    else:
        grid = factor_grid(T, samples)  # uniform: the trigonometric interpolant needs it
    Psi = transition_factors(hamiltonian, grid, rtol=rtol, breakpoints=system.breakpoints, period=T).factors
    schur = periodic_schur(Psi)
    logs = np.asarray(schur.log_eigenvalues).real
    n_stable = int(np.sum(logs < 0))
    srt = np.sort(logs)
    if not np.all(np.isfinite(srt)):
        raise SelfCheckError(
            "the Hamiltonian transition factors are singular to working precision (infinite or zero "
            f"multipliers); the problem is too stiff for samples={samples}: increase `samples`"
        )
    pairing = float(np.max(np.abs(srt + srt[::-1])) / max(1.0, float(np.max(np.abs(srt)))))
    if np.min(np.abs(logs)) < 1e-9:
        raise NotStabilizingError(
            f"the Hamiltonian monodromy has multipliers on the unit circle (smallest |log|mu|| = "
            f"{np.min(np.abs(logs)):.2e}): the plant is not stabilizable, or (A, C1) has unobservable "
            "modes on the stability boundary"
        )
    if n_stable != n or pairing > pairing_tol:
        raise SelfCheckError(
            f"the Hamiltonian multipliers are not paired mu <-> 1/mu ({n_stable} of {2 * n} inside the "
            f"unit circle, pairing error {pairing:.2e}): the transition factors are not accurate enough"
        )
    ordered = reorder_periodic_schur(schur, lambda lg: np.real(lg) < 0)
    Z = np.asarray(ordered.Z[0])
    U1, U2 = Z[:n, :n], Z[n:, :n]
    if np.linalg.cond(U1) > 1e12:
        raise NotStabilizingError(f"the stable subspace is not a graph (cond(U1) = {np.linalg.cond(U1):.2e})")
    X0 = np.linalg.solve(U1.T, U2.T).T
    X0 = 0.5 * (X0 + X0.T)
    M = grid.size - 1
    X = np.empty((M + 1, n, n))
    first_lap = None
    for lap_count in range(1, max_laps + 1):
        X[M] = X0
        for i in range(M - 1, -1, -1):
            V = np.linalg.solve(Psi[i], np.vstack([np.eye(n), X[i + 1]]))
            Xi = np.linalg.solve(V[:n].T, V[n:].T).T
            X[i] = 0.5 * (Xi + Xi.T)
        lap = float(np.linalg.norm(X[0] - X0) / max(np.linalg.norm(X0), 1e-300))
        first_lap = lap if first_lap is None else first_lap
        X0 = X[0].copy()
        if lap <= lap_tol:
            break
    if first_lap > 1e-4 or lap > 1e3 * lap_tol:
        raise SelfCheckError(
            f"backward laps do not reproduce X(0): first lap {first_lap:.2e}, last {lap:.2e} after {lap_count} laps"
        )
    X[M] = X[0]
    if switching:
        interp = PiecewiseChebyshevInterpolant(X, grid, segments, T)
        weights = interp.quadrature_weights
    else:
        interp = TrigonometricInterpolant(X[:-1], T)
        weights = None
    residual = _integrated_residual(interp, grid, system.A, B2, Q, R, S)
    if residual > residual_tol:
        raise SelfCheckError(
            f"PRDE residual {residual:.2e} exceeds {residual_tol:g}: increase `samples` (now {samples})"
        )

    def gain(t):
        xt = interp(t)
        return -np.linalg.solve(R(t), np.swapaxes(xt @ B2(t) + S(t), -1, -2))

    gain_fn = PeriodicFunction("K", gain, T)
    closed_logs, _, _ = continuous_log_multipliers(
        lambda t: system.A(t) + B2(t) @ gain_fn(t), T, rtol=rtol, breakpoints=system.breakpoints
    )
    rho = float(np.exp(np.max(closed_logs.real)))
    if not rho < 1.0:
        raise NotStabilizingError(f"the PRDE solution does not stabilize: closed-loop spectral radius {rho:.6g}")
    return ContinuousRiccatiSolution(
        grid,
        X,
        interp,
        gain_fn,
        residual,
        lap,
        pairing,
        rho,
        time.perf_counter() - t_start,
        {"hamiltonian_log_multipliers": srt, "laps": lap_count, "first_lap_change": first_lap},
        weights,
    )

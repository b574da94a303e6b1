r"""Continuous periodic Lyapunov differential equations and the continuous H2 norm.

Bounded T-periodic solutions of

.. math::

    \dot L_c = A L_c + L_c A^T + B B^T \quad\text{(forward, controllability gramian)},\qquad
    -\dot L_o = A^T L_o + L_o A + C^T C \quad\text{(reverse, observability gramian)},

and the H2 norm of Camino & Santos (2018, Lemma 5; Colaneri, Kybernetika 36, 2000)

.. math::

    \|H\|_2^2 = \frac1T\int_0^T \operatorname{tr}(C L_c C^T)\,dt
              = \frac1T\int_0^T \operatorname{tr}(B^T L_o B)\,dt .

Method (multiple shooting with exact interval integrals).  On each of K sub-intervals
:math:`[t_j, t_{j+1}]` the transition matrix of the block-triangular generator
(Van Loan, IEEE TAC 23, 1978, extended to time-varying data)

.. math::

    H(t) = \begin{bmatrix} -A^T & C^TC & 0 \\ 0 & A & BB^T \\ 0 & 0 & -A^T \end{bmatrix},
    \qquad Z = \begin{bmatrix} Z_{11} & Z_{12} & Z_{13}\\ & Z_{22} & Z_{23} \\ & & Z_{33}\end{bmatrix}

gives, with :math:`\Phi_j = Z_{22}`, the exact interval quantities

.. math::

    W_j = Z_{23}\Phi_j^T = \int \Phi(t_{j+1},s)BB^T\Phi(t_{j+1},s)^T ds,\quad
    G_j = \Phi_j^T Z_{12} = \int \Phi(s,t_j)^TC^TC\,\Phi(s,t_j)\,ds,\quad
    q_j = \operatorname{tr}(\Phi_j^T Z_{13}) = \int\!\!\int_{s<t} \|C(t)\Phi(t,s)B(s)\|_F^2.

The periodic gramians at the grid points solve the *discrete* periodic Lyapunov
equations :math:`L_{j+1} = \Phi_j L_j \Phi_j^T + W_j` and
:math:`P_j = \Phi_j^T P_{j+1} \Phi_j + G_j`, and

.. math::

    T\|H\|_2^2 = \sum_j \big(\operatorname{tr}(L_j G_j) + q_j\big)
              = \sum_j \big(\operatorname{tr}(P_{j+1} W_j) + q_j\big),

the first from the controllability gramian, the second from the observability gramian.
No quadrature of the gramians is needed; the only approximation is the Magnus
integration, run to a stated relative tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from periodic.equations.discrete_lyapunov import periodic_lyapunov_forward, periodic_lyapunov_reverse
from periodic.errors import InvalidArgumentError
from periodic.linalg.monodromy import default_intervals, factor_grid
from periodic.systems import PeriodicFunction
from periodic.linalg.transition import transition_factors

__all__ = [
    "GramianIncrements",
    "gramian_increments",
    "continuous_periodic_lyapunov",
]


@dataclass(frozen=True)
class GramianIncrements:
    """Exact per-interval data of the periodic Lyapunov equations (see module docstring)."""

    grid: np.ndarray
    Phi: np.ndarray
    W: np.ndarray
    G: np.ndarray
    q: np.ndarray
    steps: int
    error_estimate: float


def gramian_increments(
    A: Callable,
    B: Callable,
    C: Callable,
    grid: np.ndarray,
    *,
    rtol: float = 1e-12,
    breakpoints=(),
    period: float | None = None,
) -> GramianIncrements:
    """Transition factors and Van Loan integrals W_j, G_j, q_j on each interval of ``grid``.

    ``A``, ``B``, ``C`` are vectorized callables (times (M,) -> (M, rows, cols)).
    ``breakpoints`` (switching times, repeating with ``period`` if given) split the
    intervals that contain one (:func:`periodic.linalg.transition.transition_factors`);
    the increments are still one per interval of ``grid``.
    """
    n = A(0.0).shape[0]

    def H(t):
        a = A(t)
        b = B(t)
        c = C(t)
        at = np.swapaxes(a, -1, -2)
        out = np.zeros(a.shape[:-2] + (3 * n, 3 * n))
        out[..., :n, :n] = -at
        out[..., :n, n : 2 * n] = np.swapaxes(c, -1, -2) @ c
        out[..., n : 2 * n, n : 2 * n] = a
        out[..., n : 2 * n, 2 * n :] = b @ np.swapaxes(b, -1, -2)
        out[..., 2 * n :, 2 * n :] = -at
        return out

    tf = transition_factors(H, grid, rtol=rtol, breakpoints=breakpoints, period=period)
    Z = tf.factors
    Phi = Z[:, n : 2 * n, n : 2 * n]
    PhiT = np.swapaxes(Phi, -1, -2)
    W = Z[:, n : 2 * n, 2 * n :] @ PhiT
    G = PhiT @ Z[:, :n, n : 2 * n]
    q = np.trace(PhiT @ Z[:, :n, 2 * n :], axis1=-2, axis2=-1)
    W = 0.5 * (W + np.swapaxes(W, -1, -2))
    G = 0.5 * (G + np.swapaxes(G, -1, -2))
    return GramianIncrements(np.asarray(grid, float), Phi, W, G, q, tf.steps, tf.error_estimate)


def _function(name: str, value, period: float) -> PeriodicFunction:
    return value if isinstance(value, PeriodicFunction) else PeriodicFunction(name, value, period)


def continuous_periodic_lyapunov(
    A,
    Q,
    *,
    period: float,
    direction: str = "forward",
    intervals: int | None = None,
    rtol: float = 1e-12,
    breakpoints=(),
) -> tuple[np.ndarray, np.ndarray]:
    r"""Bounded periodic solution of a periodic Lyapunov differential equation.

    ``direction="forward"``: :math:`\dot X = A X + X A^T + Q`;
    ``direction="reverse"``: :math:`-\dot X = A^T X + X A + Q`.
    A must be exponentially stable (forward) -- the solution is then unique.

    Parameters
    ----------
    A, Q : callable or array_like
        T-periodic (n, n) matrices; Q symmetric positive semidefinite.
    period : float
    direction : {"forward", "reverse"}
    intervals : int, optional
        Number of equal grid intervals K (default from the frozen-time stiffness, >= 32).
    rtol : float
        Relative accuracy of the interval integrals.
    breakpoints : sequence of float
        Switching times of A or Q in [0, T); they are added to the grid
        (:func:`periodic.linalg.monodromy.factor_grid`).

    Returns
    -------
    grid : ndarray, shape (K'+1,)
        The factor grid (K equal intervals plus the breakpoints).
    X : ndarray, shape (K'+1, n, n)
        The solution at the grid points (``X[-1] == X[0]``).
    """
    fa = _function("A", A, period)
    fq = _function("Q", Q, period)
    n = fa.shape[0]
    if fq.shape != (n, n):
        raise InvalidArgumentError("Q", f"must have shape ({n}, {n}), got {fq.shape}")
    if direction not in ("forward", "reverse"):
        raise InvalidArgumentError("direction", f"must be 'forward' or 'reverse', got {direction!r}")
    probe = fq(np.linspace(0.0, period, 33))
    qscale = max(1.0, float(np.max(np.abs(probe))))
    if np.max(np.abs(probe - np.swapaxes(probe, -1, -2))) > 1e-12 * qscale:
        raise InvalidArgumentError("Q", "must be symmetric")
    if np.min(np.linalg.eigvalsh(probe)) < -1e-12 * qscale:
        raise InvalidArgumentError("Q", "must be positive semidefinite (the solution is a gramian)")
    K = default_intervals(fa, period) if intervals is None else int(intervals)
    grid = factor_grid(period, K, breakpoints)
    bp = dict(breakpoints=breakpoints, period=period)

    def sqrt_psd(t):
        q = fq(t)
        q = 0.5 * (q + np.swapaxes(q, -1, -2))
        w, v = np.linalg.eigh(q)
        return v * np.sqrt(np.clip(w, 0.0, None))[..., None, :]

    zeros = np.zeros((n, n))
    if direction == "forward":
        inc = gramian_increments(
            fa, sqrt_psd, lambda t: np.broadcast_to(zeros, np.shape(t) + (n, n)), grid, rtol=rtol, **bp
        )
        X = periodic_lyapunov_forward(inc.Phi, inc.W)
    else:
        inc = gramian_increments(
            fa, lambda t: np.broadcast_to(zeros, np.shape(t) + (n, n)),
            lambda t: np.swapaxes(sqrt_psd(t), -1, -2), grid, rtol=rtol, **bp,
        )
        X = periodic_lyapunov_reverse(inc.Phi, inc.G)
    return grid, np.concatenate([X, X[:1]], axis=0)

r"""Eigenvalues of monodromy products from their factors, and the factor grid of a period.

The multipliers of a periodic system are the eigenvalues of a product
:math:`\Pi = F_{K-1}\cdots F_0` (transition factors over sub-intervals, or the N
matrices :math:`A_k`).  The product is never formed: the periodic Schur decomposition
(:mod:`periodic.linalg.periodic_schur`) triangularizes every factor, and each eigenvalue
is a product of diagonal entries accumulated in log space (Bojanczyk, Golub & Van Dooren
1992), so eigenvalues spanning hundreds of orders of magnitude keep their relative digits.

:func:`factor_grid` is the one place where the sub-interval grid of a continuous period
is built (Floquet analysis, continuous Lyapunov equations and H2 norms, Riccati
equations, closed-loop checks): K equal sub-intervals plus every switching time
(breakpoint) of the system, so that no sub-interval straddles a jump of the coefficients.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from periodic.errors import InvalidArgumentError
from periodic.linalg.periodic_schur import periodic_log_eigenvalues
from periodic.linalg.transition import TransitionFactors, transition_factors
from periodic.validation import finite_array, positive_integer, positive_number

__all__ = [
    "product_log_eigenvalues",
    "default_intervals",
    "factor_grid",
    "reduce_breakpoints",
    "continuous_log_multipliers",
]

_EPS = float(np.finfo(float).eps)


def product_log_eigenvalues(factors: np.ndarray) -> tuple[np.ndarray, str]:
    """Log-eigenvalues of ``factors[-1] @ ... @ factors[0]`` and the method used.

    Uses the periodic Schur decomposition (:mod:`periodic.linalg.periodic_schur`), which keeps
    tiny multipliers accurate.
    """
    return periodic_log_eigenvalues(factors), "periodic Schur (periodic QR)"


def default_intervals(A: Callable, period: float, samples: int = 64) -> int:
    """Number of sub-intervals K for the monodromy factors.

    At least 32; more when the frozen-time spectrum is stiff, so that no factor has to
    resolve a relative decay of more than about e^-5 between its modes.
    """
    t = np.linspace(0.0, period, samples, endpoint=False)
    eig = np.linalg.eigvals(A(t))
    spread = float(np.max(eig.real) - np.min(eig.real))
    return int(min(4096, max(32, np.ceil(period * spread / 5.0))))


def reduce_breakpoints(breakpoints, period: float, name: str = "breakpoints") -> tuple[float, ...]:
    r"""Switching times reduced to one period: sorted, unique, in :math:`[0, T)`.

    Parameters
    ----------
    breakpoints : sequence of float or None
        Times in :math:`[0, T]` (T itself is the same instant as 0).
    period : float
        T > 0.
    name : str
        The argument name used in error messages.

    Returns
    -------
    tuple of float
        Sorted, without duplicates (times closer than :math:`64\varepsilon T` count as one).

    Raises
    ------
    InvalidArgumentError
        A time is not finite, or lies outside :math:`[0, T]`.
    """
    T = positive_number("period", period)
    if breakpoints is None:
        return ()
    bp = finite_array(name, breakpoints).reshape(-1)
    tol = 64.0 * _EPS * T
    outside = (bp < -tol) | (bp > T + tol)
    if np.any(outside):
        raise InvalidArgumentError(
            name, f"switching times must lie inside the period [0, {T:g}), got {bp[outside][0]:.17g}"
        )
    bp = np.sort(np.mod(np.clip(bp, 0.0, T), T))
    bp = np.where(bp > T - tol, 0.0, bp)
    bp = np.sort(bp)
    keep = np.concatenate([[True], np.diff(bp) > tol]) if bp.size else np.zeros(0, bool)
    return tuple(float(x) for x in bp[keep])


def factor_grid(period: float, intervals: int, breakpoints=()) -> np.ndarray:
    r"""The factor grid of one period: K equal sub-intervals plus every breakpoint.

    .. math::

        \{0, T/K, 2T/K, \dots, T\} \cup \{\tau_j \bmod T\},

    where a uniform point closer than :math:`10^{-6}T/K` to a breakpoint is replaced by it
    (no sliver intervals).  The grid has K + (number of breakpoints not on the uniform
    grid) intervals, none of which contains a switching time in its interior, so the
    sixth-order Magnus integration of every factor sees smooth coefficients.

    Parameters
    ----------
    period : float
        T > 0.
    intervals : int
        K >= 1, the number of uniform sub-intervals.
    breakpoints : sequence of float
        Switching times in :math:`[0, T]` (see :func:`reduce_breakpoints`).

    Returns
    -------
    ndarray, shape (K' + 1,)
        Increasing, from 0 to T.
    """
    T = positive_number("period", period)
    K = positive_integer("intervals", intervals)
    grid = np.linspace(0.0, T, K + 1)
    bp = np.asarray(reduce_breakpoints(breakpoints, T), dtype=float)
    bp = bp[bp > 0.0]
    if bp.size == 0:
        return grid
    h = T / K
    j = np.rint(bp / h).astype(int)
    close = np.abs(bp - j * h) <= 1e-6 * h
    interior = close & (j > 0) & (j < K)
    grid[j[interior]] = bp[interior]
    return np.union1d(grid, bp[~close])


def continuous_log_multipliers(
    A: Callable,
    period: float,
    *,
    intervals: int | None = None,
    rtol: float = 1e-12,
    breakpoints=(),
) -> tuple[np.ndarray, TransitionFactors, str]:
    r"""Log-multipliers :math:`\log\mu_i` of :math:`\dot x = A(t)x` over one period.

    The transition matrix is integrated on the :func:`factor_grid` of K equal
    sub-intervals (K from :func:`default_intervals` unless given) and the breakpoints, to
    relative accuracy ``rtol``, and the eigenvalues of the product of the factors come
    from :func:`product_log_eigenvalues`.

    Returns
    -------
    logs : ndarray, complex, shape (n,)
    factors : TransitionFactors
        The transition factors with their step counts and error estimate.
    method : str
        The eigenvalue method used.
    """
    K = default_intervals(A, period) if intervals is None else int(intervals)
    grid = factor_grid(period, K, breakpoints)
    tf = transition_factors(A, grid, rtol=rtol, breakpoints=breakpoints, period=period)
    logs, method = product_log_eigenvalues(tf.factors)
    return logs, tf, method

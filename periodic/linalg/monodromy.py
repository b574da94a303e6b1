r"""Eigenvalues of monodromy products from their factors, and the default factor grid.

The multipliers of a periodic system are the eigenvalues of a product
:math:`\Pi = F_{K-1}\cdots F_0` (transition factors over sub-intervals, or the N
matrices :math:`A_k`).  The product is never formed: the periodic Schur decomposition
(:mod:`periodic.linalg.periodic_schur`) triangularizes every factor, and each eigenvalue
is a product of diagonal entries accumulated in log space (Bojanczyk, Golub & Van Dooren
1992), so eigenvalues spanning hundreds of orders of magnitude keep their relative digits.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from periodic.linalg.periodic_schur import periodic_log_eigenvalues
from periodic.linalg.transition import TransitionFactors, transition_factors

__all__ = ["product_log_eigenvalues", "default_intervals", "continuous_log_multipliers"]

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


def continuous_log_multipliers(
    A: Callable, period: float, *, intervals: int | None = None, rtol: float = 1e-12
) -> tuple[np.ndarray, TransitionFactors, str]:
    r"""Log-multipliers :math:`\log\mu_i` of :math:`\dot x = A(t)x` over one period.

    The transition matrix is integrated on K equal sub-intervals (K from
    :func:`default_intervals` unless given) to relative accuracy ``rtol``, and the
    eigenvalues of the product of the K factors come from :func:`product_log_eigenvalues`.

    Returns
    -------
    logs : ndarray, complex, shape (n,)
    factors : TransitionFactors
        The K transition factors with their step counts and error estimate.
    method : str
        The eigenvalue method used.
    """
    K = default_intervals(A, period) if intervals is None else int(intervals)
    grid = np.linspace(0.0, period, K + 1)
    tf = transition_factors(A, grid, rtol=rtol)
    logs, method = product_log_eigenvalues(tf.factors)
    return logs, tf, method

r"""State-transition matrices of linear time-varying ODEs, as factors over sub-intervals.

For :math:`\dot Z = F(t) Z` the transition matrix over :math:`[t_i, t_{i+1}]` is
computed with the sixth-order Magnus integrator on a fixed uniform step (three
Gauss--Legendre nodes per step; Blanes, Casas & Ros, BIT 40, 2000; Blanes, Casas,
Oteo & Ros, Phys. Rep. 470, 2009, eq. (253)):

.. math::

    \alpha_1 = h F_2,\quad \alpha_2 = \tfrac{\sqrt{15}h}{3}(F_3 - F_1),\quad
    \alpha_3 = \tfrac{10h}{3}(F_3 - 2F_2 + F_1),

    C_1 = [\alpha_1, \alpha_2],\quad C_2 = -\tfrac{1}{60}[\alpha_1, 2\alpha_3 + C_1],

    \Omega = \alpha_1 + \tfrac{1}{12}\alpha_3
      + \tfrac{1}{240}[-20\alpha_1 - \alpha_3 + C_1,\ \alpha_2 + C_2],
    \qquad Z(t+h) = e^{\Omega} Z(t).

Every step is an exact matrix exponential, so for constant F the result is exact, and
block-triangular structure of F (Van Loan's integrals) is preserved exactly.  All steps
of all sub-intervals are evaluated at once: one vectorized call of F on every node,
one batched exponential (:mod:`periodic.linalg.expm`), and a batched product inside each sub-interval.
The factors themselves are never multiplied together here (their product is the
monodromy, whose eigenvalues are computed factor-wise elsewhere).

The step count is chosen by doubling until two successive results agree:
for a sixth-order method the error of the finer result is about 1/63 of the
difference, and that estimate must fall below ``rtol`` (relative to each factor's norm).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.linalg as sla

from periodic.errors import ConvergenceError, InvalidArgumentError
from periodic.linalg.expm import expm_batched

__all__ = ["TransitionFactors", "magnus6_omega", "magnus_factors", "transition_factors"]

_GL = np.array([0.5 - np.sqrt(15.0) / 10.0, 0.5, 0.5 + np.sqrt(15.0) / 10.0])


@dataclass(frozen=True)
class TransitionFactors:
    r"""Transition matrices :math:`\Phi(t_{i+1}, t_i)` over a grid of sub-intervals.

    Attributes
    ----------
    grid : ndarray, shape (K+1,)
        Sub-interval end points ``t_0 < ... < t_K``.
    factors : ndarray, shape (K, m, m)
        ``factors[i]`` = :math:`\Phi(t_{i+1}, t_i)`.
    steps : int
        Magnus steps per sub-interval used for the returned factors.
    error_estimate : float
        Estimated relative error (max over factors) of the returned factors.
    """

    grid: np.ndarray
    factors: np.ndarray
    steps: int
    error_estimate: float


def _commutator(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    return X @ Y - Y @ X


def magnus6_omega(a1: np.ndarray, a2: np.ndarray, a3: np.ndarray) -> np.ndarray:
    r"""The sixth-order Magnus exponent of one step from its moments (batched).

    With the Gauss--Legendre values :math:`F_1, F_2, F_3` of the generator on a step of
    length h: :math:`\alpha_1 = hF_2`, :math:`\alpha_2 = \tfrac{\sqrt{15}}{3}h(F_3 - F_1)`,
    :math:`\alpha_3 = \tfrac{10}{3}h(F_3 - 2F_2 + F_1)` and (Blanes, Casas, Oteo & Ros,
    Phys. Rep. 470, 2009)

    .. math::

        C_1 = [\alpha_1, \alpha_2],\quad C_2 = -\tfrac{1}{60}[\alpha_1, 2\alpha_3 + C_1],\quad
        \Omega = \alpha_1 + \tfrac{1}{12}\alpha_3
          + \tfrac{1}{240}[-20\alpha_1 - \alpha_3 + C_1,\ \alpha_2 + C_2],

    so that the step's transition matrix is :math:`e^{\Omega}` to :math:`O(h^7)`.
    """
    C1 = _commutator(a1, a2)
    C2 = -_commutator(a1, 2.0 * a3 + C1) / 60.0
    return a1 + a3 / 12.0 + _commutator(-20.0 * a1 - a3 + C1, a2 + C2) / 240.0


def magnus_factors(F: Callable[[np.ndarray], np.ndarray], grid: np.ndarray, steps: int) -> np.ndarray:
    """Transition matrices of ``Z' = F(t) Z`` over each interval of ``grid``.

    Parameters
    ----------
    F : callable
        Vectorized: an array of times of shape (M,) -> array (M, m, m).
    grid : ndarray, shape (K+1,)
        Increasing interval end points.
    steps : int
        Uniform Magnus-6 steps per interval.

    Returns
    -------
    ndarray, shape (K, m, m)
    """
    grid = np.asarray(grid, dtype=float)
    K = grid.size - 1
    h = np.diff(grid) / steps  # (K,)
    starts = grid[:-1, None] + h[:, None] * np.arange(steps)[None, :]  # (K, S)
    nodes = starts[..., None] + h[:, None, None] * _GL  # (K, S, 3)
    vals = np.asarray(F(nodes.reshape(-1)), dtype=float)
    m = vals.shape[-1]
    vals = vals.reshape(K, steps, 3, m, m)
    hh = h[:, None, None, None]
    F1, F2, F3 = vals[:, :, 0], vals[:, :, 1], vals[:, :, 2]
    a1 = hh * F2
    a2 = (np.sqrt(15.0) / 3.0) * hh * (F3 - F1)
    a3 = (10.0 / 3.0) * hh * (F3 - 2.0 * F2 + F1)
    E = expm_batched(magnus6_omega(a1, a2, a3)).reshape(K, steps, m, m)
    out = E[:, 0]
    for j in range(1, steps):
        out = E[:, j] @ out
    return out


def transition_factors(
    F: Callable[[np.ndarray], np.ndarray],
    grid: np.ndarray,
    *,
    rtol: float = 1e-12,
    initial_steps: int = 2,
    max_total_steps: int = 2**17,
) -> TransitionFactors:
    """Transition factors over ``grid`` to a relative accuracy ``rtol`` (step doubling).

    Parameters
    ----------
    F : callable
        Vectorized generator, times (M,) -> (M, m, m).
    grid : ndarray, shape (K+1,)
        Sub-interval end points.
    rtol : float
        Target relative accuracy of each factor (Frobenius norm).  Default 1e-12.
    initial_steps : int
        First step count per sub-interval (doubled until converged).  Each step is an
        exact exponential, so large but slowly varying ``F`` needs few steps.
    max_total_steps : int
        Refuse to refine beyond this many steps in total (ConvergenceError).

    Returns
    -------
    TransitionFactors
    """
    if not (np.isfinite(rtol) and rtol > 0):
        raise InvalidArgumentError("rtol", f"must be a positive number, got {rtol}")
    grid = np.asarray(grid, dtype=float)
    K = grid.size - 1
    steps = int(initial_steps)
    if steps < 1:
        raise InvalidArgumentError("initial_steps", f"must be a positive integer, got {initial_steps}")
    # Diagonal balancing D^-1 F D (LAPACK gebal on the mean |F|): badly scaled states
    # (positions vs velocities of stiff mechanical systems) otherwise set a rounding floor.
    probe = np.linspace(grid[0], grid[-1], 4 * K + 1)
    _, (d, _) = sla.matrix_balance(np.mean(np.abs(np.asarray(F(probe))), axis=0), permute=False, separate=True)
    if np.all(d == 1.0):
        G = F
    else:

        def G(t):
            return np.asarray(F(t)) * (d[None, :] / d[:, None])

    result = _refine(G, grid, rtol, steps, max_total_steps)
    if G is not F:
        result = TransitionFactors(
            result.grid, result.factors * (d[:, None] / d[None, :]), result.steps, result.error_estimate
        )
    return result


def _refine(F, grid, rtol, steps, max_total_steps) -> TransitionFactors:
    """Step doubling until the sixth-order estimate is below ``rtol`` (see transition_factors)."""
    K = grid.size - 1
    coarse = magnus_factors(F, grid, steps)
    previous_diff = np.inf
    while True:
        if 2 * steps * K > max_total_steps:
            raise ConvergenceError(
                f"transition matrices did not reach rtol={rtol:g} within {max_total_steps} Magnus steps"
            )
        fine = magnus_factors(F, grid, 2 * steps)
        scale = np.linalg.norm(fine, axis=(-2, -1))
        diff = float(np.max(np.linalg.norm(fine - coarse, axis=(-2, -1)) / scale))
        # Trust the sixth-order estimate diff/63 only once the differences shrink at
        # (close to) the asymptotic rate; before that, take the difference itself.
        err = diff / 63.0 if previous_diff >= 40.0 * diff else diff
        steps *= 2
        if err <= rtol:
            return TransitionFactors(grid, fine, steps, err)
        if diff > 0.5 * previous_diff and steps >= 64:
            # Refinement no longer reduces the difference: rounding sets a floor above rtol.
            raise ConvergenceError(
                f"transition matrices stagnate at a relative accuracy of about {diff:.1e} (> rtol={rtol:g}) "
                f"after {steps} steps per interval: the problem is too stiff or badly scaled for this "
                "tolerance; use more sub-intervals or a looser rtol"
            )
        coarse, previous_diff = fine, diff

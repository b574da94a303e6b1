r"""Sensitivity of transition matrices to coefficient parameters: value, gradient, Hessian.

For :math:`\dot Z = (F(t) + \sum_j\theta_jE_j(t))Z` the transition over an interval and its
first and second derivatives in :math:`\theta` at 0 are blocks of the transition of one
block upper-triangular linear system (the Dyson series of the perturbation; Van Loan
1978), so they are computed by the same structure-preserving integrator
(:func:`periodic.linalg.transition.transition_factors`) as the transition itself, to its
accuracy, without finite differences.  Used by the cell certificate of
:mod:`lmi.design.box_certificate`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from periodic.errors import InvalidArgumentError
from periodic.linalg.transition import transition_factors

__all__ = ["TransitionTaylor", "transition_taylor"]


@dataclass(frozen=True)
class TransitionTaylor:
    r"""Second-order Taylor data of the transitions over the intervals of a grid.

    Attributes
    ----------
    value : ndarray, shape (K, d, d)
        :math:`\Phi(t_{i+1}, t_i)` at the expansion point.
    gradient : ndarray, shape (q, K, d, d)
        :math:`\partial\Phi/\partial\theta_j` along each coefficient direction.
    hessian : ndarray, shape (q, q, K, d, d)
        :math:`\partial^2\Phi/\partial\theta_j\partial\theta_l`.
    error : float
        The integrator's relative error estimate (largest over the block systems).
    steps : int
        Largest number of Magnus steps used on one interval.
    """

    value: np.ndarray
    gradient: np.ndarray
    hessian: np.ndarray
    error: float
    steps: int


def transition_taylor(
    F: Callable, directions, grid, *, rtol: float = 1e-12, breakpoints=(), period: float | None = None,
    initial_steps: int = 2,
) -> TransitionTaylor:
    r"""Value, gradient and Hessian of the transitions of :math:`\dot Z = (F + \sum_j\theta_jE_j)Z` at 0.

    For a direction :math:`E_v` the transition of the block upper-triangular generator
    :math:`[[F, E_v, 0],[0, F, E_v],[0, 0, F]]` holds :math:`\Phi` in its diagonal blocks,
    :math:`\partial_v\Phi = \int\Phi(t,s)E_v(s)\Phi(s,t_0)ds` in block (1,2) and
    :math:`\tfrac12\partial_v^2\Phi` in block (1,3) (Van Loan 1978).  The directions
    :math:`e_j` and :math:`e_j + e_l` give all second derivatives:
    :math:`\partial_j\partial_l\Phi = c_{e_j+e_l} - c_{e_j} - c_{e_l}`, c the (1,3) block.

    Parameters
    ----------
    F : callable
        Vectorized generator at the expansion point, times (M,) -> (M, d, d).
    directions : sequence of callable
        The coefficient directions :math:`E_j`, vectorized like F.
    grid : array_like, shape (K+1,)
        Interval end points.
    rtol, breakpoints, period, initial_steps
        See :func:`periodic.linalg.transition.transition_factors` (a good ``initial_steps``,
        e.g. half the ``steps`` of a neighbouring expansion point, saves the doublings).

    Returns
    -------
    TransitionTaylor
    """
    directions = list(directions)
    if not directions or not all(callable(E) for E in directions):
        raise InvalidArgumentError("directions", "needs at least one callable coefficient direction")
    grid = np.asarray(grid, dtype=float)
    d = np.shape(F(np.array([grid[0]])))[-1]
    q = len(directions)

    def chain(combo):
        def H(t):
            f = F(t)
            e = sum(c * directions[j](t) for j, c in combo)
            out = np.zeros(f.shape[:-2] + (3 * d, 3 * d))
            for i in range(3):
                out[..., i * d : (i + 1) * d, i * d : (i + 1) * d] = f
            out[..., :d, d : 2 * d] = e
            out[..., d : 2 * d, 2 * d :] = e
            return out

        tf = transition_factors(
            H, grid, rtol=rtol, breakpoints=breakpoints, period=period, initial_steps=initial_steps
        )
        Z = tf.factors
        errors.append(tf.error_estimate)
        steps.append(tf.steps)
        return Z[:, :d, :d], Z[:, :d, d : 2 * d], Z[:, :d, 2 * d :]

    value, grads, half, errors, steps = None, [], {}, [], []
    for j in range(q):
        value_j, g, c = chain([(j, 1.0)])
        value = value_j if value is None else value
        grads.append(g)
        half[j, j] = c
    K = value.shape[0]
    hess = np.zeros((q, q, K, d, d))
    for j in range(q):
        hess[j, j] = 2.0 * half[j, j]
        for l in range(j + 1, q):
            c = chain([(j, 1.0), (l, 1.0)])[2]
            hess[j, l] = hess[l, j] = c - half[j, j] - half[l, l]
    return TransitionTaylor(value, np.stack(grads), hess, float(max(errors)), int(max(steps)))

r"""Generalized plant truncated in the coordinates that balance its loop at a given gain.

Used by the static output-feedback iterations when the exact convex step is too large for
an interior-point solver (:func:`lmi.design.static_output_feedback.multimodel_static_output_feedback`
with ``step_order``): each step is posed on truncations at the current gain, and the new
gain is accepted on the full plants.

For the loop ``u = F y`` of the generalized plant with inputs :math:`[w, u]` and outputs
:math:`[z, y]` (so that the directions a change of F excites are kept),

.. math::

    A_{cl,k} = A_k + B_{2k}FC_{2k},\quad
    B_{cl,k} = [B_{1k} + B_{2k}FD_{21k},\ B_{2k}],\quad
    C_{cl,k} = \begin{bmatrix}C_{1k} + D_{12k}FC_{2k}\\ C_{2k}\end{bmatrix},

the reachability and observability gramians of that loop give the square-root balancing
maps :math:`T_k`, :math:`T_k^{+}` (:func:`periodic.analysis.balancing.square_root_balancing`).
The **open-loop** generalized plant is transformed and truncated,
:math:`(T^{+}_{k+1}A_kT_k,\ T^{+}_{k+1}B_k,\ C_kT_k,\ D_k)`, so a gain closes the same loop on
it (same ``ncon``/``nmeas`` partition).  The loop is required to be stable (the gramians
exist); nothing is claimed about the truncation error -- the caller certifies on the full
plant.
"""

from __future__ import annotations

import numpy as np

from periodic.analysis.balancing import project, square_root_balancing
from periodic.equations.discrete_lyapunov import periodic_lyapunov_forward, periodic_lyapunov_reverse
from periodic.errors import InvalidArgumentError
from periodic.systems import DiscretePeriodicSystem

__all__ = ["loop_balanced_truncation"]


def loop_balanced_truncation(p: DiscretePeriodicSystem, F: np.ndarray, order: int) -> DiscretePeriodicSystem:
    """``p`` truncated to ``order`` states in the coordinates that balance its loop at F.

    Parameters
    ----------
    p : DiscretePeriodicSystem
        Generalized plant without :math:`D_{22}` (the loop-gain form).
    F : ndarray, shape (N, m, p)
        A gain that stabilizes the loop.
    order : int
        States kept, ``1 <= order <= p.n_states``.

    Returns
    -------
    DiscretePeriodicSystem
        Same partition as ``p``, ``order`` states.

    Raises
    ------
    NumericalError
        The loop has a lower numerical order than ``order``.
    """
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or not 1 <= order <= p.n_states:
        raise InvalidArgumentError("step_order", f"must be an integer in 1..{p.n_states}, got {order!r}")
    A = p.A + p.B2 @ F @ p.C2
    B = np.concatenate([p.B1 + p.B2 @ F @ p.D21, p.B2], axis=2)
    C = np.concatenate([p.C1 + p.D12 @ F @ p.C2, p.C2], axis=1)
    S = periodic_lyapunov_forward(A, B @ np.swapaxes(B, 1, 2))
    P = periodic_lyapunov_reverse(A, np.swapaxes(C, 1, 2) @ C)
    T, Tplus, _ = square_root_balancing(S, P, int(order))
    return project(p, T, Tplus)

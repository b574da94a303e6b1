r"""H2 state-feedback LMIs with a bound on the control signal's variance -- one more constraint.

The periodic Riccati equation gives the H2-optimal gain for given weights; an actuator
limit (an RMS voltage, a force) is then met only by re-tuning the control weight by hand.
As an LMI the limit is one more constraint.  In the (X, Y, W) variables of
:func:`lmi.formulations.state_feedback.state_feedback_dual_lmi` (De Souza & Trofino 2000;
:math:`Y_k = K_kX_k`, :math:`X_k` an upper bound of the state covariance
:math:`\Sigma_k = E[x_kx_k^T]` under unit white noise w), add :math:`U_k` with

.. math::

    \begin{bmatrix} U_k & Y_k\\ Y_k^T & X_k\end{bmatrix} \succeq 0
    \ \Longleftrightarrow\ U_k \succeq Y_kX_k^{-1}Y_k^T = K_kX_kK_k^T \succeq
    K_k\Sigma_kK_k^T = E[u_ku_k^T],

and either :math:`\frac1N\sum_k\operatorname{tr}U_k \le \sigma^2` (the mean-square control
over the period, the default) or :math:`\operatorname{tr}U_k \le \sigma^2` at every step
(``per_step``).  The problem stays convex; its optimum is the smallest H2 cost (sum
convention) with :math:`\frac1N\sum_kE|u_k|^2 \le \sigma^2`.  For the mean bound it is
the Lagrangian solution: the Riccati gain for the cost :math:`\|z\|^2 + \lambda|u|^2` with
the multiplier :math:`\lambda \ge 0` that makes the bound active.

The driver that solves it, recovers :math:`K_k = Y_kX_k^{-1}` and certifies the control
covariance is :func:`lmi.design.constrained.control_variance_state_feedback`.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

from periodic.validation import instance, positive_number

from lmi.formulations.state_feedback import state_feedback_dual_lmi
from lmi.problem import LMI, SDP, Linear, Variable, trace

__all__ = ["ControlVarianceLMI", "check_variance_bound", "control_variance_lmi"]

REFERENCE_VARIANCE = "variance constraint: Boyd, El Ghaoui, Feron & Balakrishnan, LMIs in System and Control Theory, SIAM 1994"


@dataclass(frozen=True)
class ControlVarianceLMI:
    """The (X, Y, W) SDP with the control-variance variables ``U[k]``."""

    sdp: SDP
    X: tuple[Variable, ...]
    Y: tuple[Variable, ...]
    W: tuple[Variable, ...]
    U: tuple[Variable, ...]


def check_variance_bound(bound, name: str = "max_control_variance") -> float:
    """A variance bound as a finite float > 0 (a number, not a string or a bool)."""
    instance(name, bound, numbers.Real, "a number")
    return positive_number(name, bound)


def control_variance_lmi(plant, bound: float, *, per_step: bool = False) -> ControlVarianceLMI:
    r"""The SDP of the module docstring: bound :math:`\sigma^2` on the (mean-)square control.

    Parameters
    ----------
    plant : DiscretePeriodicSystem
        Generalized plant, :math:`D_{12}` of full column rank.
    bound : float
        :math:`\sigma^2 > 0`.
    per_step : bool
        Bound :math:`\operatorname{tr}U_k` at every step instead of their mean.

    Returns
    -------
    ControlVarianceLMI
        The 2N LMIs of :func:`lmi.formulations.state_feedback.state_feedback_dual_lmi`, N
        more of size m + n, and one (mean) or N (``per_step``) scalar inequalities.
    """
    bound = check_variance_bound(bound)
    base = state_feedback_dual_lmi(plant)
    N, m = plant.period, plant.ncon
    U = tuple(Variable.sym(f"U[{k}]", m) for k in range(N))
    extra = tuple(LMI.from_blocks(f"control[{k}]", [[U[k], base.Y[k]], [None, base.X[k]]]) for k in range(N))
    if per_step:
        bounds = tuple(Linear(bound) - trace(u) for u in U)
    else:
        bounds = (Linear(bound * N) - sum((trace(u) for u in U), Linear()),)
    kind = "at every step" if per_step else "mean over the period"
    sdp = SDP(
        f"{base.sdp.name} + control variance <= {bound:.6g} ({kind})",
        base.sdp.objective,
        base.sdp.lmis + extra,
        inequalities=bounds,
        reference=base.sdp.reference + "; " + REFERENCE_VARIANCE,
    )
    return ControlVarianceLMI(sdp, base.X, base.Y, base.W, U)

r"""H2 state feedback with a bound on the control signal's variance -- an extra constraint.

The periodic Riccati equation gives the H2-optimal gain for given weights; an actuator
limit (an RMS voltage, a force) is then met only by re-tuning the control weight by hand.
As an LMI the limit is one more constraint.  In the (X, Y, W) variables of
:func:`lmi.formulations.state_feedback.state_feedback_dual_lmi` (:math:`Y_k = K_kX_k`, :math:`X_k` an
upper bound of the state covariance :math:`\Sigma_k = E[x_kx_k^T]` under unit white noise
w), add :math:`U_k` with

.. math::

    \begin{bmatrix} U_k & Y_k\\ Y_k^T & X_k\end{bmatrix} \succeq 0
    \ \Longleftrightarrow\ U_k \succeq Y_kX_k^{-1}Y_k^T = K_kX_kK_k^T \succeq
    K_k\Sigma_kK_k^T = E[u_ku_k^T],

and either :math:`\frac1N\sum_k\operatorname{tr}U_k \le \sigma^2` (the mean-square control
over the period, the default) or :math:`\operatorname{tr}U_k \le \sigma^2` at every step
(``per_step``).  The problem stays convex; its optimum is the smallest H2 cost (sum
convention) with :math:`\frac1N\sum_kE|u_k|^2 \le \sigma^2`.  For the mean bound it is
the Lagrangian solution: the Riccati gain for the cost :math:`\|z\|^2 + \lambda|u|^2` with
the multiplier :math:`\lambda \ge 0` that makes the bound active (the test finds
:math:`\lambda` by bisection on Riccati designs and compares).  For a continuous plant
designed on its sampled-data plant, u is held between samples, so the mean over the
samples is the mean over the period.

Certification: closed-loop multipliers and H2 norm as for every design, plus the
control covariance :math:`K_k\Sigma_kK_k^T` from the closed-loop periodic Lyapunov
equation :math:`\Sigma_{k+1} = A_{cl,k}\Sigma_kA_{cl,k}^T + B_{1k}B_{1k}^T`, which must
satisfy the bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from periodic.transforms.closed_loop import state_feedback_loop
from periodic.design.certificate import DesignResult, certify
from periodic.equations.discrete_lyapunov import periodic_lyapunov_forward
from periodic.errors import InvalidArgumentError, SelfCheckError
from periodic.analysis.h2 import h2_norm
from periodic.systems import DiscretePeriodicSystem

from lmi.errors import InfeasibleLMIError
from lmi.formulations.state_feedback import state_feedback_dual_lmi
from lmi.problem import LMI, SDP, Linear, Variable, trace
from lmi.design.scaling import balancing_and_signal_scaling, scale_signals, scale_states
from lmi.backends.solvers import check_solver, solve_sdp
from lmi.design.state_feedback import CERTIFICATE_RTOL, gains_from_dual_lmi

__all__ = ["ControlVarianceLMI", "control_variance_lmi", "control_variance_state_feedback", "control_covariance"]


@dataclass(frozen=True)
class ControlVarianceLMI:
    """The (X, Y, W) SDP with the control-variance variables ``U[k]``."""

    sdp: SDP
    X: tuple[Variable, ...]
    Y: tuple[Variable, ...]
    W: tuple[Variable, ...]
    U: tuple[Variable, ...]


def _check_bound(bound) -> float:
    if isinstance(bound, bool) or not isinstance(bound, (int, float, np.integer, np.floating)):
        raise InvalidArgumentError("max_control_variance", f"must be a number, got {bound!r}")
    if not (math.isfinite(bound) and bound > 0):
        raise InvalidArgumentError("max_control_variance", f"must be finite and > 0, got {bound}")
    return float(bound)


def control_variance_lmi(plant, bound: float, *, per_step: bool = False) -> ControlVarianceLMI:
    """The SDP of the module docstring (bound :math:`\\sigma^2` on the mean-square control)."""
    bound = _check_bound(bound)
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
        reference=base.sdp.reference + "; variance constraint: Boyd, El Ghaoui, Feron & Balakrishnan, LMIs in System and Control Theory, SIAM 1994",
    )
    return ControlVarianceLMI(sdp, base.X, base.Y, base.W, U)


def control_covariance(plant: DiscretePeriodicSystem, K: np.ndarray) -> np.ndarray:
    """:math:`E[u_ku_k^T] = K_k\\Sigma_kK_k^T`, shape (N, m, m), from the closed-loop Lyapunov equation."""
    Acl = plant.A + plant.B2 @ K
    Sigma = periodic_lyapunov_forward(Acl, plant.B1 @ np.swapaxes(plant.B1, 1, 2))
    return K @ Sigma @ np.swapaxes(K, 1, 2)


def control_variance_state_feedback(
    plant,
    max_control_variance: float,
    *,
    per_step: bool = False,
    solver: str = "clarabel",
    settings: dict | None = None,
    balance: bool = True,
) -> DesignResult:
    r"""H2-optimal periodic state feedback with :math:`E|u|^2` bounded (module docstring), certified.

    Parameters
    ----------
    plant : DiscretePeriodicSystem
        Generalized plant, :math:`D_{12}` of full column rank.
    max_control_variance : float
        :math:`\sigma^2`, the bound on :math:`\frac1N\sum_kE|u_k|^2` (or on every
        :math:`E|u_k|^2` with ``per_step``) under unit-intensity white noise w.
    per_step : bool
        Bound every step instead of the mean.
    solver, settings
        See :mod:`lmi.backends.solvers`.
    balance : bool
        Balanced state coordinates, unit-size signal scaling (:mod:`lmi.design.scaling`) and
        the control scaled so that the bound is 1, undone in every reported value.

    Returns
    -------
    DesignResult
        Method ``"lmi"``; ``controller["K"]``; ``objective`` the LMI's H2 bound;
        ``details["control_variance"]``: the bound, the certified mean and per-step
        :math:`E|u_k|^2`, and whether the bound is active (within 1e-3).

    Raises
    ------
    InfeasibleLMIError
        No stabilizing gain meets the bound (an unstable plant needs a minimum control
        effort).
    SelfCheckError
        The certified control variance exceeds the bound beyond the solver tolerance.
    """
    check_solver(solver)
    bound = _check_bound(max_control_variance)
    if not isinstance(plant, DiscretePeriodicSystem):
        raise InvalidArgumentError("plant", f"must be a DiscretePeriodicSystem, got {type(plant).__name__}")
    d, s, c = balancing_and_signal_scaling(plant) if balance else (np.ones(plant.n_states), 1.0, 1.0)
    # U scales like X (s^2); the control u = r u~ with r^2 = bound s^2 puts the bound at 1
    r = math.sqrt(bound) * s if balance else 1.0
    scaled = scale_signals(scale_states(plant, d), s, c, r)
    lmi = control_variance_lmi(scaled, bound * s * s / r**2, per_step=per_step)
    try:
        sol = solve_sdp(lmi.sdp, solver, settings=settings)
    except InfeasibleLMIError as exc:
        raise exc.explained(f"no stabilizing periodic state feedback with control variance <= {bound:.6g}") from None
    K = r * gains_from_dual_lmi(lmi, sol) / d[None, None, :]
    lmi_h2 = math.sqrt(max(sol.objective, 0.0)) / (s * c)
    closed = state_feedback_loop(plant, K)
    tol = CERTIFICATE_RTOL[solver]
    cert = certify(closed, lmi_h2, rtol=tol)
    per = np.trace(control_covariance(plant, K), axis1=1, axis2=2)
    worst = float(np.max(per)) if per_step else float(np.mean(per))
    if worst > bound * (1 + 2 * tol):
        raise SelfCheckError(f"certified control variance {worst:.8g} exceeds the bound {bound:.8g}")
    report = sol.report()
    report["formulation"] = lmi.sdp.name
    details = {
        "formulation": lmi.sdp.name,
        "reference": lmi.sdp.reference,
        "lmi_h2": lmi_h2,
        "lmi_bound": "upper",
        "control_variance": {
            "bound": bound,
            "per_step": bool(per_step),
            "certified_mean": float(np.mean(per)),
            "certified_per_step": [float(v) for v in per],
            "active": bool(worst >= bound * (1 - 1e-3)),
        },
        "state_scaling": [float(x) for x in d],
        "signal_scaling": {"disturbance": s, "performance": c},
    }
    return DesignResult(
        "lmi", {"K": K}, closed, float(h2_norm(plant.performance_channel())), lmi_h2, cert, report, details
    )

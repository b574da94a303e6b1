r"""H2 state feedback with a bound on the control signal's variance: solve, recover, certify.

The LMIs -- the (X, Y, W) state-feedback LMIs of De Souza & Trofino 2000 plus
:math:`[[U_k, Y_k], [Y_k^T, X_k]] \succeq 0` and a bound on :math:`\operatorname{tr}U_k`
(mean over the period or per step) -- are built by
:func:`lmi.formulations.control_variance.control_variance_lmi` (its docstring has the math).
For the mean bound the optimum is the Lagrangian solution: the Riccati gain for the cost
:math:`\|z\|^2 + \lambda|u|^2` with the multiplier :math:`\lambda \ge 0` that makes the bound
active (the test finds :math:`\lambda` by bisection on Riccati designs and compares).  For a
continuous plant designed on its sampled-data plant, u is held between samples, so the mean
over the samples is the mean over the period.

Certification: closed-loop multipliers and H2 norm as for every design, plus the
control covariance :math:`K_k\Sigma_kK_k^T` from the closed-loop periodic Lyapunov
equation :math:`\Sigma_{k+1} = A_{cl,k}\Sigma_kA_{cl,k}^T + B_{1k}B_{1k}^T`, which must
satisfy the bound.
"""

from __future__ import annotations

import math

import numpy as np

from periodic.analysis.h2 import h2_norm
from periodic.design.certificate import certify
from periodic.equations.discrete_lyapunov import periodic_lyapunov_forward
from periodic.errors import SelfCheckError
from periodic.systems import DiscretePeriodicSystem
from periodic.transforms.closed_loop import state_feedback_loop
from periodic.validation import instance

from lmi.backends.solvers import check_solver, solve_sdp
from lmi.design.result import CERTIFICATE_RTOL, ControlVarianceCertificate, LMIDesignResult
from lmi.design.scaling import balancing_and_signal_scaling, scale_signals, scale_states
from lmi.design.state_feedback import gains_from_dual_lmi
from lmi.errors import InfeasibleLMIError
from lmi.formulations.control_variance import check_variance_bound, control_variance_lmi

__all__ = [
    "control_variance_state_feedback",
    "control_covariance",
    "certify_control_variance",
]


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
) -> LMIDesignResult:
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
    LMIDesignResult
        Method ``"lmi"``; ``controller["K"]``; ``objective`` the LMI's H2 bound;
        ``control_variance`` (also ``details["control_variance"]``): the bound, the
        certified mean and per-step :math:`E|u_k|^2`, and whether the bound is active
        (within 1e-3).

    Raises
    ------
    InfeasibleLMIError
        No stabilizing gain meets the bound (an unstable plant needs a minimum control
        effort).
    SelfCheckError
        The certified control variance exceeds the bound beyond the solver tolerance.
    """
    check_solver(solver)
    bound = check_variance_bound(max_control_variance)
    instance("plant", plant, DiscretePeriodicSystem, "a DiscretePeriodicSystem")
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
    variance = certify_control_variance(plant, K, bound, per_step=per_step, rtol=tol)
    report = sol.report()
    report["formulation"] = lmi.sdp.name
    details = {
        "lmi_h2": lmi_h2,
        "lmi_bound": "upper",
        "state_scaling": [float(x) for x in d],
        "signal_scaling": {"disturbance": s, "performance": c},
    }
    return LMIDesignResult(
        "lmi", {"K": K}, closed, float(h2_norm(plant.performance_channel())), lmi_h2, cert, report, details,
        formulation=lmi.sdp.name, reference=lmi.sdp.reference, control_variance=variance,
    )


def certify_control_variance(
    plant: DiscretePeriodicSystem, K: np.ndarray, bound: float, *, per_step: bool = False, rtol: float = 1e-4
) -> ControlVarianceCertificate:
    r"""The certified control variance of ``u = K x`` (:func:`control_covariance`) against a bound.

    Raises
    ------
    SelfCheckError
        The bounded quantity (the mean of :math:`E|u_k|^2`, or its largest step with
        ``per_step``) exceeds ``bound (1 + 2 rtol)``.
    """
    per = np.trace(control_covariance(plant, K), axis1=1, axis2=2)
    worst = float(np.max(per)) if per_step else float(np.mean(per))
    if worst > bound * (1 + 2 * rtol):
        raise SelfCheckError(f"certified control variance {worst:.8g} exceeds the bound {bound:.8g}")
    return ControlVarianceCertificate(
        bound=bound,
        per_step=bool(per_step),
        certified_mean=float(np.mean(per)),
        certified_per_step=tuple(float(v) for v in per),
        active=bool(worst >= bound * (1 - 1e-3)),
    )

r"""H2 dynamic output feedback by LMIs: solve, recover the controller, back off, certify.

The LMIs are the periodic Scherer--Gahinet change of variables
(:func:`lmi.formulations.output_feedback.output_feedback_lmi`; Scherer, Gahinet & Chilali
1997; Masubuchi, Ohara & Suda 1998), whose optimum equals the two-Riccati
(current-estimator) compensator of :func:`periodic.design.h2_feedback.h2_output_feedback`.

Recovery.  :math:`N_kM_k^T = I - Y_kX_k`, nonsingular because :math:`\mathcal P_k \succ 0`.
At the optimum :math:`X_k - Y_k^{-1}` is nearly singular and :math:`\operatorname{cond}(I -
Y_kX_k)` reaches 1e7..1e9, so (i) the factorization is *balanced*, :math:`I - Y_kX_k =
U\Sigma V^T`, :math:`N_k = U\Sigma^{1/2}`, :math:`M_k = V\Sigma^{1/2}` (each factor gets the
square root of the condition number), and (ii) when a factor is still worse than
``max_condition``, a **back-off** SDP is solved
(:func:`lmi.formulations.output_feedback.output_feedback_backoff_sdp`): the same LMIs with
:math:`\sum_k\operatorname{tr}W_k \le (1+\delta)\gamma^\star` (δ = ``backoff``, relative,
on the squared H2 norm), maximizing a margin t with :math:`X_k - tI \succeq Y_k^{-1}`
(i.e. :math:`[[X_k - tI, I], [I, Y_k]] \succeq 0`).  Both condition numbers are reported.
The Riccati pair remains the default engine for this design; the LMI is the cross-check
and the entry point for robust or multi-objective variants.

Certificate: the closed loop of the recovered controller with the given plant (its
:math:`D_{22}` restored by the loop transformation) must be stable with an H2 norm between
the LMI optimum and the back-off bound, up to the solver tolerance.
"""

from __future__ import annotations

import math

import numpy as np

from periodic.analysis.h2 import h2_norm
from periodic.design.certificate import Certificate, certify
from periodic.errors import SelfCheckError
from periodic.systems import DiscretePeriodicSystem
from periodic.transforms.closed_loop import dynamic_output_feedback_loop
from periodic.validation import nonnegative_number

from lmi.backends.solvers import SDPSolution, check_solver, solve_sdp
from lmi.design.result import CERTIFICATE_RTOL, LMIDesignResult
from lmi.design.scaling import balancing_scaling, scale_states
from lmi.errors import InfeasibleLMIError
from lmi.formulations.output_feedback import (
    OutputFeedbackLMI,
    check_output_feedback_plant,
    output_feedback_backoff_sdp,
    output_feedback_lmi,
)

__all__ = [
    "lmi_output_feedback",
    "recover_controller",
    "with_d22",
    "certify_output_feedback",
]


def recover_controller(p: DiscretePeriodicSystem, lmi: OutputFeedbackLMI, sol) -> tuple[dict, np.ndarray]:
    r"""Controller matrices from an LMI solution, and the condition numbers of :math:`I - Y_kX_k`.

    :math:`N_kM_k^T = I - Y_kX_k = U\Sigma V^T` is factored in balance,
    :math:`N_k = U\Sigma^{1/2}`, :math:`M_k = V\Sigma^{1/2}`, and the change of variables
    of :mod:`lmi.formulations.output_feedback` is inverted step by step.  Returns
    ``({"Ac", "Bc", "Cc", "Dc"}, cond)`` with ``cond[k]`` = cond(:math:`I - Y_kX_k`) (each
    factor has its square root).
    """
    N, n = p.period, p.n_states
    X = [sol[v] for v in lmi.X]
    Y = [sol[v] for v in lmi.Y]
    Nf, Mf, conds = [], [], []
    for k in range(N):
        U, s, Vt = np.linalg.svd(np.eye(n) - Y[k] @ X[k])
        Nf.append(U * np.sqrt(s))
        Mf.append(Vt.T * np.sqrt(s))
        conds.append(float(s[0] / s[-1]) if s[-1] > 0 else math.inf)
    Ac, Bc, Cc, Dc = [], [], [], []
    for k in range(N):
        kp = (k + 1) % N
        Dk = sol[lmi.Dh[k]]
        Ck = np.linalg.solve(Mf[k], (sol[lmi.Ch[k]] - Dk @ p.C2[k] @ X[k]).T).T
        Bk = np.linalg.solve(Nf[kp], sol[lmi.Bh[k]] - Y[kp] @ p.B2[k] @ Dk)
        rest = (
            sol[lmi.Ah[k]]
            - Nf[kp] @ Bk @ p.C2[k] @ X[k]
            - Y[kp] @ p.B2[k] @ Ck @ Mf[k].T
            - Y[kp] @ (p.A[k] + p.B2[k] @ Dk @ p.C2[k]) @ X[k]
        )
        Ak = np.linalg.solve(Nf[kp], np.linalg.solve(Mf[k], rest.T).T)
        Ac.append(Ak)
        Bc.append(Bk)
        Cc.append(Ck)
        Dc.append(Dk)
    return {"Ac": np.stack(Ac), "Bc": np.stack(Bc), "Cc": np.stack(Cc), "Dc": np.stack(Dc)}, np.array(conds)


def with_d22(plant: DiscretePeriodicSystem, c: dict) -> dict:
    """Controller for the plant with D22 from the one designed for D22 = 0 (T = I + Dc D22)."""
    if not np.any(plant.D22):
        return c
    Ac, Bc, Cc, Dc = c["Ac"], c["Bc"], c["Cc"], c["Dc"]
    T = np.eye(plant.ncon) + Dc @ plant.D22
    TiC = np.linalg.solve(T, Cc)
    TiD = np.linalg.solve(T, Dc)
    return {"Ac": Ac - Bc @ plant.D22 @ TiC, "Bc": Bc - Bc @ plant.D22 @ TiD, "Cc": TiC, "Dc": TiD}


def lmi_output_feedback(
    plant,
    *,
    solver: str = "clarabel",
    settings: dict | None = None,
    backoff: float = 1e-6,
    max_condition: float = 1e6,
    balance: bool = True,
) -> LMIDesignResult:
    r"""Periodic H2 dynamic output feedback from the Scherer--Gahinet LMIs, certified.

    Parameters
    ----------
    plant : DiscretePeriodicSystem
        Generalized plant; :math:`D_{12}` full column rank, :math:`D_{21}` full row rank.
    solver, settings
        See :mod:`lmi.backends.solvers`.
    backoff : float
        δ of the back-off SDP (module docstring); 0 disables it.
    max_condition : float
        Back off when :math:`\max_k\operatorname{cond}(N_k)` or
        :math:`\operatorname{cond}(M_k)` (balanced factors) exceeds this.
    balance : bool
        Solve in balanced state coordinates (:mod:`lmi.design.scaling`; the controller's input and
        output are y and u, so it applies to the given plant unchanged).

    Returns
    -------
    LMIDesignResult
        Method ``"dof-lmi"``; ``controller`` holds ``Ac, Bc, Cc, Dc``; ``objective`` is the
        LMI optimum :math:`\sqrt{\gamma^\star}`; ``details`` has the factor condition numbers
        before and after the back-off and the back-off bound.
    """
    check_solver(solver)
    p = check_output_feedback_plant(plant)
    backoff = nonnegative_number("backoff", backoff)
    d = balancing_scaling(p) if balance else np.ones(p.n_states)
    ps = scale_states(p, d)
    design_plant = DiscretePeriodicSystem(
        ps.A, ps.B, ps.C, np.block([[ps.D11, ps.D12], [ps.D21, np.zeros_like(ps.D22)]]), ncon=ps.ncon, nmeas=ps.nmeas
    )
    lmi = output_feedback_lmi(design_plant)
    try:
        sol = solve_sdp(lmi.sdp, solver, settings=settings)
    except InfeasibleLMIError as exc:
        raise exc.explained("no stabilizing dynamic output feedback") from None
    gamma = sol.objective
    controller, conds = recover_controller(design_plant, lmi, sol)
    conds_first, final_sol, bound = conds, sol, gamma
    if backoff > 0 and np.sqrt(np.max(conds)) > max_condition:
        final_sol = _back_off(lmi, sol, backoff, solver, settings)
        controller, conds = recover_controller(design_plant, lmi, final_sol)
        bound = (1 + backoff) * gamma
    controller = with_d22(ps, controller)
    # the controller sees y and drives u: independent of the state coordinates
    closed = dynamic_output_feedback_loop(p, **controller)
    cert = certify_output_feedback(closed, gamma, bound, rtol=CERTIFICATE_RTOL[solver])
    report = final_sol.report()
    report["formulation"] = lmi.sdp.name
    lmi_h2 = math.sqrt(max(gamma, 0.0))
    details = {
        "lmi_h2": lmi_h2,
        "backoff_h2_bound": math.sqrt(max(bound, 0.0)),
        "factor_condition_first_solve": float(np.sqrt(np.max(conds_first))),
        "factor_condition": float(np.sqrt(np.max(conds))),
        "backed_off": final_sol is not sol,
        "state_scaling": [float(x) for x in d],
    }
    return LMIDesignResult(
        "dof-lmi", controller, closed, float(h2_norm(p.performance_channel())), lmi_h2, cert, report, details,
        formulation=lmi.sdp.name, reference=lmi.sdp.reference,
    )


def _back_off(lmi: OutputFeedbackLMI, sol: SDPSolution, backoff: float, solver: str, settings) -> SDPSolution:
    """Solve the back-off SDP at the optimum ``sol`` (margin capped by the largest eigenvalue of X)."""
    cap = max(float(np.max(np.linalg.eigvalsh(sol[x]))) for x in lmi.X)
    sdp, _ = output_feedback_backoff_sdp(lmi, sol.objective, backoff, cap)
    return solve_sdp(sdp, solver, settings=settings)


def certify_output_feedback(closed, optimum: float, bound: float, *, rtol: float) -> Certificate:
    r"""Certify a dynamic output-feedback loop against the LMI optimum and the back-off bound.

    Parameters
    ----------
    closed : DiscretePeriodicSystem
        The w -> z closed loop.
    optimum, bound : float
        :math:`\gamma^\star` and the back-off bound :math:`(1+\delta)\gamma^\star` (equal
        when there was no back-off), squared H2 norms.
    rtol : float
        Solver tolerance (relative, on H2 norms).

    Raises
    ------
    NotStabilizingError
        The closed loop is unstable.
    SelfCheckError
        The certified H2 norm is outside :math:`[\sqrt{\gamma^\star}, \sqrt{\text{bound}}]`
        beyond ``rtol``.
    """
    cert = certify(closed)
    lmi_h2 = math.sqrt(max(optimum, 0.0))
    upper = math.sqrt(max(bound, 0.0))
    if cert.h2 > upper * (1 + rtol) or cert.h2 < lmi_h2 * (1 - rtol):
        raise SelfCheckError(
            f"certified H2 norm {cert.h2:.10g} of the recovered controller is not within the LMI bounds "
            f"[{lmi_h2:.10g}, {upper:.10g}] (tolerance {rtol:g})"
        )
    return cert

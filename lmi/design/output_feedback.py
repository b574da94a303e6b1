r"""H2 dynamic output feedback by LMIs: the periodic Scherer--Gahinet change of variables.

Full-order periodic controller :math:`\xi_{k+1} = A_{c,k}\xi_k + B_{c,k}y_k`,
:math:`u_k = C_{c,k}\xi_k + D_{c,k}y_k` for the discrete generalized plant (DESIGN.md
partition, :math:`D_{22}` handled by the loop transformation at the end).  Following
Scherer, Gahinet & Chilali (IEEE TAC 42(7), 1997) and Masubuchi, Ohara & Suda (IJRNC 8,
1998), in the periodic form checked in ``shared/notes/lmi-formulations.md`` §1d: partition
the closed-loop Lyapunov matrix :math:`\mathbf P_k = [[Y_k, N_k], [N_k^T, \star]]`,
:math:`\mathbf P_k^{-1} = [[X_k, M_k], [M_k^T, \star]]`, and take the congruence
:math:`\Pi_k = [[X_k, I], [M_k^T, 0]]` -- **left factor at k+1, right factor at k**:

.. math::

    \hat A_k = N_{k^+}A_{c,k}M_k^T + N_{k^+}B_{c,k}C_{2k}X_k + Y_{k^+}B_{2k}C_{c,k}M_k^T
             + Y_{k^+}(A_k + B_{2k}D_{c,k}C_{2k})X_k,

    \hat B_k = N_{k^+}B_{c,k} + Y_{k^+}B_{2k}D_{c,k},\quad
    \hat C_k = C_{c,k}M_k^T + D_{c,k}C_{2k}X_k,\quad \hat D_k = D_{c,k},

.. math::

    \mathcal P_k = \begin{bmatrix}X_k & I\\ I & Y_k\end{bmatrix},\
    \mathcal A_k = \begin{bmatrix}A_kX_k + B_{2k}\hat C_k & A_k + B_{2k}\hat D_kC_{2k}\\
    \hat A_k & Y_{k^+}A_k + \hat B_kC_{2k}\end{bmatrix},\
    \mathcal B_k = \begin{bmatrix}B_{1k} + B_{2k}\hat D_kD_{21k}\\
    Y_{k^+}B_{1k} + \hat B_kD_{21k}\end{bmatrix},

    \mathcal C_k = [C_{1k}X_k + D_{12k}\hat C_k\ \ C_{1k} + D_{12k}\hat D_kC_{2k}],\quad
    \mathcal D_k = D_{11k} + D_{12k}\hat D_kD_{21k},

.. math::

    \min\sum_k\operatorname{tr}W_k\ \text{ s.t. }\
    \begin{bmatrix}\mathcal P_k & \mathcal A_k^T & \mathcal C_k^T\\ \mathcal A_k &
    \mathcal P_{k^+} & 0\\ \mathcal C_k & 0 & I\end{bmatrix}\succeq 0,\quad
    \begin{bmatrix}W_k & \mathcal B_k^T & \mathcal D_k^T\\ \mathcal B_k & \mathcal P_{k^+}
    & 0\\ \mathcal D_k & 0 & I\end{bmatrix}\succeq 0,

the observability-form conditions :math:`\mathbf P_k \succeq A_{cl}^T\mathbf P_{k^+}A_{cl} +
C_{cl}^TC_{cl}`, :math:`W_k \succeq B_{cl}^T\mathbf P_{k^+}B_{cl} + D_{cl}^TD_{cl}` after the
congruence :math:`\operatorname{diag}(\Pi_k, \Pi_{k^+}, I)`.  The optimum equals the
two-Riccati (current-estimator) compensator of :func:`periodic.design.h2_feedback.h2_output_feedback`.

Recovery.  :math:`N_kM_k^T = I - Y_kX_k`, nonsingular because :math:`\mathcal P_k \succ 0`.
At the optimum :math:`X_k - Y_k^{-1}` is nearly singular and :math:`\operatorname{cond}(I -
Y_kX_k)` reaches 1e7..1e9, so (i) the factorization is *balanced*, :math:`I - Y_kX_k =
U\Sigma V^T`, :math:`N_k = U\Sigma^{1/2}`, :math:`M_k = V\Sigma^{1/2}` (each factor gets the
square root of the condition number), and (ii) when a factor is still worse than
``max_condition``, a **back-off** SDP is solved: the same LMIs with
:math:`\sum_k\operatorname{tr}W_k \le (1+\delta)\gamma^\star` (δ = ``backoff``, relative,
on the squared H2 norm), maximizing a margin t with :math:`X_k - tI \succeq Y_k^{-1}`
(i.e. :math:`[[X_k - tI, I], [I, Y_k]] \succeq 0`).  Both condition numbers are reported.
The Riccati pair remains the default engine for this design; the LMI is the cross-check
and the entry point for robust or multi-objective variants.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from periodic.transforms.closed_loop import dynamic_output_feedback_loop
from periodic.design.certificate import DesignResult, certify
from periodic.errors import InvalidArgumentError, SelfCheckError
from periodic.analysis.h2 import h2_norm
from periodic.systems import DiscretePeriodicSystem

from lmi.errors import InfeasibleLMIError
from lmi.problem import LMI, SDP, Linear, Variable, trace
from lmi.design.scaling import balancing_scaling, scale_states
from lmi.backends.solvers import check_solver, solve_sdp
from lmi.design.state_feedback import CERTIFICATE_RTOL

__all__ = ["OutputFeedbackLMI", "output_feedback_lmi", "lmi_output_feedback"]


@dataclass(frozen=True)
class OutputFeedbackLMI:
    """The Scherer--Gahinet SDP and its unknowns (per step k)."""

    sdp: SDP
    X: tuple[Variable, ...]
    Y: tuple[Variable, ...]
    Ah: tuple[Variable, ...]
    Bh: tuple[Variable, ...]
    Ch: tuple[Variable, ...]
    Dh: tuple[Variable, ...]
    W: tuple[Variable, ...]


def _check_plant(plant) -> DiscretePeriodicSystem:
    if not isinstance(plant, DiscretePeriodicSystem):
        raise InvalidArgumentError("plant", f"must be a DiscretePeriodicSystem, got {type(plant).__name__}")
    if plant.ncon == 0 or plant.nmeas == 0:
        raise InvalidArgumentError("plant", "dynamic output feedback needs controls (ncon) and measurements (nmeas)")
    R = np.swapaxes(plant.D12, 1, 2) @ plant.D12
    if np.min(np.linalg.eigvalsh(R)) <= 1e-12 * max(1.0, float(np.abs(R).max())):
        raise InvalidArgumentError("D12", "must have full column rank at every k")
    V = plant.D21 @ np.swapaxes(plant.D21, 1, 2)
    if np.min(np.linalg.eigvalsh(V)) <= 1e-12 * max(1.0, float(np.abs(V).max())):
        raise InvalidArgumentError("D21", "must have full row rank at every k (noise on every measurement)")
    return plant


def output_feedback_lmi(plant) -> OutputFeedbackLMI:
    """Build the periodic Scherer--Gahinet H2 SDP of the module docstring (uses D22 = 0)."""
    p = _check_plant(plant)
    N, n, m, py, mw = p.period, p.n_states, p.ncon, p.nmeas, p.n_disturbances
    A, B1, B2, C1, C2 = p.A, p.B1, p.B2, p.C1, p.C2
    D11, D12, D21 = p.D11, p.D12, p.D21
    I = np.eye(n)
    X = tuple(Variable.sym(f"X[{k}]", n) for k in range(N))
    Y = tuple(Variable.sym(f"Y[{k}]", n) for k in range(N))
    Ah = tuple(Variable.full(f"Ahat[{k}]", n, n) for k in range(N))
    Bh = tuple(Variable.full(f"Bhat[{k}]", n, py) for k in range(N))
    Ch = tuple(Variable.full(f"Chat[{k}]", m, n) for k in range(N))
    Dh = tuple(Variable.full(f"Dhat[{k}]", m, py) for k in range(N))
    W = tuple(Variable.sym(f"W[{k}]", mw) for k in range(N))
    lmis = []
    for k in range(N):
        kp = (k + 1) % N
        A11 = A[k] @ X[k] + B2[k] @ Ch[k]
        A12 = A[k] + B2[k] @ Dh[k] @ C2[k]
        A21 = 1.0 * Ah[k]
        A22 = Y[kp] @ A[k] + Bh[k] @ C2[k]
        c1 = C1[k] @ X[k] + D12[k] @ Ch[k]
        c2 = C1[k] + D12[k] @ Dh[k] @ C2[k]
        pz = C1.shape[1]
        lmis.append(
            LMI.from_blocks(
                f"dynamics[{k}]",
                [
                    [X[k], I, A11.T, A21.T, c1.T],
                    [None, Y[k], A12.T, A22.T, c2.T],
                    [None, None, X[kp], I, 0],
                    [None, None, None, Y[kp], 0],
                    [None, None, None, None, np.eye(pz)],
                ],
            )
        )
        b1 = B1[k] + B2[k] @ Dh[k] @ D21[k]
        b2 = Y[kp] @ B1[k] + Bh[k] @ D21[k]
        dd = D11[k] + D12[k] @ Dh[k] @ D21[k]
        lmis.append(
            LMI.from_blocks(
                f"cost[{k}]",
                [
                    [W[k], b1.T, b2.T, dd.T],
                    [None, X[kp], I, 0],
                    [None, None, Y[kp], 0],
                    [None, None, None, np.eye(pz)],
                ],
            )
        )
    objective = sum((trace(w) for w in W), Linear())
    ref = (
        "Scherer, Gahinet & Chilali, IEEE TAC 42(7), 1997; Masubuchi, Ohara & Suda, IJRNC 8, 1998; "
        "periodic index placement of shared/notes/lmi-formulations.md §1d"
    )
    sdp = SDP("periodic H2 dynamic output feedback (Scherer-Gahinet change of variables)", objective, tuple(lmis), reference=ref)
    return OutputFeedbackLMI(sdp, X, Y, Ah, Bh, Ch, Dh, W)


def _recover(p: DiscretePeriodicSystem, lmi: OutputFeedbackLMI, sol) -> tuple[dict, np.ndarray]:
    """Controller matrices from the LMI solution (balanced N, M); condition numbers."""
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


def _with_d22(plant: DiscretePeriodicSystem, c: dict) -> dict:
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
) -> DesignResult:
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
    DesignResult
        Method ``"dof-lmi"``; ``controller`` holds ``Ac, Bc, Cc, Dc``; ``objective`` is the
        LMI optimum :math:`\sqrt{\gamma^\star}`; ``details`` has the factor condition numbers
        before and after the back-off and the back-off bound.
    """
    check_solver(solver)
    p = _check_plant(plant)
    if not (backoff >= 0 and math.isfinite(backoff)):
        raise InvalidArgumentError("backoff", f"must be a nonnegative number, got {backoff!r}")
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
    controller, conds = _recover(design_plant, lmi, sol)
    conds_first = conds
    final_sol = sol
    bound = gamma
    if backoff > 0 and np.sqrt(np.max(conds)) > max_condition:
        n, N = p.n_states, p.period
        t = Variable.sym("margin", 1)
        scale = max(float(np.max(np.linalg.eigvalsh(sol[x]))) for x in lmi.X)
        tI = _scaled_identity(t, n)
        extra = [LMI.from_blocks(f"margin[{k}]", [[lmi.X[k] - tI, np.eye(n)], [None, lmi.Y[k]]]) for k in range(N)]
        cost = (1 + backoff) * gamma - sum((trace(w) for w in lmi.W), Linear())
        sdp2 = SDP(
            "back-off: maximize the margin of X - Y^-1 at (1 + backoff) times the optimal cost",
            -trace(t),
            lmi.sdp.lmis + tuple(extra),
            inequalities=(cost, scale - trace(t)),
            reference=lmi.sdp.reference,
        )
        final_sol = solve_sdp(sdp2, solver, settings=settings)
        controller, conds = _recover(design_plant, lmi, final_sol)
        bound = (1 + backoff) * gamma
    controller = _with_d22(ps, controller)
    # the controller sees y and drives u: independent of the state coordinates
    closed = dynamic_output_feedback_loop(p, **controller)
    cert = certify(closed)
    tol = CERTIFICATE_RTOL[solver]
    lmi_h2 = math.sqrt(max(gamma, 0.0))
    if cert.h2 > math.sqrt(max(bound, 0.0)) * (1 + tol) or cert.h2 < lmi_h2 * (1 - tol):
        raise SelfCheckError(
            f"certified H2 norm {cert.h2:.10g} of the recovered controller is not within the LMI bounds "
            f"[{lmi_h2:.10g}, {math.sqrt(max(bound, 0.0)):.10g}] (tolerance {tol:g})"
        )
    report = final_sol.report()
    report["formulation"] = lmi.sdp.name
    details = {
        "formulation": lmi.sdp.name,
        "reference": lmi.sdp.reference,
        "lmi_h2": lmi_h2,
        "backoff_h2_bound": math.sqrt(max(bound, 0.0)),
        "factor_condition_first_solve": float(np.sqrt(np.max(conds_first))),
        "factor_condition": float(np.sqrt(np.max(conds))),
        "backed_off": final_sol is not sol,
        "state_scaling": [float(x) for x in d],
    }
    return DesignResult(
        "dof-lmi", controller, closed, float(h2_norm(p.performance_channel())), lmi_h2, cert, report, details
    )


def _scaled_identity(t: Variable, n: int):
    """The affine expression :math:`tI_n` of a 1 x 1 variable t (n rank-one terms)."""
    E = np.eye(n)
    return sum((E[:, i : i + 1] @ t @ E[i : i + 1, :] for i in range(n)), np.zeros((n, n)))

r"""H2 state-feedback design by LMIs: choose the formulation, solve, recover the gain, certify.

Formulations of :mod:`lmi.formulations.state_feedback`:

* ``form="auto"`` (default): the Riccati-inequality LMI on the partition of the period that
  :func:`lmi.design.selection.choose_state_feedback_formulation` picks from the problem
  sizes and the conditioning of the segment products -- the fastest form whose accuracy
  meets the solver's (e.g. 3 lifted segments at (N, n, m) = (28, 44, 1): 106 s, where 4
  segments took 137 s and the cyclic form over 900 s, ``benchmarks/lmi.py``).  The choice and why are in ``solver["formulation"]``.
* ``form="riccati"``: the periodic Riccati inequality on ``segments`` segments
  (default N = cyclic, 1 = lifted).  The optimal :math:`P_{k_s}` is the stabilizing Riccati
  solution at the segment boundaries; inside a segment the LMI's implied
  :math:`P_k = \mathcal R_k(P_{k+1})` (the maximal ones) follow by the backward recursion,
  and the gain is the null direction of the optimal LMI,

  .. math::

      K_k = -(R_k + B_{2k}^TP_{k+1}B_{2k})^{-1}(B_{2k}^TP_{k+1}A_k + S_k^T)
      \quad\Longleftrightarrow\quad
      \mathcal F_k(P)\begin{bmatrix}I\\K_k\end{bmatrix} = 0,

  with :math:`\mathcal F_k(P) = T_k^TP_{k+1}T_k - E^TP_kE + F_k^TF_k` the one-step block
  (the Riccati residual vanishes there).  The gain is a smooth function of P and the
  closed-loop cost is stationary in K, so the certified cost is second-order accurate in
  the solver error.
* ``form="dual"``: the (X, Y, W) LMIs of De Souza & Trofino, :math:`K_k = Y_kX_k^{-1}`.

Both are solved in balanced state coordinates (:mod:`lmi.design.scaling`) and mapped back.
With ``solver="auto"`` (the default) the interior-point path is chosen with the partition:
:func:`lmi.design.selection.choose_state_feedback_path` picks the partition for Clarabel and
for the structured path (:mod:`lmi.backends.structured`) and keeps the pair of smaller
modelled time (for an explicit form, :func:`lmi.design.selection.choose_solver`); the
choice and why are in ``solver["path"]`` and ``details["solver_choice"]``.
Every result is certified (:func:`periodic.design.certificate.certify`: closed-loop multipliers by
periodic Schur, H2 from both periodic Lyapunov equations) against the LMI bound, and
carries both the bound (``objective``) and the certified value.
"""

from __future__ import annotations

import numpy as np

from periodic.analysis.h2 import h2_norm
from periodic.design.certificate import certify
from periodic.errors import InvalidArgumentError
from periodic.transforms.closed_loop import state_feedback_loop

from lmi.backends.solvers import SDPSolution, check_solver, solve_sdp
from lmi.design.result import CERTIFICATE_RTOL, LMIDesignResult
from lmi.design.scaling import balancing_scaling, scale_states
from lmi.design.selection import (
    FormulationChoice,
    SolverChoice,
    choose_solver,
    choose_state_feedback_formulation,
    choose_state_feedback_path,
)
from lmi.errors import InfeasibleLMIError
from lmi.formulations.state_feedback import (
    StateFeedbackDualLMI,
    StateFeedbackRiccatiLMI,
    check_synthesis_plant,
    state_feedback_dual_lmi,
    state_feedback_riccati_lmi,
)

__all__ = ["FORMS", "gains_from_dual_lmi", "gains_from_riccati_lmi", "lmi_state_feedback"]

#: The values of ``form``.
FORMS = ("auto", "riccati", "dual")


def gains_from_dual_lmi(lmi: StateFeedbackDualLMI, sol: SDPSolution) -> np.ndarray:
    """:math:`K_k = Y_kX_k^{-1}` (via a symmetric solve), shape (N, m, n)."""
    return np.stack([np.linalg.solve(sol[X], sol[Y].T).T for X, Y in zip(lmi.X, lmi.Y)])


def gains_from_riccati_lmi(plant, lmi: StateFeedbackRiccatiLMI, sol: SDPSolution) -> tuple[np.ndarray, np.ndarray]:
    """Gains and the implied :math:`P_k` (N, n, n) from the boundary solutions :math:`P_{k_s}`."""
    A, B, C, D = plant.A, plant.B2, plant.C1, plant.D12
    N, n, m = plant.period, plant.n_states, plant.ncon
    P = np.zeros((N, n, n))
    K = np.zeros((N, m, n))
    bounds = lmi.boundaries
    S = len(bounds) - 1
    for s in range(S):
        a, b = bounds[s], bounds[s + 1]
        Pn = sol[lmi.P[(s + 1) % S]]
        for k in range(b - 1, a - 1, -1):
            G = B[k].T @ Pn @ A[k] + D[k].T @ C[k]
            H = D[k].T @ D[k] + B[k].T @ Pn @ B[k]
            K[k] = -np.linalg.solve(0.5 * (H + H.T), G)
            Acl, Ccl = A[k] + B[k] @ K[k], C[k] + D[k] @ K[k]
            Pk = Acl.T @ Pn @ Acl + Ccl.T @ Ccl
            P[k] = 0.5 * (Pk + Pk.T)
            Pn = P[k]
    return K, P


def lmi_state_feedback(
    plant,
    *,
    form: str = "auto",
    segments: int | None = None,
    solver: str = "auto",
    settings: dict | None = None,
    balance: bool = True,
    method: str = "lmi",
) -> LMIDesignResult:
    r"""Periodic H2-optimal state feedback ``u = K x`` from an LMI, certified.

    Parameters
    ----------
    plant : DiscretePeriodicSystem
        Generalized plant (``ncon`` controls; measurements are ignored), :math:`D_{12}`
        of full column rank.
    form : {"auto", "riccati", "dual"}
        Formulation (module docstring).  ``"auto"`` with ``segments`` given is
        ``"riccati"`` on those segments.
    segments : int, optional
        For ``form="riccati"``: number of lifted segments, 1..N (default N, cyclic).
    solver : str
        ``"auto"`` (module docstring) or a name of :mod:`lmi.backends.solvers`.
    settings : dict, optional
        Solver settings (for ``"auto"``: of the one chosen).
    balance : bool
        Solve in balanced state coordinates (:mod:`lmi.design.scaling`); the gain is mapped back
        and certified on the given plant.
    method : str
        Name recorded in the result (``"lmi"``, ``"lmi-lifted"``).

    Returns
    -------
    LMIDesignResult
        ``controller["K"]`` (N, m, n); ``objective`` = the LMI's H2 value (upper bound for
        ``"dual"``, lower bound for ``"riccati"``); ``certificate`` from the closed loop;
        ``formulation`` (= ``solver["formulation"]``) what was solved -- for ``"auto"``
        the choice and why, with ``formulation_choice`` the
        :class:`~lmi.design.selection.FormulationChoice` itself.

    Raises
    ------
    InvalidArgumentError
        Bad plant (no controls, rank-deficient :math:`D_{12}`), form, segments or solver.
    InfeasibleLMIError
        The LMI (or its dual) is infeasible: the plant is not stabilizable.
    NotStabilizingError, SelfCheckError
        The certificate rejects the recovered gain.
    ProblemTooLargeError
        The solve would not fit in memory (``levers`` names ``segments``).
    """
    if solver != "auto":
        check_solver(solver)
    if form not in FORMS:
        raise InvalidArgumentError("form", f"must be one of {FORMS}, got {form!r}")
    if form == "dual" and segments is not None:
        raise InvalidArgumentError("segments", "applies to form='riccati' only")
    check_synthesis_plant(plant)
    d = balancing_scaling(plant) if balance else np.ones(plant.n_states)
    scaled = scale_states(plant, d)
    choice, path = None, None
    if form == "auto" and segments is None:
        if solver == "auto":
            choice, path = choose_state_feedback_path(scaled)
            solver = path.solver
        else:
            choice = choose_state_feedback_formulation(scaled, solver=solver)
        segments = choice.segments
    if form == "dual":
        lmi = state_feedback_dual_lmi(scaled)
    else:
        lmi = state_feedback_riccati_lmi(scaled, segments=segments)
    if solver == "auto":
        path = choose_solver(lmi.sdp)
        solver = path.solver
    try:
        sol = solve_sdp(lmi.sdp, solver, settings=settings)
    except InfeasibleLMIError as exc:
        raise exc.explained("no stabilizing periodic state feedback") from None
    return _certified_result(plant, scaled, lmi, sol, d, solver=solver, method=method, choice=choice, path=path)


def _certified_result(plant, scaled, lmi, sol: SDPSolution, d: np.ndarray, *, solver: str, method: str,
                      choice: FormulationChoice | None, path: SolverChoice | None = None) -> LMIDesignResult:
    """Recover the gain (LMI posed on ``scaled`` = ``plant`` in the coordinates ``x = diag(d) x~``),
    certify it on ``plant`` against the LMI value, and report."""
    bound = lmi.h2_bound(sol.values, sol.objective)
    Dinv = 1.0 / d
    if isinstance(lmi, StateFeedbackDualLMI):
        K = gains_from_dual_lmi(lmi, sol) * Dinv[None, None, :]
        extra = {"X": np.stack([sol[X] for X in lmi.X]) * d[None, :, None] * d[None, None, :]}
        side = "upper"
    else:
        Ks, Ps = gains_from_riccati_lmi(scaled, lmi, sol)
        K = Ks * Dinv[None, None, :]
        extra = {"P": Ps * Dinv[None, :, None] * Dinv[None, None, :]}
        side = "lower"
    closed = state_feedback_loop(plant, K)
    cert = certify(closed, bound, rtol=CERTIFICATE_RTOL[solver])
    formulation = lmi.sdp.name if choice is None else choice.description
    solver_report = sol.report()
    solver_report["formulation"] = formulation
    if path is not None:
        solver_report["path"] = path.to_dict()
    details = {
        "lmi_h2": bound,
        "lmi_bound": side,
        "certified_h2": cert.h2,
        "state_scaling": [float(x) for x in d],
        "solver_choice": path.to_dict() if path is not None else {"solver": solver, "reason": "given"},
    }
    if isinstance(lmi, StateFeedbackRiccatiLMI):
        details["segment_boundaries"] = list(lmi.boundaries)
    return LMIDesignResult(
        method, {"K": K, **extra}, closed, float(h2_norm(plant.performance_channel())), bound, cert, solver_report,
        details, formulation=formulation, reference=lmi.sdp.reference, formulation_choice=choice,
    )

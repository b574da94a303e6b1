r"""Static periodic (or constant) output feedback ``u = F y`` by convex--concave iterations.

The H2 problem in F is non-convex (a BMI).  The method is the sequential convex (inner)
approximation of Dinh, Gumussoy, Michiels & Diehl (IEEE TAC 57(6), 2012) / de Oliveira,
Camino & Skelton (CDC 2000) applied to the cone-complementarity blocks of El Ghaoui,
Oustry & Ait Rami (IEEE TAC 42(8), 1997).  With the loop gain :math:`\bar F` of the
:math:`D_{22}`-free plant, :math:`A_{cl} = A + B_2\bar FC_2`,
:math:`B_{cl} = B_1 + B_2\bar FD_{21}`, :math:`C_{cl} = C_1 + D_{12}\bar FC_2`,
:math:`D_{cl} = D_{11} + D_{12}\bar FD_{21}` (all affine in :math:`\bar F`):

.. math::

    \min\sum_k\operatorname{tr}W_k\ \text{ s.t. }
    \begin{bmatrix}P_k & A_{cl,k}^T & C_{cl,k}^T\\ A_{cl,k} & Q_{k^+} & 0\\ C_{cl,k} & 0 & I
    \end{bmatrix}\succeq 0,\
    \begin{bmatrix}W_k & B_{cl,k}^T & D_{cl,k}^T\\ B_{cl,k} & Q_{k^+} & 0\\ D_{cl,k} & 0 & I
    \end{bmatrix}\succeq 0,\
    Q_k \preceq 2\bar P_k^{-1} - \bar P_k^{-1}P_k\bar P_k^{-1} .

The last constraint is the linearization at :math:`\bar P_k` of the concave requirement
:math:`Q_k \preceq P_k^{-1}`; since :math:`P^{-1}` is matrix convex its tangent is a global
under-estimator, so every feasible point has :math:`Q_k^{-1} \succeq P_k`.  As posed, the
inverse is never formed: with :math:`\tilde Q_k = \bar P_kQ_k\bar P_k` and the congruence
:math:`\operatorname{diag}(I, \bar P_{k^+}, I)` the three LMIs read
:math:`[[P_k, A_{cl,k}^T\bar P_{k^+}, C_{cl,k}^T], [\star, \tilde Q_{k^+}, 0], [\star, 0, I]]
\succeq 0`, :math:`[[W_k, B_{cl,k}^T\bar P_{k^+}, D_{cl,k}^T], [\star, \tilde Q_{k^+}, 0],
[\star, 0, I]] \succeq 0` and :math:`\tilde Q_k \preceq 2\bar P_k - P_k`.  The Schur
complements give :math:`P_k \succeq A_{cl}^TP_{k^+}A_{cl} + C_{cl}^TC_{cl}` and
:math:`W_k \succeq B_{cl}^TP_{k^+}B_{cl} + D_{cl}^TD_{cl}`: **every iterate is stabilizing
with** :math:`J(\bar F) \le \sum_k\operatorname{tr}W_k`.  Re-linearizing at the exact
closed-loop observability gramian :math:`\bar P_k` of the current gain makes the current
gain feasible with :math:`\sum_k\operatorname{tr}W_k = J`, so the certified cost is
non-increasing; the iteration converges to a stationary point of J.  It needs a
stabilizing start: the Varga--Pieters gradient design
(:func:`periodic.output_feedback.periodic_output_feedback`) or the projection of the
optimal state feedback on the measurements in the closed-loop covariance metric,
:math:`F_k = K_kX_kC_{2k}^T(C_{2k}X_kC_{2k}^T)^{-1}` (summed over k for a constant gain).
"""

from __future__ import annotations

import math
import time

import numpy as np

from periodic.closed_loop import static_output_feedback_loop
from periodic.design import DesignResult, certify
from periodic.discrete_lyapunov import periodic_lyapunov_forward, periodic_lyapunov_reverse
from periodic.errors import InvalidArgumentError, NotStabilizingError
from periodic.floquet import floquet
from periodic.h2 import h2_norm
from periodic.h2_design import h2_state_feedback
from periodic.output_feedback import periodic_output_feedback
from periodic.systems import DiscretePeriodicSystem

from .errors import InaccurateSolveError
from .problem import LMI, SDP, Linear, Variable, trace
from .scaling import balancing_scaling, scale_states
from .solvers import check_solver, solve_sdp

__all__ = ["convex_concave_sof_lmi", "lmi_static_output_feedback"]

_STARTS = ("auto", "pof", "state-feedback")


def _tr(M: np.ndarray) -> np.ndarray:
    return np.swapaxes(M, -1, -2)


def _loop_plant(plant: DiscretePeriodicSystem) -> DiscretePeriodicSystem:
    """The plant with D22 = 0 (the design is done on the loop gain Fbar)."""
    D = np.block([[plant.D11, plant.D12], [plant.D21, np.zeros_like(plant.D22)]])
    return DiscretePeriodicSystem(plant.A, plant.B, plant.C, D, ncon=plant.ncon, nmeas=plant.nmeas)


def _to_loop_gain(plant, F):
    return np.linalg.solve(np.eye(plant.ncon) - F @ plant.D22, F) if np.any(plant.D22) else F


def _from_loop_gain(plant, Fb):
    return np.linalg.solve(np.eye(plant.ncon) + Fb @ plant.D22, Fb) if np.any(plant.D22) else Fb


def _closed(p: DiscretePeriodicSystem, Fb: np.ndarray):
    return (
        p.A + p.B2 @ Fb @ p.C2,
        p.B1 + p.B2 @ Fb @ p.D21,
        p.C1 + p.D12 @ Fb @ p.C2,
        p.D11 + p.D12 @ Fb @ p.D21,
    )


def _cost(p: DiscretePeriodicSystem, Fb: np.ndarray) -> float:
    """Squared H2 norm of the loop with gain Fb (inf if unstable)."""
    A, B, C, D = _closed(p, Fb)
    return float(h2_norm(DiscretePeriodicSystem(A, B, C, D))) ** 2


def convex_concave_sof_lmi(p: DiscretePeriodicSystem, Pbar: np.ndarray, *, constant: bool = False):
    """The convex inner approximation at the linearization points ``Pbar`` (module docstring).

    Returns ``(sdp, F)`` with F the tuple of gain variables (one shared when ``constant``).
    """
    N, n, m, py, mw = p.period, p.n_states, p.ncon, p.nmeas, p.n_disturbances
    pz = p.n_performance
    A, B1, B2, C1, C2, D11, D12, D21 = p.A, p.B1, p.B2, p.C1, p.C2, p.D11, p.D12, p.D21
    shared = Variable.full("F", m, py) if constant else None
    F = tuple(shared for _ in range(N)) if constant else tuple(Variable.full(f"F[{k}]", m, py) for k in range(N))
    P = tuple(Variable.sym(f"P[{k}]", n) for k in range(N))
    Q = tuple(Variable.sym(f"Q[{k}]", n) for k in range(N))
    W = tuple(Variable.sym(f"W[{k}]", mw) for k in range(N))
    lmis = []
    for k in range(N):
        kp = (k + 1) % N
        Acl = A[k] + B2[k] @ F[k] @ C2[k]
        Bcl = B1[k] + B2[k] @ F[k] @ D21[k]
        Ccl = C1[k] + D12[k] @ F[k] @ C2[k]
        Dcl = D11[k] + D12[k] @ F[k] @ D21[k]
        Pn = Pbar[kp]
        lmis.append(
            LMI.from_blocks(f"observability[{k}]", [[P[k], Acl.T @ Pn, Ccl.T], [None, Q[kp], 0], [None, None, np.eye(pz)]])
        )
        lmis.append(LMI.from_blocks(f"cost[{k}]", [[W[k], Bcl.T @ Pn, Dcl.T], [None, Q[kp], 0], [None, None, np.eye(pz)]]))
        lmis.append(LMI.from_blocks(f"tangent[{k}]", [[2.0 * Pbar[k] - P[k] - Q[k]]]))
    objective = sum((trace(w) for w in W), Linear())
    ref = "Dinh, Gumussoy, Michiels & Diehl, IEEE TAC 57(6), 2012; El Ghaoui, Oustry & Ait Rami, IEEE TAC 42(8), 1997"
    kind = "constant" if constant else "periodic"
    sdp = SDP(f"static {kind} output feedback, convex-concave step", objective, tuple(lmis), reference=ref)
    return sdp, (shared,) if constant else F


def _state_feedback_start(p: DiscretePeriodicSystem, constant: bool) -> np.ndarray:
    sf = h2_state_feedback(p)
    K = sf.controller["K"]
    Acl = p.A + p.B2 @ K
    X = periodic_lyapunov_forward(Acl, p.B1 @ _tr(p.B1))
    num = K @ X @ _tr(p.C2)
    den = p.C2 @ X @ _tr(p.C2)
    if constant:
        return np.broadcast_to(np.linalg.solve(den.sum(0).T, num.sum(0).T).T, num.shape).copy()
    return _tr(np.linalg.solve(_tr(den), _tr(num)))


def lmi_static_output_feedback(
    plant,
    *,
    constant: bool = False,
    start="auto",
    max_iter: int = 50,
    tol: float = 1e-6,
    solver: str = "clarabel",
    settings: dict | None = None,
    balance: bool = True,
) -> DesignResult:
    r"""Static output feedback ``u = F y`` by convex--concave LMI iterations, certified.

    Parameters
    ----------
    plant : DiscretePeriodicSystem
        Generalized plant with ``ncon`` controls and ``nmeas`` measurements.
    constant : bool
        One gain for the whole period.
    start : {"auto", "pof", "state-feedback"} or array_like
        Stabilizing start: the Varga--Pieters gradient design, the state-feedback
        projection, or a given gain ((m, p) or (N, m, p)).  ``"auto"`` takes the
        projection when it stabilizes, else the gradient design.
    max_iter : int
        Largest number of convex steps.
    tol : float
        Stop when a step lowers the certified H2 norm squared by less than ``tol``
        (relative).
    solver, settings
        See :mod:`lmi.solvers`.
    balance : bool
        Pose the steps in balanced state coordinates (:mod:`lmi.scaling`; F is unchanged
        by a state transformation).

    Returns
    -------
    DesignResult
        Method ``"pof-lmi"``; ``controller["F"]`` (N, m, p); ``objective`` is the last LMI
        bound; ``details["history"]`` lists per iteration the LMI bound and the certified
        H2 norm (non-increasing), ``details["start"]`` the start used and its H2 norm, and
        ``details["stopped"]`` why the iteration ended: ``"converged"``, ``"max_iter"``,
        ``"no decrease"`` (the step was rejected) or the solver failure of a later step (the
        result is then the last certified iterate).

    Raises
    ------
    NotStabilizingError
        The given or projected start does not stabilize.
    InfeasibleLMIError, InaccurateSolveError
        The *first* convex step fails.
    """
    if not isinstance(plant, DiscretePeriodicSystem):
        raise InvalidArgumentError("plant", f"must be a DiscretePeriodicSystem, got {type(plant).__name__}")
    if plant.ncon == 0 or plant.nmeas == 0:
        raise InvalidArgumentError("plant", "static output feedback needs controls (ncon) and measurements (nmeas)")
    check_solver(solver)
    if isinstance(max_iter, bool) or int(max_iter) != max_iter or max_iter < 1:
        raise InvalidArgumentError("max_iter", f"must be a positive integer, got {max_iter!r}")
    N, m, py = plant.period, plant.ncon, plant.nmeas
    p = _loop_plant(plant)
    t0 = time.perf_counter()
    if isinstance(start, str):
        if start not in _STARTS:
            raise InvalidArgumentError("start", f"must be one of {_STARTS} or a gain array, got {start!r}")
        Fb, used = None, start
        if start in ("auto", "state-feedback"):
            cand = _state_feedback_start(p, constant)
            if floquet(DiscretePeriodicSystem(p.A + p.B2 @ cand @ p.C2)).stable:
                Fb, used = cand, "state-feedback"
            elif start == "state-feedback":
                raise NotStabilizingError("the projection of the optimal state feedback on the measurements does not stabilize; use start='pof'")
        if Fb is None:
            Fb = _to_loop_gain(plant, periodic_output_feedback(plant, constant=constant).controller["F"])
            used = "pof"
    else:
        F0 = np.asarray(start, dtype=float)
        if F0.shape == (m, py):
            F0 = np.broadcast_to(F0, (N, m, py)).copy()
        if F0.shape != (N, m, py) or not np.all(np.isfinite(F0)):
            raise InvalidArgumentError("start", f"must be a finite gain of shape ({m}, {py}) or ({N}, {m}, {py})")
        Fb, used = _to_loop_gain(plant, F0), "given"
    J = _cost(p, Fb)
    if not math.isfinite(J):
        raise NotStabilizingError(f"the start gain ({used}) does not stabilize the plant")
    history = [{"iteration": 0, "lmi_h2": None, "h2": math.sqrt(J)}]
    start_h2 = math.sqrt(J)
    d = balancing_scaling(p) if balance else np.ones(p.n_states)
    ps = scale_states(p, d)
    last, stopped = None, "max_iter"
    eps = 1e-9
    for it in range(1, int(max_iter) + 1):
        A, _, C, _ = _closed(ps, Fb)
        CtC = _tr(C) @ C
        Pbar = periodic_lyapunov_reverse(A, CtC + eps * max(1.0, float(np.max(np.abs(CtC)))) * np.eye(p.n_states))
        sdp, Fvars = convex_concave_sof_lmi(ps, Pbar, constant=constant)
        try:
            sol = solve_sdp(sdp, solver, settings=settings)
        except InaccurateSolveError as exc:
            if last is None:
                raise
            stopped = f"solver failure at step {it}: {exc}"
            break
        Fnew = np.broadcast_to(sol[Fvars[0]], (N, m, py)).copy() if constant else np.stack([sol[f] for f in Fvars])
        Jnew = _cost(p, Fnew)
        history.append({"iteration": it, "lmi_h2": math.sqrt(max(sol.objective, 0.0)), "h2": math.sqrt(Jnew)})
        last = sol
        if not math.isfinite(Jnew) or Jnew > J * (1 + 1e-9):
            history[-1]["rejected"] = True
            stopped = "no decrease"
            break
        decrease = (J - Jnew) / J
        Fb, J = Fnew, Jnew
        if decrease < tol:
            stopped = "converged"
            break
    F = _from_loop_gain(plant, Fb)
    closed = static_output_feedback_loop(plant, F)
    cert = certify(closed, math.sqrt(J), rtol=1e-8)
    report = last.report()
    report["iterations_outer"] = len(history) - 1
    report["time_s"] = time.perf_counter() - t0
    report["formulation"] = last.sizes.get("name", "")
    accepted = [h for h in history if not h.get("rejected")]
    lmi_h2 = accepted[-1]["lmi_h2"] if accepted[-1]["lmi_h2"] is not None else start_h2
    details = {
        "formulation": "convex-concave iterations on cone-complementarity blocks",
        "reference": "Dinh, Gumussoy, Michiels & Diehl, IEEE TAC 57(6), 2012",
        "start": used,
        "start_h2": start_h2,
        "constant_gain": bool(constant),
        "history": history,
        "stopped": stopped,
    }
    return DesignResult(
        "pof-lmi", {"F": F}, closed, float(h2_norm(plant.performance_channel())), lmi_h2, cert, report, details
    )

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
(:func:`periodic.design.static_output_feedback.periodic_output_feedback`) or the projection of the
optimal state feedback on the measurements in the closed-loop covariance metric,
:math:`F_k = K_kX_kC_{2k}^T(C_{2k}X_kC_{2k}^T)^{-1}` (summed over k for a constant gain).

Several models, one gain (:func:`multimodel_static_output_feedback`): the same blocks are
written per model, each with its own unknowns and its own linearization point (state
dimensions may differ), the gain variables are shared, and the step minimizes
:math:`\gamma \ge \sum_k\operatorname{tr}W^{(i)}_k` for every model i -- the worst-case
guaranteed cost; the certified worst case is non-increasing by the same argument.

Size: a step has 3N PSD blocks per model, of sizes :math:`2n + p_z`, :math:`m_w + n + p_z`
and n; Clarabel's KKT system carries a dense block of order :math:`t(2n + p_z)` per PSD cone,
so the cost grows like :math:`N n^4` in memory (a 42-state plant at N = 2 takes 2.3 GB;
two 42/44-state plants at N = 28 exhaust 22 GB; two 10-state plants at N = 28 take about
15 s a step on two cores).
"""

from __future__ import annotations

import math
import time

import numpy as np

from periodic.transforms.closed_loop import static_output_feedback_loop
from periodic.design.certificate import DesignResult, certify
from periodic.equations.discrete_lyapunov import periodic_lyapunov_forward, periodic_lyapunov_reverse
from periodic.errors import InvalidArgumentError, NotStabilizingError, NumericalError, SelfCheckError
from periodic.analysis.h2 import h2_norm
from periodic.design.h2_feedback import h2_state_feedback
from periodic.design.static_output_feedback import periodic_output_feedback
from periodic.systems import DiscretePeriodicSystem

from lmi.problem import LMI, SDP, Linear, Variable, trace
from lmi.design.loop_truncation import loop_balanced_truncation
from lmi.design.scaling import balancing_scaling, scale_states
from lmi.backends.solvers import check_solver, solve_sdp
from lmi.design.state_feedback import CERTIFICATE_RTOL

__all__ = [
    "lmi_static_output_feedback",
    "multimodel_sof_lmi",
    "multimodel_static_output_feedback",
]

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


def _model_lmis(p: DiscretePeriodicSystem, Pbar: np.ndarray, F, tag: str = ""):
    """The three LMI families of one model at its linearization points (module docstring).

    ``F`` is the tuple of N gain variables (shared between models); ``tag`` distinguishes the
    variable and LMI names of several models.  Returns ``(lmis, W)``.
    """
    N, n, mw, pz = p.period, p.n_states, p.n_disturbances, p.n_performance
    A, B1, B2, C1, C2, D11, D12, D21 = p.A, p.B1, p.B2, p.C1, p.C2, p.D11, p.D12, p.D21
    P = tuple(Variable.sym(f"P{tag}[{k}]", n) for k in range(N))
    Q = tuple(Variable.sym(f"Q{tag}[{k}]", n) for k in range(N))
    W = tuple(Variable.sym(f"W{tag}[{k}]", mw) for k in range(N))
    lmis = []
    for k in range(N):
        kp = (k + 1) % N
        Acl = A[k] + B2[k] @ F[k] @ C2[k]
        Bcl = B1[k] + B2[k] @ F[k] @ D21[k]
        Ccl = C1[k] + D12[k] @ F[k] @ C2[k]
        Dcl = D11[k] + D12[k] @ F[k] @ D21[k]
        Pn = Pbar[kp]
        lmis.append(
            LMI.from_blocks(
                f"observability{tag}[{k}]", [[P[k], Acl.T @ Pn, Ccl.T], [None, Q[kp], 0], [None, None, np.eye(pz)]]
            )
        )
        lmis.append(
            LMI.from_blocks(f"cost{tag}[{k}]", [[W[k], Bcl.T @ Pn, Dcl.T], [None, Q[kp], 0], [None, None, np.eye(pz)]])
        )
        lmis.append(LMI.from_blocks(f"tangent{tag}[{k}]", [[2.0 * Pbar[k] - P[k] - Q[k]]]))
    return lmis, W


def _gain_variables(N: int, m: int, py: int, constant: bool):
    if constant:
        shared = Variable.full("F", m, py)
        return tuple(shared for _ in range(N)), (shared,)
    F = tuple(Variable.full(f"F[{k}]", m, py) for k in range(N))
    return F, F


_REFERENCE = "Dinh, Gumussoy, Michiels & Diehl, IEEE TAC 57(6), 2012; El Ghaoui, Oustry & Ait Rami, IEEE TAC 42(8), 1997"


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
        See :mod:`lmi.backends.solvers`.
    balance : bool
        Pose the steps in balanced state coordinates (:mod:`lmi.design.scaling`; F is unchanged
        by a state transformation).

    Returns
    -------
    DesignResult
        Method ``"pof-lmi"``; ``controller["F"]`` (N, m, p); ``objective`` is the LMI
        bound of the last accepted step (the start's certified H2 norm when no step was
        accepted); ``details["history"]`` lists per iteration the LMI bound and the certified
        H2 norm (non-increasing), ``details["start"]`` the start used and its H2 norm, and
        ``details["stopped"]`` why the iteration ended: ``"converged"``, ``"max_iter"``,
        ``"no decrease"`` (the step was rejected) or the solver failure of a later step (the
        result is then the last certified iterate).

    See Also
    --------
    multimodel_static_output_feedback : one gain for several plants (worst-case cost).

    Raises
    ------
    InvalidArgumentError
        A plant without controls or measurements, a malformed ``start`` (also a
        non-constant one with ``constant=True``) or ``max_iter``.
    NotStabilizingError
        The given or projected start does not stabilize.
    InfeasibleLMIError, InaccurateSolveError
        The *first* convex step fails (a later failure ends the iteration at the last
        certified gain; ``details["stopped"]`` says why).
    SelfCheckError
        The certified H2 norm exceeds the LMI bound.
    """
    return multimodel_static_output_feedback(
        plant, (), constant=constant, start=start, max_iter=max_iter, tol=tol, solver=solver, settings=settings,
        balance=balance,
    )


# ---------------------------------------------------------------------------------------
# Several models, one gain
# ---------------------------------------------------------------------------------------


def multimodel_sof_lmi(models, Pbars, *, constant: bool = False):
    r"""The convex step of :func:`multimodel_static_output_feedback` (its docstring).

    Parameters
    ----------
    models : sequence of DiscretePeriodicSystem
        :math:`D_{22}`-free loop plants (same period, controls, measurements, disturbances
        and performance outputs; any state dimensions).
    Pbars : sequence of ndarray
        Per model, its linearization points :math:`\bar P^{(i)}_k`, shape (N, n_i, n_i).
    constant : bool
        One gain variable for the whole period.

    Returns
    -------
    sdp : SDP
    F : tuple of Variable
        The shared gain variable(s).
    W : tuple of tuple of Variable
        Per model, its cost slacks :math:`W^{(i)}_k`.
    gamma : Variable or None
        The worst-case bound (None for one model: the objective is then
        :math:`\sum_k\operatorname{tr}W_k` itself, the single-plant step of the module docstring).
    """
    p0 = models[0]
    F, Fvars = _gain_variables(p0.period, p0.ncon, p0.nmeas, constant)
    lmis, W = [], []
    single = len(models) == 1
    for i, (p, Pbar) in enumerate(zip(models, Pbars)):
        li, Wi = _model_lmis(p, Pbar, F, "" if single else str(i))
        lmis += li
        W.append(Wi)
    kind = "constant" if constant else "periodic"
    if single:
        objective, gamma, bounds = sum((trace(w) for w in W[0]), Linear()), None, ()
    else:
        gamma = Variable.sym("gamma", 1)
        objective = trace(gamma)
        bounds = tuple(trace(gamma) - sum((trace(w) for w in Wi), Linear()) for Wi in W)
    sdp = SDP(
        f"static {kind} output feedback over {len(models)} model(s), convex-concave step",
        objective,
        tuple(lmis),
        inequalities=bounds,
        reference=_REFERENCE,
    )
    return sdp, Fvars, tuple(W), gamma


def _check_models(plant, vertices) -> list[DiscretePeriodicSystem]:
    if not isinstance(plant, DiscretePeriodicSystem):
        raise InvalidArgumentError("plant", f"must be a DiscretePeriodicSystem, got {type(plant).__name__}")
    if plant.ncon == 0 or plant.nmeas == 0:
        raise InvalidArgumentError("plant", "static output feedback needs controls (ncon) and measurements (nmeas)")
    if vertices is None:
        vertices = []
    if isinstance(vertices, DiscretePeriodicSystem) or not isinstance(vertices, (list, tuple)):
        raise InvalidArgumentError("vertices", f"must be a list of DiscretePeriodicSystem, got {type(vertices).__name__}")
    ref = {
        "period": plant.period,
        "ncon": plant.ncon,
        "nmeas": plant.nmeas,
        "n_disturbances": plant.n_disturbances,
        "n_performance": plant.n_performance,
    }
    for i, v in enumerate(vertices, 1):
        if not isinstance(v, DiscretePeriodicSystem):
            raise InvalidArgumentError("vertices", f"model {i} must be a DiscretePeriodicSystem, got {type(v).__name__}")
        for attr, want in ref.items():
            got = getattr(v, attr)
            if got != want:
                raise InvalidArgumentError("vertices", f"model {i} has {attr} = {got}, the plant (model 0) has {want}")
        if not np.allclose(v.D22, plant.D22, rtol=0.0, atol=1e-12 * max(1.0, float(np.max(np.abs(plant.D22), initial=0.0)))):
            raise InvalidArgumentError(
                "vertices", f"model {i} has a different D22 than the plant; the gain must see the same feedthrough"
            )
    return [plant, *vertices]


def multimodel_static_output_feedback(
    plant,
    vertices=(),
    *,
    constant: bool = False,
    start="auto",
    max_iter: int = 50,
    tol: float = 1e-6,
    solver: str = "clarabel",
    settings: dict | None = None,
    balance: bool = True,
    step_order: int | None = None,
    time_budget: float | None = None,
) -> DesignResult:
    r"""One static output feedback ``u = F y`` with a certified H2 cost on several plants.

    The models :math:`i = 0..V` (``plant`` and then ``vertices``) share the period N, the
    numbers of controls, measurements, disturbances and performance outputs and
    :math:`D_{22}`, but may have different state dimensions :math:`n_i` (e.g. a design
    model and a validation-level model identified at another order).  Each convex step is
    the inner approximation of the module docstring written once per model, with its own
    :math:`P^{(i)}_k, \tilde Q^{(i)}_k, W^{(i)}_k` linearized at its own closed-loop
    observability gramian :math:`\bar P^{(i)}_k` of the current gain, and the gain
    variable(s) :math:`\bar F_k` (one :math:`\bar F` if ``constant``) shared:

    .. math::

        \min\gamma\ \text{ s.t. }\
        \begin{bmatrix}P^{(i)}_k & A^{(i)T}_{cl,k}\bar P^{(i)}_{k^+} & C^{(i)T}_{cl,k}\\
        \star & \tilde Q^{(i)}_{k^+} & 0\\ \star & 0 & I\end{bmatrix}\succeq 0,\
        \begin{bmatrix}W^{(i)}_k & B^{(i)T}_{cl,k}\bar P^{(i)}_{k^+} & D^{(i)T}_{cl,k}\\
        \star & \tilde Q^{(i)}_{k^+} & 0\\ \star & 0 & I\end{bmatrix}\succeq 0,\
        \tilde Q^{(i)}_k \preceq 2\bar P^{(i)}_k - P^{(i)}_k,\
        \gamma \ge \sum_k\operatorname{tr}W^{(i)}_k\quad(i = 0..V).

    By the argument of the module docstring, model by model, every feasible gain
    stabilizes every model with :math:`\|T^{(i)}_{zw}\|_2^2 \le \sum_k\operatorname{tr}
    W^{(i)}_k \le \gamma`: the step minimizes the **worst-case guaranteed cost** over the
    models.  The current gain is feasible with :math:`\gamma = \max_iJ_i` (the exact
    gramians), so the certified worst case :math:`\max_iJ_i(\bar F)` does not increase.
    With one model :math:`\gamma` is eliminated and the step is that of
    :func:`lmi_static_output_feedback`.  A state scaling (``balance``) is chosen per model;
    it changes neither F nor the H2 norms.

    After every step each model's closed loop is certified (H2 norm from the periodic
    Lyapunov equation, infinite when unstable); the step is accepted only if the
    certified worst case does not increase.

    Parameters
    ----------
    plant : DiscretePeriodicSystem
        Nominal generalized plant (model 0): its closed loop is the result's
        ``closed_loop`` and ``certificate``.
    vertices : sequence of DiscretePeriodicSystem
        The other models (may be empty).
    constant : bool
        One gain for the whole period.
    start : {"auto", "pof", "state-feedback"} or array_like
        Start gain; it must stabilize **every** model.  ``"state-feedback"``: the
        projection of the nominal optimal state feedback on the measurements;
        ``"pof"``: the Varga--Pieters gradient design on the nominal plant; ``"auto"``:
        the projection if it stabilizes every model, else the gradient design; or a given
        gain ((m, p) or (N, m, p)), e.g. a design of the nominal plant.
    max_iter : int
        Largest number of convex steps (each is one SDP with all models).
    tol : float
        Stop when a step lowers the certified worst-case H2 norm squared by less than
        ``tol`` (relative).
    solver, settings
        See :mod:`lmi.backends.solvers`.
    balance : bool
        Pose each model in its balanced state coordinates (:mod:`lmi.design.scaling`).
    step_order : int, optional
        Pose every convex step on the models truncated to ``step_order`` states in the
        coordinates that balance their loops at the current gain
        (:func:`lmi.design.loop_truncation.loop_balanced_truncation`; models with fewer states are
        used whole), and accept the new gain only if the certified worst case of the
        **full** models does not increase.  For plants whose exact step does not fit in
        memory: the blocks have size about :math:`2n + p_z`, and Clarabel keeps a dense
        svec-by-svec block per PSD cone -- two 42/44-state Bo105 plants at N = 28 exhausted
        22 GB.  The guaranteed costs then hold for the truncated models only; the full models
        carry the Lyapunov certificate, and ``details["models"][i]["h2_guaranteed"]`` is None.
    time_budget : float, optional
        Start no further step when the elapsed time plus the last step's duration would
        exceed this many seconds (``details["stopped"]`` says so).

    Returns
    -------
    DesignResult
        Method ``"pof-lmi"``; ``controller["F"]`` (N, m, p); ``objective`` the worst-case
        guaranteed cost :math:`\sqrt\gamma` of the gain (its certified worst case when no
        step was accepted or the steps were truncated); ``closed_loop``/``certificate`` of the nominal plant.
        ``details["models"]``: per model ``index``, ``n_states``, ``h2_certified``,
        ``spectral_radius``, ``h2_start`` and ``h2_guaranteed``
        (:math:`(\sum_k\operatorname{tr}W^{(i)}_k)^{1/2}` of the step that gave the gain);
        ``details["worst_case_h2"]``; ``details["history"]`` per iteration ``lmi_h2``
        (:math:`\sqrt\gamma`), ``lmi_h2_models``, ``h2_models`` (certified, inf when
        unstable), ``h2`` (their maximum, non-increasing over accepted rows) and
        ``rejected``; ``details["start"]``, ``details["start_h2_models"]``,
        ``details["stopped"]`` as in :func:`lmi_static_output_feedback`.

    Raises
    ------
    InvalidArgumentError
        ``plant``/``vertices`` of the wrong type, a model whose period, numbers of
        controls, measurements, disturbances or performance outputs, or :math:`D_{22}`
        differ from the plant's; a malformed ``start`` or ``max_iter``.
    NotStabilizingError
        The start gain does not stabilize every model (the message names them).
    InfeasibleLMIError, InaccurateSolveError
        The *first* convex step fails (a later failure -- solver, truncation or Lyapunov
        equation -- ends the iteration at the last certified gain; ``details["stopped"]``).
    SelfCheckError
        A model's certified H2 norm exceeds its guaranteed cost.
    """
    models = _check_models(plant, vertices)
    check_solver(solver)
    if isinstance(max_iter, bool) or int(max_iter) != max_iter or max_iter < 1:
        raise InvalidArgumentError("max_iter", f"must be a positive integer, got {max_iter!r}")
    if step_order is not None and (isinstance(step_order, bool) or not isinstance(step_order, (int, np.integer)) or step_order < 1):
        raise InvalidArgumentError("step_order", f"must be a positive integer, got {step_order!r}")
    if time_budget is not None and (
        isinstance(time_budget, bool) or not isinstance(time_budget, (int, float, np.floating, np.integer))
        or not (math.isfinite(time_budget) and time_budget > 0)
    ):
        raise InvalidArgumentError("time_budget", f"must be a positive number of seconds, got {time_budget!r}")
    N, m, py = plant.period, plant.ncon, plant.nmeas
    loops = [_loop_plant(p) for p in models]
    t0 = time.perf_counter()

    def costs(Fb):
        return [_cost(lp, Fb) for lp in loops]

    if isinstance(start, str):
        if start not in _STARTS:
            raise InvalidArgumentError("start", f"must be one of {_STARTS} or a gain array, got {start!r}")
        Fb, used = None, start
        if start in ("auto", "state-feedback"):
            cand = _state_feedback_start(loops[0], constant)
            Jc = costs(cand)
            if all(math.isfinite(j) for j in Jc):
                Fb, used = cand, "state-feedback"
            elif start == "state-feedback":
                bad = [i for i, j in enumerate(Jc) if not math.isfinite(j)]
                raise NotStabilizingError(
                    f"the projection of the nominal optimal state feedback on the measurements does not "
                    f"stabilize model(s) {bad}; use start='pof' or give a gain"
                )
        if Fb is None:
            Fb = _to_loop_gain(plant, periodic_output_feedback(plant, constant=constant).controller["F"])
            used = "pof"
    else:
        F0 = np.asarray(start, dtype=float)
        if F0.shape == (m, py):
            F0 = np.broadcast_to(F0, (N, m, py)).copy()
        if F0.shape != (N, m, py) or not np.all(np.isfinite(F0)):
            raise InvalidArgumentError("start", f"must be a finite gain of shape ({m}, {py}) or ({N}, {m}, {py})")
        if constant and not np.allclose(F0, F0[0], rtol=0.0, atol=1e-12 * max(1.0, float(np.max(np.abs(F0))))):
            raise InvalidArgumentError("start", "must be a constant gain when constant=True")
        Fb, used = _to_loop_gain(plant, F0), "given"
    J = costs(Fb)
    bad = [i for i, j in enumerate(J) if not math.isfinite(j)]
    if bad:
        raise NotStabilizingError(
            f"the start gain ({used}) does not stabilize model(s) {bad} of {len(models)}; a multi-model "
            "design needs a gain that stabilizes every model"
        )
    start_h2 = [math.sqrt(j) for j in J]
    history = [
        {"iteration": 0, "lmi_h2": None, "lmi_h2_models": None, "h2_models": list(start_h2), "h2": max(start_h2)}
    ]
    bounds = list(J)  # per-model guaranteed cost (squared) of the current gain: exact gramians at the start
    gamma_cur = None

    def step_models(Fb):
        out = []
        for lp in loops:
            if step_order is not None and lp.n_states > step_order:
                out.append(loop_balanced_truncation(lp, Fb, int(step_order)))
            else:
                out.append(scale_states(lp, balancing_scaling(lp) if balance else np.ones(lp.n_states)))
        return out

    scaled = step_models(Fb) if step_order is None else None
    last, stopped = None, "max_iter"
    eps = 1e-9
    step_time = 0.0
    for it in range(1, int(max_iter) + 1):
        if time_budget is not None and it > 1 and time.perf_counter() - t0 + step_time > time_budget:
            stopped = f"time budget ({time_budget:g} s)"
            break
        ts = time.perf_counter()
        try:
            if step_order is not None:
                scaled = step_models(Fb)
            Pbars = []
            for ps in scaled:
                A, _, C, _ = _closed(ps, Fb)
                CtC = _tr(C) @ C
                Pbars.append(
                    periodic_lyapunov_reverse(A, CtC + eps * max(1.0, float(np.max(np.abs(CtC)))) * np.eye(ps.n_states))
                )
            sdp, Fvars, Wvars, gamma = multimodel_sof_lmi(scaled, Pbars, constant=constant)
            sol = solve_sdp(sdp, solver, settings=settings)
        except (NumericalError, MemoryError, np.linalg.LinAlgError) as exc:
            if last is None:
                raise
            stopped = f"step {it} failed ({type(exc).__name__}: {exc}); the result is the last certified gain"
            break
        Fnew = np.broadcast_to(sol[Fvars[0]], (N, m, py)).copy() if constant else np.stack([sol[f] for f in Fvars])
        Jnew = costs(Fnew)
        wb = [float(sum(np.trace(sol[w]) for w in Wi)) for Wi in Wvars]
        gam = float(sol.objective) if gamma is None else float(sol[gamma][0, 0])
        history.append(
            {
                "iteration": it,
                "lmi_h2": math.sqrt(max(gam, 0.0)),
                "lmi_h2_models": [math.sqrt(max(w, 0.0)) for w in wb],
                "h2_models": [math.sqrt(j) for j in Jnew],
                "h2": math.sqrt(max(Jnew)),
            }
        )
        last = sol
        worst, worst_new = max(J), max(Jnew)
        if not all(math.isfinite(j) for j in Jnew) or worst_new > worst * (1 + 1e-9):
            history[-1]["rejected"] = True
            stopped = "no decrease"
            break
        decrease = (worst - worst_new) / worst
        Fb, J, bounds, gamma_cur = Fnew, Jnew, wb, gam
        step_time = time.perf_counter() - ts
        if decrease < tol:
            stopped = "converged"
            break
    F = _from_loop_gain(plant, Fb)
    tol_cert = CERTIFICATE_RTOL[solver]
    rows = []
    exact = step_order is None or all(lp.n_states <= step_order for lp in loops)
    for i, (p, b) in enumerate(zip(models, bounds)):
        cert_i = certify(static_output_feedback_loop(p, F), math.sqrt(J[i]), rtol=1e-8)
        if exact and cert_i.h2**2 > max(b, 0.0) * (1 + 2 * tol_cert) + 1e-12:
            raise SelfCheckError(f"model {i}: certified H2^2 {cert_i.h2**2:.8g} exceeds its guaranteed cost {b:.8g}")
        rows.append(
            {
                "index": i,
                "n_states": p.n_states,
                "h2_certified": cert_i.h2,
                "spectral_radius": cert_i.spectral_radius,
                "h2_guaranteed": math.sqrt(max(b, 0.0)) if exact else None,
                "h2_start": start_h2[i],
            }
        )
    closed = static_output_feedback_loop(plant, F)
    cert = certify(closed, math.sqrt(J[0]), rtol=1e-8)
    report = last.report() if last is not None else {"name": solver, "status": "no step"}
    report["iterations_outer"] = len(history) - 1
    report["time_s"] = time.perf_counter() - t0
    report["formulation"] = last.sizes.get("name", "") if last is not None else ""
    objective = math.sqrt(max(gamma_cur, 0.0)) if gamma_cur is not None and exact else math.sqrt(max(J))
    details = {
        "formulation": "convex-concave iterations on cone-complementarity blocks, worst case over models",
        "reference": "Dinh, Gumussoy, Michiels & Diehl, IEEE TAC 57(6), 2012",
        "start": used,
        "start_h2": start_h2[0],
        "start_h2_models": start_h2,
        "constant_gain": bool(constant),
        "n_models": len(models),
        "models": rows,
        "worst_case_h2": math.sqrt(max(J)),
        "lmi_bound": (
            "upper (guaranteed cost at every model)" if exact else
            f"guaranteed costs hold for the {step_order}-state truncations; full models: Lyapunov certificate"
        ),
        "step_order": step_order,
        "history": history,
        "stopped": stopped,
    }
    return DesignResult(
        "pof-lmi", {"F": F}, closed, float(h2_norm(plant.performance_channel())), objective, cert, report, details
    )

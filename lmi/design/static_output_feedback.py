r"""Static periodic (or constant) output feedback ``u = F y`` by convex--concave iterations.

The H2 problem in F is non-convex (a BMI).  The method is the sequential convex (inner)
approximation of Dinh et al. 2012 applied to the cone-complementarity blocks of
Oustry & Ait Rami 1997.  Each convex step is built by
:func:`lmi.formulations.static_output_feedback.multimodel_sof_lmi` (its module docstring
has the LMIs): at the linearization point :math:`\bar P_k`, every feasible gain is
stabilizing with :math:`J(\bar F) \le \sum_k\operatorname{tr}W_k`.  This module runs the
iteration, in named steps:

* :func:`sof_start` -- a stabilizing start: the Varga--Pieters gradient design
  (:func:`periodic.design.static_output_feedback.periodic_output_feedback`; Varga & Pieters
  1998) or the projection of the optimal state feedback on the measurements in the
  closed-loop covariance metric, :math:`F_k = K_kX_kC_{2k}^T(C_{2k}X_kC_{2k}^T)^{-1}`
  (summed over k for a constant gain);
* :func:`sof_step` -- one convex step: re-linearize at the exact closed-loop observability
  gramian :math:`\bar P_k` of the current gain (which makes the current gain feasible with
  :math:`\sum_k\operatorname{tr}W_k = J`), build, solve, read the new gain and bounds;
* :func:`accept_step` -- accept a step only if the certified (worst-case) cost of the new
  gain does not increase, so the certified cost is non-increasing and the iteration
  converges to a stationary point of J;
* :func:`certify_models` -- the final gain's certificate on every model (H2 from a periodic
  Lyapunov equation) against its guaranteed cost.

Several models, one gain (:func:`multimodel_static_output_feedback`): the same blocks are
written per model, each with its own linearization point (state dimensions may differ),
the gain variables are shared, and the step minimizes the worst-case guaranteed cost; the
certified worst case is non-increasing by the same argument.

Size: a step has 3N PSD blocks per model, of sizes :math:`2n + p_z`, :math:`m_w + n + p_z`
and n; Clarabel's KKT system carries a dense block of order :math:`t(2n + p_z)` per PSD cone,
so the cost grows like :math:`N n^4` in memory (a 42-state plant at N = 2 takes 2.3 GB;
two 42/44-state plants at N = 28 exhaust 22 GB; two 10-state plants at N = 28 take about
15 s a step on two cores).  Two ways out: the **exact step**
(:mod:`lmi.design.sof_exact_step`: the step's LMIs reduce, for a fixed gain, to the smallest
periodic fixed point of a monotone convex map, so the step is a small convex problem in the
gain solved with periodic Lyapunov equations -- :math:`O(Nn^3)` time, :math:`O(Nn^2)` memory,
with explicit certificates on the full plants), and ``step_order``, which poses SDP steps on
loop-balanced truncations (:mod:`lmi.design.loop_truncation`; guarantees on the truncations
only).  ``step="auto"`` takes the exact step when the full SDP would not fit in memory.
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import dataclass, field

import numpy as np

from periodic.analysis.h2 import h2_norm
from periodic.design.certificate import certify
from periodic.design.h2_feedback import h2_state_feedback
from periodic.design.static_output_feedback import periodic_output_feedback
from periodic.equations.discrete_lyapunov import periodic_lyapunov_forward, periodic_lyapunov_reverse
from periodic.errors import InvalidArgumentError, NotStabilizingError, NumericalError, SelfCheckError
from periodic.systems import DiscretePeriodicSystem
from periodic.transforms.closed_loop import static_output_feedback_loop
from periodic.validation import instance, positive_integer, positive_number

from lmi.backends.solvers import MEMORY_FRACTION, available_memory, check_solver, estimated_memory_of_blocks, solve_sdp
from lmi.design.loop_truncation import loop_balanced_truncation
from lmi.design.result import CERTIFICATE_RTOL, LMIDesignResult
from lmi.design.scaling import balancing_scaling, scale_states
from lmi.design.sof_exact_step import closed_loop_matrices, exact_sof_step
from lmi.formulations.static_output_feedback import check_sof_models, multimodel_sof_lmi

__all__ = [
    "lmi_static_output_feedback",
    "multimodel_static_output_feedback",
    "sof_start",
    "sof_step",
    "exact_step",
    "choose_step",
    "accept_step",
    "certify_models",
    "SOFStep",
]

_STARTS = ("auto", "pof", "state-feedback")
_STEPS = ("auto", "exact", "sdp")

#: Relative tolerance of the certificate check of an exact step's guaranteed costs (rounding only).
_EXACT_RTOL = 1e-8

#: Relative regularization of the gramian that is the linearization point (C'C + eps I).
_GRAMIAN_REGULARIZATION = 1e-9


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


def _cost(p: DiscretePeriodicSystem, Fb: np.ndarray) -> float:
    """Squared H2 norm of the loop with gain Fb (inf if unstable)."""
    A, B, C, D = closed_loop_matrices(p, Fb)
    return float(h2_norm(DiscretePeriodicSystem(A, B, C, D))) ** 2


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
) -> LMIDesignResult:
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
    LMIDesignResult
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
# Several models, one gain: the driver and its named steps
# ---------------------------------------------------------------------------------------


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
    step: str = "auto",
) -> LMIDesignResult:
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
    step : {"auto", "exact", "sdp"}
        How each convex step is solved.  ``"sdp"``: the SDP of
        :func:`~lmi.formulations.static_output_feedback.multimodel_sof_lmi` by ``solver``
        (on truncations with ``step_order``).  ``"exact"``: the same step's optimum by
        :func:`lmi.design.sof_exact_step.exact_sof_step` on the full models (no solver, no
        truncation; ``step_order`` must be None), every accepted gain with its certificates
        (``details["history"][j]["certificates"]``: smallest relative eigenvalue of each LMI
        family per model) and a guaranteed worst case that does not increase.  ``"auto"``:
        ``"sdp"`` with ``step_order``, else ``"exact"`` when the full SDP's estimated memory
        (:func:`lmi.backends.solvers.estimated_memory_of_blocks`) exceeds the share of the
        available memory the memory guard allows (``MEMORY_FRACTION``), else ``"sdp"``.

    Returns
    -------
    LMIDesignResult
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
        ``details["stopped"]`` as in :func:`lmi_static_output_feedback`; ``details["step"]``:
        ``"exact"``, ``"sdp"`` or ``"sdp (truncated)"``; with the exact step every history
        row has ``h2_guaranteed`` (:math:`\sqrt{\max_iv_i}`, non-increasing over accepted rows),
        ``certificates`` and ``step_time_s``.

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
    models = check_sof_models(plant, vertices)
    check_solver(solver)
    max_iter = positive_integer("max_iter", max_iter)
    if step_order is not None:
        step_order = positive_integer("step_order", step_order)
    step = choose_step(models, step, step_order)
    if time_budget is not None:
        instance("time_budget", time_budget, numbers.Real, "a positive number of seconds")
        time_budget = positive_number("time_budget", time_budget)
    t0 = time.perf_counter()
    loops = [_loop_plant(p) for p in models]
    Fb, used = sof_start(plant, loops, start, constant=constant)
    run = _Iteration.at_start(Fb, [_cost(lp, Fb) for lp in loops], used)
    _iterate(run, loops, constant=constant, max_iter=max_iter, tol=tol, solver=solver, settings=settings,
             balance=balance, step_order=step_order, time_budget=time_budget, t0=t0, step=step)
    return _result(plant, models, loops, run, constant=constant, solver=solver, step_order=step_order, t0=t0, step=step)


def choose_step(models, step: str, step_order: int | None) -> str:
    """The step actually used: ``"exact"`` or ``"sdp"`` (``step`` of :func:`multimodel_static_output_feedback`).

    Raises :class:`~periodic.errors.InvalidArgumentError` naming ``step`` for an unknown
    name or for ``"exact"`` with a ``step_order`` (the exact step needs no truncation).
    """
    if step not in _STEPS:
        raise InvalidArgumentError("step", f"must be one of {_STEPS}, got {step!r}")
    if step == "exact" and step_order is not None:
        raise InvalidArgumentError("step", "'exact' works on the full models; step_order is for step='sdp'")
    if step != "auto":
        return step
    if step_order is not None:
        return "sdp"
    sizes = []
    for p in models:
        n, mw, pz = p.n_states, p.n_disturbances, p.n_performance
        sizes += [2 * n + pz, mw + n + pz, n] * p.period
    # the memory guard of the SDP path refuses above this fraction (lmi.backends.solvers)
    return "exact" if estimated_memory_of_blocks(sizes) > MEMORY_FRACTION * available_memory() else "sdp"


@dataclass(frozen=True)
class SOFStep:
    r"""One solved convex step: the new loop gain and what the SDP guarantees for it.

    Attributes
    ----------
    F : ndarray, shape (N, m, p)
        The step's loop gain :math:`\bar F` (of the :math:`D_{22}`-free plants).
    bounds : list of float
        Per model, :math:`\sum_k\operatorname{tr}W^{(i)}_k` (guaranteed squared H2 norm on
        the models the step was posed on).
    gamma : float
        The step's optimal value (:math:`\gamma`, or the single model's bound).
    solution : SDPSolution or ExactSOFStep
        The SDP solution, or the exact step (with its certificates).
    """

    F: np.ndarray
    bounds: list
    gamma: float
    solution: object


@dataclass
class _Iteration:
    """The state of the iteration: current gain, its certified and guaranteed costs, history."""

    Fb: np.ndarray
    J: list  # certified squared H2 norm per model
    bounds: list  # guaranteed squared cost per model of the current gain (exact gramians at the start)
    start: str
    start_h2: list
    history: list = field(default_factory=list)
    gamma: float | None = None
    last: object = None  # SDPSolution or ExactSOFStep of the last step
    stopped: str = "max_iter"

    @classmethod
    def at_start(cls, Fb: np.ndarray, J: list, used: str) -> "_Iteration":
        bad = [i for i, j in enumerate(J) if not math.isfinite(j)]
        if bad:
            raise NotStabilizingError(
                f"the start gain ({used}) does not stabilize model(s) {bad} of {len(J)}; a multi-model "
                "design needs a gain that stabilizes every model"
            )
        start_h2 = [math.sqrt(j) for j in J]
        history = [{"iteration": 0, "lmi_h2": None, "lmi_h2_models": None, "h2_models": list(start_h2), "h2": max(start_h2),
                    "h2_guaranteed": max(start_h2)}]
        return cls(Fb, list(J), list(J), used, start_h2, history)


def sof_start(plant: DiscretePeriodicSystem, loops, start, *, constant: bool) -> tuple[np.ndarray, str]:
    """The start loop gain and how it was obtained (``"state-feedback"``, ``"pof"``, ``"given"``).

    Parameters
    ----------
    plant : DiscretePeriodicSystem
        The nominal plant (with its :math:`D_{22}`).
    loops : list of DiscretePeriodicSystem
        The :math:`D_{22}`-free loop plants of every model (the nominal one first).
    start : {"auto", "pof", "state-feedback"} or array_like
        As in :func:`multimodel_static_output_feedback`.
    constant : bool

    Raises
    ------
    InvalidArgumentError
        A malformed ``start``.
    NotStabilizingError
        ``start="state-feedback"`` and the projection does not stabilize every model.
    """
    N, m, py = plant.period, plant.ncon, plant.nmeas
    if not isinstance(start, str):
        F0 = np.asarray(start, dtype=float)
        if F0.shape == (m, py):
            F0 = np.broadcast_to(F0, (N, m, py)).copy()
        if F0.shape != (N, m, py) or not np.all(np.isfinite(F0)):
            raise InvalidArgumentError("start", f"must be a finite gain of shape ({m}, {py}) or ({N}, {m}, {py})")
        if constant and not np.allclose(F0, F0[0], rtol=0.0, atol=1e-12 * max(1.0, float(np.max(np.abs(F0))))):
            raise InvalidArgumentError("start", "must be a constant gain when constant=True")
        return _to_loop_gain(plant, F0), "given"
    if start not in _STARTS:
        raise InvalidArgumentError("start", f"must be one of {_STARTS} or a gain array, got {start!r}")
    if start in ("auto", "state-feedback"):
        cand = _state_feedback_start(loops[0], constant)
        Jc = [_cost(lp, cand) for lp in loops]
        if all(math.isfinite(j) for j in Jc):
            return cand, "state-feedback"
        if start == "state-feedback":
            bad = [i for i, j in enumerate(Jc) if not math.isfinite(j)]
            raise NotStabilizingError(
                f"the projection of the nominal optimal state feedback on the measurements does not "
                f"stabilize model(s) {bad}; use start='pof' or give a gain"
            )
    return _to_loop_gain(plant, periodic_output_feedback(plant, constant=constant).controller["F"]), "pof"


def _step_models(loops, Fb: np.ndarray, *, balance: bool, step_order: int | None) -> list[DiscretePeriodicSystem]:
    """The plants a step is posed on: balanced loops, or loop-balanced truncations at Fb."""
    out = []
    for lp in loops:
        if step_order is not None and lp.n_states > step_order:
            out.append(loop_balanced_truncation(lp, Fb, int(step_order)))
        else:
            out.append(scale_states(lp, balancing_scaling(lp) if balance else np.ones(lp.n_states)))
    return out


def linearization_point(p: DiscretePeriodicSystem, Fb: np.ndarray) -> np.ndarray:
    r""":math:`\bar P_k`: the observability gramian of the loop at Fb, :math:`\bar P_k = A_{cl}^T\bar P_{k^+}A_{cl} + C_{cl}^TC_{cl} + \epsilon I`.

    The tiny :math:`\epsilon` (1e-9 relative to :math:`C_{cl}^TC_{cl}`) keeps :math:`\bar P_k`
    positive definite when some states are unobserved.
    """
    A, _, C, _ = closed_loop_matrices(p, Fb)
    CtC = _tr(C) @ C
    eps = _GRAMIAN_REGULARIZATION * max(1.0, float(np.max(np.abs(CtC))))
    return periodic_lyapunov_reverse(A, CtC + eps * np.eye(p.n_states))


def sof_step(step_models, Fb: np.ndarray, *, constant: bool, solver: str, settings: dict | None) -> SOFStep:
    """One convex step on ``step_models`` linearized at the loop gain Fb: build, solve, read.

    Raises whatever the solve raises (:class:`~lmi.errors.InfeasibleLMIError`,
    :class:`~lmi.errors.InaccurateSolveError`, :class:`~lmi.errors.ProblemTooLargeError`).
    """
    N, m, py = Fb.shape
    Pbars = [linearization_point(ps, Fb) for ps in step_models]
    sdp, Fvars, Wvars, gamma = multimodel_sof_lmi(step_models, Pbars, constant=constant)
    sol = solve_sdp(sdp, solver, settings=settings)
    Fnew = np.broadcast_to(sol[Fvars[0]], (N, m, py)).copy() if constant else np.stack([sol[f] for f in Fvars])
    bounds = [float(sum(np.trace(sol[w]) for w in Wi)) for Wi in Wvars]
    gam = float(sol.objective) if gamma is None else float(sol[gamma][0, 0])
    return SOFStep(Fnew, bounds, gam, sol)


def exact_step(step_models, Fb: np.ndarray, *, constant: bool) -> SOFStep:
    """One exact convex step (:func:`lmi.design.sof_exact_step.exact_sof_step`) at the gramians of Fb.

    Raises :class:`~periodic.errors.SelfCheckError` when a certificate fails, or the errors of
    the exact step.
    """
    Pbars = [linearization_point(ps, Fb) for ps in step_models]
    ex = exact_sof_step(step_models, Pbars, Fb, constant=constant)
    return SOFStep(ex.F, list(ex.values), ex.gamma, ex)


def accept_step(J: list, Jnew: list) -> tuple[bool, float]:
    """Whether a step is accepted (every model stable, worst case not increased) and its decrease.

    The decrease is relative, on the worst-case squared H2 norm; a rejected step has
    decrease 0.
    """
    worst, worst_new = max(J), max(Jnew)
    if not all(math.isfinite(j) for j in Jnew) or worst_new > worst * (1 + 1e-9):
        return False, 0.0
    return True, (worst - worst_new) / worst


def _iterate(run: _Iteration, loops, *, constant, max_iter, tol, solver, settings, balance, step_order, time_budget, t0,
             step="sdp"):
    r"""The convex steps, from ``run``'s start gain; updates ``run`` in place (module docstring).

    An exact step is accepted only if, besides the certified worst case, its guaranteed worst
    case :math:`\max_iv_i` does not increase.
    """
    scaled = _step_models(loops, run.Fb, balance=balance, step_order=None) if step_order is None else None
    step_time = 0.0
    for it in range(1, int(max_iter) + 1):
        if time_budget is not None and it > 1 and time.perf_counter() - t0 + step_time > time_budget:
            run.stopped = f"time budget ({time_budget:g} s)"
            return
        ts = time.perf_counter()
        try:
            models = scaled if step_order is None else _step_models(loops, run.Fb, balance=balance, step_order=step_order)
            if step == "exact":
                new = exact_step(models, run.Fb, constant=constant)
            else:
                new = sof_step(models, run.Fb, constant=constant, solver=solver, settings=settings)
        except (NumericalError, MemoryError, np.linalg.LinAlgError) as exc:
            if run.last is None:
                raise
            run.stopped = f"step {it} failed ({type(exc).__name__}: {exc}); the result is the last certified gain"
            return
        Jnew = [_cost(lp, new.F) for lp in loops]
        row = {
            "iteration": it,
            "lmi_h2": math.sqrt(max(new.gamma, 0.0)),
            "lmi_h2_models": [math.sqrt(max(w, 0.0)) for w in new.bounds],
            "h2_models": [math.sqrt(j) for j in Jnew],
            "h2": math.sqrt(max(Jnew)),
        }
        if step == "exact":
            row["h2_guaranteed"] = math.sqrt(max(new.gamma, 0.0))
            row["certificates"] = [c.summary() for c in new.solution.certificates]
            row["step_time_s"] = new.solution.time_s
        run.history.append(row)
        run.last = new.solution
        accepted, decrease = accept_step(run.J, Jnew)
        if accepted and step == "exact":
            accepted = new.gamma <= max(run.bounds) * (1 + 1e-9)
        if not accepted:
            run.history[-1]["rejected"] = True
            run.stopped = "no decrease"
            return
        run.Fb, run.J, run.bounds, run.gamma = new.F, Jnew, new.bounds, new.gamma
        step_time = time.perf_counter() - ts
        if decrease < tol:
            run.stopped = "converged"
            return


def certify_models(models, F: np.ndarray, J: list, bounds: list, *, exact: bool, rtol: float) -> list[dict]:
    r"""Certify the gain F on every model; check each against its guaranteed cost.

    Parameters
    ----------
    models : list of DiscretePeriodicSystem
        The generalized plants (with their :math:`D_{22}`).
    F : ndarray, shape (N, m, p)
    J : list of float
        The iteration's certified squared H2 norms of F (checked again, to 1e-8).
    bounds : list of float
        Guaranteed squared H2 norms of the step that gave F.
    exact : bool
        Whether the steps were posed on the full models (else the guarantees hold for the
        truncations only and are not checked).
    rtol : float
        Solver tolerance.

    Returns
    -------
    list of dict
        Per model ``index``, ``n_states``, ``h2_certified``, ``spectral_radius``,
        ``h2_guaranteed`` (None when not ``exact``).

    Raises
    ------
    SelfCheckError
        A model's certified H2 norm exceeds its guaranteed cost, or disagrees with J.
    """
    rows = []
    for i, (p, b) in enumerate(zip(models, bounds)):
        cert_i = certify(static_output_feedback_loop(p, F), math.sqrt(J[i]), rtol=1e-8)
        if exact and cert_i.h2**2 > max(b, 0.0) * (1 + 2 * rtol) + 1e-12:
            raise SelfCheckError(f"model {i}: certified H2^2 {cert_i.h2**2:.8g} exceeds its guaranteed cost {b:.8g}")
        rows.append(
            {
                "index": i,
                "n_states": p.n_states,
                "h2_certified": cert_i.h2,
                "spectral_radius": cert_i.spectral_radius,
                "h2_guaranteed": math.sqrt(max(b, 0.0)) if exact else None,
            }
        )
    return rows


def _result(plant, models, loops, run: _Iteration, *, constant, solver, step_order, t0, step="sdp") -> LMIDesignResult:
    """Certify the final gain and assemble the result (the report of the iteration)."""
    F = _from_loop_gain(plant, run.Fb)
    exact = step_order is None or all(lp.n_states <= step_order for lp in loops)
    rtol = _EXACT_RTOL if step == "exact" else CERTIFICATE_RTOL[solver]
    rows = certify_models(models, F, run.J, run.bounds, exact=exact, rtol=rtol)
    for row, h2 in zip(rows, run.start_h2):
        row["h2_start"] = h2
    closed = static_output_feedback_loop(plant, F)
    cert = certify(closed, math.sqrt(run.J[0]), rtol=1e-8)
    last = run.last
    report = last.report() if last is not None else {"name": solver, "status": "no step"}
    report["iterations_outer"] = len(run.history) - 1
    report["time_s"] = time.perf_counter() - t0
    report["formulation"] = report.get("sizes", {}).get("name", "")
    objective = math.sqrt(max(run.gamma, 0.0)) if run.gamma is not None and exact else math.sqrt(max(run.J))
    details = {
        "start": run.start,
        "start_h2": run.start_h2[0],
        "start_h2_models": run.start_h2,
        "constant_gain": bool(constant),
        "n_models": len(models),
        "models": rows,
        "worst_case_h2": math.sqrt(max(run.J)),
        "lmi_bound": (
            "upper (guaranteed cost at every model)" if exact else
            f"guaranteed costs hold for the {step_order}-state truncations; full models: Lyapunov certificate"
        ),
        "step_order": step_order,
        "step": "sdp (truncated)" if not exact else step,
        "history": run.history,
        "stopped": run.stopped,
    }
    return LMIDesignResult(
        "pof-lmi", {"F": F}, closed, float(h2_norm(plant.performance_channel())), objective, cert, report, details,
        formulation="convex-concave iterations on cone-complementarity blocks, worst case over models",
        reference="Dinh, Gumussoy, Michiels & Diehl, IEEE TAC 57(6), 2012",
    )

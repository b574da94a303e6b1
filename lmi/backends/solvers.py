r"""The solver layer: one call, several back ends, typed failures, reported statistics.

``solve_sdp(sdp, solver=...)`` with

============== =============================================================== ===========
``solver``     path                                                            accuracy
============== =============================================================== ===========
``clarabel``   Clarabel on the sparse conic data assembled by                  ~1e-8
               :mod:`lmi.backends.sparse_clarabel` (the default)
``clarabel-    Clarabel through cvxpy's canonicalization (:mod:`lmi.cvxpy_     ~1e-8
cvxpy``        model`); the modelling-layer path, and the benchmark baseline
``cvxopt``     CVXOPT's ``conelp`` through cvxpy, LDL-based KKT solver         ~1e-8
               (``kktsolver="robust"``: cvxpy's default Cholesky of the normal
               equations loses the dual residual on these degenerate LMIs)
``scs``        SCS (first order) through cvxpy, ``eps_abs = eps_rel = 1e-7``   ~1e-5
``structured`` CVXOPT's ``conelp`` on the same sparse conic data, with the     ~1e-8
               block normal-equation KKT solver of :mod:`lmi.backends.
               structured` (block graph of the periodic coupling, iterative
               refinement on the full KKT system); needs CVXOPT installed
============== =============================================================== ===========

The accuracy column is the relative accuracy of the optimal value one can expect on the
periodic H2 LMIs (measured in the tests); :data:`OBJECTIVE_RTOL` holds it for callers
that compare objectives.  Statuses are mapped to three outcomes:

* ``"solved"`` (Clarabel ``Solved``, cvxpy ``optimal``) and ``"almost solved"``
  (Clarabel ``AlmostSolved``, cvxpy ``optimal_inaccurate``: reduced tolerances met) are
  returned; the design layer certifies every solution independently, so a reduced-
  accuracy solution is used only when its certificate agrees with its objective;
* certificates of infeasibility raise :class:`~lmi.errors.InfeasibleLMIError` saying
  whether the primal or the dual problem is infeasible;
* everything else (iteration/time limits, numerical errors, insufficient progress)
  raises :class:`~lmi.errors.InaccurateSolveError`.

Memory guard: an interior-point method keeps, per PSD cone of svec dimension
:math:`t = d(d+1)/2`, a dense :math:`t\times t` block of its KKT system.  Measured with
Clarabel on the lifted state-feedback LMIs, the peak resident memory is about
:data:`BYTES_PER_KKT_ENTRY` bytes per entry of :math:`\sum_i t_i^2` (1.2 GB at
:math:`\sum t_i^2` = 1.9e7, 5.2 GB at 9.8e7).  Before an interior-point solve
(Clarabel, CVXOPT) that estimate is compared with the memory the machine has available,
and a problem that would not fit raises :class:`~lmi.errors.ProblemTooLargeError`
naming the largest blocks -- instead of the operating system killing the process.
The structured path keeps no dense cone blocks; its estimate is the size of its block
factor (:attr:`lmi.backends.structured.StructuredPlan.memory_bytes`).
``settings={"memory_check": False}`` skips the check.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from periodic.errors import InvalidArgumentError

from lmi.errors import InaccurateSolveError, InfeasibleLMIError, ProblemTooLargeError
from lmi.problem import SDP, Variable

__all__ = [
    "SOLVERS",
    "OBJECTIVE_RTOL",
    "SDPSolution",
    "solve_sdp",
    "check_solver",
    "estimated_memory",
    "estimated_memory_of_blocks",
    "available_memory",
    "check_memory",
    "MEMORY_LEVERS",
]

SOLVERS = ("clarabel", "clarabel-cvxpy", "cvxopt", "scs", "structured")

#: Relative accuracy of the optimal value reached by each solver on the periodic LMIs.
OBJECTIVE_RTOL = {"clarabel": 1e-6, "clarabel-cvxpy": 1e-6, "cvxopt": 1e-6, "scs": 1e-3, "structured": 1e-6}

_CLARABEL_STATUS = {
    "Solved": "solved",
    "AlmostSolved": "almost solved",
    "PrimalInfeasible": "primal",
    "AlmostPrimalInfeasible": "primal",
    "DualInfeasible": "dual",
    "AlmostDualInfeasible": "dual",
}

_CVXPY_STATUS = {
    "optimal": "solved",
    "optimal_inaccurate": "almost solved",
    "infeasible": "primal",
    "infeasible_inaccurate": "primal",
    "unbounded": "dual",
    "unbounded_inaccurate": "dual",
}

#: Fraction of the available memory a solve may use (the memory guard and the choices of
#: formulation and path that must agree with it).
MEMORY_FRACTION = 0.8

_CONELP_STATUS = {"optimal": "solved", "primal infeasible": "primal", "dual infeasible": "dual"}

#: A CVXOPT ``unknown`` (stopped early) whose relative gap and residuals are below this
#: is reported as ``"almost solved"`` (Clarabel's reduced tolerances are 1e-5 .. 5e-5).
ALMOST_SOLVED_TOL = 5e-6

_CVXPY_DEFAULTS = {
    "scs": {"eps_abs": 1e-7, "eps_rel": 1e-7, "max_iters": 200_000},
    "cvxopt": {"kktsolver": "robust", "abstol": 1e-9, "reltol": 1e-9, "feastol": 1e-9, "max_iters": 200},
    "clarabel-cvxpy": {},
}


@dataclass(frozen=True)
class SDPSolution:
    """A solved :class:`~lmi.problem.SDP`.

    Attributes
    ----------
    values : dict
        Variable -> optimal value (symmetric variables as full matrices).
    lmi_duals : list of ndarray
        Dual matrix of each LMI of ``sdp.lmis`` (in order).
    objective : float
        Optimal value of the SDP objective (including its constant).
    status : str
        ``"solved"`` or ``"almost solved"``.
    raw_status : str
        The solver's own status.
    solver : str
        Name in :data:`SOLVERS`.
    iterations : int or None
        None when the back end does not report it (CVXOPT through cvxpy).
    solve_time_s : float
        Time inside the solver (NaN when the back end does not report it).
    setup_time_s : float
        Assembly (direct) or cvxpy compilation time (NaN when unknown).
    total_time_s : float
        Wall-clock time of the whole call.
    sizes : dict
        :meth:`~lmi.problem.SDP.summary` of the problem.
    """

    values: dict
    lmi_duals: list
    objective: float
    status: str
    raw_status: str
    solver: str
    iterations: int | None
    solve_time_s: float
    setup_time_s: float
    total_time_s: float
    sizes: dict = field(default_factory=dict)

    def __getitem__(self, var: Variable) -> np.ndarray:
        return self.values[var]

    def report(self) -> dict:
        """The ``solver`` entry of a design result."""
        return {
            "name": self.solver,
            "status": self.status,
            "raw_status": self.raw_status,
            "iterations": self.iterations,
            "time_s": self.total_time_s,
            "solve_time_s": self.solve_time_s,
            "setup_time_s": self.setup_time_s,
            "sizes": self.sizes,
        }


def check_solver(solver: str) -> str:
    """Validate a solver name (``InvalidArgumentError`` naming ``solver``)."""
    if solver not in SOLVERS:
        raise InvalidArgumentError("solver", f"unknown solver {solver!r} (available: {', '.join(SOLVERS)})")
    return solver


#: Peak resident bytes per entry of sum_i t_i^2 (module docstring; measured: 53-60).
BYTES_PER_KKT_ENTRY = 64.0
_BASE_BYTES = 3e8


#: The library arguments that make the PSD blocks smaller, and what they do (named in
#: :class:`~lmi.errors.ProblemTooLargeError`; ``studio`` translates them into flags).
MEMORY_LEVERS = {
    "segments": "state feedback (lmi_state_feedback): more lifted segments, segments=S",
    "step_order": "static output feedback (multimodel_static_output_feedback): steps on truncations, step_order=r",
}


def estimated_memory_of_blocks(sizes) -> float:
    """Estimated peak memory (bytes) of an interior-point solve with PSD blocks of these sizes."""
    d = np.asarray(list(sizes), dtype=float)
    t = d * (d + 1) / 2
    return _BASE_BYTES + BYTES_PER_KKT_ENTRY * float(np.sum(t * t))


def estimated_memory(sdp: SDP) -> float:
    """Estimated peak memory (bytes) of an interior-point solve of ``sdp`` (module docstring)."""
    return estimated_memory_of_blocks(l.size for l in sdp.lmis)


def available_memory() -> float:
    """Bytes of memory available to a new solve (``MemAvailable``; inf when unknown)."""
    return _available_memory()


def _available_memory() -> float:
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    import os

    try:
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return math.inf


def check_memory(sdp: SDP, solver: str) -> None:
    """Raise :class:`~lmi.errors.ProblemTooLargeError` if the solve would not fit in memory."""
    estimate, available = estimated_memory(sdp), _available_memory()
    if estimate <= MEMORY_FRACTION * available:
        return
    sizes = sorted((l.size for l in sdp.lmis), reverse=True)
    raise ProblemTooLargeError(
        f"{sdp.name}: an interior-point solve ({solver}) needs about {estimate / 2**30:.1f} GiB, "
        f"{available / 2**30:.1f} GiB are available ({len(sizes)} PSD blocks, largest {sizes[:5]})",
        estimate_bytes=estimate,
        available_bytes=available,
        levers=MEMORY_LEVERS,
    )


def _outcome(kind: str | None, raw: str, name: str, sdp: SDP) -> str:
    if kind in ("solved", "almost solved"):
        return kind
    if kind == "primal":
        raise InfeasibleLMIError(f"{sdp.name}: the LMIs are infeasible ({name})", which="primal", status=raw)
    if kind == "dual":
        raise InfeasibleLMIError(
            f"{sdp.name}: the dual problem is infeasible -- the objective is unbounded below ({name})",
            which="dual",
            status=raw,
        )
    raise InaccurateSolveError(f"{sdp.name}: {name} did not reach a solution", status=raw)


def _solve_direct(sdp: SDP, settings: dict) -> SDPSolution:
    from lmi.backends.sparse_clarabel import compile_sdp, solve_conic

    t0 = time.perf_counter()
    form = compile_sdp(sdp)
    try:
        run = solve_conic(form, settings)
    except ValueError as exc:
        raise InvalidArgumentError("settings", str(exc)) from None
    status = _outcome(_CLARABEL_STATUS.get(run.status), run.status, "clarabel", sdp)
    return _conic_solution(sdp, form, run, status, "clarabel", form.assembly_time_s, t0)


def _conic_solution(sdp: SDP, form, run, status: str, solver: str, setup_s: float, t0: float) -> SDPSolution:
    """The :class:`SDPSolution` of a solve of the sparse conic form (Clarabel or structured)."""
    return SDPSolution(
        values=form.unpack(run.x),
        lmi_duals=form.lmi_duals(run.z),
        objective=run.objective,
        status=status,
        raw_status=run.status,
        solver=solver,
        iterations=run.iterations,
        solve_time_s=run.solve_time_s,
        setup_time_s=setup_s,
        total_time_s=time.perf_counter() - t0,
        sizes=sdp.summary(),
    )


def _solve_cvxpy(sdp: SDP, solver: str, settings: dict) -> SDPSolution:
    import cvxpy as cp

    from lmi.backends.cvxpy_model import to_cvxpy

    t0 = time.perf_counter()
    problem, variables, lmi_constraints = to_cvxpy(sdp)
    opts = dict(_CVXPY_DEFAULTS[solver])
    opts.update(settings)
    name = {"clarabel-cvxpy": cp.CLARABEL, "scs": cp.SCS, "cvxopt": cp.CVXOPT}[solver]
    try:
        with warnings.catch_warnings():
            # cvxpy warns on optimal_inaccurate; the status is reported and certified instead
            warnings.filterwarnings("ignore", message="Solution may be inaccurate", category=UserWarning)
            problem.solve(solver=name, **opts)
    except cp.error.SolverError as exc:
        raise InaccurateSolveError(f"{sdp.name}: {solver} failed ({exc})", status="solver_error") from None
    except TypeError as exc:
        raise InvalidArgumentError("settings", str(exc)) from None
    except (ArithmeticError, ValueError) as exc:
        # e.g. CVXOPT's ZeroDivisionError inside its line search on a degenerate problem:
        # a failed solve, reported as such, not a crash of the caller.
        raise InaccurateSolveError(
            f"{sdp.name}: {solver} failed ({type(exc).__name__}: {exc})", status="solver_error"
        ) from None
    total = time.perf_counter() - t0
    status = _outcome(_CVXPY_STATUS.get(problem.status), str(problem.status), solver, sdp)
    stats = problem.solver_stats
    solve_time = float(stats.solve_time) if stats.solve_time is not None else math.nan
    duals = []
    for con in lmi_constraints:
        d = con.dual_value
        duals.append(np.atleast_2d(np.asarray(d, dtype=float)) if d is not None else None)
    return SDPSolution(
        values={v: np.asarray(x.value, dtype=float).reshape(v.shape) for v, x in variables.items()},
        lmi_duals=duals,
        objective=float(problem.value),
        status=status,
        raw_status=str(problem.status),
        solver=solver,
        iterations=int(stats.num_iters) if stats.num_iters is not None else None,
        solve_time_s=solve_time,
        setup_time_s=total - solve_time if math.isfinite(solve_time) else math.nan,
        total_time_s=total,
        sizes=sdp.summary(),
    )


def _structured_kind(run) -> str | None:
    kind = _CONELP_STATUS.get(run.status)
    if kind is None and run.status == "unknown":
        worst = max(abs(run.info["gap_rel"]), run.info["res_primal"], run.info["res_dual"])
        if math.isfinite(worst) and worst <= ALMOST_SOLVED_TOL:
            kind = "almost solved"
    return kind


def _solve_structured(sdp: SDP, settings: dict, memory_check: bool) -> SDPSolution:
    from lmi.backends import structured
    from lmi.backends.sparse_clarabel import compile_sdp

    if not structured.available():
        raise InvalidArgumentError("solver", "'structured' needs CVXOPT (pip install cvxopt)")
    t0 = time.perf_counter()
    form = compile_sdp(sdp)
    plan = structured.plan_sdp(sdp)
    if memory_check:
        available = _available_memory()
        if plan.memory_bytes > MEMORY_FRACTION * available:
            raise ProblemTooLargeError(
                f"{sdp.name}: the structured interior-point solve needs about {plan.memory_bytes / 2**30:.1f} GiB, "
                f"{available / 2**30:.1f} GiB are available (block factor of {plan.ordering.entries} scalars)",
                estimate_bytes=plan.memory_bytes,
                available_bytes=available,
                levers=MEMORY_LEVERS,
            )
    setup = time.perf_counter() - t0
    try:
        run = structured.solve_structured(form, plan, settings)
    except ValueError as exc:
        raise InvalidArgumentError("settings", str(exc)) from None
    except ArithmeticError as exc:
        raise InaccurateSolveError(f"{sdp.name}: structured failed ({type(exc).__name__}: {exc})", status="solver_error") from None
    status = _outcome(_structured_kind(run), run.status, "structured", sdp)
    return _conic_solution(sdp, form, run, status, "structured", setup, t0)


def solve_sdp(sdp: SDP, solver: str = "clarabel", *, settings: dict | None = None) -> SDPSolution:
    """Solve ``sdp`` (see the module docstring for the back ends and the statuses).

    Parameters
    ----------
    sdp : SDP
    solver : {"clarabel", "clarabel-cvxpy", "cvxopt", "scs", "structured"}
    settings : dict, optional
        Solver settings (Clarabel setting names, cvxpy ``solve`` keywords for the cvxpy
        back ends, ``conelp`` options for ``"structured"``), overriding the defaults.

    Raises
    ------
    InfeasibleLMIError, InaccurateSolveError
        See the module docstring.
    ProblemTooLargeError
        The interior-point solve would not fit in the available memory.
    InvalidArgumentError
        Unknown solver or setting.
    """
    check_solver(solver)
    settings = dict(settings or {})
    memory_check = settings.pop("memory_check", True)
    if solver == "structured":
        return _solve_structured(sdp, settings, memory_check)
    if memory_check and solver != "scs":
        check_memory(sdp, solver)
    if solver == "clarabel":
        return _solve_direct(sdp, settings)
    return _solve_cvxpy(sdp, solver, settings)

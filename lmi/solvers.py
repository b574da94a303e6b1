"""The solver layer: one call, several back ends, typed failures, reported statistics.

``solve_sdp(sdp, solver=...)`` with

============== =============================================================== ===========
``solver``     path                                                            accuracy
============== =============================================================== ===========
``clarabel``   Clarabel on the sparse conic data assembled by                  ~1e-8
               :mod:`lmi.sparse_clarabel` (the default)
``clarabel-    Clarabel through cvxpy's canonicalization (:mod:`lmi.cvxpy_     ~1e-8
cvxpy``        model`); the modelling-layer path, and the benchmark baseline
``cvxopt``     CVXOPT's ``conelp`` through cvxpy, LDL-based KKT solver         ~1e-8
               (``kktsolver="robust"``: cvxpy's default Cholesky of the normal
               equations loses the dual residual on these degenerate LMIs)
``scs``        SCS (first order) through cvxpy, ``eps_abs = eps_rel = 1e-7``   ~1e-5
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
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from periodic.errors import InvalidArgumentError

from .errors import InaccurateSolveError, InfeasibleLMIError
from .problem import SDP, Variable

__all__ = ["SOLVERS", "OBJECTIVE_RTOL", "SDPSolution", "solve_sdp", "check_solver"]

SOLVERS = ("clarabel", "clarabel-cvxpy", "cvxopt", "scs")

#: Relative accuracy of the optimal value reached by each solver on the periodic LMIs.
OBJECTIVE_RTOL = {"clarabel": 1e-6, "clarabel-cvxpy": 1e-6, "cvxopt": 1e-6, "scs": 1e-3}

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
    from .sparse_clarabel import compile_sdp, solve_conic

    t0 = time.perf_counter()
    form = compile_sdp(sdp)
    try:
        run = solve_conic(form, settings)
    except ValueError as exc:
        raise InvalidArgumentError("settings", str(exc)) from None
    status = _outcome(_CLARABEL_STATUS.get(run.status), run.status, "clarabel", sdp)
    return SDPSolution(
        values=form.unpack(run.x),
        lmi_duals=form.lmi_duals(run.z),
        objective=run.objective,
        status=status,
        raw_status=run.status,
        solver="clarabel",
        iterations=run.iterations,
        solve_time_s=run.solve_time_s,
        setup_time_s=form.assembly_time_s,
        total_time_s=time.perf_counter() - t0,
        sizes=sdp.summary(),
    )


def _solve_cvxpy(sdp: SDP, solver: str, settings: dict) -> SDPSolution:
    import cvxpy as cp

    from .cvxpy_model import to_cvxpy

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


def solve_sdp(sdp: SDP, solver: str = "clarabel", *, settings: dict | None = None) -> SDPSolution:
    """Solve ``sdp`` (see the module docstring for the back ends and the statuses).

    Parameters
    ----------
    sdp : SDP
    solver : {"clarabel", "clarabel-cvxpy", "cvxopt", "scs"}
    settings : dict, optional
        Solver settings (Clarabel setting names, or cvxpy ``solve`` keywords for the
        cvxpy back ends), overriding the defaults.

    Raises
    ------
    InfeasibleLMIError, InaccurateSolveError
        See the module docstring.
    InvalidArgumentError
        Unknown solver or setting.
    """
    check_solver(solver)
    settings = dict(settings or {})
    if solver == "clarabel":
        return _solve_direct(sdp, settings)
    return _solve_cvxpy(sdp, solver, settings)

"""Entry point of the LMI design methods for the command line (``pstudio design --method``).

:func:`run_lmi_design` dispatches

================ ======================================================================
``lmi``          H2 state feedback by LMI: ``form=auto`` (default; the Riccati-inequality
                 LMI on the partition of the period that is fastest at the solver's
                 accuracy, :func:`lmi.design.selection.choose_state_feedback_formulation`,
                 reported in ``solver.formulation``), ``form=riccati`` (the cyclic periodic
                 Riccati inequality, blocks n + m) or ``form=dual`` (the (X, Y, W) LMIs of
                 De Souza & Trofino) -- :func:`lmi.design.state_feedback.lmi_state_feedback`;
                 ``max_control_variance=v`` bounds the mean-square control (``per_step=true``:
                 at every step) -- :func:`lmi.design.constrained.control_variance_state_feedback`
``lmi-lifted``   the same through the lifted Riccati-inequality LMI; ``segments=S``
                 splits the period into S lifted segments (default 1, the whole period;
                 for large n a few segments, e.g. 4 for N = 28, are faster and better
                 conditioned -- ``benchmarks/lmi.py``)
``pof-lmi``      static output feedback by convex--concave LMI iterations;
                 ``constant=true`` for one gain, ``start=auto|pof|state-feedback`` (or a
                 gain array, from Python), ``max_iter`` --
                 :func:`lmi.design.static_output_feedback.lmi_static_output_feedback`; with
                 ``vertices=[plant_1, ...]`` (passed by the caller; state dimensions may
                 differ) one gain with a worst-case guaranteed H2 cost over the plant and
                 the vertices --
                 :func:`lmi.design.static_output_feedback.multimodel_static_output_feedback`;
                 ``step=auto|exact|sdp``: each convex step solved exactly on the full
                 plants by its fixed-point reduction (``exact``,
                 :func:`lmi.design.sof_exact_step.exact_sof_step`) or as the step SDP
                 (``sdp``); ``auto`` (default) takes the SDP when it fits in memory;
                 ``step_order=r`` poses each SDP step on r-state loop-balanced truncations
                 (guarantees on the truncations only), ``time_budget=s`` seconds
``robust-lmi``   H2 guaranteed cost over the polytope ``vertices=[plant_1, ...]`` (passed
                 by the caller) -- :func:`lmi.design.robust.robust_state_feedback`
``hinf``         H-infinity state feedback by the cyclic periodic bounded-real LMIs:
                 minimal gamma, or ``gamma=G`` to achieve G --
                 :func:`lmi.design.hinf.hinf_state_feedback`; the closed-loop norm is
                 certified by the proved bracket of
                 :func:`periodic.analysis.hinf.discrete_hinf_norm` (``hinf_closed_loop``)
``h2-hinf``      mixed H2/H-infinity: the H2 bound minimized subject to H-infinity
                 <= ``gamma=G`` (required), one Lyapunov matrix for both (conservative) --
                 :func:`lmi.design.hinf.mixed_h2_hinf_state_feedback`
``hinf-output``  H-infinity dynamic output feedback (a full-order periodic controller from
                 the measurements) by the periodic bounded-real LMIs in the linearizing
                 change of variables: minimal gamma, or ``gamma=G`` --
                 :func:`lmi.design.hinf_output_feedback.hinf_output_feedback`; certified
                 like ``hinf``
================ ======================================================================

``max_multiplier=r`` (``lmi``, ``hinf``, ``h2-hinf``, ``hinf-output``): every closed-loop Floquet multiplier
(per period, the reported ``closed_loop.spectral_radius``) in ``|mu| <= r``, by a cyclic
Lyapunov LMI on the loop scaled by r^(1/N) (:func:`lmi.formulations.hinf.multiplier_region_lmis`);
for ``lmi`` it needs the (X, Y, W) form (``form=dual``, the default when
``max_multiplier`` is given; :func:`lmi.design.hinf.h2_state_feedback_in_region`).
``lmi-lifted`` does not take it: its Riccati-inequality LMI has no gain variables.

Common options: ``solver=auto|clarabel|clarabel-cvxpy|cvxopt|scs|structured`` (default
``auto``: for ``lmi``, ``lmi-lifted`` and ``robust-lmi`` the interior-point path is chosen
from the problem's sizes -- Clarabel, or the structure-exploiting CVXOPT path of
:mod:`lmi.backends.structured` -- and reported in ``solver.path``; Clarabel for the others); ``steps=N`` samples per
period for a continuous plant, which is designed on its exact sampled-data (ZOH) plant
(:func:`lmi.design.sampled_data.sampled_data_plant`, default N = 28) so that every reported H2
norm is the continuous-time (mean) H2 norm of the sampled-data loop.  The H-infinity norms
of ``hinf``/``h2-hinf``/``hinf-output`` on a continuous plant are those of that discrete design model
(``details["hinf_model"]``), not the L2 gain of the continuous loop.
"""

from __future__ import annotations

from periodic.design.certificate import DesignResult
from periodic.validation import positive_number
from periodic.errors import InvalidArgumentError
from periodic.systems import ContinuousPeriodicSystem, DiscretePeriodicSystem

from lmi.errors import ProblemTooLargeError
from lmi.design.constrained import control_variance_state_feedback
from lmi.design.hinf import h2_state_feedback_in_region, hinf_state_feedback, mixed_h2_hinf_state_feedback
from lmi.design.hinf_output_feedback import hinf_output_feedback
from lmi.design.robust import robust_state_feedback
from lmi.design.sampled_data import sampled_data_plant
from lmi.backends.solvers import check_solver
from lmi.design.state_feedback import lmi_state_feedback
from lmi.design.static_output_feedback import multimodel_static_output_feedback

__all__ = ["LMI_METHODS", "HINF_METHODS", "DEFAULT_STEPS", "run_lmi_design"]

#: method -> options it accepts (besides ``solver`` and ``steps``)
LMI_METHODS = {
    "lmi": {"form", "max_control_variance", "per_step", "max_multiplier"},
    "lmi-lifted": {"segments"},
    "pof-lmi": {"constant", "start", "max_iter", "vertices", "step", "step_order", "time_budget"},
    "robust-lmi": {"vertices"},
    "hinf": {"gamma", "max_multiplier"},
    "h2-hinf": {"gamma", "max_multiplier"},
    "hinf-output": {"gamma", "max_multiplier"},
}

#: Methods whose drivers choose the interior-point path (Clarabel or the structured one,
#: :func:`lmi.design.selection.choose_solver`) when ``solver=auto`` (the default).
_AUTO_PATH = ("lmi", "lmi-lifted", "robust-lmi")

#: The H-infinity methods (their results carry ``hinf_closed_loop``).
HINF_METHODS = ("hinf", "h2-hinf", "hinf-output")

DEFAULT_STEPS = 28


def _integer(name: str, value) -> int:
    if isinstance(value, str) and value.strip().lstrip("-").isdigit():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, int):
        raise InvalidArgumentError("--param", f"{name} must be an integer, got {value!r}")
    return value


def _number(name: str, value) -> float:
    try:
        if isinstance(value, bool):
            raise ValueError
        return float(value)
    except (TypeError, ValueError):
        raise InvalidArgumentError("--param", f"{name} must be a number, got {value!r}") from None


def _positive(name: str, value) -> float:
    """A positive finite number (:func:`periodic.validation.positive_number`); the error names ``--param NAME``."""
    return positive_number(f"--param {name}", value)


def _boolean(name: str, value) -> bool:
    if isinstance(value, str) and value.lower() in ("true", "false"):
        return value.lower() == "true"
    if not isinstance(value, bool):
        raise InvalidArgumentError("--param", f"{name} must be true or false, got {value!r}")
    return value


def _discrete(plant, steps):
    if isinstance(plant, ContinuousPeriodicSystem):
        return sampled_data_plant(plant, DEFAULT_STEPS if steps is None else steps)
    if not isinstance(plant, DiscretePeriodicSystem):
        raise InvalidArgumentError("PLANT", f"must be a periodic system, got {type(plant).__name__}")
    if steps is not None:
        raise InvalidArgumentError("--param", "steps=... applies only to continuous plants (samples per period)")
    return plant


def _continuous_reference(plant: ContinuousPeriodicSystem, h2: float) -> dict:
    """The continuous H2 state-feedback optimum (periodic Riccati differential equation,
    :func:`periodic.design.h2_feedback.h2_state_feedback`) and the sampled-data design's excess."""
    from periodic.errors import NumericalError
    from periodic.design.h2_feedback import h2_state_feedback

    try:
        optimum = h2_state_feedback(plant).h2_closed_loop
    except (NumericalError, InvalidArgumentError) as exc:
        # e.g. a singular continuous D12: the sampled-data plant can still be designed,
        # because the intersample cost weights u
        return {"continuous_optimum": None, "continuous_optimum_error": f"{type(exc).__name__}: {exc}"}
    excess = h2 / optimum - 1 if optimum > 0 else None
    return {"continuous_optimum": optimum, "excess_over_continuous": excess}


#: The memory levers of :class:`lmi.errors.ProblemTooLargeError` (library arguments) as options.
_MEMORY_HINT = (
    "use smaller blocks (lmi-lifted: more segments, --param segments=S; pof-lmi: steps on "
    "truncations, --param step_order=r) or a smaller plant"
)


def run_lmi_design(plant, method: str, options: dict | None = None) -> DesignResult:
    """Run an LMI design method on a plant (see the module docstring).

    Parameters
    ----------
    plant : DiscretePeriodicSystem or ContinuousPeriodicSystem
        Generalized plant.  For ``robust-lmi`` it is the nominal plant (its closed loop is
        the result's certificate).
    method : {"lmi", "lmi-lifted", "pof-lmi", "robust-lmi", "hinf", "h2-hinf", "hinf-output"}
    options : dict
        ``--param`` design options (module docstring); ``vertices`` (a list of plants of
        the same kind as ``plant``) is required for ``robust-lmi`` and optional for
        ``pof-lmi`` (the other models of a multi-model design).

    Returns
    -------
    DesignResult
        Certified; ``objective`` is the LMI value, ``certificate.h2`` the closed-loop H2
        norm.  For a continuous plant ``details["sampled_data"]`` says what is compared
        and, for ``lmi``/``lmi-lifted``, holds the continuous optimum of the periodic
        Riccati differential equation and the relative excess of the sampled-data design
        (the zero-order-hold loss, O(1/N)).

    Raises
    ------
    InvalidArgumentError
        Unknown method or option, an option of another method, a method that does not
        apply to the plant (e.g. ``pof-lmi`` without measurements).
    NumericalError
        Infeasible or inaccurate LMI, non-stabilizing or uncertified design; a
        :class:`~lmi.errors.ProblemTooLargeError` names its levers as ``--param`` options.
    """
    try:
        return _run_lmi_design(plant, method, options)
    except ProblemTooLargeError as exc:
        raise exc.with_hint(_MEMORY_HINT) from None


def _run_lmi_design(plant, method: str, options: dict | None = None) -> DesignResult:
    """The dispatch of :func:`run_lmi_design`."""
    options = dict(options or {})
    if method not in LMI_METHODS:
        raise InvalidArgumentError("--method", f"unknown LMI method {method!r} (available: {', '.join(LMI_METHODS)})")
    if method == "lmi-lifted" and "max_multiplier" in options:
        raise InvalidArgumentError(
            "--param", "max_multiplier=... needs gain variables, which the lifted Riccati-inequality LMI has not: "
            "use --method lmi (form=dual), hinf or h2-hinf"
        )
    allowed = LMI_METHODS[method] | {"solver", "steps"}
    unknown = sorted(set(options) - allowed)
    if unknown:
        listed = ", ".join(sorted(allowed - {"vertices"}))  # vertices come from parameter ranges, not --param
        raise InvalidArgumentError("--param", f"{', '.join(unknown)} not accepted by --method {method} (accepted: {listed})")
    solver = str(options.get("solver", "auto"))
    if solver != "auto":
        check_solver(solver)
    elif method not in _AUTO_PATH or {"max_multiplier", "max_control_variance"} & set(options):
        solver = "clarabel"  # the drivers that choose their interior-point path are those of _AUTO_PATH
    steps = _integer("steps", options["steps"]) if "steps" in options else None
    if getattr(plant, "ncon", 0) == 0:
        raise InvalidArgumentError("PLANT", "has no control inputs (ncon = 0): nothing to design")
    continuous = isinstance(plant, ContinuousPeriodicSystem)
    r = _positive("max_multiplier", options["max_multiplier"]) if "max_multiplier" in options else None
    if method == "hinf-output":
        if plant.nmeas == 0:
            raise InvalidArgumentError("--method", "hinf-output needs measured outputs, but the plant has none (use hinf)")
        gamma = _positive("gamma", options["gamma"]) if "gamma" in options else None
        d = _discrete(plant, steps)
        result = hinf_output_feedback(d, gamma=gamma, max_multiplier=r, solver=solver, method="hinf-output")
        if continuous:
            _sampled_data_details(plant, result, d.period, method, options)
        return result
    if method in HINF_METHODS:
        # a continuous plant goes to the driver, which designs on its sampled-data model and says so
        target = plant if continuous else _discrete(plant, steps)
        extra = {"steps": DEFAULT_STEPS if steps is None else steps} if continuous else {}
        if method == "hinf":
            gamma = _positive("gamma", options["gamma"]) if "gamma" in options else None
            result = hinf_state_feedback(target, gamma=gamma, max_multiplier=r, solver=solver, **extra)
        else:
            if "gamma" not in options:
                raise InvalidArgumentError("--param", "h2-hinf needs gamma=G, the H-infinity bound (e.g. 1.2 x the hinf optimum)")
            gamma = _positive("gamma", options["gamma"])
            result = mixed_h2_hinf_state_feedback(target, gamma, max_multiplier=r, solver=solver, **extra)
        if continuous:
            _sampled_data_details(plant, result, result.closed_loop.period, method, options)
        return result
    d = _discrete(plant, steps)
    if method == "lmi" and r is not None:
        if "max_control_variance" in options or "per_step" in options:
            raise InvalidArgumentError("--param", "max_multiplier=... cannot be combined with max_control_variance=...")
        if options.get("form", "dual") != "dual":
            raise InvalidArgumentError("--param", "max_multiplier=... needs form=dual (the (X, Y, W) LMIs)")
        result = h2_state_feedback_in_region(d, r, solver=solver, method="lmi")
    elif method == "lmi" and "max_control_variance" in options:
        if options.get("form", "dual") != "dual":
            raise InvalidArgumentError("--param", "max_control_variance=... needs form=dual (the (X, Y, W) LMIs)")
        result = control_variance_state_feedback(
            d, _number("max_control_variance", options["max_control_variance"]),
            per_step=_boolean("per_step", options.get("per_step", False)), solver=solver,
        )
    elif method == "lmi":
        if "per_step" in options:
            raise InvalidArgumentError("--param", "per_step=... applies with max_control_variance=... only")
        # no form named: the formulation is chosen from the problem's sizes (reported)
        result = lmi_state_feedback(d, form=str(options.get("form", "auto")), solver=solver, method="lmi")
    elif method == "lmi-lifted":
        segments = _integer("segments", options.get("segments", 1))
        result = lmi_state_feedback(d, form="riccati", segments=segments, solver=solver, method="lmi-lifted")
    elif method == "pof-lmi":
        if plant.nmeas == 0:
            raise InvalidArgumentError("--method", "pof-lmi needs measured outputs, but the plant has none (use lmi)")
        kwargs = {"constant": _boolean("constant", options.get("constant", False)), "solver": solver}
        if "start" in options:
            start = options["start"]
            kwargs["start"] = start if isinstance(start, (list, tuple)) or hasattr(start, "shape") else str(start)
        if "max_iter" in options:
            kwargs["max_iter"] = _integer("max_iter", options["max_iter"])
        if "step_order" in options:
            kwargs["step_order"] = _integer("step_order", options["step_order"])
        if "step" in options:
            kwargs["step"] = str(options["step"])
        if "time_budget" in options:
            kwargs["time_budget"] = _number("time_budget", options["time_budget"])
        vertices = options.get("vertices", [])
        if not isinstance(vertices, (list, tuple)):
            raise InvalidArgumentError("vertices", "must be a list of plants [plant_1, ..., plant_V]")
        if any(isinstance(v, ContinuousPeriodicSystem) != continuous for v in vertices):
            raise InvalidArgumentError("vertices", "must all be continuous or all discrete, like the plant")
        result = multimodel_static_output_feedback(d, [_discrete(v, steps) for v in vertices], **kwargs)
    else:
        vertices = options.get("vertices")
        if not isinstance(vertices, (list, tuple)) or not vertices:
            raise InvalidArgumentError("--param", "robust-lmi needs vertices=[plant_1, ..., plant_V]")
        if any(isinstance(v, ContinuousPeriodicSystem) != continuous for v in vertices):
            raise InvalidArgumentError("vertices", "must all be continuous or all discrete, like the plant")
        result = robust_state_feedback([_discrete(v, steps) for v in vertices], nominal=d, solver=solver)
    if continuous:
        _sampled_data_details(plant, result, d.period, method, options)
    return result


def _sampled_data_details(plant, result, N: int, method: str, options: dict) -> None:
    """``details["sampled_data"]`` of a design of a continuous plant on its sampled-data model."""
    result.details["sampled_data"] = {
        "steps": N,
        "sample_time": plant.period / N,
        "compared": (
            "continuous-time H2 norm (mean convention) of the sampled-data loop: continuous plant, "
            "zero-order hold, state/measurement sampled at t_k = kT/N; the discrete design plant "
            "carries the exact intersample weights (Van Loan), so its discrete (sum) H2 norm is that value"
        ),
    }
    if method in ("lmi", "lmi-lifted") and not {"max_control_variance", "max_multiplier"} & set(options):
        result.details["sampled_data"].update(_continuous_reference(plant, result.h2_closed_loop))

"""The ``design`` job: dispatch ``--method`` to the design functions, save designs.

Design options given with ``--param`` (the others go to the plant):

* ``constant=true`` -- one static gain for the whole period (``pof``, ``pof-lmi``);
* ``engine=riccati|lmi`` (``h2-output``) -- the two-Riccati compensator (default) or the
  Scherer--Gahinet dynamic output-feedback LMI (:func:`lmi.design.output_feedback.lmi_output_feedback`,
  with ``solver=...``), whose controller recovery can be badly conditioned;
* ``steps=N`` -- samples per period when a continuous plant must be discretized
  (exact ZOH, :func:`periodic.transforms.discretize.zoh_discretize`) for a discrete-only method;
* LMI methods (:mod:`studio.methods.lmi_methods`): ``solver=clarabel|clarabel-cvxpy|cvxopt|scs``,
  ``form=riccati|dual``, ``max_control_variance=v``, ``per_step=true`` (``lmi``),
  ``segments=S`` (``lmi-lifted``),
  ``start=...``, ``max_iter=...``, ``step_order=r``, ``time_budget=s`` (``pof-lmi``).

``robust-lmi`` takes the polytope from plant parameters given as ranges,
``--param alpha=0.8:1.2 --param beta=0.5:2``: the vertices are the plants at all corners
of the box, and the nominal plant is the one at its centre.  ``pof-lmi`` with ranges is
the multi-model static output feedback over the centre and the corners.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from periodic import ContinuousPeriodicSystem, InvalidArgumentError
from periodic.design.certificate import DesignResult

__all__ = ["DESIGN_OPTIONS", "METHODS", "split_params", "robust_box", "run_design", "save_design", "load_design"]

DESIGN_OPTIONS = {
    "constant", "steps", "solver", "form", "segments", "start", "max_iter", "step_order", "time_budget", "engine",
    "max_control_variance", "per_step",
}

#: method name -> (needs measurements, discrete only)
METHODS = {
    "riccati": (False, False),
    "h2-output": (True, True),
    "pof": (True, True),
    "lmi": (False, False),
    "lmi-lifted": (False, False),
    "pof-lmi": (True, False),
    "robust-lmi": (False, False),
}
_LMI = {"lmi", "lmi-lifted", "pof-lmi", "robust-lmi"}


def robust_box(plant_params: dict) -> tuple[dict, list[dict], dict, dict]:
    """Split ``name=LO:HI`` ranges from fixed parameters.

    Returns ``(centre, corners, ranges, fixed)``: the parameter dicts of the box centre and
    of its corners, the ranges ``name -> (LO, HI)`` and the fixed parameters.
    """
    import itertools

    ranges, fixed = {}, {}
    for name, value in plant_params.items():
        if isinstance(value, str) and ":" in value:
            if value.count(":") != 1:
                raise InvalidArgumentError("--param", f"{name}={value}: expected one range LO:HI")
            lo, hi = value.split(":")
            try:
                ranges[name] = (float(lo), float(hi))
            except ValueError:
                raise InvalidArgumentError("--param", f"{name}={value}: expected LO:HI numbers") from None
            if not ranges[name][0] < ranges[name][1]:
                raise InvalidArgumentError("--param", f"{name}={value}: need LO < HI")
        else:
            fixed[name] = value
    if not ranges:
        raise InvalidArgumentError("--param", "robust-lmi needs at least one parameter range, e.g. alpha=0.8:1.2")
    centre = dict(fixed, **{k: 0.5 * (lo + hi) for k, (lo, hi) in ranges.items()})
    corners = [dict(fixed, **dict(zip(ranges, combo))) for combo in itertools.product(*ranges.values())]
    return centre, corners, ranges, fixed


def split_params(params: dict) -> tuple[dict, dict]:
    """Separate design options from plant parameters."""
    design = {k: v for k, v in params.items() if k in DESIGN_OPTIONS}
    plant = {k: v for k, v in params.items() if k not in DESIGN_OPTIONS}
    return design, plant


def run_design(plant, method: str, options: dict) -> DesignResult:
    """Run one design method on a plant (see :data:`METHODS`)."""
    from periodic.transforms.discretize import zoh_discretize
    from periodic.design.h2_feedback import h2_output_feedback, h2_state_feedback
    from periodic.design.static_output_feedback import periodic_output_feedback

    if method not in METHODS:
        raise InvalidArgumentError("--method", f"unknown method {method!r} (available: {', '.join(METHODS)})")
    needs_meas, discrete_only = METHODS[method]
    if plant.ncon == 0:
        raise InvalidArgumentError("PLANT", "has no control inputs (ncon = 0): nothing to design")
    if needs_meas and plant.nmeas == 0:
        raise InvalidArgumentError(
            "--method", f"{method} needs measured outputs, but the plant has none (state feedback plant): use riccati"
        )
    if method in _LMI:
        from studio.methods.lmi_methods import run_lmi_design

        return run_lmi_design(plant, method, options)
    options = dict(options)
    engine = options.pop("engine", "riccati")
    if engine not in ("riccati", "lmi"):
        raise InvalidArgumentError("--param", f"engine must be riccati or lmi, got {engine!r}")
    if engine == "lmi" and method != "h2-output":
        raise InvalidArgumentError("--param", "engine=lmi applies to --method h2-output only")
    solver = options.pop("solver", "clarabel") if engine == "lmi" else None
    lmi_only = set(options) - {"constant", "steps"}
    if lmi_only:
        raise InvalidArgumentError("--param", f"{sorted(lmi_only)[0]}=... applies to the LMI methods only")
    if "constant" in options and method != "pof":
        raise InvalidArgumentError("--param", "constant=... applies to --method pof or pof-lmi only")
    if discrete_only and isinstance(plant, ContinuousPeriodicSystem):
        steps = options.get("steps", 28)
        plant = zoh_discretize(plant, steps)
    elif "steps" in options:
        raise InvalidArgumentError("--param", "steps=... applies only when a continuous plant is discretized")
    if method == "riccati":
        return h2_state_feedback(plant)
    if method == "h2-output":
        if engine == "lmi":
            from lmi.design.output_feedback import lmi_output_feedback

            return lmi_output_feedback(plant, solver=str(solver))
        return h2_output_feedback(plant)
    constant = options.get("constant", False)
    if not isinstance(constant, bool):
        raise InvalidArgumentError("--param", f"constant must be true or false, got {constant!r}")
    return periodic_output_feedback(plant, constant=constant)


def save_design(result: DesignResult, path: str | Path, plant_spec: str, params: dict) -> Path:
    """Write the controller arrays and metadata to an ``.npz`` (no pickles)."""
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_suffix(".npz")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InvalidArgumentError("--save", f"cannot create {path.parent} ({exc.strerror})") from None
    cl = result.closed_loop
    arrays = {k: np.asarray(v) for k, v in result.controller.items() if isinstance(v, np.ndarray)}
    try:
        handle = open(path, "wb")
    except OSError as exc:
        raise InvalidArgumentError("--save", f"cannot write {path} ({exc.strerror})") from None
    with handle:
        np.savez(
            handle,
            method=np.array(result.method),
            time=np.array(cl.time),
            period=np.array(float(cl.period)),
            plant=np.array(plant_spec),
            params=np.array(repr(sorted(params.items()))),
            h2_closed_loop=np.array(result.h2_closed_loop),
            **arrays,
        )
    return path


def load_design(path: str | Path) -> dict:
    """Read a design saved by :func:`save_design` (``allow_pickle=False``)."""
    path = Path(path)
    if not path.is_file():
        raise InvalidArgumentError("--design", f"no such file: {path}")
    try:
        with np.load(path, allow_pickle=False) as data:
            out = {k: data[k] for k in data.files}
    except ValueError as exc:
        raise InvalidArgumentError("--design", f"{path}: not a design file ({exc})") from None
    for key in ("method", "time", "period"):
        if key not in out:
            raise InvalidArgumentError("--design", f"{path}: missing {key!r}; not written by pstudio design --save")
    return out

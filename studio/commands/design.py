"""``pstudio design``: the method table, parameter boxes, the design run, saved designs.

:data:`METHODS` is the one table of the ``--method`` names: what each method needs from
the plant, the design options (``--param name=value``) it accepts and what plant
parameter ranges mean for it.  Design options (the others go to the plant):

* ``constant=true`` -- one static gain for the whole period (``pof``, ``pof-lmi``);
* ``engine=riccati|lmi`` (``h2-output``) -- the two-Riccati compensator (default) or the
  Scherer--Gahinet dynamic output-feedback LMI (:func:`lmi.design.output_feedback.lmi_output_feedback`,
  with ``solver=...``), whose controller recovery can be badly conditioned;
* ``steps=N`` -- samples per period when a continuous plant must be discretized
  (exact ZOH, :func:`periodic.transforms.discretize.zoh_discretize`) for a discrete-only method;
* LMI methods (their options: :data:`studio.methods.lmi_methods.LMI_METHODS`):
  ``solver=auto|clarabel|clarabel-cvxpy|cvxopt|scs|structured``, ``form=riccati|dual``,
  ``max_control_variance=v``, ``per_step=true`` (``lmi``), ``segments=S`` (``lmi-lifted``),
  ``start=...``, ``max_iter=...``, ``step=auto|exact|sdp``, ``step_order=r``, ``time_budget=s`` (``pof-lmi``),
  ``gamma=G`` (``hinf``, ``hinf-output``: level to achieve; ``h2-hinf``: the H-infinity
  bound, required), ``max_multiplier=r`` (``lmi``, ``hinf``, ``h2-hinf``, ``hinf-output``:
  closed-loop Floquet multipliers in ``|mu| <= r``).

``robust-lmi`` takes the polytope from plant parameters given as ranges,
``--param alpha=0.8:1.2 --param beta=0.5:2``: the vertices are the plants at all corners
of the box, and the nominal plant is the one at its centre.  The LMI's cost holds at the
corners only (the *corner guarantee*).  By default the gain is then *proved* on the whole
box by the cell certificate (:func:`lmi.design.box_certificate.certify_box`) when the
plant is a mass/damping family -- its module has a ``mechanical_model()`` whose
``to_state_space(alpha, beta)`` is the plant and the ranges are in ``alpha``/``beta``
(:func:`mechanical_family`); otherwise, or with ``box_points`` given, it is checked on a
grid (:func:`lmi.design.box_check.check_box`, ``box_points`` per axis; no proof between
the points).
``pof-lmi`` with ranges is the multi-model static output feedback over the centre and
the corners.

:func:`run` returns the ``pstudio design --json`` document, :func:`print_result` prints
the human summary.
"""

from __future__ import annotations

import dataclasses
import itertools
from pathlib import Path

import numpy as np

from periodic import ContinuousPeriodicSystem, InvalidArgumentError
from periodic.design.certificate import DesignResult
from periodic.validation import integer
from studio.methods.lmi_methods import LMI_METHODS

__all__ = [
    "Method", "METHODS", "DESIGN_OPTIONS", "split_params", "robust_box", "mechanical_family", "run_design", "run",
    "print_result", "save_design", "load_design",
]

#: Plant parameters that the cell certificate covers (mass and damping scalings).
_CERTIFIED_PARAMETERS = ("alpha", "beta")

#: Options every LMI method accepts besides its own (``LMI_METHODS``).
_LMI_COMMON = frozenset({"solver", "steps"})
#: Passed by the caller from parameter ranges, never given with ``--param``.
_INTERNAL = frozenset({"vertices"})


@dataclasses.dataclass(frozen=True)
class Method:
    """One design method of ``pstudio design --method``.

    Attributes
    ----------
    name : str
    summary : str
        One line for the help.
    needs_measurements : bool
        Output feedback: the plant must have measured outputs (``nmeas > 0``).
    discrete_only : bool
        A continuous plant is discretized first (exact ZOH, ``steps=N`` per period).
    options : frozenset of str
        The design options (``--param name=value``) it accepts.
    ranges : {None, "polytope", "models"}
        What plant parameters given as ranges ``LO:HI`` mean: the vertices of a polytope
        of plants (required), the extra models of a multi-model design, or nothing (an
        error).
    lmi : bool
        Solved by :func:`studio.methods.lmi_methods.run_lmi_design`.
    """

    name: str
    summary: str
    needs_measurements: bool
    discrete_only: bool
    options: frozenset
    ranges: str | None = None
    lmi: bool = False


def _lmi(name: str, summary: str, needs_measurements: bool, ranges: str | None = None) -> Method:
    return Method(
        name, summary, needs_measurements, False, frozenset(LMI_METHODS[name]) - _INTERNAL | _LMI_COMMON, ranges, True
    )


#: The design methods (DESIGN.md), in the order of the help.
METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method("riccati", "H2 state feedback, periodic Riccati equation", False, False, frozenset()),
        Method(
            "h2-output", "H2 dynamic output feedback, filter and control periodic Riccati equations",
            True, True, frozenset({"steps", "engine", "solver"}),
        ),
        Method(
            "pof", "static periodic output feedback, Varga-Pieters gradient (constant=true: one gain)",
            True, True, frozenset({"steps", "constant"}),
        ),
        _lmi("lmi", "H2 state feedback, cyclic LMI", False),
        _lmi("lmi-lifted", "H2 state feedback, lifted LMI", False),
        _lmi("pof-lmi", "static output feedback by iterative LMIs (ranges: one gain for several models)", True, "models"),
        _lmi("robust-lmi", "H2 guaranteed cost over a box of plant parameters (ranges LO:HI)", False, "polytope"),
        _lmi("hinf", "H-infinity state feedback, cyclic bounded-real LMI (gamma=G: achieve G; default minimal)", False),
        _lmi("h2-hinf", "mixed H2/H-infinity state feedback: H2 bound under H-infinity <= gamma=G", False),
        _lmi("hinf-output", "H-infinity dynamic output feedback, periodic bounded-real LMIs (gamma=G: achieve G)", True),
    )
}

#: Every design option of some method: ``--param`` names that do not go to the plant.
DESIGN_OPTIONS = frozenset().union(*(m.options for m in METHODS.values()))


def robust_box(plant_params: dict) -> tuple[dict, list[dict], dict, dict]:
    """Split ``name=LO:HI`` ranges from fixed parameters.

    Returns ``(centre, corners, ranges, fixed)``: the parameter dicts of the box centre and
    of its corners, the ranges ``name -> (LO, HI)`` and the fixed parameters.
    """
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


def mechanical_family(plant: str, ranges: dict, fixed: dict):
    """The mechanical model whose ``to_state_space(alpha, beta)`` is ``plant``, for the cell certificate.

    Returns ``(model, box, reason)``: the :class:`~periodic.systems.MechanicalSystem` and the
    box ``{"alpha": (lo, hi), "beta": (lo, hi)}`` (a fixed value as a zero-width range), or
    ``(None, None, reason)`` when the certificate does not apply: ranges in other
    parameters, a plant file, a plant module without ``mechanical_model()``, or a plant
    that differs from ``mechanical_model(**other parameters).to_state_space(alpha, beta)``
    (compared at the box centre on a time grid).
    """
    import inspect

    from plants.loader import resolve
    from studio.plant_loader import load_plant

    other = sorted(set(ranges) - set(_CERTIFIED_PARAMETERS))
    if other:
        return None, None, f"ranges in {', '.join(other)}: the cell certificate covers alpha (mass) and beta (damping) only"
    if Path(plant).suffix.lower() in (".npz", ".json"):
        return None, None, "a plant file has no mechanical (M, D, S) model"
    module = inspect.getmodule(resolve(plant))
    make = getattr(module, "mechanical_model", None)
    if not callable(make):
        return None, None, f"{getattr(module, '__name__', plant)} has no mechanical_model()"
    rest = {k: v for k, v in fixed.items() if k not in _CERTIFIED_PARAMETERS}
    try:
        model = make(**rest)
    except (TypeError, ValueError) as exc:
        return None, None, f"mechanical_model({', '.join(rest)}) failed: {exc}"
    box = {}
    for name in _CERTIFIED_PARAMETERS:
        value = ranges.get(name, fixed.get(name, 1.0))
        box[name] = tuple(float(v) for v in value) if isinstance(value, tuple) else (float(value), float(value))
    centre = {name: 0.5 * sum(b) for name, b in box.items()}
    params = dict(fixed, **{k: v for k, v in centre.items() if k in ranges or k in fixed})
    system, model_system = load_plant(plant, params), model.to_state_space(**centre)
    t = np.linspace(0.0, model_system.period, 17)
    same = isinstance(system, ContinuousPeriodicSystem) and system.period == model_system.period and all(
        np.shape(getattr(system, f)(t)) == np.shape(getattr(model_system, f)(t))
        and np.allclose(getattr(system, f)(t), getattr(model_system, f)(t), rtol=1e-12, atol=0.0)
        for f in ("A", "B", "C", "D")
    ) and system.ncon == model_system.ncon
    if not same:
        return None, None, f"{plant} is not mechanical_model().to_state_space(alpha, beta)"
    return model, box, None


def split_params(params: dict) -> tuple[dict, dict]:
    """Separate design options (:data:`DESIGN_OPTIONS`) from plant parameters."""
    design = {k: v for k, v in params.items() if k in DESIGN_OPTIONS}
    plant = {k: v for k, v in params.items() if k not in DESIGN_OPTIONS}
    return design, plant


def _method(method: str) -> Method:
    if method not in METHODS:
        raise InvalidArgumentError("--method", f"unknown method {method!r} (available: {', '.join(METHODS)})")
    return METHODS[method]


def run_design(plant, method: str, options: dict) -> DesignResult:
    """Run one design method on a plant (see :data:`METHODS`)."""
    from periodic.transforms.discretize import zoh_discretize
    from periodic.design.h2_feedback import h2_output_feedback, h2_state_feedback
    from periodic.design.static_output_feedback import periodic_output_feedback

    spec = _method(method)
    if plant.ncon == 0:
        raise InvalidArgumentError("PLANT", "has no control inputs (ncon = 0): nothing to design")
    if spec.needs_measurements and plant.nmeas == 0:
        raise InvalidArgumentError(
            "--method", f"{method} needs measured outputs, but the plant has none (state feedback plant): use riccati"
        )
    if spec.lmi:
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
    if "constant" in options and "constant" not in spec.options:
        raise InvalidArgumentError("--param", "constant=... applies to --method pof or pof-lmi only")
    if spec.discrete_only and isinstance(plant, ContinuousPeriodicSystem):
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


def _ranged(plant_params: dict) -> list[str]:
    return [k for k, v in plant_params.items() if isinstance(v, str) and ":" in v]


def run(plant: str, method: str, params: dict | None = None, *, box_points: int | None = None, save=None) -> dict:
    """``pstudio design PLANT --method METHOD``: design, certify, optionally save.

    Parameters
    ----------
    plant : str
        Built-in name, generalized-plant file or ``module:function``.
    method : str
        A key of :data:`METHODS`.
    params : dict, optional
        Plant parameters and design options (:func:`split_params`); plant parameters
        given as ranges ``"LO:HI"`` define a box (``robust-lmi``, ``pof-lmi``).
    box_points : int, optional
        ``robust-lmi``: check the gain on a grid of this many points per box axis instead
        of proving it with the cell certificate (0 = corners only).  Default: the cell
        certificate where it applies (:func:`mechanical_family`), else a 4-point grid.
    save : path, optional
        Write the controller there (:func:`save_design`).

    Returns
    -------
    dict
        :meth:`periodic.design.certificate.DesignResult.to_dict` plus ``plant`` (and
        ``saved``); a robust design adds ``box`` = {``certified`` (the whole box proved),
        ``h2_bound`` (certified on the whole box, else null), ``unproved_cells``,
        ``corner_guarantee`` (the LMI's cost, proved at the corners only), ``check``
        ("cell certificate" | "grid" | "corners")}, the certificate as ``box_certificate``
        (:meth:`lmi.design.box_certificate.BoxCertificate.to_dict`; null with
        ``box_certificate_reason`` when it does not apply) and a grid check as
        ``details["box_check"]``; when the
        open-loop H2 norm is undefined, ``h2_open_loop_reason`` says why
        (:func:`periodic.analysis.h2.h2_undefined_reason`).
    """
    from studio.plant_loader import load_plant

    spec = _method(method)
    options, plant_params = split_params(dict(params or {}))
    if box_points is not None and spec.ranges != "polytope":
        raise InvalidArgumentError("--box-points", "applies to --method robust-lmi only")
    points = None if box_points is None else integer("points", box_points)
    if points is not None and points != 0 and points < 2:
        raise InvalidArgumentError("--box-points", f"must be 0 or at least 2, got {points}")
    ranged = _ranged(plant_params)
    if ranged and spec.ranges is None:
        name = ranged[0]
        raise InvalidArgumentError("--param", f"{name}={plant_params[name]}: ranges LO:HI apply to robust-lmi and pof-lmi only")
    box = fixed = ranges = None
    if spec.ranges == "polytope" or (spec.ranges == "models" and ranged):
        centre, corners, ranges, fixed = robust_box(plant_params)
        system = load_plant(plant, centre)
        options["vertices"] = [load_plant(plant, corner) for corner in corners]
        box = ranges if spec.ranges == "polytope" else None
    else:
        system = load_plant(plant, plant_params)
    result = run_design(system, method, options)
    certificate = reason = None
    if box is not None:
        model = None
        if points is None:
            model, cert_box, reason = mechanical_family(plant, ranges, fixed)
        else:
            reason = "--box-points given: grid check" if points else "--box-points 0: corners only"
        if model is not None:
            from lmi.design.box_certificate import certify_box

            certificate = certify_box(model, cert_box, result.controller["K"])
        grid = 4 if points is None else points
        if certificate is None and grid:
            from lmi.design.box_check import check_box

            check = check_box(lambda **p: load_plant(plant, p), box, result.controller["K"], points=grid, fixed=fixed)
            result = dataclasses.replace(result, box_check=check)
    doc = result.to_dict()
    doc["plant"] = plant
    if box is not None:
        doc.update(_box_summary(result, certificate, reason))
    if doc.get("h2_open_loop") is None:
        from periodic.analysis.h2 import h2_undefined_reason

        doc["h2_open_loop_reason"] = h2_undefined_reason(system.performance_channel()) or "the H2 norm is infinite"
    if save:
        doc["saved"] = str(save_design(result, save, plant, plant_params))
    return doc


def _box_summary(result: DesignResult, certificate, reason: str | None) -> dict:
    """The ``box``, ``box_certificate`` (and ``box_certificate_reason``) entries of a robust design."""
    corner = None if result.objective is None else float(result.objective)
    if certificate is not None:
        box = {
            "certified": certificate.certified,
            "h2_bound": float(certificate.h2_bound) if certificate.certified else None,  # finite when certified
            "unproved_cells": [c.to_dict() for c in certificate.unproved],
            "corner_guarantee": corner,
            "check": "cell certificate",
        }
        return {"box": box, "box_certificate": certificate.to_dict()}
    check = "grid" if result.box_check is not None else "corners"
    box = {"certified": False, "h2_bound": None, "unproved_cells": None, "corner_guarantee": corner, "check": check}
    return {"box": box, "box_certificate": None, "box_certificate_reason": reason}


def print_result(r: dict) -> None:
    """Human summary of a ``design`` document."""
    cl = r["closed_loop"]
    print(f"method {r['method']} ({r['solver']['name']}), {r['solver']['time_s']:.3f} s, status {r['solver']['status']}")
    ol = r["h2_open_loop"]
    print(f"H2 open loop   {'undefined (' + r.get('h2_open_loop_reason', 'infinite') + ')' if ol is None else format(ol, '.10g')}")
    print(f"H2 closed loop {r['h2_closed_loop']:.10g}  (certified; design objective {r['objective']})")
    print(f"closed-loop spectral radius {cl['spectral_radius']:.10g} -> {'stable' if cl['stable'] else 'UNSTABLE'}")
    hi = r.get("hinf_closed_loop")
    if hi:
        bound = "" if hi["gamma_lmi"] is None else f"; LMI gamma {hi['gamma_lmi']:.10g}"
        print(f"H-inf closed loop {hi['norm']:.10g}  (certified bracket [{hi['lower']:.10g}, {hi['upper']:.10g}]{bound})")
    details = r["details"]
    for row in details.get("vertices", []):
        print(
            f"vertex {row['vertex']}: certified H2 {row['h2_certified']:.8g} <= corner guarantee {row['h2_guaranteed']:.8g}, "
            f"spectral radius {row['spectral_radius']:.6g}"
        )
    cv = details.get("control_variance")
    if cv:
        kind = "max over steps" if cv["per_step"] else "mean over the period"
        value = max(cv["certified_per_step"]) if cv["per_step"] else cv["certified_mean"]
        print(f"control variance ({kind}) {value:.8g} <= bound {cv['bound']:.8g}{' (active)' if cv['active'] else ''}")
    sd = details.get("sampled_data")
    if sd:
        line = f"sampled-data design, N = {sd['steps']} samples per period"
        if sd.get("excess_over_continuous") is not None:
            line += f"; continuous optimum (PRDE) {sd['continuous_optimum']:.10g}, excess {100 * sd['excess_over_continuous']:+.3f} %"
        print(line)
    box = details.get("box_check")
    if box:
        w = box["worst"]
        print(
            f"box grid ({box['points']} points, no proof between them): {'all stable' if box['stable'] else 'UNSTABLE somewhere'}, "
            f"max spectral radius {box['max_spectral_radius']:.6g}, worst H2 {w['h2']:.8g} at {w['point']}"
        )
    cert = r.get("box_certificate")
    if cert:
        n = cert["counts"]
        verdict = "whole box proved" if cert["certified"] else f"{n['unproved']} cells UNPROVED"
        h2 = "none" if cert["h2_bound"] is None else format(cert["h2_bound"], ".8g")
        rad = "none" if cert["spectral_radius_bound"] is None else format(cert["spectral_radius_bound"], ".6g")
        print(
            f"box certificate: {verdict}; {n['certified']} cells certified (depth {n['depth']}, {n['tried']} tried), "
            f"worst certified H2 {h2}, spectral radius <= {rad}, {cert['time_s']:.1f} s"
        )
        for c in cert["unproved_cells"]:
            print(f"  unproved: alpha {c['alpha']}, beta {c['beta']} ({c['reason']})")
    elif r.get("box_certificate_reason"):
        print(f"box certificate not run: {r['box_certificate_reason']}")
    if r.get("box") and r["box"].get("corner_guarantee") is not None:
        print(f"corner guarantee (LMI, at the box corners only) {r['box']['corner_guarantee']:.8g}")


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

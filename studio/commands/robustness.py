"""The ``pstudio sweep`` and ``pstudio bound`` commands (contract in DESIGN.md).

``register(subparsers, emit)`` adds both sub-commands to the ``pstudio`` parser; ``emit``
is the command line's printer (one JSON object with ``--json``, else the human summary).

* ``sweep PLANT --grid NAME=LO:HI:COUNT [--grid ...]`` -- closed-loop Floquet multipliers
  over a tensor grid of plant parameters with a fixed state-feedback controller
  (``--design FILE`` from ``pstudio design --save``, or the H2 (Riccati) design at the
  nominal plant), written as a netCDF dataset plus the figures of Camino & Santos 2018, Figs 5--7.
  The rotor blade's ``alpha``/``beta`` (exact mass/damping scaling) take the batched
  path of :mod:`robustness.mechanical`; any other plant is built per point.
* ``bound PLANT`` -- the trajectory bound of Camino & Santos 2018, Lemma 7 (Fig. 4), its decrease
  condition, and with ``--noise`` the white-noise responses of Figs 2--3.
"""

from __future__ import annotations

import inspect
import math
import sys
from pathlib import Path

import numpy as np

from periodic import ContinuousPeriodicSystem, InvalidArgumentError

__all__ = ["register", "run_sweep_command", "run_bound_command"]

#: Plant functions whose ``alpha``/``beta`` are exactly the mass/damping scalings of a
#: mechanical model: ``plant(alpha, beta) == model().to_state_space(alpha, beta)``.
SCALED_MECHANICAL = {"plants.rotor_blade:system": "plants.rotor_blade:mechanical_model"}

#: Named states for the white-noise figures (Camino & Santos 2018, Figs 2--3).
NOISE_OUTPUTS = {
    "plants.rotor_blade:system": {"hub x-position [m]": 0, "blade 1 tip deflection [m]": 2},
}


def _plant_reference(spec: str) -> str:
    """``module:function`` of a built-in name or of a ``module:function`` PLANT."""
    from plants import BUILTIN

    if spec in BUILTIN:
        func = BUILTIN[spec]
        return f"{func.__module__}:{func.__name__}"
    if Path(spec).suffix.lower() in (".npz", ".json"):
        raise InvalidArgumentError("PLANT", f"{spec}: a plant file has no parameters to sweep; use a module:function plant")
    if ":" not in spec:
        raise InvalidArgumentError("PLANT", f"unknown plant {spec!r} (built-in: {', '.join(sorted(BUILTIN))}; or module:function)")
    return spec


def _controller(args, plant, params: dict):
    """The fixed gain: ``--design FILE`` or the Riccati H2 design of the nominal plant."""
    from periodic.design.h2_feedback import h2_state_feedback
    from robustness.controller import StateFeedbackGain
    from studio.commands.design import load_design

    if args.design:
        gain = StateFeedbackGain.from_design(load_design(args.design), source=str(args.design))
    else:
        print(f"designing the H2 state feedback at the nominal plant {args.plant} {params or ''}...", file=sys.stderr)
        result = h2_state_feedback(plant)
        gain = StateFeedbackGain(
            result.controller["K"], float(plant.period), plant.time,
            source=f"riccati H2 state feedback at nominal {args.plant} {sorted(params.items())}",
        )
    gain.check_plant(plant)
    return gain


def _nominal(args, params: dict):
    """The plant at the fixed parameters (swept parameters at their defaults)."""
    from studio.plant_loader import load_plant

    return load_plant(args.plant, params)


def _print_sweep(r: dict) -> None:
    sizes = " x ".join(f"{k} ({len(v)})" for k, v in r["grid"].items())
    print(f"sweep of {r['plant']} over {sizes}: {r['points']} points, {r['path']} path, {r['executor']}")
    print(f"  chunks computed {r['computed_chunks']}, reused {r['reused_chunks']}; {r['elapsed_s']:.1f} s")
    print(f"  gamma in [{r['min_spectral_radius']:.6g}, {r['max_spectral_radius']:.6g}]; "
          f"unstable fraction {r['unstable_fraction']:.4f}")
    if r["not_converged"]:
        print(f"  warning: {r['not_converged']} points did not reach the accuracy target")
    for f in r["files"]:
        print(f"  {f}")


def _require(args, checks) -> None:
    """Cheap option checks before any design or plant is built: (attribute, test, text)."""
    for attr, ok, text in checks:
        value = getattr(args, attr)
        if value is not None and not ok(value):
            raise InvalidArgumentError("--" + attr.replace("_", "-"), f"{text}, got {value}")


def _positive(v) -> bool:
    return v > 0


def _finite_nonnegative(v) -> bool:
    return math.isfinite(v) and v >= 0


def run_sweep_command(args) -> dict:
    """Run ``pstudio sweep`` from parsed arguments; return the JSON document."""
    from robustness.grid import TensorGrid, parse_axis
    from robustness.plots import plot_sweep
    from robustness.sweep import SweepSpec, run_sweep
    from studio.plant_loader import parse_params

    _require(args, [
        ("workers", _positive, "must be a positive number of processes"),
        ("chunk_size", _positive, "must be a positive number of points"),
        ("rtol", lambda v: math.isfinite(v) and 0 < v < 1e-2, "must lie in (0, 1e-2)"),
        ("atol", _finite_nonnegative, "must be finite and >= 0"),
    ])
    grid = TensorGrid(tuple(parse_axis(g) for g in args.grid))
    params = parse_params(args.param)
    reference = _plant_reference(args.plant)
    mechanical = SCALED_MECHANICAL.get(reference)
    if mechanical is not None and not set(grid.names) <= {"alpha", "beta"}:
        mechanical = None
    plant = _nominal(args, params)
    unknown = _unknown_parameters(reference, grid.names)
    if unknown:
        raise InvalidArgumentError("--grid", f"{args.plant} has no parameter {unknown[0]!r}")
    gain = _controller(args, plant, params)
    spec = SweepSpec(
        reference, grid.names, gain, fixed=tuple(params.items()), mechanical=mechanical,
        rtol=args.rtol, atol=args.atol, h2=args.h2, label=args.plant,
    )
    out = Path(args.out)
    result = run_sweep(
        spec, grid, out, chunk_size=args.chunk_size, workers=args.workers, dask=args.dask,
        resume=args.resume, progress=not args.no_progress,
    )
    ds = result.dataset
    figures = plot_sweep(ds, out)
    gamma = ds["spectral_radius"].values
    doc = {
        "plant": args.plant,
        "path": spec.path,
        "grid": grid.to_dict(),
        "spectral_radius": gamma.tolist(),
        "unstable_fraction": float(np.mean(gamma >= 1.0)),
        "min_spectral_radius": float(gamma.min()),
        "max_spectral_radius": float(gamma.max()),
        "not_converged": int(np.sum(~ds["converged"].values)),
        "points": grid.size,
        "controller": gain.source,
        "executor": result.executor,
        "computed_chunks": len(result.computed),
        "reused_chunks": len(result.reused),
        "elapsed_s": result.elapsed_s,
        "files": [str(result.path), str(out / "manifest.json"), *(str(p) for p in figures.values())],
    }
    if args.h2:
        doc["h2_norm"] = ds["h2_norm"].values.tolist()
    return doc


def _unknown_parameters(reference: str, names) -> list[str]:
    """Grid names that the plant function does not accept (empty when it takes **kwargs)."""
    from robustness.sweep import resolve

    try:
        sig = inspect.signature(resolve(reference))
    except (TypeError, ValueError):
        return []
    if any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
        return []
    return [n for n in names if n not in sig.parameters]


def _print_bound(r: dict) -> None:
    dec = r["decrease_condition"]
    print(f"Lemma 7 bound for {r['plant']} over {r['periods']} periods, {r['samples']} trajectories with |x0| = {r['rho0']}")
    print(f"  max |x(t)| / rho_bar(t) = {r['max_ratio']:.15f} (<= 1 by the lemma)")
    print(f"  rho_bar: max {max(r['rho_bar']['value']):.6g}, at the end {r['rho_bar']['value'][-1]:.6g}; "
          f"closed-loop spectral radius {r['closed_loop']['spectral_radius']:.10g}")
    held = "holds for every" if dec["holds_for_all_t1"] else f"holds for {100 * dec['fraction_holds']:.1f} % of the"
    print(f"  decrease condition rho_bar(t1 + T) < rho_bar(t1): {held} t1 in {dec['t1_range']} "
          f"(ratio {dec['min_ratio']:.4g} .. {dec['max_ratio']:.4g})")
    if "noise" in r:
        nz = r["noise"]
        for lab, a, b in zip(nz["outputs"], nz["rms_open_loop"], nz["rms_closed_loop"]):
            print(f"  white noise {lab}: RMS open loop {a:.4g}, closed loop {b:.4g}")
    for f in r["files"]:
        print(f"  {f}")


def run_bound_command(args) -> dict:
    """Run ``pstudio bound`` from parsed arguments; return the JSON document."""
    from periodic.analysis.floquet import floquet
    from robustness.bound import trajectory_bound, white_noise_responses
    from robustness.plots import plot_noise_response, plot_trajectory_bound
    from studio.plant_loader import parse_params

    _require(args, [
        ("periods", lambda v: v >= 2, "must be at least 2"),
        ("samples", _positive, "must be a positive number of trajectories"),
        ("rho0", lambda v: math.isfinite(v) and v > 0, "must be finite and > 0"),
        ("steps_per_period", _positive, "must be at least 1"),
    ])
    if args.noise:
        _require(args, [
            ("noise_periods", lambda v: v >= 2, "must be at least 2"),
            ("noise_intensity", lambda v: math.isfinite(v) and v > 0, "must be finite and > 0"),
        ])
    params = parse_params(args.param)
    plant = _nominal(args, params)
    if not isinstance(plant, ContinuousPeriodicSystem):
        raise InvalidArgumentError("PLANT", "the trajectory bound of Lemma 7 is for continuous-time plants")
    gain = _controller(args, plant, params)
    closed = gain.closed_loop(plant)
    bound = trajectory_bound(
        closed, periods=args.periods, samples=args.samples, rho0=args.rho0,
        steps_per_period=args.steps_per_period, seed=args.seed,
    )
    out = Path(args.out)
    files = [plot_trajectory_bound(bound, out / "trajectory_bound.png")]
    doc = {
        "plant": args.plant,
        "controller": gain.source,
        "periods": args.periods,
        "samples": args.samples,
        "rho0": args.rho0,
        "rho_bar": {"t": bound.t.tolist(), "value": bound.rho_bar.tolist()},
        "max_ratio": bound.max_ratio,
        "decrease_condition": bound.decrease.to_dict(),
        "closed_loop": {"spectral_radius": floquet(closed).spectral_radius},
    }
    if args.noise:
        outputs = NOISE_OUTPUTS.get(_plant_reference(args.plant), {"x[0]": 0})
        resp = white_noise_responses(
            plant, gain, outputs, periods=args.noise_periods, intensity=args.noise_intensity, seed=args.seed
        )
        doc["noise"] = resp.to_dict()
        files += [plot_noise_response(resp, i, out / f"noise_{i}.png") for i in range(len(outputs))]
    doc["files"] = [str(f) for f in files]
    return doc


def register(subparsers, emit) -> None:
    """Add ``sweep`` and ``bound`` to the ``pstudio`` sub-command parsers."""
    p = subparsers.add_parser("sweep", help="closed-loop Floquet multipliers over a grid of plant parameters")
    p.add_argument("plant", metavar="PLANT", help="built-in name or module:function")
    p.add_argument("--grid", action="append", required=True, metavar="NAME=LO:HI:COUNT",
                   help="parameter axis (repeatable; NAME=log:LO:HI:COUNT for geometric spacing)")
    p.add_argument("--param", action="append", metavar="NAME=VALUE", help="fixed plant parameter (repeatable)")
    p.add_argument("--design", metavar="FILE", help="controller from pstudio design --save (default: H2 design at nominal)")
    p.add_argument("--out", default="out/sweep", metavar="DIR", help="output folder (default: out/sweep)")
    p.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: CPUs; 1 = in process)")
    p.add_argument("--dask", metavar="ADDRESS|local", help="run the chunks on a Dask cluster")
    p.add_argument("--resume", action="store_true", help="continue an interrupted sweep in --out")
    p.add_argument("--h2", action="store_true", help="also the closed-loop H2 norm at every point (slow)")
    p.add_argument("--chunk-size", type=int, default=16, metavar="N", help="points per chunk (default 16)")
    p.add_argument("--rtol", type=float, default=1e-10, help="relative accuracy of gamma (default 1e-10)")
    p.add_argument("--atol", type=float, default=0.0,
                   help="absolute accuracy of gamma, alpha/beta path (default 0; e.g. 1e-14 is faster deep in the stable region)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.set_defaults(func=lambda args: emit(run_sweep_command(args), args.json, _print_sweep))

    p = subparsers.add_parser("bound", help="trajectory bound of Lemma 7 for the closed loop (Camino & Santos 2018)")
    p.add_argument("plant", metavar="PLANT", help="built-in name or module:function (continuous time)")
    p.add_argument("--param", action="append", metavar="NAME=VALUE", help="plant parameter (repeatable)")
    p.add_argument("--design", metavar="FILE", help="controller from pstudio design --save (default: H2 design)")
    p.add_argument("--periods", type=int, default=10, metavar="P", help="horizon in periods (default 10)")
    p.add_argument("--samples", type=int, default=100, metavar="S", help="random initial conditions (default 100)")
    p.add_argument("--rho0", type=float, default=1.0, help="radius of the initial-condition ball (default 1)")
    p.add_argument("--steps-per-period", type=int, default=200, metavar="N", help="time grid (default 200)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--noise", action="store_true", help="also the white-noise responses (Figs 2-3)")
    p.add_argument("--noise-periods", type=int, default=50, metavar="P", help="noise record length (default 50)")
    p.add_argument("--noise-intensity", type=float, default=100.0, help="W = value * I (default 100)")
    p.add_argument("--out", default="out/bound", metavar="DIR", help="output folder (default: out/bound)")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.set_defaults(func=lambda args: emit(run_bound_command(args), args.json, _print_bound))

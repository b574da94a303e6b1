"""``pstudio sweep``: Floquet multipliers over a tensor grid of plant parameters.

:func:`run` returns the JSON document of DESIGN.md (``grid``, ``spectral_radius``,
``unstable_fraction``, ``files``), :func:`print_result` the human summary.

* closed loop (default): a fixed state-feedback controller (``design``, a file from
  ``pstudio design --save``, or the H2 (Riccati) design at the nominal plant) connected
  to the plant at every grid point -- Camino & Santos 2018, Figs 5--7;
* open loop (``open_loop=True``): the plant's own multipliers, e.g. the Ince--Strutt
  stability chart of the Mathieu equation (McLachlan 1947)::

      pstudio sweep mathieu --param damping=0 --grid q=0:1:41 --grid a=-0.5:3:71 --open-loop

  For the undamped Mathieu equation the chart shows the classic transition curves
  :math:`a_r(q)`, :math:`b_r(q)` on top (:mod:`robustness.ince_strutt`) as a check.

The results are written as a netCDF dataset plus figures (:func:`robustness.plots.plot_sweep`).
The rotor blade's ``alpha``/``beta`` (exact mass/damping scaling) take the batched path of
:mod:`robustness.mechanical`; any other plant is built per point.
"""

from __future__ import annotations

import inspect
from pathlib import Path

import numpy as np

from periodic import InvalidArgumentError
from periodic.validation import positive_integer

__all__ = ["SCALED_MECHANICAL", "parse_axis", "parse_grid", "reference_curves", "run", "print_result"]

#: Plant functions whose ``alpha``/``beta`` are exactly the mass/damping scalings of a
#: mechanical model: ``plant(alpha, beta) == model().to_state_space(alpha, beta)``.
SCALED_MECHANICAL = {"plants.rotor_blade:system": "plants.rotor_blade:mechanical_model"}

_MATHIEU = "plants.mathieu:system"


def parse_axis(text: str):
    """One ``--grid NAME=LO:HI:COUNT`` (or ``NAME=log:LO:HI:COUNT``) option as a
    :class:`robustness.grid.GridAxis`; errors name ``--grid``."""
    from robustness.grid import parse_axis as parse

    try:
        return parse(text)
    except InvalidArgumentError as exc:
        raise InvalidArgumentError("--grid", exc.message) from None


def parse_grid(texts) -> object:
    """The :class:`robustness.grid.TensorGrid` of repeated ``--grid`` options (first outermost)."""
    from robustness.grid import TensorGrid

    return TensorGrid(tuple(parse_axis(t) for t in texts or ()))


def reference_curves(reference: str, fixed: dict, grid) -> tuple[dict, str] | None:
    """Known stability boundaries to draw on the chart of a sweep, or ``None``.

    The undamped Mathieu equation (``damping=0``) swept over ``a`` and ``q``: its
    transition curves :math:`a_r(q)`, :math:`b_r(q)` (McLachlan 1947;
    :func:`robustness.ince_strutt.transition_curves`), in the form of
    :func:`robustness.plots.plot_stability_region` (``{label: {"q": ..., "a": ...}}``)
    with the legend text.  The chart is symmetric in q (:math:`q \\to -q` maps the set of
    curves onto itself), so negative q use :math:`|q|`.
    """
    from robustness.ince_strutt import transition_curves

    if reference != _MATHIEU or set(grid.names) != {"a", "q"} or float(fixed.get("damping", 0.1)) != 0.0:
        return None
    axes = {a.name: a.array for a in grid.axes}
    q = np.linspace(axes["q"].min(), axes["q"].max(), 401)
    curves = transition_curves(np.abs(q), float(axes["a"].max()))
    return (
        {label: {"q": q, "a": a} for label, a in curves.items()},
        "transition curves a_r(q), b_r(q) (McLachlan 1947)",
    )


def _unknown_parameters(reference: str, names) -> list[str]:
    """Grid names that the plant function does not accept (empty when it takes **kwargs)."""
    from plants.loader import resolve

    try:
        sig = inspect.signature(resolve(reference))
    except (TypeError, ValueError):
        return []
    if any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values()):
        return []
    return [n for n in names if n not in sig.parameters]


def run(
    plant: str,
    grid,
    params: dict | None = None,
    *,
    open_loop: bool = False,
    design=None,
    out="out/sweep",
    workers: int | None = None,
    dask: str | None = None,
    resume: bool = False,
    h2: bool = False,
    chunk_size: int = 16,
    rtol: float = 1e-10,
    atol: float = 0.0,
    progress: bool = True,
) -> dict:
    """``pstudio sweep PLANT --grid ...``: run the sweep, write the dataset and figures.

    Parameters
    ----------
    plant : str
        Built-in name or ``module:function`` (the grid names are its parameters).
    grid : sequence of str
        The axes, ``NAME=LO:HI:COUNT`` or ``NAME=log:LO:HI:COUNT`` (first outermost).
    params : dict, optional
        Plant parameters held fixed.
    open_loop : bool
        Sweep the plant's own multipliers (u = 0) instead of a closed loop.
    design : path, optional
        Closed loop: the controller file (default: the H2 design at the nominal plant).
    out : path
        Output folder (dataset, manifest, chunk files, figures).
    workers, dask, resume, chunk_size
        Where and how the chunks run (:func:`robustness.sweep.run_sweep`).
    h2 : bool
        Also the H2 norm of the loop at every point.
    rtol, atol : float
        Accuracy target of the spectral radius (:class:`robustness.sweep.SweepSpec`).
    progress : bool
        Progress bar on stderr.

    Returns
    -------
    dict
        ``grid``, ``spectral_radius`` (nested lists, first name outermost),
        ``unstable_fraction`` (share of points with growing solutions,
        :math:`\\gamma > 1` beyond the accuracy band), ``stability_fractions``
        (asymptotic / marginal / unstable), ``files`` and the run's records.
    """
    from robustness.plots import plot_sweep
    from robustness.sweep import STABILITY_CLASSES, SweepSpec, check_accuracy, run_sweep
    from studio.commands import _fixed_gain
    from studio.plant_loader import load_plant, plant_reference

    # cheap checks first: no plant is built and no design is run before they pass
    if workers is not None:
        positive_integer("workers", workers)
    positive_integer("chunk_size", chunk_size)
    check_accuracy(rtol, atol)
    if open_loop and design:
        raise InvalidArgumentError("--design", "a controller file makes no sense for an open-loop sweep")
    tensor = parse_grid(grid)
    params = dict(params or {})
    reference = plant_reference(plant)
    mechanical = SCALED_MECHANICAL.get(reference)
    if mechanical is not None and not set(tensor.names) <= {"alpha", "beta"}:
        mechanical = None
    nominal = load_plant(plant, params)
    unknown = _unknown_parameters(reference, tensor.names)
    if unknown:
        raise InvalidArgumentError("--grid", f"{plant} has no parameter {unknown[0]!r}")
    gain = None if open_loop else _fixed_gain._controller(plant, nominal, params, design)
    spec = SweepSpec(
        reference, tensor.names, gain, fixed=tuple(params.items()), mechanical=mechanical,
        rtol=rtol, atol=atol, h2=h2, label=plant,
    )
    out = Path(out)
    result = run_sweep(
        spec, tensor, out, chunk_size=chunk_size, workers=workers, dask=dask, resume=resume, progress=progress,
    )
    ds = result.dataset
    overlay = reference_curves(reference, params, tensor)
    curves, legend = overlay if overlay is not None else (None, "reference curves")
    figures = plot_sweep(ds, out, curves, curve_legend=legend)
    gamma = ds["spectral_radius"].values
    stability = ds["stability"].values
    shares = {name: float(np.mean(stability == code)) for code, name in enumerate(STABILITY_CLASSES)}
    doc = {
        "plant": plant,
        "loop": "open" if open_loop else "closed",
        "path": spec.path,
        "grid": tensor.to_dict(),
        "spectral_radius": gamma.tolist(),
        "unstable_fraction": shares["unstable"],
        "stability_fractions": shares,
        "stability_tolerance": spec.stability_tolerance,
        "min_spectral_radius": float(gamma.min()),
        "max_spectral_radius": float(gamma.max()),
        "not_converged": int(np.sum(~ds["converged"].values)),
        "points": tensor.size,
        "controller": "none (open loop, u = 0)" if open_loop else gain.source,
        "executor": result.executor,
        "computed_chunks": len(result.computed),
        "reused_chunks": len(result.reused),
        "elapsed_s": result.elapsed_s,
        "files": [str(result.path), str(out / "manifest.json"), *(str(p) for p in figures.values())],
    }
    if curves:
        doc["reference_curves"] = sorted(curves)
    if h2:
        doc["h2_norm"] = ds["h2_norm"].values.tolist()
    return doc


def print_result(r: dict) -> None:
    """Human summary of a ``sweep`` document."""
    sizes = " x ".join(f"{k} ({len(v)})" for k, v in r["grid"].items())
    print(f"{'open-loop ' if r['loop'] == 'open' else ''}sweep of {r['plant']} over {sizes}: {r['points']} points, {r['path']} path, {r['executor']}")
    print(f"  chunks computed {r['computed_chunks']}, reused {r['reused_chunks']}; {r['elapsed_s']:.1f} s")
    print(f"  gamma in [{r['min_spectral_radius']:.6g}, {r['max_spectral_radius']:.6g}]; "
          f"unstable fraction {r['unstable_fraction']:.4f}")
    shares = r["stability_fractions"]
    if shares["marginal"]:
        print(f"  asymptotically stable {shares['asymptotic']:.4f}, marginal (|gamma - 1| <= "
              f"{r['stability_tolerance']:.0e}) {shares['marginal']:.4f}, unstable {shares['unstable']:.4f}")
    if r.get("reference_curves"):
        print(f"  stability chart with the transition curves {', '.join(r['reference_curves'])} (McLachlan 1947)")
    if r["not_converged"]:
        print(f"  warning: {r['not_converged']} points did not reach the accuracy target")
    for f in r["files"]:
        print(f"  {f}")

r"""Figures of the Bo105 report section, after Brillante et al. 2016, Figs 3.2, 4.1, 4.2, 4.4, 4.5.

One function per figure, each drawn from a :class:`~studio.workflows.bo105.results.WorkflowResult`
with matplotlib's object-oriented API (no global state, no display needed) and written as PNG:

* :func:`singular_value_figure` -- identification singular values (cf. Fig. 3.2);
* :func:`hub_load_figure` -- 4, 8, 12/rev hub-load harmonics, baseline and the stable closed
  loops, per aerodynamic model (cf. Figs 4.1, 4.4);
* :func:`voltage_figure` -- blade-1 voltage over the last revolutions (cf. Figs 4.2, 4.5).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from studio.workflows.bo105 import models as bm
from studio.workflows.bo105.results import LOADS, MODELS, WorkflowResult

__all__ = ["FILES", "report_figures", "singular_value_figure", "hub_load_figure", "voltage_figure"]

#: Figure key -> PNG file name (the keys are those the report refers to).
FILES = {
    "sv": "bo105_singular_values.png",
    "bars_design": "bo105_hub_loads_design.png",
    "bars_validation": "bo105_hub_loads_validation.png",
    "voltage": "bo105_voltage.png",
}
_DPI = 110


def _figure(size):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    return fig


def singular_value_figure(res: WorkflowResult, path: Path) -> None:
    """Log-mean singular values of both identifications, the k = 0 values, and the chosen order."""
    fig = _figure((6.4, 4.2))
    ax = fig.add_subplot()
    for label, ident in (("design model", res.identification), ("validation model", res.validation_identification)):
        sv = ident.mean_singular_values
        ax.semilogy(np.arange(1, sv.size + 1), sv, "o-", ms=3, lw=1, label=f"{label} (order {ident.result.order})")
    s0 = np.asarray(res.identification.result.singular_values[0])
    ax.semilogy(np.arange(1, s0.size + 1), s0 / s0[0], "k.", ms=3, label="design model, k = 0 only")
    ax.axvline(res.identification.result.order + 0.5, color="gray", ls="--")
    ax.set_xlabel("index i")
    ax.set_ylabel(r"$\sigma_i(R_{22k})/\sigma_1$ (log-mean over k)")
    ax.set_title(f"Identification singular values (horizon {res.identification.result.horizon})")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=_DPI)


def hub_load_figure(res: WorkflowResult, aero: str, path: Path) -> None:
    """Bars of the 4, 8, 12/rev hub-load amplitudes on model ``aero``: baseline, then each design."""
    fig = _figure((11, 3.6))
    axes = fig.subplots(1, 3)
    # steady amplitudes only: a loop that is not stable (exact linearization or nonlinear run) has no bar
    series = [("baseline", res.baselines[aero].hub_harmonics)] + [
        (d.name if d.runs[aero].stable else f"{d.name} (unstable)", d.runs[aero].steady_harmonics)
        for d in res.designs if aero in d.runs]
    width = 0.8 / len(series)
    for li, (ax, load) in enumerate(zip(axes, LOADS)):
        for si, (name, h) in enumerate(series):
            vals = np.full(3, np.nan) if h is None else h[:, li]
            ax.bar(np.arange(3) + (si - (len(series) - 1) / 2) * width, vals, width, label=name)
        ax.set_xticks(range(3), ["4/rev", "8/rev", "12/rev"])
        ax.set_yscale("log")
        ax.set_title(f"{load} ({'N' if load == 'F_Z' else 'N m'})")
        ax.grid(True, axis="y", which="both", alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.suptitle(f"Hub-load harmonics, {res.model_label(aero)} model, mu = 0.23 "
                 f"(cf. Brillante et al. 2016, Fig. {'4.1' if aero == 'design' else '4.4'})")
    fig.tight_layout()
    fig.savefig(path, dpi=_DPI)


def voltage_figure(res: WorkflowResult, path: Path) -> None:
    """Blade-1 voltage of every design over the last four revolutions, one panel per model."""
    fig = _figure((10, 5))
    axes = fig.subplots(2, 1, sharex=True)
    for ax, aero in zip(axes, MODELS):
        for d in res.designs:
            r = d.closed_loop.get(aero)
            if r is None:
                continue
            n = min(4 * bm.SIM_STEPS, r.voltages.shape[0])
            revs = r.psi[-n:] / (2 * np.pi)
            ax.step(revs, r.voltages[-n:, 0], where="post", lw=0.9, label=d.name)
        ax.set_ylabel(f"blade 1 voltage (V), {aero}")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[-1].set_xlabel("revolutions")
    fig.suptitle("Applied voltage on blade 1, last revolutions (cf. Brillante et al. 2016, Figs 4.2, 4.5)")
    fig.tight_layout()
    fig.savefig(path, dpi=_DPI)


def report_figures(res: WorkflowResult, out: Path) -> dict:
    """Write the section's PNGs into ``out``; returns figure key -> file name (``FILES``)."""
    out = Path(out)
    singular_value_figure(res, out / FILES["sv"])
    for aero in MODELS:
        hub_load_figure(res, aero, out / FILES[f"bars_{aero}"])
    voltage_figure(res, out / FILES["voltage"])
    return dict(FILES)

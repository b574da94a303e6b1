r"""Figures of a robustness study, after Camino & Santos (ISMA 2018), Sec. 4.

* :func:`plot_gamma_surface` -- the surface :math:`\gamma(\alpha, \beta)` (Fig. 5) with the
  plane :math:`\gamma = 1`;
* :func:`plot_stability_region` -- the parameter plane coloured by stable
  (:math:`\gamma < 1`) and unstable, with the boundary :math:`\gamma = 1` (Fig. 7), and
  marginal (:math:`\gamma = 1` to the accuracy of the sweep) where there is such a region,
  e.g. the Ince--Strutt chart of the undamped Mathieu equation (McLachlan 1947), with
  reference curves drawn on top;
* :func:`plot_gamma_zoom` -- the surface restricted to the box around the boundary
  (Fig. 6);
* :func:`plot_gamma_line` -- :math:`\gamma` along a one-parameter sweep;
* :func:`plot_trajectory_bound` -- :math:`\bar\rho(t)` of Lemma 7 and the norms of sampled
  trajectories (Fig. 4);
* :func:`plot_noise_response` -- open- vs closed-loop white-noise responses (Figs 2--3).

Every function takes the data object, writes one PNG atomically (``os.replace`` of a
temporary file) and returns its path.  Sweeps over more than two parameters are shown as
the worst case (maximum of :math:`\gamma`) over the parameters after the first two.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robustness.store import atomic_path

__all__ = [
    "plot_gamma_surface",
    "plot_stability_region",
    "plot_gamma_zoom",
    "plot_gamma_line",
    "plot_sweep",
    "plot_trajectory_bound",
    "plot_noise_response",
    "boundary_box",
]


def _figure(size: tuple[float, float]):
    """A stand-alone matplotlib Figure (no pyplot state, no backend switching)."""
    from matplotlib.figure import Figure

    return Figure(figsize=size)


def _save(fig, path) -> Path:
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110, bbox_inches="tight")
    return path


def _axes3d(fig):
    import mpl_toolkits.mplot3d  # noqa: F401 - registers the 3d projection

    return fig.add_subplot(projection="3d")


def _plane(dataset, variable: str = "spectral_radius"):
    """(x name, y name, x values, y values, values (nx, ny), note) of a >= 2-D sweep
    (the maximum over the parameters after the first two)."""
    values = dataset[variable]
    dims = list(values.dims)
    note = ""
    if len(dims) > 2:
        values = values.max(dim=dims[2:])
        note = f" (max over {', '.join(dims[2:])})"
    x, y = dims[0], dims[1]
    return x, y, dataset[x].values, dataset[y].values, values.transpose(x, y).values, note


def _loop_word(dataset) -> str:
    return "open-loop" if dataset.attrs.get("loop") == "open" else "closed-loop"


def boundary_box(gamma: np.ndarray) -> tuple[slice, slice]:
    """Index box of the grid cells around the stability boundary, one cell of margin.

    The box covers every point with :math:`\\gamma \\ge 1` and its neighbours; without
    unstable points, the points in the top decile of :math:`\\gamma` (closest to the
    boundary).
    """
    mask = gamma >= 1.0
    if not mask.any():
        mask = gamma >= np.quantile(gamma, 0.9)
    rows, cols = np.nonzero(mask)
    r0, r1 = max(rows.min() - 1, 0), min(rows.max() + 2, gamma.shape[0])
    c0, c1 = max(cols.min() - 1, 0), min(cols.max() + 2, gamma.shape[1])
    if r1 - r0 < 2:
        r0, r1 = max(r0 - 1, 0), min(r1 + 1, gamma.shape[0])
    if c1 - c0 < 2:
        c0, c1 = max(c0 - 1, 0), min(c1 + 1, gamma.shape[1])
    return slice(r0, r1), slice(c0, c1)


def _surface(ax, X, Y, G):
    ax.plot_surface(X, Y, G, cmap="viridis", edgecolor="k", linewidth=0.2, alpha=0.9)
    ax.plot_surface(X, Y, np.ones_like(G), color="tab:red", alpha=0.25)


def plot_gamma_surface(dataset, path) -> Path:
    """The spectral radius over the first two parameters (Camino & Santos 2018, Fig. 5)."""
    x, y, xv, yv, G, note = _plane(dataset)
    X, Y = np.meshgrid(xv, yv, indexing="ij")
    fig = _figure((7.5, 5.5))
    ax = _axes3d(fig)
    _surface(ax, X, Y, G)
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_zlabel(r"$\gamma = \max_i|\mu_i|$")
    ax.set_title(f"{_loop_word(dataset)} spectral radius{note}; red plane: $\\gamma = 1$")
    return _save(fig, path)


def plot_stability_region(dataset, path, curves=None, *, curve_legend: str = "reference curves") -> Path:
    """Stable (gamma < 1) and unstable parts of the parameter plane (Camino & Santos 2018, Fig. 7).

    Parameters
    ----------
    dataset : xarray.Dataset
        A sweep (:func:`robustness.sweep.assemble_dataset`) over at least two parameters.
    path : path
        The PNG to write.
    curves : mapping, optional
        Reference curves drawn on top: label -> {parameter: values, other parameter:
        values} (the two plotted parameters; e.g. the transition curves
        :math:`a_r(q)`, :math:`b_r(q)` of :mod:`robustness.ince_strutt` over a Mathieu sweep);
        each is labelled at its last point inside the plot.
    curve_legend : str
        Legend entry of the reference curves.

    Notes
    -----
    Without a marginal region this is the two-colour chart of Fig. 7 with the contour
    :math:`\\gamma = 1`.  Where points are marginal (the dataset's ``stability``
    variable: :math:`|\\gamma - 1|` within the accuracy of the sweep) a third colour shows
    them and the line drawn is the boundary of the unstable region instead (a contour
    of :math:`\\gamma` at 1 would follow rounding errors there).
    """
    from matplotlib.colors import ListedColormap

    x, y, xv, yv, G, note = _plane(dataset)
    if "stability" in dataset:
        _, _, _, _, S, _ = _plane(dataset, "stability")
    else:
        S = np.where(G < 1.0, 0, 2)
    marginal = bool(np.any(S == 1))
    fig = _figure((7, 4.8))
    ax = fig.add_subplot()
    if marginal:
        cmap = ListedColormap(["gold", "yellowgreen", "tab:blue"])
        ax.pcolormesh(xv, yv, S.T.astype(float), cmap=cmap, vmin=-0.5, vmax=2.5, shading="nearest")
        if S.min() < 2 <= S.max() and min(S.shape) > 1:
            ax.contour(xv, yv, (S == 2).T.astype(float), levels=[0.5], colors="k", linewidths=1.2)
    else:
        ax.pcolormesh(xv, yv, (G >= 1.0).T.astype(float), cmap=ListedColormap(["gold", "tab:blue"]), vmin=0, vmax=1, shading="nearest")
        if G.min() < 1.0 < G.max() and min(G.shape) > 1:
            ax.contour(xv, yv, G.T, levels=[1.0], colors="k", linewidths=1.2)
    for k, (label, curve) in enumerate((curves or {}).items()):
        cx, cy = np.asarray(curve[x], dtype=float), np.asarray(curve[y], dtype=float)
        ax.plot(cx, cy, "--", color="tab:red", lw=1.0, label=curve_legend if k == 0 else None)
        inside = np.flatnonzero((cx >= xv.min()) & (cx <= xv.max()) & (cy >= yv.min()) & (cy <= yv.max()))
        if inside.size:
            j = inside[-1]
            ax.annotate(label, (cx[j], cy[j]), textcoords="offset points", xytext=(2, 2), fontsize=7, color="tab:red")
    if curves:
        ax.set_xlim(xv.min(), xv.max())
        ax.set_ylim(yv.min(), yv.max())
        ax.legend(loc="best", fontsize=8)
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    if marginal:
        words = ("asymptotically stable (yellow)", "marginal $\\gamma = 1$ (green)", "unstable (blue)")
        shares = [f"{w} {100 * float(np.mean(S == c)):.1f} %" for c, w in enumerate(words) if np.any(S == c)]
        ax.set_title(f"{_loop_word(dataset)}{note}: " + ", ".join(shares), fontsize=9)
    else:
        frac = float(np.mean(G >= 1.0))
        ax.set_title(f"stable $\\gamma<1$ (yellow) / unstable (blue){note}: {100 * frac:.1f} % unstable")
    return _save(fig, path)


def plot_gamma_zoom(dataset, path) -> Path:
    """The gamma surface in the box around the stability boundary (Camino & Santos 2018, Fig. 6)."""
    x, y, xv, yv, G, note = _plane(dataset)
    rs, cs = boundary_box(G)
    X, Y = np.meshgrid(xv[rs], yv[cs], indexing="ij")
    fig = _figure((7.5, 5.5))
    ax = _axes3d(fig)
    _surface(ax, X, Y, G[rs, cs])
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    ax.set_zlabel(r"$\gamma$")
    ax.set_title(f"zoom on the stability boundary{note}")
    return _save(fig, path)


def plot_gamma_line(dataset, path) -> Path:
    """Gamma along a one-parameter sweep, with the stability limit."""
    gamma = dataset["spectral_radius"]
    x = gamma.dims[0]
    fig = _figure((7, 4))
    ax = fig.add_subplot()
    ax.plot(dataset[x].values, gamma.values, "o-", ms=3)
    ax.axhline(1.0, color="tab:red", lw=1, ls="--", label=r"$\gamma = 1$")
    ax.set_xlabel(x)
    ax.set_ylabel(r"$\gamma = \max_i|\mu_i|$")
    ax.legend()
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_sweep(dataset, out_dir, curves=None, *, curve_legend: str = "reference curves") -> dict[str, Path]:
    """All sweep figures that apply to the dataset's dimension, written to ``out_dir``.

    ``curves`` are reference curves for the stability chart (:func:`plot_stability_region`).
    The zoom on the boundary (Fig. 6) is drawn for closed-loop sweeps.
    """
    out_dir = Path(out_dir)
    if dataset["spectral_radius"].ndim == 1:
        return {"gamma_line": plot_gamma_line(dataset, out_dir / "gamma_line.png")}
    figures = {
        "gamma_surface": plot_gamma_surface(dataset, out_dir / "gamma_surface.png"),
        "stability_region": plot_stability_region(
            dataset, out_dir / "stability_region.png", curves, curve_legend=curve_legend
        ),
    }
    if dataset.attrs.get("loop") != "open":
        figures["gamma_zoom"] = plot_gamma_zoom(dataset, out_dir / "gamma_zoom.png")
    return figures


def plot_trajectory_bound(bound, path, *, max_curves: int = 100) -> Path:
    """Lemma 7 bound and trajectory norms (Camino & Santos 2018, Fig. 4)."""
    fig = _figure((7.5, 4.5))
    ax = fig.add_subplot()
    for k, norms in enumerate(bound.norms[:max_curves]):
        ax.plot(bound.t, norms, ":", color="tab:red", lw=0.7, label=r"$\|x(t)\|_2$" if k == 0 else None)
    ax.plot(bound.t, bound.rho_bar, "k-", lw=1.6, label=r"$\bar\rho(t) = \rho_0\lambda_{\max}^{1/2}(X(t,t_0))$")
    ax.set_yscale("log")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("norm")
    ax.set_title(f"Lemma 7 bound, {bound.norms.shape[0]} initial conditions with $\\|x_0\\| = {bound.rho0:g}$; "
                 f"max ratio {bound.max_ratio:.6f}")
    ax.legend()
    ax.grid(alpha=0.3, which="both")
    return _save(fig, path)


def plot_noise_response(response, index: int, path) -> Path:
    """Open-loop (dashed black) vs closed-loop (red) response of one output (Figs 2--3)."""
    fig = _figure((7.5, 3.8))
    ax = fig.add_subplot()
    ax.plot(response.t, response.open_loop[:, index], "k--", lw=0.8, label="open loop")
    ax.plot(response.t, response.closed_loop[:, index], "-", color="tab:red", lw=0.8, label="closed loop")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(response.labels[index])
    ax.set_title(
        f"{response.labels[index]}: white noise, intensity {response.intensity:g} I, x0 = 0 "
        f"(RMS {response.rms_open[index]:.3g} -> {response.rms_closed[index]:.3g})"
    )
    ax.legend(loc="upper right")
    ax.grid(alpha=0.3)
    return _save(fig, path)

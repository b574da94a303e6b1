"""The LMI section of the demo report: the rotor blade designed by LMI, nominal and robust.

Three results, each against an independent reference or certificate:

1. the sampled-data H2 state-feedback LMI (:func:`studio.methods.lmi_methods.run_lmi_design`, method
   ``lmi``) at N samples per period against the discrete periodic Riccati solution of the
   same sampled-data plant (must agree) and against the continuous optimum of the periodic
   Riccati differential equation (the gap is the zero-order-hold loss, O(1/N));
2. the variance-bounded LMI (half the H2-optimal gain's mean-square control), which the
   Riccati equation cannot pose;
3. the robust guaranteed-cost LMI (``robust-lmi``) over the corners of a mass/damping box,
   whose gain is then checked on a grid of the box (:func:`lmi.design.box_check.check_box_gains`) next
   to the nominal Riccati gain of the same sampled-data plant.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TextIO

import numpy as np

__all__ = ["BOX", "lmi_report_section"]

#: The mass/damping box of the robust design (alpha scales M, beta scales D).
BOX = {"alpha": (0.9, 1.1), "beta": (0.8, 1.2)}


def _convergence(steps, log):
    from studio.methods.lmi_methods import run_lmi_design
    from lmi.design.sampled_data import sampled_data_plant
    from periodic.design.h2_feedback import h2_state_feedback
    from plants import rotor_blade

    rows = []
    for N in steps:
        print(f"[demo] rotor-blade sampled-data LMI, N = {N}", file=log)
        r = run_lmi_design(rotor_blade.system(), "lmi", {"steps": N})
        riccati = h2_state_feedback(sampled_data_plant(rotor_blade.system(), N)).h2_closed_loop
        sd = r.details["sampled_data"]  # holds the PRDE optimum and the excess over it
        rows.append((N, r.h2_closed_loop, riccati, sd["excess_over_continuous"], r.solver["time_s"], r.solver["status"]))
    return sd["continuous_optimum"], rows


def _robust(steps, points, log):
    from lmi.design.box_check import check_box_gains
    from studio.methods.lmi_methods import run_lmi_design
    from lmi.design.sampled_data import sampled_data_plant
    from periodic.design.h2_feedback import h2_state_feedback
    from plants import rotor_blade

    print(f"[demo] rotor-blade robust LMI over {BOX}, N = {steps}", file=log)
    corners = [rotor_blade.system(a, b) for a in BOX["alpha"] for b in BOX["beta"]]
    centre = {k: 0.5 * (lo + hi) for k, (lo, hi) in BOX.items()}
    t0 = time.perf_counter()
    robust = run_lmi_design(rotor_blade.system(**centre), "robust-lmi", {"steps": steps, "vertices": corners})
    elapsed = time.perf_counter() - t0
    nominal = h2_state_feedback(sampled_data_plant(rotor_blade.system(**centre), steps))
    gains = {"robust": robust.controller["K"], "nominal": nominal.controller["K"]}
    checks = check_box_gains(rotor_blade.system, BOX, gains, points=points)
    return robust, nominal, checks, elapsed


def _variance_bounded(steps, log):
    from lmi.design.constrained import control_covariance
    from studio.methods.lmi_methods import run_lmi_design
    from lmi.design.sampled_data import sampled_data_plant
    from periodic.design.h2_feedback import h2_state_feedback
    from plants import rotor_blade

    print(f"[demo] rotor-blade H2 state feedback with half the control variance, N = {steps}", file=log)
    sd = sampled_data_plant(rotor_blade.system(), steps)
    free = h2_state_feedback(sd)
    v0 = float(np.mean(np.trace(control_covariance(sd, free.controller["K"]), axis1=1, axis2=2)))
    t0 = time.perf_counter()
    bounded = run_lmi_design(rotor_blade.system(), "lmi", {"steps": steps, "max_control_variance": 0.5 * v0})
    return free.h2_closed_loop, v0, bounded, time.perf_counter() - t0


def _figure(continuous, rows, checks, out: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    Ns = np.array([r[0] for r in rows], dtype=float)
    gaps = np.array([r[3] for r in rows])
    ax[0].loglog(Ns, 100 * gaps, "o-", label="LMI (sampled data) vs continuous optimum")
    ax[0].loglog(Ns, 100 * gaps[0] * Ns[0] / Ns, "k--", lw=0.8, label="1/N")
    ax[0].set_xlabel("samples per period N")
    ax[0].set_ylabel("H2 excess (%)")
    ax[0].set_title(f"ZOH loss; continuous optimum {continuous:.4f}", fontsize=9)
    ax[0].legend(fontsize=7)
    h = np.concatenate([c.h2[np.isfinite(c.h2)] for c in checks.values()])
    vmin, vmax = float(h.min()), float(h.max())
    for a, (name, c) in zip(ax[1:], checks.items()):
        al, be = c.axes["alpha"], c.axes["beta"]
        im = a.pcolormesh(be, al, np.where(np.isfinite(c.h2), c.h2, np.nan), shading="nearest", vmin=vmin, vmax=vmax)
        a.set_xlabel("beta (damping scale)")
        a.set_ylabel("alpha (mass scale)")
        a.set_title(f"{name} gain: H2 over the box (max {np.max(c.h2):.4f})", fontsize=9)
        fig.colorbar(im, ax=a)
    fig.tight_layout()
    path = out / "rotor_blade_lmi.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def lmi_report_section(out: Path, log: TextIO, *, quick: bool = False) -> list[str]:
    """Run the two LMI studies and return the report lines (writes ``rotor_blade_lmi.png``).

    ``quick`` uses N = (4, 8) and a robust design at N = 2 on a 3 x 3 grid (tests).
    """
    steps = (4, 8) if quick else (8, 16, 32)
    robust_steps, points = (2, 3) if quick else (28, 5)
    continuous, rows = _convergence(steps, log)
    robust, nominal, checks, t_robust = _robust(robust_steps, points, log)
    var_steps = 4 if quick else 16
    h2_free, v0, bounded, t_var = _variance_bounded(var_steps, log)
    figure = _figure(continuous, rows, checks, out)
    lines = [
        "## 4. Rotor-blade LMI designs (sampled data)",
        "",
        "The LMI engines are discrete: the continuous plant is designed on its exact sampled-data plant "
        "(ZOH control, state sampled N times per period, intersample cost integrated exactly), so every "
        "H2 norm below is the continuous-time H2 norm of the sampled-data loop. The LMI optimum must equal "
        "the discrete Riccati optimum of the same plant; the gap to the continuous Riccati (PRDE) optimum is "
        "the price of holding u between samples.",
        "",
        "| N | LMI (certified) | discrete Riccati | excess over the PRDE optimum | LMI time | status |",
        "|---|---|---|---|---|---|",
    ]
    lines += [f"| {N} | {h:.8f} | {ric:.8f} | {100 * gap:+.2f} % | {t:.1f} s | {st} |" for N, h, ric, gap, t, st in rows]
    lines += [
        "",
        f"Continuous optimum (PRDE): {continuous:.8f}.",
        "",
        f"Robust design (dilated LMIs with vertex-dependent Lyapunov matrices, one common gain) over the "
        f"corners of alpha in {list(BOX['alpha'])} (mass), beta in {list(BOX['beta'])} (damping), "
        f"N = {robust_steps}, solved in {t_robust:.0f} s; guaranteed cost {robust.objective:.6f}:",
        "",
        "| corner (alpha, beta) | certified H2 | guaranteed | spectral radius |",
        "|---|---|---|---|",
    ]
    corners = [(a, b) for a in BOX["alpha"] for b in BOX["beta"]]
    lines += [
        f"| ({a}, {b}) | {v.h2_certified:.6f} | {v.h2_guaranteed:.6f} | {v.spectral_radius:.4f} |"
        for (a, b), v in zip(corners, robust.vertices)
    ]
    lines += ["", f"Both gains on a {points} x {points} grid of the box:", ""]
    lines += ["| gain | stable on the grid | max spectral radius | worst H2 (where) | H2 at the centre |", "|---|---|---|---|---|"]
    at_centre = {"robust": robust.h2_closed_loop, "nominal": nominal.h2_closed_loop}
    for name, c in checks.items():
        w = c.worst()
        lines.append(
            f"| {name} | {'yes' if c.stable else 'NO'} | {np.max(c.spectral_radius):.4f} | "
            f"{w['h2']:.6f} at alpha = {w['point']['alpha']:.3f}, beta = {w['point']['beta']:.3f} | {at_centre[name]:.6f} |"
        )
    lines += [
        "",
        "The corners of a mass/damping box are not the vertices of a polytope containing the interior plants "
        "(the plant depends on M^-1 and the matrix exponential), so the guarantee holds at the corners and the "
        "interior is the grid check's result.",
        "",
        f"![LMI designs]({figure.name})",
        "",
        f"An extra constraint the Riccati equation cannot take: the same sampled-data design (N = {var_steps}) "
        "with the mean-square control over the period bounded to half of what the H2-optimal gain uses "
        "(`--param max_control_variance=...`; certified from the closed-loop covariance):",
        "",
        "| design | mean-square control | H2 (certified) |",
        "|---|---|---|",
        f"| H2 optimal (Riccati) | {v0:.6g} | {h2_free:.6f} |",
        f"| variance-bounded LMI ({t_var:.0f} s) | {bounded.control_variance.certified_mean:.6g} "
        f"(bound {0.5 * v0:.6g}) | {bounded.h2_closed_loop:.6f} |",
        "",
    ]
    return lines

"""``pstudio demo``: the studio's main job, written as a report folder (Markdown + PNG).

Section 1 reproduces the open-loop analysis of the Camino--Santos rotor-blade system
(Camino & Santos 2018): Floquet exponents and H2 norm beside the published numbers, each computed
twice with different integration settings so that the number of converged digits is
visible rather than claimed.  Section 2 is the periodic H2 state-feedback design of the
same paper with the white-noise responses of its Figs 2-3.  Section 3 is the Bo105
active-twist individual-blade-control workflow of Brillante et al. 2015, 2016
(:mod:`studio.workflows.bo105.workflow`).  Section 4 designs the rotor blade by LMI: the sampled-data
LMI converging to the continuous Riccati optimum, and a robust gain over a mass/damping
box checked on a grid (:mod:`studio.workflows.lmi_report`).  Section 5 is an open-loop
sweep: the Ince--Strutt stability chart of the undamped Mathieu equation (McLachlan
1947), checked point by point against its transition curves.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TextIO

import numpy as np

__all__ = ["run_demo", "match_exponents", "MATHIEU_GRID"]

#: The demo's Ince--Strutt grid (``pstudio sweep mathieu --param damping=0 --open-loop``):
#: modest, so that the section runs in seconds; the first two tongues are in range.
MATHIEU_GRID = ("q=0:1:21", "a=-0.5:4.5:26")


def match_exponents(ours: np.ndarray, published: list[complex], period: float) -> list[tuple[complex, complex]]:
    """Pair each published exponent (upper half plane) with the nearest of ours.

    Imaginary parts are compared modulo 2*pi/T (exponents are defined only modulo it).
    """
    w = 2.0 * np.pi / period
    ours = np.asarray(ours)
    upper = ours[ours.imag >= 0]
    pairs = []
    used = set()
    for p in published:
        dim = (upper.imag - p.imag + w / 2) % w - w / 2
        dist = np.abs(upper.real - p.real) + np.abs(dim)
        for i in np.argsort(dist):
            if int(i) not in used:
                used.add(int(i))
                q = upper[int(i)]
                shift = np.round((p.imag - q.imag) / w) * w
                pairs.append((p, complex(q.real, q.imag + shift)))
                break
    return pairs


def _rotor_blade_section(out: Path, log: TextIO) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from periodic.analysis.h2 import continuous_h2_norm
    from periodic.analysis.floquet import floquet
    from plants import rotor_blade

    system = rotor_blade.system()
    channel = system.performance_channel()
    settings = [("rtol=1e-10, K=32", 1e-10, 32), ("rtol=1e-12, K=64", 1e-12, 64)]
    runs = []
    for label, rtol, K in settings:
        print(f"[demo] rotor-blade Floquet/H2 with {label}", file=log)
        t0 = time.perf_counter()
        fl = floquet(system, intervals=K, rtol=rtol)
        t1 = time.perf_counter()
        h2 = continuous_h2_norm(channel, gramian="both", intervals=K, rtol=rtol)
        t2 = time.perf_counter()
        runs.append((label, fl, h2, t1 - t0, t2 - t1))
    pub = rotor_blade.PUBLISHED
    fine = runs[-1][1]
    pairs_fine = match_exponents(fine.exponents, pub["exponents"], rotor_blade.PERIOD)
    pairs_coarse = match_exponents(runs[0][1].exponents, pub["exponents"], rotor_blade.PERIOD)

    lines = [
        "## 1. Rotor-blade system (Camino & Santos 2018): open-loop analysis",
        "",
        "Continuous periodic model, T = 0.2 s, 12 states (Camino & Santos 2018, Sec. 3). Multipliers from "
        "Magnus-6 transition factors on K sub-intervals and a periodic Schur decomposition; "
        "H2 norm (mean convention, Lemma 5) from the controllability and the observability "
        "gramian. Two independent settings are shown so the converged digits are visible.",
        "",
        "| published exponent | ours (" + runs[-1][0] + ") | ours (" + runs[0][0] + ") | difference from paper |",
        "|---|---|---|---|",
    ]
    for (p, q), (_, qc) in zip(pairs_fine, pairs_coarse):
        lines.append(
            f"| {p.real:.4f} ± {p.imag:.4f}j | {q.real:.10f} ± {q.imag:.10f}j | "
            f"{qc.real:.10f} ± {qc.imag:.10f}j | {q.real - p.real:+.4f} {q.imag - p.imag:+.4f}j |"
        )
    lines += ["", "| quantity | paper | " + " | ".join(r[0] for r in runs) + " |", "|---|---|---|---|"]
    lines.append(
        f"| H2 norm (controllability gramian) | {pub['h2_open_loop']} | "
        + " | ".join(f"{r[2].controllability:.11f}" for r in runs)
        + " |"
    )
    lines.append(
        "| H2 norm (observability gramian) | | " + " | ".join(f"{r[2].observability:.11f}" for r in runs) + " |"
    )
    lines.append("| spectral radius of the monodromy | | " + " | ".join(f"{r[1].spectral_radius:.12f}" for r in runs) + " |")
    lines.append("| Liouville check (relative error) | | " + " | ".join(f"{r[1].liouville_error:.1e}" for r in runs) + " |")
    lines.append(
        "| time Floquet / H2 (s) | | " + " | ".join(f"{r[3]:.2f} / {r[4]:.2f}" for r in runs) + " |"
    )
    h2_fine = runs[-1][2].controllability
    settings_gap = abs(runs[0][2].controllability - h2_fine) / h2_fine
    exp_gap = max(abs(q - qc) for (_, q), (_, qc) in zip(pairs_fine, pairs_coarse))
    paper_gap = max(abs(q - p) for p, q in pairs_fine)
    paper_rel = max(abs(q - p) / abs(p) for p, q in pairs_fine)
    verdict = (
        "The two settings agree far more closely than either agrees with the paper, so the difference "
        "is not integration error on our side; the paper does not state its integration method or tolerance."
        if max(settings_gap, exp_gap) < 1e-3 * min(abs(h2_fine - pub["h2_open_loop"]) / h2_fine, paper_gap)
        else "The two settings do not agree much better than with the paper: treat the digits with care."
    )
    lines += [
        "",
        f"Our open-loop H2 norm is {h2_fine:.9f} (the two settings differ by {settings_gap:.1e} relative), "
        f"{100 * (h2_fine / pub['h2_open_loop'] - 1):+.3f} % from the paper's {pub['h2_open_loop']}; the exponents "
        f"differ from the printed ones by up to {paper_gap:.4f} ({100 * paper_rel:.2f} % relative) and between our two "
        f"settings by {exp_gap:.1e}. {verdict}",
        "",
        "![multipliers](rotor_blade_multipliers.png)",
        "",
    ]

    fig, ax = plt.subplots(1, 2, figsize=(10, 4.5))
    th = np.linspace(0, 2 * np.pi, 400)
    ax[0].plot(np.cos(th), np.sin(th), "k-", lw=0.8)
    mu = fine.multipliers
    ax[0].plot(mu.real, mu.imag, "o", color="C3", label="open-loop multipliers")
    ax[0].set_aspect("equal")
    ax[0].set_title("Floquet multipliers (unit circle = stability limit)")
    ax[0].legend(loc="lower left", fontsize=8)
    ex = np.array([q for _, q in pairs_fine])
    pe = np.array([p for p, _ in pairs_fine])
    ax[1].plot(pe.real, pe.imag, "ks", mfc="none", label="Camino & Santos 2018 (printed)")
    ax[1].plot(ex.real, ex.imag, "x", color="C3", label="ours")
    ax[1].set_xlabel("Re (1/s)")
    ax[1].set_ylabel("Im (rad/s)")
    ax[1].set_title("characteristic exponents (upper half)")
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "rotor_blade_multipliers.png", dpi=110)
    plt.close(fig)
    return lines


def _rotor_blade_design_section(out: Path, log: TextIO) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from periodic import ContinuousPeriodicSystem
    from periodic.simulation.continuous import white_noise_response_continuous
    from periodic.analysis.floquet import floquet
    from periodic.design.h2_feedback import h2_state_feedback
    from plants import rotor_blade

    print("[demo] rotor-blade periodic H2 state feedback (PRDE)", file=log)
    plant = rotor_blade.system()
    design = h2_state_feedback(plant)
    pub = rotor_blade.PUBLISHED
    cert = design.certificate
    T = plant.period
    lines = [
        "## 2. Rotor-blade periodic H2 state feedback (Camino & Santos 2018, Lemma 6)",
        "",
        "Stabilizing periodic solution of the periodic Riccati differential equation (Hamiltonian "
        "multiple shooting, ordered QZ, backward refinement laps), gain K(t) = -R^-1 (B'X + S'). "
        "The certificate recomputes the closed-loop H2 norm from the closed loop's periodic Lyapunov "
        "equations, independently of the Riccati solution.",
        "",
        "| quantity | paper | ours |",
        "|---|---|---|",
        f"| H2 open loop | {pub['h2_open_loop']} | {design.h2_open_loop:.9f} |",
        f"| H2 closed loop (Riccati cost) | {pub['h2_closed_loop']} | {design.objective:.9f} |",
        f"| H2 closed loop (certificate, controllability / observability gramian) | | "
        f"{cert.h2:.9f} / {cert.h2_observability:.9f} |",
        f"| reduction | ~60 % | {100 * (1 - design.h2_closed_loop / design.h2_open_loop):.2f} % |",
        f"| closed-loop spectral radius | < 1 | {cert.spectral_radius:.9f} |",
        f"| PRDE residual (integrated form) / time | | {design.solver['residual']:.1e} / {design.solver['time_s']:.2f} s |",
        "",
        f"Our closed-loop H2 norm differs from the paper's by {design.h2_closed_loop - pub['h2_closed_loop']:+.4f} "
        f"({100 * (design.h2_closed_loop / pub['h2_closed_loop'] - 1):+.3f} %).",
        "",
        "![white noise](rotor_blade_white_noise.png)",
        "",
    ]
    steps, periods = 200, 25
    w = slice(0, plant.n_disturbances)
    open_loop = ContinuousPeriodicSystem(plant.A, lambda t: plant.B(t)[..., w], period=T, breakpoints=plant.breakpoints)
    closed = ContinuousPeriodicSystem(
        design.closed_loop.A, design.closed_loop.B, period=T, breakpoints=design.closed_loop.breakpoints
    )
    draws = np.random.default_rng(2018).standard_normal((steps * periods, plant.n_states))
    t, x_ol = white_noise_response_continuous(open_loop, steps=steps, periods=periods, intensity=100 * np.eye(6), draws=draws)
    _, x_cl = white_noise_response_continuous(closed, steps=steps, periods=periods, intensity=100 * np.eye(6), draws=draws)
    fig, ax = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    for a, idx, name in ((ax[0], 2, "blade 1 tip deflection (m)"), (ax[1], 0, "hub x position (m)")):
        a.plot(t, x_ol[:, idx], "k--", lw=0.7, label=f"open loop (RMS {x_ol[:, idx].std():.3g})")
        a.plot(t, x_cl[:, idx], "r-", lw=0.8, label=f"closed loop (RMS {x_cl[:, idx].std():.3g})")
        a.set_ylabel(name)
        a.legend(fontsize=8)
    ax[1].set_xlabel("t (s)")
    fig.suptitle("white noise of intensity 100 I, x0 = 0 (Camino & Santos 2018, Figs 2-3), exact sampled simulation")
    fig.tight_layout()
    fig.savefig(out / "rotor_blade_white_noise.png", dpi=110)
    plt.close(fig)
    mu_cl = floquet(design.closed_loop).multipliers
    lines += [f"Closed-loop multipliers: max |mu| = {np.max(np.abs(mu_cl)):.6f}.", ""]
    return lines


def _mathieu_section(out: Path, log: TextIO) -> list[str]:
    """Section 5: the open-loop Ince--Strutt chart of the undamped Mathieu equation.

    The sweep machinery of ``pstudio sweep --open-loop`` (chunks in a temporary folder;
    only the chart is kept), the classic transition curves on top, and the share of grid
    points whose class (bounded / growing) agrees with the curves
    (:func:`robustness.ince_strutt.unstable_by_chart`).
    """
    import tempfile

    from robustness.ince_strutt import unstable_by_chart
    from robustness.plots import plot_stability_region
    from robustness.sweep import SweepSpec, run_sweep
    from studio.commands.sweep import parse_grid, reference_curves

    print(f"[demo] Mathieu open-loop sweep {' '.join(MATHIEU_GRID)}", file=log)
    grid = parse_grid(MATHIEU_GRID)
    fixed = {"damping": 0.0}
    spec = SweepSpec("plants.mathieu:system", grid.names, None, fixed=tuple(fixed.items()), label="mathieu")
    with tempfile.TemporaryDirectory(prefix="pstudio-demo-mathieu-") as tmp:
        result = run_sweep(spec, grid, tmp, chunk_size=32, progress=False)
    ds = result.dataset
    curves, legend = reference_curves(spec.plant, fixed, grid)
    figure = plot_stability_region(ds, out / "mathieu_ince_strutt.png", curves, curve_legend=legend)
    q, a = ds["q"].values[:, None], ds["a"].values[None, :]
    growing = ds["stability"].values == 2
    agree = float(np.mean(growing == unstable_by_chart(a, q)))
    gamma = ds["spectral_radius"].values
    return [
        "## 5. Mathieu equation: the Ince-Strutt chart (open-loop sweep)",
        "",
        "x'' + (a - 2q cos 2t) x = 0, period pi (McLachlan 1947): the plant's own Floquet multipliers over "
        f"a {grid.shape[0]} x {grid.shape[1]} grid of (q, a), computed by the sweep machinery in "
        f"{result.elapsed_s:.1f} s ({result.executor}); the same as "
        f"`pstudio sweep mathieu --param damping=0 --grid {MATHIEU_GRID[0]} --grid {MATHIEU_GRID[1]} --open-loop`. "
        "Without damping the monodromy has determinant one, so a point is either marginal (multipliers on the "
        f"unit circle, |gamma - 1| <= {spec.stability_tolerance:.0e}; measured max |gamma - 1| there "
        f"{float(np.max(np.abs(gamma[~growing] - 1))):.1e}) or unstable (a real pair mu, 1/mu).",
        "",
        f"The dashed curves are the characteristic values a_r(q), b_r(q) of the Mathieu functions "
        f"(scipy.special), on which a solution of period pi or 2 pi exists: {100 * agree:.1f} % of the grid "
        "points are classified as the curves predict (unstable below a_0 and inside the tongues b_r < a < a_r).",
        "",
        f"![Ince-Strutt chart]({figure.name})",
        "",
    ]


def run_demo(out_dir: str | Path = "report", progress: TextIO | None = None, *, quick: bool = False) -> Path:
    """Run the demo job and write ``out_dir/README.md`` with its figures.

    ``quick`` shortens the Bo105 records (used by the tests); the report says so.
    """
    import io

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    log = progress or io.StringIO()
    t0 = time.perf_counter()
    lines = ["# Periodic Studio report", ""]
    lines += _rotor_blade_section(out, log)
    lines += _rotor_blade_design_section(out, log)
    from studio.workflows.bo105.workflow import bo105_report_section

    lines += bo105_report_section(out, log, quick=quick)
    from studio.workflows.lmi_report import lmi_report_section

    lines += lmi_report_section(out, log, quick=quick)
    lines += _mathieu_section(out, log)
    lines += [f"_Generated by `pstudio demo` in {time.perf_counter() - t0:.1f} s._", ""]
    path = out / "README.md"
    path.write_text("\n".join(lines))
    return path

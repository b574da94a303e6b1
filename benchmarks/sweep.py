"""Rotor-blade robustness sweep (Camino & Santos 2018, Figs 5-7): 6 000 closed-loop monodromies.

Ours: :func:`robustness.sweep.run_sweep` over the 100 x 60 grid alpha = 0.001..70,
beta = 0..15 (linear spacing, as in the paper) with the nominal H2 state feedback fixed:
the batched mass/damping-scaling path (node tables once, batched Magnus-6 with per-point
step doubling to a relative accuracy of 1e-10 in gamma, batched pencil reduction, one QZ
per point), on the default executor (local worker processes), into a fresh folder.  The
wall time includes starting the workers, writing the chunk files and the netCDF dataset.
A second run shows the ``atol = 1e-14`` option (absolute accuracy deep inside the stable
region, where gamma ~ 1e-21 at alpha = 0.001).

Baseline (what a user would write): for each point, the closed loop of
``rotor_blade.system(alpha, beta)`` with the gain (``StateFeedbackGain.closed_loop``), one
``scipy.integrate.solve_ivp`` DOP853 solve of dPhi/dt = A(t) Phi over the period at
rtol = atol = 1e-12, and ``numpy.linalg.eigvals`` of Phi(T).  It is timed on a stratified
random sample of grid points (seeded): the alpha = 0.001 row, the stiffest, is one
stratum, the other 99 rows are cut into 9 strata of 11 rows; one point per stratum,
extrapolated with the stratum sizes.  The baseline runs with one BLAS thread (as the
sweep's workers do): K(t) is a small complex matrix product per call, which a threaded
OpenBLAS on a busy machine slows down by an order of magnitude or more -- not the
baseline's fault.

Accuracy: |gamma_ours - gamma_baseline| / gamma_baseline on the sampled points (target
1e-8).  Caveat: for gamma far below the baseline's atol (gamma ~ 1e-21 at alpha = 0.001,
beta = 0) the baseline itself has no relative accuracy left (seen: 2.4e-4 off a
reference with atol = 1e-30); at the sampled alpha = 0.001 point (gamma ~ 3e-15) a
DOP853 reference with atol = 1e-30 agrees with both to 3e-13.

Run: ``python benchmarks/sweep.py``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from threadpoolctl import threadpool_limits

from periodic.design.h2_feedback import h2_state_feedback
from plants import rotor_blade
from robustness.controller import StateFeedbackGain
from robustness.grid import TensorGrid, parse_axis
from robustness.sweep import SweepSpec, run_sweep

def baseline_gamma(gain: StateFeedbackGain, alpha: float, beta: float) -> tuple[float, float, int]:
    """gamma from one DOP853 solve of the closed-loop matrix ODE; (gamma, seconds, f-evals)."""
    closed = gain.closed_loop(rotor_blade.system(alpha, beta))
    n = closed.n_states

    def rhs(t, y):
        return (closed.A(t) @ y.reshape(n, n)).ravel()

    t0 = time.perf_counter()
    with threadpool_limits(limits=1, user_api="blas"):
        sol = solve_ivp(rhs, (0.0, closed.period), np.eye(n).ravel(), method="DOP853", rtol=1e-12, atol=1e-12)
        gamma = float(np.max(np.abs(np.linalg.eigvals(sol.y[:, -1].reshape(n, n)))))
    return gamma, time.perf_counter() - t0, sol.nfev


def strata(n_alpha: int) -> list[np.ndarray]:
    """Row-index strata of the alpha axis: row 0 alone, the rest in 9 equal groups."""
    return [np.array([0]), *np.array_split(np.arange(1, n_alpha), 9)]


def main() -> None:
    t = time.perf_counter()
    design = h2_state_feedback(rotor_blade.system())
    gain = StateFeedbackGain(design.controller["K"], rotor_blade.PERIOD, "continuous", "nominal H2 design")
    print(f"nominal H2 design (not timed below): {time.perf_counter() - t:.1f} s, "
          f"closed-loop gamma {design.certificate.spectral_radius:.10f}")

    grid = TensorGrid((parse_axis("alpha=0.001:70:100"), parse_axis("beta=0:15:60")))
    spec = SweepSpec("plants.rotor_blade:system", grid.names, gain, mechanical="plants.rotor_blade:mechanical_model")
    with tempfile.TemporaryDirectory() as folder:
        t = time.perf_counter()
        result = run_sweep(spec, grid, Path(folder) / "sweep", progress=False)
        t_ours = time.perf_counter() - t
        fast_spec = SweepSpec(spec.plant, spec.names, gain, mechanical=spec.mechanical, atol=1e-14)
        t = time.perf_counter()
        fast = run_sweep(fast_spec, grid, Path(folder) / "fast", progress=False).dataset
        t_fast = time.perf_counter() - t
    ds = result.dataset
    gamma = ds["spectral_radius"].values
    steps = ds["steps"].values
    per_point = t_ours / grid.size
    print(f"ours: {grid.size} points ({grid.shape[0]} x {grid.shape[1]}) in {t_ours:.1f} s on {result.executor} "
          f"= {1e3 * per_point:.2f} ms/point; all converged: {bool(ds['converged'].all())}")
    values, counts = np.unique(steps, return_counts=True)
    print("  Magnus steps per period (accepted level): " + ", ".join(f"{v}: {c}" for v, c in zip(values, counts)))
    print(f"  unstable fraction {np.mean(gamma >= 1):.4f}; gamma range [{gamma.min():.3g}, {gamma.max():.6f}]")
    gap = np.abs(fast["spectral_radius"].values - gamma)
    print(f"option atol = 1e-14: {t_fast:.1f} s; max |gamma - gamma_strict| = {gap.max():.1e} "
          f"({'identical' if np.array_equal(gap[gamma >= 1e-3], np.zeros_like(gap[gamma >= 1e-3])) else 'different'} "
          "where gamma >= 1e-3)")

    rng = np.random.default_rng(2018)
    alphas, betas = grid.axes[0].array, grid.axes[1].array
    print("\nbaseline: solve_ivp DOP853 rtol = atol = 1e-12 per point (stratified sample)")
    print(f"{'alpha':>9} {'beta':>7} {'gamma ours':>22} {'gamma baseline':>22} {'rel. diff':>10} "
          f"{'abs. diff':>10} {'f-evals':>8} {'time [s]':>9} {'ratio':>8}")
    total_baseline, worst = 0.0, 0.0
    for rows in strata(alphas.size):
        i, j = int(rng.choice(rows)), int(rng.integers(betas.size))
        g_base, t_base, nfev = baseline_gamma(gain, alphas[i], betas[j])
        total_baseline += t_base * rows.size * betas.size
        g = gamma[i, j]
        rel, absd = abs(g - g_base) / g_base, abs(g - g_base)
        worst = max(worst, rel)
        print(f"{alphas[i]:9.4f} {betas[j]:7.3f} {g:22.15e} {g_base:22.15e} {rel:10.2e} {absd:10.2e} "
              f"{nfev:8d} {t_base:9.2f} {t_base / per_point:8.0f}")
    print(f"\nbaseline extrapolated to the grid: {total_baseline:.0f} s ({total_baseline / 3600:.1f} h); "
          f"ours {t_ours:.1f} s -> ratio {total_baseline / t_ours:.0f}x")
    print(f"target: full grid < 60 s: {'met' if t_ours < 60 else 'MISSED'} ({t_ours:.1f} s); "
          f"gamma within 1e-8 relative of the baseline on the sampled points: "
          f"{'met' if worst <= 1e-8 else 'MISSED'} (worst {worst:.1e})")


if __name__ == "__main__":
    main()

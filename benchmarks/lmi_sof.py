"""The convex step of multi-model static output feedback: the exact step against the SDP step.

Baseline (today's path, ``step="sdp", step_order=r``): the step SDP of
``lmi.formulations.static_output_feedback.multimodel_sof_lmi`` posed on r-state loop-balanced
truncations of the plants and solved by Clarabel; its guarantees hold for the truncations only.

Ours (``step="exact"``): ``lmi.design.sof_exact_step.exact_sof_step`` on the **full** plants
-- the step's LMIs reduce to the smallest periodic fixed point of a monotone convex map, so the
step is a small convex problem in the gain solved with periodic Lyapunov equations -- with
certificates that the step's LMIs hold (smallest relative eigenvalue of every block).

Printed:

1. Small plants (two random 5/6-state models, N = 4-6): the exact step's value against the
   Clarabel optimum of the full step SDP (tight tolerances), relative difference, times.
2. Bo105 (the workflow's design- and validation-level generalized plants at the first R of
   the POF grid, POF start gain; building them takes 3-4 minutes): one step each way from the
   same gain, in the same run -- time, peak memory, step value (the worst-case guaranteed
   cost, squared) and the certified worst-case H2 norm of the new gain on the full plants,
   and the ratio of the times.

Peak memory: the peak resident set size of this process (Linux /proc/self/status VmHWM,
reset through /proc/self/clear_refs before each run).

Run: ``python benchmarks/lmi_sof.py`` (``--small`` for part 1 only; ``--order r`` for the
truncation order of the baseline, default the workflow's 10).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

# This script is benchmarks/lmi_sof.py: keep its own directory off the import path.
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != os.path.dirname(os.path.abspath(__file__))]

import numpy as np  # noqa: E402

from lmi.design import static_output_feedback as sof  # noqa: E402
from lmi.design.sof_exact_step import exact_sof_step  # noqa: E402
from periodic import DiscretePeriodicSystem  # noqa: E402

TIGHT = {"tol_gap_abs": 1e-11, "tol_gap_rel": 1e-11, "tol_feas": 1e-11, "max_iter": 400}


def _reset_peak() -> None:
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
    except OSError:
        pass


def _peak_gb() -> float:
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return float(line.split()[1]) / 1e6
    except OSError:
        pass
    return math.nan


def _random_plant(rng, N, n, mw=3, py=2, scale=0.9):
    """A random generalized plant with one control and two measurements (as in the tests)."""
    A = scale * rng.standard_normal((N, n, n)) / np.sqrt(n)
    B1, B2 = rng.standard_normal((N, n, mw)), rng.standard_normal((N, n, 1))
    C1 = np.concatenate([rng.standard_normal((N, 2, n)), np.zeros((N, 1, n))], axis=1)
    D12 = np.concatenate([np.zeros((N, 2, 1)), np.ones((N, 1, 1))], axis=1)
    C2 = rng.standard_normal((N, py, n))
    D21 = np.concatenate([np.zeros((N, py, mw - py)), 0.5 * np.broadcast_to(np.eye(py), (N, py, py))], axis=2)
    B = np.concatenate([B1, B2], axis=2)
    C = np.concatenate([C1, C2], axis=1)
    D = np.block([[np.zeros((N, 3, mw)), D12], [D21, np.zeros((N, py, 1))]])
    return DiscretePeriodicSystem(A, B, C, D, ncon=1, nmeas=py)


def _timed(fn):
    _reset_peak()
    t = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t, _peak_gb()


def small_plants() -> None:
    """Part 1: exact step value vs the Clarabel optimum of the full step SDP."""
    print("1. small plants: exact step vs Clarabel (full step SDP, tight tolerances)")
    print(f"{'case':>22} {'exact value':>14} {'Clarabel':>14} {'rel diff':>9} {'t exact':>8} {'t SDP':>7}")
    for k, (N, n, constant) in enumerate([(6, (6, 5), True), (5, (5, 5), True), (5, (5, 5), False), (4, (6, 5), True)]):
        rng = np.random.default_rng([2, 5, 1, 3][k])
        p, q = _random_plant(rng, N, n[0]), _random_plant(rng, N, n[1])
        loops = [sof._loop_plant(x) for x in (p, q)]
        Fb, _ = sof.sof_start(p, loops, "auto", constant=constant)
        models = sof._step_models(loops, Fb, balance=True, step_order=None)
        Pbars = [sof.linearization_point(m, Fb) for m in models]
        ex, te, _ = _timed(lambda: exact_sof_step(models, Pbars, Fb, constant=constant))
        sd, ts, _ = _timed(lambda: sof.sof_step(models, Fb, constant=constant, solver="clarabel", settings=dict(TIGHT)))
        name = f"N={N} n={n[0]}/{n[1]} {'const' if constant else 'periodic'}"
        print(f"{name:>22} {ex.gamma:14.8g} {sd.gamma:14.8g} {(ex.gamma - sd.gamma) / sd.gamma:9.1e} {te:7.2f}s {ts:6.2f}s")


def bo105_plants():
    """The workflow's design- and validation-level generalized plants and the POF gain."""
    from dataclasses import replace

    from periodic.design.static_output_feedback import periodic_output_feedback
    from studio.workflows.bo105.config import WorkflowConfig
    from studio.workflows.bo105.steps import baseline_step, plant_step
    from studio.workflows.bo105.workflow import _identify

    config = WorkflowConfig()
    baselines = baseline_step()
    ident, vident = _identify(baselines, config, None)
    w = replace(config.pof_weights, control_weight=config.R_pof_grid[0])
    gp = plant_step(ident.bandpassed, baselines["design"].trim, w)
    vgp = plant_step(vident.bandpassed, baselines["validation"].trim, w)
    F0 = periodic_output_feedback(gp.system, constant=True, max_iter=config.pof_max_iter).controller["F"]
    return gp.system, vgp.system, F0


def bo105(order: int) -> None:
    """Part 2: one step each way on the Bo105 plants, from the POF gain."""
    t = time.perf_counter()
    plant, validation, F0 = bo105_plants()
    print(f"\n2. Bo105: plants {plant.n_states}/{validation.n_states} states, N = {plant.period} "
          f"(built in {time.perf_counter() - t:.0f} s); one step from the POF gain")
    loops = [sof._loop_plant(x) for x in (plant, validation)]
    Fb = sof._to_loop_gain(plant, F0)
    J0 = [sof._cost(lp, Fb) for lp in loops]
    full = sof._step_models(loops, Fb, balance=True, step_order=None)

    def exact():
        return sof.exact_step(full, Fb, constant=True)

    def truncated():
        return sof.sof_step(sof._step_models(loops, Fb, balance=True, step_order=order), Fb, constant=True,
                            solver="clarabel", settings=None)

    rows = []
    for name, fn in [(f"SDP on {order}-state truncations", truncated), ("exact on the full plants", exact)]:
        st, secs, peak = _timed(fn)
        J = [sof._cost(lp, st.F) for lp in loops]
        rows.append((name, secs, peak, st.gamma, math.sqrt(max(J))))
        extra = ""
        if hasattr(st.solution, "certificates"):
            worst = min(min(c.min_eigenvalues.values()) for c in st.solution.certificates)
            extra = f"; certificates hold: {all(c.holds for c in st.solution.certificates)} (worst relative min eig {worst:.1e})"
        print(f"  {name:>32}: {secs:7.1f} s, peak RSS {peak:5.2f} GB, step value {st.gamma:.8g} "
              f"(guarantee on {'the truncations' if 'SDP' in name else 'the full plants'}), certified worst-case H2 "
              f"{math.sqrt(max(J)):.6g}{extra}")
    print(f"  start: certified worst-case H2 {math.sqrt(max(J0)):.6g}")
    print(f"  time ratio truncated SDP / exact: {rows[0][1] / rows[1][1]:.2f}; "
          f"memory ratio: {rows[0][2] / rows[1][2]:.2f}")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--small", action="store_true", help="part 1 only")
    ap.add_argument("--order", type=int, default=10, help="truncation order of the baseline SDP step")
    args = ap.parse_args(argv)
    small_plants()
    if not args.small:
        bo105(args.order)


if __name__ == "__main__":
    main()

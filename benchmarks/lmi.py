"""Periodic H2 state feedback by LMI at scale: our formulation against the naive cyclic LMI.

Baseline (DESIGN.md, Solvers): the cyclic (X, Y, W) LMIs of De Souza & Trofino written
naively in cvxpy, one bordered block pair per step,

    [[X_{k+1}, A_k X_k + B_k Y_k, Bw_k], [*, X_k, 0], [*, 0, I]] >> 0,
    [[W_k, C_k X_k + D_k Y_k], [*, X_k]] >> 0,          min sum_k tr W_k,

solved by Clarabel through cvxpy's canonicalization.

Ours: the periodic Riccati-inequality LMI (the Lagrange dual of the baseline: unknowns P
only, one block of size n + m per step) with the period split into S lifted segments
(`lmi.formulations.state_feedback.state_feedback_riccati_lmi`; S = N is cyclic, S = 1 lifted), assembled
directly as sparse Clarabel data (`lmi.backends.sparse_clarabel`), gains recovered from P, every
design certified (`periodic.design.certificate.certify`).  Lifting S segments removes the intermediate
P_k exactly (the Riccati map is monotone), so an interior-point iteration works on
S t(n) unknowns and S + N blocks instead of N t(n) unknowns coupled in a ring.

Reference value: the periodic Riccati solution (`periodic.design.h2_feedback.h2_state_feedback`).
Compared: the LMI optimal value (H2 norm, sum convention) and the certified closed-loop H2
norm of each recovered gain, relative to the Riccati optimum.

Plants (seeded): A_k = 1.05 G_k / sqrt(n) (G_k Gaussian), Bw_k, B_k Gaussian n x 1,
C1_k = [C_k; 0] with C_k Gaussian n x n / sqrt(n), D12_k = [0; 1] (m = m_w = 1,
p_z = n + 1).

Also printed: the other levers measured on the (28, 20, 1) plant -- the same cyclic
Riccati LMI through cvxpy instead of the direct assembly, and Clarabel settings (chordal
decomposition, QDLDL instead of faer, one thread).

The default path: at (28, 44, 1), ``lmi_state_feedback(plant)`` (``form="auto"``, what
``pstudio design PLANT --method lmi`` runs) against the best explicit formulation measured
(``--method lmi-lifted --param segments=4``), in the same process: both times, their ratio,
the formulation the default chose, and both certified H2 norms against the Riccati optimum
(must agree to 1e-6).  ``python benchmarks/lmi.py --default-path`` runs this line alone.

Peak memory is the peak resident set size of this process during each run (Linux
/proc/self/status VmHWM, reset through /proc/self/clear_refs before each run).

Run: ``python benchmarks/lmi.py`` (about 10 minutes on a 2-core machine; the naive
baseline at n = 20 and the two n = 44 solves take most of it).  Every line is Clarabel's
except the default path (``solver="auto"``: Clarabel or the structured path, reported).

The paths of issue-size problems, each against today's path in the same run (also
standalone scripts): ``--structured`` (``benchmarks/lmi_structured.py``: the robust rotor
LMI, 4 corners, N = 28, and H2 state feedback (28, 44, 1), structured path vs Clarabel),
``--sof`` (``benchmarks/lmi_sof.py``: the exact multi-model SOF step on the full Bo105
plants vs the SDP step on truncations), ``--box`` (``benchmarks/lmi_box.py``: the cell
certificate of a robust rotor gain over the mass/damping box vs a 21 x 21 grid check).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

# This script is benchmarks/lmi.py: drop its own directory from the import path, or
# ``import lmi`` would import this file instead of the package.
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != os.path.dirname(os.path.abspath(__file__))]

import cvxpy as cp  # noqa: E402
import numpy as np  # noqa: E402

from lmi.design.state_feedback import lmi_state_feedback  # noqa: E402
from periodic import DiscretePeriodicSystem  # noqa: E402
from periodic.transforms.closed_loop import state_feedback_loop  # noqa: E402
from periodic.analysis.h2 import h2_norm  # noqa: E402
from periodic.design.h2_feedback import h2_state_feedback  # noqa: E402

TARGET_SPEEDUP = 5.0
TARGET_SECONDS_44 = 300.0
TARGET_GB_44 = 8.0


def plant(N: int, n: int, m: int = 1, seed: int = 0) -> DiscretePeriodicSystem:
    rng = np.random.default_rng(seed)
    A = 1.05 * rng.standard_normal((N, n, n)) / np.sqrt(n)
    B = np.concatenate([rng.standard_normal((N, n, m)), rng.standard_normal((N, n, m))], axis=2)
    C = np.concatenate([rng.standard_normal((N, n, n)) / np.sqrt(n), np.zeros((N, m, n))], axis=1)
    D = np.concatenate([np.zeros((N, n, 2 * m)), np.concatenate([np.zeros((N, m, m)), np.broadcast_to(np.eye(m), (N, m, m))], axis=2)], axis=1)
    return DiscretePeriodicSystem(A, B, C, D, ncon=m)


def _reset_peak() -> None:
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:
        pass


def _peak_gb() -> float:
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1e6
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6


def naive_cvxpy(p: DiscretePeriodicSystem) -> tuple[float, np.ndarray, float]:
    """The baseline: bordered cyclic (X, Y, W) LMIs in cvxpy, Clarabel; (H2 bound, K, seconds)."""
    t0 = time.perf_counter()
    N, n, m = p.period, p.n_states, p.ncon
    A, Bw, B, C, D = p.A, p.B1, p.B2, p.C1, p.D12
    X = [cp.Variable((n, n), symmetric=True) for _ in range(N)]
    Y = [cp.Variable((m, n)) for _ in range(N)]
    W = [cp.Variable((C.shape[1], C.shape[1]), symmetric=True) for _ in range(N)]
    cons = []
    for k in range(N):
        kp = (k + 1) % N
        AX = A[k] @ X[k] + B[k] @ Y[k]
        CX = C[k] @ X[k] + D[k] @ Y[k]
        mw = Bw.shape[2]
        cons.append(cp.bmat([[X[kp], AX, Bw[k]], [AX.T, X[k], np.zeros((n, mw))], [Bw[k].T, np.zeros((mw, n)), np.eye(mw)]]) >> 0)
        cons.append(cp.bmat([[W[k], CX], [CX.T, X[k]]]) >> 0)
    prob = cp.Problem(cp.Minimize(sum(cp.trace(w) for w in W)), cons)
    prob.solve(solver=cp.CLARABEL)
    K = np.stack([np.linalg.solve(X[k].value, Y[k].value.T).T for k in range(N)])
    return math.sqrt(prob.value), K, time.perf_counter() - t0


def run_ours(p, **kw):
    """One design; Clarabel unless ``solver`` is given (``solver="auto"``: the studio's choice)."""
    kw.setdefault("solver", "clarabel")
    _reset_peak()
    t0 = time.perf_counter()
    r = lmi_state_feedback(p, **kw)
    return r, time.perf_counter() - t0, _peak_gb()


def line(label, seconds, gb, value, certified, ref, extra=""):
    print(
        f"  {label:<54s} {seconds:7.1f} s  {gb:5.2f} GB  LMI rel {value / ref - 1:+.1e}  "
        f"certified rel {certified / ref - 1:+.1e}  {extra}"
    )


def default_path(ref: float | None = None, explicit=None) -> bool:
    """(28, 44, 1): the default path (form="auto") against the best explicit formulation.

    ``explicit`` = (result, seconds) of an explicit 4-segment run already made in this
    process (else it is run here).  True when both certified H2 norms agree with the
    Riccati optimum to 1e-6.
    """
    N, n = 28, 44
    p = plant(N, n)
    if ref is None:
        ref = h2_state_feedback(p).h2_closed_loop
        print(f"\n(N, n, m) = ({N}, {n}, 1): Riccati optimum {ref:.10g}")
    if explicit is None:
        r_exp, t_exp, gb = run_ours(p, segments=4)
        line("best explicit: Riccati LMI, 4 lifted segments", t_exp, gb, r_exp.objective, r_exp.h2_closed_loop, ref,
             f"[{r_exp.solver['status']}, {r_exp.solver['iterations']} it]")
        explicit = (r_exp, t_exp)
    r_exp, t_exp = explicit
    r_auto, t_auto, gb = run_ours(p, solver="auto")
    line("default path: lmi_state_feedback(plant), form='auto'", t_auto, gb, r_auto.objective, r_auto.h2_closed_loop,
         ref, f"[{r_auto.solver['status']}, {r_auto.solver['iterations']} it]")
    print(f"    chose: {r_auto.solver['formulation']}; path: {r_auto.solver.get('path', r_auto.solver['name'])}")
    ok = True
    for label, r in (("default", r_auto), ("explicit 4 segments", r_exp)):
        rel = abs(r.h2_closed_loop / ref - 1)
        if rel > 1e-6:
            ok = False
            print(f"    ERROR: certified H2 of the {label} design differs from the Riccati optimum by {rel:.1e} > 1e-6")
    print(f"  default path {t_auto:.1f} s vs best explicit (4 lifted segments) {t_exp:.1f} s: ratio "
          f"explicit/default {t_exp / t_auto:.2f}; certified H2 vs Riccati: default "
          f"{r_auto.h2_closed_loop / ref - 1:+.1e}, explicit {r_exp.h2_closed_loop / ref - 1:+.1e} (limit 1e-6: "
          f"{'met' if ok else 'MISSED'})")
    return ok


def _companion(name: str):
    """Import a companion benchmark of this directory by its path (this directory is not on sys.path)."""
    import importlib.util

    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), f"{name}.py")
    spec = importlib.util.spec_from_file_location(f"benchmarks_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--default-path", action="store_true", help="run only the (28, 44, 1) default-path line")
    parser.add_argument("--structured", action="store_true",
                        help="the structured interior-point path against Clarabel (benchmarks/lmi_structured.py)")
    parser.add_argument("--sof", action="store_true",
                        help="the exact SOF step against the truncated SDP step (benchmarks/lmi_sof.py)")
    parser.add_argument("--box", action="store_true",
                        help="the cell certificate against the grid check (benchmarks/lmi_box.py, N = 4)")
    args = parser.parse_args()
    if args.default_path:
        return 0 if default_path() else 1
    if args.structured or args.sof or args.box:
        ok = True
        if args.structured:
            ok = _companion("lmi_structured").main() == 0 and ok
        if args.sof:
            _companion("lmi_sof").main([])
        if args.box:
            _companion("lmi_box").main([])
        return 0 if ok else 1
    ok = True
    print("Periodic H2 state feedback by LMI, N = 28, m = 1 (times are wall clock, one process)")

    N, n = 28, 20
    p = plant(N, n)
    ref = h2_state_feedback(p).h2_closed_loop
    print(f"\n(N, n, m) = ({N}, {n}, 1): Riccati optimum {ref:.10g}")
    _reset_peak()
    value, K, t_naive = naive_cvxpy(p)
    cert_naive = float(h2_norm(state_feedback_loop(p, K)))
    line("naive cvxpy + Clarabel, cyclic (X,Y,W)", t_naive, _peak_gb(), value, cert_naive, ref)
    best = None
    for label, kw in [
        ("ours: Riccati LMI, cyclic (S = 28)", {"form": "riccati"}),
        ("ours: Riccati LMI, 4 lifted segments", {"segments": 4}),
        ("ours: Riccati LMI, lifted (S = 1)", {"segments": 1}),
    ]:
        r, t, gb = run_ours(p, **kw)
        line(label, t, gb, r.objective, r.h2_closed_loop, ref, f"[{r.solver['status']}, {r.solver['iterations']} it]")
        same = abs(r.h2_closed_loop - cert_naive) / cert_naive
        if same > 1e-6:
            ok = False
            print(f"    ERROR: certified H2 differs from the baseline's by {same:.1e} > 1e-6")
        if best is None or t < best[1]:
            best = (label, t)
    speedup = t_naive / best[1]
    print(f"  speed-up of the fastest ({best[0]}): {speedup:.1f}x (target >= {TARGET_SPEEDUP:g}x: "
          f"{'met' if speedup >= TARGET_SPEEDUP else 'MISSED'}); certified H2 equal to the baseline's to 1e-6")
    print("  other levers, same plant:")
    for label, kw in [
        ("cyclic Riccati LMI through cvxpy (no direct assembly)", {"form": "riccati", "solver": "clarabel-cvxpy"}),
        ("4 segments, chordal decomposition off", {"segments": 4, "settings": {"chordal_decomposition_enable": False}}),
        ("4 segments, QDLDL instead of faer", {"segments": 4, "settings": {"direct_solve_method": "qdldl"}}),
        ("4 segments, one thread", {"segments": 4, "settings": {"max_threads": 1}}),
    ]:
        r, t, gb = run_ours(p, **kw)
        line(label, t, gb, r.objective, r.h2_closed_loop, ref, f"[{r.solver['status']}, {r.solver['iterations']} it]")

    n = 44
    p = plant(N, n)
    ref = h2_state_feedback(p).h2_closed_loop
    print(f"\n(N, n, m) = ({N}, {n}, 1): Riccati optimum {ref:.10g}; the naive baseline is not run "
          "(DESIGN.md: killed after exhausting 24 GB)")
    r, t, gb = run_ours(p, segments=4)
    line("ours: Riccati LMI, 4 lifted segments", t, gb, r.objective, r.h2_closed_loop, ref,
         f"[{r.solver['status']}, {r.solver['iterations']} it, {r.solver['sizes']['scalar_variables']} unknowns]")
    rel = abs(r.objective / ref - 1)
    if rel > 1e-5:
        ok = False
        print(f"    ERROR: LMI optimum differs from the Riccati value by {rel:.1e} > 1e-5")
    print(f"  target < {TARGET_SECONDS_44:g} s and < {TARGET_GB_44:g} GB: "
          f"{'met' if t < TARGET_SECONDS_44 and gb < TARGET_GB_44 else 'MISSED'} "
          f"({t:.0f} s, {gb:.2f} GB); optimum within 1e-5 of Riccati: {'yes' if rel <= 1e-5 else 'NO'} ({rel:.1e})")
    ok = default_path(ref, (r, t)) and ok
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())

"""The structured interior-point path against Clarabel on the two periodic LMIs that need it.

1. Robust H2 guaranteed-cost state feedback of the rotor blade (`plants/rotor_blade.py`),
   the four corners of the box alpha = 0.9..1.1, beta = 0.8..1.2, sampled-data plants with
   N = 28 steps (what ``pstudio design rotor_blade --method robust-lmi --param
   alpha=0.9:1.1 --param beta=0.8:1.2`` solves): `robust_state_feedback(..., solver="clarabel")`
   against the default ``solver="auto"`` (which takes the structured path,
   `lmi.backends.structured`).  Printed: time, peak memory, the guaranteed cost of each and
   their relative difference (target: equal to 1e-6, < 20 s and < 1 GB).
2. H2 state feedback at (N, n, m) = (28, 44, 1) on the plant of `benchmarks/lmi.py`: the
   default path before (Clarabel with the partition of the period chosen for it,
   ``solver="clarabel"``) and after (``lmi_state_feedback(plant)``: partition and path
   chosen together), certified H2 of both against the periodic Riccati optimum (target:
   equal to 1e-6, < 30 s).

Peak memory is the peak resident set size of this process during each run, as
`benchmarks/lmi.py` measures it (VmHWM, reset through /proc/self/clear_refs).

Run: ``python benchmarks/lmi_structured.py`` (about 5 minutes on a 2-core machine, most of
it Clarabel).
"""

from __future__ import annotations

import importlib.util
import os
import sys
import time

# This script lives in benchmarks/: drop that directory from the import path, or
# ``import lmi`` would import benchmarks/lmi.py instead of the package.
_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != _HERE]

from lmi.design.robust import robust_state_feedback  # noqa: E402
from lmi.design.sampled_data import sampled_data_plant  # noqa: E402
from lmi.design.state_feedback import lmi_state_feedback  # noqa: E402
from periodic.design.h2_feedback import h2_state_feedback  # noqa: E402
from plants.rotor_blade import system  # noqa: E402


def _lmi_benchmark():
    """benchmarks/lmi.py as a module (its plant and its peak-memory probes)."""
    spec = importlib.util.spec_from_file_location("benchmarks_lmi", os.path.join(_HERE, "lmi.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


BENCH = _lmi_benchmark()

TARGET_ROBUST_S, TARGET_ROBUST_GB, TARGET_SF_S, TARGET_RTOL = 20.0, 1.0, 30.0, 1e-6


def measured(fn, *args, **kwargs):
    """(result, seconds, peak GB) of one call."""
    BENCH._reset_peak()
    t0 = time.perf_counter()
    r = fn(*args, **kwargs)
    return r, time.perf_counter() - t0, BENCH._peak_gb()


def robust_rotor(N: int = 28) -> bool:
    """Line 1 of the module docstring; True when the guaranteed costs agree to 1e-6."""
    corners = [sampled_data_plant(system(a, b), N) for a in (0.9, 1.1) for b in (0.8, 1.2)]
    nominal = sampled_data_plant(system(), N)
    print(f"Robust rotor LMI, 4 corners, N = {N}")
    ref, t_ref, gb_ref = measured(robust_state_feedback, corners, nominal=nominal, solver="clarabel")
    got, t_got, gb_got = measured(robust_state_feedback, corners, nominal=nominal)
    for label, r, t, gb in (("Clarabel", ref, t_ref, gb_ref), ("default (auto)", got, t_got, gb_got)):
        print(f"  {label:<16s} {t:7.1f} s  {gb:5.2f} GB  guaranteed cost {r.details['guaranteed_cost']:.10g}  "
              f"[{r.solver['name']}, {r.solver['status']}, {r.solver['iterations']} it]")
    print(f"    auto chose: {got.details['solver_choice']['solver']} ({got.details['solver_choice']['reason']})")
    diff = got.details["guaranteed_cost"] / ref.details["guaranteed_cost"] - 1
    ok = abs(diff) <= TARGET_RTOL
    print(f"  speed-up {t_ref / t_got:.1f}x, memory {gb_ref / max(gb_got, 1e-9):.1f}x less; guaranteed cost "
          f"difference {diff:+.1e} (limit 1e-6: {'met' if ok else 'MISSED'}); target < {TARGET_ROBUST_S:g} s and "
          f"< {TARGET_ROBUST_GB:g} GB: {'met' if t_got < TARGET_ROBUST_S and gb_got < TARGET_ROBUST_GB else 'MISSED'}")
    return ok


def h2_default_path(N: int = 28, n: int = 44) -> bool:
    """Line 2 of the module docstring; True when both certified H2 agree with Riccati to 1e-6."""
    p = BENCH.plant(N, n)
    ref = h2_state_feedback(p).h2_closed_loop
    print(f"\nH2 state feedback (N, n, m) = ({N}, {n}, 1): Riccati optimum {ref:.10g}")
    before, t_b, gb_b = measured(lmi_state_feedback, p, solver="clarabel")
    after, t_a, gb_a = measured(lmi_state_feedback, p)
    ok = True
    for label, r, t, gb in (("before (Clarabel)", before, t_b, gb_b), ("after (auto)", after, t_a, gb_a)):
        rel = r.certificate.h2 / ref - 1
        ok = ok and abs(rel) <= TARGET_RTOL
        print(f"  {label:<18s} {t:7.1f} s  {gb:5.2f} GB  certified H2 rel {rel:+.1e}  "
              f"[{r.solver['name']}, {r.solver['status']}, {r.solver['iterations']} it; {r.formulation.split(' (')[0]}]")
    print(f"    auto chose: {after.details['solver_choice']['solver']} ({after.details['solver_choice']['reason']})")
    print(f"  speed-up {t_b / t_a:.1f}x; certified H2 vs Riccati to 1e-6: {'met' if ok else 'MISSED'}; "
          f"target < {TARGET_SF_S:g} s: {'met' if t_a < TARGET_SF_S else 'MISSED'}")
    return ok


def main() -> int:
    ok = robust_rotor()
    ok = h2_default_path() and ok
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())

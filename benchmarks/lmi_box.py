"""Robust rotor-blade design over a mass/damping box: the cell certificate against the grid check.

Plant: the Camino--Santos rotor blade (``plants.rotor_blade``), box alpha in [0.9, 1.1]
(mass), beta in [0.8, 1.2] (damping), sampled-data (ZOH) robust LMI gain at N samples per
period (``lmi.design.robust.robust_state_feedback`` on the corner plants).

Ours: ``lmi.design.box_certificate.certify_box`` -- a proof on every point of the box
(cells, depth, certified H2 and spectral-radius bounds).  Baseline, in the same run:
``lmi.design.box_check.check_box`` on a 21 x 21 grid (point samples; no guarantee between
points).  Printed: cells, depth, the certified region, the worst certified H2 against the
grid's largest H2, the certified spectral-radius bound against the grid's largest, both
times and their ratio.

Run: ``python benchmarks/lmi_box.py [--steps N] [--max-depth D] [--points P]``.  The robust
design itself takes about a minute at N = 4 (not part of either time).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

# benchmarks/lmi.py would shadow the lmi package: drop this directory from the import path.
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != os.path.dirname(os.path.abspath(__file__))]

import numpy as np  # noqa: E402

from lmi.design.box_certificate import certify_box  # noqa: E402
from lmi.design.box_check import check_box  # noqa: E402
from lmi.design.robust import robust_state_feedback  # noqa: E402
from lmi.design.sampled_data import sampled_data_plant  # noqa: E402
from plants import rotor_blade  # noqa: E402

BOX = {"alpha": (0.9, 1.1), "beta": (0.8, 1.2)}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=4, help="samples per period N of the design (default 4)")
    parser.add_argument("--max-depth", type=int, default=4, help="largest bisection depth of the certificate")
    parser.add_argument("--points", type=int, default=21, help="grid points per axis of the baseline (default 21)")
    args = parser.parse_args(argv)
    N = args.steps

    t0 = time.perf_counter()
    corners = [sampled_data_plant(rotor_blade.system(a, b), N) for a in BOX["alpha"] for b in BOX["beta"]]
    design = robust_state_feedback(corners, nominal=sampled_data_plant(rotor_blade.system(), N))
    K = design.controller["K"]
    print(f"robust LMI design, N = {N}: corner guarantee {design.objective:.6g}, {time.perf_counter() - t0:.1f} s")

    t0 = time.perf_counter()
    cert = certify_box(rotor_blade.mechanical_model(), BOX, K, max_depth=args.max_depth)
    t_cert = time.perf_counter() - t0
    t0 = time.perf_counter()
    grid = check_box(rotor_blade.system, BOX, K, points=args.points)
    t_grid = time.perf_counter() - t0

    print(f"cell certificate: {'whole box proved' if cert.certified else 'NOT the whole box'}; "
          f"{len(cert.cells)} cells certified, {len(cert.unproved)} unproved, {cert.cells_tried} tried, depth {cert.depth}")
    area = sum((c.alpha[1] - c.alpha[0]) * (c.beta[1] - c.beta[0]) for c in cert.cells)
    full = (BOX["alpha"][1] - BOX["alpha"][0]) * (BOX["beta"][1] - BOX["beta"][0])
    print(f"certified region: {100 * area / full:.1f} % of the box")
    for depth in sorted({c.depth for c in cert.cells}):
        cells = [c for c in cert.cells if c.depth == depth]
        print(f"  depth {depth}: {len(cells)} cells, H2 bounds {min(c.h2_bound for c in cells):.6g}.."
              f"{max(c.h2_bound for c in cells):.6g}, radius bounds {min(c.spectral_radius_bound for c in cells):.4f}.."
              f"{max(c.spectral_radius_bound for c in cells):.4f}")
    for c in cert.unproved:
        print(f"  unproved: alpha {c.alpha}, beta {c.beta}: {c.reason}")
    print(f"worst certified H2 {cert.h2_bound:.6g}  vs grid max H2 {np.max(grid.h2):.6g}  "
          f"(ratio {cert.h2_bound / np.max(grid.h2):.3f})")
    print(f"certified spectral radius <= {cert.spectral_radius_bound:.4f}  vs grid max {np.max(grid.spectral_radius):.4f}, "
          f"corners max {np.max(grid.spectral_radius[np.ix_([0, -1], [0, -1])]):.4f}")
    print(f"time: certificate {t_cert:.1f} s, grid {args.points}x{args.points} {t_grid:.1f} s "
          f"(ratio {t_cert / t_grid:.2f})")


if __name__ == "__main__":
    main()

"""Periodic Riccati (control form): the structure-preserving solver against two baselines.

Ours: ``periodic.equations.discrete_riccati.periodic_riccati(method="reduction")`` -- QR reduction of
the N symplectic pencils to one 2n x 2n pencil, ordered QZ, backward sweep (Newton-corrected).

Baselines, run in the same process on the same plants:

(a) the lifted cyclic DARE: ``scipy.linalg.solve_discrete_are`` on the Nn-dimensional cyclic
    reformulation (A_j at block (j+1, j), block-diagonal weights); its solution is block
    diagonal with block k equal to P_k;
(b) backward iteration of the Riccati recursion around the period until P_0 is periodic
    (``method="iteration"``), which converges like rho(Phi_cl)^(2 p) after p periods.

Plants (seeded): A_k = T_{k+1} D T_k^{-1} with T_k = I + 0.4 G_k / sqrt(n) (G_k Gaussian,
T_N = T_0) and D block diagonal of rotations scaled so that the Floquet multipliers have
moduli 0.999 (one pair), 1.05 (one unstable pair) and the others drawn in [0.95, 0.999]; a small state weight
(Q = C1'C1 with C1 = 1e-5 G, S = C1'D12, R = D12'D12) keeps the closed loop lightly damped
(spectral radius of its monodromy above 0.99).  Residuals are the relative residuals of the
N equations as defined in ``RiccatiSolution.residuals``, evaluated the same way for all three.

Run: ``python benchmarks/riccati.py`` (about 20 minutes: (a) takes ~3.5 min at (28, 44, 1)
and ~17 min at (100, 20, 2) on a 2-core machine) or ``python benchmarks/riccati.py --quick``
(about 1.5 minutes), which times (a) with the same N and m at the two state dimensions
giving pencil orders N(2n+m) near 600 and 1200 and extrapolates from the larger one with
the O((N(2n+m))^3) cost of the dense QZ.  Our time is the median of 7 calls; the machine may
be shared, so the fastest call is printed too.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import scipy.linalg as sla

from periodic import DiscretePeriodicSystem
from periodic.equations.discrete_riccati import periodic_riccati
from periodic.transforms.lifting import cyclic_reformulation
from periodic.linalg.reduction import pencil_log_eigenvalues

SIZES = [(28, 44, 1), (100, 20, 2)]
TARGET_VS_CYCLIC = 500.0


def lightly_damped_plant(seed: int, N: int, n: int, m: int):
    rng = np.random.default_rng(seed)
    pairs = n // 2
    radii = np.concatenate([[1.05, 0.999], rng.uniform(0.95, 0.999, max(pairs - 2, 0))])[:pairs]
    blocks = []
    for r in radii:
        theta = rng.uniform(0.1, 3.0) / N
        g = r ** (1.0 / N)
        blocks.append(g * np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]]))
    if n % 2:
        blocks.append(np.array([[0.97 ** (1.0 / N)]]))
    D = sla.block_diag(*blocks)
    T = np.eye(n) + 0.4 * rng.standard_normal((N, n, n)) / np.sqrt(n)
    A = np.stack([T[(k + 1) % N] @ D @ np.linalg.inv(T[k]) for k in range(N)])
    B = rng.standard_normal((N, n, m))
    C1 = 1e-5 * rng.standard_normal((N, n + m, n))
    D12 = rng.standard_normal((N, n + m, m))
    tr = lambda X: np.swapaxes(X, 1, 2)  # noqa: E731
    return A, B, tr(C1) @ C1, tr(D12) @ D12, tr(C1) @ D12


def residuals(A, B, Q, R, S, P):
    """Relative residual of each equation (the definition of RiccatiSolution.residuals)."""
    tr = lambda X: np.swapaxes(X, 1, 2)  # noqa: E731
    Pn = np.roll(P, -1, axis=0)
    G = tr(B) @ Pn @ A + tr(S)
    corr = tr(G) @ np.linalg.solve(R + tr(B) @ Pn @ B, G)
    AtPA = tr(A) @ Pn @ A
    res = P - (AtPA + Q - corr)
    scale = np.max(np.stack([np.linalg.norm(X, axis=(1, 2)) for X in (P, AtPA, Q, corr)]), axis=0)
    return np.linalg.norm(res, axis=(1, 2)) / scale


def lifted_cyclic_dare(A, B, Q, R, S):
    N, n, _ = A.shape
    cyc = cyclic_reformulation(DiscretePeriodicSystem(A, B))
    t = time.perf_counter()
    X = sla.solve_discrete_are(cyc.A, cyc.B, sla.block_diag(*Q), sla.block_diag(*R), s=sla.block_diag(*S))
    elapsed = time.perf_counter() - t
    P = np.stack([X[k * n : (k + 1) * n, k * n : (k + 1) * n] for k in range(N)])
    off_diagonal = np.linalg.norm(X - sla.block_diag(*P)) / np.linalg.norm(X)
    return P, elapsed, off_diagonal


def rel_diff(X, Y):
    return float(np.max(np.linalg.norm(X - Y, axis=(1, 2)) / np.linalg.norm(Y, axis=(1, 2))))


def spectral_radius(A):
    return float(np.exp(np.max(pencil_log_eigenvalues(A).real)))


def timed_ours(args, repeats: int = 7):
    """Median and minimum wall time over ``repeats`` calls (after a warm-up call)."""
    periodic_riccati(*args)
    times, sol = [], None
    for _ in range(repeats):
        sol = periodic_riccati(*args)
        times.append(sol.time_s)
    return sol, float(np.median(times)), float(np.min(times))


def extrapolated_cyclic_time(seed, N, n, m):
    """Time (a) with the same N, m at the n giving pencil orders N(2n+m) of about 600 and
    1200, and extrapolate from the larger one with the cubic cost of the dense QZ."""
    small = [max(1, round((order / N - m) / 2)) for order in (600, 1200)]
    points = []
    for ns in small:
        _, elapsed, _ = lifted_cyclic_dare(*lightly_damped_plant(seed, N, ns, m))
        points.append((N * (2 * ns + m), elapsed))
    (d1, t1), (d2, t2) = points
    exponent = np.log(t2 / t1) / np.log(d2 / d1)
    estimate = t2 * (N * (2 * n + m) / d2) ** 3
    return estimate, small, points, exponent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--quick",
        action="store_true",
        help="do not run the lifted cyclic DARE at full size; time it at smaller n and extrapolate",
    )
    opts = parser.parse_args()
    print("Periodic Riccati, control form, lightly damped seeded random plants (S != 0)")
    print("ours = periodic_riccati(method='reduction'); (a) lifted cyclic DARE; (b) backward iteration")
    print("load average at start (the machine may be shared): %.2f %.2f %.2f\n" % os.getloadavg())
    for seed, (N, n, m) in enumerate(SIZES, start=1):
        args = lightly_damped_plant(seed, N, n, m)
        A = args[0]
        sol, t_ours, t_ours_min = timed_ours(args)
        it = periodic_riccati(*args, method="iteration")
        res_ours = residuals(*args, sol.P).max()
        res_it = residuals(*args, it.P).max()
        print(f"(N, n, m) = ({N}, {n}, {m}), seed {seed}")
        print(
            f"  open-loop monodromy spectral radius {spectral_radius(A):.4f}, "
            f"closed loop {sol.spectral_radius:.6f}"
        )
        print(f"  {'method':<44}{'time [s]':>12}{'max residual':>15}{'rel. diff to ours':>19}")
        label = f"ours (reduction, {sol.sweeps} sweeps; median of 7)"
        print(f"  {label:<44}{t_ours:>12.4f}{res_ours:>15.2e}")
        print(f"      fastest of the 7 calls: {t_ours_min:.4f} s")
        if opts.quick:
            estimate, small, points, exponent = extrapolated_cyclic_time(seed, N, n, m)
            measured = ", ".join(f"n={ns}: {t:.2f} s" for ns, (_, t) in zip(small, points))
            print(f"  {'(a) lifted cyclic DARE, extrapolated':<44}{estimate:>12.1f}{'n/a':>15}{'n/a':>19}")
            print(f"      measured {measured}; fitted exponent {exponent:.2f}, extrapolated with 3")
            t_a = estimate
        else:
            P_a, t_a, off = lifted_cyclic_dare(*args)
            res_a = residuals(*args, P_a).max()
            print(f"  {'(a) lifted cyclic DARE':<44}{t_a:>12.1f}{res_a:>15.2e}{rel_diff(P_a, sol.P):>19.2e}")
            print(f"      off-diagonal blocks of its solution: {off:.2e} (relative)")
        print(
            f"  {'(b) backward iteration, ' + str(it.sweeps) + ' periods':<44}"
            f"{it.time_s:>12.3f}{res_it:>15.2e}{rel_diff(it.P, sol.P):>19.2e}"
        )
        ratio_a = t_a / t_ours
        target = f" (target >= {TARGET_VS_CYCLIC:.0f}x)" if (N, n, m) == (28, 44, 1) else ""
        kind = " (a extrapolated)" if opts.quick else ""
        print(f"  ratio (a)/ours = {ratio_a:,.0f}x{kind}{target}")
        print(f"  ratio (b)/ours = {it.time_s / t_ours:,.1f}x (target >= 1)")
        if not opts.quick:
            print(f"  max residual ours <= (a): {res_ours <= res_a}")
        split = sol.split
        print(f"  ours: symplectic pairing error {split.pairing_error:.1e}, cond(U1) {split.basis_condition:.1e}\n")


if __name__ == "__main__":
    main()

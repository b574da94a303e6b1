"""Rotor-blade monodromy: the studio's Floquet analysis against the plain baseline.

Baseline (what a user would write): one ``scipy.integrate.solve_ivp`` DOP853 solve of the
vectorized n x n matrix ODE dPhi/dt = A(t) Phi over the whole period at
rtol = atol = 1e-12, then ``numpy.linalg.eigvals`` of Phi(T, 0).

Ours: ``periodic.analysis.floquet.floquet`` (Magnus-6 factors on K sub-intervals, step doubling to
rtol = 1e-12, periodic Schur of the factors).

Reference for the accuracies: DOP853 at rtol = atol = 1e-13 on each of 128 sub-intervals
(an independent integrator) with the product eigenvalues from the periodic Schur form.
Run: ``python benchmarks/floquet.py``.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.integrate import solve_ivp

from periodic.analysis.floquet import floquet

from periodic.linalg.monodromy import product_log_eigenvalues
from plants import rotor_blade


def baseline(system, t0, t1, rtol):
    n = system.n_states

    def rhs(t, y):
        return (system.A(t) @ y.reshape(n, n)).ravel()

    sol = solve_ivp(rhs, (t0, t1), np.eye(n).ravel(), method="DOP853", rtol=rtol, atol=rtol)
    return sol.y[:, -1].reshape(n, n), sol.nfev


def log_error(logs, ref):
    """Max relative error of the multipliers, |log mu - log mu_ref| after matching."""
    ref = list(ref)
    worst = 0.0
    for z in logs:
        i = int(np.argmin([abs(np.exp(z) - np.exp(r)) for r in ref]))
        r = ref.pop(i)
        worst = max(worst, abs(np.exp(z) - np.exp(r)) / abs(np.exp(r)))
    return worst


def main() -> None:
    system = rotor_blade.system()
    T = system.period
    grid = np.linspace(0.0, T, 129)
    t = time.perf_counter()
    factors = np.array([baseline(system, a, b, 1e-13)[0] for a, b in zip(grid[:-1], grid[1:])])
    ref, _ = product_log_eigenvalues(factors)
    t_ref = time.perf_counter() - t

    t = time.perf_counter()
    phi, nfev = baseline(system, 0.0, T, 1e-12)
    t_base = time.perf_counter() - t
    logs_base = np.log(np.linalg.eigvals(phi).astype(complex))

    floquet(system)  # warm-up (imports, caches)
    reps = 3
    t = time.perf_counter()
    for _ in range(reps):
        ours = floquet(system)
    t_ours = (time.perf_counter() - t) / reps

    trace_int = ours.details["trace_integral"]
    print("rotor-blade (Camino & Santos 2018), n = 12, T = 0.2 s")
    print(f"reference: DOP853 rtol=1e-13 on 128 sub-intervals, factor-wise eigenvalues ({t_ref:.1f} s)")
    print(f"{'method':<52}{'time [s]':>10}{'max rel. err of mu':>20}{'Liouville err':>16}")
    for name, logs, tt in (
        (f"baseline: solve_ivp DOP853 rtol=atol=1e-12 ({nfev} f-evals)", logs_base, t_base),
        (f"ours: Magnus-6 K={ours.factors} x {ours.details['steps_per_interval']} steps", ours.log_multipliers, t_ours),
    ):
        liou = abs(float(np.sum(logs.real)) - trace_int) / abs(trace_int)
        print(f"{name:<52}{tt:>10.3f}{log_error(logs, ref):>20.2e}{liou:>16.2e}")
    print(f"time ratio baseline / ours: {t_base / t_ours:.1f}x")
    print(f"ours: {ours.method}")


if __name__ == "__main__":
    main()

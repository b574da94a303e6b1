"""Benchmark: periodic subspace identification at the size of Brillante et al. 2016 (Sec. 3.1).

N = 28 steps per period, order 14, 1 input, 6 outputs, 20 periods of data (560 samples),
from a seeded random stable periodic system with lightly damped modes.

Printed figures, with the baselines run in the same process:

* identification time (best of 3) against the time to generate the data (simulating
  the true system over the record) -- target: under 10 s;
* accuracy against the true system: periodic Markov parameters
  C_{k+i} Phi(k+i, k+1) B_k, D_k over two periods of lags, and Floquet multipliers
  (relative errors; the state basis is arbitrary, so invariants are compared);
* fit on the data and on a held-out record, against the classical LTI subspace
  identification of the same data (the same code with period 1), which Brillante et al. 2016 notes
  cannot represent a periodic system;
* the same with 1 % white output noise, for 20 and 200 periods.

Run: ``.venv/bin/python benchmarks/identify.py``.  On a shared 2-core machine the
multithreaded OpenBLAS QR can be many times slower than single-threaded; compare with
``OPENBLAS_NUM_THREADS=1``.
"""

from __future__ import annotations

import os
import time

import numpy as np
import scipy.linalg as sla
from scipy.optimize import linear_sum_assignment

from periodic.identification.subspace import identify, validate
from periodic.systems import DiscretePeriodicSystem

N, ORDER, M, P, PERIODS = 28, 14, 1, 6, 20


def damped_system(rng: np.random.Generator) -> DiscretePeriodicSystem:
    A = []
    for _ in range(N):
        G = rng.standard_normal((ORDER, ORDER))
        W = 0.3 * (G - G.T) + 0.15 * rng.standard_normal((ORDER, ORDER)) / np.sqrt(ORDER) - 0.03 * np.eye(ORDER)
        A.append(sla.expm(W))
    B, C, D = rng.standard_normal((N, ORDER, M)), rng.standard_normal((N, P, ORDER)), rng.standard_normal((N, P, M))
    return DiscretePeriodicSystem(np.array(A), B, C, D)


def simulate(system: DiscretePeriodicSystem, u: np.ndarray) -> np.ndarray:
    x = np.zeros(system.n_states)
    y = np.empty((u.shape[0], system.n_outputs))
    for t in range(u.shape[0]):
        k = t % system.period
        y[t] = system.C[k] @ x + system.D[k] @ u[t]
        x = system.A[k] @ x + system.B[k] @ u[t]
    return y


def markov_error(true: DiscretePeriodicSystem, model: DiscretePeriodicSystem, lags: int = 2 * N) -> float:
    def params(s):
        out = []
        for k in range(N):
            row, X = [s.D[k]], s.B[k]
            for i in range(1, lags + 1):
                row.append(s.C[(k + i) % N] @ X)
                X = s.A[(k + i) % N] @ X
            out.append(row)
        return np.array(out)

    h = params(true)
    return float(np.linalg.norm(params(model) - h) / np.linalg.norm(h))


def multiplier_error(true: DiscretePeriodicSystem, model: DiscretePeriodicSystem) -> float:
    def mults(s):
        Phi = np.eye(s.n_states)
        for a in s.A:
            Phi = a @ Phi
        return np.linalg.eigvals(Phi)

    a, b = mults(true), mults(model)
    if a.shape != b.shape:
        return float("nan")
    r, c = linear_sum_assignment(np.abs(a[:, None] - b[None, :]))
    return float(np.max(np.abs(a[r] - b[c]) / np.abs(a[r])))


def best_of(runs: int, f):
    times, out = [], None
    for _ in range(runs):
        t0 = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main() -> None:
    rng = np.random.default_rng(2016)
    true = damped_system(rng)
    u = rng.standard_normal((PERIODS * N, M))
    t_sim, y = best_of(3, lambda: simulate(true, u))
    uv = rng.standard_normal((10 * N, M))
    yv = simulate(true, uv)

    print(
        f"periodic subspace identification: N={N}, order {ORDER}, m={M}, p={P}, "
        f"{PERIODS} periods ({u.shape[0]} samples)"
    )
    print(f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}, cores={os.cpu_count()}")
    t_id, res = best_of(3, lambda: identify(u, y, N, validation=(uv, yv)))
    t_lti, lti = best_of(3, lambda: identify(u, y, 1, ORDER))
    lti_val = validate(lti.system, uv, yv)
    print("\nnoise-free data")
    print(f"  data generation (baseline): {t_sim * 1e3:8.1f} ms")
    print(
        f"  periodic identification   : {t_id * 1e3:8.1f} ms  "
        f"({t_id / t_sim:.1f} x data generation; target < 10 s)"
    )
    print(f"  LTI identification (base) : {t_lti * 1e3:8.1f} ms")
    print(f"  order chosen from the gap : {res.order} (true {ORDER}), horizon {res.horizon}")
    sv = res.singular_values[0]
    print(
        f"  sigma_{ORDER}/sigma_1 = {sv[ORDER - 1] / sv[0]:.2e}, "
        f"sigma_{ORDER + 1}/sigma_1 = {sv[ORDER] / sv[0]:.2e} (k = 0)"
    )
    print(f"  Markov parameters, relative error : {markov_error(true, res.system):.2e}")
    print(f"  Floquet multipliers, relative error: {multiplier_error(true, res.system):.2e}")
    print("  fit (normalized output error) on data / held-out:")
    print(f"    periodic model: {res.fit.error:.2e} / {res.validation.error:.2e}")
    print(f"    LTI model     : {lti.fit.error:.2e} / {lti_val.error:.2e}")

    print("\n1 % white output noise (order given)")
    for periods in (PERIODS, 10 * PERIODS):
        un = rng.standard_normal((periods * N, M))
        y0 = simulate(true, un)
        yn = y0 + 0.01 * np.sqrt(np.mean(y0**2)) * rng.standard_normal(y0.shape)
        t_n, rn = best_of(1, lambda: identify(un, yn, N, ORDER, validation=(uv, yv)))
        auto = identify(un, yn, N).order
        print(
            f"  {periods:4d} periods: {t_n * 1e3:7.1f} ms, Markov error {markov_error(true, rn.system):.2e}, "
            f"multipliers {multiplier_error(true, rn.system):.2e}, held-out fit {rn.validation.error:.2e}, "
            f"order from the gap {auto}"
        )


if __name__ == "__main__":
    main()

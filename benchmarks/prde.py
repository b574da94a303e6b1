"""Continuous periodic Riccati differential equation on the rotor-blade plant (Camino & Santos 2018).

Ours: ``periodic.equations.continuous_riccati.continuous_periodic_riccati`` (Hamiltonian transition
factors on M sub-intervals, orthogonal reduction + ordered QZ, backward refinement laps).

Baseline (what a user would write): integrate the Riccati ODE
``-X' = A'X + XA + Q - (XB + S) R^-1 (B'X + S')`` backward in time with
``scipy.integrate.solve_ivp`` (DOP853, rtol = 1e-10, atol = 1e-8 * |X|) from X(T) = 0,
period after period, until X(0) changes by less than 1e-9 relative over a period.

Both are compared on the closed-loop H2 norm J = sqrt((1/T) int tr(B_w' X B_w)) and on
X(0).  Run: ``python benchmarks/prde.py``.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.integrate import solve_ivp

from periodic.equations.continuous_riccati import _weights, continuous_periodic_riccati
from plants import rotor_blade


def baseline(plant, tol=1e-9, max_periods=400):
    n, T = plant.n_states, plant.period
    B2, Q, R, S = _weights(plant)

    def rhs(t, x):
        X = x.reshape(n, n)
        a, b, q, r, s = plant.A(t), B2(t), Q(t), R(t), S(t)
        XB_S = X @ b + s
        dX = -(a.T @ X + X @ a + q - XB_S @ np.linalg.solve(r, XB_S.T))
        return dX.ravel()

    X = np.zeros((n, n))
    for period in range(1, max_periods + 1):
        sol = solve_ivp(rhs, (T, 0.0), X.ravel(), method="DOP853", rtol=1e-10, atol=1e-8 * max(1.0, np.abs(X).max()))
        Xn = sol.y[:, -1].reshape(n, n)
        change = np.linalg.norm(Xn - X) / max(np.linalg.norm(Xn), 1e-300)
        X = 0.5 * (Xn + Xn.T)
        if change < tol:
            return X, period
    raise RuntimeError("backward integration did not converge")


def cost(plant, X_of_t, samples=256):
    t = np.linspace(0.0, plant.period, samples, endpoint=False)
    B1 = plant.blocks()["B1"](t)
    return float(np.sqrt(np.mean(np.einsum("kji,kjl,kli->k", B1, X_of_t(t), B1))))


def main() -> None:
    plant = rotor_blade.system()
    continuous_periodic_riccati(plant)  # warm-up
    t0 = time.perf_counter()
    ours = continuous_periodic_riccati(plant)
    t_ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    X0_base, periods = baseline(plant)
    t_base = time.perf_counter() - t0
    J = cost(plant, ours.interpolant)
    gap = np.linalg.norm(ours.X[0] - X0_base) / np.linalg.norm(ours.X[0])
    print("rotor-blade PRDE (Camino & Santos 2018, Lemma 6), n = 12, T = 0.2 s")
    print(f"ours:     {t_ours:8.3f} s  M = {ours.grid.size - 1} samples, residual {ours.residual:.1e}, "
          f"laps {ours.details['laps']}, closed-loop H2 (Riccati cost) {J:.10f}")
    print(f"baseline: {t_base:8.3f} s  backward DOP853 integration, {periods} periods to converge")
    print(f"||X0_ours - X0_baseline|| / ||X0|| = {gap:.2e}")
    print(f"time ratio baseline / ours: {t_base / t_ours:.1f}x")


if __name__ == "__main__":
    main()

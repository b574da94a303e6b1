"""Discrete periodic H-infinity norm at (N, n) = (28, 44): ours against the lifted LTI system.

Plant: a random stable periodic plant (numpy default_rng(2844)), N = 28, n = 44, m = 2 inputs,
p = 3 outputs, D != 0.  A_k = T_{k+1}^{-1} (A0 + 0.01 E_k) T_k, where A0 has a lightly damped
complex pair (0.998 exp(+-0.9i) per step, so a pair of Floquet multipliers sits near the unit
circle and the peak is at a non-trivial lifted frequency) and a random part of spectral radius
0.9, E_k are normalized random perturbations (genuinely periodic) and T_k = I + 0.2 random
(T_28 = T_0).

Ours: ``periodic.analysis.hinf.discrete_hinf_norm`` (level set on the periodic symplectic
pencil chain, banded LU of the block-cyclic steady state, bounded-real certificate), rtol 1e-9.

Baseline (same process): the lifted LTI system from ``periodic.transforms.lifting.lift``
(products of the A_k; 44 states, 56 inputs, 84 outputs), then

* ``control.linfnorm`` when python-control can run it (it needs slycot's AB13DD);
* ``control.norm(sys, "inf", method="scipy")`` when it runs (it bisects a Hamiltonian
  after a bilinear transform; it refuses poles near z = 0 and assumes a square D);
* otherwise, and always for the timing ratio, a plain NumPy/SciPy Boyd-Balakrishnan level
  set on the lifted system: dense (2n + Nm) x (2n + Nm) extended symplectic pencil with
  scipy.linalg.eigvals, sigma_max from a dense solve of (zI - Phi), the same midpoint
  rule and stopping test (no unit-circle eigenvalue at (1 + 2 rtol) gamma_lb).

Run: ``python benchmarks/hinf.py``.  Prints both values, their relative difference, both
times and the ratio.
"""

from __future__ import annotations

import math
import time

import control
import numpy as np
import scipy.linalg as sla

from periodic import DiscretePeriodicSystem
from periodic.analysis.hinf import check_bounded_real, discrete_hinf_norm
from periodic.transforms.lifting import lift

RTOL = 1e-9
CIRCLE_TOL = 1e-6


def plant(N=28, n=44, m=2, p=3):
    rng = np.random.default_rng(2844)
    # A0 = V blockdiag(r R(phi), A_rest) V^-1: a lightly damped complex pair (r = 0.998,
    # phi = 0.9 rad per step) on top of a random part of spectral radius 0.9.
    rest = rng.standard_normal((n - 2, n - 2))
    rest *= 0.9 / max(abs(np.linalg.eigvals(rest)))
    J = np.zeros((n, n))
    J[:2, :2] = 0.998 * np.array([[math.cos(0.9), -math.sin(0.9)], [math.sin(0.9), math.cos(0.9)]])
    J[2:, 2:] = rest
    V = np.eye(n) + 0.3 * rng.standard_normal((n, n)) / math.sqrt(n)
    A0 = V @ J @ np.linalg.inv(V)
    E = rng.standard_normal((N, n, n))
    E /= np.linalg.norm(E, 2, axis=(1, 2))[:, None, None]
    T = np.eye(n) + 0.2 * rng.standard_normal((N, n, n)) / math.sqrt(n)
    Ti = np.linalg.inv(T)
    nxt = (np.arange(N) + 1) % N
    A = Ti[nxt] @ (A0 + 0.01 * E) @ T
    B = Ti[nxt] @ rng.standard_normal((N, n, m))
    C = rng.standard_normal((N, p, n)) @ T
    D = 0.1 * rng.standard_normal((N, p, m))
    return DiscretePeriodicSystem(A, B, C, D)


def lifted_level_set(Phi, B, C, D, rtol=RTOL, circle_tol=CIRCLE_TOL, max_iterations=60):
    """Plain Boyd-Balakrishnan / Bruinsma-Steinbuch on an LTI discrete system (dense)."""
    n, m = B.shape
    eye = np.eye(n)

    def sigma(theta):
        G = C @ np.linalg.solve(np.exp(1j * theta) * eye - Phi, B) + D
        return np.linalg.svd(G, compute_uv=False)[0]

    def circle_angles(gamma):
        Z = np.zeros
        L = np.block([
            [Phi, Z((n, n)), B],
            [-C.T @ C, eye, -C.T @ D],
            [D.T @ C, Z((m, n)), D.T @ D - gamma**2 * np.eye(m)],
        ])
        M = np.block([
            [eye, Z((n, n)), Z((n, m))],
            [Z((n, n)), Phi.T, Z((n, m))],
            [Z((m, n)), -B.T, Z((m, m))],
        ])
        alpha, beta = sla.eigvals(L, M, homogeneous_eigvals=True)
        finite = np.abs(beta) > 1e-12 * np.abs(alpha)
        lam = alpha[finite] / beta[finite]
        on = np.abs(np.log(np.abs(lam))) <= circle_tol
        return np.sort(np.abs(np.angle(lam[on])))

    poles = np.linalg.eigvals(Phi)
    order = np.argsort(np.abs(np.log(np.abs(poles))))
    starts = sorted({0.0, math.pi, *(float(abs(np.angle(poles[i]))) for i in order[:10])})
    values = [sigma(t) for t in starts]
    gl, tl = max(zip(values, starts))
    iterations = 0
    for iterations in range(1, max_iterations + 1):
        angles = circle_angles(gl * (1 + 2 * rtol))
        if angles.size == 0:
            break
        pts = np.unique(np.concatenate([[0.0], angles, [math.pi]]))
        mids = 0.5 * (pts[:-1] + pts[1:])
        vals = np.array([sigma(t) for t in mids])
        j = int(np.argmax(vals))
        if vals[j] <= gl * (1 + 0.01 * rtol):
            gl, tl = max((gl, tl), (float(vals[j]), float(mids[j])))
            break
        gl, tl = float(vals[j]), float(mids[j])
    return gl, tl, iterations


def main() -> None:
    system = plant()
    N, n, m, p = system.period, system.n_states, system.n_inputs, system.n_outputs
    print(f"plant: N = {N}, n = {n}, m = {m}, p = {p} (lifted: {n} states, {N * m} inputs, {N * p} outputs)")

    t0 = time.perf_counter()
    ours = discrete_hinf_norm(system, rtol=RTOL)
    t_ours = time.perf_counter() - t0
    rho = ours.certificate.checks["open_loop_spectral_radius"]
    print(f"spectral radius of the monodromy: {rho:.6f}")
    print(
        f"ours      : norm = {ours.norm:.15g}  bracket [{ours.lower:.15g}, {ours.upper:.15g}]  "
        f"width {ours.relative_width:.2e}  peak theta = {ours.peak_frequency:.10f} rad/period  "
        f"iterations {ours.iterations}  time {t_ours:.3f} s"
    )
    d = ours.details
    print(
        f"            of which level set {d['time_search_s']:.3f} s, certificate {d['time_certificate_s']:.3f} s, "
        f"lower bound (block-cyclic solve) {d['time_lower_s']:.3f} s; evaluation points: {d['evaluation']}"
    )
    checks = check_bounded_real(system, ours.upper, ours.certificate.X)
    print(
        f"            certificate re-checked: holds = {checks['holds']}, min eig R / scale = "
        f"{checks['min_eig_R']:.3e}, inequality margin / rounding bound = {checks['inequality_margin']:.2f}, "
        f"min eig X = {checks['min_eig_X']:.3e}"
    )

    t0 = time.perf_counter()
    L = lift(system)
    Phi, Bl, Cl, Dl = (np.asarray(M) for M in (L.A, L.B, L.C, L.D))
    t_lift = time.perf_counter() - t0

    for label, call in (
        ("control.linfnorm", lambda: control.linfnorm(L, tol=RTOL)[0]),
        ("control.norm(inf, scipy)", lambda: control.norm(L, "inf", tol=RTOL, method="scipy", print_warning=False)),
    ):
        t0 = time.perf_counter()
        try:
            value = float(call())
        except Exception as exc:  # report, do not fail: this is the baseline's limitation
            print(f"{label:10s}: not usable on the lifted system ({type(exc).__name__}: {str(exc).splitlines()[0][:90]})")
        else:
            dt = time.perf_counter() - t0
            print(f"{label:10s}: norm = {value:.15g}  rel. diff {abs(value - ours.norm) / value:.2e}  time {dt:.3f} s (+ lift {t_lift:.3f} s)")

    t0 = time.perf_counter()
    base, base_theta, base_iter = lifted_level_set(Phi, Bl, Cl, Dl)
    t_base = time.perf_counter() - t0 + t_lift
    print(
        f"baseline  : norm = {base:.15g}  peak theta = {base_theta:.10f}  iterations {base_iter}  "
        f"time {t_base:.3f} s (lift {t_lift:.3f} s + dense level set on the lifted system)"
    )
    base_hi = base * (1 + 2 * RTOL)  # the baseline stops when this level has no crossing
    overlap = base <= ours.upper and ours.lower <= base_hi
    print(
        f"relative difference |ours - baseline| / baseline = {abs(ours.norm - base) / base:.2e} "
        f"(tolerance 2 rtol = {2 * RTOL:.0e}); the baseline's tolerance bracket [{base:.15g}, {base_hi:.15g}] "
        f"(not proved) overlaps our proved bracket: {overlap}"
    )
    if not overlap:
        # Who is right: sigma_max at our peak frequency, by the baseline's own dense formula.
        G = Cl @ np.linalg.solve(np.exp(1j * ours.peak_frequency) * np.eye(Phi.shape[0]) - Phi, Bl) + Dl
        s_at = float(np.linalg.svd(G, compute_uv=False)[0])
        print(
            f"            sigma_max of the lifted system at our peak frequency (dense, independent of ours) = "
            f"{s_at:.15g}: {'above the baseline: its midpoint rule stopped short of the peak' if s_at > base_hi else 'not above the baseline'}"
        )
    print(f"time ratio ours / baseline = {t_ours / t_base:.1f} (level set alone: {d['time_search_s'] / t_base:.1f})")


if __name__ == "__main__":
    main()

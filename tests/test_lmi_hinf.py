"""Periodic H-infinity, mixed H2/H-infinity and multiplier-region state feedback by LMIs.

Independent methods used as references:

* the optimal H-infinity level: gamma-bisection on the *state-feedback* H-infinity game
  Riccati equation of the cyclic (LTI, N n states) reformulation of the periodic plant
  (Bittanti & Colaneri 2009, cyclic reformulation), solved by SciPy's generalized-eigenvalue
  DARE (``scipy.linalg.solve_discrete_are``) -- no periodic machinery and no LMI involved;
* closed-loop H-infinity norms: the proved level-set bracket of
  :func:`periodic.analysis.hinf.discrete_hinf_norm`;
* H2 norms: periodic Lyapunov equations (:func:`periodic.analysis.h2.h2_norm`) and the
  H2-optimal periodic Riccati design (:func:`periodic.design.h2_feedback.h2_state_feedback`);
* multipliers: periodic Schur (:func:`periodic.analysis.floquet.floquet`);
* solvers: Clarabel (direct sparse) against CVXOPT and Clarabel through cvxpy.

State-feedback game Riccati (discrete time, u = K x chosen without knowing w_k): with
B = [B1 B2], D = [D11 D12], R = D'D - diag(gamma^2 I, 0), the stabilizing solution X of
X = A'XA + C1'C1 - (A'XB + C1'D)(R + B'XB)^{-1}(B'XA + D'C1) must satisfy X >= 0 and
gamma^2 I - D11'D11 - B1'X B1 > 0 (concavity in w *before* u is minimized: the stage cost is
then convex in u and concave in w, so min-max = max-min and the saddle strategy of u is a
state feedback).  gamma is achievable iff these hold (Stoorvogel 1992; Basar & Bernhard 1995).
"""

import numpy as np
import pytest
import scipy.linalg as sla

from lmi.backends.solvers import solve_sdp
from lmi.design.hinf import (
    HinfDesignResult,
    h2_state_feedback_in_region,
    hinf_state_feedback,
    mixed_h2_hinf_state_feedback,
)
from lmi.errors import InaccurateSolveError, InfeasibleLMIError

#: Below the optimum no design may be returned.  Clarabel proves infeasibility on most
#: platforms and library versions, but on some (NumPy 1.26 / SciPy 1.11) it stops with a
#: numerical error on these nearly feasible problems; both are typed refusals (exit 1).
REFUSED = (InfeasibleLMIError, InaccurateSolveError)
from lmi.formulations.hinf import hinf_state_feedback_lmi, mixed_h2_hinf_lmi, multiplier_region_lmis
from periodic import DiscretePeriodicSystem
from periodic.analysis.floquet import floquet
from periodic.analysis.hinf import discrete_hinf_norm
from periodic.design.h2_feedback import h2_state_feedback
from periodic.errors import InvalidArgumentError
from periodic.transforms.closed_loop import state_feedback_loop


def generalized(rng, N, n, mw=2, m=1, pz=2, d11=0.1, scale=0.8):
    A = scale * rng.standard_normal((N, n, n))
    B = np.concatenate([rng.standard_normal((N, n, mw)), rng.standard_normal((N, n, m))], axis=2)
    C1 = np.concatenate([rng.standard_normal((N, pz, n)), np.zeros((N, m, n))], axis=1)
    D = np.zeros((N, pz + m, mw + m))
    D[:, pz:, mw:] = np.eye(m)
    D[:, :pz, :mw] = d11 * rng.standard_normal((N, pz, mw))
    return DiscretePeriodicSystem(A, B, C1, D, ncon=m)


def _cyclic(p):
    """Cyclic reformulation: x_hat = (x_0..x_{N-1}) blocks, A_hat has A_k in block (k+1, k)."""
    N = p.period

    def shift(M):
        r, c = M.shape[1:]
        out = np.zeros((N * r, N * c))
        for k in range(N):
            j = (k + 1) % N
            out[j * r : (j + 1) * r, k * c : (k + 1) * c] = M[k]
        return out

    def diag(M):
        return sla.block_diag(*M)

    return shift(p.A), shift(p.B1), shift(p.B2), diag(p.C1), diag(p.D11), diag(p.D12)


def riccati_level_ok(p, gamma) -> bool:
    """Is gamma achievable by state feedback? (the module docstring's game Riccati test)."""
    A, B1, B2, C, D11, D12 = _cyclic(p)
    B, D, mw = np.hstack([B1, B2]), np.hstack([D11, D12]), B1.shape[1]
    R = D.T @ D
    R[:mw, :mw] -= gamma**2 * np.eye(mw)
    try:
        X = sla.solve_discrete_are(A, B, C.T @ C, R, s=C.T @ D)
    except (np.linalg.LinAlgError, ValueError):
        return False
    F = -np.linalg.solve(R + B.T @ X @ B, B.T @ X @ A + D.T @ C)
    if np.max(np.abs(np.linalg.eigvals(A + B @ F))) >= 1:
        return False
    if np.linalg.eigvalsh(0.5 * (X + X.T))[0] < -1e-9 * max(1.0, np.abs(X).max()):
        return False
    nabla = gamma**2 * np.eye(mw) - D11.T @ D11 - B1.T @ X @ B1
    return bool(np.linalg.eigvalsh(0.5 * (nabla + nabla.T))[0] > 0)


def riccati_optimal_gamma(p, rtol=1e-11) -> float:
    lo, hi = 0.0, 1.0
    while not riccati_level_ok(p, hi):
        lo, hi = hi, 2 * hi
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if riccati_level_ok(p, mid) else (mid, hi)
    return hi


CASES = [(3, 2, 1), (4, 3, 2), (5, 4, 3), (3, 4, 4), (5, 2, 5)]


@pytest.mark.parametrize("N,n,k", CASES)
def test_optimal_gamma_matches_game_riccati_bisection(N, n, k):
    """(a) LMI optimum = gamma-bisection on the cyclic game Riccati equation (SciPy DARE), to 1e-6."""
    p = generalized(np.random.default_rng(100 + k), N, n)
    ref = riccati_optimal_gamma(p)
    res = hinf_state_feedback(p)
    g = res.details["lmi_gamma"]
    assert abs(g - ref) <= 1e-6 * ref
    # the certified closed-loop bracket of the recovered gain agrees too
    assert res.hinf.lower <= res.hinf.upper <= g * (1 + 1e-6)
    assert abs(res.hinf.upper - ref) <= 1e-6 * ref
    assert isinstance(res, HinfDesignResult) and res.certificate.stable


def test_game_riccati_reference_is_the_state_feedback_one():
    """The reference test is not the bounded-real one: at the optimum it fails just below and holds above."""
    p = generalized(np.random.default_rng(7), 4, 3)
    g = riccati_optimal_gamma(p)
    assert riccati_level_ok(p, g * (1 + 1e-6)) and not riccati_level_ok(p, g * (1 - 1e-6))
    # the open-loop (u = 0) bounded-real norm is larger, if finite
    ol = discrete_hinf_norm(p.performance_channel())
    assert not np.isfinite(ol.upper) or ol.lower > g


def test_lmi_at_riccati_point_and_fixed_gamma():
    """Fixed gamma: feasible above the optimum (certified below gamma), infeasible below it."""
    p = generalized(np.random.default_rng(11), 3, 3)
    ref = riccati_optimal_gamma(p)
    res = hinf_state_feedback(p, gamma=1.05 * ref)
    assert res.hinf.upper <= 1.05 * ref
    with pytest.raises(REFUSED):
        hinf_state_feedback(p, gamma=0.98 * ref)
    with pytest.raises(InvalidArgumentError, match="gamma"):
        hinf_state_feedback(p, gamma=-1.0)


def _region_plant():
    p = generalized(np.random.default_rng(3), 4, 3, scale=1.0)
    free = hinf_state_feedback(p)
    return p, free


def test_multiplier_region_active_and_met():
    """(b) Per-period multipliers |mu| <= r: met (periodic Schur), and active (gamma rises)."""
    p, free = _region_plant()
    rho_free = free.certificate.spectral_radius
    r = 0.5 * rho_free
    res = hinf_state_feedback(p, max_multiplier=r)
    fl = floquet(state_feedback_loop(p, res.controller["K"]))
    assert fl.spectral_radius <= r * (1 + 1e-6)
    assert res.certificate.spectral_radius == pytest.approx(fl.spectral_radius, rel=1e-9)
    assert rho_free > r  # the unconstrained optimum violates it ...
    assert res.details["lmi_gamma"] > free.details["lmi_gamma"] * (1 + 1e-4)  # ... so the constraint binds
    assert res.hinf.upper <= res.details["lmi_gamma"] * (1 + 1e-6)


def test_multiplier_region_h2_and_lmi_convention():
    """The region LMI at a known loop: the scaled-loop Lyapunov solution satisfies it iff rho <= r."""
    p, free = _region_plant()
    h2 = h2_state_feedback(p)
    rho = h2.certificate.spectral_radius
    r = 0.6 * rho
    res = h2_state_feedback_in_region(p, r)
    assert res.certificate.spectral_radius <= r * (1 + 1e-6)
    assert res.certificate.h2 <= res.objective * (1 + 1e-6)
    assert res.certificate.h2 > h2.h2_closed_loop  # active: costs H2
    # convention check without a solver: Q_k from the scaled loop's Lyapunov recursion
    K = h2.controller["K"]
    N, n = p.period, p.n_states
    Acl = p.A + p.B2 @ K
    from lmi.problem import Variable

    for rr, feasible in ((1.01 * rho, True), (0.99 * rho, False)):
        a = rr ** (1.0 / N)
        Q = np.eye(n)
        for _ in range(4000):  # backward-in-index fixed point of Q_{k+1} = Acl Q_k Acl'/a^2 + I
            Qs = [Q]
            for k in range(N - 1):
                Qs.append(Acl[k] @ Qs[-1] @ Acl[k].T / a**2 + np.eye(n))
            Q = Acl[N - 1] @ Qs[-1] @ Acl[N - 1].T / a**2 + np.eye(n)
        Qv = tuple(Variable.sym(f"Q{k}", n) for k in range(N))
        Yv = tuple(Variable.full(f"Y{k}", p.ncon, n) for k in range(N))
        vals = {**{Qv[k]: Qs[k] for k in range(N)}, **{Yv[k]: K[k] @ Qs[k] for k in range(N)}}
        lmis = multiplier_region_lmis(p.A, p.B2, Qv, Yv, rr)
        ok = min(l.min_eigenvalue(vals) for l in lmis) >= -1e-9 and np.all(np.isfinite(Q))
        assert ok == feasible


def test_mixed_sits_between_pure_designs():
    """(c) H2: Riccati optimum <= mixed <= H-inf design's; H-inf: optimum <= mixed <= H2 design's."""
    p = generalized(np.random.default_rng(5), 4, 3)
    h2opt = h2_state_feedback(p)
    hinf_opt = hinf_state_feedback(p)
    hinf_of_h2 = discrete_hinf_norm(h2opt.closed_loop)
    gmax = np.sqrt(hinf_opt.hinf.upper * hinf_of_h2.lower)
    mixed = mixed_h2_hinf_state_feedback(p, gmax)
    assert h2opt.h2_closed_loop <= mixed.certificate.h2 <= hinf_opt.certificate.h2
    assert hinf_opt.hinf.lower * (1 - 1e-6) <= mixed.hinf.lower <= mixed.hinf.upper <= gmax * (1 + 1e-6)
    assert mixed.hinf.upper < hinf_of_h2.lower
    assert mixed.certificate.h2 <= mixed.objective * (1 + 1e-6)  # the shared-Q bound holds
    doc = mixed.to_dict()
    assert doc["hinf_closed_loop"]["upper"] == mixed.hinf.upper and doc["objective"] == mixed.objective
    with pytest.raises(REFUSED):
        mixed_h2_hinf_state_feedback(p, 0.99 * hinf_opt.details["lmi_gamma"])


@pytest.mark.parametrize("other", ["scs", "clarabel-cvxpy"])
def test_solver_cross_check(other):
    """(d) Clarabel direct vs SCS / Clarabel through cvxpy: optimal gamma^2 and mixed bound to 1e-5."""
    p = generalized(np.random.default_rng(9), 3, 2)
    lmi = hinf_state_feedback_lmi(p)
    a, b = solve_sdp(lmi.sdp, "clarabel"), solve_sdp(lmi.sdp, other)
    assert abs(a.objective - b.objective) <= 1e-5 * abs(a.objective)
    mixed = mixed_h2_hinf_lmi(p, 1.2 * lmi.gamma(a.values))
    a, b = solve_sdp(mixed.sdp, "clarabel"), solve_sdp(mixed.sdp, other)
    assert abs(a.objective - b.objective) <= 1e-5 * abs(a.objective)


def test_solver_cross_check_cvxopt_mixed():
    """(d) Clarabel direct vs CVXOPT on the mixed H2/H-infinity SDP, to 1e-5.

    (CVXOPT's conelp stops with a ZeroDivisionError inside its scaling update on the
    min-gamma^2 problem of this plant, whose optimum is a degenerate boundary point.)
    """
    p = generalized(np.random.default_rng(9), 3, 2)
    mixed = mixed_h2_hinf_lmi(p, 1.2 * hinf_state_feedback(p).details["lmi_gamma"])
    a, b = solve_sdp(mixed.sdp, "clarabel"), solve_sdp(mixed.sdp, "cvxopt")
    assert abs(a.objective - b.objective) <= 1e-5 * abs(a.objective)


def test_continuous_plant_designed_on_sampled_data_model():
    """A continuous plant: designed and certified on its sampled-data model (stated in details)."""
    from periodic import ContinuousPeriodicSystem

    def A(t):
        t = np.asarray(t, dtype=float)
        out = np.zeros(t.shape + (2, 2))
        out[..., 0, 1] = 1.0
        out[..., 1, 0] = -(1.0 + 0.4 * np.cos(2 * np.pi * t))
        out[..., 1, 1] = -0.1
        return out

    B = np.array([[0.0, 0.0], [1.0, 1.0]])
    C = np.array([[1.0, 0.0], [0.0, 0.0]])
    D = np.array([[0.0, 0.0], [0.0, 1.0]])
    plant = ContinuousPeriodicSystem(A, B, C, D, period=1.0, ncon=1)
    res = hinf_state_feedback(plant, steps=8)
    assert res.closed_loop.period == 8 and "sampled-data" in res.details["hinf_model"]
    assert res.hinf.upper <= res.details["lmi_gamma"] * (1 + 1e-6)


def test_backoff_when_the_optimum_fails_its_certificate(monkeypatch):
    """A boundary optimum whose gain fails the certificate is re-solved slightly above it and certified there."""
    import lmi.design.hinf as mod
    from periodic.errors import SelfCheckError

    real = mod.certify_state_feedback
    calls = []

    def flaky(*args, **kwargs):
        calls.append(kwargs["gamma_bound"])
        if len(calls) == 1:
            raise SelfCheckError("forced")
        return real(*args, **kwargs)

    monkeypatch.setattr(mod, "certify_state_feedback", flaky)
    p = generalized(np.random.default_rng(13), 3, 2)
    res = hinf_state_feedback(p, backoff=1e-3)
    assert calls[1] == pytest.approx(calls[0] * (1 + 1e-3), rel=1e-12)
    assert res.hinf.gamma_lmi == calls[1] and res.hinf.upper <= calls[1] and "forced" in res.details["backoff"]
    with pytest.raises(SelfCheckError):
        calls.clear()
        hinf_state_feedback(p, backoff=0)

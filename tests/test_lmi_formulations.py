"""Periodic LMI formulations against independent solutions (seeded random plants).

Independent references: periodic Lyapunov equations (periodic.equations.discrete_lyapunov), SciPy's
Stein solver on the monodromy, the periodic H2 norm (periodic.analysis.h2), and the stabilizing
periodic Riccati solution (periodic.equations.discrete_riccati), at which the formulations are
evaluated with NumPy -- no solver involved -- before they are solved.
"""

import numpy as np
import pytest
import scipy.linalg as sla

from lmi.errors import InfeasibleLMIError
from lmi.formulations.state_feedback import (
    compressed_output,
    h2_analysis_lmi,
    lyapunov_stability_lmi,
    segment_maps,
    state_feedback_dual_lmi,
    state_feedback_riccati_lmi,
)
from lmi.backends.solvers import solve_sdp
from periodic import DiscretePeriodicSystem
from periodic.equations.discrete_lyapunov import periodic_lyapunov_forward, periodic_lyapunov_reverse
from periodic.errors import InvalidArgumentError
from periodic.analysis.h2 import h2_norm
from periodic.design.h2_feedback import h2_state_feedback
from periodic.transforms.lifting import lift


def generalized(rng, N, n, mw, m, scale=1.0, D11=False):
    A = scale * rng.standard_normal((N, n, n)) / np.sqrt(n)
    B = np.concatenate([rng.standard_normal((N, n, mw)), rng.standard_normal((N, n, m))], axis=2)
    C1 = np.concatenate([rng.standard_normal((N, 2, n)), np.zeros((N, m, n))], axis=1)
    D = np.zeros((N, 2 + m, mw + m))
    D[:, 2:, mw:] = np.eye(m)
    if D11:
        D[:, :2, :mw] = 0.3 * rng.standard_normal((N, 2, mw))
    return DiscretePeriodicSystem(A, B, C1, D, ncon=m)


def stable_A(rng, N, n, rho=0.9):
    A = rng.standard_normal((N, n, n))
    return np.stack([rho * a / max(abs(np.linalg.eigvals(a))) for a in A]) * 0.8


@pytest.mark.parametrize("form", ["cyclic", "lifted"])
def test_lyapunov_lmi_minimizer_is_the_lyapunov_solution(rng, form):
    N, n = 4, 3
    A = stable_A(rng, N, n)
    lmi = lyapunov_stability_lmi(A, form=form)
    sol = solve_sdp(lmi.sdp)
    if form == "cyclic":
        P = periodic_lyapunov_reverse(A, np.broadcast_to(np.eye(n), (N, n, n)))  # P_k = A'P_{k+1}A + I
        got = np.stack([sol[p] for p in lmi.P])
    else:
        Phi = A[3] @ A[2] @ A[1] @ A[0]
        P = sla.solve_discrete_lyapunov(Phi.T, np.eye(n))[None]
        got = sol[lmi.P[0]][None]
    assert np.allclose(got, P, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("form", ["cyclic", "lifted"])
def test_lyapunov_lmi_infeasible_for_an_unstable_system(rng, form):
    A = stable_A(rng, 3, 2)
    A[0] *= 20.0  # monodromy spectral radius > 1
    with pytest.raises(InfeasibleLMIError):
        solve_sdp(lyapunov_stability_lmi(A, form=form).sdp)


@pytest.mark.parametrize("form", ["cyclic", "lifted"])
def test_h2_analysis_equals_the_periodic_h2_norm(rng, form):
    N, n, m, p = 5, 3, 2, 2
    A = stable_A(rng, N, n)
    s = DiscretePeriodicSystem(A, rng.standard_normal((N, n, m)), rng.standard_normal((N, p, n)), rng.standard_normal((N, p, m)))
    sol = solve_sdp(h2_analysis_lmi(s, form=form).sdp)
    assert sol.objective == pytest.approx(float(h2_norm(s)) ** 2, rel=1e-7)


def test_segment_maps_reproduce_the_lifting(rng):
    s = generalized(rng, 5, 3, 1, 2)
    Phi, Psi, Cb, Db = segment_maps(s.A, s.B2, s.C1, s.D12, 0, 5)
    L = lift(DiscretePeriodicSystem(s.A, s.B2, s.C1, s.D12))
    assert np.allclose(Phi, L.A) and np.allclose(Psi, L.B) and np.allclose(Cb, L.C) and np.allclose(Db, L.D)


@pytest.mark.parametrize("segments", [None, 3, 1])
def test_riccati_lmi_is_tight_at_the_riccati_solution(rng, segments):
    """P = stabilizing Riccati solution, W_j = B1'P_{j+1}B1: feasible (min eig ~ 0) and optimal value."""
    plant = generalized(rng, 6, 4, 2, 1, scale=1.2, D11=True)
    ric = h2_state_feedback(plant)
    P = ric.controller["P"]
    lmi = state_feedback_riccati_lmi(plant, segments=segments)
    vals = {v: P[k] for v, k in zip(lmi.P, lmi.boundaries)}
    for j, w in enumerate(lmi.W):
        vals[w] = plant.B1[j].T @ P[(j + 1) % 6] @ plant.B1[j]
    scale = max(np.abs(P).max(), 1.0)
    eigs = [l.min_eigenvalue(vals) for l in lmi.sdp.lmis]
    assert min(eigs) > -1e-9 * scale
    assert min(abs(e) for e in eigs[:1]) < 1e-8 * scale  # the Riccati block is singular at the optimum
    assert lmi.h2_bound(vals, lmi.sdp.objective.value(vals)) == pytest.approx(ric.objective, rel=1e-10)


def test_dual_lmi_is_feasible_at_the_optimal_covariance(rng):
    plant = generalized(rng, 5, 3, 2, 1, scale=1.2, D11=True)
    ric = h2_state_feedback(plant)
    K = ric.controller["K"]
    Acl = plant.A + plant.B2 @ K
    X = periodic_lyapunov_forward(Acl, plant.B1 @ np.swapaxes(plant.B1, 1, 2))
    lmi = state_feedback_dual_lmi(plant)
    vals = {}
    Ct, Dt = compressed_output(plant.C1, plant.D12)
    for k in range(5):
        vals[lmi.X[k]] = X[k]
        vals[lmi.Y[k]] = K[k] @ X[k]
        Cc = Ct[k] + Dt[k] @ K[k]
        vals[lmi.W[k]] = Cc @ X[k] @ Cc.T
    assert min(l.min_eigenvalue(vals) for l in lmi.sdp.lmis) > -1e-9
    assert lmi.h2_bound(vals, lmi.sdp.objective.value(vals)) == pytest.approx(ric.objective, rel=1e-10)


def test_synthesis_inputs_are_validated(rng):
    plant = generalized(rng, 3, 2, 1, 1)
    D = np.array(plant.D)
    D[1, :, -1] = 0.0  # D12 loses rank at k = 1
    bad = DiscretePeriodicSystem(plant.A, plant.B, plant.C, D, ncon=1)
    for build in (state_feedback_dual_lmi, state_feedback_riccati_lmi):
        with pytest.raises(InvalidArgumentError, match="D12"):
            build(bad)
    with pytest.raises(InvalidArgumentError, match="segments"):
        state_feedback_riccati_lmi(plant, segments=4)
    with pytest.raises(InvalidArgumentError, match="ncon"):
        state_feedback_dual_lmi(DiscretePeriodicSystem(plant.A, plant.B, plant.C, plant.D))


def test_signal_scaling_leaves_the_optimal_gain_and_scales_the_cost(rng):
    """(s, c) scalings of lmi.design.scaling: Riccati gain unchanged, H2^2 times (c s)^2, and the
    balanced optimal gramians of the scaled plant have unit mean diagonal (checked with the
    periodic Riccati and Lyapunov solvers, not with the scaling code)."""
    from lmi.design.scaling import balancing_and_signal_scaling, balancing_scaling, scale_signals, scale_states

    plant = generalized(rng, 5, 4, 2, 1, scale=1.1, D11=True)
    plant = DiscretePeriodicSystem(plant.A, plant.B * 1e-2, plant.C * 30.0, plant.D, ncon=1)  # tiny X, big P
    d, s, c = balancing_and_signal_scaling(plant)
    assert np.allclose(d, balancing_scaling(plant))
    scaled = scale_signals(scale_states(plant, d), s, c)
    ref, new = h2_state_feedback(plant), h2_state_feedback(scaled)
    assert np.allclose(new.controller["K"] / d[None, None, :], ref.controller["K"], rtol=1e-8, atol=1e-10)
    assert new.h2_closed_loop**2 == pytest.approx((c * s) ** 2 * ref.h2_closed_loop**2, rel=1e-9)
    Acl = scaled.A + scaled.B2 @ new.controller["K"]
    X = periodic_lyapunov_forward(Acl, scaled.B1 @ np.swapaxes(scaled.B1, 1, 2))
    idx = np.arange(4)
    assert np.mean(X[:, idx, idx]) == pytest.approx(1.0, rel=1e-4)  # scaling adds 1e-9 I to B1 B1^T
    assert np.mean(new.controller["P"][:, idx, idx]) == pytest.approx(1.0, rel=1e-6)

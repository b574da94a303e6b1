"""H2 state feedback with a control-variance bound (lmi.design.constrained), against Riccati.

Independent reference: for the bound on the mean-square control the constrained optimum
is the periodic Riccati design for the cost |z|^2 + lambda |u|^2 whose multiplier lambda
makes the bound active (convex problem, strong duality); lambda is found here by
bisection on Riccati designs (periodic.design.h2_feedback, no LMI), and the control variances are
recomputed from the closed-loop periodic Lyapunov equation.
"""

import numpy as np
import pytest

from lmi.design.constrained import control_covariance, control_variance_state_feedback
from lmi.errors import InfeasibleLMIError
from periodic import DiscretePeriodicSystem
from periodic.errors import InvalidArgumentError
from periodic.analysis.h2 import h2_norm
from periodic.design.h2_feedback import h2_state_feedback


def plant(seed=0, N=4, n=3, scale=1.1):
    rng = np.random.default_rng(seed)
    A = scale * rng.standard_normal((N, n, n)) / np.sqrt(n)
    B = np.concatenate([rng.standard_normal((N, n, 2)), rng.standard_normal((N, n, 1))], axis=2)
    C = np.concatenate([rng.standard_normal((N, 2, n)), np.zeros((N, 1, n))], axis=1)
    D = np.zeros((N, 3, 3))
    D[:, 2, 2] = 0.3
    return DiscretePeriodicSystem(A, B, C, D, ncon=1)


def mean_variance(p, K):
    return float(np.mean(np.trace(control_covariance(p, K), axis1=1, axis2=2)))


def weighted(p, lam):
    """The plant with z extended by sqrt(lam) u (same state, same disturbances)."""
    N, n, m, nw = p.period, p.n_states, p.ncon, p.n_disturbances
    C = np.concatenate([p.C1, np.zeros((N, m, n))], axis=1)
    D = np.concatenate([p.D[:, : p.n_performance, :], np.zeros((N, m, nw + m))], axis=1)
    D[:, p.n_performance:, nw:] = np.sqrt(lam) * np.eye(m)
    return DiscretePeriodicSystem(p.A, p.B, C, D, ncon=m)


def test_loose_bound_gives_the_unconstrained_optimum():
    p = plant()
    ref = h2_state_feedback(p)
    v = mean_variance(p, ref.controller["K"])
    r = control_variance_state_feedback(p, 10 * v)
    assert r.h2_closed_loop == pytest.approx(ref.h2_closed_loop, rel=1e-6)
    assert not r.details["control_variance"]["active"]


def lagrangian_h2(p, bound):
    """H2 of the Riccati design for |z|^2 + lambda |u|^2 with the bound active (bisection)."""
    lo, hi = 0.0, 1e-6
    while mean_variance(p, h2_state_feedback(weighted(p, hi)).controller["K"]) > bound:
        hi *= 4
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if mean_variance(p, h2_state_feedback(weighted(p, mid)).controller["K"]) > bound:
            lo = mid
        else:
            hi = mid
    K = h2_state_feedback(weighted(p, hi)).controller["K"]
    return float(h2_norm(DiscretePeriodicSystem(p.A + p.B2 @ K, p.B1, p.C1 + p.D12 @ K, p.D11)))


def test_rotor_blade_sampled_data_bound_equals_the_lagrangian_design():
    """The rotor blade at N = 16 (variance ~1e3 per unit noise, covariance ~1e-3): before the
    control channel was scaled to a unit bound, Clarabel stopped "solved" at a gain 1.8 %
    worse than this optimum, with the bound not active."""
    from lmi.design.sampled_data import sampled_data_plant
    from plants import rotor_blade

    p = sampled_data_plant(rotor_blade.system(), 16)
    bound = 0.5 * mean_variance(p, h2_state_feedback(p).controller["K"])
    r = control_variance_state_feedback(p, bound)
    assert mean_variance(p, r.controller["K"]) == pytest.approx(bound, rel=1e-5)
    assert r.h2_closed_loop == pytest.approx(lagrangian_h2(p, bound), rel=1e-5)


def test_active_mean_bound_equals_the_lagrangian_riccati_design():
    p = plant()
    v0 = mean_variance(p, h2_state_feedback(p).controller["K"])
    bound = 0.5 * v0
    r = control_variance_state_feedback(p, bound)
    K = r.controller["K"]
    assert mean_variance(p, K) == pytest.approx(bound, rel=1e-5)  # active, certified here
    assert r.details["control_variance"]["active"]
    assert r.h2_closed_loop == pytest.approx(lagrangian_h2(p, bound), rel=1e-5)
    assert r.h2_closed_loop > h2_state_feedback(p).h2_closed_loop


def test_per_step_bound_holds_at_every_step():
    p = plant(seed=1)
    per = np.trace(control_covariance(p, h2_state_feedback(p).controller["K"]), axis1=1, axis2=2)
    bound = 0.7 * float(np.max(per))
    r = control_variance_state_feedback(p, bound, per_step=True)
    got = np.trace(control_covariance(p, r.controller["K"]), axis1=1, axis2=2)
    assert np.all(got <= bound * (1 + 1e-5))


def test_an_unreachable_bound_is_infeasible_and_bad_bounds_are_named():
    p = plant(scale=2.5)  # open-loop unstable: stabilization needs control effort
    with pytest.raises(InfeasibleLMIError, match="control variance"):
        control_variance_state_feedback(p, 1e-8)
    for bad in (0.0, -1.0, float("nan"), True, "1"):
        with pytest.raises(InvalidArgumentError, match="max_control_variance"):
            control_variance_state_feedback(p, bad)

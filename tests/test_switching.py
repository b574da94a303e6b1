"""Switching (piecewise-defined) coefficients: breakpoints, aligned factors, adaptive refinement.

Closed form: the Meissner equation x'' + (a - 2q psi(t)) x = 0 has A(t) constant on
[0, s) and [s, T), so its monodromy is expm(A2 (T - s)) @ expm(A1 s) (scipy.linalg.expm,
independent of the Magnus code).  The switch s = 1.0 or pi/3 is not a point of any
uniform grid of the period pi.
"""

import numpy as np
import pytest
import scipy.linalg as sla

from conftest import assert_same_spectrum
import periodic
from periodic import ContinuousPeriodicSystem, ConvergenceError, zoh_discretize
from periodic.analysis.floquet import floquet
from periodic.linalg.monodromy import factor_grid
from periodic.linalg.transition import locate_jumps, transition_factors
from periodic.transforms.closed_loop import state_feedback_loop
from plants import BUILTIN, meissner

T = np.pi


def _closed_form(a, q, s, damping=0.0):
    A1, A2 = meissner.piece_matrices(a, q, damping)
    return sla.expm(A2 * (T - s)) @ sla.expm(A1 * s)


def _undeclared(a, q, s, damping=0.0):
    """The same plant's A(t) with no breakpoints declared."""
    return ContinuousPeriodicSystem(meissner.system(a, q, damping, s).A, period=T)


@pytest.mark.parametrize("s", [1.0, np.pi / 3])
@pytest.mark.parametrize("a, q", [(2.0, 0.5), (1.0, 0.3), (5.0, 1.5)])
def test_meissner_multipliers_match_the_closed_form(a, q, s):
    expected = np.linalg.eigvals(_closed_form(a, q, s))
    declared = floquet(meissner.system(a=a, q=q, switch=s))  # (a) breakpoints declared
    undeclared = floquet(_undeclared(a, q, s))  # (b) none declared: located and refined
    for r in (declared, undeclared):
        assert_same_spectrum(r.multipliers, expected, rtol=0, atol=1e-10)
        assert r.liouville_error < 1e-12
    assert declared.factors > 32  # the switch is a factor boundary
    assert undeclared.details["located_jumps"] == pytest.approx([s], abs=1e-13)


@pytest.mark.parametrize("s", [1.0, np.pi / 3, 0.123, 2.9])
def test_bisection_alone_resolves_an_undeclared_jump(s):
    """With the jump screening off, only the adaptive bisection of the unconverged
    sub-interval is left; it still reaches the closed form, refining only near the jump."""
    A = _undeclared(2.0, 0.5, s).A
    grid = np.linspace(0.0, T, 33)
    tf = transition_factors(A, grid, find_jumps=False)
    assert tf.factors.shape == (32, 2, 2)  # one factor per sub-interval of the caller's grid
    product = np.eye(2)
    for f in tf.factors:
        product = f @ product
    np.testing.assert_allclose(product, _closed_form(2.0, 0.5, s), rtol=0, atol=1e-11)
    refined = np.setdiff1d(tf.refined_grid, grid)
    assert refined.size > 10 and np.all(np.abs(refined - s) < T / 32)  # bisection points near s only


def test_locate_jumps_to_rounding_level():
    A = _undeclared(2.0, 0.5, 1.0).A
    t = np.linspace(-0.1, T + 0.1, 131)  # the switches at 0 (= T - T), at 1.0 and back at T
    np.testing.assert_allclose(locate_jumps(A, t), [0.0, 1.0, T], atol=8 * np.finfo(float).eps * T)
    smooth = periodic.ContinuousPeriodicSystem(lambda t: np.cos(np.asarray(t))[..., None, None] * np.eye(1), period=2 * np.pi)
    assert locate_jumps(smooth.A, np.linspace(0, 7, 200)).size == 0


def test_smooth_problems_are_not_refined():
    from plants import mathieu

    A = mathieu.system(a=2.0, q=1.5, damping=0.1).A
    grid = np.linspace(0.0, T, 9)
    tf = transition_factors(A, grid)
    assert tf.pieces == 8 and np.array_equal(tf.refined_grid, grid) and tf.jumps.size == 0


def test_factor_grid_contains_every_breakpoint():
    grid = factor_grid(T, 32, (0.0, 1.0, np.pi / 3))
    assert 1.0 in grid and np.pi / 3 in grid and grid[0] == 0.0 and grid[-1] == T
    assert grid.size == 32 + 1 + 2
    assert np.all(np.diff(grid) > 0)
    # a breakpoint on (or within 1e-6 of a spacing from) a uniform point replaces it: no slivers
    near = factor_grid(1.0, 4, (0.25 + 1e-9,))
    assert near.size == 5 and near[1] == 0.25 + 1e-9


def test_meissner_plant_is_registered_and_carries_its_breakpoints():
    plant = BUILTIN["meissner"](a=2.0, q=0.5)
    assert plant.breakpoints == (0.0, np.pi / 3)
    assert plant.ncon == 1 and plant.n_states == 2
    assert plant.performance_channel().breakpoints == plant.breakpoints
    r = floquet(plant)
    assert r.stability == "marginal"  # undamped, inside a stable region
    assert floquet(meissner.system(a=2.0, q=0.5, damping=0.2)).stability == "asymptotic"
    with pytest.raises(periodic.InvalidArgumentError, match="switch"):
        meissner.system(switch=4.0)


def test_zoh_discretization_with_a_switch_inside_a_sampling_interval():
    """N = 7 samples: the switch s = 1.0 falls inside [2T/7, 3T/7); the discrete monodromy
    still equals the closed form (declared, or located)."""
    for system in (meissner.system(a=2.0, q=0.5, switch=1.0), _undeclared(2.0, 0.5, 1.0)):
        disc = zoh_discretize(system, 7)
        product = np.eye(2)
        for Ak in disc.A:
            product = Ak @ product
        np.testing.assert_allclose(product, _closed_form(2.0, 0.5, 1.0), rtol=0, atol=1e-11)


def test_closed_loop_keeps_the_breakpoints_and_the_riccati_design_works():
    from periodic.equations.continuous_riccati import continuous_periodic_riccati

    plant = meissner.system(a=2.0, q=0.5, damping=0.0)
    sol = continuous_periodic_riccati(plant)
    closed = state_feedback_loop(plant, sol.gain)
    assert closed.breakpoints == plant.breakpoints
    B1 = plant.blocks()["B1"]
    t = sol.grid[:-1]
    J = np.sqrt(sol.period_mean(np.einsum("kji,kjl,kli->k", B1(t), sol.X[:-1], B1(t))))
    h = periodic.h2_norm(closed, gramian="both")
    assert h.controllability == pytest.approx(J, rel=1e-10)  # cost = closed-loop H2 (certificate)
    assert sol.residual < 1e-9 and sol.closed_loop_spectral_radius < 1
    assert np.isin(plant.breakpoints, sol.grid).all()


def test_sampled_meissner_lmi_equals_riccati_and_converges_to_the_continuous_optimum():
    import lmi
    from periodic.equations.continuous_riccati import continuous_periodic_riccati

    plant = meissner.system(a=2.0, q=0.5, damping=0.0)
    sol = continuous_periodic_riccati(plant)
    B1 = plant.blocks()["B1"]
    t = sol.grid[:-1]
    J = float(np.sqrt(sol.period_mean(np.einsum("kji,kjl,kli->k", B1(t), sol.X[:-1], B1(t)))))
    coarse = periodic.h2_state_feedback(lmi.sampled_data_plant(plant, 28))
    fine = periodic.h2_state_feedback(lmi.sampled_data_plant(plant, 112))
    assert J < fine.objective < coarse.objective  # ZOH optima decrease towards the continuous one
    assert fine.objective - J < 0.3 * (coarse.objective - J)
    design = lmi.lmi_state_feedback(lmi.sampled_data_plant(plant, 28))
    assert design.certificate.h2 == pytest.approx(coarse.objective, rel=1e-7)


def test_an_unresolvable_window_is_named():
    def nan_inside(t):
        t = np.asarray(t, dtype=float)
        out = np.zeros(t.shape + (2, 2))
        out[..., 0, 1] = 1.0
        out[..., 1, 0] = np.where((t > 1.0) & (t < 1.1), np.nan, -2.0)
        return out

    grid = np.linspace(0.0, T, 9)
    with pytest.raises(ConvergenceError, match=r"not finite .* window \[t_a, t_b\] = \[0\.78539816339\d*, 1\.1780972451\d*\]"):
        transition_factors(nan_inside, grid)
    A = meissner.system().A
    with pytest.raises(ConvergenceError, match=r"max_total_steps=10 .*window \[t_a, t_b\] = \["):
        transition_factors(A, grid, max_total_steps=10)
    with pytest.raises(ConvergenceError, match=r"\[t_a, t_b\] = \[0\.98174770\d*, 1\.030835\d*\]: after 3 bisections"):
        transition_factors(_undeclared(2.0, 0.5, 1.0).A, grid, find_jumps=False, max_depth=3)

"""Continuous periodic Riccati differential equation: closed forms and certificates."""

import numpy as np
import pytest
import scipy.linalg as sla

from conftest import rotating_lti
from periodic import ContinuousPeriodicSystem, InvalidArgumentError, NotStabilizingError
from periodic.equations.continuous_riccati import TrigonometricInterpolant, continuous_periodic_riccati
from periodic.design.h2_feedback import h2_state_feedback


def _plant(A, B2, Cz, r=1.0, B1=None, period=1.0):
    """Generalized plant z = [Cz x; sqrt(r) u]."""
    A = A if callable(A) else np.asarray(A)
    n = (A(0.0) if callable(A) else A).shape[0]
    m = B2(0.0).shape[1] if callable(B2) else np.asarray(B2).shape[1]
    B1 = np.eye(n) if B1 is None else B1
    pz = np.asarray(Cz).shape[0]

    def Bf(t):
        b2 = B2(t) if callable(B2) else np.broadcast_to(B2, np.shape(t) + np.shape(B2))
        b1 = B1(t) if callable(B1) else np.broadcast_to(B1, np.shape(t) + np.shape(B1))
        return np.concatenate([b1, b2], axis=-1)

    C = np.vstack([Cz, np.zeros((m, n))])
    D = np.hstack([np.zeros((pz + m, n)), np.vstack([np.zeros((pz, m)), np.sqrt(r) * np.eye(m)])])
    return ContinuousPeriodicSystem(A, Bf, C, D, period=period, ncon=m)


def test_lti_plant_gives_the_care_solution(rng):
    A = rng.standard_normal((3, 3)) + 0.5 * np.eye(3)  # open loop unstable
    B = rng.standard_normal((3, 1))
    Cz = rng.standard_normal((2, 3))
    sol = continuous_periodic_riccati(_plant(A, B, Cz, r=0.5))
    X = sla.solve_continuous_are(A, B, Cz.T @ Cz, 0.5 * np.eye(1))
    for Xt in sol.X[::16]:
        np.testing.assert_allclose(Xt, X, rtol=1e-9, atol=1e-10 * np.abs(X).max())
    assert sol.closed_loop_spectral_radius < 1 and sol.residual < 1e-9


def test_rotating_frame_solution_is_the_rotated_care_solution(rng):
    """x = P(t) eta: X(t) = P(t) X0 P(t)^T with X0 the CARE solution in eta (closed form)."""
    A0 = rng.standard_normal((2, 2))
    B0 = rng.standard_normal((2, 1))
    base = rotating_lti(A0, B0, np.eye(2), 1.0, freqs=(1,))
    # weights z = [x; u]: rotation-invariant because P is orthogonal
    plant = _plant(base.A, base.B, np.eye(2), r=1.0)
    sol = continuous_periodic_riccati(plant)
    X0 = sla.solve_continuous_are(A0, B0, np.eye(2), np.eye(1))
    for t, Xt in zip(sol.grid[::16], sol.X[::16]):
        c, s = np.cos(2 * np.pi * t), np.sin(2 * np.pi * t)
        P = np.array([[c, -s], [s, c]])
        np.testing.assert_allclose(Xt, P @ X0 @ P.T, rtol=1e-9, atol=1e-11)


def test_trigonometric_interpolant_is_exact_for_band_limited_data():
    t = np.linspace(0, 2.0, 16, endpoint=False)
    f = lambda s: np.stack([np.cos(np.pi * s) + 0.5 * np.sin(3 * np.pi * s), 2 + 0 * s], -1)[..., None]
    interp = TrigonometricInterpolant(f(t), 2.0)
    s = np.array([0.123, 1.777])
    np.testing.assert_allclose(interp(s), f(s), atol=1e-13)
    df = np.stack([-np.pi * np.sin(np.pi * s) + 1.5 * np.pi * np.cos(3 * np.pi * s), 0 * s], -1)[..., None]
    np.testing.assert_allclose(interp.derivative(s), df, atol=1e-12)


def test_mathieu_unstable_open_loop_is_stabilized_and_certified():
    from plants import mathieu

    plant = mathieu.system(a=1.0, q=0.3, damping=0.0)  # inside the first tongue: unstable
    res = h2_state_feedback(plant)
    assert res.certificate.stable
    assert res.certificate.objective_gap < 1e-8  # Riccati cost == closed-loop Lyapunov H2
    assert res.h2_open_loop == np.inf


def test_not_stabilizable_raises():
    # an unstable mode the control cannot reach
    A = np.diag([1.0, -1.0])
    B = np.array([[0.0], [1.0]])
    with pytest.raises(NotStabilizingError):
        continuous_periodic_riccati(_plant(A, B, np.eye(2)))


def test_singular_control_weight_is_rejected():
    A = -np.eye(2)
    plant = ContinuousPeriodicSystem(A, np.hstack([np.eye(2), np.ones((2, 1))]), np.eye(2), period=1.0, ncon=1)
    with pytest.raises(InvalidArgumentError) as info:
        continuous_periodic_riccati(plant)
    assert info.value.argument == "D12"


def test_rotor_blade_design_reproduces_seed_002():
    """Camino & Santos 2018 prints 15.5883; the certificate (closed-loop Lyapunov) must equal the Riccati cost."""
    from plants import rotor_blade

    res = h2_state_feedback(rotor_blade.system())
    assert res.certificate.objective_gap < 1e-9
    assert res.h2_closed_loop == pytest.approx(rotor_blade.PUBLISHED["h2_closed_loop"], rel=2e-4)
    assert res.certificate.stable


def test_stiff_rotor_blade_design_is_certified():
    """alpha = 0.05: Hamiltonian multipliers up to e^+-184; the Riccati cost must still equal
    the closed-loop Lyapunov H2 norm (independent computation)."""
    from plants import rotor_blade

    res = h2_state_feedback(rotor_blade.system(alpha=0.05))
    assert res.certificate.stable
    assert res.certificate.objective_gap < 1e-8


def test_prde_gain_is_optimal_among_nearby_periodic_gains():
    """A genuinely periodic plant: perturbing K(t) raises the closed-loop H2 norm, and to
    second order (stationarity), judged by independent closed-loop Lyapunov computations."""
    from plants import mathieu
    from periodic.transforms.closed_loop import state_feedback_loop
    from periodic.analysis.h2 import continuous_h2_norm

    plant = mathieu.system(a=1.0, q=0.3, damping=0.05)
    res = h2_state_feedback(plant)
    K = res.controller["K"]
    t = np.arange(K.shape[0]) / K.shape[0]
    direction = np.zeros_like(K)
    direction[:, 0, 0] = np.cos(2 * np.pi * t)
    direction[:, 0, 1] = 0.5 + np.sin(4 * np.pi * t)

    def h2_with(eps):
        gain = TrigonometricInterpolant(K + eps * direction, plant.period)
        return continuous_h2_norm(state_feedback_loop(plant, gain))

    base = h2_with(0.0)
    assert base == pytest.approx(res.h2_closed_loop, rel=1e-9)
    d1, d2 = h2_with(1e-2) - base, h2_with(2e-2) - base
    assert d1 > 0 and d2 > 0
    assert d2 / d1 == pytest.approx(4.0, rel=0.1)  # quadratic growth: the gradient vanishes

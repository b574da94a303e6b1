"""Continuous periodic Lyapunov equations and the H2 norm (mean convention)."""

import numpy as np
import pytest
import scipy.linalg as sla

from conftest import rotating_lti
from periodic import ContinuousPeriodicSystem
from periodic.analysis.h2 import continuous_h2_norm
from periodic.equations.continuous_lyapunov import continuous_periodic_lyapunov


def _lti_h2(A0, B0, C0):
    L = sla.solve_continuous_lyapunov(A0, -B0 @ B0.T)
    return np.sqrt(np.trace(C0 @ L @ C0.T))


def test_rotating_lti_has_the_lti_h2_norm(rng):
    """H2 is invariant under the periodic Lyapunov transformation (closed form: LTI H2)."""
    A0 = rng.standard_normal((4, 4)) - 2.5 * np.eye(4)
    B0 = rng.standard_normal((4, 2))
    C0 = rng.standard_normal((3, 4))
    sys = rotating_lti(A0, B0, C0, 2.0)
    r = continuous_h2_norm(sys, gramian="both")
    expected = _lti_h2(A0, B0, C0)
    assert r.controllability == pytest.approx(expected, rel=1e-10)
    assert r.observability == pytest.approx(expected, rel=1e-10)


def test_gramians_agree_on_a_genuinely_periodic_system():
    from plants import mathieu

    sys = mathieu.system(a=1.3, q=0.5, damping=0.4).performance_channel()
    r = continuous_h2_norm(sys, gramian="both")
    # the two gramians are solved independently (forward vs reverse equation)
    assert r.relative_gap < 1e-11
    assert np.isfinite(r.value)


def test_periodic_lyapunov_solution_is_the_lti_solution_in_rotating_frame(rng):
    """L_c(t) = P(t) L0 P(t)^T with L0 the LTI controllability gramian (closed form)."""
    A0 = rng.standard_normal((2, 2)) - 2.0 * np.eye(2)
    B0 = rng.standard_normal((2, 1))
    sys = rotating_lti(A0, B0, np.eye(2), 1.0, freqs=(1,))
    grid, X = continuous_periodic_lyapunov(sys.A, lambda t: sys.B(t) @ np.swapaxes(sys.B(t), -1, -2), period=1.0)
    L0 = sla.solve_continuous_lyapunov(A0, -B0 @ B0.T)
    w = 2 * np.pi
    for t, Xt in zip(grid[::8], X[::8]):
        c, s = np.cos(w * t), np.sin(w * t)
        P = np.array([[c, -s], [s, c]])
        np.testing.assert_allclose(Xt, P @ L0 @ P.T, rtol=1e-10, atol=1e-12)


def test_unstable_or_feedthrough_gives_inf():
    from plants import mathieu

    unstable = mathieu.system(a=1.0, q=0.2, damping=0.0).performance_channel()
    assert continuous_h2_norm(unstable) == np.inf
    feed = ContinuousPeriodicSystem(-np.eye(1), np.eye(1), np.eye(1), np.eye(1), period=1.0)
    assert continuous_h2_norm(feed) == np.inf


def test_rotor_blade_open_loop_h2_converged():
    """Camino & Santos 2018 prints 39.5693; we require agreement between two integration settings."""
    from plants import rotor_blade

    ch = rotor_blade.system().performance_channel()
    a = continuous_h2_norm(ch, gramian="both", intervals=32, rtol=1e-10)
    b = continuous_h2_norm(ch, gramian="both", intervals=64, rtol=1e-12)
    assert a.controllability == pytest.approx(b.controllability, rel=1e-9)
    assert b.controllability == pytest.approx(b.observability, rel=1e-10)
    assert b.controllability == pytest.approx(rotor_blade.PUBLISHED["h2_open_loop"], rel=2e-3)


# -- marginal systems: the norm is infinite, never an error, and the reason is stated ------------


@pytest.mark.parametrize("a, q", [(2.0, 0.2), (1.0, 0.0), (0.5, 0.1)])
def test_marginal_system_has_infinite_h2_without_error(a, q):
    from periodic.analysis.h2 import h2_norm, h2_undefined_reason
    from plants import mathieu

    channel = mathieu.system(a=a, q=q, damping=0.0).performance_channel()
    assert continuous_h2_norm(channel) == np.inf
    both = continuous_h2_norm(channel, gramian="both")
    assert both.controllability == both.observability == np.inf
    assert h2_norm(channel) == np.inf
    reason = h2_undefined_reason(channel)
    assert reason.startswith("not asymptotically stable: 2 multiplier(s) on the unit circle (|mu| = 1 within 1.0e-09")


def test_h2_undefined_reasons():
    from periodic import DiscretePeriodicSystem
    from periodic.analysis.floquet import floquet
    from periodic.analysis.h2 import h2_norm, h2_undefined_reason
    from plants import mathieu

    plant = mathieu.system(a=1.0, q=0.2, damping=0.0)  # inside the first tongue
    fl = floquet(plant)
    assert h2_undefined_reason(plant.performance_channel(), fl).startswith("unstable (spectral radius 1.367")
    damped = mathieu.system(a=2.0, q=0.2, damping=0.1).performance_channel()
    assert h2_undefined_reason(damped) is None and np.isfinite(continuous_h2_norm(damped))
    feed = ContinuousPeriodicSystem(-np.eye(1), np.eye(1), np.eye(1), np.eye(1), period=1.0)
    assert h2_undefined_reason(feed) == "continuous feedthrough D(t) != 0 (white noise through it has infinite variance)"
    both = ContinuousPeriodicSystem(np.zeros((1, 1)), np.eye(1), np.eye(1), np.eye(1), period=1.0)
    assert h2_undefined_reason(both).count("; ") == 1  # marginal and feedthrough
    jordan = DiscretePeriodicSystem(np.array([[[1.0, 1.0], [0.0, 1.0]]]), np.ones((1, 2, 1)), np.eye(2)[None])
    assert h2_norm(jordan) == np.inf
    assert "Jordan block" in h2_undefined_reason(jordan)
    identity = DiscretePeriodicSystem(np.broadcast_to(np.eye(2), (3, 2, 2)), np.ones((3, 2, 1)))
    assert h2_norm(identity, gramian="both").controllability == np.inf
    assert h2_undefined_reason(identity).startswith("not asymptotically stable")


def test_switched_scalar_h2_closed_form():
    """x' = a(t) x + b(t) w, z = c(t) x with piecewise-constant a, b, c (two pieces).

    On a piece L' = 2aL + b^2 has L(t) = (L_i + b^2/2a) e^{2a(t - t_i)} - b^2/2a; periodicity
    fixes L(0), and the integral of c^2 L is elementary (closed form, no integrator)."""
    T, s = 2.0, 0.7
    pieces = [(-1.0, 1.0, 2.0, s), (-3.0, 0.5, 1.0, T - s)]  # (a, b, c, duration)

    def coeff(k):
        def f(t):
            t = np.asarray(t, dtype=float)
            v = np.where(np.mod(t, T) < s, pieces[0][k], pieces[1][k])
            return v[..., None, None]
        return f

    # closed form
    def step(L, a, b, d):
        return (L + b * b / (2 * a)) * np.exp(2 * a * d) - b * b / (2 * a)

    g = 1.0
    c0 = 0.0
    for a, b, _, d in pieces:  # L(T) = g L(0) + c0
        c0 = step(c0, a, b, d)
        g *= np.exp(2 * a * d)
    L = c0 / (1.0 - g)
    integral = 0.0
    for a, b, c, d in pieces:
        k = L + b * b / (2 * a)
        integral += c * c * (k * np.expm1(2 * a * d) / (2 * a) - b * b / (2 * a) * d)
        L = step(L, a, b, d)
    expected = np.sqrt(integral / T)
    for breakpoints in ((0.0, s), None):  # declared, or located by the integrator
        sys = ContinuousPeriodicSystem(coeff(0), coeff(1), coeff(2), period=T, breakpoints=breakpoints)
        r = continuous_h2_norm(sys, gramian="both")
        assert r.controllability == pytest.approx(expected, rel=1e-11)
        assert r.observability == pytest.approx(expected, rel=1e-11)

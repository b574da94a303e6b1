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

"""Magnus-6 transition factors: order of accuracy and exactness (closed forms)."""

import numpy as np
import scipy.linalg as sla

from periodic.linalg.transition import magnus_factors, transition_factors


def _mathieu(t, a=2.0, q=1.5):
    t = np.asarray(t, dtype=float)
    out = np.zeros(t.shape + (2, 2))
    out[..., 0, 1] = 1.0
    out[..., 1, 0] = -(a + 2 * q * np.cos(2 * t))
    out[..., 1, 1] = -0.1
    return out


def test_constant_generator_is_exact(rng):
    F0 = rng.standard_normal((4, 4))
    f = magnus_factors(lambda t: np.broadcast_to(F0, np.shape(t) + (4, 4)), np.array([0.0, 0.5, 2.0]), 1)
    np.testing.assert_allclose(f[0], sla.expm(0.5 * F0), rtol=1e-13)
    np.testing.assert_allclose(f[1], sla.expm(1.5 * F0), rtol=1e-12)


def test_sixth_order_convergence():
    grid = np.array([0.0, np.pi])
    ref = magnus_factors(_mathieu, grid, 1024)[0]
    errs = [np.linalg.norm(magnus_factors(_mathieu, grid, s)[0] - ref) for s in (16, 32, 64)]
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert all(50 < r < 80 for r in ratios), ratios  # 2^6 = 64


def test_step_doubling_reaches_tolerance():
    grid = np.linspace(0.0, np.pi, 5)
    tf = transition_factors(_mathieu, grid, rtol=1e-12)
    ref = magnus_factors(_mathieu, grid, 2048)
    err = np.max(np.linalg.norm(tf.factors - ref, axis=(-2, -1)) / np.linalg.norm(ref, axis=(-2, -1)))
    assert err < 1e-11 and tf.error_estimate <= 1e-12


def test_block_triangular_structure_preserved(rng):
    F0 = rng.standard_normal((2, 2))

    def F(t):
        t = np.asarray(t, dtype=float)
        out = np.zeros(t.shape + (4, 4))
        out[..., :2, :2] = F0 * (1 + 0.3 * np.sin(t))[..., None, None]
        out[..., :2, 2:] = np.cos(t)[..., None, None]
        out[..., 2:, 2:] = -F0.T
        return out

    f = magnus_factors(F, np.array([0.0, 1.0]), 8)[0]
    assert np.all(f[2:, :2] == 0.0)


def test_batched_expm_matches_scipy(rng):
    from periodic.linalg.expm import expm_batched

    X = rng.standard_normal((50, 6, 6)) * np.logspace(-3, 2, 50)[:, None, None]
    E = expm_batched(X)
    for k in range(50):
        ref = sla.expm(X[k])
        np.testing.assert_allclose(E[k], ref, rtol=1e-12 * max(1.0, np.linalg.cond(ref)), atol=1e-14 * np.abs(ref).max())


def _switching(t, s=0.8, T=2.0):
    t = np.asarray(t, dtype=float)
    out = np.zeros(t.shape + (2, 2))
    out[..., 0, 1] = 1.0
    out[..., 1, 0] = np.where(np.mod(t, T) < s, -1.0, -4.0)
    return out


def _switching_closed_form(t0, t1, s=0.8, T=2.0):
    """Product of exact exponentials over the constant pieces of [t0, t1]."""
    A1, A2 = _switching(0.0, s, T), _switching(s + 0.1, s, T)
    cuts = [t0]
    k = np.floor(t0 / T)
    while True:
        for c in (k * T + s, (k + 1) * T):
            if t0 < c < t1:
                cuts.append(c)
        if (k + 1) * T >= t1:
            break
        k += 1
    cuts.append(t1)
    P = np.eye(2)
    for a, b in zip(cuts[:-1], cuts[1:]):
        P = sla.expm((A1 if np.mod(0.5 * (a + b), T) < s else A2) * (b - a)) @ P
    return P


def test_declared_breakpoints_repeat_with_the_period():
    """A grid over two periods with the switching times declared once (with the period)."""
    grid = np.linspace(0.3, 4.3, 6)  # intervals of length 0.8; switches at 0.8, 2, 2.8, 4
    tf = transition_factors(_switching, grid, breakpoints=[0.8, 0.0], period=2.0, find_jumps=False)
    assert tf.factors.shape == (5, 2, 2)
    assert set(np.round([0.8, 2.0, 2.8, 4.0], 12)) <= set(np.round(tf.refined_grid, 12))
    for i in range(5):
        np.testing.assert_allclose(tf.factors[i], _switching_closed_form(grid[i], grid[i + 1]), rtol=0, atol=1e-13)
    assert tf.steps == 4  # constant pieces: exact at the first comparison


def test_error_estimates_are_reported_per_interval():
    grid = np.linspace(0.0, np.pi, 5)
    tf = transition_factors(_mathieu, grid, rtol=1e-12)
    assert tf.interval_errors.shape == (4,) and np.max(tf.interval_errors) == tf.error_estimate
    assert tf.pieces == 4


def test_rounding_floor_is_reported_with_its_window():
    import pytest

    from periodic.errors import ConvergenceError

    with pytest.raises(ConvergenceError, match=r"stagnate .*window \[t_a, t_b\] = \[\d"):
        transition_factors(_mathieu, np.linspace(0.0, np.pi, 9), rtol=1e-17)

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

"""ZOH discretization and sampled noise covariance against closed forms."""

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.signal import cont2discrete

from conftest import assert_same_spectrum
from periodic import ContinuousPeriodicSystem, InvalidArgumentError
from periodic.transforms.discretize import sampled_noise_covariance, zoh_discretize
from periodic.analysis.floquet import floquet


def test_lti_zoh_matches_scipy(rng):
    A = rng.standard_normal((3, 3)) - np.eye(3)
    B = rng.standard_normal((3, 2))
    C = rng.standard_normal((1, 3))
    D = rng.standard_normal((1, 2))
    d = zoh_discretize(ContinuousPeriodicSystem(A, B, C, D, period=1.0), 5)
    Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, C, D), 0.2, method="zoh")
    for k in range(5):
        np.testing.assert_allclose(d.A[k], Ad, rtol=1e-12)
        np.testing.assert_allclose(d.B[k], Bd, rtol=1e-11, atol=1e-14)
        np.testing.assert_allclose(d.C[k], Cd)
        np.testing.assert_allclose(d.D[k], Dd)


def test_periodic_zoh_keeps_the_multipliers():
    """The discretized monodromy is the continuous one: same multipliers (independent paths)."""
    from plants import mathieu

    c = mathieu.system(a=1.3, q=0.6, damping=0.2)
    d = zoh_discretize(c, 16)
    assert d.period == 16 and d.ncon == c.ncon
    assert_same_spectrum(floquet(d).multipliers, floquet(c).multipliers, rtol=1e-10)


def test_noise_covariance_lti_van_loan(rng):
    A = rng.standard_normal((2, 2)) - np.eye(2)
    B = rng.standard_normal((2, 1))
    W = np.array([[2.5]])
    h = 0.25
    Q = sampled_noise_covariance(ContinuousPeriodicSystem(A, B, period=1.0), 4, W, inputs=slice(0, 1))
    # Van Loan (1978): expm([[-A, B W B'], [0, A']] h) = [[., G], [0, F']], Q = F G... closed form
    M = sla.expm(np.block([[-A, B @ W @ B.T], [np.zeros((2, 2)), A.T]]) * h)
    F = M[2:, 2:].T
    expected = F @ M[:2, 2:]
    for k in range(4):
        np.testing.assert_allclose(Q[k], expected, rtol=1e-11)


def test_bad_arguments():
    c = ContinuousPeriodicSystem(-np.eye(1), np.eye(1), period=1.0)
    with pytest.raises(InvalidArgumentError) as info:
        zoh_discretize(c, 0)
    assert info.value.argument == "steps"
    with pytest.raises(InvalidArgumentError) as info:
        sampled_noise_covariance(c, 4, -np.eye(1), inputs=slice(0, 1))
    assert info.value.argument == "intensity"

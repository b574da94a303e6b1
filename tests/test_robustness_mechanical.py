"""The batched mass/damping-scaling path against independent computations.

References:
* the closed-loop generator built the ordinary way (``rotor_blade.system(alpha, beta)``,
  i.e. ``MechanicalSystem.to_state_space``, closed by ``state_feedback_loop``);
* scipy ``solve_ivp`` DOP853 at rtol = atol = 1e-12 of dPhi/dt = A_cl(t) Phi over one
  period, ``numpy.linalg.eigvals`` of the monodromy (an explicit Runge--Kutta method
  with its own error control: independent of the Magnus integrator);
* :func:`periodic.analysis.floquet.floquet` (the per-point path: Magnus factors to rtol 1e-12
  and periodic Schur);
* the certificate of the nominal design (closed-loop spectral radius).
"""

import numpy as np
import pytest

from plants import rotor_blade
from robustness.mechanical import ScaledMechanicalLoop
from test_robustness_support import closed_loop_monodromy_dop853, nominal_gain


@pytest.fixture(scope="module")
def loop():
    return ScaledMechanicalLoop(rotor_blade.mechanical_model(), nominal_gain())


def test_generator_is_the_scaled_closed_loop(loop, rng):
    gain = nominal_gain()
    t = rng.uniform(0.0, rotor_blade.PERIOD, 7)
    for alpha, beta in [(1.0, 1.0), (0.01, 3.0), (40.0, 0.0), (2.5, 15.0)]:
        direct = gain.closed_loop(rotor_blade.system(alpha, beta)).A(t)
        np.testing.assert_allclose(loop.generator(t, alpha, beta), direct, rtol=1e-12, atol=1e-9 * np.abs(direct).max())


def test_gamma_against_dop853(loop):
    """Two points around the unstable band (alpha ~ 40): relative agreement 1e-8 (seen: ~1e-11)."""
    points = [(40.0, 0.0), (45.0, 10.0)]
    res = loop.spectra([p[0] for p in points], [p[1] for p in points])
    assert np.all(res.converged)
    for (alpha, beta), gamma in zip(points, res.spectral_radius):
        ref = np.max(np.abs(np.linalg.eigvals(closed_loop_monodromy_dop853(alpha, beta, nominal_gain()))))
        assert gamma == pytest.approx(ref, rel=1e-8)
    assert res.spectral_radius[0] > 1.0  # alpha = 40 at zero damping is unstable (Camino & Santos 2018, Fig. 5)


def test_multipliers_and_nominal_against_periodic_floquet(loop):
    from periodic.analysis.floquet import floquet

    res = loop.spectra([1.0, 0.5], [1.0, 2.0])
    gain = nominal_gain()
    for i, (alpha, beta) in enumerate([(1.0, 1.0), (0.5, 2.0)]):
        fl = floquet(gain.closed_loop(rotor_blade.system(alpha, beta)))
        assert res.spectral_radius[i] == pytest.approx(fl.spectral_radius, rel=1e-9)
        # the leading multipliers (within 1e-3 of gamma) agree as a set
        ours = np.exp(res.log_multipliers[i])
        ref = fl.multipliers
        big = ref[np.abs(ref) > 1e-3 * fl.spectral_radius]
        for mu in big:
            assert np.min(np.abs(ours - mu)) < 1e-8 * fl.spectral_radius
    # the nominal loop is the certified design: gamma = 0.72083416410...
    assert res.spectral_radius[0] == pytest.approx(0.7208341641041893, rel=1e-9)


def test_stiff_points_get_more_steps_and_small_gamma(loop):
    res = loop.spectra([1e-3, 1.0, 70.0], [0.0, 0.0, 0.0])
    assert np.all(res.converged)
    assert res.steps[0] > res.steps[1] >= res.steps[2]
    # alpha = 1e-3: the velocity feedback divided by alpha damps every mode (Camino & Santos 2018: stable for small alpha)
    assert res.spectral_radius[0] < 1e-15
    assert np.all(res.error_estimate <= 1e-10 * res.spectral_radius)  # relative, even at gamma ~ 1e-21
    fast = ScaledMechanicalLoop(rotor_blade.mechanical_model(), nominal_gain(), atol=1e-14).spectra([1e-3], [0.0])
    assert fast.steps[0] < res.steps[0] and abs(fast.spectral_radius[0] - res.spectral_radius[0]) <= 1e-14


def test_batch_composition_does_not_change_results(loop):
    """A point's result depends only on the point (needed for identical resumed sweeps)."""
    a = loop.spectra([2.0, 30.0, 0.2], [1.0, 4.0, 9.0])
    b = loop.spectra([30.0], [4.0])
    assert a.spectral_radius[1] == b.spectral_radius[0]
    np.testing.assert_array_equal(a.log_multipliers[1], b.log_multipliers[0])


def test_taylor_exponential_against_scipy(rng):
    """The step exponential of the batched path, from small to stiff norms (scipy.linalg.expm reference)."""
    from scipy.linalg import expm

    from robustness.mechanical import _expm_taylor

    mats = [s * rng.standard_normal((12, 12)) / 12 for s in (1e-3, 0.3, 1.0, 4.0, 40.0)]
    mats.append(np.diag(-np.logspace(-2, 2.5, 12)) + 0.1 * rng.standard_normal((12, 12)))  # stiff, decaying
    got = _expm_taylor(np.array(mats))
    for A, E in zip(mats, got):
        ref = expm(A)
        assert np.linalg.norm(E - ref) <= 1e-13 * np.linalg.norm(ref) * max(1.0, np.abs(A).sum(axis=0).max())

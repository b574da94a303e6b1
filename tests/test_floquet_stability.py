"""Stability classification (asymptotic / marginal / unstable) and the enforced Liouville check.

Closed forms and independent references: the harmonic oscillator (monodromy -I), the
discrete Jordan block [[1, 1], [0, 1]], the Mathieu transition curves from
``scipy.special.mathieu_a`` / ``mathieu_b`` (Jordan blocks at +-1), and the monodromy trace
of the undamped Mathieu equation from an independent DOP853 integration.
"""

import math

import numpy as np
import pytest
import scipy.special as sp
from scipy.integrate import solve_ivp

from periodic import DiscretePeriodicSystem, SelfCheckError
from periodic.analysis import floquet as floquet_module
from periodic.analysis.floquet import STABILITY_CLASSES, floquet, stability_classification
from plants import mathieu

#: Points of the stable region of the undamped Mathieu equation (Ince--Strutt chart).
STABLE_POINTS = [(2.0, 0.2), (0.5, 0.1), (3.0, 0.5), (5.0, 1.0)]


def _dop853_monodromy(system):
    """Phi(T, 0) by scipy's DOP853 at rtol = atol = 1e-13 (independent of the Magnus code)."""
    n = system.n_states

    def rhs(t, y):
        return (system.A(t) @ y.reshape(n, n)).ravel()

    sol = solve_ivp(rhs, (0.0, system.period), np.eye(n).ravel(), method="DOP853", rtol=1e-13, atol=1e-13)
    return sol.y[:, -1].reshape(n, n)


def test_harmonic_oscillator_double_multiplier_is_marginal():
    """x'' + x = 0 over T = pi: monodromy exactly -I, a semisimple double multiplier -1."""
    r = floquet(mathieu.system(a=1.0, q=0.0, damping=0.0))
    np.testing.assert_allclose(r.multipliers, [-1.0, -1.0], atol=1e-12)
    assert r.stability == "marginal" and not r.stable
    (cluster,) = r.details["circle_clusters"]  # the two multipliers were tested together
    assert cluster["size"] == 2 and cluster["semisimple"]
    assert cluster["departure_from_normality"] < 1e-12


@pytest.mark.parametrize("a, q", STABLE_POINTS + [(1.0, 0.0)])
def test_undamped_mathieu_acceptance_figures(a, q):
    """|mu| = 1 to 1e-9 and trace(Phi) equal to a DOP853 integration to 1e-8 (measured: 1e-15 / 6e-13)."""
    system = mathieu.system(a=a, q=q, damping=0.0)
    r = floquet(system)
    assert r.stability == "marginal"
    assert np.max(np.abs(np.abs(r.multipliers) - 1.0)) < 1e-9
    trace = np.trace(_dop853_monodromy(system))
    assert abs(np.sum(r.multipliers) - trace) < 1e-8
    assert r.liouville_error < 1e-12 <= r.liouville_tol


def test_damped_and_resonant_mathieu():
    assert floquet(mathieu.system(a=2.0, q=0.2, damping=0.1)).stability == "asymptotic"
    assert floquet(mathieu.system(a=1.0, q=0.2, damping=0.0)).stability == "unstable"  # first tongue


@pytest.mark.parametrize("q", [0.2, 0.5, 1.0])
@pytest.mark.parametrize("curve", ["a0", "a1", "b1", "a2", "b2"])
def test_mathieu_transition_curves_are_jordan_blocks(curve, q):
    """On a transition curve (scipy.special characteristic values) the monodromy is a Jordan
    block at +1 or -1; computed, its two multipliers are distinct (split by ~1e-7 by the
    rounding of the curve), so only the cluster test can tell: unstable, not marginal."""
    kind, order = curve[0], int(curve[1])
    a = (sp.mathieu_a if kind == "a" else sp.mathieu_b)(order, q)
    r = floquet(mathieu.system(a=a, q=q, damping=0.0))
    assert r.stability == "unstable"
    assert np.all(np.abs(np.abs(r.multipliers) - 1.0) < 1e-5)
    (cluster,) = r.details["circle_clusters"]
    assert not cluster["semisimple"] and cluster["departure_from_normality"] > 100 * cluster["threshold"]


def test_discrete_jordan_block_on_the_circle_is_unstable():
    r = floquet(DiscretePeriodicSystem(np.array([[[1.0, 1.0], [0.0, 1.0]]])))
    assert r.spectral_radius == 1.0 and r.stability == "unstable"


@pytest.mark.parametrize("eps, expected", [(1e-14, "unstable"), (1e-2, "marginal")])
def test_perturbed_jordan_block(eps, expected):
    """det = 1 perturbation of the Jordan block: multipliers exp(+-i theta), theta ~ sqrt(eps)
    -- indistinguishable from the Jordan block at eps = 1e-14, a genuine rotation at 1e-2."""
    A = np.array([[[1.0, 1.0], [-eps, 1.0 - eps]]])
    r = floquet(DiscretePeriodicSystem(A))
    np.testing.assert_allclose(np.abs(r.multipliers), 1.0, atol=1e-12)
    assert r.stability == expected


def test_semisimple_repeated_multipliers_are_marginal(rng):
    """Identity and rotations by 2 pi / N: triple / double multipliers at 1, semisimple."""
    assert floquet(DiscretePeriodicSystem(np.broadcast_to(np.eye(3), (4, 3, 3)))).stability == "marginal"
    th = 2 * np.pi / 5
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    S = rng.standard_normal((2, 2)) + 3 * np.eye(2)  # non-orthogonal change of basis
    factors = np.stack([S @ rot @ np.linalg.inv(S)] * 5)
    r = floquet(DiscretePeriodicSystem(factors))  # product = I (two multipliers at 1)
    np.testing.assert_allclose(r.multipliers, [1.0, 1.0], atol=1e-12)
    assert r.stability == "marginal"


def test_unit_circle_tolerance_decides():
    """Damping 1e-12: |mu| = exp(-1e-12 pi / 2) = 1 - 1.6e-12, on the circle for the default
    tolerance (1e-9), inside for unit_circle_tol = 1e-13."""
    system = mathieu.system(a=2.0, q=0.2, damping=1e-12)
    default = floquet(system)
    assert default.stability == "marginal" and not default.stable and default.unit_circle_tol == 1e-9
    tight = floquet(system, unit_circle_tol=1e-13)
    assert tight.stability == "asymptotic" and tight.stable and tight.unit_circle_tol == 1e-13
    assert np.all(tight.on_unit_circle == [False, False]) and np.all(default.on_unit_circle)


def test_classification_function_directly():
    logs = np.log(np.array([1.0 + 0j, 0.5]))
    assert stability_classification(logs, np.array([np.diag([1.0, 0.5])]))[0] == "marginal"
    assert stability_classification(np.log(np.array([1.0 + 1e-6, 0.5 + 0j])), np.eye(2)[None])[0] == "unstable"
    assert stability_classification(np.log(np.array([0.9 + 0j, 0.5])), np.eye(2)[None])[0] == "asymptotic"


def test_result_dictionary_has_the_classification(rng):
    d = floquet(mathieu.system(a=2.0, q=0.2, damping=0.0)).to_dict()
    assert d["stability"] == "marginal" and d["stable"] is False
    for key in ("spectral_radius", "liouville_error", "liouville_tol", "unit_circle_tol"):
        assert isinstance(d[key], float)
    assert d["stability"] in STABILITY_CLASSES
    dd = floquet(DiscretePeriodicSystem(0.3 * rng.standard_normal((3, 2, 2)))).to_dict()
    assert dd["stability"] == "asymptotic" and dd["stable"] is True


def test_liouville_self_check_fires_on_a_wrong_factor(monkeypatch):
    """A factor off by 1e-6 (relative) breaks sum log|mu| = int tr A: SelfCheckError."""
    real = floquet_module.transition_factors

    def perturbed(*args, **kwargs):
        tf = real(*args, **kwargs)
        factors = tf.factors.copy()
        factors[3] *= 1.0 + 1e-6
        return type(tf)(tf.grid, factors, tf.steps, tf.error_estimate, tf.refined_grid, tf.interval_errors, tf.jumps)

    monkeypatch.setattr(floquet_module, "transition_factors", perturbed)
    system = mathieu.system(a=1.3, q=0.4, damping=0.05)
    with pytest.raises(SelfCheckError, match="Liouville"):
        floquet(system)
    r = floquet(system, liouville_tol=math.inf)  # the check can be switched off
    assert r.liouville_error > 1e-7

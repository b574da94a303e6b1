"""Floquet multipliers and exponents against closed forms."""

import numpy as np
import pytest
import scipy.linalg as sla

from conftest import assert_same_spectrum, rotating_lti
from periodic import ContinuousPeriodicSystem, DiscretePeriodicSystem
from periodic.analysis.floquet import floquet


def test_switching_system_monodromy_is_a_product_of_exponentials(rng):
    """Piecewise-constant A(t): Phi(T, 0) = expm(A2 T/2) expm(A1 T/2) (closed form)."""
    A1 = rng.standard_normal((3, 3)) - 1.5 * np.eye(3)
    A2 = rng.standard_normal((3, 3)) - 0.5 * np.eye(3)
    T = 2.0

    def A(t):
        t = np.asarray(t, dtype=float)
        first = (t % T) < T / 2
        return np.where(first[..., None, None], A1, A2)

    sys = ContinuousPeriodicSystem(A, period=T)
    r = floquet(sys, intervals=32)  # interval ends fall on the switching instants
    mono = sla.expm(A2 * T / 2) @ sla.expm(A1 * T / 2)
    assert_same_spectrum(r.multipliers, np.linalg.eigvals(mono), rtol=1e-10)
    assert r.liouville_error < 1e-11


def test_periodic_change_of_coordinates_keeps_lti_exponents(rng):
    """x = P(t) eta with P(T) = I: exponents are eig(A0) modulo 2*pi*j/T (closed form)."""
    A0 = rng.standard_normal((4, 4)) - 2.0 * np.eye(4)
    T = 1.5
    sys = rotating_lti(A0, np.zeros((4, 1)), np.eye(4), T)
    r = floquet(sys)
    lam = np.linalg.eigvals(A0)
    w = 2 * np.pi / T
    lam_strip = lam.real + 1j * ((lam.imag + w / 2) % w - w / 2)
    assert_same_spectrum(r.exponents, lam_strip, rtol=0, atol=1e-10)
    assert r.stable == bool(np.max(lam.real) < 0)


def test_stiff_spectrum_keeps_the_small_multipliers_digits(rng):
    """Multipliers e^-1 ... e^-300 (130 orders of magnitude): each to 1e-8 relative."""
    lam = np.array([-1.0, -2.0, -150.0, -300.0])
    A0 = np.diag(lam) + np.triu(rng.standard_normal((4, 4)), 1)
    sys = rotating_lti(A0, np.zeros((4, 1)), np.eye(4), 1.0)
    r = floquet(sys)
    # log of the multipliers: exactly lam * T (closed form); relative error of mu = error of log
    np.testing.assert_allclose(np.sort(r.log_multipliers.real), np.sort(lam), rtol=0, atol=1e-8)
    assert np.min(np.abs(r.multipliers)) < 1e-130


def test_markus_yamabe_frozen_stable_but_unstable():
    """Markus & Yamabe (1960): frozen eigenvalues -1/4 +- j sqrt(7)/4 for every t, yet
    solutions e^{t/2}(-cos t, sin t) and e^{-t}(sin t, cos t): multipliers -e^{pi/2}, -e^{-pi}."""

    def A(t):
        t = np.asarray(t, dtype=float)
        c, s = np.cos(t), np.sin(t)
        return np.stack(
            [np.stack([-1 + 1.5 * c * c, 1 - 1.5 * c * s], -1), np.stack([-1 - 1.5 * s * c, -1 + 1.5 * s * s], -1)], -2
        )

    sys = ContinuousPeriodicSystem(A, period=np.pi)
    frozen = np.linalg.eigvals(A(np.linspace(0, np.pi, 50)))
    assert np.all(frozen.real < 0)
    r = floquet(sys)
    assert not r.stable
    assert_same_spectrum(r.multipliers, [-np.exp(np.pi / 2), -np.exp(-np.pi)], rtol=1e-10)
    np.testing.assert_allclose(r.multipliers.imag, 0, atol=1e-9)


def test_discrete_frozen_nilpotent_but_unstable():
    A = np.array([[[0.0, 2.0], [0.0, 0.0]], [[0.0, 0.0], [2.0, 0.0]]])
    r = floquet(DiscretePeriodicSystem(A))
    assert not r.stable
    assert r.spectral_radius == pytest.approx(4.0, rel=1e-13)
    np.testing.assert_allclose(np.max(np.abs(r.exponents)), 2.0, rtol=1e-13)  # mu^(1/N)


def test_discrete_lti_embedding_multipliers_are_powers_of_the_eigenvalues(rng):
    A0 = 0.5 * rng.standard_normal((4, 4))
    r = floquet(DiscretePeriodicSystem(np.broadcast_to(A0, (6, 4, 4))))
    lam = np.linalg.eigvals(A0)
    assert_same_spectrum(r.multipliers, lam**6, rtol=1e-10)
    # the discrete exponent is the principal root mu^(1/N): it has the modulus of eig(A0)
    np.testing.assert_allclose(np.sort(np.abs(r.exponents)), np.sort(np.abs(lam)), rtol=1e-10)
    assert r.liouville_error < 1e-12


def test_damped_mathieu_closed_forms():
    from plants import mathieu

    # q = 0: constant coefficients, mu = exp(lambda * pi)
    r = floquet(mathieu.system(a=2.0, q=0.0, damping=0.3))
    lam = np.linalg.eigvals(np.array([[0.0, 1.0], [-2.0, -0.3]]))
    assert_same_spectrum(r.multipliers, np.exp(lam * np.pi), rtol=1e-11)
    # Liouville: prod mu = exp(-c T) exactly, for any q
    r = floquet(mathieu.system(a=1.0, q=0.4, damping=0.05))
    assert np.prod(r.multipliers).real == pytest.approx(np.exp(-0.05 * np.pi), rel=1e-11)
    # inside the first instability tongue (a = 1, small q) the undamped oscillator is unstable
    assert not floquet(mathieu.system(a=1.0, q=0.2, damping=0.0)).stable
    assert floquet(mathieu.system(a=2.0, q=0.2, damping=0.0)).spectral_radius == pytest.approx(1.0, abs=1e-10)


def test_result_dictionary_contract(rng):
    r = floquet(DiscretePeriodicSystem(0.3 * rng.standard_normal((3, 2, 2)))).to_dict()
    assert set(r) >= {"multipliers", "exponents", "spectral_radius", "stable"}
    assert all(len(p) == 2 for p in r["multipliers"])

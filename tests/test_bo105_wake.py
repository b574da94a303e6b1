"""Prescribed tip-vortex wake (plants.bo105_wake) and the ``aero="wake"`` level of plants.bo105.

Expected values are closed forms of potential vortex flow (infinite, semi-infinite and ring
vortices; Vatistas' swirl profile; Squire's core law) or symmetry and Fourier identities.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import trapezoid

from periodic import InvalidArgumentError
from plants import bo105
from plants import bo105_linearization as bl
from plants.bo105_wake import (
    LAMB_CONSTANT,
    HarmonicInflow,
    PrescribedWake,
    WakeSource,
    segment_velocity,
    squire_core_radius,
    wake_inflow,
    wake_nodes,
)

GAMMA = 3.0


def _line(point, length=1e5, core=0.0, exponent=2):
    """Velocity of a straight segment from (-length, 0, 0) to (length, 0, 0) at ``point``."""
    return segment_velocity(np.atleast_2d(point), [[-length, 0.0, 0.0]], [[length, 0.0, 0.0]], [GAMMA], [core],
                            exponent=exponent)[0]


# -- Biot--Savart segment ----------------------------------------------------------------


@pytest.mark.parametrize("d", [0.01, 0.5, 3.0])
def test_long_segment_is_the_infinite_line_vortex(d):
    """Infinite line along +x: v = Gamma/(2 pi d), right-handed about +x (at +y it points +z)."""
    v = _line([0.3, d, 0.0])
    np.testing.assert_allclose(v, [0.0, 0.0, GAMMA / (2 * np.pi * d)], rtol=1e-8, atol=1e-14)
    w = _line([0.0, 0.0, -d])  # below the line: +y
    np.testing.assert_allclose(w, [0.0, GAMMA / (2 * np.pi * d), 0.0], rtol=1e-8, atol=1e-14)


def test_semi_infinite_segment_at_its_end_point_gives_half():
    """Semi-infinite vortex, at distance d abeam its end point: Gamma/(4 pi d)."""
    d = 0.7
    v = segment_velocity([[0.0, d, 0.0]], [[0.0, 0.0, 0.0]], [[1e6, 0.0, 0.0]], [GAMMA])[0]
    np.testing.assert_allclose(v, [0.0, 0.0, GAMMA / (4 * np.pi * d)], rtol=1e-6, atol=1e-14)


def test_ring_of_segments_centre_velocity():
    """Vortex ring of radius R (counter-clockwise about +z): Gamma/(2R) along +z at the centre."""
    R, M = 2.0, 2000
    th = 2 * np.pi * np.arange(M + 1) / M
    nodes = np.stack((R * np.cos(th), R * np.sin(th), np.zeros_like(th)), axis=-1)
    v = segment_velocity([[0.0, 0.0, 0.0]], nodes[:-1], nodes[1:], np.full(M, GAMMA), np.full(M, 0.05))[0]
    # inscribed polygon: the exact polygon value is Gamma M tan(pi/M) / (2 pi R) -> Gamma/(2R)
    np.testing.assert_allclose(v, [0.0, 0.0, GAMMA / (2 * R)], rtol=1e-5, atol=1e-12)


@pytest.mark.parametrize("exponent", [1, 2])
def test_cored_kernel_is_vatistas_and_finite_on_the_filament(exponent):
    """Long cored segment: v = Gamma h / (2 pi (rc^2n + h^2n)^(1/n)); zero on the axis; singular far away."""
    rc = 0.1
    for h in (0.0, 1e-6, 0.03, rc, 0.4):
        v = _line([0.2, h, 0.0], core=rc, exponent=exponent)
        expect = GAMMA * h / (2 * np.pi * (rc ** (2 * exponent) + h ** (2 * exponent)) ** (1.0 / exponent))
        assert np.all(np.isfinite(v))
        np.testing.assert_allclose(v, [0.0, 0.0, expect], rtol=1e-7, atol=1e-12)
    far = 100 * rc
    cored, singular = _line([0.0, far, 0.0], core=rc, exponent=exponent), _line([0.0, far, 0.0])
    assert abs(cored[2] / singular[2] - 1) < (1e-7 if exponent == 2 else 2e-4)
    # on a short segment's axis and at its end points: finite (zero)
    v = segment_velocity([[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]], [[0.0, 0.0, 0.0]], [[1.0, 0.0, 0.0]], [GAMMA], [rc])
    np.testing.assert_array_equal(v, 0.0)


def test_squire_core_law():
    """r_c^2 - r_c0^2 grows linearly in age with slope 4 alpha_L delta nu / Omega."""
    nu, a1, G, Om = 1.5e-5, 2e-4, 10.0, 40.0
    age = np.array([0.0, 1.0, 4.0])
    rc = squire_core_radius(age, 0.05, G, Om, viscosity=nu, a1=a1)
    slope = 4 * 1.25643 * (1 + a1 * G / nu) * nu / Om
    np.testing.assert_allclose(rc**2, 0.05**2 + slope * age, rtol=1e-12)
    assert LAMB_CONSTANT == 1.25643


# -- wake inflow table -----------------------------------------------------------------


def _source(N=36, mu=0.2, gamma=None):
    R = 4.9
    psi = 2 * np.pi * np.arange(N) / N
    r = np.linspace(0.3, 0.98, 6) * R
    tip_h = 0.1 + 0.05 * np.cos(psi) - 0.03 * np.sin(psi)
    heights = tip_h[:, None] * r / R
    g = 10.0 + 2.0 * np.sin(psi) + np.cos(3 * psi) if gamma is None else np.full(N, gamma)
    return WakeSource(R, 0.3, 44.4, 4, mu, 0.01, 0.01, 1.0, r, heights, tip_h, g)


COARSE = PrescribedWake(revolutions=1.5, age_step_deg=10.0)


def test_wake_table_is_periodic_and_has_the_four_blade_symmetry():
    src = _source()
    N = src.samples
    lam = wake_inflow(COARSE, src, all_blades=True)
    assert lam.shape == (N, 4, 6) and np.all(np.isfinite(lam))
    for b in range(4):  # blade b at psi sees what blade 0 sees at psi + 90 deg b
        np.testing.assert_allclose(lam[:, b], np.roll(lam[:, 0], -b * N // 4, axis=0), rtol=1e-9, atol=1e-13)
    shifted = wake_inflow(COARSE, src, psi=2 * np.pi * np.arange(N) / N + 2 * np.pi)
    np.testing.assert_allclose(shifted, lam[:, 0], rtol=1e-9, atol=1e-13)
    assert np.ptp(lam[:, 0, -1]) > 1e-3  # a wake, not a constant
    assert lam[:, 0, 0].mean() > 0  # the tip-vortex helix induces downwash inboard


def test_prescribed_descent_is_the_integral_of_the_beddoes_inflow_along_the_path():
    """Closed-form node positions against a quadrature of lambda_loc along the convected path.

    lambda_loc = lambda_0 (1 + k_x x/R) over the disk, 2 lambda_0 behind it; x = R cos psi_r + mu R zeta.
    """
    src = _source()
    R, mu, lam0, kx = src.radius, src.mu, src.induced, src.drees_kx
    wake = PrescribedWake(revolutions=2.0, age_step_deg=15.0)
    psi = np.array([0.3, 2.0, 4.1])
    nodes, gamma = wake_nodes(wake, src, psi)
    zeta = wake.ages
    for k, p in enumerate(psi):
        for b in range(4):
            rel = p + b * np.pi / 2 - zeta
            for j in (0, 5, len(zeta) // 2, len(zeta) - 1):
                s = np.linspace(0.0, zeta[j], 20001)
                x, y = R * np.cos(rel[j]) + mu * R * s, R * np.sin(rel[j])
                loc = np.where(x <= np.sqrt(R * R - y * y), lam0 * (1 + kx * x / R), 2 * lam0)
                z_tip = np.interp(np.mod(rel[j], 2 * np.pi), 2 * np.pi * np.arange(src.samples) / src.samples,
                                  src.tip_height, period=2 * np.pi)
                expect = [x[-1], y, z_tip - R * (src.climb * zeta[j] + trapezoid(loc, s))]
                np.testing.assert_allclose(nodes[k, b, j], expect, rtol=0, atol=2e-5 * R)
    assert np.all(gamma > 0)


def test_added_harmonics_have_zero_mean_and_no_one_per_rev():
    """HarmonicInflow keeps k >= 2: on a fine grid its mean and 1/rev vanish and it interpolates the table's rest."""
    src = _source()
    table = wake_inflow(COARSE, src)
    h = HarmonicInflow.from_table(table, lowest=2)
    M = 720
    psi = 2 * np.pi * np.arange(M) / M
    vals = h(psi)
    scale = np.max(np.abs(table))
    np.testing.assert_allclose(vals.mean(axis=0), 0.0, atol=1e-12 * scale)
    for trig in (np.cos, np.sin):
        np.testing.assert_allclose((vals * trig(psi)[:, None]).mean(axis=0), 0.0, atol=1e-12 * scale)
    N = table.shape[0]
    grid = 2 * np.pi * np.arange(N) / N
    c = np.fft.rfft(table, axis=0) / N
    low = c[0].real + 2 * (np.outer(np.cos(grid), c[1].real) - np.outer(np.sin(grid), c[1].imag))
    nyquist = np.outer(np.cos(N / 2 * grid), c[N // 2].real)
    np.testing.assert_allclose(h(grid), table - low - nyquist, atol=1e-12 * scale)


# -- the wake level of the rotor -------------------------------------------------------

WAKE = PrescribedWake(revolutions=2.0, age_step_deg=10.0, tolerance=0.02)


@pytest.fixture(scope="module")
def wake_trim():
    return bo105.trim(aero="wake", wake=WAKE)


def test_wake_trim_converges_and_meets_the_targets(wake_trim):
    tr = wake_trim
    assert tr.aero == "wake" and tr.residual < 1e-8
    assert np.all(tr.relative_errors < 1e-6)
    hist = tr.wake.hub_4p
    assert hist.shape == (tr.wake.passes + 1, 3) and 2 <= tr.wake.passes <= WAKE.max_passes
    assert np.max(np.abs(hist[-1] - hist[-2]) / hist[-2]) < WAKE.tolerance
    assert np.all(tr.wake.tip_circulation > 0)  # no negative tip loading at mu = 0.23 (no dual peak needed)
    # the frozen inflow is the k >= 2 part of the last table
    N = tr.steps_per_rev
    added = tr.operating_point.wake(2 * np.pi * np.arange(N) / N)
    np.testing.assert_allclose(bo105.harmonics(added, N, [0, 1]), 0.0, atol=1e-12)
    # higher-harmonic inflow raises the 4/rev hub loads well above the validation level (~78 N m)
    assert hist[-1, 1] > 3 * hist[0, 1]


def test_wake_trim_orbit_is_periodic_for_the_linearization(wake_trim):
    orbit = bl.rotor_orbit(wake_trim)
    assert orbit.periodicity_error < 1e-6
    np.testing.assert_allclose(orbit.hub.mean(axis=0), wake_trim.targets, rtol=1e-6)
    assert set(bl.state_groups("wake")) == {"flap", "lag", "torsion", "inflow", "indicial"}


def test_wake_simulation_stays_on_the_trimmed_orbit(wake_trim):
    sim = bo105.simulate(wake_trim, np.zeros((wake_trim.steps_per_rev, 4)))
    np.testing.assert_allclose(sim.hub, wake_trim.hub, rtol=1e-6, atol=1e-6 * np.max(np.abs(wake_trim.hub)))


def test_bad_arguments_raise_naming_them(wake_trim):
    design = bo105.trim()
    cases = [
        (lambda: bo105.trim(aero="free-wake"), "aero"),
        (lambda: bo105.trim(aero="validation", wake=WAKE), "wake"),
        (lambda: bo105.trim(aero="wake", wake="coarse"), "wake"),
        (lambda: bo105.simulate(design, np.zeros((4, 4)), aero="wake"), "aero"),
        (lambda: PrescribedWake(revolutions=0.0), "revolutions"),
        (lambda: PrescribedWake(kernel_exponent=1.5), "kernel_exponent"),
        (lambda: PrescribedWake(onset_deg=-1.0), "onset_deg"),
        (lambda: HarmonicInflow.from_table(np.zeros((8, 2)), lowest=4), "lowest"),
        (lambda: wake_inflow(WAKE, "rotor"), "source"),
        (lambda: _source(mu=0.0), "mu"),
    ]
    for call, name in cases:
        with pytest.raises(InvalidArgumentError) as err:
            call()
        assert err.value.argument == name

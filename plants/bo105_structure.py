r"""Rotating modal model of the Bo105 active-twist blade (structure only).

The blade is a uniform beam clamped at the pitch bearing, :math:`r = e` (Brillante et al. 2016,
Table 1: :math:`e = p = 0.23` m), of length :math:`L = R - e`, spanwise coordinate
:math:`x = r - e \in [0, L]`.  Out-of-plane bending :math:`w` (along the shaft, up),
in-plane bending :math:`v` (in the direction of rotation, lead positive) and elastic
torsion :math:`\phi` (nose up) are expanded in rotating vacuum modes:

.. math::

    w = \sum_{i=1}^{2}\varphi_i(x)\,q_{F_i},\qquad v = \chi(x)\,q_L,\qquad
    \phi = \frac{x}{L}\,q_T .

Flap and lag shapes are the first rotating modes of the uniform beam (Rayleigh--Ritz with
the clamped polynomials :math:`(x/L)^{k+1}`, k = 1..6, Gauss quadrature), from

.. math::

    \delta\!\int_0^L\! \bigl[EI\,w''^2 + T\,w'^2\bigr]dx,\qquad
    \delta\!\int_0^L\! \bigl[EI_\zeta\,v''^2 + T\,v'^2 - m\Omega^2 v^2\bigr]dx,\qquad
    T(x) = \int_x^L m\Omega^2 (e+\xi)\,d\xi,

(centrifugal stiffening and the in-plane centrifugal softening of the rotating beam;
e.g. W. Johnson, *Helicopter Theory*, Princeton 1980), the uniform bending stiffnesses
:math:`EI` and :math:`EI_\zeta` being *solved for* so that the first rotating frequencies
equal Brillante et al.'s (2016) :math:`\nu_\beta = 1.1` and :math:`\nu_\xi = 0.73` /rev.  The second
flap frequency is then a result.  Shapes are normalized to a unit tip value, so
:math:`q_{F_i}, q_L` are tip deflections (m) and :math:`q_T` the elastic tip twist (rad).

The torsion mode is the linear twist :math:`\phi = q_T x/L` -- the exact static shape of
a uniform blade twisted by actuators over its whole span, and a one-term Ritz shape for
dynamics.  With the propeller moment of a thin section (:math:`I_{zz}-I_{yy}\approx
I_\theta`) its rotating frequency at zero pitch is

.. math::

    \nu_\theta^2 = 1 + \frac{3\,GJ}{I_\theta\Omega^2L^2},

and :math:`GJ` is solved from Brillante et al.'s (2016) :math:`\nu_\theta = 3.89` /rev.  (A continuous
uniform clamped bar with the same GJ would have :math:`(\pi/2)^2` instead of 3, i.e. a
10 % lower frequency; the control system flexibility is lumped into this GJ.)

Only the structural integrals are computed here; the equations of motion are assembled in
:mod:`plants.bo105`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import eigh
from scipy.optimize import brentq

__all__ = ["BeamModes", "bending_modes", "TorsionMode", "torsion_mode"]

_N_RITZ = 6
_N_GAUSS = 40


def _ritz_basis(xi: np.ndarray, derivative: int) -> np.ndarray:
    """Clamped Ritz functions (x/L)^(k+1), k = 1.._N_RITZ, and derivatives in xi = x/L."""
    powers = np.arange(2, _N_RITZ + 2)
    coef = np.ones_like(powers, dtype=float)
    p = powers.copy()
    for _ in range(derivative):
        coef = coef * p
        p = p - 1
    return coef * np.power.outer(xi, np.maximum(p, 0)) * (p >= 0)


@dataclass(frozen=True)
class BeamModes:
    r"""Rotating bending modes of the uniform clamped beam (one bending direction).

    Attributes
    ----------
    stiffness : float
        The uniform bending stiffness EI that gives the requested first frequency, N m^2.
    frequencies : ndarray
        Rotating natural frequencies of the retained modes, per rev.
    coefficients : ndarray, shape (modes, 6)
        Ritz coefficients of each mode shape (unit tip value).
    length : float
        Beam length L, m.
    """

    stiffness: float
    frequencies: np.ndarray
    coefficients: np.ndarray
    length: float

    def shape(self, x, derivative: int = 0) -> np.ndarray:
        """Mode shapes (or their x-derivatives) at x (m); shape x.shape + (modes,)."""
        xi = np.asarray(x, dtype=float) / self.length
        return _ritz_basis(xi, derivative) @ self.coefficients.T / self.length**derivative


def _beam_matrices(mass: float, omega: float, offset: float, length: float, lag: bool):
    """Ritz mass, bending (per unit EI) and centrifugal stiffness matrices."""
    g, wq = np.polynomial.legendre.leggauss(_N_GAUSS)
    xi = 0.5 * (g + 1.0)
    wq = 0.5 * wq * length
    x = xi * length
    tension = mass * omega**2 * (offset * (length - x) + 0.5 * (length**2 - x**2))
    phi = _ritz_basis(xi, 0)
    d1 = _ritz_basis(xi, 1) / length
    d2 = _ritz_basis(xi, 2) / length**2
    M = mass * (phi.T * wq) @ phi
    K_bend = (d2.T * wq) @ d2
    K_cf = ((d1.T * (wq * tension)) @ d1) - (omega**2 * M if lag else 0.0)
    return M, K_bend, K_cf


def bending_modes(
    mass: float, omega: float, offset: float, length: float, first_frequency: float, *, lag: bool, modes: int
) -> BeamModes:
    r"""Rotating modes of a uniform clamped beam whose first frequency is prescribed.

    Parameters
    ----------
    mass : float
        Mass per unit length m, kg/m.
    omega : float
        Rotor speed :math:`\Omega`, rad/s.
    offset : float
        Radius of the clamp e, m.
    length : float
        Beam length L, m.
    first_frequency : float
        Required first rotating frequency, per rev.
    lag : bool
        In-plane bending (adds the :math:`-m\Omega^2 v^2` softening).
    modes : int
        Number of modes kept.

    Returns
    -------
    BeamModes
    """
    M, K_bend, K_cf = _beam_matrices(mass, omega, offset, length, lag)
    scale = mass * omega**2 * length**4

    def first(log_ei: float) -> float:
        w2 = eigh(np.exp(log_ei) * scale * K_bend + K_cf, M, eigvals_only=True)[0]
        return np.sqrt(max(w2, 0.0)) / omega - first_frequency

    log_ei = brentq(first, np.log(1e-6), np.log(1e3), xtol=1e-14)
    EI = float(np.exp(log_ei) * scale)
    w2, vec = eigh(EI * K_bend + K_cf, M)
    vec = vec[:, :modes]
    tip = _ritz_basis(np.array([1.0]), 0) @ vec
    vec = vec / tip
    return BeamModes(EI, np.sqrt(w2[:modes]) / omega, vec.T.copy(), length)


@dataclass(frozen=True)
class TorsionMode:
    r"""Linear torsion mode :math:`\phi = q_T x / L` and the GJ that gives the frequency.

    Attributes
    ----------
    stiffness : float
        Torsional stiffness GJ, N m^2.
    length : float
        Blade length L, m.
    """

    stiffness: float
    length: float

    def shape(self, x) -> np.ndarray:
        """Mode shape x / L at x (m)."""
        return np.asarray(x, dtype=float) / self.length


def torsion_mode(inertia: float, omega: float, length: float, frequency: float) -> TorsionMode:
    r"""GJ from :math:`\nu_\theta^2 = 1 + 3GJ/(I_\theta\Omega^2L^2)` (module docstring).

    Parameters
    ----------
    inertia : float
        Torsional inertia per unit length :math:`I_\theta`, kg m.
    omega : float
        Rotor speed, rad/s.
    length : float
        Blade length L, m.
    frequency : float
        Rotating torsion frequency :math:`\nu_\theta`, per rev (> 1).
    """
    GJ = (frequency**2 - 1.0) * inertia * omega**2 * length**2 / 3.0
    return TorsionMode(float(GJ), length)

r"""Blade-element aerodynamics of the Bo105 rotor: inflow models and section loads.

Two levels, as in Brillante et al. 2016 (Secs. 2.1--2.2):

* **design** ("low fidelity", the MBDyn model of Brillante et al. 2016, Sec. 2.1): quasi-steady blade
  elements, Prandtl tip loss, Drees linear inflow with the mean value from momentum
  theory at the trim thrust;
* **validation** (standing in for the free-wake code of Brillante et al. 2016, Sec. 2.2): the same
  blade elements with Pitt--Peters dynamic inflow (three states shared by the blades) and
  R. T. Jones' two-state indicial lift deficiency on every strip, plus the
  non-circulatory pitch-rate lift.

Conventions: azimuth :math:`\psi` from downstream (blade over the tail, :math:`\psi = 0`)
in the direction of rotation; inflow positive down through the disk; velocities of the
air relative to a blade section, :math:`U_T` (towards the leading edge) and :math:`U_P`
(downwards, perpendicular to the disk); pitch :math:`\theta` nose up.

Section kinematics and loads (per unit span; blade-element theory as in W. Johnson,
*Helicopter Theory*, Princeton 1980, and J. G. Leishman, *Principles of Helicopter
Aerodynamics*, 2nd ed., CUP 2006, ref. 23 of Brillante et al. 2016):

.. math::

    U = \sqrt{U_T^2+U_P^2},\quad \varphi = \operatorname{atan2}(U_P, U_T),\quad
    \alpha_{qs} = \theta - \varphi + \frac{c}{2}\frac{\dot\theta\,U_T}{U^2},

the last term being the 3/4-chord pitch-rate angle (elastic axis at c/4; the factor
:math:`U_T/U` reverses it in reverse flow).  With :math:`(c_l, c_d, c_m)` read from
:mod:`plants.naca23012` at :math:`(\alpha, M = U/a)` and scaled by the tip-loss factor F
(Brillante et al. 2016, Sec. 2.2: "F scales the aerodynamic coefficients of each strip"):

.. math::

    L' = \tfrac12\rho U^2 c\,F c_l,\quad D' = \tfrac12\rho U^2 c\,F c_d,\quad
    M' = \tfrac12\rho U^2 c^2 F\Bigl(c_m - \frac{\pi}{4}\frac{c\,\dot\theta\,U_T}{U^2}\Bigr),

.. math::

    F_z' = L'\cos\varphi - D'\sin\varphi,\qquad F_\text{lead}' = -L'\sin\varphi - D'\cos\varphi,

the pitch-damping term of :math:`M'` being the quasi-steady thin-airfoil moment about
the quarter chord (Theodorsen's theory, Bisplinghoff--Ashley--Halfman, ref. 29 of Brillante et al. 2016).

Prandtl tip loss, simplified form (Leishman 2006; refs. 23, 28 of Brillante et al. 2016):

.. math::

    F = \frac{2}{\pi}\arccos e^{-f},\qquad f = \frac{N_b}{2}\,\frac{1 - r/R}{(r/R)\,\phi},\quad
    \phi = \frac{\bar\lambda}{r/R},

with the mean inflow ratio :math:`\bar\lambda` of the trim (a time-invariant factor).

Glauert's momentum theory and Drees' linear inflow (J. M. Drees, J. Helicopter Assoc. GB
3(2), 1949; both as given in Leishman 2006):

.. math::

    \lambda = \mu\tan\alpha_s + \frac{C_T}{2\sqrt{\mu^2+\lambda^2}},\qquad
    \lambda_i(r,\psi) = \lambda_0\bigl(1 + k_x\tfrac{r}{R}\cos\psi + k_y\tfrac{r}{R}\sin\psi\bigr),

.. math::

    k_x = \frac43\,\frac{1-\cos\chi-1.8\mu^2}{\sin\chi},\qquad k_y = -2\mu,\qquad
    \chi = \arctan\frac{\mu}{\lambda}.

Pitt--Peters dynamic inflow (D. M. Pitt and D. A. Peters, "Theoretical prediction of
dynamic-inflow derivatives", Vertica 5(1), 1981; D. A. Peters and N. HaQuang, "Dynamic
inflow for practical applications", JAHS 33(4), 1988), in azimuth :math:`\tau = \Omega t`, with
:math:`\lambda_i = \lambda_0 + \lambda_c\tfrac rR\cos\psi + \lambda_s\tfrac rR\sin\psi`:

.. math::

    \mathbf M\,\frac{d}{d\tau}\begin{bmatrix}\lambda_0\\ \lambda_c\\ \lambda_s\end{bmatrix}
    + \mathbf L^{-1}\begin{bmatrix}\lambda_0\\ \lambda_c\\ \lambda_s\end{bmatrix}
    = \begin{bmatrix}C_T\\ C_c\\ C_s\end{bmatrix},\qquad
    \mathbf M = \operatorname{diag}\Bigl(\frac{8}{3\pi}, \frac{16}{45\pi}, \frac{16}{45\pi}\Bigr),

.. math::

    \mathbf L = \begin{bmatrix} \frac{1}{2V_T} & -\frac{15\pi X}{64V} & 0\\
    \frac{15\pi X}{64V_T} & \frac{2(1-X^2)}{V} & 0\\ 0 & 0 & \frac{2(1+X^2)}{V}\end{bmatrix},
    \qquad X = \tan\frac\chi2,\quad V_T = \sqrt{\mu^2+\lambda^2},\quad
    V = \frac{\mu^2 + \lambda(\lambda+\lambda_0)}{V_T},

where :math:`C_T = \sum F_z'\,dr / (\rho\pi R^2(\Omega R)^2)` and
:math:`C_c, C_s = \sum F_z'\,r\,(\cos\psi, \sin\psi)\,dr / (\rho\pi R^2(\Omega R)^2 R)`
are the aerodynamic loads projected on the inflow shapes (positive when the rear /
advancing side is loaded more).  With these definitions every diagonal entry is positive
and the skewed-wake coupling is antisymmetric: uniform loading raises the inflow at the
rear (Coleman's :math:`\lambda_c/\lambda_0 = \tfrac{15\pi}{32}\tan\tfrac\chi2`), loading at
the front raises the mean inflow.  In hover, :math:`\lambda_s = C_s/\lambda`, the
annulus momentum result.

Unsteady lift deficiency, R. T. Jones' exponential approximation of Wagner's function
(:math:`A_1 = 0.165, b_1 = 0.0455, A_2 = 0.335, b_2 = 0.3`; R. T. Jones, NACA Report 681,
1940; Leishman 2006;
Hansen, Gaunaa and Madsen, Risø-R-1354, 2004, ref. 30 of Brillante et al. 2016), applied to the
3/4-chord normal velocity :math:`w = U\sin\alpha_{qs}` (continuous through reverse flow):

.. math::

    \dot x_k = b_k\frac{2U}{c}\,(A_k w - x_k),\qquad
    w_E = (1-A_1-A_2)\,w + x_1 + x_2,\qquad
    \alpha_E = \operatorname{atan2}(w_E,\ U\cos\alpha_{qs}),

and the non-circulatory lift :math:`\Delta c_l = \frac{\pi}{2}\frac{c\,\dot\theta\,U_T}{U^2}`
(Theodorsen's :math:`\pi b\dot\alpha/U`).  Variations of U within a step are neglected in
the indicial states (no :math:`\dot U/U` term), as is apparent mass in plunge
(:math:`\pi\rho b^2 \approx 1.4` % of the blade mass per unit length).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from plants.naca23012 import AirfoilTable

__all__ = [
    "JONES",
    "PITT_PETERS_MASS",
    "momentum_inflow",
    "drees_gradients",
    "prandtl_tip_loss",
    "pitt_peters_gain_inverse",
    "section_angles",
    "section_loads",
    "indicial_rates",
]

#: R. T. Jones' indicial coefficients (A1, b1, A2, b2).
JONES = (0.165, 0.0455, 0.335, 0.3)
#: Pitt--Peters apparent-mass matrix (diagonal).
PITT_PETERS_MASS = np.array([8.0 / (3.0 * np.pi), 16.0 / (45.0 * np.pi), 16.0 / (45.0 * np.pi)])


def momentum_inflow(thrust_coefficient: float, mu: float, shaft_tilt: float) -> tuple[float, float]:
    r"""Glauert's momentum inflow in forward flight.

    Solves :math:`\lambda = \mu\tan\alpha_s + C_T / (2\sqrt{\mu^2+\lambda^2})`.

    Parameters
    ----------
    thrust_coefficient : float
        :math:`C_T = T / (\rho\pi R^2 (\Omega R)^2)`.
    mu : float
        Advance ratio (in the shaft plane).
    shaft_tilt : float
        Forward shaft tilt :math:`\alpha_s`, rad.

    Returns
    -------
    (lambda_total, lambda_induced) : tuple of float
    """
    base = mu * np.tan(shaft_tilt)

    def residual(lam: float) -> float:
        return lam - base - thrust_coefficient / (2.0 * np.hypot(mu, lam))

    lam = brentq(residual, base + 1e-12, base + np.sqrt(thrust_coefficient / 2.0) + 1.0, xtol=1e-15)
    return float(lam), float(lam - base)


def drees_gradients(mu: float, lam: float) -> tuple[float, float]:
    r"""Drees' inflow gradients :math:`(k_x, k_y)` (module docstring)."""
    chi = np.arctan2(mu, lam)
    if np.sin(chi) < 1e-9:
        return 0.0, 0.0
    return float(4.0 / 3.0 * (1.0 - np.cos(chi) - 1.8 * mu**2) / np.sin(chi)), float(-2.0 * mu)


def prandtl_tip_loss(r_over_r: np.ndarray, inflow: float, n_blades: int) -> np.ndarray:
    r"""Prandtl's simplified tip-loss factor with :math:`\phi = \bar\lambda/(r/R)`."""
    f = 0.5 * n_blades * (1.0 - r_over_r) / inflow
    return 2.0 / np.pi * np.arccos(np.exp(-f))


def pitt_peters_gain_inverse(mu: float, lam: np.ndarray, lam0: np.ndarray) -> np.ndarray:
    r"""The inverse :math:`\mathbf L^{-1}` of the Pitt--Peters gain (module docstring).

    Parameters
    ----------
    mu : float
        Advance ratio.
    lam : array_like
        Total mean inflow ratio :math:`\lambda = \mu\tan\alpha_s + \lambda_0`.
    lam0 : array_like
        Mean induced inflow :math:`\lambda_0`.

    Returns
    -------
    ndarray, shape lam.shape + (3, 3)
    """
    lam = np.asarray(lam, dtype=float)
    vt = np.sqrt(mu * mu + lam * lam)
    vm = (mu * mu + lam * (lam + lam0)) / vt
    X = mu / (vt + lam)
    k = 15.0 * np.pi / 64.0 * X
    a, b = 0.5 / vt, -k / vm
    c, d = k / vt, 2.0 * (1.0 - X * X) / vm
    det = a * d - b * c
    inv = np.zeros(lam.shape + (3, 3))
    inv[..., 0, 0], inv[..., 0, 1] = d / det, -b / det
    inv[..., 1, 0], inv[..., 1, 1] = -c / det, a / det
    inv[..., 2, 2] = vm / (2.0 * (1.0 + X * X))
    return inv


def section_angles(ut, up, theta, theta_dot, chord: float):
    r"""Speed, inflow angle, 3/4-chord quasi-steady angle of attack and rate term.

    Returns
    -------
    (U, cos(phi), sin(phi), alpha_qs, rate)
        ``rate`` is :math:`\dot\theta U_T / U^2` (1/m): the pitch-rate angle is
        :math:`c\,\mathrm{rate}/2`.
    """
    u2 = ut * ut + up * up
    u = np.sqrt(u2)
    rate = theta_dot * ut / u2
    alpha = theta - np.arctan2(up, ut) + 0.5 * chord * rate
    return u, ut / u, up / u, alpha, rate


def section_loads(
    table: AirfoilTable,
    u,
    cos_phi,
    sin_phi,
    alpha,
    rate,
    *,
    chord: float,
    density: float,
    sound: float,
    tip_loss,
    noncirculatory: bool,
):
    r"""Section loads per unit span (N/m, N m/m) from the module-docstring formulas.

    Returns
    -------
    (F_z, F_lead, M)
        Vertical force (up), in-plane force (direction of rotation) and pitching moment
        about the quarter chord (nose up).
    """
    coef = table.coefficients(alpha, u / sound)
    cl, cd, cm = coef[..., 0], coef[..., 1], coef[..., 2]
    if noncirculatory:
        cl = cl + 0.5 * np.pi * chord * rate
    cm = cm - 0.25 * np.pi * chord * rate
    q = 0.5 * density * chord * u * u * tip_loss
    lift, drag = q * cl, q * cd
    return lift * cos_phi - drag * sin_phi, -lift * sin_phi - drag * cos_phi, q * chord * cm


def indicial_rates(states, u, alpha_qs, chord: float):
    r"""Jones-state derivatives and the effective angle of attack.

    Parameters
    ----------
    states : ndarray, shape (..., 2)
        :math:`x_1, x_2`, m/s.
    u, alpha_qs : ndarray
        Section speed and quasi-steady 3/4-chord angle.

    Returns
    -------
    (rates, alpha_E) : (ndarray (..., 2), ndarray)
    """
    A1, b1, A2, b2 = JONES
    w = u * np.sin(alpha_qs)
    g = 2.0 * u / chord
    x1, x2 = states[..., 0], states[..., 1]
    rates = np.stack((b1 * g * (A1 * w - x1), b2 * g * (A2 * w - x2)), axis=-1)
    alpha_e = np.arctan2((1.0 - A1 - A2) * w + x1 + x2, u * np.cos(alpha_qs))
    return rates, alpha_e

r"""Camino--Santos rotor-blade system (Camino & Santos 2018, Secs. 3--4).

J. F. Camino and I. F. Santos, "A periodic H2 state feedback controller for a
rotor-blade system", ISMA 2018; model from R. H. Christensen's PhD thesis (DTU 2004)
with the second blade bending modes removed.

A two-dimensional rotor with four flexible blades on a suspended hub, rotating at
:math:`\Omega` = 300 rpm, so :math:`T = 2\pi/\Omega = 0.2` s and :math:`\omega = 10\pi` rad/s.
Generalized coordinates :math:`q = [x_h, y_h, \eta_1, \eta_2, \eta_3, \eta_4]`: hub
displacements (m) and blade tip deflections (m); the paper gives the matrices in SI
units (kg, N s/m, N/m).

.. math::

    M(t)\ddot q + D(t)\dot q + S(t) q = Q_u u + w,

with :math:`S_k = \sin(\omega t + k\pi/2)`, :math:`C_k = \cos(\omega t + k\pi/2)` and
:math:`\hat S_k = 1961 + 0.102\omega^2 - 16.85 S_k`, k = 0..3 (matrices as printed in
Camino & Santos 2018, Sec. 3).  State :math:`x = [q; \dot q]` (12 states), disturbance
:math:`B_w = [0; M^{-1}]` (6 force inputs), control :math:`B_u = [0; M^{-1}Q_u]`
(6 actuators), performance output (Sec. 4)

.. math::

    z = C_z x + D_{zu} u,\quad C_z = 10\begin{bmatrix} N \\ 0_{6,12}\end{bmatrix},\
    N = \mathrm{blkdiag}(0_2, I_4, 0_2, I_4),\quad
    D_{zu} = \sqrt{0.1}\begin{bmatrix} 0_{12,6} \\ I_6\end{bmatrix},\quad D_{zw} = 0 .

Parameters ``alpha`` and ``beta`` scale the mass and damping matrices exactly
(:math:`M \to \alpha M`, :math:`D \to \beta D`, Camino & Santos 2018, Sec. 2.3 and Figs 5--7).

Published figures (Camino & Santos 2018): open-loop characteristic exponents
-0.5253±0.6891j, -0.5605±12.8302j, -1.6028±11.8287j, -2.4885±12.5150j,
-2.4885±12.5148j, -2.5467±9.2207j (imaginary parts modulo 2π/T = 10π);
open-loop H2 norm 39.5693; closed-loop H2 norm with the periodic H2 state feedback
15.5883.
"""

from __future__ import annotations

import numpy as np

from periodic import ContinuousPeriodicSystem, MechanicalSystem

__all__ = ["PERIOD", "OMEGA", "PUBLISHED", "mechanical_model", "system"]

PERIOD = 0.2
OMEGA = 2.0 * np.pi / PERIOD

#: Numbers printed in Camino & Santos 2018 (for reports and tests that compare with the paper).
PUBLISHED = {
    "exponents": [
        complex(-0.5253, 0.6891),
        complex(-0.5605, 12.8302),
        complex(-1.6028, 11.8287),
        complex(-2.4885, 12.5150),
        complex(-2.4885, 12.5148),
        complex(-2.5467, 9.2207),
    ],
    "h2_open_loop": 39.5693,
    "h2_closed_loop": 15.5883,
}


def _sc(t):
    t = np.asarray(t, dtype=float)
    phase = OMEGA * t[..., None] + 0.5 * np.pi * np.arange(4)
    return t, np.sin(phase), np.cos(phase)


def mass(t):
    """M(t), kg (Camino & Santos 2018, Sec. 3)."""
    t, s, c = _sc(t)
    m = np.zeros(t.shape + (6, 6))
    m[..., 0, 0], m[..., 1, 1] = 10.99, 9.09
    m[..., 0, 2:] = m[..., 2:, 0] = -0.135 * s
    m[..., 1, 2:] = m[..., 2:, 1] = 0.135 * c
    for k in range(4):
        m[..., 2 + k, 2 + k] = 0.161
    return m


def damping(t):
    """D(t), N s/m, including the gyroscopic hub-blade coupling (Camino & Santos 2018, Sec. 3)."""
    t, s, c = _sc(t)
    d = np.zeros(t.shape + (6, 6))
    d[..., 0, 0], d[..., 1, 1] = 1.2, 1.5
    d[..., 0, 2:] = -0.270 * OMEGA * c
    d[..., 1, 2:] = -0.270 * OMEGA * s
    for k in range(4):
        d[..., 2 + k, 2 + k] = 0.8
    return d


def stiffness(t):
    """S(t), N/m, including the centrifugal stiffening of the blades (Camino & Santos 2018, Sec. 3)."""
    t, s, c = _sc(t)
    k_ = np.zeros(t.shape + (6, 6))
    k_[..., 0, 0], k_[..., 1, 1] = 6.6e4, 7.7e4
    k_[..., 0, 2:] = 0.135 * OMEGA**2 * s
    k_[..., 1, 2:] = -0.135 * OMEGA**2 * c
    for k in range(4):
        k_[..., 2 + k, 2 + k] = 1961.0 + 0.102 * OMEGA**2 - 16.85 * s[..., k]
    return k_


def _performance():
    N = np.zeros((12, 12))
    N[2:6, 2:6] = np.eye(4)
    N[8:12, 8:12] = np.eye(4)
    Cz = 10.0 * np.vstack([N, np.zeros((6, 12))])
    Dzu = np.sqrt(0.1) * np.vstack([np.zeros((12, 6)), np.eye(6)])
    return Cz, Dzu


def mechanical_model() -> MechanicalSystem:
    """The second-order model (M, D, S, Q_w = I, Q_u) with the Sec. 4 performance output."""
    Cz, Dzu = _performance()
    Qu = np.diag([1.0, 1.0, 0.299, 0.299, 0.299, 0.299])
    return MechanicalSystem(mass, damping, stiffness, period=PERIOD, Qw=np.eye(6), Qu=Qu, Cz=Cz, Dzu=Dzu)


def system(alpha: float = 1.0, beta: float = 1.0) -> ContinuousPeriodicSystem:
    """The generalized plant: inputs [w (6), u (6)], output z (18); ``ncon = 6``.

    Parameters
    ----------
    alpha : float
        Mass scaling, M -> alpha M (> 0; Camino & Santos 2018 sweeps 1e-3..70).
    beta : float
        Damping scaling, D -> beta D (Camino & Santos 2018 sweeps 0..15).
    """
    return mechanical_model().to_state_space(alpha=float(alpha), beta=float(beta))

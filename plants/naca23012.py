r"""A NACA 23012-like aerodynamic table (C81 style) for the Bo105 blade sections.

Brillante et al. 2016 (Sec. 2.1) says only that the MBDyn model read :math:`C_L, C_D, C_M` of the
NACA 23012 section "with respect to the Mach number and to the aerodynamic angle of
attack".  We have no such data sheet, so this module *builds* one from a small set of
stated section parameters, on a grid of angle of attack :math:`\alpha \in [-180°, 180°]`
(step 0.5°) and Mach number :math:`M \in [0, 1]` (step 0.05), and interpolates it
bilinearly.  The table covers the whole circle, so reverse flow (:math:`|\alpha| > 90°`)
is read from the same table.

Attached flow and stall: the Kirchhoff--Helmholtz separation point f of the
Leishman--Beddoes model (J. G. Leishman and T. S. Beddoes, "A semi-empirical model for
dynamic stall", JAHS 34(3), 1989; J. G. Leishman, *Principles of Helicopter
Aerodynamics*, 2nd ed., CUP 2006, ref. 23 of Brillante et al. 2016), used to blend the attached normal
force into the flat-plate one and to remove the leading-edge suction:

.. math::

    f = \begin{cases} 1 - 0.3\,e^{(|\alpha-\alpha_0|-\alpha_1)/S_1}, & |\alpha-\alpha_0|\le\alpha_1\\
        0.04 + 0.66\,e^{(\alpha_1-|\alpha-\alpha_0|)/S_2}, & |\alpha-\alpha_0|>\alpha_1\end{cases}
    \qquad
    \kappa = \frac{\bigl(\tfrac{1+\sqrt f}{2}\bigr)^2 - 0.36}{0.64}\in[0, 1],

.. math::

    c_N = \kappa\,a(M)\sin(\alpha-\alpha_0) + (1-\kappa)\,2\sin\alpha,\qquad
    c_C = \sqrt f\,c_N\tan\alpha,\qquad a(M) = \frac{a_0}{\sqrt{1-\min(M, 0.8)^2}},

.. math::

    c_l = c_N\cos\alpha + c_C\sin\alpha,\qquad
    c_d = c_{d0} + \Delta c_d(M) + c_N\sin\alpha - c_C\cos\alpha,\qquad
    c_m = c_{m0} + c_N\bigl[k_1(1-f) + k_2\sin(\pi f^2)\bigr].

With f = 1 this is :math:`c_l = a\sin(\alpha-\alpha_0)/\cos\alpha \approx a(\alpha-\alpha_0)`
and :math:`c_d = c_{d0}`; the lost suction gives the pressure drag of the drag polar and
of stall; :math:`\kappa = 0` (f = 0.04) is the flat plate.  This gives
:math:`c_{l,max}` ≈ 1.39 at M ≤ 0.3 and ≈ 1.0 at M = 0.5.

Deep stall and reverse flow: a flat plate, :math:`c_N = 2\sin\alpha`, centre of pressure
moving from :math:`c/4` (:math:`\alpha = 0`) through :math:`c/2` (:math:`90°`) to
:math:`3c/4` (:math:`180°`, the reversed section), :math:`c_m = -c_N\,|\alpha|/(2\pi)`,
:math:`c_l = c_N\cos\alpha`, :math:`c_d = c_{d0} + c_N\sin\alpha` (classical flat-plate values).
The two regimes are blended with a smoothstep weight from :math:`|\alpha| = 30°`
(airfoil) to :math:`50°` (flat plate), where both give nearly the same loads.

Compressibility: Prandtl--Glauert lift slope (capped at M = 0.8), stall angle
:math:`\alpha_1(M)` falling with Mach number, and Lock's fourth-power drag rise
:math:`\Delta c_d = 20 (M - M_{crit})^4` for :math:`M > M_{crit} = M_{dd} - (0.1/20)^{1/3}`.

=====================  ==================  ============================================
parameter              value               source
=====================  ==================  ============================================
:math:`a_0`            0.104 /deg          NACA 23012 lift slope, Abbott & von Doenhoff,
                       (5.96 /rad)         *Theory of Wing Sections* (1959), App. IV
:math:`\alpha_0`       -1.2°               zero-lift angle, same source
:math:`c_{m0}`         -0.012              quarter-chord moment, same source (rounded)
:math:`c_{d0}`         0.008               minimum drag 0.006 at Re = 6e6 (same source),
                                           raised for rotor-blade roughness (assumed)
:math:`S_1, S_2`       3°, 2°              separation-curve widths, of the order used for
                                           12 %-thick sections (Leishman & Beddoes
                                           1989); widened for a smooth table
:math:`\alpha_1(M)`    16° ... 3.5°        see ``STALL_ANGLE_DEG``; the NACA 0012-type
                                           decrease with Mach (Leishman & Beddoes 1989)
:math:`k_1, k_2`       -0.135, 0.04        centre-of-pressure shift (Leishman & Beddoes)
:math:`M_{dd}`         0.76                drag-divergence Mach number (assumed, typical
                                           of 12 %-thick sections at low lift)
=====================  ==================  ============================================

The result is "NACA 23012-like": the right lift slope, camber, moment and drag level,
a stall that weakens with Mach number, and sensible post-stall/reverse-flow values; it is
not a measured C81 deck.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

__all__ = ["AirfoilTable", "naca23012_table", "LIFT_SLOPE", "ZERO_LIFT_ANGLE", "STALL_ANGLE_DEG"]

#: Incompressible lift-curve slope, 1/rad (0.104 /deg).
LIFT_SLOPE = 0.104 * 180.0 / np.pi
#: Zero-lift angle of attack, rad.
ZERO_LIFT_ANGLE = np.deg2rad(-1.2)
_CM0 = -0.012
_CD0 = 0.008
_S1 = np.deg2rad(3.0)
_S2 = np.deg2rad(2.0)
_K1, _K2 = -0.135, 0.04
_MDD = 0.76
#: Breakpoints (Mach, alpha_1 in degrees) of the stall angle measured from alpha_0.
STALL_ANGLE_DEG = ((0.0, 16.0), (0.3, 15.25), (0.4, 12.5), (0.5, 10.5), (0.6, 8.5), (0.7, 5.6), (0.8, 3.5), (1.0, 3.5))

_ALPHA_STEP = np.deg2rad(0.5)
_MACH_STEP = 0.05


def _section(alpha: np.ndarray, mach: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(c_l, c_d, c_m) of the constructed section on broadcast arrays (see module docstring)."""
    a = LIFT_SLOPE / np.sqrt(1.0 - np.minimum(mach, 0.8) ** 2)
    bp = np.array(STALL_ANGLE_DEG)
    alpha1 = np.deg2rad(np.interp(mach, bp[:, 0], bp[:, 1]))
    # The airfoil branch is only used for |alpha| < 50 deg; clipping keeps tan() finite.
    al = np.clip(alpha, -np.deg2rad(60.0), np.deg2rad(60.0))
    da = al - ZERO_LIFT_ANGLE
    x = np.abs(da)
    f = np.where(
        x <= alpha1,
        1.0 - 0.3 * np.exp(np.minimum(x - alpha1, 0.0) / _S1),
        0.04 + 0.66 * np.exp(np.minimum(alpha1 - x, 0.0) / _S2),
    )
    kirchhoff = ((0.5 * (1.0 + np.sqrt(f))) ** 2 - 0.36) / 0.64
    cn = kirchhoff * a * np.sin(da) + (1.0 - kirchhoff) * 2.0 * np.sin(al)
    cc = np.sqrt(f) * cn * np.tan(al)
    mcrit = _MDD - (0.1 / 20.0) ** (1.0 / 3.0)
    rise = 20.0 * np.maximum(mach - mcrit, 0.0) ** 4
    cl_air = cn * np.cos(al) + cc * np.sin(al)
    cd_air = _CD0 + rise + cn * np.sin(al) - cc * np.cos(al)
    cm_air = _CM0 + cn * (_K1 * (1.0 - f) + _K2 * np.sin(np.pi * f**2))

    cn_fp = 2.0 * np.sin(alpha)
    cl_fp = cn_fp * np.cos(alpha)
    cd_fp = _CD0 + rise + cn_fp * np.sin(alpha)
    cm_fp = -cn_fp * np.abs(alpha) / (2.0 * np.pi)

    s = np.clip((np.abs(alpha) - np.deg2rad(30.0)) / np.deg2rad(20.0), 0.0, 1.0)
    w = 1.0 - s * s * (3.0 - 2.0 * s)  # smoothstep: 1 = airfoil, 0 = flat plate
    return (
        w * cl_air + (1.0 - w) * cl_fp,
        w * cd_air + (1.0 - w) * cd_fp,
        w * cm_air + (1.0 - w) * cm_fp,
    )


@dataclass(frozen=True, eq=False)
class AirfoilTable:
    r"""Tabulated :math:`(c_l, c_d, c_m)` on a uniform (Mach, alpha) grid, bilinear lookup.

    Attributes
    ----------
    alpha : ndarray, shape (n_alpha,)
        Angle-of-attack grid, rad, from :math:`-\pi` to :math:`\pi` inclusive (the two ends
        hold the same values).
    mach : ndarray, shape (n_mach,)
        Mach grid, from 0 to 1 inclusive.
    values : ndarray, shape (3, n_mach, n_alpha)
        :math:`c_l, c_d, c_m` (moment about the quarter chord, nose-up positive).
    """

    alpha: np.ndarray
    mach: np.ndarray
    values: np.ndarray
    _cells: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        # Bilinear form of every cell, v = c0 + t c1 + s c2 + t s c3, stored as (cells, 4, 3)
        # so that one gather per lookup suffices (the lookup is the inner loop of the rotor).
        v = np.moveaxis(self.values, 0, -1)
        v00, v01, v10, v11 = v[:-1, :-1], v[:-1, 1:], v[1:, :-1], v[1:, 1:]
        cells = np.stack((v00, v01 - v00, v10 - v00, v11 - v01 - v10 + v00), axis=-2)
        cells = np.ascontiguousarray(cells.reshape(-1, 4, 3))
        cells.setflags(write=False)
        object.__setattr__(self, "_cells", cells)

    def coefficients(self, alpha, mach) -> np.ndarray:
        r"""Bilinear interpolation of the table.

        Parameters
        ----------
        alpha : array_like
            Angle of attack, rad; any real value (periodic, period :math:`2\pi`).
        mach : array_like
            Mach number, clipped to [0, 1].

        Returns
        -------
        ndarray, shape broadcast shape + (3,)
            :math:`c_l, c_d, c_m` along the last axis.
        """
        na, nm = self.alpha.size - 1, self.mach.size - 1
        p = np.mod((np.asarray(alpha, dtype=float) + np.pi) * (na / (2.0 * np.pi)), na)
        i = p.astype(np.intp)
        q = np.clip(np.asarray(mach, dtype=float) * nm, 0.0, nm * (1.0 - 1e-12))
        j = q.astype(np.intp)
        t = (p - i)[..., None]
        s = (q - j)[..., None]
        c = self._cells[j * na + i]
        return c[..., 0, :] + t * (c[..., 1, :] + s * c[..., 3, :]) + s * c[..., 2, :]


@lru_cache(maxsize=1)
def naca23012_table() -> AirfoilTable:
    """The NACA 23012-like table of the module docstring (built once, then cached)."""
    alpha = np.linspace(-np.pi, np.pi, int(round(2 * np.pi / _ALPHA_STEP)) + 1)
    mach = np.linspace(0.0, 1.0, int(round(1.0 / _MACH_STEP)) + 1)
    values = np.stack(_section(alpha[None, :], mach[:, None]))
    values.setflags(write=False)
    alpha.setflags(write=False)
    mach.setflags(write=False)
    return AirfoilTable(alpha, mach, values)

r"""Prescribed tip-vortex wake of a rotor and its induced inflow (Brillante et al. 2016, Sec. 2.2; Beddoes 1985).

Brillante et al. 2016 (Sec. 2.2) validated their controllers with a hybrid aerodynamic code: an
unsteady blade-element near field and a far wake made of the blade tip vortices only, released
at every time step, strength 80 % of the peak bound circulation of the blade's outer portion,
initial core diameter 50 % of the chord, Squire core aging, activated after 30° of wake age, the
induced velocity from the Biot--Savart law.  Their wake was free (integrated in time); this
module keeps everything of that description except the free convection: the wake geometry is
**prescribed** (Beddoes 1985), and the inflow it induces on the blades is returned as a
periodic table over one revolution, to be frozen into the rotor simulation
(:mod:`plants.bo105`, ``aero="wake"``).

Frames and signs are those of :mod:`plants.bo105`: shaft frame, x downstream, y to the
advancing side, z up the shaft; blade b at :math:`\psi_b = \psi + 2\pi b/N_b`; inflow ratios
positive *down* through the disk, in units of :math:`\Omega R`; wake age :math:`\zeta` in
radians of rotor revolution.

Geometry (prescribed; Beddoes 1985)
-----------------------------------
The tip-vortex element of blade b that has age :math:`\zeta` when blade 0 is at :math:`\psi`
left the tip when that blade was at :math:`\psi_r = \psi + 2\pi b/N_b - \zeta`; in the periodic
steady state every blade flies the same tip path, so it left from
:math:`(R\cos\psi_r,\ R\sin\psi_r,\ z_\text{tip}(\psi_r))` (:math:`z_\text{tip}` the trimmed tip
height: precone plus elastic flap, i.e. the tip path including its cyclic tilt).  It is
then convected by the free stream (:math:`\mu` in the shaft plane, :math:`\lambda_c = \mu\tan\alpha_s`
down the shaft) and descends with a prescribed induced velocity:

.. math::

    x = R\cos\psi_r + \mu R\zeta,\qquad y = R\sin\psi_r,\qquad
    z = z_\text{tip}(\psi_r) - R\Bigl(\lambda_c\zeta + \int_0^\zeta \lambda_\text{loc}\,d\zeta'\Bigr),

.. math::

    \lambda_\text{loc} = \begin{cases}\lambda_0\,(1 + k_x\,x/R) & x \le \sqrt{R^2 - y^2}\ \text{(over the disk)}\\
    2\lambda_0 & \text{behind the disk (the fully developed far wake)}\end{cases}

-- Beddoes' rule (Beddoes 1985: linear over the disk, twice the mean behind it) with its
longitudinal gradient :math:`E = \chi/2` replaced by the Drees gradient
:math:`k_x` of the design model (Drees 1949, :mod:`plants.bo105_aero`; at :math:`\mu = 0.23`,
:math:`k_x = 1.08`, so :math:`\lambda_\text{loc}` is nearly continuous at the rear edge,
:math:`1 + k_x \approx 2`); Beddoes' lateral term :math:`-E|y/R|^3` is omitted.  Because
:math:`x` is linear in :math:`\zeta` the integral is exact in closed form (:func:`wake_nodes`).
The elements are the nodes at ages :math:`\zeta_j = \zeta_\text{on} + j\Delta\zeta`,
:math:`\zeta_\text{on}` = 30° (Brillante et al. 2016: "the far wake represented by the tip
vortexes is activated after 30° of rotor revolution"; the near wake is the blade-element
theory with Prandtl's tip loss), up to ``revolutions`` turns of age; consecutive nodes are
joined by straight segments.

Strength
--------
Kutta--Joukowski at every strip, :math:`\Gamma(r) = L'/(\rho U)`, and the tip vortex released
at azimuth :math:`\psi` has :math:`\Gamma_\text{tip}(\psi) = 0.8\max_{r \ge 0.5R}\Gamma(r, \psi)`
(Brillante et al. 2016, Sec. 2.2).  A segment carries the mean of its two nodes.  The
dual-peak model used by Brillante et al. for negative tip loading is **omitted**: at
:math:`\mu = 0.23` in level flight the outer-blade circulation stays positive over the whole
revolution (:attr:`plants.bo105.WakeTrim.tip_circulation`: 6.5 .. 14.8 m²/s), so a single
tip vortex of the peak strength is used throughout.  Changes of strength along the filament
(which Helmholtz would shed as trailed/shed vorticity) are not represented, as in any
tip-vortex-only wake.

Vortex core and kernel
----------------------
Initial core radius :math:`r_{c0}` = 25 % of the chord (diameter 50 %, Brillante et al. 2016),
Squire's aging (Squire 1965, in the form of Bhagwat & Leishman 2002 and Leishman 2006)

.. math::

    r_c(\zeta) = \sqrt{r_{c0}^2 + 4\alpha_L\delta\nu\,\zeta/\Omega},\qquad
    \alpha_L = 1.25643,\quad \delta = 1 + a_1\frac{|\Gamma|}{\nu},\quad a_1 = 2\times10^{-4},\quad
    \nu = 1.46\times10^{-5}\ \mathrm{m^2/s}

(:math:`\alpha_L` Lamb's constant, :math:`\delta` Squire's eddy-viscosity factor; :math:`a_1` is
an assumed value of the order used with Squire's law in free-vortex-wake codes -- it matters
little here because the initial core is large: with :math:`\Gamma \approx 12` m²/s,
:math:`r_c` grows from 7.6 cm to about 10 cm over three revolutions).

The straight segment A → B of circulation :math:`\Gamma` induces at P, with
:math:`\mathbf r_1 = P - A`, :math:`\mathbf r_2 = P - B`, :math:`\mathbf r_0 = B - A`
(Katz & Plotkin 2001), desingularized with the core profile of Vatistas, Kozel & Mih 1991 of
exponent n (n = 2, Bhagwat & Leishman's 2002 choice, the default; n = 1, Scully 1975):

.. math::

    \mathbf v = \frac{\Gamma}{4\pi}\,
    \frac{\mathbf r_1\times\mathbf r_2\;\mathbf r_0\cdot(\hat{\mathbf r}_1 - \hat{\mathbf r}_2)}
    {|\mathbf r_0|^2\,(r_c^{2n} + h^{2n})^{1/n}},\qquad h = \frac{|\mathbf r_1\times\mathbf r_2|}{|\mathbf r_0|},

which for :math:`r_c = 0` is the singular Biot--Savart segment and, for an infinite line,
gives Vatistas' swirl :math:`v_\theta = \Gamma h/(2\pi(r_c^{2n} + h^{2n})^{1/n})`.

Output
------
:func:`wake_inflow`: :math:`\lambda_w(\psi_k, r_s) = -v_z/(\Omega R)` at the strips of blade 0
(at their trimmed heights) for the N azimuths of the simulation samples; the other blades see
the same function of their own azimuth (4-fold symmetry of the periodic state; checked by the
tests with ``all_blades=True``).  :class:`HarmonicInflow` keeps only the azimuthal harmonics
:math:`2 \le k < N/2` of the table at every strip -- the mean and the 1/rev part are those
Pitt--Peters carries already -- and evaluates them at any azimuth by trigonometric interpolation
(exact at the table samples, periodic, smooth for the RK4 sub-stages).

Cost: one table (140 azimuths x 20 strips, 4 blades x 3 revolutions of 5° segments) takes
0.5 s (1.0 s with 2.57° segments); measurements in :mod:`plants.bo105` ("Prescribed wake").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from periodic import InvalidArgumentError
from periodic.validation import integer, nonnegative_number, positive_number, real_number

__all__ = [
    "LAMB_CONSTANT",
    "PrescribedWake",
    "WakeSource",
    "HarmonicInflow",
    "segment_velocity",
    "squire_core_radius",
    "tip_circulation",
    "wake_nodes",
    "wake_inflow",
]

#: Lamb--Oseen constant :math:`\alpha_L` of Squire's core growth.
LAMB_CONSTANT = 1.25643
_PAIR_BUDGET = 400_000  # segment-point pairs per vectorized block (memory ~ 10 arrays of 3 x this)


@dataclass(frozen=True)
class PrescribedWake:
    r"""Parameters of the prescribed tip-vortex wake (module docstring).

    Attributes
    ----------
    revolutions : float
        Largest wake age, revolutions (default 3: the 4/rev hub loads change by 0.5 % from 2 to 3
        and by 0.1 % from 3 to 5 revolutions, :mod:`plants.bo105` "Prescribed wake").
    age_step_deg : float
        Wake-age step :math:`\Delta\zeta` between the nodes, degrees (default 5°: within 2 % of
        the 2.57° = 1/140 rev step on the 4/rev F_Z, 0.4 % on the moments, at half the cost).
    core_diameter : float
        Initial core diameter in chords (Brillante et al. 2016: 0.5).
    kernel_exponent : int
        Vatistas exponent n of the desingularized kernel (2: Bhagwat & Leishman; 1: Scully).
    onset_deg : float
        Wake age at which the far wake starts, degrees (Brillante et al. 2016: 30°).
    tip_fraction : float
        :math:`\Gamma_\text{tip}` / peak outer bound circulation (Brillante et al. 2016: 0.8).
    outer_start : float
        r/R where the "outer portion" of the blade begins (assumed 0.5).
    viscosity : float
        Kinematic viscosity of air, m²/s (ISA sea level).
    squire_a1 : float
        :math:`a_1` of Squire's eddy-viscosity factor :math:`\delta = 1 + a_1\Gamma/\nu`.
    lowest_harmonic : int
        Lowest azimuthal harmonic of :math:`\lambda_w` added to the strip inflow (2: the mean and
        1/rev are Pitt--Peters').
    max_passes, tolerance : int, float
        Fixed-point passes trim -> circulation -> wake -> trim, until the 4/rev hub loads change
        by less than ``tolerance`` (relative) between two passes.
    """

    revolutions: float = 3.0
    age_step_deg: float = 5.0
    core_diameter: float = 0.5
    kernel_exponent: int = 2
    onset_deg: float = 30.0
    tip_fraction: float = 0.8
    outer_start: float = 0.5
    viscosity: float = 1.46e-5
    squire_a1: float = 2.0e-4
    lowest_harmonic: int = 2
    max_passes: int = 8
    tolerance: float = 0.01

    def __post_init__(self):
        for name in ("revolutions", "age_step_deg", "core_diameter", "tip_fraction", "viscosity", "tolerance"):
            positive_number(name, getattr(self, name))
        if not 0.0 <= real_number("onset_deg", self.onset_deg) < 360.0 * self.revolutions - self.age_step_deg:
            raise InvalidArgumentError("onset_deg", "must lie in [0, wake length - one age step)")
        if not 0.0 <= real_number("outer_start", self.outer_start) < 1.0:
            raise InvalidArgumentError("outer_start", f"must lie in [0, 1), got {self.outer_start!r}")
        nonnegative_number("squire_a1", self.squire_a1)
        for name, least in (("kernel_exponent", 1), ("lowest_harmonic", 0), ("max_passes", 2)):
            integer(name, getattr(self, name), minimum=least)

    @property
    def ages(self) -> np.ndarray:
        r"""Node ages :math:`\zeta_j = \zeta_\text{on} + j\Delta\zeta \le 2\pi\,\text{revolutions}`, rad."""
        step = np.deg2rad(self.age_step_deg)
        onset = np.deg2rad(self.onset_deg)
        count = int(np.floor((2.0 * np.pi * self.revolutions - onset) / step + 1e-9))
        return onset + step * np.arange(count + 1)


@dataclass(frozen=True, eq=False)
class WakeSource:
    r"""The trimmed rotor the wake is built from (blade 0 over one revolution, N samples).

    Attributes
    ----------
    radius, chord, omega : float
        R (m), c (m), :math:`\Omega` (rad/s).
    n_blades : int
    mu, climb, induced, drees_kx : float
        :math:`\mu`, :math:`\lambda_c = \mu\tan\alpha_s`, mean induced inflow :math:`\lambda_0`
        and the Drees gradient :math:`k_x` (descent of the prescribed wake).
    strip_radii : ndarray, shape (S,)
        Radii of the evaluation points (the strips), m.
    strip_heights : ndarray, shape (N, S)
        Height of the strips above the hub plane at :math:`\psi_k = 2\pi k/N`, m.
    tip_height : ndarray, shape (N,)
        Height of the blade tip, m (the tip path).
    tip_circulation : ndarray, shape (N,)
        :math:`\Gamma_\text{tip}(\psi_k)`, m²/s (:func:`tip_circulation`).
    """

    radius: float
    chord: float
    omega: float
    n_blades: int
    mu: float
    climb: float
    induced: float
    drees_kx: float
    strip_radii: np.ndarray
    strip_heights: np.ndarray
    tip_height: np.ndarray
    tip_circulation: np.ndarray

    def __post_init__(self):
        for name in ("radius", "chord", "omega", "mu"):  # mu > 0: it convects the prescribed wake
            positive_number(name, getattr(self, name))
        integer("n_blades", self.n_blades, minimum=1)
        N = np.shape(self.tip_height)[0] if np.ndim(self.tip_height) == 1 else -1
        if N < 1 or np.shape(self.tip_circulation) != (N,):
            raise InvalidArgumentError("tip_circulation", "tip_height and tip_circulation must be (N,) arrays")
        if np.shape(self.strip_heights) != (N, np.size(self.strip_radii)) or np.ndim(self.strip_radii) != 1:
            raise InvalidArgumentError("strip_heights", f"must have shape (N, S) = ({N}, {np.size(self.strip_radii)})")
        if N % self.n_blades:
            raise InvalidArgumentError("tip_height", f"N = {N} samples must be a multiple of n_blades")

    @property
    def samples(self) -> int:
        return int(np.shape(self.tip_height)[0])


def segment_velocity(points, starts, ends, circulation, core_radius=0.0, *, exponent: int = 2) -> np.ndarray:
    r"""Velocity induced at ``points`` by straight vortex segments (module docstring formula).

    Parameters
    ----------
    points : array_like, shape (..., P, 3)
    starts, ends : array_like, shape (..., M, 3)
        Segment end points A and B; the circulation is positive about A -> B (right hand).
    circulation : array_like, shape (..., M)
        :math:`\Gamma`, m²/s.
    core_radius : array_like, shape (..., M) or scalar
        :math:`r_c` (0: the singular Biot--Savart segment).
    exponent : int
        Vatistas n (2: Bhagwat & Leishman; 1: Scully).

    Returns
    -------
    ndarray, shape (..., P, 3)
        Sum over the segments.  Points on a singular filament (or its extension) get no
        contribution from it; a cored filament induces zero velocity on its own axis.
    """
    P = np.asarray(points, dtype=float)[..., :, None, :]
    A = np.asarray(starts, dtype=float)[..., None, :, :]
    B = np.asarray(ends, dtype=float)[..., None, :, :]
    gamma = np.asarray(circulation, dtype=float)[..., None, :]
    rc = np.asarray(core_radius, dtype=float)
    rc = rc[..., None, :] if rc.ndim else rc
    n = int(exponent)
    r1, r2 = P - A, P - B
    r0 = B - A
    cross = np.cross(r1, r2)
    c2 = np.einsum("...i,...i->...", cross, cross)
    l2 = np.einsum("...i,...i->...", r0, r0)
    tiny = 1e-300
    n1 = np.sqrt(np.maximum(np.einsum("...i,...i->...", r1, r1), tiny))
    n2 = np.sqrt(np.maximum(np.einsum("...i,...i->...", r2, r2), tiny))
    along = (np.einsum("...i,...i->...", r0, r1) / n1) - (np.einsum("...i,...i->...", r0, r2) / n2)
    h2 = c2 / l2
    denom = l2 * (rc ** (2 * n) + h2**n) ** (1.0 / n)
    num = gamma * along
    scale = np.divide(num, 4.0 * np.pi * denom, out=np.zeros(np.broadcast(num, denom).shape), where=denom > 0)
    return np.einsum("...pm,...pmi->...pi", scale, cross)


def squire_core_radius(age, initial_radius: float, circulation, omega: float, *, viscosity: float = 1.46e-5,
                       a1: float = 2.0e-4) -> np.ndarray:
    r"""Squire's core radius :math:`\sqrt{r_{c0}^2 + 4\alpha_L\delta\nu\zeta/\Omega}`.

    :math:`\delta = 1 + a_1|\Gamma|/\nu` (Squire 1965; Bhagwat & Leishman 2002).

    Parameters
    ----------
    age : array_like
        Wake age :math:`\zeta`, rad.
    initial_radius : float
        :math:`r_{c0}`, m.
    circulation : array_like
        Vortex strength (broadcast with ``age``), m²/s.
    omega : float
        Rotor speed, rad/s.
    viscosity, a1 : float
        :math:`\nu` (m²/s) and Squire's :math:`a_1`.
    """
    delta = 1.0 + a1 * np.abs(np.asarray(circulation, dtype=float)) / viscosity
    return np.sqrt(initial_radius**2 + 4.0 * LAMB_CONSTANT * delta * viscosity * np.asarray(age, dtype=float) / omega)


def tip_circulation(
    circulation, radii, radius: float, *, fraction: float = 0.8, outer_start: float = 0.5
) -> np.ndarray:
    r"""Tip-vortex strength :math:`\Gamma_\text{tip} = f\max_{r \ge r_o R}\Gamma(r)` (Brillante et al. 2016, Sec. 2.2).

    Parameters
    ----------
    circulation : array_like, shape (..., S)
        Bound circulation :math:`L'/(\rho U)` at the strips, m²/s.
    radii : array_like, shape (S,)
        Strip radii, m.
    radius : float
        R, m.
    fraction, outer_start : float
        f (0.8) and :math:`r_o` (the outer portion starts at :math:`r_oR`).
    """
    G = np.asarray(circulation, dtype=float)
    outer = np.asarray(radii, dtype=float) >= outer_start * radius
    if not np.any(outer):
        raise InvalidArgumentError("outer_start", "no strip lies on the outer portion of the blade")
    return fraction * G[..., outer].max(axis=-1)


def _periodic(samples: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """Periodic linear interpolation of samples at psi_k = 2 pi k / N."""
    N = samples.shape[0]
    grid = 2.0 * np.pi * np.arange(N) / N
    return np.interp(np.mod(psi, 2.0 * np.pi), grid, samples, period=2.0 * np.pi)


def wake_nodes(wake: PrescribedWake, source: WakeSource, psi) -> tuple[np.ndarray, np.ndarray]:
    r"""Positions and strengths of the tip-vortex nodes when blade 0 is at ``psi`` (module docstring).

    Parameters
    ----------
    wake : PrescribedWake
    source : WakeSource
    psi : array_like, shape (K,)
        Azimuths of blade 0, rad.

    Returns
    -------
    (nodes, gamma) : ndarray (K, N_b, J, 3), ndarray (K, N_b, J)
        Node j of blade b has age ``wake.ages[j]``.
    """
    R, mu, lam0, kx = source.radius, source.mu, source.induced, source.drees_kx
    zeta = wake.ages
    psi = np.asarray(psi, dtype=float)
    rel = psi[:, None, None] + 2.0 * np.pi * np.arange(source.n_blades)[None, :, None] / source.n_blades - zeta
    x0, y0 = R * np.cos(rel), R * np.sin(rel)
    x = x0 + mu * R * zeta
    # age at which the element crosses the rear edge of the disk (x = sqrt(R^2 - y^2))
    rear = np.sqrt(np.maximum(R * R - y0 * y0, 0.0))
    z_cross = np.maximum((rear - x0) / (mu * R), 0.0)
    over = np.minimum(zeta, z_cross)
    descent = lam0 * (over + kx * (x0 * over / R + 0.5 * mu * over**2))
    descent += 2.0 * lam0 * np.maximum(zeta - z_cross, 0.0)
    z = _periodic(source.tip_height, rel) - R * (source.climb * zeta + descent)
    nodes = np.stack((x, np.broadcast_to(y0, x.shape), z), axis=-1)
    return nodes, _periodic(source.tip_circulation, rel)


def wake_inflow(wake: PrescribedWake, source: WakeSource, *, all_blades: bool = False, psi=None) -> np.ndarray:
    r"""Wake-induced inflow ratio :math:`\lambda_w = -v_z/(\Omega R)` at the strips (module docstring).

    Parameters
    ----------
    wake : PrescribedWake
    source : WakeSource
    all_blades : bool
        Evaluate on every blade (for the symmetry check) instead of blade 0 only.
    psi : array_like, shape (K,), optional
        Azimuths of blade 0; default the N samples :math:`2\pi k/N` of ``source``.  At other
        azimuths the strip heights are interpolated periodically.

    Returns
    -------
    ndarray, shape (K, S), or (K, N_b, S) with ``all_blades``
    """
    if not isinstance(wake, PrescribedWake):
        raise InvalidArgumentError("wake", f"must be a PrescribedWake, got {type(wake).__name__}")
    if not isinstance(source, WakeSource):
        raise InvalidArgumentError("source", f"must be a WakeSource, got {type(source).__name__}")
    N = source.samples
    psi = 2.0 * np.pi * np.arange(N) / N if psi is None else np.atleast_1d(np.asarray(psi, dtype=float))
    if psi.ndim != 1 or not np.all(np.isfinite(psi)):
        raise InvalidArgumentError("psi", "must be a finite 1-D array of azimuths")
    nb = source.n_blades if all_blades else 1
    r = np.asarray(source.strip_radii, dtype=float)
    S = r.size
    blade_psi = psi[:, None] + 2.0 * np.pi * np.arange(nb) / source.n_blades  # (K, nb)
    heights = np.stack([_periodic(np.asarray(source.strip_heights)[:, s], blade_psi) for s in range(S)], axis=-1)
    points = np.stack(
        (r * np.cos(blade_psi)[..., None], r * np.sin(blade_psi)[..., None], heights), axis=-1
    ).reshape(psi.size, nb * S, 3)

    nodes, gamma = wake_nodes(wake, source, psi)
    starts = nodes[:, :, :-1].reshape(psi.size, -1, 3)
    ends = nodes[:, :, 1:].reshape(psi.size, -1, 3)
    g = 0.5 * (gamma[:, :, :-1] + gamma[:, :, 1:])
    mid_age = 0.5 * (wake.ages[:-1] + wake.ages[1:])
    core = squire_core_radius(mid_age, 0.5 * wake.core_diameter * source.chord, g, source.omega,
                              viscosity=wake.viscosity, a1=wake.squire_a1)
    g, core = g.reshape(psi.size, -1), core.reshape(psi.size, -1)
    block = max(1, _PAIR_BUDGET // (points.shape[1] * starts.shape[1]))
    vz = np.empty((psi.size, nb * S))
    for k0 in range(0, psi.size, block):
        sl = slice(k0, k0 + block)
        v = segment_velocity(points[sl], starts[sl], ends[sl], g[sl], core[sl], exponent=wake.kernel_exponent)
        vz[sl] = v[..., 2]
    lam = -vz / (source.omega * source.radius)
    return lam.reshape(psi.size, nb, S) if all_blades else lam


@dataclass(frozen=True, eq=False)
class HarmonicInflow:
    r"""The azimuthal harmonics :math:`k_\text{lo} \le k < N/2` of a periodic inflow table, per strip.

    :math:`\lambda_h(\psi, r_s) = \sum_k a_{ks}\cos k\psi + b_{ks}\sin k\psi` with the discrete
    Fourier coefficients of the N-sample table (the Nyquist term k = N/2 is dropped, so the sum is
    real and the trigonometric interpolant of the kept harmonics is exact at the samples).

    Attributes
    ----------
    orders : ndarray, shape (K,)
    cos, sin : ndarray, shape (K, S)
    """

    orders: np.ndarray
    cos: np.ndarray
    sin: np.ndarray

    @classmethod
    def from_table(cls, table, lowest: int = 2) -> "HarmonicInflow":
        """Harmonics ``lowest`` .. N/2 - 1 of ``table`` (N, S) sampled at :math:`2\\pi k/N`."""
        T = np.asarray(table, dtype=float)
        if T.ndim != 2 or not np.all(np.isfinite(T)):
            raise InvalidArgumentError("table", f"must be a finite (N, S) array, got shape {T.shape}")
        N = T.shape[0]
        top = (N - 1) // 2
        if isinstance(lowest, bool) or int(lowest) != lowest or not 0 <= lowest <= top:
            raise InvalidArgumentError("lowest", f"must be an integer in [0, {top}], got {lowest!r}")
        c = np.fft.rfft(T, axis=0) / N
        orders = np.arange(int(lowest), top + 1)
        scale = np.where(orders == 0, 1.0, 2.0)[:, None]
        return cls(orders, scale * c[orders].real, -scale * c[orders].imag)

    def __call__(self, psi) -> np.ndarray:
        r""":math:`\lambda_h` at azimuths ``psi`` (any shape), shape ``psi.shape + (S,)``."""
        arg = np.asarray(psi, dtype=float)[..., None] * self.orders
        return np.cos(arg) @ self.cos + np.sin(arg) @ self.sin

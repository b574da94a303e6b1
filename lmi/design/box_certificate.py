r"""A proof, cell by cell, that one sampled-data gain works on a whole mass/damping box.

The robust LMI (:mod:`lmi.design.robust`) guarantees its cost at the corner plants of a
box :math:`[\alpha_0,\alpha_1]\times[\beta_0,\beta_1]` of mass and damping scalings
(:math:`M\to\alpha M`, :math:`D\to\beta D`), and :mod:`lmi.design.box_check` samples the
interior.  This module *proves* stability and an H2 bound on every point of the box.

**Affine family.**  For a :class:`~periodic.systems.MechanicalSystem` the augmented
coefficient of the ZOH sampled-data problem (:mod:`lmi.design.sampled_data`),
:math:`\xi = [x; u]`, is affine in :math:`\theta = (p, r) = (1/\alpha, \beta/\alpha)`:

.. math::

    \mathcal A(t,\theta) = \begin{bmatrix} J & 0\\0 & 0\end{bmatrix}
      + p\,E_p(t) + r\,E_r(t),\quad
    E_p = \begin{bmatrix}0&0&0\\-M^{-1}S&0&M^{-1}Q_u\\0&0&0\end{bmatrix},\
    E_r = \begin{bmatrix}0&0&0\\0&-M^{-1}D&0\\0&0&0\end{bmatrix},

with :math:`J = [[0, I],[0, 0]]` and the disturbance input :math:`B_1 = p\,[0; M^{-1}Q_w]`.
A cell of the :math:`(\alpha,\beta)` box is enclosed in the :math:`(p,r)` rectangle spanned
by the extremes of :math:`1/\alpha` and :math:`\beta/\alpha` at its corners -- a
*conservative* enclosure (the image of the cell is a curved quadrilateral inside it).

**Taylor models.**  Each sampling step :math:`[t_k, t_{k+1}]` is split into L substeps.
The substep transitions of :math:`\mathcal A(\cdot,\theta)` are expanded at the cell
centre :math:`\theta_c`: along a direction :math:`v` (coefficient :math:`E_v = v_pE_p + v_rE_r`)
the transition of the block-triangular generator

.. math::

    \begin{bmatrix}\mathcal A & E_v & 0\\ 0&\mathcal A&E_v\\0&0&\mathcal A\end{bmatrix}

holds :math:`\Phi` on its diagonal, :math:`\partial_v\Phi` in block (1,2) and
:math:`\tfrac12\partial_v^2\Phi` in block (1,3) (the first terms of the Dyson series; Van
Loan 1978), so the directions :math:`e_p, e_r, e_p+e_r` give value, gradient and Hessian
to the accuracy of the Magnus integrator (:func:`transition_taylor`).  The product rule
composes them exactly into the second-order models of every partial transition
:math:`\Phi(s_i, s_j)` of a step, the step transition :math:`[[A_{d,k}, B_{d,k}],[0, I]]`
among them.  The rest of the Dyson series over an interval of length :math:`\ell` is
bounded in a constant weighted norm :math:`\|W\cdot W^{-1}\|_2`,
:math:`W = \mathrm{blkdiag}(\bar S^{1/2}, (\alpha_c\bar M)^{1/2}, c_u I)` (energy-like
scaling at the time-mean stiffness and the box-centre mass, :math:`c_u` a control
scaling): with :math:`\mu \ge \sup_t\mu_2(W\mathcal A(t,\theta_c)W^{-1})` (logarithmic
norm, taken :math:`\ge 0`) and :math:`\varepsilon = h_p\sup_t\|WE_pW^{-1}\| + h_r\sup_t\|WE_rW^{-1}\|`
(:math:`h_p, h_r` the half-widths of the rectangle), the degree-j terms are at most
:math:`e^{\mu\ell}(\varepsilon\ell)^j/j!`, so (Gronwall)

.. math::

    \|\Phi - T_2\| \le e^{\mu \ell}\sum_{j\ge3}\frac{(\varepsilon \ell)^j}{j!}
      \le e^{\mu \ell}\,\frac{(\varepsilon \ell)^3}{6}\,e^{\varepsilon \ell},

(:math:`\mu\ell, \varepsilon\ell` summed over the substeps).  The suprema over t are
estimated on a grid of ``grid_points`` points per substep and inflated by the largest
change between neighbouring grid points (for the smooth periodic coefficients of
mechanical models this overestimates the grid error about twofold) -- this is the one
step that is an estimate, not a proof; it multiplies :math:`|\delta|^3`, so a generous
estimate costs little.  The integrator's error estimate (times ten) is added.

A model :math:`Z(\delta)` = affine part + remainder of norm :math:`\le\rho`: the
second-order term is bounded by :math:`\tfrac12\|H_{pp}\|h_p^2 + \|H_{pr}\|h_ph_r +
\tfrac12\|H_{rr}\|h_r^2` and joins the Dyson bound in :math:`\rho`.  The closed-loop step
:math:`\tilde A_k = \tilde\Phi_k[:n,:]\,[I; c_uK_kW_x^{-1}]` is such a model.

**Lyapunov certificate.**  With :math:`P_k \succ 0` (from the centre's closed-loop periodic
Lyapunov equation, :func:`periodic.equations.discrete_lyapunov.periodic_lyapunov_reverse`,
plus an inflation :math:`cP^{(I)}` whose size comes from a fixed-point estimate of the
perturbation), the Schur complement

.. math::

    S_k(\delta) = P_k - \sum_l Z_{k,l}(\delta)^T\hat{\mathcal G}_{k,l}Z_{k,l}(\delta)/T
                - \tilde A_k(\delta)^TP_{k+1}\tilde A_k(\delta),\qquad
    Z_{k,l} = \tilde\Phi(s_{k,l},t_k)[I; c_uK_kW_x^{-1}],

is matrix-concave in the affine parts, so :math:`\lambda_{\min}(S_k)` is concave and its
minimum over the rectangle is attained at a vertex.  A remainder of norm :math:`\rho` in
a term :math:`Z^TMZ` adds at most :math:`2\|M\|^{1/2}\rho\max_v\|M^{1/2}Z(\delta_v)\| +
\|M\|\rho^2`.  If at every step the vertex minimum of :math:`\lambda_{\min}(S_k)` exceeds
the sum of these plus a rounding margin, then :math:`P_k \succ A_{cl,k}^TP_{k+1}A_{cl,k} +
[I;K_k]^T\mathcal G_k[I;K_k]/T` for every plant of the cell, because the step cost is
:math:`\mathcal G_k = \sum_l\Phi(s_l,t_k)^T\mathcal G_{k,l}\Phi(s_l,t_k)` with the substep
costs :math:`\mathcal G_{k,l} \preceq \hat{\mathcal G}_{k,l}` (centre value plus a
first-order Dyson bound times I; small, since a substep is short).  So the loop is
asymptotically stable on the cell, its observability gramian is below P, and

.. math::

    J^2 \le \sum_k \operatorname{tr}(V_kP_{k+1}) + q_k/T,\quad
    \operatorname{tr}(V_kP) = \sum_l\operatorname{tr}(\hat V_{k,l}\Phi_x(t_{k+1},s_{l+1})^TP\,\Phi_x(t_{k+1},s_{l+1})),

    q_k = \sum_l q_{k,l} + \sum_{l<i}\operatorname{tr}(\hat V_{k,l}\Phi_x(s_i,s_{l+1})^T
          \hat{\mathcal G}^x_{k,i}\Phi_x(s_i,s_{l+1}))

(the sampled-data H2 norm of :mod:`lmi.design.sampled_data`, mean convention; the
substep noise :math:`V_{k,l} = p^2\tilde V_{k,l}` is bounded with :math:`p \le p_c + h_p`
and a first-order Dyson bound; each trace is convex in the affine part, so its maximum
over the rectangle is at a vertex, plus the remainder terms).  The spectral radius: the
same certificate for :math:`A_{cl}/r` without the cost proves :math:`\rho(\text{monodromy})
< r^N`; r is bisected per cell.

A cell that fails is bisected (both axes) down to ``max_depth``; a cell whose centre loop
is itself unstable is disproved and reported at once, without refinement.  The cost per
cell is dominated by four transition computations of size 3(n+m) (three Taylor chains,
one Van Loan system), whatever the cell size; the number of cells grows like
:math:`4^{depth}`, and the depth needed falls with N (the remainder per step shrinks like
:math:`h^3`, the margin per step like h).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

from periodic.analysis.floquet import floquet
from periodic.equations.continuous_lyapunov import gramian_increments
from periodic.equations.discrete_lyapunov import periodic_lyapunov_reverse
from periodic.errors import InvalidArgumentError, SelfCheckError
from periodic.linalg.sensitivity import transition_taylor
from periodic.systems import DiscretePeriodicSystem, MechanicalSystem
from periodic.validation import integer, real_number

__all__ = ["BoxCertificate", "CertifiedCell", "UnprovedCell", "AffineMechanicalFamily", "certify_box"]

_EPS = np.finfo(float).eps


# -- the affine family -------------------------------------------------------------------

@dataclass(frozen=True)
class AffineMechanicalFamily:
    r"""The ZOH-augmented coefficient of a mechanical model, affine in :math:`(p, r)`.

    ``J(t)``, ``Ep(t)``, ``Er(t)`` are the (n+m)-square pieces of
    :math:`\mathcal A = J + pE_p + rE_r` (module docstring), ``Bw(t)`` the disturbance input
    per unit p, ``C`` = :math:`[C_z\ D_{zu}]` (constant or callable), all vectorized
    over t.
    """

    mechanical: MechanicalSystem
    n: int
    m: int

    @classmethod
    def of(cls, mechanical: MechanicalSystem) -> "AffineMechanicalFamily":
        """Check the model and wrap it (a typed error naming ``mechanical`` if unsupported)."""
        if not isinstance(mechanical, MechanicalSystem):
            raise InvalidArgumentError(
                "mechanical", f"must be a MechanicalSystem (M, D, S data that mass/damping scale), got {type(mechanical).__name__}"
            )
        if mechanical.Qu.shape[1] == 0:
            raise InvalidArgumentError("mechanical", "has no control inputs (Qu has no columns)")
        if mechanical.Qw.shape[1] == 0 or mechanical.Cz is None:
            raise InvalidArgumentError("mechanical", "needs disturbance inputs Qw and a performance output Cz (an H2 problem)")
        return cls(mechanical, 2 * mechanical.ndof, mechanical.Qu.shape[1])

    def _parts(self, t):
        mech, nd = self.mechanical, self.mechanical.ndof
        t = np.atleast_1d(np.asarray(t, dtype=float))
        Mi = np.linalg.solve(mech.M(t), np.concatenate([mech.S(t), mech.D(t), mech.Qu(t), mech.Qw(t)], axis=-1))
        return t, Mi[..., :nd], Mi[..., nd : 2 * nd], Mi[..., 2 * nd : 2 * nd + self.m], Mi[..., 2 * nd + self.m :]

    def generators(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(J, Ep, Er)`` at the times t, each of shape (len(t), n+m, n+m)."""
        t, MS, MD, MQu, _ = self._parts(t)
        nd, n = self.mechanical.ndof, self.n
        shape = t.shape + (n + self.m, n + self.m)
        J, Ep, Er = np.zeros(shape), np.zeros(shape), np.zeros(shape)
        J[..., :nd, nd:n] = np.eye(nd)
        Ep[..., nd:n, :nd] = -MS
        Ep[..., nd:n, n:] = MQu
        Er[..., nd:n, nd:n] = -MD
        return J, Ep, Er

    def coefficient(self, theta) -> Callable:
        """The vectorized generator :math:`t \\mapsto \\mathcal A(t, \\theta)`."""
        p, r = float(theta[0]), float(theta[1])

        def F(t):
            J, Ep, Er = self.generators(t)
            out = J + p * Ep + r * Er
            return out if np.ndim(t) else out[0]

        return F

    def disturbance(self, t) -> np.ndarray:
        """:math:`[0; M^{-1}Q_w]` (per unit p), shape (len(t), n, mw)."""
        t, _, _, _, MQw = self._parts(t)
        out = np.zeros(t.shape + (self.n, MQw.shape[-1]))
        out[..., self.mechanical.ndof :, :] = MQw
        return out

    def output(self, t) -> np.ndarray:
        """:math:`[C_z\\ D_{zu}]`, shape (len(t), pz, n+m)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        Cz = self.mechanical.Cz(t)
        Dzu = self.mechanical.Dzu(t) if self.mechanical.Dzu is not None else np.zeros(Cz.shape[:-1] + (self.m,))
        return np.concatenate([Cz, Dzu], axis=-1)


# -- results -------------------------------------------------------------------------------

@dataclass(frozen=True)
class CertifiedCell:
    r"""One cell :math:`[\alpha_0,\alpha_1]\times[\beta_0,\beta_1]` proved for every parameter in it.

    Attributes
    ----------
    alpha, beta : tuple of float
    depth : int
        Bisection level (0 = the whole box).
    h2_bound : float
        Upper bound of the sampled-data H2 norm (mean convention) on the whole cell.
    spectral_radius_bound : float
        Upper bound of the closed-loop monodromy spectral radius on the whole cell.
    remainder : float
        Largest remainder bound :math:`\rho_k` of the affine model (weighted norm).
    """

    alpha: tuple
    beta: tuple
    depth: int
    h2_bound: float
    spectral_radius_bound: float
    remainder: float

    def to_dict(self) -> dict:
        return {
            "alpha": list(self.alpha), "beta": list(self.beta), "depth": self.depth, "h2_bound": self.h2_bound,
            "spectral_radius_bound": self.spectral_radius_bound, "remainder": self.remainder,
        }


@dataclass(frozen=True)
class UnprovedCell:
    """A cell left unproved at the depth limit, or disproved by an unstable centre.

    Attributes
    ----------
    alpha, beta : tuple of float
    depth : int
    reason : str
    centre_spectral_radius : float
        The closed-loop spectral radius at the cell's centre (>= 1: disproved).
    """

    alpha: tuple
    beta: tuple
    depth: int
    reason: str
    centre_spectral_radius: float

    def to_dict(self) -> dict:
        return {
            "alpha": list(self.alpha), "beta": list(self.beta), "depth": self.depth, "reason": self.reason,
            "centre_spectral_radius": self.centre_spectral_radius,
        }


@dataclass(frozen=True)
class BoxCertificate:
    r"""Cell certificate of one gain over a mass/damping box (module docstring for the proof).

    Assumptions (stated once, for every cell): the plants are
    ``mechanical.to_state_space(alpha, beta)`` under the ZOH sampled-data discretization of
    :func:`lmi.design.sampled_data.sampled_data_plant` (H2 in its mean convention); a cell
    is enclosed in a :math:`(1/\alpha, \beta/\alpha)` rectangle (conservative); the
    suprema over t of a logarithmic norm and of coefficient norms are estimated on a time
    grid and inflated (the one estimated step); integration errors are the Magnus
    integrator's estimate, times ten; rounding is covered by a margin of
    :math:`64\,\epsilon\,n` times the size of the tested matrices.

    Attributes
    ----------
    box : dict
        ``{"alpha": (lo, hi), "beta": (lo, hi)}``.
    steps : int
        N, samples per period.
    max_depth : int
    cells : tuple of CertifiedCell
        The certified region.
    unproved : tuple of UnprovedCell
    h2_bound : float
        Worst certified H2 bound over the certified cells (inf if none).
    spectral_radius_bound : float
        Largest certified spectral-radius bound over the certified cells (inf if none).
    cells_tried : int
        Cells examined (certified, refined or unproved).
    time_s : float
    """

    box: dict
    steps: int
    max_depth: int
    cells: tuple
    unproved: tuple
    h2_bound: float
    spectral_radius_bound: float
    cells_tried: int
    time_s: float

    @property
    def certified(self) -> bool:
        """Every point of the box is proved stable with the H2 bound (no unproved cell)."""
        return not self.unproved and bool(self.cells)

    @property
    def depth(self) -> int:
        """Deepest bisection level among the cells."""
        return max((c.depth for c in self.cells + self.unproved), default=0)

    def to_dict(self) -> dict:
        def num(x):
            return float(x) if math.isfinite(x) else None

        return {
            "box": {k: list(v) for k, v in self.box.items()},
            "steps": self.steps,
            "certified": self.certified,
            "h2_bound": num(self.h2_bound),
            "spectral_radius_bound": num(self.spectral_radius_bound),
            "counts": {
                "certified": len(self.cells), "unproved": len(self.unproved), "tried": self.cells_tried,
                "depth": self.depth, "max_depth": self.max_depth,
            },
            "certified_region": [c.to_dict() for c in self.cells],
            "unproved_cells": [c.to_dict() for c in self.unproved],
            "time_s": self.time_s,
            "method": "cell certificate: second-order Taylor model in (1/alpha, beta/alpha) with a Dyson remainder, "
            "vertex Lyapunov check (lmi.design.box_certificate)",
        }


# -- the certificate -----------------------------------------------------------------------

def _grid_sup(values: np.ndarray) -> float:
    """Largest value on a time grid, inflated by the largest change between neighbours."""
    values = np.asarray(values, dtype=float)
    jump = float(np.max(np.abs(np.diff(values)))) if values.size > 1 else 0.0
    return float(np.max(values)) + jump


def _spd_root(X: np.ndarray) -> np.ndarray:
    w, v = np.linalg.eigh(0.5 * (X + X.T))
    w = np.maximum(np.abs(w), 1e-9 * max(np.max(np.abs(w)), 1e-300))
    return (v * np.sqrt(w)) @ v.T


def _norm2(X: np.ndarray) -> np.ndarray:
    return np.linalg.norm(X, 2, axis=(-2, -1))


def _third_order(x: float) -> float:
    r""":math:`\sum_{j\ge3}x^j/j! \le x^3e^x/6`."""
    return x**3 * math.exp(x) / 6.0


class _Box:
    """Everything of the certificate that does not depend on the cell."""

    def __init__(self, family, K, steps, substeps, box, grid_points, rtol):
        self.family, self.K, self.N, self.L, self.rtol = family, K, steps, substeps, rtol
        mech = family.mechanical
        self.T = mech.period
        n, m = family.n, family.m
        self.n, self.m = n, m
        self.grid = np.linspace(0.0, self.T, steps * substeps + 1)  # the substep grid
        self.tau = self.T / (steps * substeps)
        self.breakpoints = mech.breakpoints
        self.initial_steps = 2  # raised to half the Magnus steps of the first cell (saves doublings)
        # weighted coordinates: energy-like at the mean stiffness and the box-centre mass
        ts = np.linspace(0.0, self.T, 256, endpoint=False)
        nd = mech.ndof
        Wx = np.zeros((n, n))
        Wx[:nd, :nd] = _spd_root(np.mean(mech.S(ts), axis=0))
        Wx[nd:, nd:] = _spd_root(0.5 * sum(box["alpha"]) * np.mean(mech.M(ts), axis=0))
        self.Wx, self.Wx_inv = Wx, np.linalg.inv(Wx)
        # a fine time grid on every substep for the suprema over t
        self.tt = np.stack([np.linspace(a, b, grid_points) for a, b in zip(self.grid[:-1], self.grid[1:])])
        J, Ep, Er = family.generators(self.tt.ravel())
        shape = self.tt.shape + J.shape[-2:]
        self.J, self.Ep, self.Er = J.reshape(shape), Ep.reshape(shape), Er.reshape(shape)
        Bw = family.disturbance(self.tt.ravel()).reshape(self.tt.shape + (n, -1))
        C = family.output(self.tt.ravel()).reshape(self.tt.shape + (-1, n + m))
        self.cu = self._control_scaling(box)
        W = np.eye(n + m)
        W[:n, :n] = Wx
        W[n:, n:] *= self.cu
        self.W, self.W_inv = W, np.linalg.inv(W)
        self.nEp = np.array([_grid_sup(_norm2(W @ e @ self.W_inv)) for e in self.Ep])
        self.nEr = np.array([_grid_sup(_norm2(W @ e @ self.W_inv)) for e in self.Er])
        self.nBw = np.array([_grid_sup(_norm2(Wx @ b)) for b in Bw])
        self.nC = np.array([_grid_sup(_norm2(c @ self.W_inv)) for c in C])
        self.nCz = np.array([_grid_sup(_norm2(c[..., :n] @ self.Wx_inv)) for c in C])
        self.rank_w = min(C.shape[-2], Bw.shape[-1])
        # the closed-loop input map xi_k = [x_k; K_k x_k] in the weighted coordinates
        self.Y = np.concatenate([np.broadcast_to(np.eye(n), (steps, n, n)), self.cu * K @ self.Wx_inv], axis=1)

    def _control_scaling(self, box) -> float:
        """c_u balancing the control column of the log-norm against the size of [I; c_u K]."""
        n = self.n
        B2 = self.Ep[..., :n, n:] * (2.0 / sum(box["alpha"]))
        b = float(np.max(_norm2(self.Wx @ B2)))
        k = float(np.max(_norm2(self.K @ self.Wx_inv)))
        return math.sqrt(b / k) if b > 0 and k > 0 else 1.0

    def log_norm(self, theta) -> np.ndarray:
        """Per substep, the inflated sup over t of the weighted logarithmic norm at theta (>= 0)."""
        F = self.J + theta[0] * self.Ep + theta[1] * self.Er
        Fs = self.W @ F @ self.W_inv
        mu = np.linalg.eigvalsh(0.5 * (Fs + np.swapaxes(Fs, -1, -2)))[..., -1]
        return np.maximum(np.array([_grid_sup(row) for row in mu]), 0.0)


def _rect(alpha, beta):
    """The (p, r) rectangle enclosing the cell: centre and half-widths."""
    ps = [1.0 / a for a in alpha]
    rs = [b / a for a in alpha for b in beta]
    lo, hi = np.array([min(ps), min(rs)]), np.array([max(ps), max(rs)])
    return 0.5 * (lo + hi), 0.5 * (hi - lo)


@dataclass(frozen=True)
class _Model:
    """A matrix's second-order Taylor model in (dp, dr) and a bound of its remainder."""

    value: np.ndarray
    gradient: tuple
    hessian: tuple

    def then(self, other: "_Model") -> "_Model":
        """The model of ``other @ self`` (apply self first): the product rule to second order."""
        B, A = other, self
        v = B.value @ A.value
        g = tuple(B.gradient[i] @ A.value + B.value @ A.gradient[i] for i in range(2))
        H = tuple(
            tuple(
                B.hessian[i][j] @ A.value + B.gradient[i] @ A.gradient[j] + B.gradient[j] @ A.gradient[i]
                + B.value @ A.hessian[i][j]
                for j in range(2)
            )
            for i in range(2)
        )
        return _Model(v, g, H)

    def map(self, f) -> "_Model":
        """Apply a linear map f to every coefficient."""
        return _Model(f(self.value), tuple(f(x) for x in self.gradient), tuple(tuple(f(x) for x in r) for r in self.hessian))

    def quadratic(self, half) -> float:
        """Bound of the second-order term on the rectangle of half-widths ``half``."""
        hp, hr = half
        H = self.hessian
        return float(0.5 * _norm2(H[0][0]) * hp**2 + _norm2(H[0][1]) * hp * hr + 0.5 * _norm2(H[1][1]) * hr**2)

    def vertices(self, half) -> list:
        """The affine part at the four corners."""
        hp, hr = half
        return [self.value + sp * hp * self.gradient[0] + sr * hr * self.gradient[1] for sp in (-1, 1) for sr in (-1, 1)]


def _mid(Zs):
    """The centre value of an affine model from its four vertex values (their mean)."""
    return 0.25 * sum(Zs)


def _quadratic_term(Zs, M, rho):
    r"""Vertex values of :math:`Z^TMZ` and the bound of what a remainder of norm rho adds.

    :math:`(Z+R)^TM(Z+R) - Z^TMZ \preceq (2\|M\|^{1/2}\rho\max_v\|M^{1/2}Z_v\| + \|M\|\rho^2)I`.
    """
    forms = [np.swapaxes(Z, -1, -2) @ M @ Z for Z in Zs]
    top = max(float(np.linalg.eigvalsh(0.5 * (F + F.T))[-1]) for F in forms)
    nM = float(_norm2(M))
    return forms, 2.0 * math.sqrt(nM) * rho * math.sqrt(max(top, 0.0)) + nM * rho**2


class _Cell:
    """The Taylor models of one cell's steps and of its interval integrals (weighted coordinates).

    Step k is split into L substeps :math:`s_{k,0} = t_k < \\dots < s_{k,L} = t_{k+1}`; the
    substep transitions' Taylor data (one :func:`transition_taylor` call on the substep
    grid) compose exactly (product rule) into the models of every partial transition, and
    the Van Loan integrals of the centre over each substep
    (:func:`periodic.equations.continuous_lyapunov.gramian_increments`) give

    .. math::

        \\mathcal G_k = \\sum_l \\Phi(s_l,t_k)^T\\mathcal G_{k,l}\\Phi(s_l,t_k),\\quad
        \\operatorname{tr}(V_kP) = \\sum_l \\operatorname{tr}(V_{k,l}\\Phi_x(t_{k+1},s_{l+1})^TP\\Phi_x(t_{k+1},s_{l+1})),

        q_k = \\sum_l q_{k,l} + \\sum_{l < i}\\operatorname{tr}(V_{k,l}\\Phi_x(s_i,s_{l+1})^T\\mathcal G^x_{k,i}\\Phi_x(s_i,s_{l+1})),

    with the substep integrals bounded over the cell by first-order Dyson bounds (small:
    a substep is short) and every partial transition by its affine model (a quadratic
    form of it is convex in the parameters: its maximum is at a vertex) plus its
    remainder.
    """

    def __init__(self, bx: _Box, alpha, beta):
        self.bx = bx
        theta, half = _rect(alpha, beta)
        self.theta, self.half = theta, half
        fam, n, tau, N, L = bx.family, bx.n, bx.tau, bx.N, bx.L
        tay = transition_taylor(
            fam.coefficient(theta),
            [lambda t: fam.generators(t)[1], lambda t: fam.generators(t)[2]],
            bx.grid, rtol=bx.rtol, breakpoints=bx.breakpoints, period=bx.T, initial_steps=bx.initial_steps,
        )
        bx.initial_steps = max(bx.initial_steps, tay.steps // 2)
        W, Wi = bx.W, bx.W_inv
        d = n + bx.m
        sub = [
            _Model(W @ tay.value[j] @ Wi, tuple(W @ tay.gradient[i, j] @ Wi for i in range(2)),
                   tuple(tuple(W @ tay.hessian[i, l, j] @ Wi for l in range(2)) for i in range(2)))
            for j in range(N * L)
        ]
        # Dyson data per substep: log-norm and perturbation size, times tau
        mu = bx.log_norm(theta) * tau
        eps = (half[0] * bx.nEp + half[1] * bx.nEr) * tau
        integ = 10.0 * tay.error * float(np.max(_norm2(W @ tay.value @ Wi)))

        def remainder(j0, j1, model):  # remainder of the transition over substeps j0..j1-1
            if j1 <= j0:
                return 0.0
            x = float(np.sum(eps[j0:j1]))
            return model.quadratic(half) + math.exp(float(np.sum(mu[j0:j1]))) * _third_order(x) + (j1 - j0) * integ

        identity = _Model(np.eye(d), (np.zeros((d, d)),) * 2, ((np.zeros((d, d)),) * 2,) * 2)
        # the centre's Van Loan integrals on every substep
        pc = float(theta[0])
        F = fam.coefficient(theta)

        def B_aug(t):
            b = pc * fam.disturbance(t)
            out = np.zeros(b.shape[:-2] + (d, b.shape[-1]))
            out[..., :n, :] = b
            return out if np.ndim(t) else out[0]

        def C_aug(t):
            c = fam.output(t)
            return c if np.ndim(t) else c[0]

        inc = gramian_increments(F, B_aug, C_aug, bx.grid, rtol=bx.rtol, breakpoints=bx.breakpoints, period=bx.T)
        if np.max(np.abs(inc.Phi - tay.value)) > 1e-7 * max(1.0, float(np.max(np.abs(tay.value)))):
            raise SelfCheckError("box certificate: the Taylor model's value disagrees with the Van Loan transition")
        a0 = np.exp(mu)
        b = a0 * np.expm1(eps)
        a = a0 + b
        pmax = abs(pc) + half[0]
        dG = bx.nC**2 * tau * (2.0 * a0 + b) * b
        G0, V0 = Wi.T @ inc.G @ Wi, bx.Wx @ inc.W[:, :n, :n] @ bx.Wx.T  # the centre's, exact
        self.G0, self.V0, self.q0 = G0, V0, float(np.sum(np.clip(inc.q, 0.0, None))) / bx.T
        G = G0 + dG[:, None, None] * np.eye(d)
        dV = tau * (a + a0) * b * bx.nBw**2
        V = (pmax / pc) ** 2 * V0 + pmax**2 * dV[:, None, None] * np.eye(n)
        dq = 0.5 * tau**2 * bx.rank_w * (a + a0) * b * bx.nCz**2 * bx.nBw**2
        self.q_fixed = float(np.sum((pmax / pc) ** 2 * np.clip(inc.q, 0.0, None) + pmax**2 * dq)) / bx.T

        self.steps, self.costs, self.noises, self.pairs = [], [], [], []
        self.rho = np.zeros(N)
        for k in range(N):
            Y = bx.Y[k]
            j0 = k * L
            # prefixes Phi(s_l, t_k), l = 0..L
            pre = [identity]
            for l in range(L):
                pre.append(pre[-1].then(sub[j0 + l]))
            step = pre[L].map(lambda X: X[:n, :] @ Y)
            rho = remainder(j0, j0 + L, pre[L]) * float(_norm2(Y))
            self.rho[k] = rho
            self.steps.append((step.vertices(half), step.value, rho))
            costs = []
            for l in range(L):
                Z = pre[l].map(lambda X: X @ Y)
                rho_l = remainder(j0, j0 + l, pre[l]) * float(_norm2(Y))
                costs.append((Z.vertices(half), G[j0 + l] / bx.T, rho_l, j0 + l))
            self.costs.append(costs)
            # partial transitions Phi_x(s_i, s_j) for j <= i (x block), from every start j
            noises, pairs = [], []
            for l in range(L):
                chain = identity
                start = j0 + l + 1  # the noise of substep l enters at s_{l+1}
                for i in range(l + 1, L + 1):
                    Zx = chain.map(lambda X: X[:n, :n])
                    rho_x = remainder(start, j0 + i, chain)
                    if i < L:
                        pairs.append((Zx.vertices(half), G[j0 + i][:n, :n] / bx.T, rho_x, V[j0 + l], j0 + i, j0 + l))
                    else:
                        noises.append((Zx.vertices(half), rho_x, V[j0 + l], j0 + l))
                    if i < L:
                        chain = chain.then(sub[j0 + i])
            self.noises.append(noises)
            self.pairs.append(pairs)
        # pair terms do not depend on P: the q bound of the cell, once
        self.q = self.q_fixed
        for k in range(N):
            for Zs, M, rho_x, Vl, _, _ in self.pairs[k]:
                forms, extra = _quadratic_term(Zs, M, rho_x)
                self.q += max(float(np.trace(Vl @ f)) for f in forms) + extra * float(np.trace(Vl))
        Acl = [self.steps[k][1] for k in range(N)]
        self.A = np.array(Acl)
        back = np.array([bx.Wx_inv @ A @ bx.Wx for A in Acl])
        self.centre_radius = float(floquet(DiscretePeriodicSystem(back)).spectral_radius)
        # the centre's closed-loop cost (the four vertices average to the centre value)
        self.Qc = np.array([sum(_mid(Zs).T @ M @ _mid(Zs) for Zs, M, _, _ in self.costs[k]) for k in range(N)])

    def centre_h2(self) -> float:
        """The sampled-data H2 norm at the cell centre (same pieces, no perturbation bounds)."""
        N, T = self.A.shape[0], self.bx.T
        Q = np.array([sum(_mid(Zs).T @ self.G0[j] @ _mid(Zs) for Zs, _, _, j in self.costs[k]) / T for k in range(N)])
        P = self._lyapunov(self.A, Q)
        if P is None:
            return math.inf
        n = self.bx.n
        total = self.q0
        for k in range(N):
            Pn = P[(k + 1) % N]
            total += sum(float(np.trace(self.V0[l] @ _mid(Zs).T @ Pn @ _mid(Zs))) for Zs, _, _, l in self.noises[k])
            total += sum(
                float(np.trace(self.V0[l] @ _mid(Zs).T @ self.G0[i][:n, :n] @ _mid(Zs))) / T
                for Zs, _, _, _, i, l in self.pairs[k]
            )
        return math.sqrt(max(total, 0.0))

    def check(self, P: np.ndarray, with_cost: bool, scale: float = 1.0) -> bool:
        r"""Vertex test of :math:`P_k - \sum_l Z_l^T\hat G_lZ_l - A^TP_{k+1}A \succ 0` on the whole cell."""
        if np.any(np.linalg.eigvalsh(P)[:, 0] <= 0):
            return False
        N = P.shape[0]
        for k in range(N):
            Zs, _, rho = self.steps[k]
            Pn = P[(k + 1) % N]
            forms, pert = _quadratic_term([Z / scale for Z in Zs], Pn, rho / scale)
            total = list(forms)
            size = float(_norm2(P[k])) + max(float(_norm2(f)) for f in forms)
            if with_cost:
                for Zc, M, rc, _ in self.costs[k]:
                    f2, e2 = _quadratic_term(Zc, M, rc)
                    total = [t + f for t, f in zip(total, f2)]
                    pert += e2
                    size += max(float(_norm2(f)) for f in f2)
            worst = min(float(np.linalg.eigvalsh(0.5 * (S + S.T))[0]) for S in (P[k] - t for t in total))
            if not worst > pert + 64.0 * _EPS * P.shape[1] * size:
                return False
        return True

    def _lyapunov(self, A, Q):
        try:
            return periodic_lyapunov_reverse(A, Q)
        except (ArithmeticError, ValueError):
            return None

    def _noise(self, P) -> float:
        """Upper bound of :math:`\\sum_k\\operatorname{tr}(V_kP_{k+1})` over the cell."""
        N, total = P.shape[0], 0.0
        for k in range(N):
            Pn = P[(k + 1) % N]
            best, extra = None, 0.0
            for Zs, rho_x, Vl, _ in self.noises[k]:
                forms, e = _quadratic_term(Zs, Pn, rho_x)
                vals = np.array([float(np.trace(Vl @ f)) for f in forms])
                best = vals if best is None else best + vals
                extra += e * float(np.trace(Vl))
            total += float(np.max(best)) + extra
        return total

    def h2(self) -> float | None:
        """An H2 bound on the whole cell, or None when the certificate fails."""
        N, n = self.A.shape[0], self.A.shape[1]
        I = np.broadcast_to(np.eye(n), (N, n, n))
        P0, P1 = self._lyapunov(self.A, self.Qc), self._lyapunov(self.A, np.array(I))
        if P0 is None or P1 is None:
            return None
        dist = max(max(float(_norm2(Z - c)) for Z in Zs) + rho for Zs, c, rho in self.steps)
        kappa = float(np.max(2.0 * _norm2(self.A) * dist + dist * dist))
        n0, n1 = float(np.max(_norm2(P0))), float(np.max(_norm2(P1)))
        c_fix = n0 * kappa / max(1.0 - n1 * kappa, 1e-3)
        # the smallest inflation that passes (a larger one only loosens the bound)
        for factor in 4.0 ** np.arange(-8, 4):
            P = P0 + max(factor * c_fix, 1e-9 * n0) * P1
            if self.check(P, True):
                return math.sqrt(self._noise(P) + self.q)
        return None

    def radius(self) -> float:
        """A certified bound of the monodromy spectral radius on the cell (bisection on the step rate).

        Called on a cell whose H2 certificate holds, so 1 is a valid bound to start from.
        """
        N, n = self.A.shape[0], self.A.shape[1]
        I = np.array(np.broadcast_to(np.eye(n), (N, n, n)))
        best = 1.0
        lo, hi = self.centre_radius ** (1.0 / N), 1.0
        for _ in range(14):
            mid = 0.5 * (lo + hi)
            P = self._lyapunov(self.A / mid, I)
            if P is not None and self.check(P, False, mid):
                hi = best = mid
            else:
                lo = mid
        return best**N


def _split(alpha, beta):
    a_mid, b_mid = 0.5 * sum(alpha), 0.5 * sum(beta)
    alphas = [(alpha[0], a_mid), (a_mid, alpha[1])] if alpha[1] > alpha[0] else [alpha]
    betas = [(beta[0], b_mid), (b_mid, beta[1])] if beta[1] > beta[0] else [beta]
    return [(a, b) for a in alphas for b in betas]


def _check_box(box: Mapping) -> dict:
    if not isinstance(box, Mapping) or not box:
        raise InvalidArgumentError("box", f"must map 'alpha' and/or 'beta' to (LO, HI), got {box!r}")
    unknown = set(box) - {"alpha", "beta"}
    if unknown:
        raise InvalidArgumentError(
            "box", f"the cell certificate covers mass/damping scalings 'alpha' and 'beta' only, got {sorted(unknown)}"
        )
    out = {"alpha": (1.0, 1.0), "beta": (1.0, 1.0)}
    for name, bounds in box.items():
        try:
            lo, hi = (float(v) for v in bounds)
        except (TypeError, ValueError):
            raise InvalidArgumentError("box", f"{name}: need a pair of numbers (LO, HI), got {bounds!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise InvalidArgumentError("box", f"{name}: need finite LO <= HI, got ({lo}, {hi})")
        out[name] = (lo, hi)
    if out["alpha"][0] <= 0:
        raise InvalidArgumentError("box", f"alpha (mass scaling) must stay positive, got {out['alpha']}")
    return out


def certify_box(
    mechanical: MechanicalSystem,
    box: Mapping[str, tuple[float, float]],
    K: np.ndarray,
    *,
    steps: int | None = None,
    max_depth: int = 4,
    substeps: int | None = None,
    grid_points: int = 32,
    rtol: float = 1e-9,
    h2_slack: float | None = None,
) -> BoxCertificate:
    r"""Prove that ``u_k = K_k x_k`` stabilizes every plant of a mass/damping box, with an H2 bound.

    Parameters
    ----------
    mechanical : MechanicalSystem
        The second-order model; the plants are ``mechanical.to_state_space(alpha, beta)``
        sampled with ZOH as in :func:`lmi.design.sampled_data.sampled_data_plant`.
    box : mapping
        ``"alpha"`` and/or ``"beta"`` -> (LO, HI) (LO = HI fixes a parameter); a missing
        one is fixed at 1.
    K : ndarray, shape (N, m, n)
        The sampled-data gain (u = K x).
    steps : int, optional
        N (default ``K.shape[0]``; must equal it).
    max_depth : int
        Largest number of bisections of a cell (each splits both axes).
    substeps : int, optional
        L, substeps per sampling step of the Taylor models and the interval integrals
        (default: the smallest L with N L >= 32).  More substeps shrink the remainders
        (about as 1/L) at a proportional cost in small matrix work.
    grid_points : int
        Time points per substep of the estimates of suprema over t (module docstring).
    rtol : float
        Accuracy of the transitions.
    h2_slack : float, optional
        Also bisect a certified cell (down to ``max_depth``) while its H2 bound exceeds
        ``h2_slack`` times the H2 norm at its centre; a sub-cell that then fails keeps the
        parent's (valid) bounds.  Default: stop at the first certificate.

    Returns
    -------
    BoxCertificate
        Certified cells with their H2 and spectral-radius bounds, and the unproved cells.

    Raises
    ------
    InvalidArgumentError
        Not a mechanical model, a box in other parameters, a gain of the wrong shape.
    SelfCheckError
        The Taylor model disagrees with the sampled-data plant at a cell centre.
    """
    family = AffineMechanicalFamily.of(mechanical)
    box = _check_box(box)
    K = np.asarray(K, dtype=float)
    if K.ndim != 3 or K.shape[1:] != (family.m, family.n) or not np.all(np.isfinite(K)):
        raise InvalidArgumentError("K", f"must be a finite array of shape (N, {family.m}, {family.n}), got shape {K.shape}")
    N = K.shape[0] if steps is None else integer("steps", steps)
    if N != K.shape[0]:
        raise InvalidArgumentError("steps", f"must equal the gain's period {K.shape[0]}, got {steps!r}")
    L = -(-32 // N) if substeps is None else substeps
    for name, value, lo in (("max_depth", max_depth, 0), ("substeps", L, 1), ("grid_points", grid_points, 8)):
        integer(name, value, minimum=lo)
    if h2_slack is not None and real_number("h2_slack", h2_slack) < 1.0:
        raise InvalidArgumentError("h2_slack", f"must be a number >= 1, got {h2_slack!r}")
    start = time.perf_counter()
    bx = _Box(family, K, int(N), int(L), box, int(grid_points), rtol)
    queue = [(box["alpha"], box["beta"], 0, None)]
    cells, unproved, tried = [], [], 0
    while queue:
        alpha, beta, depth, parent = queue.pop(0)
        tried += 1
        cell = _Cell(bx, alpha, beta)
        if cell.centre_radius >= 1.0:
            unproved.append(UnprovedCell(alpha, beta, depth, "unstable at the cell centre", cell.centre_radius))
            continue
        found = cell.h2()
        if found is not None:
            bounds = (found, cell.radius(), float(np.max(cell.rho)))
            if parent is not None and parent[0] < found:
                bounds = parent
            if h2_slack is not None and depth < max_depth and bounds[0] > h2_slack * cell.centre_h2():
                queue.extend((a, b, depth + 1, bounds) for a, b in _split(alpha, beta))
            else:
                cells.append(CertifiedCell(alpha, beta, depth, *bounds))
        elif parent is not None:  # a refinement for tightness failed: the parent's bounds hold here
            cells.append(CertifiedCell(alpha, beta, depth, *parent))
        elif depth < max_depth:
            queue.extend((a, b, depth + 1, None) for a, b in _split(alpha, beta))
        else:
            unproved.append(UnprovedCell(alpha, beta, depth, "not proved at the depth limit", cell.centre_radius))
    h2 = max((c.h2_bound for c in cells), default=math.inf)
    rad = max((c.spectral_radius_bound for c in cells), default=math.inf)
    return BoxCertificate(
        {k: tuple(v) for k, v in box.items()}, int(N), int(max_depth), tuple(cells), tuple(unproved), h2, rad, tried,
        time.perf_counter() - start,
    )

r"""Closed-loop Floquet multipliers of a mechanical family under exact mass/damping scaling.

For a second-order periodic model (DESIGN.md; Camino & Santos 2018, Secs. 2.3 and 3)

.. math::

    \alpha M(t)\ddot q + \beta D(t)\dot q + S(t) q = Q_u(t) u, \qquad
    u = K(t) x = K_q(t) q + K_v(t)\dot q, \qquad x = [q;\ \dot q],

the closed-loop generator is an affine function of :math:`a = 1/\alpha` and
:math:`b = \beta/\alpha`:

.. math::

    A(t;\alpha,\beta) = E + a\,G(t) + b\,H(t),\qquad
    E = \begin{bmatrix} 0 & I \\ 0 & 0 \end{bmatrix},\quad
    G = \begin{bmatrix} 0 & 0 \\ M^{-1}(Q_uK_q - S) & M^{-1}Q_uK_v \end{bmatrix},\quad
    H = \begin{bmatrix} 0 & 0 \\ 0 & -M^{-1}D \end{bmatrix}.

G and H are evaluated once on the Gauss--Legendre nodes of the Magnus steps (one
factorization of M(t) per node for the whole sweep); the generator of any grid point is
then a scalar combination, and the monodromy factors of a whole batch of points come
from one batched sixth-order Magnus integration (the scheme of
:mod:`periodic.linalg.transition`: Blanes, Casas & Ros, BIT 40, 2000).  Its step exponentials
are small (the steps are balanced, see below), so they are evaluated by a degree-19
Taylor polynomial with scaling and squaring (:func:`_expm_taylor`), which needs no
linear solve and runs about twice as fast on these batches as the Pade form of
:func:`periodic.linalg.expm.expm_batched`.

Accuracy control (per point).  The period is cut into ``factors`` equal sub-intervals
whose transition matrices :math:`\Phi_k` are the monodromy factors.  Starting from
``min_steps`` Magnus steps per period the count is doubled; with the relative change
:math:`\delta_S = |\gamma^{(2S)} - \gamma^{(S)}|/\gamma^{(2S)}` of the spectral radius
(the quantity the sweep reports), the error of the finer result is estimated as
:math:`\delta_S/63` once the changes shrink at the sixth-order rate
(:math:`\delta_{S/2} \ge 40\,\delta_S`) and as :math:`\delta_S` before that (the rule of
:func:`periodic.linalg.transition.transition_factors`).  A point is finished when the estimated
error of :math:`\gamma` is below ``atol + rtol * gamma`` and the two results agree to
1 % at least (so that two wrong coarse results cannot pass the absolute test together).
Stiff points -- small :math:`\alpha`, where the frozen-time spectrum grows like
:math:`1/\alpha` -- therefore get more steps and the others stop early.  The absolute
part ``atol`` (default 0: relative accuracy everywhere) is an option for the region deep
inside the stability region, e.g. :math:`\alpha = 10^{-3}` for the rotor blade, where
:math:`\gamma` is as small as :math:`10^{-21}` (the velocity feedback divided by
:math:`\alpha` damps every mode): ``atol = 1e-14`` stops those points after about 1000
instead of 4000 steps per period.

Each point is integrated in a diagonally balanced basis (:math:`\Delta^{-1}A\Delta`,
powers of two from LAPACK ``gebal`` applied to the node average of :math:`|A|`), which
leaves the multipliers unchanged and keeps positions and velocities on comparable
scales, so that the exponentials need little scaling and squaring.

Spectrum.  The factors are reduced orthogonally to one pencil
(:func:`periodic.linalg.reduction.reduce_periodic_pencil`, batched over the points) and the
multipliers are its generalized eigenvalues (one QZ per point), so the monodromy is never
formed.  This is accurate for the largest multipliers -- the spectral radius
:math:`\gamma = \max_i|\mu_i|` of Camino & Santos 2018, Figs 5--7 -- while multipliers many orders of
magnitude below :math:`\gamma` carry only absolute accuracy (relative to :math:`\gamma`).
Few factors (default 4) are used: for the stiff points each factor is strongly
contracting, and reducing many of them drives both matrices of the pencil towards
singularity (seen with 64 factors: :math:`\gamma` off by 1e-8, or not finite), while the
products inside a quarter period lose nothing that :math:`\gamma` needs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.linalg as sla

from periodic.errors import InvalidArgumentError
from periodic.linalg.reduction import reduce_periodic_pencil
from periodic.systems import MechanicalSystem
from periodic.linalg.transition import magnus6_omega

__all__ = ["MechanicalSpectra", "ScaledMechanicalLoop"]

_GL = np.array([0.5 - np.sqrt(15.0) / 10.0, 0.5, 0.5 + np.sqrt(15.0) / 10.0])
#: Node times per evaluation of the plant data (bounds temporary memory).
_BLOCK = 512
#: Magnus steps per batched block.  Fixed, not adapted to the batch size, so that the
#: rounding of a point's product -- hence its result -- does not depend on which other
#: points share its chunk (a resumed sweep must reproduce an uninterrupted one exactly).
_STEPS_PER_BLOCK = 16


@dataclass(frozen=True)
class MechanicalSpectra:
    r"""Closed-loop multipliers of a batch of (alpha, beta) points.

    Attributes
    ----------
    log_multipliers : ndarray, complex, shape (B, n)
        :math:`\log\mu_i`, sorted by decreasing modulus.
    spectral_radius : ndarray, shape (B,)
        :math:`\gamma = \max_i |\mu_i|`.
    steps : ndarray of int, shape (B,)
        Magnus steps per period of the accepted factors.
    error_estimate : ndarray, shape (B,)
        Estimated (absolute) error of gamma.
    converged : ndarray of bool, shape (B,)
        The accuracy test passed (False when ``max_steps`` was reached first).
    """

    log_multipliers: np.ndarray
    spectral_radius: np.ndarray
    steps: np.ndarray
    error_estimate: np.ndarray
    converged: np.ndarray


#: Taylor coefficients 1/k!, k = 0..19.
_TAYLOR = [1.0 / math.factorial(k) for k in range(20)]


def _expm_taylor(A: np.ndarray) -> np.ndarray:
    r"""Matrix exponential of every matrix in ``A`` (shape (N, m, m)), for small norms.

    Scaling and squaring with the degree-19 Taylor polynomial: with
    :math:`X = A/2^s` and :math:`\|X\|_1 \le 1` (s chosen per matrix), the truncation error
    is at most :math:`\sum_{k\ge 20}\|X\|^k/k! < 10^{-18}` relative to :math:`\|e^X\|`,
    and :math:`e^A = (e^X)^{2^s}`.  The polynomial is evaluated in the
    Paterson--Stockmeyer form (SIAM J. Comput. 2, 1973) with :math:`X^2, X^3, X^4`:
    :math:`p = B_0 + X^4(B_1 + X^4(B_2 + X^4(B_3 + X^4B_4)))`,
    :math:`B_j = \sum_{i<4} X^i/(4j+i)!` -- 7 matrix products and no solve (the Pade form
    of :func:`periodic.linalg.expm.expm_batched` spends about half its time in the batched solve
    of its 12 x 12 systems).  Every operation acts on each matrix separately, so a
    matrix's result does not depend on the rest of the batch.
    """
    m = A.shape[-1]
    norm = np.max(np.abs(A).sum(axis=-2), axis=-1)
    with np.errstate(divide="ignore"):
        s = np.ceil(np.log2(norm))
    s = np.where(np.isfinite(s) & (s > 0), s, 0).astype(int)
    X = A / np.ldexp(1.0, s)[:, None, None] if s.any() else A
    X2 = X @ X
    X3 = X2 @ X
    X4 = X2 @ X2
    diag = np.arange(m)

    def block(j: int) -> np.ndarray:
        B = _TAYLOR[4 * j + 1] * X + _TAYLOR[4 * j + 2] * X2
        B += _TAYLOR[4 * j + 3] * X3
        B[:, diag, diag] += _TAYLOR[4 * j]
        return B

    R = block(4)
    for j in (3, 2, 1, 0):
        R = X4 @ R
        R += block(j)
    for j in range(int(s.max(initial=0))):
        idx = np.nonzero(s > j)[0]
        R[idx] = R[idx] @ R[idx]
    return R


def _magnus6_exponentials(a1: np.ndarray, a2: np.ndarray, a3: np.ndarray) -> np.ndarray:
    r""":math:`e^{\Omega}` of :func:`periodic.linalg.transition.magnus6_omega` for every step of the batch."""
    omega = magnus6_omega(a1, a2, a3)
    n = omega.shape[-1]
    return _expm_taylor(omega.reshape(-1, n, n)).reshape(omega.shape)


def _ordered_product(E: np.ndarray) -> np.ndarray:
    r""":math:`E_{J-1}\cdots E_1E_0` for E of shape (B, J, n, n), by pairwise products."""
    while E.shape[1] > 1:
        even = 2 * (E.shape[1] // 2)
        pairs = E[:, 1:even:2] @ E[:, 0:even:2]
        E = pairs if even == E.shape[1] else np.concatenate([pairs, E[:, even:]], axis=1)
    return E[:, 0]


class ScaledMechanicalLoop:
    r"""Closed loops :math:`A(t;\alpha,\beta)` of a mechanical model with a fixed gain K(t).

    Parameters
    ----------
    model : periodic.systems.MechanicalSystem
        M(t), D(t), S(t), Q_u(t) (vectorized over times), period T.
    gain : callable or None
        K(t), times (P,) -> (P, n_u, 2 ndof) (e.g. a
        :class:`robustness.controller.StateFeedbackGain`), for ``u = K x``; ``None`` for
        the open loop (u = 0: G keeps only :math:`-M^{-1}S`).
    factors : int
        Monodromy factors (sub-intervals of the period), default 4.
    rtol, atol : float
        Accuracy target for gamma: error below ``atol + rtol * gamma`` (defaults 1e-10
        and 0).
    min_steps, max_steps : int
        First and largest Magnus step counts per period (powers of two times
        ``factors``; defaults 16 and 2**15).
    """

    def __init__(
        self,
        model: MechanicalSystem,
        gain: Callable[[np.ndarray], np.ndarray] | None,
        *,
        factors: int = 4,
        rtol: float = 1e-10,
        atol: float = 0.0,
        min_steps: int = 16,
        max_steps: int = 2**15,
    ):
        if not isinstance(model, MechanicalSystem):
            raise InvalidArgumentError("model", f"must be a MechanicalSystem, got {type(model).__name__}")
        if getattr(model, "breakpoints", ()):
            # The batched integrator steps on a uniform grid; a jump inside a step would
            # defeat its step-doubling error estimate, so switched models take the
            # per-point path (periodic.floquet aligns its factors with the breakpoints).
            raise InvalidArgumentError(
                "model", "has breakpoints (switching coefficients): the batched mass/damping path needs smooth M, D, S"
            )
        if not (np.isfinite(rtol) and rtol > 0):
            raise InvalidArgumentError("rtol", f"must be positive, got {rtol}")
        if not (np.isfinite(atol) and atol >= 0):
            raise InvalidArgumentError("atol", f"must be nonnegative, got {atol}")
        if factors < 1 or min_steps < factors or min_steps % factors or max_steps < min_steps:
            raise InvalidArgumentError(
                "min_steps", "need 1 <= factors <= min_steps <= max_steps with min_steps a multiple of factors"
            )
        self.model = model
        self.gain = gain
        self.period = float(model.period)
        self.ndof = model.ndof
        self.n = 2 * model.ndof
        self.factors = int(factors)
        self.rtol = float(rtol)
        self.atol = float(atol)
        self.min_steps = int(min_steps)
        self.max_steps = int(max_steps)
        self._tables: dict[int, np.ndarray] = {}

    # -- the generator -------------------------------------------------------------------
    def blocks(self, t) -> tuple[np.ndarray, np.ndarray]:
        r"""Lower block rows of G(t) and H(t), each of shape (len(t), ndof, n)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        m = self.model
        nd = self.ndof
        if self.gain is None:  # open loop, u = 0
            QK = np.zeros((t.size, nd, self.n))
        else:
            K = np.asarray(self.gain(t), dtype=float)
            Qu = m.Qu(t)
            if K.shape != (t.size, Qu.shape[-1], self.n):
                raise InvalidArgumentError("gain", f"K(t) must have shape ({Qu.shape[-1]}, {self.n}), got {K.shape[1:]}")
            QK = Qu @ K
        rhs = np.concatenate([QK[..., :nd] - m.S(t), QK[..., nd:], -m.D(t)], axis=-1)
        sol = np.linalg.solve(m.M(t), rhs)
        G = sol[..., : self.n]
        H = np.concatenate([np.zeros((t.size, nd, nd)), sol[..., self.n :]], axis=-1)
        return G, H

    def generator(self, t, alpha: float, beta: float) -> np.ndarray:
        r""":math:`A(t;\alpha,\beta)` at the times t, shape (len(t), n, n) (for checks and plots)."""
        G, H = self.blocks(t)
        A = np.zeros(G.shape[:1] + (self.n, self.n))
        A[:, : self.ndof, self.ndof :] = np.eye(self.ndof)
        A[:, self.ndof :, :] = (G + beta * H) / alpha
        return A

    def _moments(self, steps: int) -> np.ndarray:
        r"""Magnus moments of G and H on each step, shape (2, steps, 3, ndof, n) (cached).

        With the generator :math:`F_1, F_2, F_3` at the three Gauss--Legendre nodes of a
        step of length h, the Magnus-6 scheme needs :math:`\alpha_1 = hF_2`,
        :math:`\alpha_2 = \frac{\sqrt{15}h}{3}(F_3 - F_1)`,
        :math:`\alpha_3 = \frac{10h}{3}(F_3 - 2F_2 + F_1)`; they are linear in F, so
        ``moments[0]`` (from G) and ``moments[1]`` (from H) give those of any point as
        :math:`a\,\cdot + b\,\cdot` (plus :math:`hE` in :math:`\alpha_1`).
        """
        if steps not in self._tables:
            h = self.period / steps
            t = ((np.arange(steps)[:, None] + _GL[None, :]) * h).reshape(-1)
            parts = [self.blocks(t[i : i + _BLOCK]) for i in range(0, t.size, _BLOCK)]
            out = np.empty((2, steps, 3, self.ndof, self.n))
            for which in (0, 1):
                F = np.concatenate([p[which] for p in parts]).reshape(steps, 3, self.ndof, self.n)
                out[which, :, 0] = h * F[:, 1]
                out[which, :, 1] = (np.sqrt(15.0) / 3.0) * h * (F[:, 2] - F[:, 0])
                out[which, :, 2] = (10.0 / 3.0) * h * (F[:, 2] - 2.0 * F[:, 1] + F[:, 0])
            self._tables[steps] = out
        return self._tables[steps]

    def _balancing(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Diagonal similarity (powers of two) per point, shape (B, n)."""
        W = self._moments(self.min_steps)
        Gm = np.abs(W[0, :, 0]).mean(axis=0)
        Hm = np.abs(W[1, :, 0]).mean(axis=0)
        h = self.period / self.min_steps
        out = np.empty((a.size, self.n))
        for i in range(a.size):
            avg = np.zeros((self.n, self.n))
            avg[: self.ndof, self.ndof :] = h * np.eye(self.ndof)
            avg[self.ndof :, :] = abs(a[i]) * Gm + abs(b[i]) * Hm
            _, (scale, _) = sla.matrix_balance(avg, permute=False, separate=True)
            out[i] = scale
        return out

    # -- transition factors --------------------------------------------------------------
    def transition_factors(self, alpha, beta, steps: int, balance: np.ndarray | None = None) -> np.ndarray:
        r"""Factors :math:`\Delta^{-1}\Phi(t_{k+1}, t_k)\Delta`, shape (B, factors, n, n).

        Parameters
        ----------
        alpha, beta : array_like, shape (B,)
        steps : int
            Magnus steps per period (a multiple of ``factors``).
        balance : ndarray, shape (B, n), optional
            The diagonal :math:`\Delta` of each point (default: identity).
        """
        a = 1.0 / np.asarray(alpha, dtype=float).reshape(-1)
        b = np.asarray(beta, dtype=float).reshape(-1) * a
        B, n, nd, Kf = a.size, self.n, self.ndof, self.factors
        if steps % Kf:
            raise InvalidArgumentError("steps", f"must be a multiple of factors={Kf}, got {steps}")
        d = np.ones((B, n)) if balance is None else np.asarray(balance, dtype=float)
        # Delta^-1 A Delta: entry (i, j) times d_j / d_i.
        low_scale = d[:, None, None, None, :] / d[:, None, None, nd:, None]  # (B, 1, 1, nd, n)
        top = (self.period / steps) * d[:, nd:] / d[:, :nd]  # h E, balanced: diagonal of the top-right block
        W = self._moments(steps)
        a_ = a[:, None, None, None, None]
        b_ = b[:, None, None, None, None]
        per = steps // Kf
        block = min(per, _STEPS_PER_BLOCK)
        diag = np.arange(nd)
        out = np.empty((B, Kf, n, n))
        with np.errstate(over="ignore", invalid="ignore"):
            for k in range(Kf):
                prod = None
                for j0 in range(k * per, (k + 1) * per, block):
                    j1 = min(j0 + block, (k + 1) * per)
                    J = j1 - j0
                    # elementwise (not a GEMM, whose kernel would depend on B): a G + b H, balanced
                    low = (a_ * W[0, j0:j1] + b_ * W[1, j0:j1]) * low_scale
                    alphas = np.zeros((B, J, 3, n, n))
                    alphas[..., nd:, :] = low
                    alphas[:, :, 0, diag, nd + diag] = top[:, None, :]
                    expo = _magnus6_exponentials(alphas[:, :, 0], alphas[:, :, 1], alphas[:, :, 2])
                    step = _ordered_product(expo)
                    prod = step if prod is None else step @ prod
                out[:, k] = prod
        return out

    # -- spectra -------------------------------------------------------------------------
    def spectra(self, alpha, beta) -> MechanicalSpectra:
        r"""Closed-loop multipliers at the points (alpha[i], beta[i]) with step doubling.

        Parameters
        ----------
        alpha, beta : array_like, shape (B,)
            Mass scaling (> 0) and damping scaling of each point.

        Returns
        -------
        MechanicalSpectra
            The step count of each point is doubled until the relative change of
            :math:`\gamma` passes the test of the module docstring.
        """
        alpha = np.asarray(alpha, dtype=float).reshape(-1)
        beta = np.asarray(beta, dtype=float).reshape(-1)
        if alpha.shape != beta.shape:
            raise InvalidArgumentError("beta", f"must have the shape of alpha {alpha.shape}, got {beta.shape}")
        if not (np.all(np.isfinite(alpha)) and np.all(alpha > 0) and np.all(np.isfinite(beta))):
            raise InvalidArgumentError("alpha", "mass scalings must be finite and positive, damping scalings finite")
        B = alpha.size
        balance = self._balancing(1.0 / alpha, beta / alpha)
        logs = np.empty((B, self.n), dtype=complex)
        steps_used = np.zeros(B, dtype=np.int64)
        err_used = np.full(B, np.inf)
        conv = np.zeros(B, dtype=bool)
        active = np.arange(B)
        steps = self.min_steps
        coarse = self._log_multipliers(self.transition_factors(alpha, beta, steps, balance))[:, 0].real
        previous = np.full(B, np.inf)
        while active.size:
            fine = self._log_multipliers(
                self.transition_factors(alpha[active], beta[active], 2 * steps, balance[active])
            )
            top = fine[:, 0].real
            with np.errstate(invalid="ignore"):
                diff = np.abs(np.expm1(coarse - top))  # |gamma_S - gamma_2S| / gamma_2S
            diff = np.where(np.isfinite(diff), diff, np.inf)
            gamma = np.exp(top)
            err = np.where(previous >= 40.0 * diff, diff / 63.0, diff) * gamma
            ok = (err <= self.atol + self.rtol * gamma) & (diff <= 1e-2)
            done = ok | (2 * steps >= self.max_steps)
            idx = active[done]
            logs[idx] = fine[done]
            steps_used[idx] = 2 * steps
            err_used[idx] = err[done]
            conv[idx] = ok[done]
            active, coarse, previous = active[~done], top[~done], diff[~done]
            steps *= 2
        return MechanicalSpectra(logs, np.exp(logs[:, 0].real), steps_used, err_used, conv)

    def _log_multipliers(self, factors: np.ndarray) -> np.ndarray:
        """Log-multipliers from the factors: batched pencil reduction, one QZ per point.

        A point whose factors or reduced pencil are not finite (an overflowing coarse
        integration of a stiff point) gets ``+inf`` everywhere, which fails the
        step-doubling test and sends it to the next level.
        """
        B, n = factors.shape[0], self.n
        logs = np.full((B, n), np.inf + 0j)
        with np.errstate(all="ignore"):
            ok = np.nonzero(np.all(np.isfinite(factors), axis=(1, 2, 3)))[0]
            if ok.size == 0:
                return logs
            red = reduce_periodic_pencil(factors[ok])
            for i, L, M, s in zip(ok, red.L, red.M, red.log_scale):
                if not (np.isfinite(s) and np.all(np.isfinite(L)) and np.all(np.isfinite(M))):
                    continue
                ab = sla.eigvals(L, M, homogeneous_eigvals=True)
                lg = np.log(ab[0].astype(complex)) - np.log(ab[1].astype(complex)) + s
                if np.any(np.isnan(lg)):
                    continue
                lg = lg.real + 1j * np.angle(np.exp(1j * lg.imag))
                logs[i] = lg[np.argsort(-lg.real, kind="stable")]
        return logs

r"""Periodic H-infinity and mixed H2/H-infinity state feedback as cyclic LMIs (data only).

Conventions (DESIGN.md): k = 0..N-1, :math:`k^+ = (k+1) \bmod N` (so :math:`Q_N = Q_0`);
the generalized plant

.. math::

    x_{k+1} = A_kx_k + B_{1k}w_k + B_{2k}u_k,\qquad z_k = C_{1k}x_k + D_{11k}w_k + D_{12k}u_k,

state feedback ``u = K x``, closed loop :math:`A_{cl,k} = A_k + B_{2k}K_k`,
:math:`C_{cl,k} = C_{1k} + D_{12k}K_k`.  The H-infinity norm is the l2-induced gain
w -> z (= the H-infinity norm of the time-lifted system, see
:func:`periodic.analysis.hinf.discrete_hinf_norm`); H2 norms are sums over the period.

Periodic bounded-real lemma, synthesis form
-------------------------------------------
With :math:`Q_k \succ 0`, :math:`Y_k = K_kQ_k` and :math:`g = \gamma^2` (De Souza &
Trofino 2000 for the cyclic change of variables; Bittanti & Colaneri 2009, Ch. 9 for the
periodic bounded-real lemma; the LTI form is the usual discrete bounded-real lemma), per k:

.. math::

    \mathcal H_k = \begin{bmatrix}
        Q_{k^+} & A_kQ_k + B_{2k}Y_k & B_{1k} & 0\\
        \star & Q_k & 0 & (C_{1k}Q_k + D_{12k}Y_k)^T\\
        \star & \star & I & D_{11k}^T\\
        \star & \star & \star & g\,I
    \end{bmatrix} \succ 0 .

*Derivation* (checked numerically in ``tests/test_lmi_hinf.py``).  Congruence with
:math:`\operatorname{diag}(I, Q_k^{-1}, I, I)` and :math:`P_k = Q_k^{-1}` gives
:math:`\begin{bmatrix} Q_{k^+} & A_{cl} & B_1 & 0\\ \star & P_k & 0 & C_{cl}^T\\ \star &
\star & I & D_{11}^T\\ \star&\star&\star& gI\end{bmatrix} \succ 0`; the Schur complement
of the blocks 1 and 4, :math:`\operatorname{diag}(Q_{k^+}, gI)`, is

.. math::

    \begin{bmatrix}P_k & 0\\0 & I\end{bmatrix}
    - \begin{bmatrix}A_{cl} & B_1\end{bmatrix}^TQ_{k^+}^{-1}\begin{bmatrix}A_{cl} & B_1\end{bmatrix}
    - \tfrac1g\begin{bmatrix}C_{cl} & D_{11}\end{bmatrix}^T\begin{bmatrix}C_{cl} & D_{11}\end{bmatrix}
    \succ 0,

and multiplying by g, with :math:`X_k = gQ_k^{-1}`, it is the strict dissipation inequality
:math:`\begin{bmatrix}X_k & 0\\0 & \gamma^2I\end{bmatrix} - [A_{cl}\ B_1]^TX_{k^+}[A_{cl}\ B_1]
- [C_{cl}\ D_{11}]^T[C_{cl}\ D_{11}] \succ 0`, i.e. :math:`V_{k+1} - V_k < \gamma^2|w_k|^2 -
|z_k|^2` for :math:`V_k = x^TX_kx`: the closed loop is stable and its l2 gain is below
:math:`\gamma` (and conversely, Bittanti & Colaneri 2009).  In this ":math:`\gamma^2`" form
:math:`Q_k` dominates the closed-loop controllability gramian (the Schur complement on the
identity block gives :math:`Q_{k^+} \succ A_{cl}Q_kA_{cl}^T + B_1B_1^T + \dots`), which is what
makes sharing :math:`Q_k` with the H2 LMIs natural in the mixed design.

As posed: non-strict (the H-infinity optimum is an infimum; designs are certified
afterwards), and :math:`[C_{1k}\ D_{12k}\ D_{11k}]` is replaced by its triangular QR factor
(the LMI depends on it only through its Gram matrix), so the last block has
:math:`\min(p_z, n + m + m_w)` rows.  Block size :math:`2n + m_w + \min(p_z, n+m+m_w)`.

Mixed H2/H-infinity (the "same Lyapunov matrix" design)
-------------------------------------------------------
Minimize the H2 bound of :func:`lmi.formulations.state_feedback.state_feedback_dual_lmi`,
:math:`\sum_k\operatorname{tr}W_k + \sum_k\|D_{11k}\|_F^2` with
:math:`\begin{bmatrix}W_k & \tilde C_{1k}Q_k + \tilde D_{12k}Y_k\\ \star & Q_k
\end{bmatrix} \succeq 0` (the dual LMI's controllability inequality
:math:`\begin{bmatrix}Q_{k^+} - B_{1k}B_{1k}^T & A_kQ_k + B_{2k}Y_k\\ \star & Q_k\end{bmatrix}
\succeq 0` is implied by :math:`\mathcal H_k \succeq 0` -- a Schur complement of a principal
submatrix -- and is not posed), subject to :math:`\mathcal H_k \succeq 0` at the fixed
:math:`g = \gamma_{\max}^2`, with the **same** :math:`Q_k, Y_k` in both (Khargonekar &
Rotea 1991; Scherer, Gahinet & Chilali 1997).  One Lyapunov matrix for two objectives is
the usual conservative choice: the result is a certified H2 *upper bound* under a
certified H-infinity bound, not the exact mixed optimum.

Closed-loop multiplier region
-----------------------------
``max_multiplier = r`` asks that every closed-loop Floquet multiplier :math:`\mu` (an
eigenvalue of the monodromy :math:`\Phi_{cl} = A_{cl,N-1}\cdots A_{cl,0}`, DESIGN.md's
per-period convention, the ``closed_loop.spectral_radius`` of the studio) satisfy
:math:`|\mu| \le r`.  With the per-step factor :math:`\alpha = r^{1/N}`, the scaled periodic
system :math:`A_{cl,k}/\alpha` has monodromy :math:`\Phi_{cl}/r`, so
:math:`\rho(\Phi_{cl}) < r \iff A_{cl}/\alpha` is asymptotically stable :math:`\iff` there are
:math:`Q_k \succ 0` with :math:`Q_{k^+} \succ \alpha^{-2}A_{cl,k}Q_kA_{cl,k}^T` (periodic
Lyapunov lemma, dual form; Bittanti & Colaneri 2009, Ch. 3).  By a Schur complement, and
with :math:`A_{cl,k}Q_k = A_kQ_k + B_{2k}Y_k`,

.. math::

    \begin{bmatrix}\alpha^2Q_{k^+} & A_kQ_k + B_{2k}Y_k\\ \star & Q_k\end{bmatrix} \succeq 0,

linear in :math:`(Q_k, Y_k)`: :func:`multiplier_region_lmis` adds it to any state-feedback
LMI in those variables (:func:`hinf_state_feedback_lmi`, :func:`mixed_h2_hinf_lmi`, the H2
dual LMI's :math:`(X_k, Y_k)`).  It reuses the design's own :math:`Q_k` (again one Lyapunov
matrix for two specifications: sufficient, conservative).  Posed non-strictly it gives
:math:`\rho(\Phi_{cl}) \le r`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from periodic.errors import InvalidArgumentError
from periodic.validation import positive_number

from lmi.formulations.state_feedback import check_synthesis_plant, compressed_output
from lmi.problem import LMI, SDP, Linear, Variable, scalar_identity, trace

__all__ = [
    "HinfStateFeedbackLMI",
    "MixedH2HinfLMI",
    "hinf_state_feedback_lmi",
    "mixed_h2_hinf_lmi",
    "multiplier_region_lmis",
    "bounded_real_synthesis_lmis",
    "check_max_multiplier",
]

_REF_HINF = (
    "periodic bounded-real lemma, synthesis form with Y_k = K_k Q_k (De Souza & Trofino 2000; "
    "Bittanti & Colaneri 2009, Ch. 9)"
)


def check_max_multiplier(value) -> float:
    """A bound r > 0 on the closed-loop Floquet multipliers (InvalidArgumentError otherwise)."""
    return positive_number("max_multiplier", value)


def _compressed_z(C1, D12, D11):
    r"""Per step the triangular factor of :math:`[C_1\ D_{12}\ D_{11}]` (same Gram matrix)."""
    n, m = C1.shape[2], D12.shape[2]
    R = np.linalg.qr(np.concatenate([C1, D12, D11], axis=2), mode="r")
    return R[:, :, :n], R[:, :, n : n + m], R[:, :, n + m :]


def multiplier_region_lmis(A, B2, Q, Y, max_multiplier: float, *, name: str = "region") -> tuple[LMI, ...]:
    r"""LMIs forcing every closed-loop Floquet multiplier into :math:`|\mu| \le r`.

    Per k (module docstring), with :math:`\alpha = r^{1/N}` and :math:`Y_k = K_kQ_k`:

    .. math::

        \begin{bmatrix}\alpha^2Q_{k^+} & A_kQ_k + B_{2k}Y_k\\ \star & Q_k\end{bmatrix} \succeq 0 .

    Parameters
    ----------
    A, B2 : ndarray, shapes (N, n, n), (N, n, m)
    Q, Y : sequences of N Variables
        The design's symmetric :math:`Q_k` (n x n) and :math:`Y_k` (m x n).
    max_multiplier : float
        r, a bound on the per-period multipliers (the monodromy's spectral radius).

    Returns
    -------
    tuple of LMI
    """
    r = check_max_multiplier(max_multiplier)
    A = np.asarray(A, dtype=float)
    B2 = np.asarray(B2, dtype=float)
    N = A.shape[0]
    if len(Q) != N or len(Y) != N:
        raise InvalidArgumentError("Q", f"need {N} matrices Q_k and Y_k, got {len(Q)} and {len(Y)}")
    a2 = r ** (2.0 / N)
    return tuple(
        LMI.from_blocks(f"{name}[{k}]", [[Q[(k + 1) % N] * a2, A[k] @ Q[k] + B2[k] @ Y[k]], [None, Q[k]]])
        for k in range(N)
    )


def bounded_real_synthesis_lmis(plant, Q, Y, g) -> tuple[LMI, ...]:
    r"""The N LMIs :math:`\mathcal H_k \succeq 0` of the module docstring.

    ``g`` is a 1 x 1 Variable (:math:`\gamma^2` unknown) or a number (:math:`\gamma^2`
    fixed).
    """
    p = check_synthesis_plant(plant)
    N, mw = p.period, p.n_disturbances
    A, B1, B2 = p.A, p.B1, p.B2
    Cz, Dz, Ez = _compressed_z(p.C1, p.D12, p.D11)
    pz = Cz.shape[1]
    gI = scalar_identity(g, pz) if isinstance(g, Variable) else float(g) * np.eye(pz)
    lmis = []
    for k in range(N):
        Qn = Q[(k + 1) % N]
        rows = [
            [Qn, A[k] @ Q[k] + B2[k] @ Y[k], B1[k], 0],
            [None, Q[k], 0, (Cz[k] @ Q[k] + Dz[k] @ Y[k]).T],
            [None, None, np.eye(mw), Ez[k].T],
            [None, None, None, gI],
        ]
        if mw == 0:  # no disturbance: drop the (empty) third block row/column
            rows = [[r[0], r[1], r[3]] for r in (rows[0], rows[1], rows[3])]
        lmis.append(LMI.from_blocks(f"bounded_real[{k}]", rows))
    return tuple(lmis)


@dataclass(frozen=True)
class HinfStateFeedbackLMI:
    r"""The H-infinity state-feedback SDP; :math:`K_k = Y_kQ_k^{-1}`.

    ``g`` is the :math:`\gamma^2` variable (None when ``gamma`` was fixed); ``gamma_fixed``
    the fixed level.  :meth:`gamma` is the level certified by a solution.
    """

    sdp: SDP
    Q: tuple[Variable, ...]
    Y: tuple[Variable, ...]
    g: Variable | None
    gamma_fixed: float | None
    max_multiplier: float | None

    def gamma(self, values) -> float:
        """:math:`\\gamma` of a solution (``sqrt(g)``, or the fixed level)."""
        if self.g is None:
            return float(self.gamma_fixed)
        return math.sqrt(max(float(np.asarray(values[self.g]).reshape(())), 0.0))


def hinf_state_feedback_lmi(plant, *, gamma: float | None = None, max_multiplier: float | None = None) -> HinfStateFeedbackLMI:
    r"""Cyclic H-infinity state-feedback LMIs in :math:`(Q_k, Y_k, g = \gamma^2)`.

    .. math::

        \min g \quad\text{s.t.}\quad \mathcal H_k(Q, Y, g) \succeq 0,\ k = 0..N-1
        \quad(Q_N = Q_0),

    :math:`\mathcal H_k` as in the module docstring; with ``gamma`` given, g is fixed to
    :math:`\gamma^2` and the problem is the feasibility problem (zero objective: the
    interior-point solution is a central, well-conditioned point, not a boundary one).
    ``max_multiplier`` adds :func:`multiplier_region_lmis`.

    Parameters
    ----------
    plant : DiscretePeriodicSystem
        Generalized plant, ``ncon`` controls, :math:`D_{12}` of full column rank.
    gamma : float, optional
        Level to achieve (feasibility); default: minimize.
    max_multiplier : float, optional
        Bound r on the closed-loop Floquet multipliers (per period).

    Returns
    -------
    HinfStateFeedbackLMI
    """
    p = check_synthesis_plant(plant)
    N, n, m = p.period, p.n_states, p.ncon
    Q = tuple(Variable.sym(f"Q[{k}]", n) for k in range(N))
    Y = tuple(Variable.full(f"Y[{k}]", m, n) for k in range(N))
    if gamma is None:
        g = Variable.full("gamma2", 1, 1)
        level = g
        objective = trace(g)
        gfix = None
    else:
        gfix = positive_number("gamma", gamma)
        g = None
        level = gfix**2
        objective = Linear()
    lmis = list(bounded_real_synthesis_lmis(p, Q, Y, level))
    r = None
    if max_multiplier is not None:
        r = check_max_multiplier(max_multiplier)
        lmis += multiplier_region_lmis(p.A, p.B2, Q, Y, r)
    name = "periodic H-infinity state feedback, cyclic (Q, Y, gamma^2) LMIs"
    if r is not None:
        name += f", multipliers |mu| <= {r:g}"
    sdp = SDP(name, objective, tuple(lmis), reference=_REF_HINF)
    return HinfStateFeedbackLMI(sdp, Q, Y, g, gfix, r)


@dataclass(frozen=True)
class MixedH2HinfLMI:
    r"""The mixed H2/H-infinity SDP (shared :math:`Q_k, Y_k`); :math:`K_k = Y_kQ_k^{-1}`.

    The optimal value is an upper bound on :math:`\|T_{zw}\|_2^2` (sum convention) under
    :math:`\|T_{zw}\|_\infty \le` ``gamma_max``.
    """

    sdp: SDP
    Q: tuple[Variable, ...]
    Y: tuple[Variable, ...]
    W: tuple[Variable, ...]
    gamma_max: float
    max_multiplier: float | None

    def h2_bound(self, objective: float) -> float:
        """The H2 bound of a solution (sqrt of the objective)."""
        return math.sqrt(max(objective, 0.0))


def mixed_h2_hinf_lmi(plant, gamma_max: float, *, max_multiplier: float | None = None) -> MixedH2HinfLMI:
    r"""Mixed H2/H-infinity state feedback: min H2 bound s.t. H-infinity :math:`\le\gamma_{\max}`.

    .. math::

        \min \sum_k\operatorname{tr}W_k + \sum_k\|D_{11k}\|_F^2\quad\text{s.t.}\quad
        \begin{bmatrix}W_k & \tilde C_{1k}Q_k + \tilde D_{12k}Y_k\\ \star & Q_k\end{bmatrix}
        \succeq 0,\
        \mathcal H_k(Q, Y, \gamma_{\max}^2) \succeq 0,

    :math:`[\tilde C_1\ \tilde D_{12}]` the triangular factor of :math:`[C_1\ D_{12}]`
    (:func:`lmi.formulations.state_feedback.compressed_output`).  The same :math:`Q_k` in
    the H2 and the H-infinity LMIs: the usual conservative "same Lyapunov matrix" mixed
    design (Khargonekar & Rotea 1991; Scherer, Gahinet & Chilali 1997).  Every feasible
    point certifies both :math:`\|T_{zw}\|_2^2 \le` objective and
    :math:`\|T_{zw}\|_\infty \le \gamma_{\max}` for :math:`K_k = Y_kQ_k^{-1}`.

    The H2 controllability inequality
    :math:`\begin{bmatrix}Q_{k^+} - B_{1k}B_{1k}^T & A_kQ_k + B_{2k}Y_k\\ \star & Q_k\end{bmatrix}\succeq 0`
    is not posed: it is the Schur complement (on the identity block) of the principal
    submatrix of :math:`\mathcal H_k` in its first three block rows and columns, so it holds at
    every feasible point, and a redundant constraint only makes the dual degenerate.

    Parameters
    ----------
    plant : DiscretePeriodicSystem
    gamma_max : float
        H-infinity bound (must exceed the H-infinity state-feedback optimum, else the SDP
        is infeasible).
    max_multiplier : float, optional
        Bound on the closed-loop Floquet multipliers (:func:`multiplier_region_lmis`).
    """
    p = check_synthesis_plant(plant)
    gmax = positive_number("gamma_max", gamma_max)
    N, n, m = p.period, p.n_states, p.ncon
    C1, D12 = compressed_output(p.C1, p.D12)
    pz = C1.shape[1]
    Q = tuple(Variable.sym(f"Q[{k}]", n) for k in range(N))
    Y = tuple(Variable.full(f"Y[{k}]", m, n) for k in range(N))
    W = tuple(Variable.sym(f"W[{k}]", pz) for k in range(N))
    lmis = []
    for k in range(N):
        lmis.append(LMI.from_blocks(f"output[{k}]", [[W[k], C1[k] @ Q[k] + D12[k] @ Y[k]], [None, Q[k]]]))
    lmis += bounded_real_synthesis_lmis(p, Q, Y, gmax**2)
    r = None
    if max_multiplier is not None:
        r = check_max_multiplier(max_multiplier)
        lmis += multiplier_region_lmis(p.A, p.B2, Q, Y, r)
    objective = sum((trace(w) for w in W), Linear(float(np.sum(p.D11 * p.D11))))
    name = f"periodic mixed H2/H-infinity state feedback (shared Q), gamma_max = {gmax:g}"
    if r is not None:
        name += f", multipliers |mu| <= {r:g}"
    ref = (
        "same-Lyapunov-matrix mixed H2/H-infinity (Khargonekar & Rotea 1991; Scherer, Gahinet & Chilali 1997) on "
        "the cyclic LMIs of De Souza & Trofino 2000 and the periodic bounded-real lemma (Bittanti & Colaneri 2009)"
    )
    return MixedH2HinfLMI(SDP(name, objective, tuple(lmis), reference=ref), Q, Y, W, gmax, r)

r"""Periodic H-infinity dynamic output feedback as cyclic LMIs (data only).

Full-order periodic controller :math:`\xi_{k+1} = A_{c,k}\xi_k + B_{c,k}y_k`,
:math:`u_k = C_{c,k}\xi_k + D_{c,k}y_k` for the discrete generalized plant of DESIGN.md
(:math:`D_{22} = 0` here; the driver :mod:`lmi.design.hinf_output_feedback` restores it
by the loop transformation).  Conventions: k = 0..N-1, :math:`k^+ = (k+1) \bmod N`; the
H-infinity norm is the l2-induced gain w -> z of the closed loop (= that of the
time-lifted system, :func:`periodic.analysis.hinf.discrete_hinf_norm`).

Periodic bounded-real lemma (Bittanti & Colaneri 2009, Ch. 9; the LTI discrete lemma of
Gahinet & Apkarian 1994 with a periodic Lyapunov matrix): the closed loop
:math:`(A_{cl}, B_{cl}, C_{cl}, D_{cl})` is stable with l2 gain below :math:`\gamma` iff
there are :math:`\mathbf P_k \succ 0` with

.. math::

    \begin{bmatrix}\mathbf P_k & 0\\ 0 & \gamma^2I\end{bmatrix}
    - [A_{cl,k}\ B_{cl,k}]^T\mathbf P_{k^+}[A_{cl,k}\ B_{cl,k}]
    - [C_{cl,k}\ D_{cl,k}]^T[C_{cl,k}\ D_{cl,k}] \succ 0,

i.e. :math:`V_{k+1} - V_k < \gamma^2|w_k|^2 - |z_k|^2` for :math:`V_k = x^T\mathbf P_kx`.
By Schur complements it is the LMI
:math:`\begin{bmatrix}\mathbf P_k & 0 & A_{cl}^T\mathbf P_{k^+} & C_{cl}^T\\ \star & gI &
B_{cl}^T\mathbf P_{k^+} & D_{cl}^T\\ \star & \star & \mathbf P_{k^+} & 0\\ \star & \star &
\star & I\end{bmatrix} \succ 0`, :math:`g = \gamma^2`.

Linearizing change of variables (Scherer, Gahinet & Chilali 1997; Masubuchi, Ohara & Suda
1998) in the periodic index placement of :mod:`lmi.formulations.output_feedback` (left
factor at k+1, right factor at k): with :math:`\mathcal P_k, \mathcal A_k, \mathcal B_k,
\mathcal C_k, \mathcal D_k` affine in :math:`(X_k, Y_k, \hat A_k, \hat B_k, \hat C_k,
\hat D_k)` exactly as there, the congruence :math:`\operatorname{diag}(\Pi_k, I,
\Pi_{k^+}, I)` turns the lemma into

.. math::

    \mathcal H_k = \begin{bmatrix}
        \mathcal P_k & 0 & \mathcal A_k^T & \mathcal C_k^T\\
        \star & gI_{m_w} & \mathcal B_k^T & \mathcal D_k^T\\
        \star & \star & \mathcal P_{k^+} & 0\\
        \star & \star & \star & I
    \end{bmatrix} \succeq 0,\qquad
    \mathcal P_k = \begin{bmatrix}X_k & I\\ I & Y_k\end{bmatrix},

minimized over g (or feasibility at a fixed :math:`g = \gamma^2`).  Block size
:math:`4n + m_w + \min(p_z, n + m + m_w)`: :math:`[C_{1k}\ D_{12k}\ D_{11k}]` is replaced by
its triangular QR factor (the LMI depends on it only through its Gram matrix; the same
factor as in :mod:`lmi.formulations.hinf`).  No
rank condition on :math:`D_{12}` or :math:`D_{21}` is needed by the LMI (Gahinet &
Apkarian 1994); singular problems have an infimum that is approached by ever worse
conditioned controllers, which the driver's certificate rejects.

Closed-loop multiplier region
-----------------------------
``max_multiplier = r``: every closed-loop Floquet multiplier (eigenvalue of
:math:`A_{cl,N-1}\cdots A_{cl,0}`) in :math:`|\mu| \le r`.  As in
:mod:`lmi.formulations.hinf`, :math:`\alpha = r^{1/N}` and the scaled loop
:math:`A_{cl}/\alpha` must be stable; here in the observability form
:math:`\alpha^2\mathbf P_k \succeq A_{cl,k}^T\mathbf P_{k^+}A_{cl,k}` with the **same**
:math:`\mathbf P_k` as the bounded-real lemma (one Lyapunov matrix for two specifications:
sufficient, conservative -- Chilali & Gahinet 1996; Scherer, Gahinet & Chilali 1997),
which after the congruence reads

.. math::

    \begin{bmatrix}\alpha^2\mathcal P_k & \mathcal A_k^T\\ \star & \mathcal P_{k^+}\end{bmatrix}
    \succeq 0 .

Back-off
--------
At the optimum :math:`\mathcal P_k` is on the boundary and :math:`I - Y_kX_k` (whose
factors :math:`N_kM_k^T` recover the controller) is nearly singular.
:func:`hinf_output_feedback_backoff_sdp` maximizes a margin t with
:math:`X_k - tI \succeq Y_k^{-1}` (:math:`[[X_k - tI, I], [I, Y_k]] \succeq 0`) at a level
:math:`g \le \gamma_b^2` slightly above the optimum (or at the fixed level), t at most a cap,
like :func:`lmi.formulations.output_feedback.output_feedback_backoff_sdp` for H2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from periodic.errors import InvalidArgumentError
from periodic.systems import DiscretePeriodicSystem
from periodic.validation import instance, positive_number

from lmi.formulations.hinf import _compressed_z, check_max_multiplier
from lmi.problem import LMI, SDP, Linear, Variable, scalar_identity, trace

__all__ = [
    "HinfOutputFeedbackLMI",
    "check_hinf_output_feedback_plant",
    "hinf_output_feedback_lmi",
    "hinf_output_feedback_backoff_sdp",
]

_REF = (
    "periodic bounded-real lemma (Bittanti & Colaneri 2009, Ch. 9; Gahinet & Apkarian 1994) in the "
    "linearizing change of variables of Scherer, Gahinet & Chilali 1997 (Masubuchi, Ohara & Suda 1998), "
    "periodic index placement of lmi.formulations.output_feedback"
)


@dataclass(frozen=True)
class HinfOutputFeedbackLMI:
    r"""The H-infinity output-feedback SDP and its unknowns (per step k).

    ``X, Y, Ah, Bh, Ch, Dh`` are the change-of-variables unknowns of
    :mod:`lmi.formulations.output_feedback` (the controller is recovered from them by
    :func:`lmi.design.output_feedback.recover_controller`); ``g`` the :math:`\gamma^2`
    variable (None when the level is fixed at ``gamma_fixed``).
    """

    sdp: SDP
    X: tuple[Variable, ...]
    Y: tuple[Variable, ...]
    Ah: tuple[Variable, ...]
    Bh: tuple[Variable, ...]
    Ch: tuple[Variable, ...]
    Dh: tuple[Variable, ...]
    g: Variable | None
    gamma_fixed: float | None
    max_multiplier: float | None

    def gamma(self, values) -> float:
        """:math:`\\gamma` of a solution (``sqrt(g)``, or the fixed level)."""
        if self.g is None:
            return float(self.gamma_fixed)
        return math.sqrt(max(float(np.asarray(values[self.g]).reshape(())), 0.0))


def check_hinf_output_feedback_plant(plant) -> DiscretePeriodicSystem:
    """A discrete plant with disturbances, performance outputs, controls and measurements."""
    instance("plant", plant, DiscretePeriodicSystem, "a DiscretePeriodicSystem")
    if plant.ncon == 0 or plant.nmeas == 0:
        raise InvalidArgumentError(
            "plant", "dynamic output feedback needs controls (ncon) and measurements (nmeas); "
            "with nmeas = 0 use state feedback (lmi.design.hinf.hinf_state_feedback)"
        )
    if plant.n_disturbances == 0 or plant.n_performance == 0:
        raise InvalidArgumentError(
            "plant", "needs disturbance inputs w and performance outputs z (the H-infinity norm of w -> z)"
        )
    return plant


def hinf_output_feedback_lmi(
    plant, *, gamma: float | None = None, max_multiplier: float | None = None
) -> HinfOutputFeedbackLMI:
    r"""Cyclic H-infinity dynamic output-feedback LMIs :math:`\mathcal H_k \succeq 0` (module docstring).

    .. math::

        \min g\quad\text{s.t.}\quad \mathcal H_k(X, Y, \hat A, \hat B, \hat C, \hat D, g)
        \succeq 0,\ k = 0..N-1\quad(X_N = X_0,\ Y_N = Y_0),

    plus the multiplier-region LMIs when ``max_multiplier`` is given.  With ``gamma`` the
    level is fixed, :math:`g = \gamma^2`, and the objective is zero (feasibility).

    Parameters
    ----------
    plant : DiscretePeriodicSystem
        Generalized plant with ``ncon`` controls and ``nmeas`` measurements; its
        :math:`D_{22}` is ignored (designed for :math:`D_{22} = 0`).
    gamma : float, optional
        Level to achieve; default: minimize.
    max_multiplier : float, optional
        Bound r on the closed-loop Floquet multipliers (per period).

    Returns
    -------
    HinfOutputFeedbackLMI
        N bounded-real LMIs of size :math:`4n + m_w + \min(p_z, n + m + m_w)` (and N region
        LMIs of size 4n).
    """
    p = check_hinf_output_feedback_plant(plant)
    N, n, m, py, mw = p.period, p.n_states, p.ncon, p.nmeas, p.n_disturbances
    A, B1, B2, C2, D21 = p.A, p.B1, p.B2, p.C2, p.D21
    Cz, Dz, Ez = _compressed_z(p.C1, p.D12, p.D11)
    pz = Cz.shape[1]
    I = np.eye(n)
    X = tuple(Variable.sym(f"X[{k}]", n) for k in range(N))
    Y = tuple(Variable.sym(f"Y[{k}]", n) for k in range(N))
    Ah = tuple(Variable.full(f"Ahat[{k}]", n, n) for k in range(N))
    Bh = tuple(Variable.full(f"Bhat[{k}]", n, py) for k in range(N))
    Ch = tuple(Variable.full(f"Chat[{k}]", m, n) for k in range(N))
    Dh = tuple(Variable.full(f"Dhat[{k}]", m, py) for k in range(N))
    if gamma is None:
        g = Variable.full("gamma2", 1, 1)
        gI = scalar_identity(g, mw)
        objective, gfix = trace(g), None
    else:
        gfix = positive_number("gamma", gamma)
        g, gI, objective = None, gfix**2 * np.eye(mw), Linear()
    r = None if max_multiplier is None else check_max_multiplier(max_multiplier)
    lmis, region = [], []
    for k in range(N):
        kp = (k + 1) % N
        A11 = A[k] @ X[k] + B2[k] @ Ch[k]
        A12 = A[k] + B2[k] @ Dh[k] @ C2[k]
        A21 = 1.0 * Ah[k]
        A22 = Y[kp] @ A[k] + Bh[k] @ C2[k]
        b1 = B1[k] + B2[k] @ Dh[k] @ D21[k]
        b2 = Y[kp] @ B1[k] + Bh[k] @ D21[k]
        c1 = Cz[k] @ X[k] + Dz[k] @ Ch[k]
        c2 = Cz[k] + Dz[k] @ Dh[k] @ C2[k]
        dd = Ez[k] + Dz[k] @ Dh[k] @ D21[k]
        lmis.append(
            LMI.from_blocks(
                f"bounded_real[{k}]",
                [
                    [X[k], I, 0, A11.T, A21.T, c1.T],
                    [None, Y[k], 0, A12.T, A22.T, c2.T],
                    [None, None, gI, b1.T, b2.T, dd.T],
                    [None, None, None, X[kp], I, 0],
                    [None, None, None, None, Y[kp], 0],
                    [None, None, None, None, None, np.eye(pz)],
                ],
            )
        )
        if r is not None:
            a2 = r ** (2.0 / N)
            region.append(
                LMI.from_blocks(
                    f"region[{k}]",
                    [
                        [X[k] * a2, a2 * I, A11.T, A21.T],
                        [None, Y[k] * a2, A12.T, A22.T],
                        [None, None, X[kp], I],
                        [None, None, None, Y[kp]],
                    ],
                )
            )
    name = "periodic H-infinity dynamic output feedback (Scherer-Gahinet change of variables)"
    name += ", gamma^2 minimized" if gfix is None else f", gamma = {gfix:g}"
    if r is not None:
        name += f", multipliers |mu| <= {r:g}"
    sdp = SDP(name, objective, tuple(lmis + region), reference=_REF)
    return HinfOutputFeedbackLMI(sdp, X, Y, Ah, Bh, Ch, Dh, g, gfix, r)


def hinf_output_feedback_backoff_sdp(
    lmi: HinfOutputFeedbackLMI, cap: float, gamma_bound: float | None = None
) -> tuple[SDP, Variable]:
    r"""The back-off SDP: maximize t s.t. the LMIs of ``lmi``, :math:`[[X_k - tI, I], [I, Y_k]] \succeq 0`,
    :math:`t \le` ``cap`` and, when :math:`\gamma^2` is a variable, :math:`g \le` ``gamma_bound``:math:`^2`.

    Parameters
    ----------
    lmi : HinfOutputFeedbackLMI
        From :func:`hinf_output_feedback_lmi` (its variables are reused).
    cap : float
        Upper bound of the margin t (the driver uses the largest eigenvalue of the
        :math:`X_k` of a first solution, which keeps the problem bounded).
    gamma_bound : float, optional
        :math:`\gamma_b`, required when ``lmi`` minimizes :math:`\gamma^2` (the driver uses
        :math:`(1 + \delta)\gamma^\star`); not allowed when its level is fixed.

    Returns
    -------
    sdp : SDP
    margin : Variable
        The 1 x 1 variable t.
    """
    cap = positive_number("cap", cap)
    inequalities = []
    if lmi.g is not None:
        if gamma_bound is None:
            raise InvalidArgumentError("gamma_bound", "is required when gamma^2 is a variable of the LMI")
        gb = positive_number("gamma_bound", gamma_bound)
        inequalities.append(gb**2 - trace(lmi.g))
    elif gamma_bound is not None:
        raise InvalidArgumentError("gamma_bound", f"the LMI's level is fixed at gamma = {lmi.gamma_fixed:g}")
    n, N = lmi.X[0].shape[0], len(lmi.X)
    t = Variable.sym("margin", 1)
    tI = scalar_identity(t, n)
    margin = [LMI.from_blocks(f"margin[{k}]", [[lmi.X[k] - tI, np.eye(n)], [None, lmi.Y[k]]]) for k in range(N)]
    inequalities.append(cap - trace(t))
    sdp = SDP(
        "back-off: maximize the margin of X - Y^-1 at the H-infinity level bound",
        -trace(t),
        lmi.sdp.lmis + tuple(margin),
        inequalities=tuple(inequalities),
        reference=lmi.sdp.reference,
    )
    return sdp, t

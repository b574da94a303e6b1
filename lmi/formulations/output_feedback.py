r"""H2 dynamic output-feedback LMIs: the periodic Scherer--Gahinet change of variables.

Full-order periodic controller :math:`\xi_{k+1} = A_{c,k}\xi_k + B_{c,k}y_k`,
:math:`u_k = C_{c,k}\xi_k + D_{c,k}y_k` for the discrete generalized plant (DESIGN.md
partition, :math:`D_{22}` handled by the loop transformation at the end).  Following
Scherer, Gahinet & Chilali 1997 and Masubuchi, Ohara & Suda 1998, in the periodic form
checked in ``shared/notes/lmi-formulations.md`` §1d: partition the closed-loop Lyapunov matrix :math:`\mathbf P_k = [[Y_k, N_k], [N_k^T, \star]]`,
:math:`\mathbf P_k^{-1} = [[X_k, M_k], [M_k^T, \star]]`, and take the congruence
:math:`\Pi_k = [[X_k, I], [M_k^T, 0]]` -- **left factor at k+1, right factor at k**:

.. math::

    \hat A_k = N_{k^+}A_{c,k}M_k^T + N_{k^+}B_{c,k}C_{2k}X_k + Y_{k^+}B_{2k}C_{c,k}M_k^T
             + Y_{k^+}(A_k + B_{2k}D_{c,k}C_{2k})X_k,

    \hat B_k = N_{k^+}B_{c,k} + Y_{k^+}B_{2k}D_{c,k},\quad
    \hat C_k = C_{c,k}M_k^T + D_{c,k}C_{2k}X_k,\quad \hat D_k = D_{c,k},

.. math::

    \mathcal P_k = \begin{bmatrix}X_k & I\\ I & Y_k\end{bmatrix},\
    \mathcal A_k = \begin{bmatrix}A_kX_k + B_{2k}\hat C_k & A_k + B_{2k}\hat D_kC_{2k}\\
    \hat A_k & Y_{k^+}A_k + \hat B_kC_{2k}\end{bmatrix},\
    \mathcal B_k = \begin{bmatrix}B_{1k} + B_{2k}\hat D_kD_{21k}\\
    Y_{k^+}B_{1k} + \hat B_kD_{21k}\end{bmatrix},

    \mathcal C_k = [C_{1k}X_k + D_{12k}\hat C_k\ \ C_{1k} + D_{12k}\hat D_kC_{2k}],\quad
    \mathcal D_k = D_{11k} + D_{12k}\hat D_kD_{21k},

.. math::

    \min\sum_k\operatorname{tr}W_k\ \text{ s.t. }\
    \begin{bmatrix}\mathcal P_k & \mathcal A_k^T & \mathcal C_k^T\\ \mathcal A_k &
    \mathcal P_{k^+} & 0\\ \mathcal C_k & 0 & I\end{bmatrix}\succeq 0,\quad
    \begin{bmatrix}W_k & \mathcal B_k^T & \mathcal D_k^T\\ \mathcal B_k & \mathcal P_{k^+}
    & 0\\ \mathcal D_k & 0 & I\end{bmatrix}\succeq 0,

the observability-form conditions :math:`\mathbf P_k \succeq A_{cl}^T\mathbf P_{k^+}A_{cl} +
C_{cl}^TC_{cl}`, :math:`W_k \succeq B_{cl}^T\mathbf P_{k^+}B_{cl} + D_{cl}^TD_{cl}` after the
congruence :math:`\operatorname{diag}(\Pi_k, \Pi_{k^+}, I)`.  The optimum equals the
two-Riccati (current-estimator) compensator of :func:`periodic.design.h2_feedback.h2_output_feedback`.

The recovery of the controller from a solution (balanced factors of :math:`I - Y_kX_k`),
the back-off solve and the certificate are in :mod:`lmi.design.output_feedback`;
:func:`output_feedback_backoff_sdp` builds the back-off SDP it solves when the factors are
badly conditioned: the same LMIs with :math:`\sum_k\operatorname{tr}W_k \le (1+\delta)\gamma^\star`,
maximizing a margin t with :math:`[[X_k - tI, I], [I, Y_k]] \succeq 0`
(i.e. :math:`X_k - tI \succeq Y_k^{-1}`), t at most a cap.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from periodic.errors import InvalidArgumentError
from periodic.systems import DiscretePeriodicSystem
from periodic.validation import instance

from lmi.problem import LMI, SDP, Linear, Variable, scalar_identity, trace

__all__ = ["OutputFeedbackLMI", "check_output_feedback_plant", "output_feedback_lmi", "output_feedback_backoff_sdp"]


@dataclass(frozen=True)
class OutputFeedbackLMI:
    """The Scherer--Gahinet SDP and its unknowns (per step k)."""

    sdp: SDP
    X: tuple[Variable, ...]
    Y: tuple[Variable, ...]
    Ah: tuple[Variable, ...]
    Bh: tuple[Variable, ...]
    Ch: tuple[Variable, ...]
    Dh: tuple[Variable, ...]
    W: tuple[Variable, ...]


def check_output_feedback_plant(plant) -> DiscretePeriodicSystem:
    """A discrete plant with controls, measurements, full-column-rank D12 and full-row-rank D21."""
    instance("plant", plant, DiscretePeriodicSystem, "a DiscretePeriodicSystem")
    if plant.ncon == 0 or plant.nmeas == 0:
        raise InvalidArgumentError("plant", "dynamic output feedback needs controls (ncon) and measurements (nmeas)")
    R = np.swapaxes(plant.D12, 1, 2) @ plant.D12
    if np.min(np.linalg.eigvalsh(R)) <= 1e-12 * max(1.0, float(np.abs(R).max())):
        raise InvalidArgumentError("D12", "must have full column rank at every k")
    V = plant.D21 @ np.swapaxes(plant.D21, 1, 2)
    if np.min(np.linalg.eigvalsh(V)) <= 1e-12 * max(1.0, float(np.abs(V).max())):
        raise InvalidArgumentError("D21", "must have full row rank at every k (noise on every measurement)")
    return plant


def output_feedback_lmi(plant) -> OutputFeedbackLMI:
    """Build the periodic Scherer--Gahinet H2 SDP of the module docstring (uses D22 = 0).

    Parameters
    ----------
    plant : DiscretePeriodicSystem
        Generalized plant; :math:`D_{12}` full column rank, :math:`D_{21}` full row rank.
        Its :math:`D_{22}` is ignored (the driver designs for :math:`D_{22} = 0` and
        transforms the controller afterwards).

    Returns
    -------
    OutputFeedbackLMI
        2N LMIs of sizes :math:`4n + p_z` and :math:`m_w + 2n + p_z`; the optimal value is
        the squared H2 norm of the optimal full-order periodic compensator.
    """
    p = check_output_feedback_plant(plant)
    N, n, m, py, mw = p.period, p.n_states, p.ncon, p.nmeas, p.n_disturbances
    A, B1, B2, C1, C2 = p.A, p.B1, p.B2, p.C1, p.C2
    D11, D12, D21 = p.D11, p.D12, p.D21
    I = np.eye(n)
    X = tuple(Variable.sym(f"X[{k}]", n) for k in range(N))
    Y = tuple(Variable.sym(f"Y[{k}]", n) for k in range(N))
    Ah = tuple(Variable.full(f"Ahat[{k}]", n, n) for k in range(N))
    Bh = tuple(Variable.full(f"Bhat[{k}]", n, py) for k in range(N))
    Ch = tuple(Variable.full(f"Chat[{k}]", m, n) for k in range(N))
    Dh = tuple(Variable.full(f"Dhat[{k}]", m, py) for k in range(N))
    W = tuple(Variable.sym(f"W[{k}]", mw) for k in range(N))
    lmis = []
    for k in range(N):
        kp = (k + 1) % N
        A11 = A[k] @ X[k] + B2[k] @ Ch[k]
        A12 = A[k] + B2[k] @ Dh[k] @ C2[k]
        A21 = 1.0 * Ah[k]
        A22 = Y[kp] @ A[k] + Bh[k] @ C2[k]
        c1 = C1[k] @ X[k] + D12[k] @ Ch[k]
        c2 = C1[k] + D12[k] @ Dh[k] @ C2[k]
        pz = C1.shape[1]
        lmis.append(
            LMI.from_blocks(
                f"dynamics[{k}]",
                [
                    [X[k], I, A11.T, A21.T, c1.T],
                    [None, Y[k], A12.T, A22.T, c2.T],
                    [None, None, X[kp], I, 0],
                    [None, None, None, Y[kp], 0],
                    [None, None, None, None, np.eye(pz)],
                ],
            )
        )
        b1 = B1[k] + B2[k] @ Dh[k] @ D21[k]
        b2 = Y[kp] @ B1[k] + Bh[k] @ D21[k]
        dd = D11[k] + D12[k] @ Dh[k] @ D21[k]
        lmis.append(
            LMI.from_blocks(
                f"cost[{k}]",
                [
                    [W[k], b1.T, b2.T, dd.T],
                    [None, X[kp], I, 0],
                    [None, None, Y[kp], 0],
                    [None, None, None, np.eye(pz)],
                ],
            )
        )
    objective = sum((trace(w) for w in W), Linear())
    ref = (
        "Scherer, Gahinet & Chilali, IEEE TAC 42(7), 1997; Masubuchi, Ohara & Suda, IJRNC 8, 1998; "
        "periodic index placement of shared/notes/lmi-formulations.md §1d"
    )
    sdp = SDP("periodic H2 dynamic output feedback (Scherer-Gahinet change of variables)", objective, tuple(lmis), reference=ref)
    return OutputFeedbackLMI(sdp, X, Y, Ah, Bh, Ch, Dh, W)


def output_feedback_backoff_sdp(lmi: OutputFeedbackLMI, optimum: float, backoff: float, cap: float):
    r"""The back-off SDP: maximize t s.t. the LMIs, :math:`\sum_k\operatorname{tr}W_k \le (1+\delta)\gamma^\star`,
    :math:`[[X_k - tI, I], [I, Y_k]] \succeq 0` and :math:`t \le` ``cap``.

    Parameters
    ----------
    lmi : OutputFeedbackLMI
        The SDP of :func:`output_feedback_lmi` (its variables are reused).
    optimum : float
        :math:`\gamma^\star`, the optimal value of ``lmi.sdp``.
    backoff : float
        δ >= 0, relative, on the squared H2 norm.
    cap : float
        Upper bound of the margin t (the driver uses the largest eigenvalue of the optimal
        :math:`X_k`, which keeps the problem bounded).

    Returns
    -------
    sdp : SDP
    margin : Variable
        The 1 x 1 variable t.
    """
    n, N = lmi.X[0].shape[0], len(lmi.X)
    t = Variable.sym("margin", 1)
    tI = scalar_identity(t, n)
    extra = [LMI.from_blocks(f"margin[{k}]", [[lmi.X[k] - tI, np.eye(n)], [None, lmi.Y[k]]]) for k in range(N)]
    cost = (1 + backoff) * optimum - sum((trace(w) for w in lmi.W), Linear())
    sdp = SDP(
        "back-off: maximize the margin of X - Y^-1 at (1 + backoff) times the optimal cost",
        -trace(t),
        lmi.sdp.lmis + tuple(extra),
        inequalities=(cost, cap - trace(t)),
        reference=lmi.sdp.reference,
    )
    return sdp, t


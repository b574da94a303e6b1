r"""Generalized plant truncated in the coordinates that balance its loop at a given gain.

Used by the static output-feedback iterations when the exact convex step is too large for
an interior-point solver (:func:`lmi.static_output_feedback.multimodel_static_output_feedback`
with ``step_order``): each step is posed on truncations at the current gain, and the new
gain is accepted on the full plants.

For the loop ``u = F y`` of the generalized plant with inputs :math:`[w, u]` and outputs
:math:`[z, y]` (so that the directions a change of F excites are kept),

.. math::

    A_{cl,k} = A_k + B_{2k}FC_{2k},\quad
    B_{cl,k} = [B_{1k} + B_{2k}FD_{21k},\ B_{2k}],\quad
    C_{cl,k} = \begin{bmatrix}C_{1k} + D_{12k}FC_{2k}\\ C_{2k}\end{bmatrix},

the reachability and observability gramians :math:`S_{k+1} = A_{cl,k}S_kA_{cl,k}^T +
B_{cl,k}B_{cl,k}^T`, :math:`P_k = A_{cl,k}^TP_{k+1}A_{cl,k} + C_{cl,k}^TC_{cl,k}` (periodic
Lyapunov equations), :math:`S_k = L_kL_k^T`, :math:`P_k = R_kR_k^T`,
:math:`R_k^TL_k = U_k\Sigma_kV_k^T`, and the square-root balancing maps (Varga, "Balancing
related methods for minimal realization of periodic systems", SCL 36, 1999)
:math:`T_k = L_kV_{k,r}\Sigma_{k,r}^{-1/2}`, :math:`T_k^{+} = \Sigma_{k,r}^{-1/2}U_{k,r}^TR_k^T`.
The **open-loop** generalized plant is transformed and truncated,
:math:`(T^{+}_{k+1}A_kT_k,\ T^{+}_{k+1}B_k,\ C_kT_k,\ D_k)`, so a gain closes the same loop on
it (same ``ncon``/``nmeas`` partition).  The loop is required to be stable (the gramians
exist); nothing is claimed about the truncation error -- the caller certifies on the full
plant.
"""

from __future__ import annotations

import numpy as np

from periodic.discrete_lyapunov import periodic_lyapunov_forward, periodic_lyapunov_reverse
from periodic.errors import InvalidArgumentError, NumericalError
from periodic.systems import DiscretePeriodicSystem

__all__ = ["loop_balanced_truncation"]


def _psd_factor(S: np.ndarray) -> np.ndarray:
    w, V = np.linalg.eigh(0.5 * (S + S.T))
    return V * np.sqrt(np.clip(w, 0.0, None))


def loop_balanced_truncation(p: DiscretePeriodicSystem, F: np.ndarray, order: int) -> DiscretePeriodicSystem:
    """``p`` truncated to ``order`` states in the coordinates that balance its loop at F.

    Parameters
    ----------
    p : DiscretePeriodicSystem
        Generalized plant without :math:`D_{22}` (the loop-gain form).
    F : ndarray, shape (N, m, p)
        A gain that stabilizes the loop.
    order : int
        States kept, ``1 <= order <= p.n_states``.

    Returns
    -------
    DiscretePeriodicSystem
        Same partition as ``p``, ``order`` states.
    """
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or not 1 <= order <= p.n_states:
        raise InvalidArgumentError("step_order", f"must be an integer in 1..{p.n_states}, got {order!r}")
    N = p.period
    A = p.A + p.B2 @ F @ p.C2
    B = np.concatenate([p.B1 + p.B2 @ F @ p.D21, p.B2], axis=2)
    C = np.concatenate([p.C1 + p.D12 @ F @ p.C2, p.C2], axis=1)
    S = periodic_lyapunov_forward(A, B @ np.swapaxes(B, 1, 2))
    P = periodic_lyapunov_reverse(A, np.swapaxes(C, 1, 2) @ C)
    T, Ti = [], []
    for k in range(N):
        L, R = _psd_factor(S[k]), _psd_factor(P[k])
        U, sv, Vt = np.linalg.svd(R.T @ L)
        if not sv[order - 1] > 1e-13 * sv[0]:
            raise NumericalError(
                f"step {k}: the loop has numerical order below {order} (Hankel singular values "
                f"{sv[0]:.3g} .. {sv[order - 1]:.3g}); lower step_order"
            )
        T.append(L @ Vt[:order].T / np.sqrt(sv[:order]))
        Ti.append((U[:, :order] / np.sqrt(sv[:order])).T @ R.T)
    An = np.stack([Ti[(k + 1) % N] @ p.A[k] @ T[k] for k in range(N)])
    Bn = np.stack([Ti[(k + 1) % N] @ p.B[k] for k in range(N)])
    Cn = np.stack([p.C[k] @ T[k] for k in range(N)])
    return DiscretePeriodicSystem(An, Bn, Cn, p.D, ncon=p.ncon, nmeas=p.nmeas)

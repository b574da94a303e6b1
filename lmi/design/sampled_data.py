r"""The exact discrete H2 problem of a sampled-data (ZOH) design of a continuous plant.

A continuous T-periodic generalized plant :math:`\dot x = Ax + B_1w + B_2u`,
:math:`z = C_1x + D_{12}u` (unit white noise w, :math:`D_{11} = 0`) is controlled by a
discrete periodic controller running at :math:`h = T/N`: :math:`u(t) = u_k` on
:math:`[t_k, t_{k+1})`, computed from the samples :math:`x_k = x(t_k)` (or
:math:`y_k = C_2(t_k)x_k + D_{22}(t_k)u_k`).  Its H2 norm (DESIGN.md's continuous *mean*
convention, the stationary average output power)

.. math::

    J_c^2 = \frac1T\,\mathbb E\int_0^T\|z(t)\|^2dt
          = \frac1T\sum_{k=0}^{N-1}\Big(\mathbb E\begin{bmatrix}x_k\\u_k\end{bmatrix}^T
            \mathcal G_k\begin{bmatrix}x_k\\u_k\end{bmatrix} + q_k\Big)

is a discrete periodic quadratic cost with the exact intersample integrals of the
augmented system :math:`\xi = [x; u]`, :math:`\dot\xi = \mathcal A\xi + [B_1; 0]w`,
:math:`\mathcal A = \begin{bmatrix}A & B_2\\0 & 0\end{bmatrix}`, output
:math:`z = [C_1\ D_{12}]\xi` (Van Loan, IEEE TAC 23(3), 1978; Chen & Francis,
*Optimal Sampled-Data Control Systems*, 1995):

.. math::

    \Phi_{\mathcal A}(t_{k+1},t_k) = \begin{bmatrix}A_{d,k} & B_{d,k}\\0 & I\end{bmatrix},\quad
    \mathcal G_k = \int_{t_k}^{t_{k+1}}\Phi_{\mathcal A}(s,t_k)^T[C_1\ D_{12}]^T[C_1\ D_{12}]
    \Phi_{\mathcal A}(s,t_k)\,ds,

    V_k = \int_{t_k}^{t_{k+1}}\Phi(t_{k+1},s)B_1B_1^T\Phi(t_{k+1},s)^Tds,\qquad
    q_k = \int_{t_k}^{t_{k+1}}\!\!\int_{t_k}^{t}\|C_1(t)\Phi(t,s)B_1(s)\|_F^2\,ds\,dt,

all from one call of :func:`periodic.equations.continuous_lyapunov.gramian_increments` on the
augmented system.  :math:`q_k` is the cost of the noise injected inside interval k before
the next sample; no controller can act on it.

:func:`sampled_data_plant` packs this into a :class:`~periodic.systems.DiscretePeriodicSystem`
whose **discrete (sum) H2 norm equals the continuous (mean) H2 norm of the sampled-data
loop** for every controller: disturbance :math:`[w_d; w_q]` with
:math:`B_1 = [V_k^{1/2}\ 0]`, performance output
:math:`\frac{1}{\sqrt T}[\mathcal G_k^{1/2}\xi_k;\ \sqrt{q_k}\,w_{q,k}]`.  So every discrete
design and certificate of the studio applies unchanged, and the optimal value converges to
the continuous optimum (the periodic Riccati differential equation of
:func:`periodic.design.h2_feedback.h2_state_feedback`) as N grows; what is compared is the
continuous-time H2 norm of the hybrid loop (continuous plant, ZOH, sampled state) against
the continuous-time H2 norm with the continuous-time optimal gain :math:`K(t)`.
"""

from __future__ import annotations

import numpy as np

from periodic.equations.continuous_lyapunov import gramian_increments
from periodic.errors import InvalidArgumentError
from periodic.systems import ContinuousPeriodicSystem, DiscretePeriodicSystem

__all__ = ["sampled_data_plant"]


def _psd_root(M: np.ndarray) -> np.ndarray:
    """Symmetric square roots of a stack of symmetric PSD matrices (negative parts clipped)."""
    w, v = np.linalg.eigh(0.5 * (M + np.swapaxes(M, -1, -2)))
    return (v * np.sqrt(np.clip(w, 0.0, None))[..., None, :]) @ np.swapaxes(v, -1, -2)


def sampled_data_plant(plant: ContinuousPeriodicSystem, steps: int, *, rtol: float = 1e-12) -> DiscretePeriodicSystem:
    r"""Discrete generalized plant of the ZOH sampled-data H2 problem (module docstring).

    Parameters
    ----------
    plant : ContinuousPeriodicSystem
        Generalized plant with ``ncon`` controls; :math:`D_{11} = 0`.  Measurements (if
        ``nmeas > 0``) are sampled, :math:`y_k = C_2(t_k)x_k + D_{22}(t_k)u_k`; they must
        carry no white noise (:math:`D_{21} = 0`: sampled continuous white noise has
        infinite variance).
    steps : int
        N, samples per period.
    rtol : float
        Relative accuracy of the interval integrals.

    Returns
    -------
    DiscretePeriodicSystem
        Period N; inputs :math:`[w_d\ (n);\ w_q\ (1);\ u\ (m)]`, outputs
        :math:`[z_d\ (n+m);\ z_q\ (1);\ y]`; ``ncon = m``, ``nmeas`` as the plant.  Its
        discrete H2 norm with any discrete controller is the continuous H2 norm of the
        sampled-data loop (mean convention).
    """
    if not isinstance(plant, ContinuousPeriodicSystem):
        raise InvalidArgumentError("plant", f"must be a ContinuousPeriodicSystem, got {type(plant).__name__}")
    if isinstance(steps, bool) or int(steps) != steps or int(steps) < 1:
        raise InvalidArgumentError("steps", f"must be a positive integer (samples per period), got {steps!r}")
    if plant.ncon == 0:
        raise InvalidArgumentError("plant", "has no control inputs (ncon = 0)")
    N = int(steps)
    T = plant.period
    n, m, mw = plant.n_states, plant.ncon, plant.n_disturbances
    blocks = plant.blocks()
    probe = np.linspace(0.0, T, 33)
    if np.any(blocks["D11"](probe)):
        raise InvalidArgumentError("D11", "must be zero for a continuous H2 problem (white noise through a feedthrough)")
    if plant.nmeas and np.any(blocks["D21"](probe)):
        raise InvalidArgumentError(
            "D21", "must be zero: sampled continuous white measurement noise has infinite variance"
        )
    fa, fB1, fB2, fC1, fD12 = plant.A, blocks["B1"], blocks["B2"], blocks["C1"], blocks["D12"]

    def A_aug(t):
        a = fa(t)
        out = np.zeros(a.shape[:-2] + (n + m, n + m))
        out[..., :n, :n] = a
        out[..., :n, n:] = fB2(t)
        return out

    def B_aug(t):
        b = fB1(t)
        out = np.zeros(b.shape[:-2] + (n + m, mw))
        out[..., :n, :] = b
        return out

    def C_aug(t):
        return np.concatenate([fC1(t), fD12(t)], axis=-1)

    grid = np.linspace(0.0, T, N + 1)
    inc = gramian_increments(A_aug, B_aug, C_aug, grid, rtol=rtol)
    Ad, Bd = inc.Phi[:, :n, :n], inc.Phi[:, :n, n:]
    Vroot = _psd_root(inc.W[:, :n, :n])
    Groot = _psd_root(inc.G) / np.sqrt(T)
    qroot = np.sqrt(np.clip(inc.q, 0.0, None) / T)

    tk = grid[:-1]
    pz = n + m + 1
    B = np.zeros((N, n, n + 1 + m))
    B[:, :, :n] = Vroot
    B[:, :, n + 1 :] = Bd
    C1 = np.zeros((N, pz, n))
    C1[:, : n + m, :] = Groot[:, :, :n]
    D = np.zeros((N, pz, n + 1 + m))
    D[:, : n + m, n + 1 :] = Groot[:, :, n:]
    D[:, n + m, n] = qroot
    if plant.nmeas:
        C2 = blocks["C2"](tk)
        D22 = blocks["D22"](tk)
        C = np.concatenate([C1, C2], axis=1)
        Dy = np.zeros((N, plant.nmeas, n + 1 + m))
        Dy[:, :, n + 1 :] = D22
        D = np.concatenate([D, Dy], axis=1)
    else:
        C = C1
    return DiscretePeriodicSystem(Ad, B, C, D, ncon=m, nmeas=plant.nmeas)

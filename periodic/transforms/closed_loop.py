r"""Closed loops of a generalized plant with periodic state, static or dynamic feedback.

Generalized plant (h2syn partition, DESIGN.md)::

    x+ = A x + B1 w + B2 u,   z = C1 x + D11 w + D12 u,   y = C2 x + D21 w + D22 u

(``x+`` is :math:`x_{k+1}` or :math:`\dot x`).  Feedback signs follow DESIGN.md:
``u = K x`` (state feedback, closed loop A + B2 K), ``u = F y`` (static output
feedback), and the dynamic controller :math:`\xi^+ = A_c\xi + B_c y`,
:math:`u = C_c\xi + D_c y`.  Every function returns the w -> z closed loop.
"""

from __future__ import annotations

import numpy as np

from periodic.errors import InvalidArgumentError, NumericalError
from periodic.systems import ContinuousPeriodicSystem, DiscretePeriodicSystem

__all__ = ["state_feedback_loop", "static_output_feedback_loop", "dynamic_output_feedback_loop"]


def _check_gain(name: str, K: np.ndarray, N: int, rows: int, cols: int) -> np.ndarray:
    K = np.asarray(K, dtype=float)
    if K.ndim == 2:
        K = np.broadcast_to(K, (N,) + K.shape)
    if K.shape != (N, rows, cols):
        raise InvalidArgumentError(name, f"must have shape ({N}, {rows}, {cols}) or ({rows}, {cols}), got {K.shape}")
    if not np.all(np.isfinite(K)):
        raise InvalidArgumentError(name, "contains NaN or inf")
    return K


def state_feedback_loop(plant, K):
    """w -> z closed loop with ``u = K x``: (A + B2 K, B1, C1 + D12 K, D11).

    ``K`` is an array (N, m, n) for a discrete plant, or a callable t -> (m, n) (or a
    :class:`~periodic.systems.PeriodicFunction`) for a continuous plant; the continuous
    closed loop keeps the plant's breakpoints (a gain that switches elsewhere: add its
    switching times with ``with_breakpoints``).
    """
    if plant.ncon == 0:
        raise InvalidArgumentError("plant", "has no control inputs (ncon = 0)")
    if isinstance(plant, DiscretePeriodicSystem):
        K = _check_gain("K", K, plant.period, plant.ncon, plant.n_states)
        return DiscretePeriodicSystem(plant.A + plant.B2 @ K, plant.B1, plant.C1 + plant.D12 @ K, plant.D11)
    b = plant.blocks()
    Kf = K

    def A(t):
        return plant.A(t) + b["B2"](t) @ Kf(t)

    def C(t):
        return b["C1"](t) + b["D12"](t) @ Kf(t)

    return ContinuousPeriodicSystem(A, b["B1"], C, b["D11"], period=plant.period, breakpoints=plant.breakpoints)


def _solve_loop(D22, F):
    """Fbar = (I - F D22)^-1 F: the gain seen by the state once u = F y is solved for u."""
    m = F.shape[-2]
    T = np.eye(m) - F @ D22
    cond = np.linalg.cond(T)
    if np.any(~np.isfinite(cond)) or np.max(cond) > 1e12:
        raise NumericalError("the feedback u = F y with D22 is not well posed: I - F D22 is singular")
    return np.linalg.solve(T, F)


def static_output_feedback_loop(plant: DiscretePeriodicSystem, F) -> DiscretePeriodicSystem:
    r"""w -> z closed loop with ``u = F y`` (discrete plant).

    With :math:`\bar F = (I - F D_{22})^{-1}F`:
    :math:`A + B_2\bar FC_2`, :math:`B_1 + B_2\bar FD_{21}`, :math:`C_1 + D_{12}\bar FC_2`,
    :math:`D_{11} + D_{12}\bar FD_{21}`.
    """
    if not isinstance(plant, DiscretePeriodicSystem):
        raise InvalidArgumentError("plant", "static output feedback loops are built for discrete plants")
    if plant.nmeas == 0:
        raise InvalidArgumentError("plant", "has no measurements (nmeas = 0)")
    F = _check_gain("F", F, plant.period, plant.ncon, plant.nmeas)
    Fb = _solve_loop(plant.D22, F) if np.any(plant.D22) else F
    return DiscretePeriodicSystem(
        plant.A + plant.B2 @ Fb @ plant.C2,
        plant.B1 + plant.B2 @ Fb @ plant.D21,
        plant.C1 + plant.D12 @ Fb @ plant.C2,
        plant.D11 + plant.D12 @ Fb @ plant.D21,
    )


def dynamic_output_feedback_loop(plant: DiscretePeriodicSystem, Ac, Bc, Cc, Dc) -> DiscretePeriodicSystem:
    r"""w -> z closed loop with a periodic dynamic controller (discrete plant).

    Controller :math:`\xi_{k+1} = A_c\xi_k + B_cy_k`, :math:`u_k = C_c\xi_k + D_cy_k`; the
    loop through :math:`D_{22}` is solved exactly (:math:`T = I - D_cD_{22}`).  State
    :math:`[x; \xi]`.
    """
    if not isinstance(plant, DiscretePeriodicSystem):
        raise InvalidArgumentError("plant", "dynamic output feedback loops are built for discrete plants")
    N, m, p = plant.period, plant.ncon, plant.nmeas
    Ac = np.asarray(Ac, dtype=float)
    if Ac.ndim != 3 or Ac.shape[0] != N or Ac.shape[1] != Ac.shape[2]:
        raise InvalidArgumentError("Ac", f"must have shape ({N}, nc, nc), got {Ac.shape}")
    nc = Ac.shape[1]
    Bc = _check_gain("Bc", Bc, N, nc, p)
    Cc = _check_gain("Cc", Cc, N, m, nc)
    Dc = _check_gain("Dc", Dc, N, m, p)
    D22 = plant.D22
    # u = Tinv (Cc xi + Dc (C2 x + D21 w)),  T = I - Dc D22
    if np.any(D22):
        Tmat = np.eye(m) - Dc @ D22
        if np.max(np.linalg.cond(Tmat)) > 1e12:
            raise NumericalError("the controller loop through D22 is not well posed: I - Dc D22 is singular")
        Tinv = np.linalg.inv(Tmat)
    else:
        Tinv = np.broadcast_to(np.eye(m), (N, m, m))
    Ux = Tinv @ Dc @ plant.C2
    Uxi = Tinv @ Cc
    Uw = Tinv @ Dc @ plant.D21
    # y = C2 x + D21 w + D22 u
    Yx = plant.C2 + D22 @ Ux
    Yxi = D22 @ Uxi
    Yw = plant.D21 + D22 @ Uw
    A = np.block([[plant.A + plant.B2 @ Ux, plant.B2 @ Uxi], [Bc @ Yx, Ac + Bc @ Yxi]])
    B = np.concatenate([plant.B1 + plant.B2 @ Uw, Bc @ Yw], axis=1)
    C = np.concatenate([plant.C1 + plant.D12 @ Ux, plant.D12 @ Uxi], axis=2)
    D = plant.D11 + plant.D12 @ Uw
    return DiscretePeriodicSystem(A, B, C, D)

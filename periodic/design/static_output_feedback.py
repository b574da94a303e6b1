r"""Periodic static output feedback by gradient descent (Varga & Pieters).

A. Varga and S. Pieters, "A computational approach for optimal periodic output feedback
control", IEEE CACSD 1996 / Automatica 34(4), 1998; Brillante et al. 2016, eqs 3.12--3.18 and Brillante et al. 2015
eqs 10--14.  For ``u_k = F_k y_k`` on a discrete generalized plant (with
:math:`D_{22}` absorbed through :math:`\bar F = (I - FD_{22})^{-1}F`) the closed loop is
:math:`\bar A = A + B_2\bar FC_2`, :math:`\bar B = B_1 + B_2\bar FD_{21}`,
:math:`\bar C = C_1 + D_{12}\bar FC_2`, :math:`\bar D = D_{11} + D_{12}\bar FD_{21}`, and the
cost is the squared H2 norm (sum convention, DESIGN.md)

.. math::

    J(F) = \operatorname{tr}(\sigma\mathcal P\,\mathcal G) + \sum_k\|\bar D_k\|_F^2
         = \sum_k \operatorname{tr}(\bar B_k^TP_{k+1}\bar B_k + \bar D_k^T\bar D_k),

with the reverse and forward periodic Lyapunov equations (Brillante et al. 2016, eqs 3.15, 3.16)

.. math::

    P_k = \bar A_k^TP_{k+1}\bar A_k + \bar C_k^T\bar C_k,\qquad
    S_{k+1} = \bar A_kS_k\bar A_k^T + \mathcal G_k,\quad \mathcal G_k = \bar B_k\bar B_k^T .

This is Varga--Pieters' :math:`\operatorname{tr}(\sigma\mathcal P\mathcal G)` with the periodic
weight :math:`\mathcal G_k = \bar B_k\bar B_k^T` (every phase excited), which makes J the
H2 norm squared; Brillante et al.'s (2016) weights :math:`z^TQz + u^TRu` are the special case
:math:`C_1 = [Q^{1/2}C_z; 0]`, :math:`D_{12} = [Q^{1/2}D_{zu}; R^{1/2}]`.  The gradient
(Brillante et al. 2016, eq. 3.14, here with the disturbance feedthrough terms) is

.. math::

    \frac{\partial J}{\partial \bar F_k} = 2\big[B_{2k}^TP_{k+1}(\bar A_kS_kC_{2k}^T + \bar B_kD_{21k}^T)
      + D_{12k}^T(\bar C_kS_kC_{2k}^T + \bar D_kD_{21k}^T)\big],

summed over k for a constant gain.  Minimization by SciPy's L-BFGS-B.  An unstable start
is handled as in Varga & Pieters: the plant is scaled, :math:`A \to sA`,
:math:`B \to sB` with :math:`s = (1.01\rho)^{-1/N}`, the scaled problem is optimized a
little, and this is repeated until the unscaled closed loop is stable.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.optimize import minimize

from periodic.transforms.closed_loop import static_output_feedback_loop
from periodic.design.certificate import DesignResult, certify
from periodic.equations.discrete_lyapunov import periodic_lyapunov_forward, periodic_lyapunov_reverse
from periodic.errors import ConvergenceError, InvalidArgumentError, NotStabilizingError, NumericalError
from periodic.linalg.monodromy import product_log_eigenvalues
from periodic.analysis.h2 import h2_norm
from periodic.systems import DiscretePeriodicSystem

__all__ = ["pof_cost", "pof_cost_and_gradient", "periodic_output_feedback"]


def _tr(M):
    return np.swapaxes(M, -1, -2)


def _loop_matrices(plant: DiscretePeriodicSystem, Fb: np.ndarray, scale: float = 1.0):
    A = scale * (plant.A + plant.B2 @ Fb @ plant.C2)
    B = scale * (plant.B1 + plant.B2 @ Fb @ plant.D21)
    C = plant.C1 + plant.D12 @ Fb @ plant.C2
    D = plant.D11 + plant.D12 @ Fb @ plant.D21
    return A, B, C, D


def _spectral_radius(A: np.ndarray) -> float:
    logs, _ = product_log_eigenvalues(A)
    return float(np.exp(np.max(logs.real)))


def pof_cost_and_gradient(plant: DiscretePeriodicSystem, Fb: np.ndarray, scale: float = 1.0):
    """J(F) and dJ/dF_k for the gain ``Fb`` acting on the D22-free loop (module docstring).

    Raises :class:`~periodic.errors.UnstableSystemError`-like NumericalError when the
    closed loop is not stable (J infinite).
    """
    A, B, C, D = _loop_matrices(plant, Fb, scale)
    if _spectral_radius(A) >= 1.0:
        raise NumericalError("closed loop unstable")
    P = periodic_lyapunov_reverse(A, _tr(C) @ C)
    S = periodic_lyapunov_forward(A, B @ _tr(B))
    Pn = np.roll(P, -1, axis=0)
    J = float(np.sum(np.einsum("kji,kjl,kli->k", B, Pn, B)) + np.sum(D * D))
    C2, D21 = plant.C2, plant.D21
    sB2 = scale * plant.B2
    grad = 2.0 * (
        _tr(sB2) @ Pn @ (A @ S @ _tr(C2) + B @ _tr(D21)) + _tr(plant.D12) @ (C @ S @ _tr(C2) + D @ _tr(D21))
    )
    return J, grad


def pof_cost(plant: DiscretePeriodicSystem, F: np.ndarray) -> float:
    """Closed-loop H2 norm squared (sum convention) of ``u = F y``; inf if unstable."""
    try:
        return float(h2_norm(static_output_feedback_loop(plant, F))) ** 2
    except NumericalError:
        return math.inf


def _to_loop_gain(plant, F):
    if not np.any(plant.D22):
        return F
    m = plant.ncon
    return np.linalg.solve(np.eye(m) - F @ plant.D22, F)


def _from_loop_gain(plant, Fb):
    if not np.any(plant.D22):
        return Fb
    m = plant.ncon
    return np.linalg.solve(np.eye(m) + Fb @ plant.D22, Fb)


def periodic_output_feedback(
    plant: DiscretePeriodicSystem,
    *,
    constant: bool = False,
    initial=None,
    max_iter: int = 500,
    gtol: float = 1e-9,
    stabilization_rounds: int = 10,
) -> DesignResult:
    r"""H2-optimal (locally) periodic static output feedback ``u = F y``.

    Parameters
    ----------
    plant : DiscretePeriodicSystem
        Generalized plant with ``ncon`` controls and ``nmeas`` measurements.
    constant : bool
        One gain for the whole period (``F_k = F``) instead of N gains.
    initial : array_like, optional
        Starting gain, (m, p) or (N, m, p); default zero.
    max_iter, gtol : int, float
        L-BFGS-B limits (``gtol`` on the projected gradient, relative to the cost).
    stabilization_rounds : int
        Rounds of the scaling homotopy when the start does not stabilize.

    Returns
    -------
    DesignResult
        ``controller["F"]`` of shape (N, m, p) (all equal when ``constant``); the
        iteration history is in ``details``.

    Raises
    ------
    NotStabilizingError
        No stabilizing gain was found from the start.
    """
    if not isinstance(plant, DiscretePeriodicSystem):
        raise InvalidArgumentError("plant", "pof is implemented for discrete plants (discretize first)")
    if plant.ncon == 0 or plant.nmeas == 0:
        raise InvalidArgumentError("plant", "static output feedback needs controls (ncon) and measurements (nmeas)")
    N, m, p = plant.period, plant.ncon, plant.nmeas
    if constant and np.any(plant.D22 != plant.D22[:1]):
        raise InvalidArgumentError(
            "constant", "a constant gain with a time-varying D22 is not supported (the loop gain would vary)"
        )
    t0 = time.perf_counter()
    if initial is None:
        F0 = np.zeros((m, p)) if constant else np.zeros((N, m, p))
    else:
        F0 = np.asarray(initial, dtype=float)
        want = (m, p) if constant else (N, m, p)
        if F0.shape == (m, p) and not constant:
            F0 = np.broadcast_to(F0, (N, m, p)).copy()
        if F0.shape != want or not np.all(np.isfinite(F0)):
            raise InvalidArgumentError("initial", f"must be a finite array of shape {want}, got {F0.shape}")
    Fb = _to_loop_gain(plant, np.broadcast_to(F0, (N, m, p)))
    shape = (m, p) if constant else (N, m, p)
    history: list[float] = []
    rounds = 0

    def expand(v):
        g = v.reshape(shape)
        return np.broadcast_to(g, (N, m, p)) if constant else g

    def run(v0, scale, iters):
        state = {"J0": None}

        def fun(v):
            try:
                J, G = pof_cost_and_gradient(plant, expand(v), scale)
            except NumericalError:
                big = 1e6 * (state["J0"] or 1.0)
                return big, np.zeros_like(v)
            if state["J0"] is None:
                state["J0"] = J
            history.append(J)
            G = G.sum(axis=0) if constant else G
            return J, G.ravel()

        fun(v0)
        J0 = state["J0"]
        return minimize(
            fun, v0, jac=True, method="L-BFGS-B",
            options={"maxiter": iters, "gtol": gtol * max(J0, 1.0), "ftol": 1e-14, "maxcor": 20},
        )

    v = (Fb[0] if constant else Fb).ravel().copy()
    rho = _spectral_radius(plant.A + plant.B2 @ expand(v) @ plant.C2)
    while rho >= 1.0:
        if rounds >= stabilization_rounds:
            raise NotStabilizingError(
                f"no stabilizing static output feedback found after {rounds} scaling rounds "
                f"(closed-loop spectral radius still {rho:.4g})"
            )
        s = (1.01 * rho) ** (-1.0 / N)
        v = run(v, s, 40).x
        rho = _spectral_radius(plant.A + plant.B2 @ expand(v) @ plant.C2)
        rounds += 1
    res = run(v, 1.0, max_iter)
    if not np.all(np.isfinite(res.x)):
        raise ConvergenceError("L-BFGS-B returned a non-finite gain")
    Fb = np.array(expand(res.x))
    F = _from_loop_gain(plant, Fb)
    J, G = pof_cost_and_gradient(plant, Fb)
    G = G.sum(axis=0) if constant else G
    grad_rel = float(np.max(np.abs(G)) * max(1.0, float(np.max(np.abs(Fb)))) / J)
    elapsed = time.perf_counter() - t0
    closed = static_output_feedback_loop(plant, F)
    cert = certify(closed, math.sqrt(J), rtol=1e-8)
    open_h2 = float(h2_norm(plant.performance_channel()))
    solver = {
        "name": "Varga-Pieters gradient, scipy L-BFGS-B",
        "status": "converged" if res.success or grad_rel < 1e-6 else f"stopped: {res.message}",
        "relative_gradient": grad_rel,
        "time_s": elapsed,
        "iterations": int(res.nit),
        "function_evaluations": int(res.nfev),
        "stabilization_rounds": rounds,
    }
    details = {"constant_gain": bool(constant), "cost_history": [float(h) for h in history[-200:]]}
    return DesignResult("pof", {"F": F}, closed, open_h2, math.sqrt(J), cert, solver, details)

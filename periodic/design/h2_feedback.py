r"""Periodic H2 designs from periodic Riccati equations (the studio's baseline engine).

* :func:`h2_state_feedback` -- periodic H2 / LQ state feedback.  Discrete: the control
  PRDE (Brillante et al. 2016, eq. 3.10) with :math:`Q = C_1^TC_1`, :math:`R = D_{12}^TD_{12}`,
  :math:`S = C_1^TD_{12}`, optimal cost (sum convention)
  :math:`J^2 = \sum_k \operatorname{tr}(B_{1k}^TP_{k+1}B_{1k} + D_{11k}^TD_{11k})`.
  Continuous: the PRDE of Camino & Santos 2018, Lemma 6, :math:`J^2 = \frac1T\int\operatorname{tr}(B_1^TXB_1)dt`.
* :func:`periodic_kalman` -- periodic Kalman predictor/filter gains (filter PRDE, eq. 3.9).
* :func:`h2_output_feedback` -- the H2-optimal periodic dynamic compensator of Brillante et al. 2016
  (eqs 3.9--3.11, Appendix 5.1--5.13): observer-based, current-estimator form (the
  controller has a feedthrough :math:`D^C = L^O`), with the :math:`D_{22} \ne 0`
  correction 5.9--5.13.  Its closed-loop H2 norm is
  :math:`J^2 = J_{FI}^2 + \sum_k\operatorname{tr}\big((R_k + B_{2k}^TP_{k+1}B_{2k})
  (K_kQ_kK_k^T + W_kW_k^T - L^O_k(C_{2k}Q_kC_{2k}^T + D_{21k}D_{21k}^T)L^{O\,T}_k)\big)`,
  the full-information cost plus the output-estimation cost (derived in the docstring of
  :func:`h2_output_feedback`), which the certificate checks.

Each returns a :class:`~periodic.design.certificate.DesignResult` whose certificate comes from the
closed loop alone (periodic Lyapunov equations and Floquet multipliers).
"""

from __future__ import annotations

import math
import time

import numpy as np

from periodic.transforms.closed_loop import dynamic_output_feedback_loop, state_feedback_loop
from periodic.equations.continuous_riccati import continuous_periodic_riccati
from periodic.design.certificate import DesignResult, certify
from periodic.equations.discrete_riccati import periodic_riccati, periodic_riccati_filter
from periodic.errors import InvalidArgumentError, NumericalError
from periodic.analysis.h2 import h2_norm
from periodic.systems import ContinuousPeriodicSystem, DiscretePeriodicSystem

__all__ = ["h2_state_feedback", "periodic_kalman", "h2_output_feedback"]


def _tr(M):
    return np.swapaxes(M, -1, -2)


def _open_loop_h2(plant) -> float:
    value = h2_norm(plant.performance_channel())
    return float(value)


def _require_control(plant) -> None:
    if not isinstance(plant, (DiscretePeriodicSystem, ContinuousPeriodicSystem)):
        raise InvalidArgumentError("plant", f"must be a periodic system, got {type(plant).__name__}")
    if plant.ncon == 0:
        raise InvalidArgumentError("plant", "has no control inputs: set ncon (the last ncon inputs are u)")


def _check_d12(D12) -> None:
    R = _tr(D12) @ D12
    if np.min(np.linalg.eigvalsh(R)) <= 1e-12 * max(1.0, float(np.abs(R).max())):
        raise InvalidArgumentError("D12", "must have full column rank at every k (R = D12'D12 must be positive definite)")


def h2_state_feedback(plant) -> DesignResult:
    r"""Periodic H2-optimal state feedback ``u = K x`` (discrete or continuous plant).

    Parameters
    ----------
    plant : DiscretePeriodicSystem or ContinuousPeriodicSystem
        Generalized plant with ``ncon`` controls and ``nmeas = 0`` (measurements, if
        present, are ignored: full state is assumed available).  :math:`D_{12}` must have
        full column rank; in continuous time :math:`D_{11}` must be zero.

    Returns
    -------
    DesignResult
        ``controller["K"]``: (N, m, n) discrete gains, or (M, m, n) samples of K(t) on a
        grid of the period (continuous: ``sol.grid``, uniform for smooth plants, where K(t) is
        their trigonometric interpolant; Chebyshev points on each smooth segment when the
        plant has breakpoints, with a piecewise interpolant).
        ``objective`` is the Riccati cost J; the certificate recomputes the closed-loop
        H2 norm from the periodic Lyapunov equations.
    """
    _require_control(plant)
    t0 = time.perf_counter()
    if isinstance(plant, DiscretePeriodicSystem):
        C1, D12 = plant.C1, plant.D12
        _check_d12(D12)
        sol = periodic_riccati(plant.A, plant.B2, _tr(C1) @ C1, _tr(D12) @ D12, _tr(C1) @ D12)
        Pn = np.roll(sol.P, -1, axis=0)
        J2 = float(np.sum(np.einsum("kji,kjl,kli->k", plant.B1, Pn, plant.B1)) + np.sum(plant.D11**2))
        K = sol.K
        solve_time = time.perf_counter() - t0
        closed = state_feedback_loop(plant, K)
        solver = {
            "name": "periodic Riccati (orthogonal pencil reduction + ordered QZ + backward sweep)",
            "status": "solved",
            "time_s": solve_time,
            "max_residual": sol.max_residual,
            "sweeps": sol.sweeps,
        }
        controller = {"K": K, "P": sol.P}
    else:
        if np.any(plant.blocks()["D11"](np.linspace(0, plant.period, 17))):
            raise InvalidArgumentError("D11", "must be zero for continuous H2 (white noise through a feedthrough)")
        sol = continuous_periodic_riccati(plant)
        B1 = plant.blocks()["B1"]
        t = sol.grid[:-1]
        J2 = float(sol.period_mean(np.einsum("kji,kjl,kli->k", B1(t), sol.X[:-1], B1(t))))
        K = sol.gain(t)
        solve_time = time.perf_counter() - t0
        closed = state_feedback_loop(plant, sol.gain)
        solver = {
            "name": "periodic Riccati differential equation (Hamiltonian multiple shooting + ordered QZ)",
            "status": "solved",
            "time_s": solve_time,
            "residual": sol.residual,
            "lap_error": sol.lap_error,
            "hamiltonian_pairing_error": sol.pairing_error,
        }
        controller = {"K": K, "X": sol.X[:-1]}
    J = math.sqrt(max(J2, 0.0))
    cert = certify(closed, J, rtol=1e-7)
    return DesignResult("riccati", controller, closed, _open_loop_h2(plant), J, cert, solver)


def periodic_kalman(plant: DiscretePeriodicSystem):
    r"""Periodic Kalman filter of the measurement channel of a discrete generalized plant.

    Filter PRDE (Brillante et al. 2016, eq. 3.9) with :math:`Q = B_1B_1^T`, :math:`R = D_{21}D_{21}^T`,
    :math:`S = B_1D_{21}^T`.  Returns the solution object with the prediction error
    covariance ``Sigma``, the predictor gains ``L`` (error dynamics :math:`A - LC_2`) and
    the current-estimator gains ``M``.
    """
    if not isinstance(plant, DiscretePeriodicSystem):
        raise InvalidArgumentError("plant", "periodic_kalman is for discrete plants")
    if plant.nmeas == 0:
        raise InvalidArgumentError("plant", "has no measurements (nmeas = 0)")
    B1, D21 = plant.B1, plant.D21
    R = D21 @ _tr(D21)
    if np.min(np.linalg.eigvalsh(R)) <= 1e-12 * max(1.0, float(np.abs(R).max())):
        raise InvalidArgumentError("D21", "must have full row rank at every k (measurement noise on every channel)")
    return periodic_riccati_filter(plant.A, plant.C2, B1 @ _tr(B1), R, B1 @ _tr(D21))


def h2_output_feedback(plant: DiscretePeriodicSystem) -> DesignResult:
    r"""H2-optimal periodic dynamic output feedback from two periodic Riccati equations.

    Brillante et al. 2016, Appendix (eqs 5.1--5.13), signs for ``u = K x``:

    .. math::

        L_k = (A_kQ_kC_{2k}^T + B_{1k}D_{21k}^T)V_k^{-1},\quad
        V_k = C_{2k}Q_kC_{2k}^T + D_{21k}D_{21k}^T,

        K_k = -\Lambda_k^{-1}(B_{2k}^TP_{k+1}A_k + D_{12k}^TC_{1k}),\quad
        W_k = -\Lambda_k^{-1}(B_{2k}^TP_{k+1}B_{1k} + D_{12k}^TD_{11k}),\quad
        \Lambda_k = B_{2k}^TP_{k+1}B_{2k} + D_{12k}^TD_{12k},

        L^O_k = (K_kQ_kC_{2k}^T + W_kD_{21k}^T)V_k^{-1},

        A^C = A - LC_2 + B_2K - B_2L^OC_2,\ B^C = L + B_2L^O,\ C^C = K - L^OC_2,\ D^C = L^O,

    then the :math:`D_{22}` correction :math:`T = I + D^CD_{22}`,
    :math:`\tilde A^C = A^C - B^CD_{22}T^{-1}C^C`, :math:`\tilde B^C = B^C - B^CD_{22}T^{-1}D^C`,
    :math:`\tilde C^C = T^{-1}C^C`, :math:`\tilde D^C = T^{-1}D^C`.  (P: control PRDE 3.10;
    Q: filter PRDE 3.9, the one-step prediction error covariance.)

    Predicted cost.  With :math:`e = x - \hat x_{k|k-1}` the closed loop separates into the
    full-information part and the output-estimation part; the latter is driven by the
    innovation :math:`\nu_k = C_2e_k + D_{21}w_k` (covariance :math:`V_k`) and weighted by
    :math:`\Lambda_k`, giving

    .. math::

        J^2 = \sum_k \operatorname{tr}(B_1^TP_{k+1}B_1 + D_{11}^TD_{11})
            - \operatorname{tr}(\Lambda_k W_kW_k^T)
            + \operatorname{tr}\big(\Lambda_k(K_kQ_kK_k^T + W_kW_k^T - L^O_kV_kL^{O\,T}_k)\big),

    checked against the certificate (closed-loop periodic Lyapunov equation).

    Parameters
    ----------
    plant : DiscretePeriodicSystem
        Generalized plant with ``ncon`` controls and ``nmeas`` measurements;
        :math:`D_{12}` full column rank, :math:`D_{21}` full row rank.

    Returns
    -------
    DesignResult
        ``controller`` holds ``Ac, Bc, Cc, Dc`` (period N, order n) and the Riccati data.
    """
    if not isinstance(plant, DiscretePeriodicSystem):
        raise InvalidArgumentError("plant", "h2-output is implemented for discrete plants (discretize first)")
    _require_control(plant)
    if plant.nmeas == 0:
        raise InvalidArgumentError("plant", "has no measurements (nmeas = 0): use the state-feedback design")
    _check_d12(plant.D12)
    t0 = time.perf_counter()
    A, B1, B2, C1, C2 = plant.A, plant.B1, plant.B2, plant.C1, plant.C2
    D11, D12, D21, D22 = plant.D11, plant.D12, plant.D21, plant.D22
    ctrl = periodic_riccati(A, B2, _tr(C1) @ C1, _tr(D12) @ D12, _tr(C1) @ D12)
    filt = periodic_kalman(plant)
    P, Q = ctrl.P, filt.Sigma
    Pn = np.roll(P, -1, axis=0)
    Lam = _tr(B2) @ Pn @ B2 + _tr(D12) @ D12
    K = ctrl.K
    W = -np.linalg.solve(Lam, _tr(B2) @ Pn @ B1 + _tr(D12) @ D11)
    V = C2 @ Q @ _tr(C2) + D21 @ _tr(D21)
    L = _tr(np.linalg.solve(V, _tr(A @ Q @ _tr(C2) + B1 @ _tr(D21))))
    LO = _tr(np.linalg.solve(V, _tr(K @ Q @ _tr(C2) + W @ _tr(D21))))
    Ac = A - L @ C2 + B2 @ K - B2 @ LO @ C2
    Bc = L + B2 @ LO
    Cc = K - LO @ C2
    Dc = LO
    if np.any(D22):
        m = plant.ncon
        T = np.eye(m) + Dc @ D22
        if np.max(np.linalg.cond(T)) > 1e12:
            raise NumericalError("the D22 correction is not well posed: I + Dc D22 is singular")
        Ti_C = np.linalg.solve(T, Cc)
        Ti_D = np.linalg.solve(T, Dc)
        Ac, Bc, Cc, Dc = Ac - Bc @ D22 @ Ti_C, Bc - Bc @ D22 @ Ti_D, Ti_C, Ti_D
    J2_fi = np.sum(np.einsum("kji,kjl,kli->k", B1, Pn, B1)) + np.sum(D11**2) - np.sum(np.einsum("kij,kjl,kil->k", Lam, W, W))
    J2_oe = np.sum(np.einsum("kij,kji->k", Lam, K @ Q @ _tr(K) + W @ _tr(W) - LO @ V @ _tr(LO)))
    J = math.sqrt(max(float(J2_fi + J2_oe), 0.0))
    solve_time = time.perf_counter() - t0
    closed = dynamic_output_feedback_loop(plant, Ac, Bc, Cc, Dc)
    cert = certify(closed, J, rtol=1e-6)
    solver = {
        "name": "two periodic Riccati equations (control + filter), Brillante et al. 2016, Appendix",
        "status": "solved",
        "time_s": solve_time,
        "max_residual_control": ctrl.max_residual,
        "max_residual_filter": filt.max_residual,
    }
    controller = {"Ac": Ac, "Bc": Bc, "Cc": Cc, "Dc": Dc, "P": P, "Sigma": Q}
    return DesignResult("h2-output", controller, closed, _open_loop_h2(plant), J, cert, solver)

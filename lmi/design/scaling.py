r"""Diagonal state scaling that balances the unknowns of the H2 LMIs (numerics only).

Mechanical plants mix positions and velocities, and sampled-data weights mix scales: on
the rotor-blade plant the diagonal of the closed-loop covariance :math:`X` spans 1e-6..1
and that of the Riccati solution :math:`P` 20..4e6, and Clarabel stops with a numerical
error.  A constant state transformation :math:`x = D\tilde x`,
:math:`D = \operatorname{diag}(d)`, changes neither the H2 norm nor the optimal controller
(:math:`K = \tilde KD^{-1}`; output feedback is unchanged), but rescales the unknowns to
:math:`\tilde X = D^{-1}XD^{-1}` and :math:`\tilde P = DPD`.  The choice

.. math::

    d_i = \big(\overline{X}_{ii}/\overline{P}_{ii}\big)^{1/4},

with the period averages of the diagonals of the stabilizing periodic Riccati solution
:math:`P_k` and of the optimal closed-loop covariance :math:`X_k` (both O(N n^3), from
:func:`periodic.equations.discrete_riccati.periodic_riccati` and the periodic Lyapunov equation),
makes :math:`\tilde X_{ii} = \tilde P_{ii} = (\overline X_{ii}\overline P_{ii})^{1/2}`: the
diagonal balancing of the two gramians of the optimal loop.  The Riccati solution is used
for coordinates only -- the LMI is solved, and certified, on its own.  If the Riccati
equation has no stabilizing solution the scaling is the identity (the LMI then reports
the infeasibility itself).
"""

from __future__ import annotations

import numpy as np

from periodic.equations.discrete_lyapunov import periodic_lyapunov_forward
from periodic.equations.discrete_riccati import periodic_riccati
from periodic.errors import NumericalError
from periodic.systems import DiscretePeriodicSystem

__all__ = ["balancing_scaling", "balancing_and_signal_scaling", "scale_signals", "scale_states"]


def _tr(M: np.ndarray) -> np.ndarray:
    return np.swapaxes(M, -1, -2)


def _balanced_diagonals(plant: DiscretePeriodicSystem):
    """Period-averaged diagonals (x, p) of the optimal loop's X and P, or None."""
    n = plant.n_states
    C1, D12 = plant.C1, plant.D12
    try:
        sol = periodic_riccati(plant.A, plant.B2, _tr(C1) @ C1, _tr(D12) @ D12, _tr(C1) @ D12)
        Acl = plant.A + plant.B2 @ sol.K
        V = plant.B1 @ _tr(plant.B1)
        X = periodic_lyapunov_forward(Acl, V + 1e-9 * max(1.0, float(np.max(np.abs(V)))) * np.eye(n))
    except (NumericalError, np.linalg.LinAlgError):
        return None
    idx = np.arange(n)
    x = np.mean(X[:, idx, idx], axis=0)
    p = np.mean(sol.P[:, idx, idx], axis=0)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(p))) or np.max(p) <= 0 or np.max(x) <= 0:
        return None
    return np.maximum(x, 1e-300), np.maximum(p, 1e-12 * np.max(p))


def balancing_scaling(plant: DiscretePeriodicSystem) -> np.ndarray:
    """The vector d of the module docstring, normalized to geometric mean 1.

    Ones when the periodic Riccati equation has no stabilizing solution.  Tiny diagonal
    entries are regularized (an unexcited state gets :math:`10^{-9}` of the noise, an
    unweighted one :math:`10^{-12}` of the largest weight).
    """
    return balancing_and_signal_scaling(plant)[0]


def balancing_and_signal_scaling(plant: DiscretePeriodicSystem) -> tuple[np.ndarray, float, float]:
    r"""The state scaling d and scalar disturbance/performance scalings (s, c).

    With :math:`B_1 \to sB_1`, :math:`C_1 \to cC_1`, :math:`D_{12} \to cD_{12}`,
    :math:`D_{11} \to csD_{11}` the gains are unchanged, :math:`X \to s^2X`,
    :math:`P \to c^2P` and the H2 norm squared scales by :math:`(cs)^2`.  The choice
    :math:`s^2 = 1/\operatorname{mean}_i\tilde X_{ii}`,
    :math:`c^2 = 1/\operatorname{mean}_i\tilde P_{ii}` puts the balanced gramians at
    unit size, so that the solver's absolute feasibility tolerance is a relative one (on
    the rotor blade sampled at N = 28 the covariance is about 1e-3 and a violation of
    3e-7 was a 2 % error in a guaranteed cost).  (1, 1) when d is the identity fallback.
    """
    diag = _balanced_diagonals(plant)
    if diag is None:
        return np.ones(plant.n_states), 1.0, 1.0
    x, p = diag
    d = (x / p) ** 0.25
    d = d / np.exp(np.mean(np.log(d)))
    s = float(1.0 / np.sqrt(np.mean(x / d**2)))
    c = float(1.0 / np.sqrt(np.mean(p * d**2)))
    return d, s, c


def scale_signals(plant: DiscretePeriodicSystem, s: float, c: float, r: float = 1.0) -> DiscretePeriodicSystem:
    r"""The plant with disturbances scaled by s, performance outputs by c and controls by r.

    With ``r = 1`` the gains are unchanged; otherwise :math:`u = r\tilde u` and the gain of
    :math:`\tilde u` is :math:`K/r`.
    """
    nw, nz = plant.n_disturbances, plant.n_performance
    B = plant.B.copy()
    C = plant.C.copy()
    D = plant.D.copy()
    B[:, :, :nw] *= s
    B[:, :, nw:] *= r
    C[:, :nz, :] *= c
    D[:, :nz, :] *= c
    D[:, :, :nw] *= s
    D[:, :, nw:] *= r
    return DiscretePeriodicSystem(plant.A, B, C, D, ncon=plant.ncon, nmeas=plant.nmeas)


def scale_states(plant: DiscretePeriodicSystem, d: np.ndarray) -> DiscretePeriodicSystem:
    r"""The plant in the coordinates :math:`\tilde x = D^{-1}x`: :math:`(D^{-1}AD, D^{-1}B, CD, D)`."""
    d = np.asarray(d, dtype=float)
    return DiscretePeriodicSystem(
        plant.A * d[None, None, :] / d[None, :, None],
        plant.B / d[None, :, None],
        plant.C * d[None, None, :],
        plant.D,
        ncon=plant.ncon,
        nmeas=plant.nmeas,
    )

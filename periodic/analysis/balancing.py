r"""Periodic square-root balancing and balanced truncation (time-varying balancing at every k).

With the reachability and observability gramians of a stable N-periodic system,
:math:`S_{k+1} = A_kS_kA_k^T + B_kB_k^T` and :math:`P_k = A_k^TP_{k+1}A_k + C_k^TC_k`
(:mod:`periodic.equations.discrete_lyapunov`), their factors :math:`S_k = L_kL_k^T`,
:math:`P_k = R_kR_k^T` and the SVD :math:`R_k^TL_k = U_k\Sigma_kV_k^T`, the balancing maps
restricted to the first r Hankel singular values are (Varga, "Balancing related methods
for minimal realization of periodic systems", SCL 36, 1999)

.. math::

    T_k = L_kV_{k,r}\Sigma_{k,r}^{-1/2},\qquad T_k^{+} = \Sigma_{k,r}^{-1/2}U_{k,r}^TR_k^T,

and a system is projected as :math:`(T^{+}_{k+1}A_kT_k,\ T^{+}_{k+1}B_k,\ C_kT_k,\ D_k)`.
For r = n the projection is a change of coordinates; for r < n it is the balanced
truncation.
"""

from __future__ import annotations

import numpy as np

from periodic.equations.discrete_lyapunov import periodic_lyapunov_forward, periodic_lyapunov_reverse
from periodic.errors import InvalidArgumentError, NumericalError
from periodic.systems import DiscretePeriodicSystem

__all__ = ["square_root_balancing", "project", "balanced_truncation"]


def _psd_factor(S: np.ndarray) -> np.ndarray:
    w, V = np.linalg.eigh(0.5 * (S + S.T))
    return V * np.sqrt(np.clip(w, 0.0, None))


def square_root_balancing(S: np.ndarray, P: np.ndarray, order: int | None = None, *, tol: float = 1e-3):
    """Balancing maps from the gramians (module docstring).

    Parameters
    ----------
    S, P : ndarray, shape (N, n, n)
        Reachability and observability gramians.
    order : int, optional
        r; by default the number of period-averaged Hankel singular values above ``tol``
        times the largest.

    Returns
    -------
    T, Tplus : list of ndarray
        :math:`T_k` (n, r) and :math:`T^{+}_k` (r, n), k = 0..N-1.
    hsv : ndarray, shape (N, n)
        Hankel singular values at every k.

    Raises
    ------
    InvalidArgumentError
        ``order`` outside 1..n.
    NumericalError
        A kept Hankel singular value is numerically zero (the system has a lower order).
    """
    N, n = S.shape[0], S.shape[1]
    facts = []
    for k in range(N):
        L, R = _psd_factor(S[k]), _psd_factor(P[k])
        U, sv, Vt = np.linalg.svd(R.T @ L)
        facts.append((L, R, U, sv, Vt))
    hsv = np.array([f[3] for f in facts])
    if order is None:
        mean = hsv.mean(axis=0)
        order = int(np.sum(mean > tol * mean[0]))
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or not 1 <= order <= n:
        raise InvalidArgumentError("order", f"must be an integer in 1..{n}, got {order!r}")
    r = int(order)
    small = [k for k in range(N) if not hsv[k, r - 1] > 1e-13 * hsv[k, 0]]
    if small:
        k = small[0]
        raise NumericalError(
            f"step {k}: numerical order below {r} (Hankel singular values {hsv[k, 0]:.3g} .. {hsv[k, r - 1]:.3g})"
        )
    T = [L @ Vt[:r].T / np.sqrt(sv[:r]) for L, R, U, sv, Vt in facts]
    Tplus = [(U[:, :r] / np.sqrt(sv[:r])).T @ R.T for L, R, U, sv, Vt in facts]
    return T, Tplus, hsv


def project(system: DiscretePeriodicSystem, T, Tplus) -> DiscretePeriodicSystem:
    """:math:`(T^{+}_{k+1}A_kT_k,\\ T^{+}_{k+1}B_k,\\ C_kT_k,\\ D_k)`, same input/output partition."""
    N = system.period
    A = np.stack([Tplus[(k + 1) % N] @ system.A[k] @ T[k] for k in range(N)])
    B = np.stack([Tplus[(k + 1) % N] @ system.B[k] for k in range(N)])
    C = np.stack([system.C[k] @ T[k] for k in range(N)])
    return DiscretePeriodicSystem(A, B, C, system.D, ncon=system.ncon, nmeas=system.nmeas)


def balanced_truncation(G: DiscretePeriodicSystem, order: int | None = None, *, tol: float = 1e-3):
    """Balanced truncation of a stable periodic system (module docstring).

    Returns ``(model, hankel_singular_values (N, n))``; the order, unless given, is the
    number of period-averaged Hankel singular values above ``tol`` times the largest.
    """
    S = periodic_lyapunov_forward(G.A, G.B @ np.swapaxes(G.B, 1, 2))
    P = periodic_lyapunov_reverse(G.A, np.swapaxes(G.C, 1, 2) @ G.C)
    T, Tplus, hsv = square_root_balancing(S, P, order, tol=tol)
    return project(G, T, Tplus), hsv

r"""LTI reformulations of discrete periodic systems, as python-control ``StateSpace``.

* :func:`lift` -- the time-lifted system (Meyer & Burrus, IEEE TCAS 22, 1975), sampled
  at k = jN: state :math:`\bar x_j = x_{jN}`, stacked input
  :math:`\bar u_j = [u_{jN}; \dots; u_{jN+N-1}]` and output
  :math:`\bar y_j = [y_{jN}; \dots; y_{jN+N-1}]`,

  .. math::

      \bar x_{j+1} = \Phi\bar x_j + \bar B\bar u_j,\qquad
      \bar y_j = \bar C\bar x_j + \bar D\bar u_j,

  with :math:`\Phi(i, l) = A_{i-1}\cdots A_l` (:math:`\Phi(l, l) = I`),
  :math:`\Phi = \Phi(N, 0)`, :math:`\bar B = [\Phi(N,1)B_0,\ \Phi(N,2)B_1,\ \dots,\ B_{N-1}]`,
  :math:`\bar C = [C_0;\ C_1\Phi(1,0);\ \dots;\ C_{N-1}\Phi(N-1,0)]` and :math:`\bar D`
  block lower triangular, :math:`\bar D_{il} = D_i` (i = l),
  :math:`C_i\Phi(i, l+1)B_l` (i > l), 0 (i < l).  The lifting forms products of the
  :math:`A_k`; use it for interoperability, not where their conditioning matters.
* :func:`cyclic_reformulation` -- the Nn-dimensional cyclic system of Bittanti &
  Colaneri (Automatica 36, 2000), running at the original rate:

  .. math::

      \hat A = \begin{bmatrix} 0 & & & A_{N-1}\\ A_0 & 0 & & \\ & \ddots & \ddots & \\
               & & A_{N-2} & 0\end{bmatrix},\quad
      \hat B = (\text{the same pattern with } B_k),\quad
      \hat C = \operatorname{blockdiag}(C_k),\quad \hat D = \operatorname{blockdiag}(D_k).

  At time t the state :math:`x_t` sits in block :math:`t \bmod N` of :math:`\hat x_t`
  (the others are 0), and likewise the input and the output.
* :func:`from_statespace` and :func:`frozen_statespace` -- an LTI model as a periodic
  system, and the frozen-time model at sample k.

The H2 norms of the lifted and of the cyclic system both equal the periodic H2 norm of
:func:`periodic.analysis.h2.h2_norm` (sum convention), and the poles of the cyclic system are the
N-th roots of the Floquet multipliers.
"""

from __future__ import annotations

import numbers

import control
import numpy as np

from periodic.errors import InvalidArgumentError
from periodic.systems import DiscretePeriodicSystem

__all__ = ["lift", "cyclic_reformulation", "from_statespace", "frozen_statespace"]


def _check_system(system) -> DiscretePeriodicSystem:
    if not isinstance(system, DiscretePeriodicSystem):
        raise InvalidArgumentError("system", f"must be a DiscretePeriodicSystem, got {type(system).__name__}")
    return system


def _check_dt(dt) -> bool | float:
    if dt is True:
        return True
    if isinstance(dt, numbers.Real) and not isinstance(dt, bool) and np.isfinite(dt) and dt > 0:
        return float(dt)
    raise InvalidArgumentError("dt", f"must be True (unspecified) or a positive sampling time, got {dt!r}")


def _check_index(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InvalidArgumentError(name, f"must be an integer, got {value!r}")
    return int(value)


def lift(system: DiscretePeriodicSystem, *, dt: bool | float = True) -> control.StateSpace:
    r"""Time-lifted LTI system of a discrete periodic system (module docstring).

    Parameters
    ----------
    system : DiscretePeriodicSystem
        Period N, n states, m inputs, p outputs.
    dt : True or float
        Sampling time of the periodic system; the lifted system samples every
        ``N * dt`` (``True``, the default, leaves it unspecified).

    Returns
    -------
    control.StateSpace
        n states, N m inputs, N p outputs; input block l is :math:`u_{jN+l}`, output
        block i is :math:`y_{jN+i}`.

    Examples
    --------
    >>> import numpy as np
    >>> from periodic import DiscretePeriodicSystem
    >>> s = DiscretePeriodicSystem(np.array([[[2.0]], [[3.0]]]), np.ones((2, 1, 1)), np.ones((2, 1, 1)))
    >>> L = lift(s)
    >>> L.A.item(), L.B.tolist(), L.D.tolist()
    (6.0, [[3.0, 1.0]], [[0.0, 0.0], [1.0, 0.0]])
    """
    s = _check_system(system)
    dt = _check_dt(dt)
    N, n, m, p = s.period, s.n_states, s.n_inputs, s.n_outputs
    A, B, C, D = s.A, s.B, s.C, s.D
    Bbar = np.zeros((n, N * m))
    tail = np.eye(n)  # Phi(N, l + 1), built from the end of the period
    for l in range(N - 1, -1, -1):
        Bbar[:, l * m : (l + 1) * m] = tail @ B[l]
        tail = tail @ A[l]
    Phi = tail
    Cbar = np.zeros((N * p, n))
    head = np.eye(n)  # Phi(i, 0)
    for i in range(N):
        Cbar[i * p : (i + 1) * p] = C[i] @ head
        head = A[i] @ head
    Dbar = np.zeros((N * p, N * m))
    for l in range(N):
        Dbar[l * p : (l + 1) * p, l * m : (l + 1) * m] = D[l]
        response = B[l]  # state at time l + 1 after a unit impulse at time l
        for i in range(l + 1, N):
            Dbar[i * p : (i + 1) * p, l * m : (l + 1) * m] = C[i] @ response
            response = A[i] @ response
    return control.ss(Phi, Bbar, Cbar, Dbar, N * dt if dt is not True else True)


def cyclic_reformulation(system: DiscretePeriodicSystem, *, dt: bool | float = True) -> control.StateSpace:
    r"""Cyclic reformulation (Bittanti & Colaneri, Automatica 36, 2000).

    Parameters
    ----------
    system : DiscretePeriodicSystem
    dt : True or float
        Sampling time (the cyclic system runs at the original rate).

    Returns
    -------
    control.StateSpace
        N n states, N m inputs, N p outputs; :math:`\hat A` has :math:`A_j` in block
        (j+1, j) and :math:`A_{N-1}` in block (0, N-1), :math:`\hat B` the same pattern
        with :math:`B_j`, :math:`\hat C`, :math:`\hat D` block diagonal.
    """
    s = _check_system(system)
    dt = _check_dt(dt)
    N, n, m, p = s.period, s.n_states, s.n_inputs, s.n_outputs
    Ahat = np.zeros((N * n, N * n))
    Bhat = np.zeros((N * n, N * m))
    Chat = np.zeros((N * p, N * n))
    Dhat = np.zeros((N * p, N * m))
    for j in range(N):
        nxt = (j + 1) % N
        Ahat[nxt * n : (nxt + 1) * n, j * n : (j + 1) * n] = s.A[j]
        Bhat[nxt * n : (nxt + 1) * n, j * m : (j + 1) * m] = s.B[j]
        Chat[j * p : (j + 1) * p, j * n : (j + 1) * n] = s.C[j]
        Dhat[j * p : (j + 1) * p, j * m : (j + 1) * m] = s.D[j]
    return control.ss(Ahat, Bhat, Chat, Dhat, dt)


def from_statespace(sys: control.StateSpace, *, period: int = 1, ncon: int = 0, nmeas: int = 0) -> DiscretePeriodicSystem:
    """A discrete LTI ``StateSpace`` as a periodic system: N copies of (A, B, C, D).

    Parameters
    ----------
    sys : control.StateSpace
        Discrete time (``sys.dt`` True or a positive number).
    period : int
        The period N >= 1 of the embedding.
    ncon, nmeas : int
        Generalized-plant partition (see :class:`~periodic.systems.DiscretePeriodicSystem`).

    Returns
    -------
    DiscretePeriodicSystem
    """
    if not isinstance(sys, control.StateSpace):
        raise InvalidArgumentError("sys", f"must be a control.StateSpace, got {type(sys).__name__}")
    if not control.isdtime(sys, strict=True):
        raise InvalidArgumentError("sys", f"must be a discrete-time system, got dt={sys.dt!r}")
    N = _check_index("period", period)
    if N < 1:
        raise InvalidArgumentError("period", f"must be at least 1, got {N}")
    A, B, C, D = (np.broadcast_to(np.asarray(M, dtype=float), (N,) + np.shape(M)) for M in (sys.A, sys.B, sys.C, sys.D))
    return DiscretePeriodicSystem(A, B, C, D, ncon=ncon, nmeas=nmeas)


def frozen_statespace(system: DiscretePeriodicSystem, k: int, *, dt: bool | float = True) -> control.StateSpace:
    """The frozen-time LTI model :math:`(A_k, B_k, C_k, D_k)`, k taken mod N.

    Parameters
    ----------
    system : DiscretePeriodicSystem
    k : int
        Time index (any integer; the matrices are N-periodic).
    dt : True or float
        Sampling time of the result.

    Returns
    -------
    control.StateSpace
    """
    s = _check_system(system)
    dt = _check_dt(dt)
    k = _check_index("k", k) % s.period
    return control.ss(s.A[k], s.B[k], s.C[k], s.D[k], dt)

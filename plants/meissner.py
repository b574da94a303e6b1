r"""Meissner equation: the Hill equation with a square-wave (switching) coefficient.

.. math::

    \ddot x + c\,\dot x + \big(a - 2q\,\psi(t)\big)\,x = w + u, \qquad
    \psi(t) = \begin{cases} +1, & 0 \le t < s \\ -1, & s \le t < T \end{cases},
    \qquad T = \pi,

(Meissner's equation, the piecewise-constant member of the Hill family; McLachlan 1947,
and Richards, *Analysis of Periodically Time-Varying Systems*, Springer 1983, for its
stability chart).  With the default switch :math:`s = \pi/3` the coefficient is
:math:`a - 2q` for a third of the period and :math:`a + 2q` for the rest (not a
symmetric square wave, so that no grid of equal sub-intervals hits the switch).

Because A(t) is constant on each piece, the monodromy is a product of two matrix
exponentials -- a closed form for the tests:

.. math::

    \Phi(T, 0) = e^{A_2 (T - s)}\,e^{A_1 s},\qquad
    A_{1,2} = \begin{bmatrix} 0 & 1 \\ -(a \mp 2q) & -c \end{bmatrix}.

The plant carries its switching times as ``breakpoints`` (0 and s), so every integration
over the period splits there (:func:`periodic.linalg.monodromy.factor_grid`).  State
``[x, x']``; inputs ``[w, u]`` (``ncon = 1``); performance output ``z = [x; x'; u]`` as in
:mod:`plants.mathieu`, so that it is an H2 design problem too.  Nondimensional units.
"""

from __future__ import annotations

import numpy as np

from periodic import ContinuousPeriodicSystem, MechanicalSystem
from periodic.errors import InvalidArgumentError
from periodic.validation import real_number

__all__ = ["PERIOD", "mechanical_model", "system", "piece_matrices"]

PERIOD = np.pi


def _check(a, q, damping, switch) -> tuple[float, float, float, float]:
    values = {name: real_number(name, v) for name, v in (("a", a), ("q", q), ("damping", damping), ("switch", switch))}
    if not 0.0 < values["switch"] < PERIOD:
        raise InvalidArgumentError("switch", f"must lie strictly inside (0, pi), got {switch!r}")
    return values["a"], values["q"], values["damping"], values["switch"]


def piece_matrices(a: float = 2.0, q: float = 0.5, damping: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The constant state matrices A1 (on [0, s)) and A2 (on [s, T))."""
    a, q, c = float(a), float(q), float(damping)
    A1 = np.array([[0.0, 1.0], [-(a - 2.0 * q), -c]])
    A2 = np.array([[0.0, 1.0], [-(a + 2.0 * q), -c]])
    return A1, A2


def mechanical_model(a: float = 2.0, q: float = 0.5, damping: float = 0.0, switch: float = np.pi / 3) -> MechanicalSystem:
    """Second-order form M = 1, D = c, S(t) = a - 2 q psi(t), with the switching times."""
    a, q, c, s = _check(a, q, damping, switch)

    def stiffness(t):
        t = np.asarray(t, dtype=float)
        psi = np.where(np.mod(t, PERIOD) < s, 1.0, -1.0)
        return (a - 2.0 * q * psi)[..., None, None] * np.ones((1, 1))

    Cz = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    Dzu = np.array([[0.0], [0.0], [1.0]])
    return MechanicalSystem(
        np.eye(1), c * np.eye(1), stiffness, period=PERIOD, Qw=np.eye(1), Qu=np.eye(1), Cz=Cz, Dzu=Dzu,
        breakpoints=(0.0, s),
    )


def system(a: float = 2.0, q: float = 0.5, damping: float = 0.0, switch: float = np.pi / 3) -> ContinuousPeriodicSystem:
    """The generalized plant (inputs [w, u], output z = [x, x', u]), with breakpoints (0, switch)."""
    return mechanical_model(a, q, damping, switch).to_state_space()

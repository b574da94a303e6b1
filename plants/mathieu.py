r"""Damped Mathieu (Hill) oscillator: the classic parametric-resonance benchmark.

.. math::

    \ddot x + c\,\dot x + (a - 2q\cos 2t)\,x = w + u, \qquad T = \pi,

(McLachlan, *Theory and Application of Mathieu Functions*, 1947; the undamped
stability chart is the Ince--Strutt diagram).  Nondimensional time and units.
State ``[x, x']``; inputs ``[w, u]`` (``ncon = 1``); performance output
``z = [x; x'; u]`` so that the plant is also a well-posed H2 design problem.

For c = 0 the monodromy has determinant one (Liouville), so the multipliers are
either on the unit circle (``floquet(...).stability == "marginal"`` in the stable regions
of the Ince--Strutt chart, with an infinite H2 norm; on a transition curve the monodromy
is a Jordan block at +1 or -1 and the class is ``"unstable"``) or a reciprocal real pair;
with damping c they are scaled by exp(-c T / 2).  Inside the first instability tongue (e.g. a = 1, q = 0.2) the
undamped oscillator is periodically unstable although every frozen-time system with
a - 2q cos 2t > 0 is a (marginally) stable oscillator.
"""

from __future__ import annotations

import numpy as np

from periodic import ContinuousPeriodicSystem, MechanicalSystem

__all__ = ["PERIOD", "mechanical_model", "system"]

PERIOD = np.pi


def mechanical_model(a: float = 1.0, q: float = 0.2, damping: float = 0.1) -> MechanicalSystem:
    """Second-order form M = 1, D = c, S(t) = a - 2 q cos 2t."""
    a, q, c = float(a), float(q), float(damping)

    def stiffness(t):
        t = np.asarray(t, dtype=float)
        return (a - 2.0 * q * np.cos(2.0 * t))[..., None, None] * np.ones((1, 1))

    Cz = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    Dzu = np.array([[0.0], [0.0], [1.0]])
    return MechanicalSystem(
        np.eye(1), c * np.eye(1), stiffness, period=PERIOD, Qw=np.eye(1), Qu=np.eye(1), Cz=Cz, Dzu=Dzu
    )


def system(a: float = 1.0, q: float = 0.2, damping: float = 0.1) -> ContinuousPeriodicSystem:
    """The generalized plant (inputs [w, u], output z = [x, x', u])."""
    return mechanical_model(a, q, damping).to_state_space()

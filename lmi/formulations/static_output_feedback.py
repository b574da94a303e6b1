r"""The convex step of static periodic output feedback ``u = F y``: inner LMIs at a linearization point.

The H2 problem in F is non-convex (a BMI).  The step below is the sequential convex (inner)
approximation of Dinh et al. 2012 applied to the cone-complementarity blocks of
Oustry & Ait Rami 1997.  With the loop gain :math:`\bar F` of the :math:`D_{22}`-free
plant, :math:`A_{cl} = A + B_2\bar FC_2`, :math:`B_{cl} = B_1 + B_2\bar FD_{21}`,
:math:`C_{cl} = C_1 + D_{12}\bar FC_2`, :math:`D_{cl} = D_{11} + D_{12}\bar FD_{21}` (all
affine in :math:`\bar F`):

.. math::

    \min\sum_k\operatorname{tr}W_k\ \text{ s.t. }
    \begin{bmatrix}P_k & A_{cl,k}^T & C_{cl,k}^T\\ A_{cl,k} & Q_{k^+} & 0\\ C_{cl,k} & 0 & I
    \end{bmatrix}\succeq 0,\
    \begin{bmatrix}W_k & B_{cl,k}^T & D_{cl,k}^T\\ B_{cl,k} & Q_{k^+} & 0\\ D_{cl,k} & 0 & I
    \end{bmatrix}\succeq 0,\
    Q_k \preceq 2\bar P_k^{-1} - \bar P_k^{-1}P_k\bar P_k^{-1} .

The last constraint is the linearization at :math:`\bar P_k` of the concave requirement
:math:`Q_k \preceq P_k^{-1}`; since :math:`P^{-1}` is matrix convex its tangent is a global
under-estimator, so every feasible point has :math:`Q_k^{-1} \succeq P_k`.  As posed, the
inverse is never formed: with :math:`\tilde Q_k = \bar P_kQ_k\bar P_k` and the congruence
:math:`\operatorname{diag}(I, \bar P_{k^+}, I)` the three LMIs read

.. math::

    \begin{bmatrix}P_k & A_{cl,k}^T\bar P_{k^+} & C_{cl,k}^T\\ \star & \tilde Q_{k^+} & 0\\
    \star & 0 & I\end{bmatrix}\succeq 0,\quad
    \begin{bmatrix}W_k & B_{cl,k}^T\bar P_{k^+} & D_{cl,k}^T\\ \star & \tilde Q_{k^+} & 0\\
    \star & 0 & I\end{bmatrix}\succeq 0,\quad
    2\bar P_k - P_k - \tilde Q_k \succeq 0 .

The Schur complements give :math:`P_k \succeq A_{cl}^TP_{k^+}A_{cl} + C_{cl}^TC_{cl}` and
:math:`W_k \succeq B_{cl}^TP_{k^+}B_{cl} + D_{cl}^TD_{cl}`: **every feasible gain is
stabilizing with** :math:`J(\bar F) \le \sum_k\operatorname{tr}W_k`.  At the exact
closed-loop observability gramian :math:`\bar P_k` of a gain, that gain is feasible with
:math:`\sum_k\operatorname{tr}W_k = J`.

Several models, one gain (:func:`multimodel_sof_lmi`): the same blocks are written per
model i, each with its own unknowns :math:`P^{(i)}_k, \tilde Q^{(i)}_k, W^{(i)}_k` and its
own linearization point :math:`\bar P^{(i)}_k` (state dimensions may differ), the gain
variables are shared, and the step minimizes :math:`\gamma \ge \sum_k\operatorname{tr}
W^{(i)}_k` for every model -- the worst-case guaranteed cost.

Size: a step has 3N PSD blocks per model, of sizes :math:`2n + p_z`, :math:`m_w + n + p_z`
and n; Clarabel's KKT system carries a dense block of order :math:`t(2n + p_z)` per PSD cone,
so the cost grows like :math:`N n^4` in memory (``shared/notes/lmi-structure.md``).

The iteration that re-linearizes, accepts or rejects steps and certifies the result is
:func:`lmi.design.static_output_feedback.multimodel_static_output_feedback`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from periodic.errors import InvalidArgumentError
from periodic.systems import DiscretePeriodicSystem
from periodic.validation import instance

from lmi.problem import LMI, SDP, Linear, Variable, trace

__all__ = ["SOFStepLMI", "check_sof_models", "gain_variables", "model_lmis", "multimodel_sof_lmi"]

REFERENCE = "Dinh, Gumussoy, Michiels & Diehl, IEEE TAC 57(6), 2012; El Ghaoui, Oustry & Ait Rami, IEEE TAC 42(8), 1997"


class SOFStepLMI(NamedTuple):
    """The convex step: its SDP, the shared gain variable(s), per-model cost slacks, the bound.

    A named tuple, so ``sdp, F, W, gamma = multimodel_sof_lmi(...)`` also works.
    ``gamma`` is None for one model (the objective is then
    :math:`\\sum_k\\operatorname{tr}W_k` itself).
    """

    sdp: SDP
    F: tuple[Variable, ...]
    W: tuple[tuple[Variable, ...], ...]
    gamma: Variable | None


def check_sof_models(plant, vertices) -> list[DiscretePeriodicSystem]:
    """``[plant, *vertices]`` after checking that one static gain can close every loop.

    The models must share the period, the numbers of controls, measurements, disturbances
    and performance outputs, and :math:`D_{22}` (the gain sees the same feedthrough); the
    state dimensions may differ.  Raises :class:`~periodic.errors.InvalidArgumentError`
    naming ``plant`` or ``vertices``.
    """
    instance("plant", plant, DiscretePeriodicSystem, "a DiscretePeriodicSystem")
    if plant.ncon == 0 or plant.nmeas == 0:
        raise InvalidArgumentError("plant", "static output feedback needs controls (ncon) and measurements (nmeas)")
    if vertices is None:
        vertices = []
    if isinstance(vertices, DiscretePeriodicSystem) or not isinstance(vertices, (list, tuple)):
        raise InvalidArgumentError("vertices", f"must be a list of DiscretePeriodicSystem, got {type(vertices).__name__}")
    ref = {
        "period": plant.period,
        "ncon": plant.ncon,
        "nmeas": plant.nmeas,
        "n_disturbances": plant.n_disturbances,
        "n_performance": plant.n_performance,
    }
    for i, v in enumerate(vertices, 1):
        if not isinstance(v, DiscretePeriodicSystem):
            raise InvalidArgumentError("vertices", f"model {i} must be a DiscretePeriodicSystem, got {type(v).__name__}")
        for attr, want in ref.items():
            got = getattr(v, attr)
            if got != want:
                raise InvalidArgumentError("vertices", f"model {i} has {attr} = {got}, the plant (model 0) has {want}")
        if not np.allclose(v.D22, plant.D22, rtol=0.0, atol=1e-12 * max(1.0, float(np.max(np.abs(plant.D22), initial=0.0)))):
            raise InvalidArgumentError(
                "vertices", f"model {i} has a different D22 than the plant; the gain must see the same feedthrough"
            )
    return [plant, *vertices]


def gain_variables(N: int, m: int, py: int, constant: bool) -> tuple[tuple[Variable, ...], tuple[Variable, ...]]:
    """The gain unknowns: ``(F per step, distinct variables)`` -- one shared F if ``constant``."""
    if constant:
        shared = Variable.full("F", m, py)
        return tuple(shared for _ in range(N)), (shared,)
    F = tuple(Variable.full(f"F[{k}]", m, py) for k in range(N))
    return F, F


def model_lmis(p: DiscretePeriodicSystem, Pbar: np.ndarray, F, tag: str = "") -> tuple[list[LMI], tuple[Variable, ...]]:
    r"""The three LMI families of one model at its linearization point (module docstring).

    Parameters
    ----------
    p : DiscretePeriodicSystem
        :math:`D_{22}`-free loop plant.
    Pbar : ndarray, shape (N, n, n)
        :math:`\bar P_k`, symmetric positive definite.
    F : sequence of Variable
        The N gain variables (shared between models; the same variable N times for a
        constant gain).
    tag : str
        Distinguishes the variable and LMI names of several models.

    Returns
    -------
    lmis : list of LMI
        Per step: ``observability`` (size :math:`2n + p_z`), ``cost``
        (:math:`m_w + n + p_z`), ``tangent`` (n).
    W : tuple of Variable
        The cost slacks :math:`W_k`.
    """
    N, n, mw, pz = p.period, p.n_states, p.n_disturbances, p.n_performance
    A, B1, B2, C1, C2, D11, D12, D21 = p.A, p.B1, p.B2, p.C1, p.C2, p.D11, p.D12, p.D21
    P = tuple(Variable.sym(f"P{tag}[{k}]", n) for k in range(N))
    Q = tuple(Variable.sym(f"Q{tag}[{k}]", n) for k in range(N))
    W = tuple(Variable.sym(f"W{tag}[{k}]", mw) for k in range(N))
    lmis = []
    for k in range(N):
        kp = (k + 1) % N
        Acl = A[k] + B2[k] @ F[k] @ C2[k]
        Bcl = B1[k] + B2[k] @ F[k] @ D21[k]
        Ccl = C1[k] + D12[k] @ F[k] @ C2[k]
        Dcl = D11[k] + D12[k] @ F[k] @ D21[k]
        Pn = Pbar[kp]
        lmis.append(
            LMI.from_blocks(
                f"observability{tag}[{k}]", [[P[k], Acl.T @ Pn, Ccl.T], [None, Q[kp], 0], [None, None, np.eye(pz)]]
            )
        )
        lmis.append(
            LMI.from_blocks(f"cost{tag}[{k}]", [[W[k], Bcl.T @ Pn, Dcl.T], [None, Q[kp], 0], [None, None, np.eye(pz)]])
        )
        lmis.append(LMI.from_blocks(f"tangent{tag}[{k}]", [[2.0 * Pbar[k] - P[k] - Q[k]]]))
    return lmis, W


def multimodel_sof_lmi(models, Pbars, *, constant: bool = False) -> SOFStepLMI:
    r"""The convex step over several models with one shared gain (module docstring).

    .. math::

        \min\gamma\ \text{ s.t. the LMIs of every model i at }\bar P^{(i)},\quad
        \gamma \ge \sum_k\operatorname{tr}W^{(i)}_k\quad(i = 0..V).

    Parameters
    ----------
    models : sequence of DiscretePeriodicSystem
        :math:`D_{22}`-free loop plants (same period, controls, measurements, disturbances
        and performance outputs; any state dimensions).
    Pbars : sequence of ndarray
        Per model, its linearization points :math:`\bar P^{(i)}_k`, shape (N, n_i, n_i).
    constant : bool
        One gain variable for the whole period.

    Returns
    -------
    SOFStepLMI
        ``(sdp, F, W, gamma)``: the SDP, the distinct gain variable(s), per model its cost
        slacks :math:`W^{(i)}_k`, and the worst-case bound (None for one model: the
        objective is then :math:`\sum_k\operatorname{tr}W_k`, the single-plant step).
    """
    p0 = models[0]
    F, Fvars = gain_variables(p0.period, p0.ncon, p0.nmeas, constant)
    lmis, W = [], []
    single = len(models) == 1
    for i, (p, Pbar) in enumerate(zip(models, Pbars)):
        li, Wi = model_lmis(p, Pbar, F, "" if single else str(i))
        lmis += li
        W.append(Wi)
    kind = "constant" if constant else "periodic"
    if single:
        objective, gamma, bounds = sum((trace(w) for w in W[0]), Linear()), None, ()
    else:
        gamma = Variable.sym("gamma", 1)
        objective = trace(gamma)
        bounds = tuple(trace(gamma) - sum((trace(w) for w in Wi), Linear()) for Wi in W)
    sdp = SDP(
        f"static {kind} output feedback over {len(models)} model(s), convex-concave step",
        objective,
        tuple(lmis),
        inequalities=bounds,
        reference=REFERENCE,
    )
    return SOFStepLMI(sdp, Fvars, tuple(W), gamma)

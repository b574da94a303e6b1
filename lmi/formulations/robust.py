r"""Robust (polytopic) H2 guaranteed-cost state-feedback LMIs: one periodic gain for all vertices.

Vertices :math:`(A, B_1, B_2, C_1, D_{11}, D_{12})^{(i)}`, i = 1..V, of N-periodic plants
(e.g. the sampled-data plants of the four corners of a mass/damping box of the rotor
blade).  Dilated (extended) LMIs of de Oliveira, Bernussou & Geromel 1999 and
de Oliveira, Geromel & Bernussou 2002, in the periodic form of Farges et al. 2007:
vertex-dependent Lyapunov matrices :math:`X_k^{(i)}`, cost slacks :math:`W_k^{(i)}`, and
slack variables :math:`G_k`, :math:`L_k = K_kG_k` **common** to all vertices,

.. math::

    \min\gamma\quad\text{s.t.}\quad
    \begin{bmatrix} X^{(i)}_{k^+} & A^{(i)}_kG_k + B^{(i)}_{2k}L_k & B^{(i)}_{1k}\\
    \star & G_k + G_k^T - X^{(i)}_k & 0\\ \star & 0 & I\end{bmatrix}\succeq 0,\quad
    \begin{bmatrix} W^{(i)}_k & C^{(i)}_{1k}G_k + D^{(i)}_{12k}L_k & D^{(i)}_{11k}\\
    \star & G_k + G_k^T - X^{(i)}_k & 0\\ \star & 0 & I\end{bmatrix}\succeq 0,\quad
    \gamma \ge \sum_k\operatorname{tr}W^{(i)}_k,

    K_k = L_kG_k^{-1} .

Why it is a guaranteed cost: :math:`G + G^T - X \preceq G^TX^{-1}G`, so after the
congruence :math:`\operatorname{diag}(I, G_k^{-1}, I)` the LMIs give
:math:`X^{(i)}_{k^+} \succeq A_{cl}X^{(i)}_kA_{cl}^T + B_1B_1^T` and
:math:`W^{(i)}_k \succeq C_{cl}X^{(i)}_kC_{cl}^T + D_{11}D_{11}^T` at every vertex, i.e.
:math:`\|T^{(i)}_{zw}\|_2^2 \le \sum_k\operatorname{tr}W^{(i)}_k \le \gamma` (sum
convention).  Nominally (V = 1, :math:`G_k = X_k`) the bound is the optimal H2 cost.  The
bordered LMIs are affine in the plant data and in :math:`X^{(i)}`, so with
:math:`X_k(\alpha) = \sum_i\alpha_iX^{(i)}_k` the bound holds on the whole convex hull of
the vertices for time-invariant :math:`\alpha` (a parameter-dependent Lyapunov function,
less conservative than a common one).  As posed -- equivalently, vertex by vertex -- the
identity borders are eliminated, the constant :math:`\sum_k\|D^{(i)}_{11k}\|_F^2` goes
into the vertex bound, and :math:`[C_1\ D_{12}]` is replaced by its triangular factor
(:func:`lmi.formulations.state_feedback.compressed_output`), which keeps the blocks at
sizes 2n and :math:`\min(p_z, n+m) + n`.

Caveat for physical boxes: the corners of a box in (mass, damping) map to discrete plants
through :math:`M^{-1}` and the matrix exponential, so the plants of the box interior are
not convex combinations of the corner plants; the guarantee is exact at the vertices, and
the interior must be checked (:mod:`lmi.design.box_check`).  The driver that solves this
SDP and certifies every vertex is :func:`lmi.design.robust.robust_state_feedback`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from periodic.errors import InvalidArgumentError
from periodic.systems import DiscretePeriodicSystem
from periodic.validation import instance

from lmi.formulations.state_feedback import check_synthesis_plant, compressed_output
from lmi.problem import LMI, SDP, Linear, Variable, trace

__all__ = ["RobustStateFeedbackLMI", "check_vertices", "robust_state_feedback_lmi"]

REFERENCE = "de Oliveira, Bernussou & Geromel, SCL 37, 1999; Farges, Peaucelle, Arzelier & Daafouz, SCL 56(2), 2007"


@dataclass(frozen=True)
class RobustStateFeedbackLMI:
    """The dilated robust SDP: ``X[i][k]``, ``W[i][k]`` per vertex, common ``G[k]``, ``L[k]``."""

    sdp: SDP
    G: tuple[Variable, ...]
    L: tuple[Variable, ...]
    X: tuple[tuple[Variable, ...], ...]
    W: tuple[tuple[Variable, ...], ...]
    gamma: Variable

    def gains(self, values) -> np.ndarray:
        """:math:`K_k = L_kG_k^{-1}` at a solution (a mapping Variable -> array), shape (N, m, n)."""
        return np.stack([np.linalg.solve(values[G].T, values[L].T).T for G, L in zip(self.G, self.L)])


def check_vertices(vertices) -> list[DiscretePeriodicSystem]:
    """Vertex plants as a list: at least one, each a synthesis plant, all of one shape.

    Raises :class:`~periodic.errors.InvalidArgumentError` naming ``vertices`` (or the
    offending block, e.g. ``D12``, from
    :func:`lmi.formulations.state_feedback.check_synthesis_plant`).
    """
    vs = list(vertices)
    if not vs:
        raise InvalidArgumentError("vertices", "at least one vertex plant is required")
    for i, v in enumerate(vs):
        instance("vertices", v, DiscretePeriodicSystem, f"a list of DiscretePeriodicSystem (vertex {i} is not)")
        check_synthesis_plant(v)
    ref = vs[0]
    shape = (ref.period, ref.n_states, ref.n_disturbances, ref.ncon, ref.n_performance)
    for i, v in enumerate(vs[1:], 1):
        if (v.period, v.n_states, v.n_disturbances, v.ncon, v.n_performance) != shape:
            raise InvalidArgumentError("vertices", f"vertex {i} has different dimensions or period than vertex 0")
    return vs


def robust_state_feedback_lmi(vertices) -> RobustStateFeedbackLMI:
    """Build the dilated robust H2 SDP of the module docstring for the given vertices.

    Parameters
    ----------
    vertices : sequence of DiscretePeriodicSystem
        Same period and dimensions; :math:`D_{12}` of full column rank at each.

    Returns
    -------
    RobustStateFeedbackLMI
        2 N V LMIs (sizes 2n and :math:`\\min(p_z, n+m) + n`) and V scalar inequalities
        :math:`\\gamma \\ge \\sum_k\\operatorname{tr}W^{(i)}_k + \\sum_k\\|D^{(i)}_{11k}\\|_F^2`.
    """
    vs = check_vertices(vertices)
    p0 = vs[0]
    N, n, m = p0.period, p0.n_states, p0.ncon
    G = tuple(Variable.full(f"G[{k}]", n, n) for k in range(N))
    L = tuple(Variable.full(f"L[{k}]", m, n) for k in range(N))
    gamma = Variable.sym("gamma", 1)
    X, W, lmis, bounds = [], [], [], []
    for i, v in enumerate(vs):
        A, B1, B2 = v.A, v.B1, v.B2
        C1, D12 = compressed_output(v.C1, v.D12)
        Xi = tuple(Variable.sym(f"X{i}[{k}]", n) for k in range(N))
        Wi = tuple(Variable.sym(f"W{i}[{k}]", C1.shape[1]) for k in range(N))
        for k in range(N):
            GG = G[k] + G[k].T - Xi[k]
            lmis.append(
                LMI.from_blocks(
                    f"dynamics{i}[{k}]", [[Xi[(k + 1) % N] - B1[k] @ B1[k].T, A[k] @ G[k] + B2[k] @ L[k]], [None, GG]]
                )
            )
            lmis.append(
                LMI.from_blocks(f"output{i}[{k}]", [[Wi[k], C1[k] @ G[k] + D12[k] @ L[k]], [None, GG]])
            )
        bounds.append(trace(gamma) - sum((trace(w) for w in Wi), Linear(float(np.sum(v.D11 * v.D11)))))
        X.append(Xi)
        W.append(Wi)
    sdp = SDP(
        f"robust periodic H2 guaranteed cost, dilated LMIs ({len(vs)} vertices)",
        trace(gamma),
        tuple(lmis),
        inequalities=tuple(bounds),
        reference=REFERENCE,
    )
    return RobustStateFeedbackLMI(sdp, G, L, tuple(X), tuple(W), gamma)

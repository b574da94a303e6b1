r"""Robust (polytopic) H2 guaranteed-cost state feedback: one periodic gain for all vertices.

Vertices :math:`(A, B_1, B_2, C_1, D_{11}, D_{12})^{(i)}`, i = 1..V, of N-periodic plants
(e.g. the sampled-data plants of the four corners of a mass/damping box of the rotor
blade).  Dilated (extended) LMIs of de Oliveira, Bernussou & Geromel (SCL 37, 1999) and
de Oliveira, Geromel & Bernussou (IJC 75(9), 2002), in the periodic form of Farges,
Peaucelle, Arzelier & Daafouz (SCL 56(2), 2007): vertex-dependent Lyapunov matrices
:math:`X_k^{(i)}`, cost slacks :math:`W_k^{(i)}`, and slack variables :math:`G_k`,
:math:`L_k = K_kG_k` **common** to all vertices,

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
(:func:`lmi.formulations.state_feedback.compressed_output`), which keeps the blocks at sizes 2n and
:math:`\min(p_z, n+m) + n`.

Caveat for physical boxes: the corners of a box in (mass, damping) map to discrete plants
through :math:`M^{-1}` and the matrix exponential, so the plants of the box interior are
not convex combinations of the corner plants; the guarantee is exact at the vertices, and
the interior must be checked (the tests and the notebook check the whole box on a grid).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from periodic.transforms.closed_loop import state_feedback_loop
from periodic.design.certificate import DesignResult, certify
from periodic.errors import InvalidArgumentError, SelfCheckError
from periodic.analysis.h2 import h2_norm
from periodic.systems import DiscretePeriodicSystem

from lmi.errors import InfeasibleLMIError
from lmi.formulations.state_feedback import check_synthesis_plant, compressed_output
from lmi.problem import LMI, SDP, Linear, Variable, trace
from lmi.design.scaling import balancing_and_signal_scaling, scale_signals, scale_states
from lmi.backends.solvers import check_solver, solve_sdp
from lmi.design.state_feedback import CERTIFICATE_RTOL

__all__ = ["RobustStateFeedbackLMI", "robust_state_feedback_lmi", "robust_state_feedback"]


@dataclass(frozen=True)
class RobustStateFeedbackLMI:
    """The dilated robust SDP: ``X[i][k]``, ``W[i][k]`` per vertex, common ``G[k]``, ``L[k]``."""

    sdp: SDP
    G: tuple[Variable, ...]
    L: tuple[Variable, ...]
    X: tuple[tuple[Variable, ...], ...]
    W: tuple[tuple[Variable, ...], ...]
    gamma: Variable


def _check_vertices(vertices) -> list[DiscretePeriodicSystem]:
    vs = list(vertices)
    if not vs:
        raise InvalidArgumentError("vertices", "at least one vertex plant is required")
    for i, v in enumerate(vs):
        if not isinstance(v, DiscretePeriodicSystem):
            raise InvalidArgumentError("vertices", f"vertex {i} must be a DiscretePeriodicSystem, got {type(v).__name__}")
        check_synthesis_plant(v)
    ref = vs[0]
    shape = (ref.period, ref.n_states, ref.n_disturbances, ref.ncon, ref.n_performance)
    for i, v in enumerate(vs[1:], 1):
        if (v.period, v.n_states, v.n_disturbances, v.ncon, v.n_performance) != shape:
            raise InvalidArgumentError("vertices", f"vertex {i} has different dimensions or period than vertex 0")
    return vs


def robust_state_feedback_lmi(vertices) -> RobustStateFeedbackLMI:
    """Build the dilated robust H2 SDP of the module docstring for the given vertices."""
    vs = _check_vertices(vertices)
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
    ref = "de Oliveira, Bernussou & Geromel, SCL 37, 1999; Farges, Peaucelle, Arzelier & Daafouz, SCL 56(2), 2007"
    sdp = SDP(
        f"robust periodic H2 guaranteed cost, dilated LMIs ({len(vs)} vertices)",
        trace(gamma),
        tuple(lmis),
        inequalities=tuple(bounds),
        reference=ref,
    )
    return RobustStateFeedbackLMI(sdp, G, L, tuple(X), tuple(W), gamma)


def robust_state_feedback(
    vertices,
    *,
    nominal: DiscretePeriodicSystem | None = None,
    solver: str = "clarabel",
    settings: dict | None = None,
    balance: bool = True,
) -> DesignResult:
    r"""One periodic gain with an H2 guaranteed cost at every vertex, certified.

    Parameters
    ----------
    vertices : sequence of DiscretePeriodicSystem
        Same period and dimensions; :math:`D_{12}` of full column rank at each.
    nominal : DiscretePeriodicSystem, optional
        The plant whose closed loop is the result's ``closed_loop``/``certificate``
        (default: the first vertex).
    solver, settings
        See :mod:`lmi.backends.solvers`.
    balance : bool
        Solve in the state coordinates that balance the nominal plant, with disturbances
        and performance outputs scaled to unit-size gramians
        (:func:`lmi.design.scaling.balancing_and_signal_scaling`; the same transformation for
        every vertex, undone in every reported cost).

    Returns
    -------
    DesignResult
        Method ``"robust-lmi"``; ``objective`` is the guaranteed cost :math:`\sqrt\gamma`;
        ``details["vertices"]`` lists, per vertex, the certified H2 norm, the spectral
        radius and the vertex bound :math:`(\sum_k\operatorname{tr}W^{(i)}_k)^{1/2}`.

    Raises
    ------
    InfeasibleLMIError
        No common gain satisfies the dilated LMIs (e.g. the box is too large).
    NotStabilizingError, SelfCheckError
        A vertex closed loop is unstable or exceeds its guaranteed cost.
    """
    check_solver(solver)
    vertices = _check_vertices(vertices)
    plant = vertices[0] if nominal is None else nominal
    d, s, c = balancing_and_signal_scaling(plant) if balance else (np.ones(plant.n_states), 1.0, 1.0)
    lmi = robust_state_feedback_lmi([scale_signals(scale_states(v, d), s, c) for v in vertices])
    unit = (s * c) ** 2  # H2^2 of the scaled problem per H2^2 of the plant
    try:
        sol = solve_sdp(lmi.sdp, solver, settings=settings)
    except InfeasibleLMIError as exc:
        raise exc.explained(f"no common periodic gain with a guaranteed H2 cost for these {len(lmi.X)} vertices") from None
    K = np.stack([np.linalg.solve(sol[G].T, sol[L].T).T for G, L in zip(lmi.G, lmi.L)]) / d[None, None, :]
    gamma = float(sol[lmi.gamma][0, 0]) / unit
    tol = CERTIFICATE_RTOL[solver]
    rows = []
    for i, (v, Wi) in enumerate(zip(vertices, lmi.W)):
        cert = certify(state_feedback_loop(v, K))
        vertex_bound = float(sum(np.trace(sol[w]) for w in Wi)) / unit + float(np.sum(v.D11 * v.D11))
        if cert.h2**2 > max(vertex_bound, 0.0) * (1 + 2 * tol) + 1e-12:
            raise SelfCheckError(
                f"vertex {i}: certified H2^2 {cert.h2**2:.8g} exceeds its guaranteed cost {vertex_bound:.8g}"
            )
        rows.append(
            {
                "vertex": i,
                "h2_certified": cert.h2,
                "spectral_radius": cert.spectral_radius,
                "h2_guaranteed": float(np.sqrt(max(vertex_bound, 0.0))),
            }
        )
    closed = state_feedback_loop(plant, K)
    cert = certify(closed)
    report = sol.report()
    report["formulation"] = lmi.sdp.name
    details = {
        "formulation": lmi.sdp.name,
        "reference": lmi.sdp.reference,
        "guaranteed_cost": float(np.sqrt(max(gamma, 0.0))),
        "vertices": rows,
        "lmi_bound": "upper (guaranteed cost at every vertex)",
        "state_scaling": [float(x) for x in d],
        "signal_scaling": {"disturbance": s, "performance": c},
    }
    controller = {"K": K}
    return DesignResult(
        "robust-lmi", controller, closed, float(h2_norm(plant.performance_channel())), float(np.sqrt(max(gamma, 0.0))),
        cert, report, details,
    )

r"""Robust (polytopic) H2 guaranteed-cost state feedback: solve, recover, certify every vertex.

The LMIs -- dilated LMIs of de Oliveira, Bernussou & Geromel 1999 in the periodic form of
Farges et al. 2007, with vertex-dependent Lyapunov matrices and a common slack :math:`G_k`,
:math:`K_k = L_kG_k^{-1}` -- are built by
:func:`lmi.formulations.robust.robust_state_feedback_lmi` (whose docstring has the math and
the guaranteed-cost argument).  This driver poses them in balanced coordinates, solves them,
and certifies the gain at every vertex independently (closed-loop Floquet multipliers, H2
from a periodic Lyapunov equation), rejecting a vertex whose certified cost exceeds its
guaranteed cost.

With ``solver="auto"`` (the default) the interior-point path is chosen from the sizes of
the SDP (:func:`lmi.design.selection.choose_solver`): the V vertices' Lyapunov matrices
are coupled only through the common :math:`G_k, L_k` of each step, so the normal
equations are a ring of steps that the structured path (:mod:`lmi.backends.structured`)
factors block by block, where Clarabel's KKT keeps a dense block per cone (rotor blade,
4 corners, N = 28: ``benchmarks/lmi_structured.py``).  The choice and its reason are in
``solver["path"]`` and ``details["solver_choice"]``.
"""

from __future__ import annotations

import numpy as np

from periodic.analysis.h2 import h2_norm
from periodic.design.certificate import certify
from periodic.errors import SelfCheckError
from periodic.systems import DiscretePeriodicSystem
from periodic.transforms.closed_loop import state_feedback_loop

from lmi.backends.solvers import check_solver, solve_sdp
from lmi.design.result import CERTIFICATE_RTOL, LMIDesignResult, VertexCertificate
from lmi.design.selection import choose_solver
from lmi.design.scaling import balancing_and_signal_scaling, scale_signals, scale_states
from lmi.errors import InfeasibleLMIError
from lmi.formulations.robust import check_vertices, robust_state_feedback_lmi

__all__ = ["robust_state_feedback", "certify_vertices"]


def robust_state_feedback(
    vertices,
    *,
    nominal: DiscretePeriodicSystem | None = None,
    solver: str = "auto",
    settings: dict | None = None,
    balance: bool = True,
) -> LMIDesignResult:
    r"""One periodic gain with an H2 guaranteed cost at every vertex, certified.

    Parameters
    ----------
    vertices : sequence of DiscretePeriodicSystem
        Same period and dimensions; :math:`D_{12}` of full column rank at each.
    nominal : DiscretePeriodicSystem, optional
        The plant whose closed loop is the result's ``closed_loop``/``certificate``
        (default: the first vertex).
    solver : str
        ``"auto"`` (module docstring) or a name of :mod:`lmi.backends.solvers`.
    settings : dict, optional
        Settings of the solver (for ``"auto"``: of the one chosen).
    balance : bool
        Solve in the state coordinates that balance the nominal plant, with disturbances
        and performance outputs scaled to unit-size gramians
        (:func:`lmi.design.scaling.balancing_and_signal_scaling`; the same transformation for
        every vertex, undone in every reported cost).

    Returns
    -------
    LMIDesignResult
        Method ``"robust-lmi"``; ``objective`` is the guaranteed cost :math:`\sqrt\gamma`;
        ``vertices`` (also ``details["vertices"]``) holds, per vertex, the certified H2 norm,
        the spectral radius and the vertex bound
        :math:`(\sum_k\operatorname{tr}W^{(i)}_k + \sum_k\|D^{(i)}_{11k}\|_F^2)^{1/2}`.

    Raises
    ------
    InfeasibleLMIError
        No common gain satisfies the dilated LMIs (e.g. the box is too large).
    NotStabilizingError, SelfCheckError
        A vertex closed loop is unstable or exceeds its guaranteed cost.
    """
    if solver != "auto":
        check_solver(solver)
    vertices = check_vertices(vertices)
    plant = vertices[0] if nominal is None else nominal
    d, s, c = balancing_and_signal_scaling(plant) if balance else (np.ones(plant.n_states), 1.0, 1.0)
    lmi = robust_state_feedback_lmi([scale_signals(scale_states(v, d), s, c) for v in vertices])
    unit = (s * c) ** 2  # H2^2 of the scaled problem per H2^2 of the plant
    choice = choose_solver(lmi.sdp) if solver == "auto" else None
    if choice is not None:
        solver = choice.solver
    try:
        sol = solve_sdp(lmi.sdp, solver, settings=settings)
    except InfeasibleLMIError as exc:
        raise exc.explained(f"no common periodic gain with a guaranteed H2 cost for these {len(lmi.X)} vertices") from None
    K = lmi.gains(sol.values) / d[None, None, :]
    gamma = float(sol[lmi.gamma][0, 0]) / unit
    vertex_bounds = [
        float(sum(np.trace(sol[w]) for w in Wi)) / unit + float(np.sum(v.D11 * v.D11)) for v, Wi in zip(vertices, lmi.W)
    ]
    rows = certify_vertices(vertices, K, vertex_bounds, rtol=CERTIFICATE_RTOL[solver])
    closed = state_feedback_loop(plant, K)
    cert = certify(closed)
    report = sol.report()
    report["formulation"] = lmi.sdp.name
    if choice is not None:
        report["path"] = choice.to_dict()
    guaranteed = float(np.sqrt(max(gamma, 0.0)))
    details = {
        "guaranteed_cost": guaranteed,
        "lmi_bound": "upper (guaranteed cost at every vertex)",
        "state_scaling": [float(x) for x in d],
        "signal_scaling": {"disturbance": s, "performance": c},
        "solver_choice": choice.to_dict() if choice is not None else {"solver": solver, "reason": "given"},
    }
    return LMIDesignResult(
        "robust-lmi", {"K": K}, closed, float(h2_norm(plant.performance_channel())), guaranteed, cert, report, details,
        formulation=lmi.sdp.name, reference=lmi.sdp.reference, vertices=rows,
    )


def certify_vertices(vertices, K: np.ndarray, bounds, *, rtol: float) -> tuple[VertexCertificate, ...]:
    r"""Certify the gain K at every vertex against its guaranteed cost.

    Parameters
    ----------
    vertices : sequence of DiscretePeriodicSystem
    K : ndarray, shape (N, m, n)
    bounds : sequence of float
        Per vertex, the guaranteed :math:`\|T^{(i)}_{zw}\|_2^2` of the LMI solution
        (:math:`\sum_k\operatorname{tr}W^{(i)}_k + \sum_k\|D^{(i)}_{11k}\|_F^2`).
    rtol : float
        Solver tolerance: a certified H2^2 above ``bound (1 + 2 rtol)`` is an error.

    Raises
    ------
    NotStabilizingError
        A vertex closed loop is unstable.
    SelfCheckError
        A vertex exceeds its guaranteed cost.
    """
    rows = []
    for i, (v, bound) in enumerate(zip(vertices, bounds)):
        cert = certify(state_feedback_loop(v, K))
        if cert.h2**2 > max(bound, 0.0) * (1 + 2 * rtol) + 1e-12:
            raise SelfCheckError(f"vertex {i}: certified H2^2 {cert.h2**2:.8g} exceeds its guaranteed cost {bound:.8g}")
        rows.append(VertexCertificate(i, cert.h2, cert.spectral_radius, float(np.sqrt(max(bound, 0.0)))))
    return tuple(rows)

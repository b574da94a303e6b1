r"""The convex step of static output feedback (lmi.formulations.static_output_feedback), no solver.

Independent reference: the closed loop of a stabilizing gain (periodic.transforms.closed_loop)
and its H2 norm and observability gramian (periodic.analysis.h2, periodic Lyapunov
equation).  Linearized at the exact gramian :math:`\bar P_k` of a gain, the step's LMIs
hold at that gain with :math:`P = \tilde Q = \bar P` and
:math:`W_k = B_{cl}^T\bar P_{k^+}B_{cl} + D_{cl}^TD_{cl}`, and their cost is the squared H2
norm of the loop (Dinh et al. 2012); with several models the bound is the worst case.
"""

import numpy as np
import pytest

from lmi.formulations.static_output_feedback import check_sof_models, model_lmis, multimodel_sof_lmi
from periodic.analysis.h2 import h2_norm
from periodic.design.static_output_feedback import periodic_output_feedback
from periodic.equations.discrete_lyapunov import periodic_lyapunov_reverse
from periodic.errors import InvalidArgumentError
from periodic.transforms.closed_loop import static_output_feedback_loop

from test_lmi_output_feedback import random_plant


def exact_point(p, F):
    """Gramian, cost slacks and squared H2 norm of the loop u = F y (D22 = 0)."""
    loop = static_output_feedback_loop(p, F)
    Pbar = periodic_lyapunov_reverse(loop.A, np.swapaxes(loop.C, 1, 2) @ loop.C)
    Bcl, Dcl = loop.B, loop.D
    W = np.stack([Bcl[k].T @ Pbar[(k + 1) % p.period] @ Bcl[k] + Dcl[k].T @ Dcl[k] for k in range(p.period)])
    return Pbar, W, float(h2_norm(loop)) ** 2


def assign(p, F, Pbar, W, lmi_vars, values, tag=""):
    by_name = {v.name: v for v in lmi_vars}
    for k in range(p.period):
        values[by_name[f"P{tag}[{k}]"]] = Pbar[k]
        values[by_name[f"Q{tag}[{k}]"]] = Pbar[k]
        values[by_name[f"W{tag}[{k}]"]] = W[k]


@pytest.mark.parametrize("constant", [False, True])
def test_a_gain_is_feasible_at_its_own_gramian_with_its_h2_cost(constant):
    p = random_plant(np.random.default_rng(3), N=4, n=3)
    F = periodic_output_feedback(p, constant=constant).controller["F"]
    Pbar, W, J2 = exact_point(p, F)
    step = multimodel_sof_lmi([p], [Pbar], constant=constant)
    assert step.gamma is None and len(step.F) == (1 if constant else p.period)
    values = {f: F[0] for f in step.F} if constant else {f: F[k] for k, f in enumerate(step.F)}
    assign(p, F, Pbar, W, step.sdp.variables, values)
    scale = max(float(np.max(np.abs(v))) for v in values.values())
    assert step.sdp.violations(values)["lmi"] < 1e-9 * scale
    assert step.sdp.objective.value(values) == pytest.approx(J2, rel=1e-10)
    # a larger P violates the tangent constraint Q <= 2 Pbar - P
    P0 = next(v for v in step.sdp.variables if v.name == "P[0]")
    values[P0] = 1.01 * Pbar[0]
    assert step.sdp.violations(values)["lmi"] == pytest.approx(0.01 * np.linalg.eigvalsh(Pbar[0])[-1], rel=1e-6)


def test_two_models_share_the_gain_and_the_bound_is_the_worst_case():
    p = random_plant(np.random.default_rng(4), N=3, n=3)
    q = random_plant(np.random.default_rng(5), N=3, n=4, scale=0.5)  # another state dimension
    F = 0.0 * periodic_output_feedback(p).controller["F"]  # u = 0: both open loops are stable
    pts = [exact_point(m, F) for m in (p, q)]
    step = multimodel_sof_lmi([p, q], [pts[0][0], pts[1][0]])
    values = {f: F[k] for k, f in enumerate(step.F)}
    for i, (m, (Pbar, W, _)) in enumerate(zip((p, q), pts)):
        assign(m, F, Pbar, W, step.sdp.variables, values, tag=str(i))
    worst = max(J2 for _, _, J2 in pts)
    values[step.gamma] = np.array([[worst]])
    viol = step.sdp.violations(values)
    assert viol["inequality"] < 1e-12 * worst and viol["lmi"] < 1e-9 * max(np.max(np.abs(v)) for v in values.values())
    values[step.gamma] = np.array([[min(J2 for _, _, J2 in pts)]])
    assert step.sdp.violations(values)["inequality"] == pytest.approx(worst - min(J2 for _, _, J2 in pts), rel=1e-8)
    # sizes: 3N blocks per model, of sizes 2n + pz, mw + n + pz and n
    for m, tag in ((p, "0"), (q, "1")):
        sizes = sorted({l.size for l in step.sdp.lmis if l.name.endswith(tuple(f"{tag}[{k}]" for k in range(3)))})
        assert sizes == sorted({2 * m.n_states + m.n_performance, m.n_disturbances + m.n_states + m.n_performance, m.n_states})
    assert len(step.sdp.lmis) == 2 * 3 * p.period


def test_model_lmis_alone_and_model_checks():
    p = random_plant(np.random.default_rng(6), N=3, n=3)
    F = periodic_output_feedback(p).controller["F"]
    Pbar, W, _ = exact_point(p, F)
    from lmi.problem import Variable

    Fv = tuple(Variable.full(f"F[{k}]", p.ncon, p.nmeas) for k in range(p.period))
    lmis, Wv = model_lmis(p, Pbar, Fv, tag="x")
    assert [l.name for l in lmis[:3]] == ["observabilityx[0]", "costx[0]", "tangentx[0]"] and len(Wv) == p.period
    with pytest.raises(InvalidArgumentError) as e:
        check_sof_models(p, [random_plant(np.random.default_rng(0), N=4, n=3)])
    assert e.value.argument == "vertices" and "period" in str(e.value)
    with pytest.raises(InvalidArgumentError) as e:
        check_sof_models("plant", [])
    assert e.value.argument == "plant"

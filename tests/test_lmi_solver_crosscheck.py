"""The robust and the dynamic output-feedback LMIs solved by different solvers.

Independent references: the two-Riccati compensator (periodic.design.h2_feedback) for the dynamic
LMI; for the robust LMI with one vertex, the periodic Riccati optimum (the dilated LMI is
exact with G = X).  Solvers: Clarabel on the directly assembled sparse data, Clarabel and
CVXOPT through cvxpy (interior point, 1e-6 relative reached here) and SCS (first order,
1e-3 relative at its eps 1e-7 -- it is not used for the dynamic LMI, whose controller
recovery needs interior-point accuracy).
"""

import numpy as np
import pytest

from lmi.design.output_feedback import lmi_output_feedback
from lmi.design.robust import robust_state_feedback
from periodic import DiscretePeriodicSystem
from periodic.design.h2_feedback import h2_output_feedback, h2_state_feedback


def plant(rng, N=3, n=3, mw=2, m=1, py=1, shift=0.0):
    A = 0.8 * rng.standard_normal((N, n, n)) / np.sqrt(n) + shift * np.eye(n)
    B = np.concatenate([rng.standard_normal((N, n, mw)), rng.standard_normal((N, n, m))], axis=2)
    C1 = np.concatenate([rng.standard_normal((N, 2, n)), np.zeros((N, m, n))], axis=1)
    C2 = rng.standard_normal((N, py, n))
    D = np.zeros((N, 2 + m + py, mw + m))
    D[:, 2:2 + m, mw:] = np.eye(m)
    D[:, 2 + m:, mw - py:mw] = 0.5 * np.eye(py)
    return DiscretePeriodicSystem(A, B, np.concatenate([C1, C2], axis=1), D, ncon=m, nmeas=py)


@pytest.mark.parametrize("solver, rel", [("clarabel", 1e-6), ("clarabel-cvxpy", 1e-6), ("cvxopt", 1e-6)])
def test_dynamic_lmi_optimum_with_each_interior_point_solver(solver, rel):
    p = plant(np.random.default_rng(11))
    ref = h2_output_feedback(p).h2_closed_loop
    r = lmi_output_feedback(p, solver=solver)
    assert r.objective == pytest.approx(ref, rel=rel)
    assert r.h2_closed_loop == pytest.approx(ref, rel=1e-5)
    assert r.solver["name"] == solver


@pytest.mark.parametrize("solver, rel", [("clarabel", 1e-6), ("cvxopt", 1e-6), ("scs", 1e-3)])
def test_one_vertex_robust_lmi_with_each_solver(solver, rel):
    p = plant(np.random.default_rng(12))
    sf = DiscretePeriodicSystem(p.A, p.B, p.C1, p.D[:, : p.n_performance, :], ncon=p.ncon)
    ref = h2_state_feedback(sf).h2_closed_loop
    r = robust_state_feedback([sf], solver=solver)
    assert r.objective == pytest.approx(ref, rel=rel)  # the guaranteed cost is the optimum
    assert r.h2_closed_loop <= r.objective * (1 + rel)


def test_two_vertex_robust_lmi_clarabel_and_cvxopt_agree():
    rng = np.random.default_rng(13)
    base = plant(rng)
    sf = DiscretePeriodicSystem(base.A, base.B, base.C1, base.D[:, : base.n_performance, :], ncon=base.ncon)
    other = DiscretePeriodicSystem(1.1 * sf.A, sf.B, sf.C, sf.D, ncon=sf.ncon)
    a = robust_state_feedback([sf, other], solver="clarabel")
    b = robust_state_feedback([sf, other], solver="cvxopt")
    assert a.objective == pytest.approx(b.objective, rel=1e-6)
    for ra, rb in zip(a.details["vertices"], b.details["vertices"]):
        assert ra["h2_certified"] <= ra["h2_guaranteed"] * (1 + 1e-7)
        assert rb["h2_certified"] <= rb["h2_guaranteed"] * (1 + 1e-6)


def test_one_vertex_robust_lmi_with_feedthrough_and_bad_scales():
    """D11 != 0 and badly scaled B1 / C1 (covariance ~1e-4, weights ~1e3): the signal
    normalization of lmi.design.scaling must map the guaranteed cost back exactly -- it equals
    the periodic Riccati optimum (independent solver)."""
    rng = np.random.default_rng(21)
    p = plant(rng)
    B, C, D = p.B.copy(), p.C.copy(), p.D.copy()
    B[:, :, : p.n_disturbances] *= 1e-2
    C[:, :2, :] *= 1e3
    D[:, :2, : p.n_disturbances] = 5.0 * rng.standard_normal((p.period, 2, p.n_disturbances))
    nz = p.n_performance
    sf = DiscretePeriodicSystem(p.A, B, C[:, :nz, :], D[:, :nz, :], ncon=p.ncon)
    assert np.any(sf.D11 != 0)
    ref = h2_state_feedback(sf).h2_closed_loop
    r = robust_state_feedback([sf])
    assert r.objective == pytest.approx(ref, rel=1e-6)
    assert r.h2_closed_loop == pytest.approx(ref, rel=1e-6)

"""LMI problems as data: expressions, evaluation, the direct Clarabel assembly, the solver layer.

Expected values come from independent computations: NumPy evaluation of the expressions,
Clarabel's documented svec ordering (upper triangle column by column, sqrt(2) off the
diagonal), closed-form optima of tiny SDPs, and cvxpy's own canonicalization.
"""

import math

import numpy as np
import pytest

from lmi.errors import InaccurateSolveError, InfeasibleLMIError
from lmi.problem import LMI, SDP, Variable, trace
from lmi.backends.solvers import solve_sdp
from lmi.backends.sparse_clarabel import compile_sdp
from periodic.errors import InvalidArgumentError, NumericalError


def test_affine_expressions_evaluate_like_numpy(rng):
    X = Variable.sym("X", 3)
    Y = Variable.full("Y", 2, 3)
    A, B, C = rng.standard_normal((3, 3)), rng.standard_normal((3, 2)), rng.standard_normal((4, 3))
    Xv = rng.standard_normal((3, 3))
    Xv = Xv + Xv.T
    Yv = rng.standard_normal((2, 3))
    vals = {X: Xv, Y: Yv}
    e = A @ X @ A.T - 2.0 * (B @ Y) + C.T @ C + X.T
    assert np.allclose(e.value(vals), A @ Xv @ A.T - 2 * B @ Yv + C.T @ C + Xv)
    assert np.allclose((B @ Y).T.value(vals), (B @ Yv).T)
    G = rng.standard_normal((3, 3))
    assert trace(G @ X @ G.T + B @ Y).value(vals) == pytest.approx(np.trace(G @ Xv @ G.T + B @ Yv))


def test_lmi_matrix_is_the_symmetric_block_matrix(rng):
    X = Variable.sym("X", 2)
    Y = Variable.full("Y", 2, 2)
    Xv, Yv = np.array([[2.0, 0.5], [0.5, 1.0]]), rng.standard_normal((2, 2))
    lmi = LMI.from_blocks("t", [[X, Y, 0], [None, X, np.ones((2, 1))], [None, None, np.eye(1)]])
    M = lmi.matrix({X: Xv, Y: Yv})
    expected = np.block([[Xv, Yv, np.zeros((2, 1))], [Yv.T, Xv, np.ones((2, 1))], [np.zeros((1, 2)), np.ones((1, 2)), np.eye(1)]])
    assert np.array_equal(M, expected)
    assert lmi.size == 5


def test_clarabel_svec_ordering_and_scaling():
    """b = svec(F0): upper triangle column by column, off-diagonals times sqrt(2)."""
    X = Variable.sym("X", 3)
    F0 = np.array([[1.0, 2.0, 4.0], [2.0, 3.0, 5.0], [4.0, 5.0, 6.0]])
    sdp = SDP("t", trace(X), (LMI.from_blocks("l", [[X + F0]]),))
    form = compile_sdp(sdp)
    s2 = math.sqrt(2.0)
    assert np.allclose(form.b, [1.0, 2 * s2, 3.0, 4 * s2, 5 * s2, 6.0])
    # x = upper triangle of X column by column (unscaled): A maps it to -svec(X)
    x = np.array([7.0, 8.0, 9.0, 10.0, 11.0, 12.0])
    assert np.allclose(-form.A @ x, [7.0, 8 * s2, 9.0, 10 * s2, 11 * s2, 12.0])
    Xv = form.unpack(x)[X]
    assert np.array_equal(Xv, np.array([[7.0, 8, 10], [8, 9, 11], [10, 11, 12]]))


def test_tiny_sdp_closed_form_and_duals():
    """min t s.t. [[t, 1], [1, a]] >= 0 has the optimum 1/a; the dual is [[1, -1/a],[-1/a, 1/a^2]]."""
    a = 4.0
    t = Variable.sym("t", 1)
    sdp = SDP("t", trace(t), (LMI.from_blocks("l", [[t, np.ones((1, 1))], [None, np.full((1, 1), a)]]),))
    for solver in ("clarabel", "clarabel-cvxpy", "cvxopt"):
        sol = solve_sdp(sdp, solver)
        assert sol.objective == pytest.approx(1 / a, rel=1e-7)
        assert sol.status == "solved"
        dual = sol.lmi_duals[0]
        assert np.allclose(dual, [[1.0, -1 / a], [-1 / a, 1 / a**2]], atol=1e-6)


def test_direct_assembly_equals_cvxpy_on_a_random_sdp(rng):
    """Same SDP, two independent compilations (ours and cvxpy's), same optimum."""
    n = 4
    X = Variable.sym("X", n)
    Y = Variable.full("Y", 2, n)
    A = 0.5 * rng.standard_normal((n, n))
    B = rng.standard_normal((n, 2))
    lmis = (
        LMI.from_blocks("a", [[X - np.eye(n), A @ X + B @ Y], [None, X]]),
        LMI.from_blocks("b", [[np.eye(2), Y], [None, X]]),
    )
    sdp = SDP("random", trace(X) + trace(rng.standard_normal((n, 2)) @ Y), lmis)
    a = solve_sdp(sdp, "clarabel")
    b = solve_sdp(sdp, "clarabel-cvxpy")
    assert a.objective == pytest.approx(b.objective, rel=1e-7)
    assert max(sdp.violations(a.values).values()) < 1e-7


def test_typed_failures():
    t = Variable.sym("t", 1)
    infeasible = SDP("infeasible", trace(t), (LMI.from_blocks("l", [[t, np.ones((1, 1))], [None, -np.ones((1, 1))]]),))
    with pytest.raises(InfeasibleLMIError) as e:
        solve_sdp(infeasible)
    assert e.value.which == "primal" and "infeasible" in str(e.value)
    assert isinstance(e.value, NumericalError)
    unbounded = SDP("unbounded", -trace(t), (LMI.from_blocks("l", [[t]]),))
    with pytest.raises(InfeasibleLMIError) as e:
        solve_sdp(unbounded)
    assert e.value.which == "dual" and "unbounded" in str(e.value)
    X = Variable.sym("X", 3)
    hard = SDP("hard", trace(X), (LMI.from_blocks("l", [[X - np.eye(3)]]),))
    with pytest.raises(InaccurateSolveError):
        solve_sdp(hard, settings={"max_iter": 1})
    with pytest.raises(InvalidArgumentError):
        solve_sdp(hard, "mosek")
    with pytest.raises(InvalidArgumentError):
        solve_sdp(hard, settings={"no_such_setting": 1})


def test_a_solve_that_would_not_fit_in_memory_is_refused(monkeypatch):
    """The memory estimate (64 B per entry of sum t_i^2 of the PSD cones) against the
    available memory; patched small here so that a tiny problem trips it."""
    import lmi.backends.solvers as solvers
    from lmi.errors import ProblemTooLargeError

    X = Variable.sym("X", 3)
    sdp = SDP("small", trace(X), (LMI.from_blocks("l", [[X - np.eye(3)]]),))
    t = 3 * 4 // 2
    assert solvers.estimated_memory(sdp) == pytest.approx(solvers._BASE_BYTES + 64.0 * t * t)
    monkeypatch.setattr(solvers, "_available_memory", lambda: 1e8)
    with pytest.raises(ProblemTooLargeError, match="segments") as e:
        solve_sdp(sdp)
    assert isinstance(e.value, NumericalError) and e.value.estimate_bytes > 0.8e8
    assert solve_sdp(sdp, "scs").status in ("solved", "almost solved")  # first order: no dense KKT blocks
    assert solve_sdp(sdp, settings={"memory_check": False}).objective == pytest.approx(3.0, rel=1e-6)


def test_the_fully_lifted_lmi_of_a_long_period_is_refused_before_it_runs():
    """N = 100 lifted over the whole period has blocks of sizes 1..N+n (about 37 GiB of
    KKT blocks); the estimate alone says so -- nothing is solved here."""
    from lmi.formulations.state_feedback import state_feedback_riccati_lmi
    from lmi.backends.solvers import estimated_memory
    from periodic import DiscretePeriodicSystem

    rng = np.random.default_rng(0)
    N, n = 100, 4
    A = 0.5 * rng.standard_normal((N, n, n))
    B = rng.standard_normal((N, n, 2))
    C = np.concatenate([rng.standard_normal((N, 2, n)), np.zeros((N, 1, n))], axis=1)
    D = np.zeros((N, 3, 2))
    D[:, 2, 1] = 1.0
    plant = DiscretePeriodicSystem(A, B, C, D, ncon=1)
    assert estimated_memory(state_feedback_riccati_lmi(plant, segments=1).sdp) > 30 * 2**30
    assert estimated_memory(state_feedback_riccati_lmi(plant, segments=25).sdp) < 2**30

"""The structured interior-point path (lmi.backends.structured) against independent references.

* The block normal matrix against the dense product :math:`G^T(W^TW)^{-1}G` evaluated with
  CVXOPT's own scaling and matrix-vector operators (an independent evaluation of the same
  matrix), for both the term and the dense per-cone methods.
* The block Cholesky factorization against a dense solve (NumPy LAPACK).
* Optimal values against Clarabel (a different interior-point method, on the full KKT
  system by sparse LDL), and the cyclic H2 state-feedback LMI against the periodic Riccati
  optimum (periodic.design.h2_feedback: orthogonal pencil reduction, no LMI).
* Infeasible and unbounded problems: the typed errors of Clarabel's path.

CVXOPT is an optional dependency; without it these tests are skipped.
"""

import dataclasses
import os
import time

import numpy as np
import pytest

cvxopt = pytest.importorskip("cvxopt")

from cvxopt import misc  # noqa: E402

from lmi.backends import structured  # noqa: E402
from lmi.backends.block_cholesky import BlockCholesky, block_ordering  # noqa: E402
from lmi.backends.solvers import solve_sdp  # noqa: E402
from lmi.backends.sparse_clarabel import compile_sdp  # noqa: E402
from lmi.design.robust import robust_state_feedback  # noqa: E402
from lmi.design.selection import choose_solver  # noqa: E402
from lmi.design.state_feedback import lmi_state_feedback  # noqa: E402
from lmi.errors import InfeasibleLMIError  # noqa: E402
from lmi.formulations.robust import robust_state_feedback_lmi  # noqa: E402
from lmi.formulations.state_feedback import state_feedback_riccati_lmi  # noqa: E402
from lmi.problem import LMI, SDP, Variable, trace  # noqa: E402
from periodic import DiscretePeriodicSystem  # noqa: E402
from periodic.design.h2_feedback import h2_state_feedback  # noqa: E402
from periodic.errors import InvalidArgumentError  # noqa: E402


def plant(rng, N=3, n=3, mw=2, m=1, scale=0.9):
    A = scale * rng.standard_normal((N, n, n)) / np.sqrt(n)
    B = np.concatenate([rng.standard_normal((N, n, mw)), rng.standard_normal((N, n, m))], axis=2)
    C1 = np.concatenate([rng.standard_normal((N, 2, n)), np.zeros((N, m, n))], axis=1)
    D = np.zeros((N, 2 + m, mw + m))
    D[:, 2:, mw:] = np.eye(m)
    D[:, :2, :mw] = 0.2 * rng.standard_normal((N, 2, mw))
    return DiscretePeriodicSystem(A, B, C1, D, ncon=m)


def random_scaling(rng, dims):
    W = {"d": cvxopt.matrix(rng.uniform(0.5, 2.0, dims["l"])), "v": [], "beta": [], "r": [], "rti": []}
    W["di"] = cvxopt.matrix(1.0 / np.array(W["d"]))
    for d in dims["s"]:
        r = np.eye(d) + 0.3 * rng.standard_normal((d, d))
        W["r"].append(cvxopt.matrix(r))
        W["rti"].append(cvxopt.matrix(np.linalg.inv(r).T))
    return W


def dense_normal_matrix(data, W):
    """:math:`G^T(W^TW)^{-1}G` column by column with CVXOPT's operators."""
    G = cvxopt.spmatrix(data.G.data.tolist(), data.G.row.tolist(), data.G.col.tolist(), data.G.shape)
    n, m = data.n, data.G.shape[0]
    H = np.zeros((n, n))
    for i in range(n):
        e = cvxopt.matrix(0.0, (n, 1))
        e[i] = 1.0
        v = cvxopt.matrix(0.0, (m, 1))
        misc.sgemv(G, e, v, data.dims)
        misc.scale(v, W, trans="T", inverse="I")
        misc.scale(v, W, inverse="I")
        out = cvxopt.matrix(0.0, (n, 1))
        misc.sgemv(G, v, out, data.dims, trans="T")
        H[:, i] = np.array(out).ravel()
    return H


def unsymmetric_slack_cone(rng, n=3, p=2):
    """A cost cone [[W, C P], [P C^T, 2 A P]] whose diagonal block is written unsymmetrically
    (it means A P + P A^T): its slack W is eliminated, and K multiplies the symmetric part."""
    A, C = rng.standard_normal((n, n)), rng.standard_normal((p, n))
    P, W, gamma = Variable.sym("P", n), Variable.sym("W", p), Variable.sym("gamma", 1)
    lmis = (LMI.from_blocks("cost", [[W, C @ P], [None, (A @ P) * 2.0 + np.eye(n)]]), LMI.from_blocks("P", [[P]]))
    # the bound couples three variables, so it is a dense row (W stays cone-local)
    return SDP("unsymmetric block", trace(gamma), lmis, inequalities=(trace(gamma) - trace(W) - trace(P),))


def small_problems(rng):
    return {
        "robust, 2 vertices, N = 3": robust_state_feedback_lmi([plant(rng), plant(rng)]).sdp,
        "Riccati LMI, 2 segments": state_feedback_riccati_lmi(plant(rng, N=4), segments=2).sdp,
        "slack cone with an unsymmetric block": unsymmetric_slack_cone(rng),
    }


def imposed(group, method):
    """The cone group with the per-cone method imposed: "dense", or the term method with every
    term pair in the "gathered" or the "outer" form (where it applies)."""
    if method == "dense":
        return group if group.elimination is not None else dataclasses.replace(group, dense=True)
    shapes = [t.vec_shape for t in group.template]
    pairs, _ = structured._pair_plans(group.nodes, group.starts, group.entries, shapes, form=method,
                                      needed=lambda i, j: (i, j) in group.pairs)
    if method == "outer":
        assert any(shared is not None for shared, _ in pairs.values())
    return dataclasses.replace(group, dense=False, pairs=pairs)


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("method", ["gathered", "outer", "dense"])
def test_block_normal_matrix_equals_the_dense_product(rng, monkeypatch, method, threads):
    """Independent evaluation: CVXOPT's sgemv and scale applied to unit vectors; every formation
    method, formed by one thread or shared between two."""
    monkeypatch.setattr(structured, "idle_cores", lambda: threads)
    for name, sdp in small_problems(rng).items():
        plan = structured.plan_sdp(sdp)
        if name.startswith("robust"):  # its cost slacks are eliminated in closed form
            assert len(plan.slacks) == 6, name
        if name.startswith("slack"):
            assert len(plan.slacks) == 1, name
        plan = dataclasses.replace(plan, cone_groups=tuple(imposed(g, method) for g in plan.cone_groups))
        data = structured._prepare(compile_sdp(sdp), plan)
        W = random_scaling(rng, data.dims)
        H = dense_normal_matrix(data, W)
        x = rng.standard_normal(data.n)
        got = structured._NormalSolver(plan, W, data).solve(H @ x)
        assert np.linalg.norm(got - x) <= 1e-7 * np.linalg.norm(x) * max(1.0, np.linalg.cond(H) * 1e-8), name


def test_closed_form_slack_elimination_equals_the_dense_schur_complement(rng):
    """Independent method: the Schur complement of the slack block of the dense cone Hessian
    [tr(T F_i T F_j)] (NumPy solve), against the reduced form tr(D F~_i D F~_j) of
    lmi.backends.slack_elimination (block-diagonal D, off-diagonal block F_12 + K F_22)."""
    from lmi.backends import slack_elimination as se
    from lmi.backends.sparse_clarabel import svec_pattern

    p, q = 3, 2
    d = p + q
    M = rng.standard_normal((d, d))
    T = M @ M.T + 0.1 * np.eye(d)
    row, col, w = svec_pattern(d)
    basis = []
    for j in range(row.size):  # the svec basis of symmetric d x d matrices
        F = np.zeros((d, d))
        F[row[j], col[j]] = F[col[j], row[j]] = w[j]
        basis.append(F)
    H = np.array([[np.trace(T @ Fi @ T @ Fj) for Fj in basis] for Fi in basis])
    slack = np.array([col[j] < p for j in range(row.size)])
    Hss, Hso, Hoo = H[np.ix_(slack, slack)], H[np.ix_(slack, ~slack)], H[np.ix_(~slack, ~slack)]
    schur = Hoo - Hso.T @ np.linalg.solve(Hss, Hso)
    red = se.reduction(T[None], p)
    K, D = red.K[0], red.D[0]
    reduced = []
    for j in np.flatnonzero(~slack):
        F = basis[j].copy()
        F[:p, p:] += K @ F[p:, p:]
        F[p:, :p] = F[:p, p:].T
        F[:p, :p] = 0.0
        reduced.append(F)
    H_red = np.array([[np.trace(D @ Fi @ D @ Fj) for Fj in reduced] for Fi in reduced])
    np.testing.assert_allclose(H_red, schur, rtol=1e-10, atol=1e-10 * np.abs(schur).max())
    # the closed-form inverse of the slack block: H_ss^{-1} r
    r = rng.standard_normal(int(slack.sum()))
    Y = np.zeros((p, p))
    pr, pc, pw = svec_pattern(p)
    Y[pr, pc] = Y[pc, pr] = r * pw
    X = red.T11inv[0] @ Y @ red.T11inv[0]
    np.testing.assert_allclose(X[pr, pc] / pw, np.linalg.solve(Hss, r), rtol=1e-10)


def test_idle_cores_discounts_this_process_own_load(monkeypatch):
    """The load average counts this process: its own share is not other work (closed form
    of the 1-minute exponential average, structured._own_load)."""
    own = structured._own_load()  # this test process: at most all of its cores, busy
    assert 0.0 <= own <= (os.cpu_count() or 1) + 1e-9
    monkeypatch.setattr(structured.os, "sched_getaffinity", lambda pid: {0, 1}, raising=False)
    monkeypatch.setattr(structured.os, "getloadavg", lambda: (1.9, 1.9, 1.9))
    monkeypatch.setattr(structured, "_own_load", lambda: 1.8)  # this process: two busy threads
    assert structured.idle_cores() == 2
    monkeypatch.setattr(structured, "_own_load", lambda: 0.9)  # one thread, and one other busy core
    assert structured.idle_cores() == 1
    monkeypatch.setattr(structured.os, "getloadavg", lambda: (5.0, 5.0, 5.0))
    assert structured.idle_cores() == 1


def assert_block_solve_equals_dense(rng, M, off, o):
    """BlockCholesky on the upper blocks of M (block offsets ``off``, ordering ``o``) solves like
    numpy.linalg.solve (the independent reference)."""
    nodes = range(len(off) - 1)
    blocks = {
        (a, b): M[off[a] : off[a + 1], off[b] : off[b + 1]].copy()
        for a in nodes for b in nodes
        if o.position[a] <= o.position[b] and np.any(M[off[a] : off[a + 1], off[b] : off[b + 1]])
    }
    r = rng.standard_normal(off[-1])
    x = BlockCholesky(o, blocks).solve({k: r[off[k] : off[k + 1]] for k in nodes})
    np.testing.assert_allclose(np.concatenate([x[k] for k in nodes]), np.linalg.solve(M, r), rtol=1e-10, atol=1e-12)


def test_independent_small_nodes_factor_as_one_supernode(rng):
    """Independent method: numpy.linalg.solve.  Scalar nodes that border the same hub (the cost
    slacks of a cyclic LMI) form one run of :func:`supernodes`; the factor is unchanged."""
    from lmi.backends.block_cholesky import supernodes

    widths = [1, 1, 1, 2, 6, 6]  # nodes 0-3 border hub 4 only; hub 4 - node 5
    edges = [(0, 4), (1, 4), (2, 4), (3, 4), (4, 5)]
    off = np.concatenate([[0], np.cumsum(widths)])
    M = np.zeros((off[-1], off[-1]))
    for a, b in edges:
        B = rng.standard_normal((widths[a], widths[b]))
        M[off[a] : off[a + 1], off[b] : off[b + 1]] = B
        M[off[b] : off[b + 1], off[a] : off[a + 1]] = B.T
    M += off[-1] * np.eye(off[-1])
    o = block_ordering(widths, edges)
    assert any(len(run) >= 4 and set(run) == {0, 1, 2, 3} for run in supernodes(o))
    assert_block_solve_equals_dense(rng, M, off, o)


def test_plan_is_kept_for_the_same_sdp_only(rng, monkeypatch):
    """The plan cache: the same SDP object and cost constants give the same plan; another SDP,
    or other cost constants, a new one."""
    sdp = robust_state_feedback_lmi([plant(rng), plant(rng)]).sdp
    first = structured.plan_sdp(sdp)
    assert structured.plan_sdp(sdp) is first
    other = robust_state_feedback_lmi([plant(rng), plant(rng)]).sdp
    assert structured.plan_sdp(other) is not first
    monkeypatch.setattr(structured, "GATHER_COST", 2 * structured.GATHER_COST)
    assert structured.plan_sdp(other) is not structured.plan_sdp(sdp)


@pytest.mark.skipif(not os.path.exists("/proc/self/stat"), reason="needs Linux /proc")
def test_process_age_reads_the_start_time():
    """Reference: a child process that sleeps 1.5 s after starting reports an age of at least
    1.5 s and at most that plus its start-up (a wrong /proc field gives the uptime or 0)."""
    import subprocess
    import sys

    code = "import time; time.sleep(1.5); from lmi.backends.structured import _process_age; print(_process_age())"
    t0 = time.monotonic()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=os.getcwd())
    wall = time.monotonic() - t0
    age = float(out.stdout.strip())
    assert 1.5 <= age <= wall + 0.1


def test_block_cholesky_on_a_ring_equals_a_dense_solve(rng):
    """Independent method: numpy.linalg.solve of the assembled matrix (a ring of 6 blocks plus a chord)."""
    widths = [3, 4, 2, 5, 3, 2]
    edges = [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (5, 0), (0, 3)]
    off = np.concatenate([[0], np.cumsum(widths)])
    M = np.zeros((off[-1], off[-1]))
    for a, b in edges + [(i, i) for i in range(6)]:
        B = rng.standard_normal((widths[a], widths[b]))
        M[off[a] : off[a + 1], off[b] : off[b + 1]] += B
        M[off[b] : off[b + 1], off[a] : off[a + 1]] += B.T
    M += off[-1] * np.eye(off[-1])
    o = block_ordering(widths, edges)
    assert_block_solve_equals_dense(rng, M, off, o)


@pytest.mark.parametrize("vertices, N, n", [(2, 3, 3), (3, 2, 2), (4, 4, 3)])
def test_robust_lmi_optimum_agrees_with_clarabel(rng, vertices, N, n):
    """Independent solver: Clarabel on the same SDP (full KKT, sparse LDL); 1e-6 relative."""
    sdp = robust_state_feedback_lmi([plant(rng, N=N, n=n) for _ in range(vertices)]).sdp
    ref = solve_sdp(sdp, "clarabel")
    got = solve_sdp(sdp, "structured")
    assert got.solver == "structured" and got.status in ("solved", "almost solved")
    assert abs(got.objective - ref.objective) <= 1e-6 * abs(ref.objective)
    assert sdp.violations(got.values)["lmi"] <= 1e-6 * max(1.0, abs(ref.objective))


def test_robust_design_on_the_structured_path_certifies_every_vertex(rng):
    """Independent check: the closed loops' periodic-Lyapunov H2 at every vertex (certify_vertices)
    stays below the guaranteed cost, which equals Clarabel's to 1e-6."""
    vs = [plant(rng), plant(rng), plant(rng)]
    ref = robust_state_feedback(vs, solver="clarabel")
    got = robust_state_feedback(vs, solver="structured")
    assert got.solver["name"] == "structured" and len(got.vertices) == 3
    assert got.details["guaranteed_cost"] == pytest.approx(ref.details["guaranteed_cost"], rel=1e-6)
    assert all(v.h2_certified <= v.h2_guaranteed * (1 + 1e-6) for v in got.vertices)


def test_cyclic_h2_state_feedback_equals_the_riccati_optimum(rng):
    """Independent reference: the stabilizing periodic Riccati solution (h2_state_feedback)."""
    p = plant(rng, N=6, n=4, mw=2, m=1, scale=1.2)
    ref = h2_state_feedback(p).h2_closed_loop
    r = lmi_state_feedback(p, form="riccati", solver="structured")
    assert r.solver["name"] == "structured" and r.details["segment_boundaries"] == list(range(7))
    assert r.objective == pytest.approx(ref, rel=1e-6)
    assert r.certificate.h2 == pytest.approx(ref, rel=1e-6)


def _infeasible() -> SDP:
    x = Variable.sym("x", 1)
    # x >= 0, -x >= 0 and x * (-x) >= 1: no x
    return SDP("infeasible", trace(x), (LMI.from_blocks("a", [[x, np.ones((1, 1))], [None, -1.0 * x]]),))


def _unbounded() -> SDP:
    X = Variable.sym("X", 2)
    return SDP("unbounded", -1.0 * trace(X), (LMI.from_blocks("psd", [[X]]),))


@pytest.mark.parametrize("make, which", [(_infeasible, "primal"), (_unbounded, "dual")])
def test_infeasible_and_unbounded_are_the_typed_errors_of_clarabel(make, which):
    """Reference: Clarabel's path on the same problem raises the same error (closed form: no x / X = tI, t -> inf)."""
    for solver in ("clarabel", "structured"):
        with pytest.raises(InfeasibleLMIError) as info:
            solve_sdp(make(), solver)
        assert info.value.which == which, solver


def test_bad_input_is_a_typed_error_naming_the_argument(rng):
    """Closed form: an unknown conelp option and an unknown solver name are rejected before solving."""
    sdp = robust_state_feedback_lmi([plant(rng)]).sdp
    with pytest.raises(InvalidArgumentError, match="settings"):
        solve_sdp(sdp, "structured", settings={"no_such_option": 1})
    with pytest.raises(InvalidArgumentError, match="solver"):
        robust_state_feedback([plant(rng)], solver="structure")


def test_auto_path_is_reported_and_small_problems_stay_on_clarabel(rng):
    """Closed form of the cost model: on a 2-vertex, N = 3 problem both paths factor the same
    small ring, and Clarabel's model (no per-block overhead) is the cheaper; the choice is reported."""
    vs = [plant(rng), plant(rng)]
    choice = choose_solver(robust_state_feedback_lmi(vs).sdp)
    assert choice.solver == "clarabel" and "modelled" in choice.reason
    r = robust_state_feedback(vs)
    assert r.solver["name"] == "clarabel" and r.details["solver_choice"]["solver"] == "clarabel"
    assert r.solver["path"]["reason"] == choice.reason

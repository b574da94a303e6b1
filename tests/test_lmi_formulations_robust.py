"""The dilated robust H2 LMIs (lmi.formulations.robust), built and evaluated without a solver.

Independent reference: the periodic Riccati design (periodic.design.h2_feedback) and its
closed-loop covariance from the forward periodic Lyapunov equation.  With one vertex and
:math:`G_k = X_k` the dilated LMIs reduce to the (X, Y, W) LMIs, so the Riccati-optimal
point is feasible with the optimal cost (de Oliveira, Geromel & Bernussou 2002).
"""

import numpy as np
import pytest

from lmi.formulations.robust import check_vertices, robust_state_feedback_lmi
from lmi.formulations.state_feedback import compressed_output
from periodic import DiscretePeriodicSystem
from periodic.design.h2_feedback import h2_state_feedback
from periodic.equations.discrete_lyapunov import periodic_lyapunov_forward
from periodic.errors import InvalidArgumentError


def plant(rng, N=4, n=3, mw=2, m=1, scale=0.9):
    A = scale * rng.standard_normal((N, n, n)) / np.sqrt(n)
    B = np.concatenate([rng.standard_normal((N, n, mw)), rng.standard_normal((N, n, m))], axis=2)
    C1 = np.concatenate([rng.standard_normal((N, 2, n)), np.zeros((N, m, n))], axis=1)
    D = np.zeros((N, 2 + m, mw + m))
    D[:, 2:, mw:] = np.eye(m)
    D[:, :2, :mw] = 0.2 * rng.standard_normal((N, 2, mw))
    return DiscretePeriodicSystem(A, B, C1, D, ncon=m)


def optimal_point(p, lmi, i=0):
    """Variable values at the Riccati optimum of vertex p: G = X (closed-loop covariance), L = K X."""
    K = h2_state_feedback(p).controller["K"]
    Acl = p.A + p.B2 @ K
    X = periodic_lyapunov_forward(Acl, p.B1 @ np.swapaxes(p.B1, 1, 2))
    C1, D12 = compressed_output(p.C1, p.D12)
    Ccl = C1 + D12 @ K
    values = {}
    for k in range(p.period):
        values[lmi.G[k]] = X[k]
        values[lmi.L[k]] = K[k] @ X[k]
        values[lmi.X[i][k]] = X[k]
        values[lmi.W[i][k]] = Ccl[k] @ X[k] @ Ccl[k].T
    return values, K


def test_the_riccati_optimum_is_feasible_with_the_optimal_cost(rng):
    p = plant(rng)
    lmi = robust_state_feedback_lmi([p])
    values, K = optimal_point(p, lmi)
    J = h2_state_feedback(p).h2_closed_loop
    values[lmi.gamma] = np.array([[J**2]])
    viol = lmi.sdp.violations(values)
    scale = max(float(np.max(np.abs(v))) for v in values.values())
    assert viol["lmi"] < 1e-9 * scale and viol["inequality"] < 1e-9 * J**2
    assert lmi.sdp.objective.value(values) == pytest.approx(J**2, rel=1e-12)
    assert np.allclose(lmi.gains(values), K, rtol=1e-10, atol=1e-12)  # K = L G^-1
    # a smaller gamma violates the vertex bound: the point's cost is exactly J^2
    values[lmi.gamma] = np.array([[0.999 * J**2]])
    assert lmi.sdp.violations(values)["inequality"] == pytest.approx(0.001 * J**2, rel=1e-6)


def test_sizes_per_vertex(rng):
    p, q = plant(rng), plant(rng)
    N, n, m = p.period, p.n_states, p.ncon
    lmi = robust_state_feedback_lmi([p, q])
    pz = min(p.n_performance, n + m)
    assert len(lmi.sdp.lmis) == 2 * N * 2 and len(lmi.sdp.inequalities) == 2
    assert sorted({l.size for l in lmi.sdp.lmis}) == sorted({2 * n, pz + n})
    # common G, L; per-vertex X, W; one gamma
    assert lmi.sdp.n_scalars == N * (n * n + m * n) + 2 * N * (n * (n + 1) // 2 + pz * (pz + 1) // 2) + 1


def test_vertices_are_checked(rng):
    p = plant(rng)
    with pytest.raises(InvalidArgumentError) as e:
        check_vertices([])
    assert e.value.argument == "vertices"
    with pytest.raises(InvalidArgumentError) as e:
        robust_state_feedback_lmi([p, plant(rng, n=4)])
    assert e.value.argument == "vertices"
    with pytest.raises(InvalidArgumentError) as e:
        robust_state_feedback_lmi([p, "not a plant"])
    assert e.value.argument == "vertices"

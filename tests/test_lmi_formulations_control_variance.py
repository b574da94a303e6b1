r"""The control-variance-bounded state-feedback LMIs (lmi.formulations.control_variance), no solver.

Independent reference: the periodic Riccati design (periodic.design.h2_feedback) and the
closed-loop state covariance :math:`\Sigma_k` from the forward periodic Lyapunov equation:
at :math:`X = \Sigma`, :math:`Y = K\Sigma`, :math:`U_k = K_k\Sigma_kK_k^T` the LMIs hold with
the optimal H2 cost, and the variance constraint holds exactly when the bound is at least
the certified mean of :math:`E|u_k|^2 = \operatorname{tr}K_k\Sigma_kK_k^T`.
"""

import numpy as np
import pytest

from lmi.formulations.control_variance import check_variance_bound, control_variance_lmi
from lmi.formulations.state_feedback import compressed_output
from periodic import DiscretePeriodicSystem
from periodic.design.h2_feedback import h2_state_feedback
from periodic.equations.discrete_lyapunov import periodic_lyapunov_forward
from periodic.errors import InvalidArgumentError


def plant(seed=0, N=5, n=3, m=1):
    rng = np.random.default_rng(seed)
    A = 1.1 * rng.standard_normal((N, n, n)) / np.sqrt(n)
    B = np.concatenate([rng.standard_normal((N, n, 1)), rng.standard_normal((N, n, m))], axis=2)
    C = np.concatenate([rng.standard_normal((N, 2, n)), np.zeros((N, m, n))], axis=1)
    D = np.zeros((N, 2 + m, 1 + m))
    D[:, 2:, 1:] = np.eye(m)
    return DiscretePeriodicSystem(A, B, C, D, ncon=m)


def riccati_point(p, lmi):
    design = h2_state_feedback(p)
    K = design.controller["K"]
    Sigma = periodic_lyapunov_forward(p.A + p.B2 @ K, p.B1 @ np.swapaxes(p.B1, 1, 2))
    C1, D12 = compressed_output(p.C1, p.D12)
    values = {}
    for k in range(p.period):
        Ccl = C1[k] + D12[k] @ K[k]
        values[lmi.X[k]], values[lmi.Y[k]] = Sigma[k], K[k] @ Sigma[k]
        values[lmi.W[k]] = Ccl @ Sigma[k] @ Ccl.T
        values[lmi.U[k]] = K[k] @ Sigma[k] @ K[k].T
    variance = np.array([np.trace(values[u]) for u in lmi.U])
    return values, design.h2_closed_loop, variance


@pytest.mark.parametrize("per_step", [False, True])
def test_the_riccati_design_meets_a_bound_at_its_own_variance(per_step):
    p = plant()
    probe = control_variance_lmi(p, 1.0, per_step=per_step)
    _, J, variance = riccati_point(p, probe)
    need = float(np.max(variance) if per_step else np.mean(variance))
    loose = control_variance_lmi(p, 1.001 * need, per_step=per_step)
    values, _, _ = riccati_point(p, loose)
    viol = loose.sdp.violations(values)
    scale = max(float(np.max(np.abs(v))) for v in values.values())
    assert viol["lmi"] < 1e-9 * scale and viol["inequality"] == 0.0
    assert loose.sdp.objective.value(values) == pytest.approx(J**2, rel=1e-10)
    tight = control_variance_lmi(p, 0.9 * need, per_step=per_step)
    values, _, _ = riccati_point(p, tight)
    # the mean bound is one inequality on the sum (N times the mean); per step, the worst step
    expected = 0.1 * need * (p.period if not per_step else 1)
    assert tight.sdp.violations(values)["inequality"] == pytest.approx(expected, rel=1e-9)


def test_sizes_and_the_bound_is_checked():
    p = plant()
    lmi = control_variance_lmi(p, 2.0)
    N, n, m = p.period, p.n_states, p.ncon
    assert len(lmi.sdp.lmis) == 3 * N and len(lmi.sdp.inequalities) == 1
    assert sum(l.size == m + n for l in lmi.sdp.lmis) >= N
    assert len(control_variance_lmi(p, 2.0, per_step=True).sdp.inequalities) == N
    for bad in (0.0, -1.0, float("nan"), float("inf"), True, "1", None):
        with pytest.raises(InvalidArgumentError) as e:
            check_variance_bound(bad)
        assert e.value.argument == "max_control_variance"
    assert check_variance_bound(np.float32(0.5)) == 0.5

r"""The periodic Scherer--Gahinet LMIs (lmi.formulations.output_feedback) without a solver.

Independent reference: the two-Riccati H2 compensator (periodic.design.h2_feedback,
Brillante et al. 2016, Appendix).  Its closed loop's observability gramian
:math:`\mathbf P_k = [[Y_k, N_k], [N_k^T, \star]]` (periodic Lyapunov equation) and
:math:`\mathbf P_k^{-1} = [[X_k, M_k], [M_k^T, \star]]` give, through the change of
variables of the module docstring (left factor at k+1, right factor at k), a point at which
the LMIs must hold with the cost :math:`\sum_k\operatorname{tr}W_k` equal to the squared
H2 norm of that closed loop -- a check of the index placement that no solver is involved in.
"""

import numpy as np
import pytest

from lmi.formulations.output_feedback import check_output_feedback_plant, output_feedback_backoff_sdp, output_feedback_lmi
from periodic.analysis.h2 import h2_norm
from periodic.design.h2_feedback import h2_output_feedback
from periodic.equations.discrete_lyapunov import periodic_lyapunov_reverse
from periodic.errors import InvalidArgumentError
from periodic.transforms.closed_loop import dynamic_output_feedback_loop

from test_lmi_output_feedback import random_plant


def change_of_variables(p, c, lmi):
    """The LMI variables of the compensator c = {Ac, Bc, Cc, Dc} on the plant p (D22 = 0)."""
    N, n = p.period, p.n_states
    loop = dynamic_output_feedback_loop(p, c["Ac"], c["Bc"], c["Cc"], c["Dc"])
    P = periodic_lyapunov_reverse(loop.A, np.swapaxes(loop.C, 1, 2) @ loop.C)  # state [x; xi]
    Pinv = np.linalg.inv(P)
    Y, Nm = P[:, :n, :n], P[:, :n, n:]
    X, M = Pinv[:, :n, :n], Pinv[:, :n, n:]
    values = {}
    for k in range(N):
        kp = (k + 1) % N
        Ac, Bc, Cc, Dc = c["Ac"][k], c["Bc"][k], c["Cc"][k], c["Dc"][k]
        A, B2, C2 = p.A[k], p.B2[k], p.C2[k]
        values[lmi.X[k]], values[lmi.Y[k]] = X[k], Y[k]
        values[lmi.Ah[k]] = (
            Nm[kp] @ Ac @ M[k].T + Nm[kp] @ Bc @ C2 @ X[k] + Y[kp] @ B2 @ Cc @ M[k].T + Y[kp] @ (A + B2 @ Dc @ C2) @ X[k]
        )
        values[lmi.Bh[k]] = Nm[kp] @ Bc + Y[kp] @ B2 @ Dc
        values[lmi.Ch[k]] = Cc @ M[k].T + Dc @ C2 @ X[k]
        values[lmi.Dh[k]] = Dc
        Bcl, Dcl = loop.B[k], loop.D[k]
        values[lmi.W[k]] = Bcl.T @ P[kp] @ Bcl + Dcl.T @ Dcl
    return values, loop


@pytest.mark.parametrize("seed, N, n", [(0, 3, 3), (2, 5, 4)])
def test_the_two_riccati_compensator_is_a_feasible_point_with_its_cost(seed, N, n):
    p = random_plant(np.random.default_rng(seed), N=N, n=n)
    c = h2_output_feedback(p).controller
    lmi = output_feedback_lmi(p)
    values, loop = change_of_variables(p, c, lmi)
    J2 = float(h2_norm(loop)) ** 2
    scale = max(float(np.max(np.abs(v))) for v in values.values())
    assert lmi.sdp.violations(values)["lmi"] < 1e-8 * scale
    assert lmi.sdp.objective.value(values) == pytest.approx(J2, rel=1e-9)


def test_a_detuned_compensator_costs_more_and_the_backoff_sdp_accepts_it(rng):
    """The LMI value at another stabilizing compensator is its own (larger) H2 cost; the
    back-off SDP's cost bound holds at that point only if it is within the back-off."""
    p = random_plant(np.random.default_rng(0), N=3, n=3)
    best = h2_output_feedback(p).controller
    c = dict(best, Bc=0.9 * best["Bc"])
    lmi = output_feedback_lmi(p)
    v_best, loop_best = change_of_variables(p, best, lmi)
    values, loop = change_of_variables(p, c, lmi)
    J2, J2best = float(h2_norm(loop)) ** 2, float(h2_norm(loop_best)) ** 2
    assert J2 > J2best and lmi.sdp.objective.value(values) == pytest.approx(J2, rel=1e-9)
    sdp, t = output_feedback_backoff_sdp(lmi, J2best, backoff=J2 / J2best - 1 + 1e-6, cap=1e3)
    values[t] = np.array([[0.0]])
    scale = max(float(np.max(np.abs(v))) for v in values.values())
    assert sdp.violations(values)["inequality"] == 0.0 and sdp.violations(values)["lmi"] < 1e-8 * scale
    tight, t2 = output_feedback_backoff_sdp(lmi, J2best, backoff=0.5 * (J2 / J2best - 1), cap=1e3)
    values[t2] = np.array([[0.0]])
    assert tight.violations(values)["inequality"] == pytest.approx(0.5 * (J2 - J2best), rel=1e-6)


def test_sizes_and_plant_checks():
    p = random_plant(np.random.default_rng(1), N=4, n=3)
    lmi = output_feedback_lmi(p)
    N, n, pz, mw = p.period, p.n_states, p.n_performance, p.n_disturbances
    assert len(lmi.sdp.lmis) == 2 * N
    assert sorted({l.size for l in lmi.sdp.lmis}) == sorted({4 * n + pz, mw + 2 * n + pz})
    sf = random_plant(np.random.default_rng(1), N=4, n=3, py=2)
    D = np.array(sf.D)
    D[:, sf.n_performance :, : sf.n_disturbances] = 0.0  # no measurement noise
    from periodic import DiscretePeriodicSystem

    with pytest.raises(InvalidArgumentError, match="D21"):
        check_output_feedback_plant(DiscretePeriodicSystem(sf.A, sf.B, sf.C, D, ncon=1, nmeas=2))
    with pytest.raises(InvalidArgumentError) as e:
        output_feedback_lmi("plant")
    assert e.value.argument == "plant"

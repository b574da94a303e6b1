"""Discrete periodic H2 norm (sum convention of DESIGN.md).

Reference values: python-control's LTI H2 norm (``control.norm(..., 2, method="scipy")``,
which includes D D^T in discrete time) of an LTI system, of the lifted system and of the
cyclic reformulation; a plain ``scipy.linalg.solve_discrete_lyapunov`` on the lifted
matrices; the scalar closed form.  All random data are seeded.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
import scipy.linalg as sla

from periodic import ContinuousPeriodicSystem, DiscretePeriodicSystem, InvalidArgumentError
from periodic.analysis import h2 as h2_module
from periodic.analysis.h2 import H2Norms, h2_norm
from periodic.transforms.lifting import cyclic_reformulation, lift


def _random_system(seed, N=5, n=4, m=2, p=3, radius=0.9, feedthrough=True):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((N, n, n))
    A = radius * A / np.linalg.norm(A, 2, axis=(1, 2))[:, None, None]
    B = rng.standard_normal((N, n, m))
    C = rng.standard_normal((N, p, n))
    D = rng.standard_normal((N, p, m)) if feedthrough else None
    return DiscretePeriodicSystem(A, B, C, D)


def test_lti_embedding_is_sqrt_n_times_lti_norm():
    rng = np.random.default_rng(10)
    n, m, p, N = 4, 2, 3, 6
    A = rng.standard_normal((n, n))
    A *= 0.8 / max(abs(np.linalg.eigvals(A)))
    B, C, D = rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))
    lti = control.ss(A, B, C, D, True)
    expected = math.sqrt(N) * control.norm(lti, 2, method="scipy")
    stack = lambda M: np.broadcast_to(M, (N,) + M.shape)  # noqa: E731
    system = DiscretePeriodicSystem(stack(A), stack(B), stack(C), stack(D))
    assert h2_norm(system) == pytest.approx(expected, rel=1e-12)
    assert h2_norm(system, gramian="observability") == pytest.approx(expected, rel=1e-12)


def test_equals_h2_of_lifted_system_by_plain_dle():
    # Independent route: lift (products of the A_k), one LTI Lyapunov equation, trace.
    system = _random_system(11)
    L = lift(system)
    P = sla.solve_discrete_lyapunov(L.A, L.B @ L.B.T)
    expected = math.sqrt(np.trace(L.C @ P @ L.C.T + L.D @ L.D.T))
    assert h2_norm(system) == pytest.approx(expected, rel=1e-11)
    assert control.norm(L, 2, method="scipy") == pytest.approx(expected, rel=1e-11)


def test_equals_h2_of_cyclic_reformulation():
    system = _random_system(12)
    expected = control.norm(cyclic_reformulation(system), 2, method="scipy")  # an (N n)-dim. LTI DLE
    assert h2_norm(system) == pytest.approx(expected, rel=1e-11)


def test_scalar_closed_form():
    # n = m = p = 1: P_0 = sum_j (prod_{i>j} a_i^2) b_j^2 / (1 - prod a_i^2), P_{k+1} = a_k^2 P_k + b_k^2,
    # ||G||^2 = sum_k c_k^2 P_k + d_k^2.
    a, b = np.array([0.5, -1.5, 0.9]), np.array([1.0, 2.0, 0.5])
    c, d = np.array([1.0, 0.3, -2.0]), np.array([0.1, 0.0, 0.4])
    a2 = a**2
    P = [sum(np.prod(a2[j + 1 :]) * b[j] ** 2 for j in range(3)) / (1 - np.prod(a2))]
    for k in range(2):
        P.append(a2[k] * P[k] + b[k] ** 2)
    expected = math.sqrt(sum(c[k] ** 2 * P[k] + d[k] ** 2 for k in range(3)))
    column = lambda v: v[:, None, None]  # noqa: E731
    system = DiscretePeriodicSystem(column(a), column(b), column(c), column(d))
    assert h2_norm(system) == pytest.approx(expected, rel=1e-14)


def test_invariant_under_periodic_change_of_coordinates():
    system = _random_system(13)
    rng = np.random.default_rng(14)
    N, n = system.period, system.n_states
    T = [np.eye(n) + 0.5 * rng.standard_normal((n, n)) for _ in range(N)]
    T.append(T[0])  # T_N = T_0: the transformation is N-periodic
    Ti = [np.linalg.inv(t) for t in T]
    A2 = np.array([T[k + 1] @ system.A[k] @ Ti[k] for k in range(N)])
    B2 = np.array([T[k + 1] @ system.B[k] for k in range(N)])
    C2 = np.array([system.C[k] @ Ti[k] for k in range(N)])
    transformed = DiscretePeriodicSystem(A2, B2, C2, system.D)
    assert h2_norm(transformed) == pytest.approx(h2_norm(system), rel=1e-11)


@pytest.mark.parametrize("seed", [20, 21, 22])
def test_controllability_and_observability_gramians_agree_to_1e12(seed):
    both = h2_norm(_random_system(seed, N=7, n=5), gramian="both")
    assert isinstance(both, H2Norms)
    assert both.value == both.controllability
    assert both.relative_gap < 1e-12  # 12 digits


def test_feedthrough_only():
    rng = np.random.default_rng(30)
    D = rng.standard_normal((4, 2, 3))
    system = DiscretePeriodicSystem(np.zeros((4, 2, 2)), np.zeros((4, 2, 3)), np.zeros((4, 2, 2)), D)
    assert h2_norm(system) == pytest.approx(np.linalg.norm(D), rel=1e-15)


def test_unstable_system_is_infinite():
    # Frozen matrices nilpotent, monodromy diag(0, 4): unstable.
    A = np.array([[[0.0, 2.0], [0.0, 0.0]], [[0.0, 0.0], [2.0, 0.0]]])
    system = DiscretePeriodicSystem(A, np.ones((2, 2, 1)), np.ones((2, 1, 2)))
    assert h2_norm(system) == math.inf
    assert h2_norm(system, gramian="observability") == math.inf
    both = h2_norm(system, gramian="both")
    assert both.controllability == both.observability == math.inf and both.relative_gap == 0.0


@pytest.mark.parametrize("rho", [1.0, 1.0 - 1e-10])
def test_stability_boundary_to_working_precision_is_infinite(rho):
    system = DiscretePeriodicSystem(np.array([[[rho]], [[1.0]]]), np.ones((2, 1, 1)), np.ones((2, 1, 1)))
    assert h2_norm(system) == math.inf


def test_bad_arguments_are_named():
    system = _random_system(40)
    with pytest.raises(InvalidArgumentError) as info:
        h2_norm(system, gramian="reachability")
    assert info.value.argument == "gramian"
    with pytest.raises(InvalidArgumentError) as info:
        h2_norm(lift(system))
    assert info.value.argument == "system"


def test_continuous_system_is_delegated(monkeypatch):
    calls = []

    def fake(system, *, gramian):
        calls.append((system, gramian))
        return 1.25

    monkeypatch.setattr(h2_module, "continuous_h2_norm", fake)
    csys = ContinuousPeriodicSystem(np.array([[-1.0]]), np.array([[1.0]]), period=1.0)
    assert h2_norm(csys, gramian="observability") == 1.25
    assert calls == [(csys, "observability")]

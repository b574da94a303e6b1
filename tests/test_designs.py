"""Riccati-based periodic designs: H2 state feedback, dynamic compensator, POF.

Expected relations come from theory, checked with independent computations (closed-loop
periodic Lyapunov equations, finite differences), not from the code under test.
"""

import math

import numpy as np
import pytest

from periodic import DiscretePeriodicSystem, InvalidArgumentError
from periodic.transforms.closed_loop import dynamic_output_feedback_loop, state_feedback_loop, static_output_feedback_loop
from periodic.analysis.h2 import h2_norm
from periodic.design.h2_feedback import h2_output_feedback, h2_state_feedback
from periodic.design.static_output_feedback import periodic_output_feedback, pof_cost_and_gradient


def random_plant(rng, N=5, n=4, mw=3, mu=1, py=2, scale=0.8, D22=False, C2=None):
    A = scale * rng.standard_normal((N, n, n)) / np.sqrt(n)
    B1 = rng.standard_normal((N, n, mw))
    B2 = rng.standard_normal((N, n, mu))
    Cz = rng.standard_normal((N, 2, n))
    C1 = np.concatenate([Cz, np.zeros((N, mu, n))], axis=1)
    D12 = np.concatenate([np.zeros((N, 2, mu)), np.broadcast_to(np.eye(mu), (N, mu, mu))], axis=1)
    D11 = np.zeros((N, 2 + mu, mw))
    C2 = rng.standard_normal((N, py, n)) if C2 is None else C2
    D21 = np.concatenate([np.zeros((N, py, mw - py)), 0.5 * np.broadcast_to(np.eye(py), (N, py, py))], axis=2)
    D22m = rng.standard_normal((N, py, mu)) if D22 else np.zeros((N, py, mu))
    B = np.concatenate([B1, B2], axis=2)
    C = np.concatenate([C1, C2], axis=1)
    D = np.block([[D11, D12], [D21, D22m]])
    return DiscretePeriodicSystem(A, B, C, D, ncon=mu, nmeas=py)


def test_state_feedback_cost_is_the_closed_loop_h2(rng):
    plant = random_plant(rng, scale=1.3)  # open loop typically unstable
    res = h2_state_feedback(plant)
    independent = float(h2_norm(state_feedback_loop(plant, res.controller["K"])))
    assert res.objective == pytest.approx(independent, rel=1e-9)
    assert res.certificate.stable and res.certificate.spectral_radius < 1
    # optimality: any perturbation of the gain increases the closed-loop H2 norm
    for _ in range(5):
        dK = 1e-3 * rng.standard_normal(res.controller["K"].shape)
        assert float(h2_norm(state_feedback_loop(plant, res.controller["K"] + dK))) > independent


def test_dynamic_compensator_optimal_and_bounds(rng):
    plant = random_plant(rng)
    dof = h2_output_feedback(plant)
    sf = h2_state_feedback(plant)
    pof = periodic_output_feedback(plant)
    pof_c = periodic_output_feedback(plant, constant=True)
    # full information (u = K x + W w) <= dynamic output feedback <= static output feedback
    # (periodic <= constant).  Plain state feedback u = K x is NOT a lower bound: the
    # compensator's feedthrough sees D21 w.  J_FI from the control Riccati solution:
    P = np.roll(sf.controller["P"], -1, axis=0)
    B1, B2, D11, D12 = plant.B1, plant.B2, plant.D11, plant.D12
    T = lambda M: np.swapaxes(M, -1, -2)
    Lam = T(B2) @ P @ B2 + T(D12) @ D12
    W = -np.linalg.solve(Lam, T(B2) @ P @ B1 + T(D12) @ D11)
    j_fi = math.sqrt(np.sum(np.einsum("kji,kjl,kli->k", B1, P, B1)) + np.sum(D11**2) - np.sum(np.einsum("kij,kjl,kil->k", Lam, W, W)))
    assert j_fi <= dof.h2_closed_loop * (1 + 1e-10)
    assert dof.h2_closed_loop <= pof.h2_closed_loop * (1 + 1e-10)
    assert pof.h2_closed_loop <= pof_c.h2_closed_loop * (1 + 1e-8)
    # the two-Riccati prediction equals the closed-loop Lyapunov certificate
    assert dof.certificate.objective_gap < 1e-8
    # local optimality of the compensator
    c = dof.controller
    base = float(h2_norm(dynamic_output_feedback_loop(plant, c["Ac"], c["Bc"], c["Cc"], c["Dc"])))
    for _ in range(5):
        pert = {k: c[k] + 1e-4 * rng.standard_normal(c[k].shape) for k in ("Ac", "Bc", "Cc", "Dc")}
        assert float(h2_norm(dynamic_output_feedback_loop(plant, **pert))) > base


def test_d22_correction_gives_the_same_optimum(rng):
    """With D22 != 0 the optimal closed loop equals that of the D22 = 0 plant (5.9-5.13)."""
    rng2 = np.random.default_rng(7)
    with_d22 = random_plant(rng2, D22=True)
    without = DiscretePeriodicSystem(
        with_d22.A, with_d22.B, with_d22.C,
        np.block([[with_d22.D11, with_d22.D12], [with_d22.D21, np.zeros_like(with_d22.D22)]]),
        ncon=1, nmeas=2,
    )
    assert h2_output_feedback(with_d22).h2_closed_loop == pytest.approx(h2_output_feedback(without).h2_closed_loop, rel=1e-9)


def test_pof_gradient_matches_finite_differences(rng):
    plant = random_plant(rng)
    F = 0.1 * rng.standard_normal((plant.period, 1, 2))
    J, G = pof_cost_and_gradient(plant, F)
    h = 1e-6
    for idx in [(0, 0, 0), (2, 0, 1), (4, 0, 0)]:
        Fp, Fm = F.copy(), F.copy()
        Fp[idx] += h
        Fm[idx] -= h
        fd = (pof_cost_and_gradient(plant, Fp)[0] - pof_cost_and_gradient(plant, Fm)[0]) / (2 * h)
        assert G[idx] == pytest.approx(fd, rel=1e-6, abs=1e-9 * J)


def test_pof_with_full_state_measurement_reaches_the_state_feedback_optimum(rng):
    N, n = 5, 4
    plant = random_plant(rng, N=N, n=n, mw=4, py=4, C2=np.broadcast_to(np.eye(n), (N, n, n)).copy())
    # y = x exactly (no measurement noise): static output feedback is state feedback
    exact = DiscretePeriodicSystem(
        plant.A, plant.B, plant.C,
        np.block([[plant.D11, plant.D12], [np.zeros_like(plant.D21), plant.D22]]), ncon=1, nmeas=n,
    )
    pof = periodic_output_feedback(exact)
    sf = h2_state_feedback(exact)
    assert pof.h2_closed_loop == pytest.approx(sf.h2_closed_loop, rel=1e-6)


def test_pof_stabilizes_an_unstable_plant(rng):
    plant = random_plant(np.random.default_rng(3), scale=1.6)
    from periodic.analysis.floquet import floquet

    assert not floquet(DiscretePeriodicSystem(plant.A)).stable
    res = periodic_output_feedback(plant)
    assert res.certificate.stable
    assert res.solver["stabilization_rounds"] >= 1


def test_design_bad_inputs(rng):
    plant = random_plant(rng)
    no_control = DiscretePeriodicSystem(plant.A, plant.B1, plant.C1)
    with pytest.raises(InvalidArgumentError):
        h2_state_feedback(no_control)
    singular = DiscretePeriodicSystem(plant.A, plant.B, plant.C, np.zeros_like(plant.D), ncon=1, nmeas=2)
    with pytest.raises(InvalidArgumentError) as info:
        h2_state_feedback(singular)
    assert info.value.argument == "D12"
    with pytest.raises(InvalidArgumentError) as info:
        static_output_feedback_loop(plant, np.zeros((3, 1, 2)))
    assert info.value.argument == "F"

"""LMI output feedback: dynamic (Scherer--Gahinet) and static (convex--concave iterations).

References: the two-Riccati current-estimator compensator (periodic.design.h2_feedback) for the
dynamic design; the Varga--Pieters gradient design (periodic.design.static_output_feedback) and the
ordering state feedback <= dynamic <= static output feedback for the static design.  Every
design is certified from its closed loop (periodic Lyapunov equations).
"""

import json

import numpy as np
import pytest

from studio.methods.lmi_methods import run_lmi_design
from lmi.design.output_feedback import lmi_output_feedback
from lmi.design.static_output_feedback import lmi_static_output_feedback
from periodic import DiscretePeriodicSystem
from periodic.errors import InvalidArgumentError, NotStabilizingError
from periodic.design.h2_feedback import h2_output_feedback, h2_state_feedback
from periodic.design.static_output_feedback import periodic_output_feedback


def random_plant(rng, N=5, n=4, mw=3, mu=1, py=2, scale=0.8, D22=False):
    A = scale * rng.standard_normal((N, n, n)) / np.sqrt(n)
    B1 = rng.standard_normal((N, n, mw))
    B2 = rng.standard_normal((N, n, mu))
    C1 = np.concatenate([rng.standard_normal((N, 2, n)), np.zeros((N, mu, n))], axis=1)
    D12 = np.concatenate([np.zeros((N, 2, mu)), np.broadcast_to(np.eye(mu), (N, mu, mu))], axis=1)
    C2 = rng.standard_normal((N, py, n))
    D21 = np.concatenate([np.zeros((N, py, mw - py)), 0.5 * np.broadcast_to(np.eye(py), (N, py, py))], axis=2)
    D22 = rng.standard_normal((N, py, mu)) if D22 else np.zeros((N, py, mu))
    B = np.concatenate([B1, B2], axis=2)
    C = np.concatenate([C1, C2], axis=1)
    D = np.block([[np.zeros((N, 2 + mu, mw)), D12], [D21, D22]])
    return DiscretePeriodicSystem(A, B, C, D, ncon=mu, nmeas=py)


@pytest.mark.parametrize("seed, N, n, D22", [(0, 3, 3, False), (1, 5, 4, True), (2, 8, 5, False)])
def test_dynamic_lmi_equals_the_two_riccati_compensator(seed, N, n, D22):
    plant = random_plant(np.random.default_rng(seed), N=N, n=n, D22=D22)
    ref = h2_output_feedback(plant).h2_closed_loop
    r = lmi_output_feedback(plant)
    assert r.objective == pytest.approx(ref, rel=1e-5)  # LMI optimum = two-Riccati optimum
    assert r.h2_closed_loop == pytest.approx(ref, rel=1e-5)  # certified recovered controller
    assert r.certificate.stable
    assert r.details["factor_condition"] > 1.0  # reported


def test_dynamic_lmi_back_off_improves_the_factor_conditioning():
    plant = random_plant(np.random.default_rng(2), N=8, n=5)
    ref = h2_output_feedback(plant).h2_closed_loop
    plain = lmi_output_feedback(plant, backoff=0.0)
    backed = lmi_output_feedback(plant, backoff=1e-4, max_condition=1.0)
    assert backed.details["backed_off"] and not plain.details["backed_off"]
    assert backed.details["factor_condition"] < 0.2 * plain.details["factor_condition"]
    # the price is bounded by the back-off: H2^2 <= (1 + 1e-4) * optimum
    assert ref <= backed.h2_closed_loop * (1 + 1e-7) <= ref * np.sqrt(1 + 1e-4) * (1 + 1e-6)


def test_dynamic_lmi_needs_measurement_noise():
    plant = random_plant(np.random.default_rng(0))
    D = np.array(plant.D)
    D[:, plant.n_performance :, : plant.n_disturbances] = 0.0
    with pytest.raises(InvalidArgumentError, match="D21"):
        lmi_output_feedback(DiscretePeriodicSystem(plant.A, plant.B, plant.C, D, ncon=1, nmeas=2))


@pytest.mark.parametrize("constant", [False, True])
def test_static_lmi_iterations_are_certified_monotone_and_reach_the_gradient_optimum(constant):
    plant = random_plant(np.random.default_rng(1), N=5, n=4)
    pof = periodic_output_feedback(plant, constant=constant)
    r = lmi_static_output_feedback(plant, constant=constant, start="state-feedback", max_iter=60)
    h = [row["h2"] for row in r.details["history"] if not row.get("rejected")]
    assert all(b <= a * (1 + 1e-9) for a, b in zip(h, h[1:]))  # certified cost never increases
    assert h[-1] < h[0]
    assert r.h2_closed_loop == pytest.approx(h[-1], rel=1e-12)
    assert r.objective >= r.h2_closed_loop * (1 - 1e-6)  # the LMI value bounds the certified cost
    # a stationary point: within 1e-4 of the gradient (Varga-Pieters) local optimum
    assert r.h2_closed_loop == pytest.approx(pof.h2_closed_loop, rel=1e-4)
    # ordering: state feedback <= dynamic <= static (periodic <= constant)
    assert h2_state_feedback(plant).h2_closed_loop <= h2_output_feedback(plant).h2_closed_loop <= r.h2_closed_loop * (1 + 1e-9)
    if constant:
        F = r.controller["F"]
        assert np.allclose(F, F[0])


def test_static_lmi_from_the_gradient_optimum_does_not_improve_it():
    plant = random_plant(np.random.default_rng(4), N=4, n=3, D22=True)
    pof = periodic_output_feedback(plant)
    r = lmi_static_output_feedback(plant, start="pof")
    assert r.details["start"] == "pof" and r.details["stopped"] in ("converged", "no decrease")
    assert r.h2_closed_loop == pytest.approx(pof.h2_closed_loop, rel=1e-6)


def test_pof_lmi_through_the_entry_point():
    plant = random_plant(np.random.default_rng(5), N=3, n=3)
    r = run_lmi_design(plant, "pof-lmi", {"constant": "true", "start": "pof", "max_iter": 5})
    assert r.method == "pof-lmi" and r.details["constant_gain"]
    assert r.h2_closed_loop == pytest.approx(periodic_output_feedback(plant, constant=True).h2_closed_loop, rel=1e-6)
    json.dumps(r.to_dict())


def test_static_lmi_rejects_a_non_stabilizing_start():
    plant = random_plant(np.random.default_rng(0), scale=3.0)
    with pytest.raises(NotStabilizingError):
        lmi_static_output_feedback(plant, start=np.zeros((1, 2)))

"""LMI H2 state feedback against the periodic Riccati optimum (seeded random plants).

The reference is the stabilizing periodic Riccati solution (periodic.design.h2_feedback, an
independent algorithm: orthogonal pencil reduction and QZ).  Costs are compared through the
*certified* closed-loop H2 norms (periodic Lyapunov equations of the closed loop): gains
from an interior-point solve agree only to ~1e-4, but the closed-loop cost is stationary in
the gain, so certified costs agree to far better than the required 1e-6.
"""

import json

import numpy as np
import pytest

from studio.methods.lmi_methods import run_lmi_design
from lmi.errors import InfeasibleLMIError
from lmi.design.state_feedback import lmi_state_feedback
from periodic import DiscretePeriodicSystem
from periodic.errors import InvalidArgumentError, NumericalError
from periodic.design.h2_feedback import h2_state_feedback


def generalized(rng, N, n, mw, m, scale=1.2):
    A = scale * rng.standard_normal((N, n, n)) / np.sqrt(n)
    B = np.concatenate([rng.standard_normal((N, n, mw)), rng.standard_normal((N, n, m))], axis=2)
    C1 = np.concatenate([rng.standard_normal((N, 2, n)), np.zeros((N, m, n))], axis=1)
    D = np.zeros((N, 2 + m, mw + m))
    D[:, 2:, mw:] = np.eye(m)
    return DiscretePeriodicSystem(A, B, C1, D, ncon=m)


SIZES = [(2, 2, 1, 1), (4, 3, 2, 1), (6, 5, 2, 2), (12, 4, 1, 2), (20, 3, 1, 1)]


@pytest.mark.parametrize("N, n, mw, m", SIZES)
def test_lmi_optimum_equals_riccati(N, n, mw, m):
    plant = generalized(np.random.default_rng(100 * N + n), N, n, mw, m)
    ref = h2_state_feedback(plant).h2_closed_loop
    cyclic = lmi_state_feedback(plant)
    lifted = lmi_state_feedback(plant, segments=1)
    dual = lmi_state_feedback(plant, form="dual")
    for r in (cyclic, lifted, dual):
        assert r.certificate.stable
        assert r.h2_closed_loop == pytest.approx(ref, rel=1e-6)  # certified cost = Riccati optimum
        assert r.objective == pytest.approx(ref, rel=1e-5)  # the LMI's own value
    # lifted equals cyclic (same SDP value, same certified design)
    assert lifted.h2_closed_loop == pytest.approx(cyclic.h2_closed_loop, rel=1e-8)
    # the two formulations bound the optimum from the two sides (up to solver tolerance)
    assert cyclic.objective <= ref * (1 + 1e-6) and dual.objective >= ref * (1 - 1e-6)
    # gains agree only to interior-point accuracy
    assert np.allclose(cyclic.controller["K"], h2_state_feedback(plant).controller["K"], rtol=1e-2, atol=1e-3)


def test_solvers_agree_within_their_tolerances():
    """Clarabel (direct and through cvxpy), CVXOPT and SCS on the same plant.

    Tolerances reached (relative, on the LMI's H2 value): interior-point solvers 1e-6,
    SCS (first order, eps 1e-7) 1e-3.  The certified costs of all recovered gains agree
    with the Riccati optimum to 1e-6 (the cost is second order in the gain error).
    """
    plant = generalized(np.random.default_rng(7), 5, 3, 1, 1)
    ref = h2_state_feedback(plant).h2_closed_loop
    results = {}
    for solver in ("clarabel", "clarabel-cvxpy", "cvxopt", "scs"):
        for form in ("riccati", "dual"):
            r = lmi_state_feedback(plant, form=form, solver=solver)
            results[solver, form] = r
            tol = 1e-3 if solver == "scs" else 1e-6
            assert r.objective == pytest.approx(ref, rel=tol), (solver, form)
            assert r.h2_closed_loop == pytest.approx(ref, rel=1e-6 if solver != "scs" else 1e-4), (solver, form)
            assert r.solver["name"] == solver and r.solver["status"] in ("solved", "almost solved")
            assert r.solver["time_s"] > 0
    assert results["clarabel", "dual"].objective == pytest.approx(results["clarabel-cvxpy", "dual"].objective, rel=1e-9)


def test_lmi_state_feedback_stabilizes_an_unstable_plant():
    plant = generalized(np.random.default_rng(3), 4, 4, 1, 1, scale=2.5)
    assert max(abs(np.linalg.eigvals(plant.A[3] @ plant.A[2] @ plant.A[1] @ plant.A[0]))) > 1
    r = lmi_state_feedback(plant)
    assert r.certificate.spectral_radius < 1
    assert r.h2_closed_loop == pytest.approx(h2_state_feedback(plant).h2_closed_loop, rel=1e-6)


def non_stabilizable_plant():
    """x1 is unstable (gain 2), excited by w, and unreachable from u."""
    N = 3
    A = np.broadcast_to(np.array([[2.0, 0.0], [0.0, 0.5]]), (N, 2, 2))
    B = np.broadcast_to(np.array([[1.0, 0.0], [0.0, 1.0]]), (N, 2, 2))
    C = np.broadcast_to(np.array([[1.0, 1.0], [0.0, 0.0]]), (N, 2, 2))
    D = np.broadcast_to(np.array([[0.0, 0.0], [0.0, 1.0]]), (N, 2, 2))
    return DiscretePeriodicSystem(A, B, C, D, ncon=1)


@pytest.mark.parametrize("form", ["riccati", "dual"])
def test_non_stabilizable_plant_is_a_typed_error(form):
    with pytest.raises(InfeasibleLMIError) as e:
        lmi_state_feedback(non_stabilizable_plant(), form=form)
    assert isinstance(e.value, NumericalError)
    assert "no stabilizing periodic state feedback" in str(e.value)


def test_rank_deficient_d12_is_a_typed_error():
    plant = non_stabilizable_plant()
    D = np.zeros((3, 2, 2))
    with pytest.raises(InvalidArgumentError, match="D12"):
        lmi_state_feedback(DiscretePeriodicSystem(plant.A, plant.B, plant.C, D, ncon=1))


def test_run_lmi_design_dispatch_and_options():
    plant = generalized(np.random.default_rng(11), 4, 3, 1, 1)
    ref = h2_state_feedback(plant).h2_closed_loop
    a = run_lmi_design(plant, "lmi", {"solver": "clarabel"})
    b = run_lmi_design(plant, "lmi-lifted", {"segments": "2"})
    c = run_lmi_design(plant, "lmi", {"form": "dual"})
    for r, method in ((a, "lmi"), (b, "lmi-lifted"), (c, "lmi")):
        assert r.method == method
        assert r.h2_closed_loop == pytest.approx(ref, rel=1e-6)
        d = json.loads(json.dumps(r.to_dict()))  # the --json object is serializable
        assert d["solver"]["name"] == "clarabel" and d["certificate"]["stable"]
    assert b.details["segment_boundaries"] == [0, 2, 4]
    with pytest.raises(InvalidArgumentError, match="--method"):
        run_lmi_design(plant, "lmi-magic", {})
    with pytest.raises(InvalidArgumentError, match="constant"):
        run_lmi_design(plant, "lmi", {"constant": True})
    with pytest.raises(InvalidArgumentError, match="steps"):
        run_lmi_design(plant, "lmi", {"steps": 8})
    with pytest.raises(InvalidArgumentError, match="solver"):
        run_lmi_design(plant, "lmi", {"solver": "gurobi"})
    with pytest.raises(InvalidArgumentError, match="measured"):
        run_lmi_design(plant, "pof-lmi", {})
    with pytest.raises(InvalidArgumentError, match="vertices"):
        run_lmi_design(plant, "robust-lmi", {})


# -- form="auto": the formulation chosen from the problem's sizes --------------------------


def benchmark_plant(N, n, m=1, seed=0):
    """The seeded plant of benchmarks/lmi.py (A_k = 1.05 G_k / sqrt(n))."""
    rng = np.random.default_rng(seed)
    A = 1.05 * rng.standard_normal((N, n, n)) / np.sqrt(n)
    B = np.concatenate([rng.standard_normal((N, n, m)), rng.standard_normal((N, n, m))], axis=2)
    C = np.concatenate([rng.standard_normal((N, n, n)) / np.sqrt(n), np.zeros((N, m, n))], axis=1)
    D = np.zeros((N, n + m, 2 * m))
    D[:, n:, m:] = np.eye(m)
    return DiscretePeriodicSystem(A, B, C, D, ncon=m)


def test_auto_picks_a_segmented_form_for_long_periods_and_large_plants():
    """(N, n, m) = (28, 44, 1): the cyclic form ran for over 900 s, the whole period lifted
    forms products of 28 steps; the choice is a few lifted segments.  N = 100, n = 4: the
    lifted form would need ~37 GiB of KKT blocks.  Nothing is solved here."""
    from lmi.design.selection import choose_state_feedback_formulation

    choice = choose_state_feedback_formulation(benchmark_plant(28, 44), available_bytes=16 * 2**30)
    assert 1 < choice.segments < 28 and "segments" in choice.label
    by_s = {c.segments: c for c in choice.candidates}
    assert by_s[28].flops > 3 * by_s[choice.segments].flops  # the cyclic form costs several times more
    assert not by_s[1].accurate and by_s[1].error > choice.target  # the 28-step products lose digits
    assert "cyclic" in choice.reason and "refused" in choice.reason
    long_period = benchmark_plant(100, 4)
    choice = choose_state_feedback_formulation(long_period, available_bytes=16 * 2**30)
    by_s = {c.segments: c for c in choice.candidates}
    assert 1 < choice.segments < 100 and not by_s[1].fits and by_s[choice.segments].fits


def test_auto_design_equals_the_riccati_optimum_and_reports_its_choice():
    plant = generalized(np.random.default_rng(21), 12, 4, 1, 1)
    ref = h2_state_feedback(plant).h2_closed_loop  # periodic Riccati equation: independent
    r = lmi_state_feedback(plant)
    assert r.h2_closed_loop == pytest.approx(ref, rel=1e-6) and r.objective == pytest.approx(ref, rel=1e-5)
    choice = r.formulation_choice
    assert choice is not None and r.solver["formulation"] == r.formulation == choice.description
    assert "(auto:" in r.solver["formulation"] and len(r.details["segment_boundaries"]) == choice.segments + 1
    explicit = lmi_state_feedback(plant, form="riccati")  # an explicit choice stays the cyclic form
    assert explicit.formulation_choice is None and "cyclic" in explicit.solver["formulation"]
    assert len(explicit.details["segment_boundaries"]) == 13
    d = json.loads(json.dumps(run_lmi_design(plant, "lmi", {}).to_dict()))
    assert "(auto:" in d["solver"]["formulation"] and d["details"]["formulation_choice"]["segments"] == choice.segments
    d = run_lmi_design(plant, "lmi", {"form": "riccati"}).to_dict()
    assert "auto" not in d["solver"]["formulation"]


def test_memory_levers_name_library_arguments_and_the_cli_words_them_as_options(monkeypatch):
    import lmi.backends.solvers as solvers
    from lmi.errors import ProblemTooLargeError

    plant = generalized(np.random.default_rng(1), 4, 3, 1, 1)
    monkeypatch.setattr(solvers, "_available_memory", lambda: 1e6)
    with pytest.raises(ProblemTooLargeError) as e:
        lmi_state_feedback(plant, segments=2)
    assert "segments=S" in str(e.value) and "step_order=r" in str(e.value) and "--param" not in str(e.value)
    assert set(e.value.levers) == {"segments", "step_order"}
    with pytest.raises(ProblemTooLargeError) as e:
        run_lmi_design(plant, "lmi-lifted", {"segments": "2"})
    assert "--param segments=S" in str(e.value) and "--param step_order=r" in str(e.value)

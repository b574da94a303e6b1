"""Multi-model static output feedback by convex--concave LMI iterations.

One gain F (u = F y) with a worst-case H2 guaranteed cost over several periodic plants of
different state dimensions (:func:`lmi.design.static_output_feedback.multimodel_static_output_feedback`).
Every expected value is recomputed here from the closed loops alone: the closed-loop
matrices are formed in this file, stability from the eigenvalues of the monodromy product
and the H2 norm (sum over the period) from the periodic Lyapunov equation of the
controllability gramian.
"""

import math

import numpy as np
import pytest

from studio.methods.lmi_methods import run_lmi_design
from lmi.design.static_output_feedback import lmi_static_output_feedback, multimodel_static_output_feedback
from periodic import DiscretePeriodicSystem
from periodic.equations.discrete_lyapunov import periodic_lyapunov_forward
from periodic.errors import InvalidArgumentError, NotStabilizingError

from test_lmi_output_feedback import random_plant


def independent_h2(plant, F):
    """(spectral radius, H2 norm) of the u = F y loop of a D22 = 0 plant, from scratch."""
    N = plant.period
    F = np.broadcast_to(F, (N, plant.ncon, plant.nmeas))
    A = plant.A + plant.B2 @ F @ plant.C2
    B = plant.B1 + plant.B2 @ F @ plant.D21
    C = plant.C1 + plant.D12 @ F @ plant.C2
    D = plant.D11 + plant.D12 @ F @ plant.D21
    M = np.eye(plant.n_states)
    for k in range(N):
        M = A[k] @ M
    rho = float(np.max(np.abs(np.linalg.eigvals(M))))
    if rho >= 1.0:
        return rho, math.inf
    X = periodic_lyapunov_forward(A, B @ np.swapaxes(B, 1, 2))  # X[k+1] = A X A^T + B B^T
    # check the gramian really solves the recursion (independent of the solver's convention)
    for k in range(N):
        np.testing.assert_allclose(X[(k + 1) % N], A[k] @ X[k] @ A[k].T + B[k] @ B[k].T, atol=1e-9 * np.abs(X).max())
    h2sq = sum(np.trace(C[k] @ X[k] @ C[k].T) + np.sum(D[k] ** 2) for k in range(N))
    return rho, math.sqrt(h2sq)


def two_models(seed, N=3, n=(4, 3)):
    rng = np.random.default_rng(seed)
    return random_plant(rng, N=N, n=n[0], scale=0.9), random_plant(rng, N=N, n=n[1], scale=0.9)


@pytest.mark.parametrize("constant", [True, False])
def test_two_copies_of_one_plant_give_the_single_plant_design(constant):
    """The worst case over {p, p} (epigraph variable gamma, two sets of Lyapunov variables)
    is a different SDP from the single-plant step (objective sum tr W) with the same
    optimum: both must reach the same certified design."""
    plant = random_plant(np.random.default_rng(1), N=4, n=4)
    ref = lmi_static_output_feedback(plant, constant=constant, start="state-feedback", max_iter=30)
    r = multimodel_static_output_feedback(plant, [plant], constant=constant, start="state-feedback", max_iter=30)
    assert r.h2_closed_loop == pytest.approx(ref.h2_closed_loop, rel=1e-6)
    assert independent_h2(plant, r.controller["F"])[1] == pytest.approx(ref.h2_closed_loop, rel=1e-6)
    assert [row["n_states"] for row in r.details["models"]] == [4, 4]
    assert [row["n_states"] for row in ref.details["models"]] == [4]


def test_truncated_steps_are_accepted_on_the_full_models():
    """step_order < n: the steps see 2-state truncations; every accepted gain lowers the
    worst case of the full models (recomputed here), and no LMI guarantee is claimed."""
    p, q = two_models(3, N=3, n=(5, 4))
    r = multimodel_static_output_feedback(p, [q], constant=True, start="auto", max_iter=6, step_order=2)
    hist = [h for h in r.details["history"] if not h.get("rejected")]
    worst = [h["h2"] for h in hist]
    assert all(b <= a * (1 + 1e-9) for a, b in zip(worst, worst[1:]))
    final = max(independent_h2(m, r.controller["F"])[1] for m in (p, q))
    assert final == pytest.approx(worst[-1], rel=1e-8)
    assert all(row["h2_guaranteed"] is None for row in r.details["models"])
    assert "truncations" in r.details["lmi_bound"]
    # an order that covers both models is the exact design
    exact = multimodel_static_output_feedback(p, [q], constant=True, start="auto", max_iter=6, step_order=5)
    assert all(row["h2_guaranteed"] is not None for row in exact.details["models"])
    with pytest.raises(InvalidArgumentError, match="step_order"):
        multimodel_static_output_feedback(p, [q], step_order=0)
    with pytest.raises(InvalidArgumentError, match="time_budget"):
        multimodel_static_output_feedback(p, [q], time_budget=-1.0)


def test_loop_truncation_at_full_order_is_a_change_of_coordinates():
    """order = n: the balanced model is similar to the plant, so its loop has the same H2
    norm and spectral radius (recomputed here); lower orders keep the partition."""
    from lmi.design.loop_truncation import loop_balanced_truncation

    p = random_plant(np.random.default_rng(8), N=3, n=4, scale=0.5)
    F = np.zeros((3, p.ncon, p.nmeas))
    same = loop_balanced_truncation(p, F, 4)
    for a, b in zip(independent_h2(p, F), independent_h2(same, F)):
        assert a == pytest.approx(b, rel=1e-8)
    small = loop_balanced_truncation(p, F, 2)
    assert (small.n_states, small.ncon, small.nmeas) == (2, p.ncon, p.nmeas)
    with pytest.raises(InvalidArgumentError, match="step_order"):
        loop_balanced_truncation(p, F, 5)


@pytest.mark.parametrize(
    "seed, N, n, constant", [(2, 3, (4, 3), True), (4, 3, (4, 3), True), (5, 4, (5, 3), False), (7, 3, (3, 5), True)]
)
def test_every_model_is_certified_below_its_guaranteed_cost(seed, N, n, constant):
    p, q = two_models(seed, N, n)
    r = multimodel_static_output_feedback(p, [q], constant=constant, start="auto", max_iter=15)
    F = r.controller["F"]
    if constant:
        assert np.all(F == F[0])
    rows = r.details["models"]
    assert [row["n_states"] for row in rows] == [p.n_states, q.n_states]
    worst = 0.0
    for row, model in zip(rows, (p, q)):
        rho, h2 = independent_h2(model, F)
        assert rho < 1.0
        assert row["spectral_radius"] == pytest.approx(rho, rel=1e-8)
        assert row["h2_certified"] == pytest.approx(h2, rel=1e-8)
        assert h2 <= row["h2_guaranteed"] * (1 + 1e-6)  # the LMI bound is an upper bound
        assert row["h2_guaranteed"] <= r.objective * (1 + 1e-6)  # gamma bounds every model
        worst = max(worst, h2)
    assert r.details["worst_case_h2"] == pytest.approx(worst, rel=1e-8)
    # nominal closed loop is model 0's
    assert r.h2_closed_loop == pytest.approx(independent_h2(p, F)[1], rel=1e-8)
    # the certified worst case never increases over the accepted iterations
    hist = [h for h in r.details["history"] if not h.get("rejected")]
    w = [h["h2"] for h in hist]
    assert all(b <= a * (1 + 1e-9) for a, b in zip(w, w[1:]))
    assert all(h["h2"] == pytest.approx(max(h["h2_models"]), rel=1e-12) for h in hist)
    # and every accepted step's certified per-model norms are below that step's LMI bounds
    for h in hist[1:]:
        assert all(c <= b * (1 + 1e-6) for c, b in zip(h["h2_models"], h["lmi_h2_models"]))
    assert w[-1] < w[0]  # the iteration did improve the worst case
    start = r.details["start_h2_models"]
    assert max(start) == pytest.approx(w[0], rel=1e-12)


def test_multi_model_design_beats_the_nominal_design_in_the_worst_case():
    """From the same start, the nominal-only design is worse on the second model than the
    multi-model design is on both (independent certificates of both gains)."""
    p, q = two_models(5)
    nominal = lmi_static_output_feedback(p, constant=True, start="state-feedback", max_iter=25)
    multi = multimodel_static_output_feedback(p, [q], constant=True, start="state-feedback", max_iter=25)
    assert nominal.details["start"] == multi.details["start"] == "state-feedback"
    nom_p = independent_h2(p, nominal.controller["F"])[1]
    nom_q = independent_h2(q, nominal.controller["F"])[1]
    mm_p = independent_h2(p, multi.controller["F"])[1]
    mm_q = independent_h2(q, multi.controller["F"])[1]
    assert nom_p <= mm_p  # the nominal design is better on its own plant ...
    assert max(mm_p, mm_q) < 0.99 * max(nom_p, nom_q)  # ... but worse in the worst case
    assert nom_q > mm_q


def test_start_must_stabilize_every_model():
    p, q = two_models(4)
    A = np.array(q.A)
    A[0] *= 50.0  # the second model is open-loop far from the first
    bad = DiscretePeriodicSystem(A, q.B, q.C, q.D, ncon=q.ncon, nmeas=q.nmeas)
    F0 = np.zeros((p.ncon, p.nmeas))
    rho = independent_h2(bad, F0)[0]
    assert rho > 1.0
    with pytest.raises(NotStabilizingError, match=r"model\(s\) \[1\]"):
        multimodel_static_output_feedback(p, [bad], constant=True, start=F0)


def _with(plant, **kw):
    parts = dict(A=plant.A, B=plant.B, C=plant.C, D=plant.D, ncon=plant.ncon, nmeas=plant.nmeas)
    parts.update(kw)
    return DiscretePeriodicSystem(parts["A"], parts["B"], parts["C"], parts["D"], ncon=parts["ncon"], nmeas=parts["nmeas"])


def test_mismatched_models_are_invalid_arguments():
    p, q = two_models(2)
    other_period = random_plant(np.random.default_rng(0), N=4, n=3)
    with pytest.raises(InvalidArgumentError, match="period") as e:
        multimodel_static_output_feedback(p, [other_period])
    assert e.value.argument == "vertices"
    more_meas = random_plant(np.random.default_rng(0), N=3, n=3, py=3)
    with pytest.raises(InvalidArgumentError, match="nmeas") as e:
        multimodel_static_output_feedback(p, [more_meas])
    assert e.value.argument == "vertices"
    more_dist = random_plant(np.random.default_rng(0), N=3, n=3, mw=4)
    with pytest.raises(InvalidArgumentError, match="n_disturbances") as e:
        multimodel_static_output_feedback(p, [more_dist])
    assert e.value.argument == "vertices"
    D = np.array(q.D)
    D[:, q.n_performance :, q.n_disturbances :] = 0.3
    with pytest.raises(InvalidArgumentError, match="D22") as e:
        multimodel_static_output_feedback(p, [_with(q, D=D)])
    assert e.value.argument == "vertices"
    with pytest.raises(InvalidArgumentError) as e:
        multimodel_static_output_feedback(p, q)  # a plant, not a list
    assert e.value.argument == "vertices"
    with pytest.raises(InvalidArgumentError) as e:
        multimodel_static_output_feedback(p, [q], start=np.zeros((2, 2)))
    assert e.value.argument == "start"
    with pytest.raises(InvalidArgumentError) as e:
        multimodel_static_output_feedback(p, [q], max_iter=0)
    assert e.value.argument == "max_iter"


def test_run_lmi_design_pof_lmi_accepts_vertices():
    p, q = two_models(4)
    r = run_lmi_design(p, "pof-lmi", {"constant": "true", "vertices": [q], "max_iter": 5, "start": "state-feedback"})
    assert r.method == "pof-lmi" and len(r.details["models"]) == 2
    for row, model in zip(r.details["models"], (p, q)):
        assert row["h2_certified"] == pytest.approx(independent_h2(model, r.controller["F"])[1], rel=1e-8)
    with pytest.raises(InvalidArgumentError) as e:
        run_lmi_design(p, "pof-lmi", {"vertices": q})
    assert e.value.argument == "vertices"
    with pytest.raises(InvalidArgumentError) as e:
        run_lmi_design(p, "pof-lmi", {"vertices": [random_plant(np.random.default_rng(0), N=5, n=3)]})
    assert e.value.argument == "vertices"


def test_run_lmi_design_rejects_a_continuous_vertex_for_a_discrete_plant():
    from plants import rotor_blade

    p, _ = two_models(4)
    with pytest.raises(InvalidArgumentError, match="continuous") as e:
        run_lmi_design(p, "pof-lmi", {"vertices": [rotor_blade.system()]})
    assert e.value.argument == "vertices"


def test_a_later_step_failure_returns_the_last_certified_gain(monkeypatch):
    """A numerical failure after an accepted step ends the iteration there (the gain is
    the last accepted one, certified); a failure of the first step is raised."""
    import lmi.design.static_output_feedback as sof
    from lmi.errors import InaccurateSolveError
    from periodic.errors import NumericalError

    p, q = two_models(2)
    real = sof.solve_sdp
    calls = {"n": 0}

    def flaky(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] >= 2:
            raise NumericalError("injected failure")
        return real(*args, **kwargs)

    monkeypatch.setattr(sof, "solve_sdp", flaky)
    r = multimodel_static_output_feedback(p, [q], constant=True, start="auto", max_iter=5)
    assert "step 2 failed" in r.details["stopped"] and "injected failure" in r.details["stopped"]
    accepted = [h for h in r.details["history"] if not h.get("rejected")]
    assert len(accepted) == 2  # the start and step 1
    worst = max(independent_h2(m, r.controller["F"])[1] for m in (p, q))
    assert worst == pytest.approx(accepted[-1]["h2"], rel=1e-8)

    monkeypatch.setattr(sof, "solve_sdp", lambda *a, **k: (_ for _ in ()).throw(InaccurateSolveError("first", status="injected")))
    with pytest.raises(InaccurateSolveError):
        multimodel_static_output_feedback(p, [q], constant=True, start="auto", max_iter=5)

"""The exact convex step of static output feedback (lmi.design.sof_exact_step).

Expected values come from an independent method: the same step posed as the SDP of
``lmi.formulations.static_output_feedback.multimodel_sof_lmi`` and solved by Clarabel
(interior point, tight tolerances), central finite differences for the gradient, and the
closed-loop H2 norm from a periodic Lyapunov equation for the guaranteed costs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lmi.design import static_output_feedback as sof
from lmi.design.sof_exact_step import LMI_TOL, closed_loop_matrices, exact_sof_step, step_value
from periodic.analysis.h2 import h2_norm
from periodic.errors import InvalidArgumentError
from periodic.systems import DiscretePeriodicSystem

from test_lmi_output_feedback import random_plant

#: Clarabel at tight tolerances: its default (1e-8) leaves about 1e-6 on the step value when
#: the optimum lies on the edge of a model's feasible set.
TIGHT = {"tol_gap_abs": 1e-11, "tol_gap_rel": 1e-11, "tol_feas": 1e-11, "max_iter": 400}


def step_setup(seed, N, n, constant):
    """Two random plants, the start gain of the driver, the balanced loops and their gramians."""
    rng = np.random.default_rng(seed)
    p, q = random_plant(rng, N=N, n=n[0], scale=0.9), random_plant(rng, N=N, n=n[1], scale=0.9)
    loops = [sof._loop_plant(x) for x in (p, q)]
    Fb, _ = sof.sof_start(p, loops, "auto", constant=constant)
    models = sof._step_models(loops, Fb, balance=True, step_order=None)
    return models, [sof.linearization_point(m, Fb) for m in models], Fb


@pytest.mark.parametrize(
    "seed, N, n, constant",
    [(2, 6, (6, 5), True), (5, 5, (5, 5), True), (1, 5, (5, 5), False)],  # the last: optimum on a domain edge
)
def test_exact_step_value_equals_the_clarabel_step_optimum(seed, N, n, constant):
    """Exact step value = optimum of the step SDP (Clarabel, tight) to 1e-6; certificates hold.

    Independent checks: the SDP of the formulation; the certificates' LMIs are assembled by the
    formulation's own builder and checked by eigenvalues; each gain's closed-loop H2 norm
    (periodic Lyapunov equation) is below its guaranteed cost.
    """
    models, Pbars, Fb = step_setup(seed, N, n, constant)
    ex = exact_sof_step(models, Pbars, Fb, constant=constant)
    sdp = sof.sof_step(models, Fb, constant=constant, solver="clarabel", settings=dict(TIGHT))
    assert ex.gamma == pytest.approx(sdp.gamma, rel=1e-6)
    assert ex.gamma < max(sof._cost(m, Fb) for m in models)  # the step improves on the start's guarantee
    for m, cert, v in zip(models, ex.certificates, ex.values):
        assert cert.holds and min(cert.min_eigenvalues.values()) >= -LMI_TOL
        assert np.allclose(cert.Q, 2 * np.asarray(Pbars[models.index(m)]) - cert.P)
        assert cert.contraction < 1.0
        A, B, C, D = closed_loop_matrices(m, ex.F)
        assert h2_norm(DiscretePeriodicSystem(A, B, C, D)) ** 2 <= v * (1 + 1e-9)


def test_gradient_matches_central_differences():
    """dv/dF and d(sum tr Z)/dF from the adjoint equations = central differences of the values."""
    models, Pbars, Fb = step_setup(1, 5, (5, 5), False)
    F1 = Fb + 0.002 * np.random.default_rng(5).standard_normal(Fb.shape)
    e = step_value(models[0], Pbars[0], F1)
    h = 1e-6
    for idx in [(0, 0, 0), (1, 0, 1), (3, 0, 0)]:
        d = np.zeros_like(Fb)
        d[idx] = h
        ep, em = step_value(models[0], Pbars[0], F1 + d), step_value(models[0], Pbars[0], F1 - d)
        assert (ep.value - em.value) / (2 * h) == pytest.approx(e.gradient[idx], rel=1e-5, abs=1e-8 * e.value)
        assert (ep.margin - em.margin) / (2 * h) == pytest.approx(e.margin_gradient[idx], rel=1e-5)


def test_multimodel_iteration_with_the_exact_step_never_increases_the_guarantee():
    """With step="exact" the guaranteed and the certified worst case are non-increasing.

    Every accepted gain carries certificates that hold; every model's certified H2 norm
    (periodic Lyapunov equation) is below its guaranteed cost.
    """
    rng = np.random.default_rng(1)
    p, q = random_plant(rng, N=5, n=5, scale=0.9), random_plant(rng, N=5, n=5, scale=0.9)
    r = sof.multimodel_static_output_feedback(p, [q], step="exact", max_iter=2)
    assert r.details["step"] == "exact"
    rows = [h for h in r.details["history"] if not h.get("rejected")]
    assert len(rows) == 3
    g = [h["h2_guaranteed"] for h in rows]
    c = [h["h2"] for h in rows]
    assert all(b <= a * (1 + 1e-9) for a, b in zip(g, g[1:]))
    assert all(b <= a * (1 + 1e-9) for a, b in zip(c, c[1:]))
    assert g[-1] < g[0]
    for h in rows[1:]:
        assert all(cert["holds"] for cert in h["certificates"])
    for row in r.details["models"]:
        assert row["h2_certified"] <= row["h2_guaranteed"] * (1 + 1e-8)
    assert max(row["h2_guaranteed"] for row in r.details["models"]) == pytest.approx(g[-1], rel=1e-12)


def test_auto_takes_the_exact_step_when_the_sdp_would_not_fit(monkeypatch):
    """choose_step: the memory estimate decides "auto"; step_order keeps the truncated SDP."""
    models, _, _ = step_setup(2, 4, (4, 4), True)
    assert sof.choose_step(models, "auto", 3) == "sdp"
    assert sof.choose_step(models, "sdp", None) == "sdp"
    monkeypatch.setattr(sof, "available_memory", lambda: 1.0)
    assert sof.choose_step(models, "auto", None) == "exact"
    monkeypatch.setattr(sof, "available_memory", lambda: math.inf)
    assert sof.choose_step(models, "auto", None) == "sdp"


def test_bad_inputs_raise_typed_errors_naming_the_argument():
    """Malformed models, linearization points, gains and options are InvalidArgumentErrors."""
    models, Pbars, Fb = step_setup(2, 6, (6, 5), True)
    cases = [
        ("step_models", lambda: exact_sof_step([], Pbars, Fb)),
        ("step_models", lambda: exact_sof_step(["plant"], Pbars, Fb)),
        ("Pbars", lambda: exact_sof_step(models, Pbars[:1], Fb)),
        ("Pbars", lambda: exact_sof_step(models, [Pbars[0], Pbars[1][:, :3, :3]], Fb)),
        ("Pbars", lambda: exact_sof_step(models, [Pbars[0], -Pbars[1]], Fb)),
        ("Fb", lambda: exact_sof_step(models, Pbars, Fb[0])),
        ("Fb", lambda: exact_sof_step(models, Pbars, Fb + np.arange(6.0)[:, None, None], constant=True)),
        ("Fb", lambda: exact_sof_step(models, Pbars, 1e3 * np.ones_like(Fb))),  # outside the step's domain
        ("rtol", lambda: exact_sof_step(models, Pbars, Fb, rtol=-1.0)),
        ("max_evaluations", lambda: exact_sof_step(models, Pbars, Fb, max_evaluations=0)),
        ("step", lambda: sof.choose_step(models, "newton", None)),
        ("step", lambda: sof.choose_step(models, "exact", 3)),
    ]
    for name, call in cases:
        with pytest.raises(InvalidArgumentError) as info:
            call()
        assert info.value.argument == name, name

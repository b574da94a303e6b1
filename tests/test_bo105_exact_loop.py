"""Exact linearization of the four-blade Bo105 rotor, its closed loop and the divergence test (issue 12).

Checks against independent computations: the nonlinear sample map of ``plants.bo105`` at a
perturbed state (O(eps^2) error), the single-blade linearization ``plants.bo105.linearized_blade``,
the periodic Schur multipliers of the open-loop rotor, a held-input simulation, and a short
nonlinear closed-loop run; and the acceptance figure of the issue: today's POF gain is
unstable on the validation model (multiplier about 1.02, a torsion mode).
"""

from __future__ import annotations

import numpy as np
import pytest

from periodic import DiscretePeriodicSystem, InvalidArgumentError
from periodic.analysis.floquet import floquet
from plants import bo105
from plants import bo105_linearization as bl
from studio.workflows.bo105 import closed_loop as cl
from studio.workflows.bo105 import divergence as dv
from studio.workflows.bo105 import exact_loop as el

#: The constant 1x6 POF gain of the workflow on today's main (V per N and m/s^2):
#: ``design_pof`` with ``WorkflowConfig()`` (16-revolution identification records, R = 1e-2).
POF_GAIN = [2.5231481706389607, 4.024274767674345, 8.455899568927274, 8.952041535130343,
            3.8420110782053505, -5.039973807607787]


@pytest.fixture(scope="module")
def trims():
    return {"design": bo105.trim(aero="design"), "validation": bo105.trim(aero="validation")}


@pytest.fixture(scope="module")
def lin_design(trims):
    return bl.linearize_rotor(trims["design"])  # with the step-size check


@pytest.fixture(scope="module")
def lin_validation(trims):
    return bl.linearize_rotor(trims["validation"], check_step=None)


def _lin(request, aero):
    return request.getfixturevalue(f"lin_{aero}")


@pytest.mark.parametrize("aero", ["design", "validation"])
def test_linearization_predicts_the_nonlinear_sample_map(request, trims, aero):
    """A_k dx + B_k V and C_k dx against the nonlinear RK4 sample of plants.bo105: error O(eps^2)."""
    tr = trims[aero]
    lin = _lin(request, aero)
    sysm = lin.system
    dyn = bo105._Dynamics(bo105._model(tr.rotor), tr.operating_point, aero, 4)
    dt = 2 * np.pi / (tr.rotor.omega * 140)
    s = lin.state_scales
    rng = np.random.default_rng(12)
    directions = {k: (rng.uniform(-1, 1, s.size), rng.uniform(-1, 1, 4)) for k in (0, 37, 93)}
    errors = []
    for eps in (1e-3, 5e-4):
        worst = 0.0
        for k, (ux, uv) in directions.items():
            dx = eps * s * ux
            V = eps * 1000.0 * uv
            xk = lin.orbit.states[k]
            x0, y0 = bo105._sample(dyn, k * dt, xk, np.zeros(4), tr.controls, dt, tr.substeps)
            x1, y1 = bo105._sample(dyn, k * dt, xk + dx, V, tr.controls, dt, tr.substeps)
            psi = np.array([2 * np.pi * k / 140])
            hub = (bo105.hub_loads(y1[None, :, 0], y1[None, :, 6], psi) - bo105.hub_loads(
                y0[None, :, 0], y0[None, :, 6], psi))[0]
            lin_x = sysm.A[k] @ dx + sysm.B[k] @ V
            lin_y = sysm.C[k] @ dx
            ex = np.max(np.abs((x1 - x0) - lin_x) / s) / np.max(np.abs(lin_x) / s)
            ny = np.r_[(y1 - y0).reshape(-1), hub]
            ey = np.max(np.abs(ny - lin_y) / lin.output_scales) / np.max(np.abs(lin_y) / lin.output_scales)
            worst = max(worst, ex, ey)
        errors.append(worst)
    # measured: 9.3e-5 / 4.6e-5 (design), 8.5e-5 / 3.2e-5 (validation)
    assert errors[0] < 3e-4
    assert 1.6 < errors[0] / errors[1] < 3.5  # the relative error halves with eps: the absolute error is O(eps^2)


def test_design_rotor_is_four_copies_of_linearized_blade(trims, lin_design):
    """Independent implementation: plants.bo105.linearized_blade (one blade, single-blade dynamics).

    Compared in scaled variables (states / scales, 1000 V, outputs / orbit RMS); blade b is
    blade 0 a quarter revolution later, to the trim's periodicity tolerance.
    """
    ref = bo105.linearized_blade(trims["design"])
    S = lin_design.system
    s, o = lin_design.state_scales[:8], lin_design.output_scales[:7]

    def scaled(A, B, C):
        return (A * s[None, None, :] / s[None, :, None], B * 1000.0 / s[None, :, None],
                C * s[None, None, :] / o[None, :, None])

    rA, rB, rC = scaled(ref.A, ref.B, ref.C)
    for b in range(4):
        idx = (np.arange(140) + 35 * b) % 140
        blk, rows = slice(8 * b, 8 * b + 8), slice(7 * b, 7 * b + 7)
        gA, gB, gC = scaled(S.A[:, blk, blk], S.B[:, blk, b : b + 1], S.C[:, rows, blk])
        tol = 1e-8 if b == 0 else 5e-8
        for got, want in ((gA, rA[idx]), (gB, rB[idx]), (gC, rC[idx])):
            assert np.max(np.abs(got - want)) < tol * np.max(np.abs(want))
        others = np.r_[0 : 8 * b, 8 * b + 8 : 32]
        assert np.all(S.A[:, blk][:, :, others] == 0.0)  # the design blades do not interact
        assert np.all(S.B[:, others, b] == 0.0)
    check = lin_design.step_check
    assert check.passed and max(check.relative_difference.values()) < 1e-6
    assert lin_design.orbit.periodicity_error < 1e-8


def test_lift_sample_and_hold_is_the_held_input_simulation():
    rng = np.random.default_rng(3)
    N, n, m, p, f = 10, 3, 2, 2, 5
    G = DiscretePeriodicSystem(0.5 * rng.standard_normal((N, n, n)), rng.standard_normal((N, n, m)),
                               rng.standard_normal((N, p, n)), rng.standard_normal((N, p, m)))
    L = bl.lift_sample_and_hold(G, f, outputs="all")
    first = bl.lift_sample_and_hold(G, f)
    assert L.period == 2 and first.n_outputs == p
    u = rng.standard_normal((6, m))
    x = xl = rng.standard_normal(n)
    for j in range(u.shape[0]):
        ys = []
        for i in range(f):
            k = (f * j + i) % N
            ys.append(G.C[k] @ x + G.D[k] @ u[j])
            x = G.A[k] @ x + G.B[k] @ u[j]
        jj = j % L.period
        np.testing.assert_allclose(L.C[jj] @ xl + L.D[jj] @ u[j], np.concatenate(ys), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(first.C[jj] @ xl + first.D[jj] @ u[j], ys[0], rtol=1e-12, atol=1e-12)
        xl = L.A[jj] @ xl + L.B[jj] @ u[j]
        np.testing.assert_allclose(xl, x, rtol=1e-11, atol=1e-12)
    with pytest.raises(InvalidArgumentError, match="factor"):
        bl.lift_sample_and_hold(G, 3)


def test_zero_controller_loop_has_the_rotor_multipliers_and_zeros(lin_design):
    """Open loop: rotor multipliers (periodic Schur, 32 states) plus the filter delay line's zeros."""
    loop = el.exact_closed_loop(lin_design, None)
    assert loop.n_states == 32 + 28 * 24
    st = el.loop_stability(loop, count=8)
    rotor28 = bl.lift_sample_and_hold(lin_design.system, 5)
    ref = np.sort(np.abs(floquet(DiscretePeriodicSystem(rotor28.A)).multipliers))[::-1]
    np.testing.assert_allclose(np.sort(np.abs(st.multipliers))[::-1], ref[:8], rtol=1e-9)
    assert st.stability == "stable" and st.residual < 1e-8
    # the monodromy maps every delay-line state to exactly zero: those multipliers are all 0
    Ef = np.eye(loop.n_states)[:, loop.slices["filter"]]
    assert np.all(loop.monodromy_operator() @ Ef == 0.0)
    # a filter window holding the trimmed orbit is the zero deviation state
    ybar = lin_design.orbit.outputs[::5, :, :6]
    assert np.all(el.window_state(loop, ybar[(-np.arange(1, 29)) % 28]) == 0.0)
    # no controller: the linear steady state is the trimmed orbit
    resp = el.periodic_response(loop)
    np.testing.assert_allclose(resp.harmonics, bo105.harmonics(lin_design.orbit.hub, 140, [4, 8, 12]), rtol=1e-12)


class _AfterOneRevolution:
    """Zero voltage for the first revolution, then ``inner`` (its steps counted from j = 28 = phase 0).

    The rotor stays on its orbit while the filter window fills with measured samples, so
    from j = 28 the nonlinear loop starts exactly where the linear loop starts: z = 0.
    """

    def __init__(self, inner):
        self.inner = inner

    def reset(self):
        self.inner.reset()

    def step(self, j, y):
        return np.zeros(4) if j < 28 else self.inner.step(j, y)


def _nonlinear_vs_linear(trim, lin, controller, revolutions):
    """Voltages and hub loads of the nonlinear run and of the linear loop from z = 0 (after its first revolution)."""
    res = cl.simulate_closed_loop(trim, _AfterOneRevolution(controller), revolutions + 1)
    loop = el.exact_closed_loop(lin, controller)
    V, H = el.simulate_loop(loop, revolutions)
    return res.voltages[140::5], V, res.hub[140:], H


@pytest.mark.parametrize("aero", ["design", "validation"])
def test_exact_loop_reproduces_the_nonlinear_closed_loop_run(request, trims, aero):
    """Filter window, blade phases, sample-and-hold: the linear loop from z = 0 follows the nonlinear run."""
    rng = np.random.default_rng(5)
    lin = _lin(request, aero)
    d = el.filtered_baseline(lin).reshape(28, 4, 6)
    # a time-varying gain (so the blade phase shift matters), voltages of ~10 V
    F = rng.uniform(-1, 1, (28, 1, 6)) * (10.0 / (6 * np.sqrt(np.mean(d[:, 0] ** 2, axis=0))))
    errs, herrs = [], []
    for gain in (1.0, 0.5):
        Vn, Vl, Hn, Hl = _nonlinear_vs_linear(trims[aero], lin, cl.StaticGainController(gain * F), 3)
        assert np.max(np.abs(Vn)) > 2.0 * gain
        errs.append(np.max(np.abs(Vn - Vl)) / np.max(np.abs(Vn)))
        dh = Hn - lin.orbit.hub[np.arange(Hn.shape[0]) % 140]
        herrs.append(np.max(np.abs(Hn - Hl), axis=0) / np.max(np.abs(dh), axis=0))
    assert np.all(herrs[0] < 2e-3)
    assert errs[0] < 1e-4  # measured 2.4e-6 (design), 4.0e-6 (validation)
    assert errs[0] / errs[1] > 2.0  # the discrepancy is second order in the voltage


def test_dynamic_controller_loop_follows_the_nonlinear_run(trims, lin_design):
    rng = np.random.default_rng(8)
    N, nc = 28, 2
    d = el.filtered_baseline(lin_design).reshape(28, 4, 6)
    ys = np.sqrt(np.mean(d[:, 0] ** 2, axis=0))
    Ac = 0.6 * rng.uniform(-1, 1, (N, nc, nc))
    Bc = rng.uniform(-1, 1, (N, nc, 6)) / ys
    Cc = 3.0 * rng.uniform(-1, 1, (N, 1, nc))
    Dc = rng.uniform(-1, 1, (N, 1, 6)) / ys
    ctrl = cl.DynamicController(Ac, Bc, Cc, Dc)
    Vn, Vl, _, _ = _nonlinear_vs_linear(trims["design"], lin_design, ctrl, 2)
    assert np.max(np.abs(Vn - Vl)) < 1e-4 * np.max(np.abs(Vn))  # measured 1.1e-5


def test_todays_pof_is_unstable_on_the_validation_model(lin_validation):
    """Issue 12 acceptance: multiplier about 1.02, a torsion mode, shared by the four blades."""
    F = np.broadcast_to(np.asarray(POF_GAIN)[None, None, :], (28, 1, 6))
    st = el.loop_stability(el.exact_closed_loop(lin_validation, cl.StaticGainController(F)), count=6)
    assert st.stability == "unstable"
    assert 1.015 < st.spectral_radius < 1.025
    assert st.dominant_mode.groups["torsion"] > 0.8
    assert min(st.dominant_mode.blades) > 0.2


def test_growth_rate_recovers_synthetic_multipliers():
    rng = np.random.default_rng(1)
    w1 = rng.standard_normal(112) + 1j * rng.standard_normal(112)
    w2 = rng.standard_normal(112) + 1j * rng.standard_normal(112)
    mu1, mu2 = 1.02 * np.exp(0.3j * np.pi), 0.95 * np.exp(-0.7j)
    r = np.arange(100)[:, None]
    changes = np.real(2.0 * mu1**r * w1 + 30.0 * mu2**r * w2)
    g, dom, fit = dv.growth_rate(changes, fit_revolutions=40, rank=4)
    assert abs(abs(dom) - 1.02) < 1e-8
    assert fit == (60, 100)
    assert dv.classify(g, dom, None) == "unstable"
    decaying = np.real(30.0 * mu2**r * w2)
    g, dom, _ = dv.growth_rate(decaying, fit_revolutions=40, rank=4)
    assert abs(g - 0.95) < 0.02 and abs(abs(dom) - 0.95) < 1e-8
    assert dv.classify(g, dom, None) == "decaying"
    assert dv.classify(0.5, 0.5 + 0j, 417) == "unstable"  # a stopped run is never stable
    with pytest.raises(InvalidArgumentError, match="revolutions"):
        dv.divergence_test(None, None, 30)


def test_filter_window_before_the_loop_is_the_trimmed_orbit(trims):
    """The window before step 0 holds the orbit 1..29 controller steps back (the off-by-one fix): the band-passed
    baseline entering the controller in revolution 1 equals the steady band-passed baseline."""
    tr = trims["design"]
    hist = cl.initial_filter_window(tr, 29)
    base = np.asarray(tr.blade_outputs)[:, :6]
    for lag in (0, 1, 13, 28):
        for b in range(4):
            np.testing.assert_array_equal(hist[lag, b], base[(-5 * (lag + 1) + 35 * b) % 140])
    res = cl.simulate_closed_loop(tr, None, 3)
    m = res.measurements
    scale = np.max(np.abs(m))
    assert np.max(np.abs(m[:28] - m[28:56])) <= 1e-8 * scale  # measured 3e-13
    assert np.max(np.abs(m[:28] - m[56:84])) <= 1e-8 * scale
    # and both equal the band-passed trimmed orbit computed directly: d_j = sum_tau g_tau ybar[5 (j - tau) + 35 b]
    g = el.sensor_filter().taps
    j = np.arange(28)
    direct = np.stack([sum(g[t] * base[(5 * (j - t) + 35 * b) % 140] for t in range(g.size)) for b in range(4)], axis=1)
    assert np.max(np.abs(m[:28] - direct)) <= 1e-8 * scale


def test_batched_runs_equal_single_runs(trims):
    """simulate_closed_loops marches several rotor copies in one batch: each copy is its single run, and a
    copy that diverges is stopped without disturbing the others."""
    rng = np.random.default_rng(4)
    F = rng.uniform(-1, 1, (28, 1, 6)) * 0.05
    make = lambda: [cl.StaticGainController(F), None, cl.StaticGainController(1e4 * F)]  # noqa: E731
    batch = cl.simulate_closed_loops(trims["design"], make(), 2, max_voltage=200.0)
    for got, ctrl in zip(batch, make()):
        want = cl.simulate_closed_loop(trims["design"], ctrl, 2, max_voltage=200.0)
        assert got.diverged_at == want.diverged_at
        for name in ("hub", "voltages", "measurements", "blade_outputs"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name))
    assert batch[0].diverged_at is None and batch[2].diverged_at is not None


def _fake_run(multiplier: float, revolutions: int, stopped=None):
    """A ClosedLoopResult whose voltages change from revolution to revolution by multiplier**r."""
    rng = np.random.default_rng(2)
    w = rng.standard_normal((28, 4))
    r = np.arange(revolutions)[:, None, None]
    v = 10.0 * w[None] + np.cumsum(multiplier**r * w[None], axis=0)  # changes grow/decay by multiplier
    V = np.repeat(v.reshape(-1, 4), 5, axis=0)
    n = V.shape[0]
    return cl.ClosedLoopResult(np.zeros(n), np.zeros((n, 3)), np.zeros((n, 4, 7)), V, np.zeros((n // 5, 4, 6)),
                               "design", stopped)


def test_assess_run_never_calls_a_short_or_growing_run_stable():
    assert dv.assess_run(_fake_run(0.9, 100), 100).verdict == "decaying"
    short = dv.assess_run(_fake_run(0.9, 12), 12)
    assert short.verdict == dv.NOT_TESTED == "not tested for 100 revolutions"
    assert abs(short.growth_per_rev - 0.9) < 0.01
    assert dv.assess_run(_fake_run(1.02, 12), 12).verdict == "unstable"
    grow = dv.assess_run(_fake_run(1.02, 100), 100)
    assert grow.verdict == "unstable" and abs(grow.growth_per_rev - 1.02) < 0.005
    assert dv.assess_run(_fake_run(0.5, 100, stopped=300), 100).verdict == "unstable"

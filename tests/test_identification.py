"""Periodic subspace identification (periodic/identification.py) and excitation helpers.

Expected values come from the true systems: periodic Markov parameters
C_{k+i} Phi(k+i, k+1) B_k and D_k, and Floquet multipliers from the explicitly formed
monodromy product (the systems are well conditioned).  The state basis of an identified
model is arbitrary, so only invariants are compared, plus one explicit check that the
basis is a periodic similarity transformation of the true one.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import linear_sum_assignment

from periodic.errors import InvalidArgumentError
from periodic.identification.excitation import HarmonicBandpass, filtered_noise, harmonic_coefficients, multisine
from periodic.identification.subspace import (
    identify,
    load_records,
    plot_singular_values,
    save_model,
    validate,
)
from periodic.systems import DiscretePeriodicSystem

N = 28


# ---------------------------------------------------------------------------------------
# Reference computations, independent of the code under test
# ---------------------------------------------------------------------------------------


def damped_system(rng, n, m=1, p=6, period=N, feedthrough=True):
    """Random stable periodic system with multipliers of comparable size (0.2..0.7).

    A_k = expm(skew + small random - 0.03 I): lightly damped rotations, like the modes of
    a rotor blade, so that every multiplier is well conditioned.
    """
    A = []
    for _ in range(period):
        G = rng.standard_normal((n, n))
        A.append(sla.expm(0.3 * (G - G.T) + 0.15 * rng.standard_normal((n, n)) / np.sqrt(n) - 0.03 * np.eye(n)))
    D = rng.standard_normal((period, p, m)) if feedthrough else None
    B, C = rng.standard_normal((period, n, m)), rng.standard_normal((period, p, n))
    return DiscretePeriodicSystem(np.array(A), B, C, D)


def simulate(system, u, phase=0):
    x = np.zeros(system.n_states)
    y = np.empty((u.shape[0], system.n_outputs))
    for t in range(u.shape[0]):
        k = (phase + t) % system.period
        y[t] = system.C[k] @ x + system.D[k] @ u[t]
        x = system.A[k] @ x + system.B[k] @ u[t]
    return y


def markov(system, lags):
    """h[k, 0] = D_k, h[k, i] = C_{k+i} A_{k+i-1} ... A_{k+1} B_k."""
    Nn = system.period
    out = []
    for k in range(Nn):
        row, X = [system.D[k]], system.B[k]
        for i in range(1, lags + 1):
            row.append(system.C[(k + i) % Nn] @ X)
            X = system.A[(k + i) % Nn] @ X
        out.append(row)
    return np.array(out)


def markov_error(true, model, lags=2 * N):
    h = markov(true, lags)
    return np.linalg.norm(markov(model, lags) - h) / np.linalg.norm(h)


def multipliers(system):
    P = np.eye(system.n_states)
    for a in system.A:
        P = a @ P
    return np.linalg.eigvals(P)


def multiplier_error(true, model):
    """Largest relative error after matching the multipliers one to one."""
    a, b = multipliers(true), multipliers(model)
    assert a.shape == b.shape
    rows, cols = linear_sum_assignment(np.abs(a[:, None] - b[None, :]))
    return float(np.max(np.abs(a[rows] - b[cols]) / np.abs(a[rows])))


# ---------------------------------------------------------------------------------------
# Noise-free data: exact recovery of the invariants
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("n", [6, 10, 14])
def test_noise_free_recovers_markov_parameters_and_multipliers(n):
    rng = np.random.default_rng(100 + n)
    true = damped_system(rng, n)
    u = rng.standard_normal((60 * N, 1))
    res = identify(u, simulate(true, u), N)
    assert res.order == n
    assert res.system.period == N and res.system.n_inputs == 1 and res.system.n_outputs == 6
    assert markov_error(true, res.system) <= 1e-8
    assert multiplier_error(true, res.system) <= 1e-8
    assert res.fit.error <= 1e-8
    assert len(res.singular_values) == N
    # The gap is the one the order was read from: the (n+1)-th value is rounding noise.
    assert all(s[n] <= 1e-10 * s[0] for s in res.singular_values)


def test_state_basis_is_one_periodic_similarity():
    """A_hat_k = T_{k+1} A_k T_k^{-1} with T_N = T_0: the model is usable for design."""
    rng = np.random.default_rng(7)
    true = damped_system(rng, 8)
    u = rng.standard_normal((50 * N, 1))
    model = identify(u, simulate(true, u), N, order=8).system

    def observability(system, k, depth=4):
        rows, X = [], np.eye(system.n_states)
        for i in range(depth):
            rows.append(system.C[(k + i) % N] @ X)
            X = system.A[(k + i) % N] @ X
        return np.vstack(rows)

    # x_hat_k = T_k x_k  <=>  O_hat_k T_k = O_k
    T = [np.linalg.lstsq(observability(model, k), observability(true, k), rcond=None)[0] for k in range(N)]
    for k in range(N):
        expected = T[(k + 1) % N] @ true.A[k] @ np.linalg.inv(T[k])
        assert np.allclose(model.A[k], expected, rtol=0, atol=1e-9)
        assert np.allclose(model.B[k], T[(k + 1) % N] @ true.B[k], rtol=0, atol=1e-9)


def test_two_inputs_several_records_with_phases_and_validation():
    rng = np.random.default_rng(3)
    true = damped_system(rng, 7, m=2, p=4)
    lengths, phases = (700, 560, 650), (0, 5, 17)
    us = [rng.standard_normal((L, 2)) for L in lengths]
    ys = [simulate(true, u, ph) for u, ph in zip(us, phases)]
    uv = rng.standard_normal((300, 2))
    yv = simulate(true, uv, 11)
    res = identify(us, ys, N, phase=list(phases), validation=(uv, yv, 11))
    assert res.order == 7
    assert markov_error(true, res.system) <= 1e-8
    assert res.fit.error <= 1e-8 and res.validation.error <= 1e-8
    assert res.fit.initial_states.shape == (3, 7)
    # validate() on the held-out record alone gives the same figure.
    assert validate(res.system, uv, yv, phase=11).error <= 1e-8
    # ... and a wrong phase is detected as a poor fit.
    assert validate(res.system, uv, yv, phase=12).error > 1e-2


def test_narrow_band_input_is_refined_to_full_accuracy(monkeypatch):
    """A 1/rev input makes the B_k regression ill conditioned (cond^2 * eps about 1e-6):
    the normal equations alone would lose digits; the refinement passes recover them."""
    import periodic.identification.subspace as identification

    passes = []
    original = identification._regression_rows

    def counted(*args):
        passes.append(1)
        return original(*args)

    monkeypatch.setattr(identification, "_regression_rows", counted)
    rng = np.random.default_rng(21)
    true = damped_system(rng, 6)
    u = filtered_noise(60 * N, N, 1.0, 1.0, rng=rng)
    res = identify(u, simulate(true, u), N)
    assert len(passes) > 1
    assert res.order == 6
    assert markov_error(true, res.system) <= 1e-8
    assert multiplier_error(true, res.system) <= 1e-8


def test_feedthrough_forced_to_zero():
    rng = np.random.default_rng(11)
    true = damped_system(rng, 6, feedthrough=False)
    u = rng.standard_normal((40 * N, 1))
    res = identify(u, simulate(true, u), N, feedthrough=False)
    assert res.order == 6
    assert np.all(res.system.D == 0)
    assert markov_error(true, res.system) <= 1e-8


# ---------------------------------------------------------------------------------------
# Output noise: consistency and order selection
# ---------------------------------------------------------------------------------------


def test_error_decreases_with_record_length_and_order_is_found():
    """White output noise of 5 % of the output RMS (equal on all channels)."""
    rng = np.random.default_rng(1)
    true = damped_system(rng, 6)
    errors = []
    for periods in (32, 128, 512):
        u = rng.standard_normal((periods * N, 1))
        y = simulate(true, u)
        y = y + 0.05 * np.sqrt(np.mean(y**2)) * rng.standard_normal(y.shape)
        res = identify(u, y, N)
        assert res.order == 6, periods
        errors.append((markov_error(true, res.system), multiplier_error(true, res.system)))
    markov_errs, mult_errs = np.array(errors).T
    assert np.all(np.diff(markov_errs) < 0) and np.all(np.diff(mult_errs) < 0)
    # about 1/sqrt(length): 16 x the data, at least 2.5 x smaller errors
    assert markov_errs[-1] < markov_errs[0] / 2.5 and mult_errs[-1] < mult_errs[0] / 2.5
    assert markov_errs[-1] < 0.02


# ---------------------------------------------------------------------------------------
# Decimation of a continuous periodic system (140 -> 28 samples per period)
# ---------------------------------------------------------------------------------------


def _zoh(a, b, h):
    n, m = b.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = a, b
    E = sla.expm(M * h)
    return E[:n, :n], E[:n, n:]


def switching_rotor(rng, fast=140, q=5, p=6):
    """Three periodic modes (1.6, 2.7, 4.3 /rev) whose matrices are constant on each of
    ``fast`` intervals of the period T = 1, so that the exact ZOH discretization is a
    product of matrix exponentials of [[A, B], [0, 0]].

    Returns the fast-rate system and the ZOH system at fast/q samples per period.
    """
    w = 2 * np.pi * np.array([1.6, 2.7, 4.3])
    zeta = np.array([0.06, 0.05, 0.08])
    shapes, b = rng.standard_normal((p, 3)), rng.standard_normal(3)
    Ad, Bd, C = [], [], []
    for j in range(fast):
        t = (j + 0.5) / fast
        K = np.diag(w**2 * (1 + 0.25 * np.cos(2 * np.pi * t) + 0.1 * np.sin(4 * np.pi * t)))
        A = np.block([[np.zeros((3, 3)), np.eye(3)], [-K, -np.diag(2 * zeta * w)]])
        B = np.concatenate([np.zeros(3), b * (1 + 0.3 * np.sin(2 * np.pi * t))])[:, None]
        a, bd = _zoh(A, B, 1.0 / fast)
        Ad.append(a)
        Bd.append(bd)
        C.append(np.hstack([shapes * (1 + 0.2 * np.cos(2 * np.pi * t)), 0.1 * shapes]))
    fast_sys = DiscretePeriodicSystem(np.array(Ad), np.array(Bd), np.array(C))
    As, Bs = [], []
    for k in range(fast // q):
        P, Bk = np.eye(6), np.zeros((6, 1))
        for j in range(k * q, (k + 1) * q):
            P, Bk = Ad[j] @ P, Ad[j] @ Bk + Bd[j]
        As.append(P)
        Bs.append(Bk)
    return fast_sys, DiscretePeriodicSystem(np.array(As), np.array(Bs), np.array(C)[::q])


def test_decimated_continuous_system_matches_zoh_multipliers():
    """Smooth 6/rev excitation simulated at 140/rev, plus a 33/rev output disturbance
    (it would alias to 5/rev); decimated by 5 with the anti-alias filter.

    Tolerance 1e-3 relative on the multipliers (measured 8e-5): the model-rate input
    u_k does not describe the input between samples exactly, which perturbs the states.
    """
    rng = np.random.default_rng(5)
    fast_sys, slow_sys = switching_rotor(rng)
    u = filtered_noise(80 * 140, 140, 40.0, 6.0, rng=rng)
    y = simulate(fast_sys, u)
    t = np.arange(y.shape[0])[:, None]
    y = y + 0.3 * np.sqrt(np.mean(y**2)) * np.cos(2 * np.pi * 33 * t / 140 + rng.uniform(0, 2 * np.pi, 6))
    res = identify(u, y, 140, decimate=5)
    assert res.system.period == N and res.decimate == 5
    assert res.order == 6
    assert multiplier_error(slow_sys, res.system) <= 1e-3
    # Without the filter the aliased tone looks like an extra (periodic) state.
    assert identify(u, y, 140, decimate=5, antialias=False).order != 6


def test_decimation_of_a_staircase_input_is_exact():
    """An input held over each model step makes plain subsampling the exact ZOH model."""
    rng = np.random.default_rng(6)
    fast_sys, slow_sys = switching_rotor(rng)
    u = np.repeat(filtered_noise(40 * N, N, 40.0, 6.0, rng=rng), 5, axis=0)
    res = identify(u[3:], simulate(fast_sys, u)[3:], 140, decimate=5, antialias=False, feedthrough=False, phase=3)
    assert res.order == 6
    assert multiplier_error(slow_sys, res.system) <= 1e-8
    assert markov_error(slow_sys, res.system) <= 1e-8


# ---------------------------------------------------------------------------------------
# Bad data
# ---------------------------------------------------------------------------------------


def _data(rng, samples=20 * N):
    true = damped_system(rng, 4, p=3)
    u = rng.standard_normal((samples, 1))
    return u, simulate(true, u)


@pytest.mark.parametrize(
    "argument, make",
    [
        ("u", lambda u, y: dict(u=np.where(np.arange(len(u))[:, None] == 9, np.nan, u), y=y)),
        ("y", lambda u, y: dict(u=u, y=np.where(np.arange(len(y))[:, None] == 40, np.inf, y))),
        ("u", lambda u, y: dict(u=u[:60], y=y[:60])),  # fewer samples than any Hankel depth needs
        ("horizon", lambda u, y: dict(u=u, y=y, horizon=19)),
        ("decimate", lambda u, y: dict(u=u, y=y, decimate=3)),  # 3 does not divide 28
        ("phase", lambda u, y: dict(u=u, y=y, phase=28)),
        ("period", lambda u, y: dict(u=u, y=y, period=0)),
        ("y", lambda u, y: dict(u=u, y=y[:-1])),
        ("u", lambda u, y: dict(u=[u, np.hstack([u, u])], y=[y, y])),
        ("y", lambda u, y: dict(u=[u, u], y=[y, y[:, :2]])),
        ("y", lambda u, y: dict(u=[u, u], y=[y])),
        ("u", lambda u, y: dict(u=np.tile(u[:N], (20, 1)), y=y)),  # repeats every period
        ("u", lambda u, y: dict(u=u, y=y, order=30)),
        ("order", lambda u, y: dict(u=u, y=y, order=0)),
        ("validation", lambda u, y: dict(u=u, y=y, validation=(u, y[:, :1]))),
        ("validation", lambda u, y: dict(u=u, y=y, validation=(u, y, 30))),
        ("y", lambda u, y: dict(u=u, y=np.zeros_like(y))),
    ],
)
def test_bad_data_names_the_argument(argument, make):
    u, y = _data(np.random.default_rng(0))
    kwargs = dict(period=N)
    kwargs.update(make(u, y))
    with pytest.raises(InvalidArgumentError) as err:
        identify(kwargs.pop("u"), kwargs.pop("y"), kwargs.pop("period"), **kwargs)
    assert err.value.argument == argument


# ---------------------------------------------------------------------------------------
# Files, JSON summary, plot
# ---------------------------------------------------------------------------------------


def test_records_model_files_and_json_summary(tmp_path):
    rng = np.random.default_rng(2)
    true = damped_system(rng, 5, p=3)
    u0, u1 = rng.standard_normal((500, 1)), rng.standard_normal(400)
    np.savez(tmp_path / "two.npz", u0=u0, y0=simulate(true, u0), u1=u1, y1=simulate(true, u1[:, None], 9), phase1=9)
    u, y, phase = load_records(tmp_path / "two.npz")
    assert phase == [0, 9] and u[1].shape == (400,)
    res = identify(u, y, N, phase=phase)
    assert res.order == 5 and markov_error(true, res.system) <= 1e-8

    summary = json.loads(json.dumps(res.as_dict()))
    assert summary["order"] == 5 and summary["fit"] <= 1e-8
    assert len(summary["singular_values"]) == N and all(isinstance(s, list) for s in summary["singular_values"])
    assert summary["floquet"]["stable"] is True

    path = save_model(res.system, tmp_path / "model.npz")
    with np.load(path, allow_pickle=False) as f:
        assert sorted(f.files) == ["A", "B", "C", "D"]
        for key in "ABCD":
            assert np.array_equal(f[key], getattr(res.system, key))

    np.savez(tmp_path / "one.npz", u=u0, y=simulate(true, u0))
    one = load_records(tmp_path / "one.npz")
    assert len(one.u) == 1 and one.phase == [0]


@pytest.mark.parametrize(
    "content",
    [
        None,  # missing file
        dict(u=np.zeros((10, 1))),  # no y
        dict(u0=np.zeros(10), y0=np.zeros(10), u2=np.zeros(10), y2=np.zeros(10)),  # gap
        dict(u=np.zeros(10), y=np.zeros(10), extra=np.zeros(1)),
        dict(u=np.zeros((2, 3, 4)), y=np.zeros(10)),
        dict(u=np.array([{"a": 1}], dtype=object), y=np.zeros(1)),
    ],
)
def test_load_records_errors(tmp_path, content):
    path = tmp_path / "bad.npz"
    if content is not None:
        np.savez(path, **content)
    with pytest.raises(InvalidArgumentError) as err:
        load_records(path)
    assert err.value.argument == "path"


def test_plot_singular_values_writes_png(tmp_path):
    rng = np.random.default_rng(4)
    u, y = _data(rng, 30 * N)
    res = identify(u, y, N)
    out = plot_singular_values(res, tmp_path / "sv.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    plot_singular_values(res, tmp_path / "all.png", steps=None)
    with pytest.raises(InvalidArgumentError):
        plot_singular_values(res, tmp_path / "x.png", steps=[N])


# ---------------------------------------------------------------------------------------
# Excitation and harmonic filters
# ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("make", [multisine, filtered_noise])
def test_excitation_band_limit_and_peak(make):
    samples, periods = 50 * N, 50
    u = make(samples, N, 40.0, 6.0, channels=2, rng=1)
    assert u.shape == (samples, 2)
    assert np.allclose(np.max(np.abs(u), axis=0), 40.0)
    spectrum = np.abs(np.fft.rfft(u, axis=0))
    per_rev = np.arange(spectrum.shape[0]) / periods
    assert np.max(spectrum[per_rev > 6]) <= 1e-10 * np.max(spectrum)
    assert np.min(spectrum[(per_rev > 0) & (per_rev <= 6)]) > 0 if make is multisine else True
    # Not periodic with the rotor: the periods differ from each other.
    assert np.linalg.norm(u[:N] - u[N : 2 * N]) > 1.0
    assert not np.allclose(u[:, 0], u[:, 1])
    assert np.array_equal(make(samples, N, 40.0, 6.0, rng=1), make(samples, N, 40.0, 6.0, rng=1))


def test_excitation_bad_arguments():
    with pytest.raises(InvalidArgumentError) as err:
        multisine(N, N, 1.0, 0.5)  # no frequency line at or below 0.5/rev in one period
    assert err.value.argument == "cutoff"
    with pytest.raises(InvalidArgumentError) as err:
        filtered_noise(100, N, -1.0, 6.0)
    assert err.value.argument == "amplitude"


@pytest.mark.parametrize("causal, periods", [(False, 1), (False, 3), (True, 2)])
def test_harmonic_bandpass(causal, periods):
    f = HarmonicBandpass(N, (3, 4), periods=periods, causal=causal)
    # Exactly 1 at the selected harmonics, exactly 0 at every other harmonic.
    H = f.response(np.arange(N // 2 + 1))
    expected = np.zeros(N // 2 + 1)
    expected[[3, 4]] = 1.0
    assert np.allclose(H, expected, atol=1e-12)
    t = np.arange(12 * N)
    keep = np.cos(2 * np.pi * 3 * t / N + 0.3) + 0.4 * np.sin(2 * np.pi * 4 * t / N)
    y = keep + 2.0 + np.cos(2 * np.pi * 5 * t / N) + 0.7 * np.cos(2 * np.pi * 9 * t / N - 1.0)
    out = f.apply(np.column_stack([y, 2 * y]))
    valid = f.valid(t.size)
    assert valid.start == f.transient[0] and valid.stop == t.size - f.transient[1]
    assert np.allclose(out[valid, 0], keep[valid], atol=1e-12)
    assert np.allclose(out[valid, 1], 2 * keep[valid], atol=1e-12)
    # Off-harmonic content inside a lobe: gain and phase as given by response().
    fr = 3.3
    z = f.apply(np.cos(2 * np.pi * fr * t / N))
    h = f.response(fr)
    assert np.allclose(z[valid], np.abs(h) * np.cos(2 * np.pi * fr * t[valid] / N + np.angle(h)), atol=1e-12)
    if not causal:
        assert np.allclose(f.response([3.3, 5.7]).imag, 0.0, atol=1e-12)  # zero phase


def test_harmonic_bandpass_and_coefficients_bad_arguments():
    for harmonics in [(), (3.5,), (-1,), (15,)]:
        with pytest.raises(InvalidArgumentError) as err:
            HarmonicBandpass(N, harmonics)
        assert err.value.argument == "harmonics"
    with pytest.raises(InvalidArgumentError) as err:
        HarmonicBandpass(27, (3,), periods=1)  # a centered window needs an even span
    assert err.value.argument == "periods"


def test_harmonic_coefficients_whole_record():
    t = np.arange(5 * N + 11)  # not whole periods: least squares, still exact
    y = 1.5 + 2.0 * np.cos(2 * np.pi * 4 * (t + 6) / N + 0.5) + np.sin(2 * np.pi * 3 * (t + 6) / N)
    c = harmonic_coefficients(y, N, (0, 3, 4), phase=6)
    assert np.allclose(c[:, 0], [1.5, np.exp(-0.5j * np.pi), 2.0 * np.exp(0.5j)], atol=1e-12)

"""Lemma 7 trajectory bound, its decrease condition, white-noise responses, ``pstudio bound``.

References: the Lyapunov matrix ODE X' = AX + XA', X(t0) = I integrated directly by
scipy ``solve_ivp`` (DOP853, rtol = atol = 1e-10) -- not through transition matrices;
closed forms for LTI systems (rho_bar(t) = ||e^{At}||, stationary variances of a damped
oscillator under white noise).
"""

import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from periodic import ContinuousPeriodicSystem
from plants import mathieu, rotor_blade
from robustness.bound import DecreaseCondition, trajectory_bound, white_noise_responses
from robustness.controller import StateFeedbackGain
from test_robustness_support import nominal_design, nominal_gain, pstudio, single_threaded_blas


def test_rho_bar_against_the_lyapunov_matrix_ode():
    closed = nominal_gain().closed_loop(rotor_blade.system())
    bound = trajectory_bound(closed, periods=2, samples=50, steps_per_period=10)
    n = closed.n_states

    def rhs(t, y):
        X = y.reshape(n, n)
        A = closed.A(t)
        return (A @ X + X @ A.T).ravel()

    with single_threaded_blas():
        sol = solve_ivp(rhs, (0.0, bound.t[-1]), np.eye(n).ravel(), method="DOP853", t_eval=bound.t, rtol=1e-10, atol=1e-10)
    ref = np.sqrt([np.linalg.eigvalsh(0.5 * (X + X.T))[-1] for X in sol.y.T.reshape(-1, n, n)])
    np.testing.assert_allclose(bound.rho_bar, ref, rtol=1e-7)
    assert bound.max_ratio <= 1.0
    assert bound.norms.shape == (50, bound.t.size)
    assert np.all(bound.norms <= bound.rho_bar * (1 + 1e-12))


def test_lti_bound_decrease_and_failure_by_transient_growth():
    # normal LTI: rho_bar = e^{-t}, decreases over every period
    stable = ContinuousPeriodicSystem(-np.eye(2), period=1.0)
    b = trajectory_bound(stable, periods=3, samples=5, rho0=2.0, steps_per_period=10)
    np.testing.assert_allclose(b.rho_bar, 2.0 * np.exp(-b.t), rtol=1e-12)
    assert b.decrease.holds.all() and b.decrease.holds_from == 0.0
    # non-normal but asymptotically stable: ||e^{AT}|| > 1, so the "only if" of Lemma 7 fails at t1 = 0
    A = np.array([[-1.0, 20.0], [0.0, -1.0]])
    b = trajectory_bound(ContinuousPeriodicSystem(A, period=0.5), periods=12, samples=5, steps_per_period=10)
    np.testing.assert_allclose(b.rho_bar[10], np.linalg.norm(expm(0.5 * A), 2), rtol=1e-12)
    assert not b.decrease.holds[0] and b.decrease.holds[-1]
    assert b.decrease.failing_intervals[0][0] == 0.0 and 0 < b.decrease.holds_from < b.t[-1]


def test_decrease_condition_summary():
    d = DecreaseCondition(np.arange(6.0), np.array([2.0, 0.5, 1.5, 1.2, 0.9, 0.8]), np.array([2.0, 0.5, 1.5, 1.2, 0.9, 0.8]) < 1)
    assert d.failing_intervals == [(0.0, 0.0), (2.0, 3.0)]
    assert d.holds_from == 4.0 and d.fraction == pytest.approx(0.5)


def test_bound_command_json(tmp_path, capsys):
    code = pstudio([
        "bound", "rotor-blade", "--design", str(nominal_design()), "--periods", "3", "--samples", "20",
        "--out", str(tmp_path), "--json",
    ])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    doc = json.loads(captured.out)
    assert len(doc["rho_bar"]["t"]) == len(doc["rho_bar"]["value"]) == 3 * 200 + 1
    assert doc["rho_bar"]["value"][0] == pytest.approx(1.0) and doc["max_ratio"] <= 1.0
    assert doc["closed_loop"]["spectral_radius"] == pytest.approx(0.7208341641, rel=1e-9)
    dec = doc["decrease_condition"]
    assert 0 < dec["fraction_holds"] < 1 and not dec["holds_for_all_t1"]  # see robustness.bound
    assert (tmp_path / "trajectory_bound.png").stat().st_size > 0


def test_white_noise_exact_sampling_on_a_damped_oscillator():
    r"""x'' + c x' + a x = w, E[w w'] = W delta: stationary var x = W/(2ca), var x' = W/(2c)."""
    a, c, W = 2.0, 0.5, 3.0
    plant = mathieu.system(a=a, q=0.0, damping=c)
    zero = StateFeedbackGain(np.zeros((4, 1, 2)), mathieu.PERIOD, "continuous")
    r = white_noise_responses(plant, zero, {"x": 0, "x'": 1}, periods=400, steps_per_period=8, intensity=W, seed=3)
    expected = np.sqrt([W / (2 * c * a), W / (2 * c)])
    np.testing.assert_allclose(r.rms_open_theory, expected, rtol=1e-9)
    np.testing.assert_allclose(r.rms_closed_theory, expected, rtol=1e-9)
    # K = 0: one noise realization drives both loops (up to the square root of a singular
    # covariance, whose zero eigenvalues carry rounding of order sqrt(eps))
    np.testing.assert_allclose(r.open_loop, r.closed_loop, rtol=0, atol=1e-6 * np.abs(r.open_loop).max())
    np.testing.assert_allclose(r.rms_open, expected, rtol=0.15)  # sample RMS, 200 periods


def test_rotor_white_noise_closed_loop_attenuates():
    gain = nominal_gain()
    r = white_noise_responses(rotor_blade.system(), gain, {"hub x": 0, "blade 1 tip": 2}, periods=10, steps_per_period=50)
    assert r.open_loop.shape == r.closed_loop.shape == (500, 2)
    assert np.all(r.open_loop[0] == 0) and np.all(r.rms_closed_theory < 0.5 * r.rms_open_theory)

"""H-infinity norms of periodic systems (periodic.analysis.hinf).

Every reference value comes from a closed form or from an independent method, named in
each test's docstring:

* "LTI sweep": a dense frequency sweep of the LTI transfer function
  C (zI - A)^-1 B + D (or C (jwI - A)^-1 B + D) followed by bounded scalar maximization
  (scipy.optimize.minimize_scalar) around the largest grid values;
* "lifted sweep": the same on the lifted system of periodic.transforms.lifting.lift
  (products of the A_k, a dense n x n solve per frequency), which shares no code with the
  level-set / cyclic-LU / Riccati path under test;
* literature values and analytic properties (invariance of the l2 gain under a periodic
  change of coordinates and under embedding an LTI system with any period).

All random data come from np.random.default_rng with fixed integers.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from periodic import ContinuousPeriodicSystem, DiscretePeriodicSystem, InvalidArgumentError
from periodic.analysis import hinf
from periodic.analysis.hinf import (
    HinfNorm,
    check_bounded_real,
    continuous_hinf_norm,
    discrete_hinf_norm,
    hamiltonian_level_test,
    hinf_norm,
    level_pencil_chain,
    lifted_frequency_response,
    peak_gain,
)
from periodic.errors import UnstableSystemError
from periodic.transforms.lifting import lift

from conftest import rotating_lti

WIDTH = 1e-8  # required relative width of every proved bracket


# -- independent references ----------------------------------------------------------------


def _sweep_max(sigma, lo, hi, points):
    """Dense grid on [lo, hi], then bounded maximization around the 6 best grid points."""
    grid = np.linspace(lo, hi, points)
    values = np.array([sigma(w) for w in grid])
    best, arg = float(values.max()), float(grid[int(values.argmax())])
    for i in np.argsort(-values)[:6]:
        a, b = grid[max(i - 1, 0)], grid[min(i + 1, points - 1)]
        res = minimize_scalar(lambda w: -sigma(w), bounds=(a, b), method="bounded", options={"xatol": 1e-14})
        if -res.fun > best:
            best, arg = float(-res.fun), float(res.x)
    return best, arg


def _lti_discrete_norm(A, B, C, D, points=20001):
    n = A.shape[0]

    def sigma(w):
        G = C @ np.linalg.solve(np.exp(1j * w) * np.eye(n) - A, B) + D
        return np.linalg.svd(G, compute_uv=False)[0]

    return _sweep_max(sigma, 0.0, math.pi, points)


def _lifted_norm(system, points=4001):
    L = lift(system)
    Phi, Bl, Cl, Dl = (np.asarray(M) for M in (L.A, L.B, L.C, L.D))
    return _lti_discrete_norm(Phi, Bl, Cl, Dl, points)


def _lti_continuous_norm(A, B, C, D):
    n = A.shape[0]

    def sigma(w):
        G = C @ np.linalg.solve(1j * w * np.eye(n) - A, B) + D
        return np.linalg.svd(G, compute_uv=False)[0]

    grid = np.concatenate([[0.0], np.logspace(-3, 3, 6000)])
    values = np.array([sigma(w) for w in grid])
    best = float(values.max())
    for i in np.argsort(-values)[:6]:
        a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
        res = minimize_scalar(lambda w: -sigma(w), bounds=(a, b), method="bounded", options={"xatol": 1e-13})
        best = max(best, float(-res.fun))
    return best


def _random_plant(rng, N, n, m, p, radius=0.95, feedthrough=True):
    A = rng.standard_normal((N, n, n))
    A = radius * A / np.linalg.norm(A, 2, axis=(1, 2))[:, None, None]
    B = rng.standard_normal((N, n, m))
    C = rng.standard_normal((N, p, n))
    D = rng.standard_normal((N, p, m)) if feedthrough else None
    return DiscretePeriodicSystem(A, B, C, D)


def _stable_lti(rng, n, m, p, radius=0.9):
    A = rng.standard_normal((n, n))
    A *= radius / max(abs(np.linalg.eigvals(A)))
    return A, rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))


def _assert_bracket(result: HinfNorm, reference: float, slack: float = 1e-11):
    assert result.lower <= reference * (1 + slack)
    assert reference <= result.upper * (1 + slack)
    assert result.relative_width < WIDTH
    assert result.lower <= result.norm <= result.upper


def _embed(A, B, C, D, N):
    stack = lambda M: np.broadcast_to(M, (N,) + M.shape)  # noqa: E731
    return DiscretePeriodicSystem(stack(A), stack(B), stack(C), stack(D))


def _independent_certificate_check(system, result):
    """Recompute R_k and E_k of the returned X with plain numpy (no code of the module)."""
    A, B, C, D = (np.asarray(M) for M in (system.A, system.B, system.C, system.D))
    X = np.asarray(result.certificate.X)
    g = result.upper
    N = A.shape[0]
    for k in range(N):
        Xn = X[(k + 1) % N]
        R = g**2 * np.eye(B.shape[2]) - D[k].T @ D[k] - B[k].T @ Xn @ B[k]
        L = B[k].T @ Xn @ A[k] + D[k].T @ C[k]
        E = X[k] - A[k].T @ Xn @ A[k] - C[k].T @ C[k] - L.T @ np.linalg.solve(R, L)
        assert np.linalg.eigvalsh(0.5 * (R + R.T))[0] > 0
        assert np.linalg.eigvalsh(0.5 * (E + E.T))[0] > -1e-12 * np.linalg.norm(X[k])
        assert np.allclose(X[k], X[k].T, atol=1e-12 * np.linalg.norm(X[k]))


# -- discrete ------------------------------------------------------------------------------


def test_lti_embedding_equals_lti_norm():
    """An LTI system embedded with period N keeps its H-inf norm; reference: LTI sweep."""
    rng = np.random.default_rng(101)
    A, B, C, D = _stable_lti(rng, 4, 2, 2)
    expected, _ = _lti_discrete_norm(A, B, C, D)
    for N in (1, 7):
        result = discrete_hinf_norm(_embed(A, B, C, D, N))
        _assert_bracket(result, expected)
        assert result.norm == pytest.approx(expected, rel=1e-10)


def test_periodic_change_of_coordinates_keeps_norm():
    """x_k = T_k z_k (T_N = T_0) changes the matrices, not the input-output map; reference: LTI sweep."""
    rng = np.random.default_rng(102)
    n, N = 5, 9
    A0, B0, C0, D0 = _stable_lti(rng, n, 2, 3)
    T = np.eye(n) + 0.4 * rng.standard_normal((N, n, n))
    Ti = np.linalg.inv(T)
    nxt = (np.arange(N) + 1) % N
    system = DiscretePeriodicSystem(Ti[nxt] @ A0 @ T, Ti[nxt] @ B0, C0 @ T, np.broadcast_to(D0, (N, 3, 2)))
    expected, _ = _lti_discrete_norm(A0, B0, C0, D0)
    result = discrete_hinf_norm(system)
    _assert_bracket(result, expected)
    assert result.norm == pytest.approx(expected, rel=1e-10)
    _independent_certificate_check(system, result)


@pytest.mark.parametrize(
    "N, n, m, p, feedthrough, key",
    [(1, 3, 1, 1, True, 1), (4, 5, 2, 3, True, 2), (12, 8, 1, 2, False, 3), (20, 10, 3, 1, True, 4), (28, 12, 2, 2, True, 5)],
)
def test_random_plants_match_lifted_sweep(N, n, m, p, feedthrough, key):
    """Random stable periodic plants; reference: lifted sweep (4001 points plus refinement)."""
    system = _random_plant(np.random.default_rng(200 + key), N, n, m, p, feedthrough=feedthrough)
    expected, _ = _lifted_norm(system)
    result = discrete_hinf_norm(system)
    assert result.norm == pytest.approx(expected, rel=1e-9)
    _assert_bracket(result, expected, slack=1e-9)
    assert result.certificate.checks["inequality_margin"] > 1
    _independent_certificate_check(system, result)


def test_lightly_damped_peak_that_a_coarse_grid_misses():
    """Multipliers 6e-4 from the unit circle; reference: LTI sweep (20001 points) of the
    LTI system the periodic one is a coordinate change of.  A 64-point grid is far below."""
    rng = np.random.default_rng(103)
    N, r, phi = 6, 1 - 1e-4, 0.7
    A0 = np.zeros((4, 4))
    A0[:2, :2] = r * np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
    A0[2:, 2:] = [[0.5, 0.2], [-0.1, 0.3]]
    A0[:2, 2:] = 0.3 * rng.standard_normal((2, 2))
    B0, C0, D0 = rng.standard_normal((4, 1)), rng.standard_normal((1, 4)), np.array([[0.3]])
    T = np.eye(4) + 0.3 * rng.standard_normal((N, 4, 4))
    Ti = np.linalg.inv(T)
    nxt = (np.arange(N) + 1) % N
    system = DiscretePeriodicSystem(Ti[nxt] @ A0 @ T, Ti[nxt] @ B0, C0 @ T, np.broadcast_to(D0, (N, 1, 1)))
    mult = np.abs(np.linalg.eigvals(np.linalg.matrix_power(A0, N)))
    assert 1 - mult.max() < 1e-3
    expected, w_peak = _lti_discrete_norm(A0, B0, C0, D0, points=20001)
    result = discrete_hinf_norm(system)
    _assert_bracket(result, expected, slack=1e-9)
    assert result.norm == pytest.approx(expected, rel=1e-9)
    # The lifted peak frequency is N times the LTI one, folded into [0, pi].
    folded = (N * w_peak) % (2 * math.pi)
    assert result.peak_frequency == pytest.approx(min(folded, 2 * math.pi - folded), abs=1e-6)
    _, coarse = peak_gain(system, np.linspace(0.0, math.pi, 64))
    assert coarse.max() < 0.5 * expected
    _independent_certificate_check(system, result)


def _sharp_peak_plant(N, n, m=2, p=3, seed=2844):
    """A lightly damped pair (0.998 exp(+-0.9i) per step) on a random part of radius 0.9,
    made genuinely periodic (small periodic perturbations, periodic coordinates): the
    multipliers span many orders of magnitude and the lifted peak is sharp."""
    rng = np.random.default_rng(seed)
    rest = rng.standard_normal((n - 2, n - 2))
    rest *= 0.9 / max(abs(np.linalg.eigvals(rest)))
    J = np.zeros((n, n))
    J[:2, :2] = 0.998 * np.array([[math.cos(0.9), -math.sin(0.9)], [math.sin(0.9), math.cos(0.9)]])
    J[2:, 2:] = rest
    V = np.eye(n) + 0.3 * rng.standard_normal((n, n)) / math.sqrt(n)
    A0 = V @ J @ np.linalg.inv(V)
    E = rng.standard_normal((N, n, n))
    E /= np.linalg.norm(E, 2, axis=(1, 2))[:, None, None]
    T = np.eye(n) + 0.2 * rng.standard_normal((N, n, n)) / math.sqrt(n)
    Ti = np.linalg.inv(T)
    nxt = (np.arange(N) + 1) % N
    A = Ti[nxt] @ (A0 + 0.01 * E) @ T
    return DiscretePeriodicSystem(A, Ti[nxt] @ rng.standard_normal((N, n, m)), rng.standard_normal((N, p, n)) @ T,
                                  0.1 * rng.standard_normal((N, p, m)))


def test_sharp_lifted_peak_is_not_stopped_short():
    """(N, n) = (28, 12), a sharp lifted peak: near it the two unit-circle eigenvalues of the
    level pencil coalesce and are computed only to about sqrt(eps kappa), so the midpoint rule
    alone stopped 6.6e-6 below the peak (bracket width 8e-6).  Reference: the lifted system's
    sigma_max by a dense sweep (4001 points) plus bounded maximization (independent of the
    level set and of the pencil)."""
    system = _sharp_peak_plant(28, 12)
    expected, _ = _lifted_norm(system, points=4001)
    result = discrete_hinf_norm(system)
    _assert_bracket(result, expected, slack=1e-10)
    assert result.norm == pytest.approx(expected, rel=1e-9)
    _independent_certificate_check(system, result)


def test_worst_case_input_attains_lower_bound():
    """The returned harmonic input reproduces the lower bound through lift (independent)."""
    system = _random_plant(np.random.default_rng(104), 6, 4, 2, 3)
    result = discrete_hinf_norm(system)
    L = lift(system)
    z = np.exp(1j * result.peak_frequency)
    G = np.asarray(L.C) @ np.linalg.solve(z * np.eye(4) - np.asarray(L.A), np.asarray(L.B)) + np.asarray(L.D)
    U = result.worst_case_input.U.reshape(-1)
    assert np.linalg.norm(U) == pytest.approx(1.0, rel=1e-12)
    assert np.linalg.norm(G @ U) == pytest.approx(result.lower, rel=1e-11)
    assert np.allclose(G @ U, result.worst_case_input.Y.reshape(-1), atol=1e-10 * result.lower)


def test_certificate_is_checked_and_fails_below_the_norm():
    """check_bounded_real accepts the returned X at the upper level and no X can certify a
    level below the attained gain (the Riccati candidate fails there)."""
    system = _random_plant(np.random.default_rng(105), 5, 3, 1, 2)
    result = discrete_hinf_norm(system)
    checks = check_bounded_real(system, result.upper, result.certificate.X)
    assert checks["holds"] and checks["min_eig_X"] >= 0
    assert not check_bounded_real(system, result.lower * (1 - 1e-6), result.certificate.X)["holds"]
    A, B, C, D = (np.asarray(M) for M in (system.A, system.B, system.C, system.D))
    assert hinf._discrete_certificate(A, B, C, D, result.lower * (1 - 1e-6), 0.5) is None


def test_lifted_frequency_response_matches_lift():
    """Banded block-cyclic solve against the lifted matrices (products) of lift()."""
    system = _random_plant(np.random.default_rng(106), 5, 4, 2, 3)
    theta = np.array([0.0, 0.4, 2.0, math.pi])
    G = lifted_frequency_response(system, theta)
    L = lift(system)
    for t, Gt in zip(theta, G):
        ref = np.asarray(L.C) @ np.linalg.solve(np.exp(1j * t) * np.eye(4) - np.asarray(L.A), np.asarray(L.B)) + np.asarray(L.D)
        assert np.allclose(Gt, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    w, sig = peak_gain(system, theta)
    assert np.allclose(sig, [np.linalg.svd(Gt, compute_uv=False)[0] for Gt in G], rtol=1e-13)


def test_plain_unit_circle_predicate_is_not_monotone_in_discrete_time():
    """G(z) = 0.1 + 1/z (closed form: |G| ranges over [0.9, 1.1]): at gamma = 0.5 < 1.1 the
    pencil has no unit-circle eigenvalue; the level-set method never tests such a level."""
    one = np.ones((1, 1, 1))
    system = DiscretePeriodicSystem(0 * one, one, one, 0.1 * one)
    logs = hinf._chain_log_eigenvalues(*level_pencil_chain(system.A, system.B, system.C, system.D, 0.5))
    assert np.min(np.abs(logs.real)) > 1.0
    result = discrete_hinf_norm(system)
    assert result.norm == pytest.approx(1.1, rel=1e-14)
    assert result.relative_width < WIDTH


def test_static_gain_and_no_path_through_the_state():
    """n = 0 or B = 0: the norm is max_k sigma_max(D_k) (closed form: block-diagonal D_L)."""
    N = 4
    D = np.arange(N * 6, dtype=float).reshape(N, 3, 2) / 7.0
    expected = max(np.linalg.norm(D[k], 2) for k in range(N))
    static = DiscretePeriodicSystem(np.zeros((N, 0, 0)), np.zeros((N, 0, 2)), np.zeros((N, 3, 0)), D)
    result = discrete_hinf_norm(static)
    assert result.lower == result.upper == pytest.approx(expected, rel=1e-14)
    no_input_path = DiscretePeriodicSystem(0.5 * np.ones((N, 2, 2)), np.zeros((N, 2, 2)), np.ones((N, 3, 2)), D)
    assert discrete_hinf_norm(no_input_path).norm == pytest.approx(expected, rel=1e-14)
    silent = DiscretePeriodicSystem(0.5 * np.ones((N, 2, 2)))  # no inputs
    assert discrete_hinf_norm(silent).norm == 0.0


def test_unstable_system_gives_inf_with_reason_or_raises():
    """Spectral radius 1.4 (closed form: 2 * 0.7): inf with a reason, or UnstableSystemError."""
    system = DiscretePeriodicSystem(np.array([[[2.0]], [[0.7]]]), np.ones((2, 1, 1)), np.ones((2, 1, 1)))
    result = discrete_hinf_norm(system)
    assert math.isinf(result.norm) and "1.4" in result.reason
    d = result.to_dict()
    assert d["norm"] is None and d["upper"] is None and "reason" in d
    with pytest.raises(UnstableSystemError):
        discrete_hinf_norm(system, unstable="raise")


def test_to_dict_has_the_design_contract_keys():
    """DESIGN.md `analyze --hinf`: norm, lower, upper (a proved bracket), peak_frequency."""
    result = hinf_norm(_random_plant(np.random.default_rng(107), 3, 2, 1, 1))
    d = result.to_dict()
    for key in ("norm", "lower", "upper", "peak_frequency"):
        assert isinstance(d[key], float)
    assert d["lower"] <= d["norm"] <= d["upper"] and 0.0 <= d["peak_frequency"] <= math.pi
    assert d["certificate"]["checks"]["inequality_margin"] > 1


def test_invalid_arguments_name_the_argument():
    """Argument validation (no reference value): typed errors name the argument."""
    system = _random_plant(np.random.default_rng(108), 2, 2, 1, 1)
    for kwargs, name in (({"rtol": 0.0}, "rtol"), ({"rtol": 0.5}, "rtol"), ({"unstable": "nan"}, "unstable"),
                         ({"max_iterations": 0}, "max_iterations"), ({"circle_tol": -1.0}, "circle_tol")):
        with pytest.raises(InvalidArgumentError) as info:
            discrete_hinf_norm(system, **kwargs)
        assert info.value.argument == name
    with pytest.raises(InvalidArgumentError) as info:
        discrete_hinf_norm("plant")
    assert info.value.argument == "system"
    with pytest.raises(InvalidArgumentError) as info:
        check_bounded_real(system, 1.0, np.zeros((3, 2, 2)))
    assert info.value.argument == "X"


# -- continuous ----------------------------------------------------------------------------


def _cantoni_sandberg():
    """Zhou & Hagiwara's A(t) (period pi) with B = [0; 1], C = [1 1], D = 1."""

    def A(t):
        t = np.asarray(t, dtype=float)
        s2, s4, c2 = np.sin(2 * t), np.sin(4 * t), np.cos(2 * t)
        out = np.empty(t.shape + (2, 2))
        out[..., 0, 0], out[..., 0, 1] = -1 - s2**2, 2 - 0.5 * s4
        out[..., 1, 0], out[..., 1, 1] = -2 - 0.5 * s4, -1 - c2**2
        return out

    return ContinuousPeriodicSystem(A, np.array([[0.0], [1.0]]), np.array([[1.0, 1.0]]), np.array([[1.0]]), period=math.pi)


@pytest.mark.parametrize("feedthrough", [False, True])
def test_continuous_lti_equals_lti_norm(feedthrough):
    """A constant system with an arbitrary period; reference: LTI sweep of C(jwI-A)^-1B+D."""
    A = np.array([[-0.2, 2.0, 0.0], [-2.0, -0.3, 0.5], [0.0, 0.0, -1.0]])
    B = np.array([[1.0, 0.0], [0.5, 1.0], [0.0, 1.0]])
    C = np.array([[1.0, -1.0, 0.5]])
    D = np.array([[0.5, -0.2]]) if feedthrough else np.zeros((1, 2))
    expected = _lti_continuous_norm(A, B, C, D)
    result = continuous_hinf_norm(ContinuousPeriodicSystem(A, B, C, D, period=2 * math.pi / 3))
    _assert_bracket(result, expected, slack=1e-10)
    assert result.worst_case_input.residual < 1e-10
    assert 0.0 <= result.peak_frequency <= 1.5 + 1e-12


def test_continuous_rotating_coordinates_keep_the_lti_norm():
    """x = P(t) eta with orthogonal T-periodic P (conftest.rotating_lti): the same
    input-output map as the LTI system; reference: LTI sweep."""
    A0 = np.array([[-0.5, 1.0, 0.0, 0.0], [-1.0, -0.5, 0.3, 0.0], [0.0, 0.0, -1.0, 2.0], [0.0, 0.0, -2.0, -0.1]])
    B0 = np.array([[1.0], [0.0], [0.3], [1.0]])
    C0 = np.array([[1.0, 0.5, 0.0, 1.0]])
    expected = _lti_continuous_norm(A0, B0, C0, np.zeros((1, 1)))
    result = continuous_hinf_norm(rotating_lti(A0, B0, C0, period=2.0))
    _assert_bracket(result, expected, slack=1e-10)
    assert result.certificate.checks["escape_margin"] > 1
    assert result.certificate.checks["min_eig_X"] >= 0


def test_cantoni_sandberg_literature_value():
    """D = 1, genuinely periodic A(t); reference: the value 1.7639 of Cantoni & Sandberg
    (Automatica 2009), as recorded in PeriodicSystems.jl's tests."""
    result = continuous_hinf_norm(_cantoni_sandberg())
    assert abs(result.norm - 1.7639) < 1e-3
    assert result.relative_width < WIDTH
    assert result.worst_case_input is not None and result.worst_case_input.residual < 1e-10


def test_level_test_is_monotone_where_the_plain_predicate_is_not():
    """On a grid of gamma, the Riccati-existence test switches once, at the bracket of
    continuous_hinf_norm (an independent bisection would be meaningless otherwise); the plain
    "unit-circle eigenvalue" predicate is False on a gap below gamma* (Cantoni-Sandberg)."""
    system = _cantoni_sandberg()
    result = continuous_hinf_norm(system)
    grid = np.concatenate([np.linspace(1.05, 1.74, 12), [1.45, 1.5], np.linspace(1.77, 2.5, 6)])
    grid.sort()
    tests = [hamiltonian_level_test(system, g) for g in grid]
    certified = np.array([t.certified for t in tests])
    assert np.all(certified == (grid > result.upper))  # monotone, switching inside the bracket
    plain_gap = [t.gamma for t in tests if not t.unit_circle and t.gamma < result.lower]
    assert plain_gap, "expected levels below the norm without unit-circle eigenvalues"
    assert {1.45, 1.5} <= set(plain_gap)
    # Monotonicity near the norm as well (gamma* -+ 1e-6 relative).
    assert not hamiltonian_level_test(system, result.lower * (1 - 1e-6)).certified
    assert hamiltonian_level_test(system, result.upper * (1 + 1e-6)).certified


def test_continuous_peak_gain_of_an_lti_system():
    """harmonics = 0 of an LTI system is sigma_max(G(jw)) (closed form of the HTF)."""
    A = np.array([[-0.2, 2.0], [-2.0, -0.3]])
    B = np.array([[1.0], [0.5]])
    C = np.array([[1.0, -1.0]])
    system = ContinuousPeriodicSystem(A, B, C, period=1.0)
    w, sig = peak_gain(system, np.array([0.0, 1.0, 2.0, 3.0]), harmonics=0)
    ref = [abs((C @ np.linalg.solve(1j * x * np.eye(2) - A, B))[0, 0]) for x in w]
    assert np.allclose(sig, ref, rtol=1e-12)


def test_continuous_peak_gain_lies_below_the_norm():
    """The compressed HTF of the rotating LTI system: max over the Bloch band is below the
    proved upper bound and close to it (the peak frequency is covered by 4 harmonics)."""
    A0 = np.array([[-0.3, 1.5], [-1.5, -0.3]])
    B0 = np.array([[1.0], [0.2]])
    C0 = np.array([[1.0, 0.0]])
    system = rotating_lti(A0, B0, C0, period=2.0, freqs=(1,))
    result = continuous_hinf_norm(system)
    _, sig = peak_gain(system, harmonics=4)
    assert sig.max() <= result.upper * (1 + 1e-9)
    assert sig.max() >= 0.99 * result.lower


def test_continuous_unstable_and_static_cases():
    """Unstable (closed form: exponent +0.1) gives inf with a reason; D-only gives sup ||D(t)||."""
    unstable = ContinuousPeriodicSystem(np.array([[0.1]]), np.ones((1, 1)), np.ones((1, 1)), period=1.0)
    result = continuous_hinf_norm(unstable)
    assert math.isinf(result.norm) and "spectral radius" in result.reason
    with pytest.raises(UnstableSystemError):
        continuous_hinf_norm(unstable, unstable="raise")

    def D(t):
        return (2.0 + np.cos(np.asarray(t, dtype=float)))[..., None, None]

    static = ContinuousPeriodicSystem(-np.eye(2), np.zeros((2, 1)), np.ones((1, 2)), D, period=2 * math.pi)
    assert continuous_hinf_norm(static).norm == pytest.approx(3.0, rel=1e-12)
    with pytest.raises(InvalidArgumentError) as info:
        continuous_hinf_norm(static, rtol=-1.0)
    assert info.value.argument == "rtol"


def test_plot_peak_gain_draws_the_curve_and_the_bracket():
    """Smoke test of the lazily imported matplotlib plot (Agg backend)."""
    import matplotlib

    matplotlib.use("Agg")
    system = _random_plant(np.random.default_rng(109), 3, 2, 1, 1)
    result = discrete_hinf_norm(system)
    ax = hinf.plot_peak_gain(system, np.linspace(0.0, math.pi, 33), norm=result)
    assert len(ax.lines) == 4  # curve, upper, lower, peak frequency
    assert max(ax.lines[0].get_ydata()) <= result.upper

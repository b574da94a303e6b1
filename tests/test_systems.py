"""Construction and validation of the system types (DESIGN.md contract)."""

import numpy as np
import pytest

from periodic import ContinuousPeriodicSystem, DiscretePeriodicSystem, InvalidArgumentError, MechanicalSystem


def test_discrete_defaults_and_partition(rng):
    A = rng.standard_normal((5, 3, 3))
    B = rng.standard_normal((5, 3, 3))
    C = rng.standard_normal((5, 4, 3))
    s = DiscretePeriodicSystem(A, B, C, ncon=1, nmeas=2)
    assert s.period == 5 and s.n_states == 3 and s.n_inputs == 3 and s.n_outputs == 4
    assert s.D.shape == (5, 4, 3) and not s.D.any()
    assert s.B1.shape == (5, 3, 2) and s.B2.shape == (5, 3, 1)
    assert s.C1.shape == (5, 2, 3) and s.C2.shape == (5, 2, 3)
    assert s.D12.shape == (5, 2, 1) and s.D21.shape == (5, 2, 2)
    full = DiscretePeriodicSystem(A)
    np.testing.assert_array_equal(full.C[2], np.eye(3))
    assert full.n_inputs == 0


def test_discrete_is_immutable(rng):
    A = rng.standard_normal((2, 2, 2))
    s = DiscretePeriodicSystem(A)
    A[0, 0, 0] = 99.0  # the caller's array is copied
    assert s.A[0, 0, 0] != 99.0
    with pytest.raises(ValueError):
        s.A[0, 0, 0] = 1.0
    with pytest.raises(AttributeError):
        s.A = A


def test_constant_matrices_broadcast_to_the_period(rng):
    s = DiscretePeriodicSystem(rng.standard_normal((4, 2, 2)), np.ones((2, 1)))
    assert s.B.shape == (4, 2, 1)


def test_shifted_moves_the_time_origin(rng):
    A = rng.standard_normal((4, 2, 2))
    s = DiscretePeriodicSystem(A).shifted(1)
    np.testing.assert_array_equal(s.A[0], A[1])
    np.testing.assert_array_equal(s.A[3], A[0])


@pytest.mark.parametrize(
    "kwargs, argument",
    [
        ({"A": np.zeros((3, 2, 3))}, "A"),  # non-square
        ({"A": np.zeros((3, 2))}, "A"),  # non-square constant
        ({"A": np.zeros((3, 2, 2)), "B": np.zeros((3, 3, 1))}, "B"),
        ({"A": np.zeros((3, 2, 2)), "B": np.zeros((4, 2, 1))}, "B"),  # period mismatch
        ({"A": np.zeros((3, 2, 2)), "C": np.zeros((3, 1, 3))}, "C"),
        ({"A": np.zeros((3, 2, 2)), "B": np.zeros((3, 2, 1)), "D": np.zeros((3, 2, 2))}, "D"),
        ({"A": np.full((3, 2, 2), np.nan)}, "A"),
        ({"A": np.full((3, 2, 2), np.inf)}, "A"),
        ({"A": np.zeros(4)}, "A"),
        ({"A": [[1, 2], [3]]}, "A"),  # ragged
        ({"A": np.zeros((3, 2, 2)), "B": np.zeros((3, 2, 1)), "ncon": 2}, "ncon"),
        ({"A": np.zeros((3, 2, 2)), "nmeas": 3}, "nmeas"),
    ],
)
def test_discrete_bad_input_names_the_argument(kwargs, argument):
    with pytest.raises(InvalidArgumentError) as info:
        DiscretePeriodicSystem(**kwargs)
    assert info.value.argument == argument
    assert isinstance(info.value, ValueError)


def test_continuous_callables_vectorized_and_scalar():
    calls = {"vector": 0}

    def A(t):
        t = np.asarray(t, dtype=float)
        calls["vector"] += t.ndim > 0
        return np.stack([np.stack([np.zeros_like(t), np.ones_like(t)], -1), np.stack([-2 - np.cos(t), -0.1 + 0 * t], -1)], -2)

    s = ContinuousPeriodicSystem(A, np.array([[0.0], [1.0]]), period=2 * np.pi)
    assert s.A(0.3).shape == (2, 2)
    assert s.A(np.linspace(0, 1, 7)).shape == (7, 2, 2)
    assert calls["vector"] > 0
    assert s.C(0.0).shape == (2, 2) and s.D(np.zeros(3)).shape == (3, 2, 1)


def test_continuous_scalar_only_callable_is_looped():
    def A(t):
        return np.array([[0.0, 1.0], [-1.0 - 0.1 * np.cos(float(t)), -0.2]])

    s = ContinuousPeriodicSystem(A, period=2 * np.pi)
    np.testing.assert_allclose(s.A(np.array([0.0, np.pi]))[1], A(np.pi))


@pytest.mark.parametrize(
    "kwargs, argument",
    [
        ({"A": lambda t: np.eye(2) * np.cos(t), "period": 1.0}, "A"),  # not periodic with T = 1
        ({"A": lambda t: np.zeros((2, 3)), "period": 1.0}, "A"),
        ({"A": lambda t: np.full((2, 2), np.nan), "period": 1.0}, "A"),
        ({"A": np.eye(2), "period": -1.0}, "period"),
        ({"A": np.eye(2), "period": "x"}, "period"),
        ({"A": np.eye(2), "B": np.ones((3, 1)), "period": 1.0}, "B"),
        ({"A": lambda t: 1 / 0, "period": 1.0}, "A"),
    ],
)
def test_continuous_bad_input_names_the_argument(kwargs, argument):
    with pytest.raises(InvalidArgumentError) as info:
        ContinuousPeriodicSystem(**kwargs)
    assert info.value.argument == argument


def test_mechanical_form_and_exact_scaling():
    M = lambda t: np.array([[2.0 + 0.5 * np.cos(t), 0.1], [0.1, 1.0]]) if np.ndim(t) == 0 else np.stack(
        [np.array([[2.0 + 0.5 * np.cos(ti), 0.1], [0.1, 1.0]]) for ti in np.ravel(t)]
    ).reshape(np.shape(t) + (2, 2))
    D = np.array([[0.3, 0.0], [0.0, 0.2]])
    S = np.array([[5.0, -1.0], [-1.0, 3.0]])
    mech = MechanicalSystem(M, D, S, period=2 * np.pi, Qu=np.array([[1.0], [0.0]]))
    for alpha, beta in [(1.0, 1.0), (0.5, 3.0)]:
        A = mech.to_state_space(alpha, beta).A(0.7)
        Mi = np.linalg.inv(alpha * M(0.7))
        np.testing.assert_allclose(A[:2, 2:], np.eye(2))
        np.testing.assert_allclose(A[2:, :2], -Mi @ S, rtol=1e-13)
        np.testing.assert_allclose(A[2:, 2:], -Mi @ (beta * D), rtol=1e-13)


def test_mechanical_singular_mass_is_rejected():
    with pytest.raises(InvalidArgumentError) as info:
        MechanicalSystem(np.array([[1.0, 1.0], [1.0, 1.0]]), np.eye(2), np.eye(2), period=1.0)
    assert info.value.argument == "M"


def test_mechanical_mass_singular_at_some_time_is_rejected():
    """M(t) = 1 + cos t vanishes at t = pi (a sample of the check grid)."""

    def M(t):
        t = np.asarray(t, dtype=float)
        return (1.0 + np.cos(t))[..., None, None] * np.ones((1, 1))

    with pytest.raises(InvalidArgumentError) as info:
        MechanicalSystem(M, np.eye(1), np.eye(1), period=2 * np.pi)
    assert info.value.argument == "M" and "singular" in str(info.value)


# -- breakpoints (switching times) ---------------------------------------------------------------


def _square_wave(T=2.0, s=0.5):
    def A(t):
        t = np.asarray(t, dtype=float)
        return np.where(np.mod(t, T) < s, -1.0, -2.0)[..., None, None] * np.ones((1, 1))

    return A


def test_breakpoints_are_validated_and_reduced():
    A = _square_wave()
    s = ContinuousPeriodicSystem(A, period=2.0, breakpoints=[1.5, 0.5, 0.5, 2.0])
    assert s.breakpoints == (0.0, 0.5, 1.5)  # sorted, unique, T reduced to 0
    assert ContinuousPeriodicSystem(A, period=2.0).breakpoints == ()
    assert "breakpoints=3" in repr(s)
    for bad, match in (([np.nan], "NaN"), ([2.5], "inside the period"), ([-0.1], "inside the period"), ("x", "numeric")):
        with pytest.raises(InvalidArgumentError, match=match) as info:
            ContinuousPeriodicSystem(A, period=2.0, breakpoints=bad)
        assert info.value.argument == "breakpoints"


def test_with_breakpoints_returns_a_copy_with_the_union():
    s = ContinuousPeriodicSystem(_square_wave(), np.ones((1, 2)), np.ones((2, 1)), period=2.0, ncon=1, breakpoints=[0.5])
    t = s.with_breakpoints([1.25, 0.5])
    assert t.breakpoints == (0.5, 1.25) and s.breakpoints == (0.5,)
    assert t.ncon == 1 and t.n_inputs == 2 and t.n_outputs == 2 and t.A is s.A  # same data, not re-wrapped
    with pytest.raises(InvalidArgumentError) as info:
        s.with_breakpoints([3.0])
    assert info.value.argument == "times"


def test_every_derived_continuous_system_keeps_the_breakpoints():
    from periodic.transforms.closed_loop import state_feedback_loop

    s = ContinuousPeriodicSystem(_square_wave(), np.ones((1, 2)), np.ones((2, 1)), np.array([[0.0, 0.0], [0.0, 1.0]]),
                                 period=2.0, ncon=1, breakpoints=[0.0, 0.5])
    assert s.performance_channel().breakpoints == (0.0, 0.5)
    assert state_feedback_loop(s, lambda t: -np.ones(np.shape(t) + (1, 1))).breakpoints == (0.0, 0.5)
    mech = MechanicalSystem(np.eye(1), np.eye(1), lambda t: np.where(np.mod(t, 2.0) < 0.5, 1.0, 3.0) * np.eye(1),
                            period=2.0, Qu=np.eye(1), breakpoints=[0.5])
    assert mech.to_state_space().breakpoints == (0.5,)
    assert mech.to_state_space(alpha=2.0, beta=0.5).breakpoints == (0.5,)

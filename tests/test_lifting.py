"""Lifted and cyclic LTI reformulations, python-control interop.

The lifted matrices are checked against the formulas written out by hand for N = 3; the
cyclic system against its block pattern and the Floquet multipliers; conversions by
round trips.  All random data are seeded.
"""

from __future__ import annotations

import control
import numpy as np
import pytest

from periodic import DiscretePeriodicSystem, InvalidArgumentError
from periodic.analysis.floquet import floquet
from periodic.transforms.lifting import cyclic_reformulation, from_statespace, frozen_statespace, lift


def _system(seed=0, N=3, n=3, m=2, p=2):
    rng = np.random.default_rng(seed)
    return DiscretePeriodicSystem(
        rng.standard_normal((N, n, n)),
        rng.standard_normal((N, n, m)),
        rng.standard_normal((N, p, n)),
        rng.standard_normal((N, p, m)),
    )


def test_lift_matches_hand_written_formulas_for_n3():
    s = _system()
    A, B, C, D = s.A, s.B, s.C, s.D
    Z = np.zeros((2, 2))
    L = lift(s)
    np.testing.assert_allclose(L.A, A[2] @ A[1] @ A[0], rtol=1e-14)
    np.testing.assert_allclose(L.B, np.hstack([A[2] @ A[1] @ B[0], A[2] @ B[1], B[2]]), rtol=1e-14)
    np.testing.assert_allclose(L.C, np.vstack([C[0], C[1] @ A[0], C[2] @ A[1] @ A[0]]), rtol=1e-14)
    Dbar = np.block(
        [
            [D[0], Z, Z],
            [C[1] @ B[0], D[1], Z],
            [C[2] @ A[1] @ B[0], C[2] @ B[1], D[2]],
        ]
    )
    np.testing.assert_allclose(L.D, Dbar, rtol=1e-14)
    assert L.dt is True


def test_lift_sampling_time_and_multipliers():
    s = _system(1, N=4)
    assert lift(s, dt=0.05).dt == pytest.approx(0.2)
    mu = np.sort_complex(np.linalg.eigvals(lift(s).A))
    np.testing.assert_allclose(mu, np.sort_complex(floquet(s).multipliers), rtol=1e-10)


def test_lift_of_lti_embedding_is_power():
    rng = np.random.default_rng(2)
    A = rng.standard_normal((3, 3))
    s = from_statespace(control.ss(A, np.ones((3, 1)), np.ones((1, 3)), 0, True), period=4)
    np.testing.assert_allclose(lift(s).A, np.linalg.matrix_power(A, 4), rtol=1e-13)


def test_cyclic_reformulation_pattern_and_poles():
    s = _system(3, N=4, n=2, m=1, p=3)
    N, n, m, p = 4, 2, 1, 3
    cyc = cyclic_reformulation(s, dt=0.1)
    assert cyc.A.shape == (N * n, N * n) and cyc.B.shape == (N * n, N * m)
    assert cyc.C.shape == (N * p, N * n) and cyc.D.shape == (N * p, N * m) and cyc.dt == 0.1
    blk = lambda M, i, j, r, c: M[i * r : (i + 1) * r, j * c : (j + 1) * c]  # noqa: E731
    for i in range(N):
        for j in range(N):
            on = i == (j + 1) % N
            np.testing.assert_array_equal(blk(cyc.A, i, j, n, n), s.A[j] if on else 0.0)
            np.testing.assert_array_equal(blk(cyc.B, i, j, n, m), s.B[j] if on else 0.0)
            np.testing.assert_array_equal(blk(cyc.C, i, j, p, n), s.C[j] if i == j else 0.0)
            np.testing.assert_array_equal(blk(cyc.D, i, j, p, m), s.D[j] if i == j else 0.0)
    # Poles of the cyclic system: the N-th roots of the multipliers (Bittanti & Colaneri 2000).
    poles_to_n = np.sort_complex(np.linalg.eigvals(cyc.A) ** N)
    expected = np.sort_complex(np.repeat(floquet(s).multipliers, N))
    np.testing.assert_allclose(poles_to_n, expected, rtol=1e-9, atol=1e-12)


def test_from_statespace_and_frozen_round_trip():
    rng = np.random.default_rng(4)
    A, B, C, D = (rng.standard_normal(sh) for sh in [(3, 3), (3, 2), (1, 3), (1, 2)])
    s = from_statespace(control.ss(A, B, C, D, 0.1), period=5, ncon=1)
    assert s.period == 5 and s.ncon == 1
    for k in (0, 3, 7, -1):
        f = frozen_statespace(s, k, dt=0.1)
        for X, Y in ((f.A, A), (f.B, B), (f.C, C), (f.D, D)):
            np.testing.assert_array_equal(X, Y)
        assert f.dt == 0.1
    per = _system(5, N=4)
    f = frozen_statespace(per, -3)  # -3 = 1 mod 4
    np.testing.assert_array_equal(f.A, per.A[1])
    np.testing.assert_array_equal(f.D, per.D[1])


@pytest.mark.parametrize(
    "call,name",
    [
        (lambda s: lift(s.A), "system"),
        (lambda s: lift(s, dt=-1.0), "dt"),
        (lambda s: lift(s, dt=False), "dt"),
        (lambda s: cyclic_reformulation("plant"), "system"),
        (lambda s: cyclic_reformulation(s, dt=np.nan), "dt"),
        (lambda s: frozen_statespace(s, 1.5), "k"),
        (lambda s: frozen_statespace(s, True), "k"),
        (lambda s: frozen_statespace(lift(s), 0), "system"),
        (lambda s: from_statespace(control.ss(-1.0, 1.0, 1.0, 0.0), period=2), "sys"),  # continuous
        (lambda s: from_statespace(control.tf([1.0], [1.0, 0.5], True)), "sys"),
        (lambda s: from_statespace(control.ss(0.5, 1.0, 1.0, 0.0, True), period=0), "period"),
        (lambda s: from_statespace(control.ss(0.5, 1.0, 1.0, 0.0, True), period=2.5), "period"),
    ],
)
def test_bad_arguments_are_named(call, name):
    with pytest.raises(InvalidArgumentError) as info:
        call(_system())
    assert info.value.argument == name

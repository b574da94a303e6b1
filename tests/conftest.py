"""Shared fixtures: seeded test systems with closed-form answers."""

from __future__ import annotations

import numpy as np
import pytest

from periodic import ContinuousPeriodicSystem


def rotating_lti(A0, B0, C0, period, freqs=(1, 2)):
    r"""An LTI system seen in periodically rotating coordinates.

    With :math:`x = P(t)\eta`, :math:`P(t) = e^{St}` block rotations whose angular rates are
    integer multiples of :math:`2\pi/T` (so :math:`P(T) = I`), the periodic system
    :math:`A(t) = S + P A_0 P^T`, :math:`B = P B_0`, :math:`C = C_0 P^T` has monodromy
    :math:`e^{A_0 T}` and the same H2 norm as :math:`(A_0, B_0, C_0)` -- closed forms.
    """
    n = A0.shape[0]
    w = 2 * np.pi / period
    S = np.zeros((n, n))
    rates = []
    for j, f in zip(range(0, n - 1, 2), freqs):
        S[j, j + 1], S[j + 1, j] = -f * w, f * w
        rates.append((j, f * w))

    def P(t):
        t = np.asarray(t, dtype=float)
        out = np.broadcast_to(np.eye(n), t.shape + (n, n)).copy()
        for j, r in rates:
            c, s = np.cos(r * t), np.sin(r * t)
            out[..., j, j], out[..., j, j + 1], out[..., j + 1, j], out[..., j + 1, j + 1] = c, -s, s, c
        return out

    def A(t):
        p = P(t)
        return S + p @ A0 @ np.swapaxes(p, -1, -2)

    def B(t):
        return P(t) @ B0

    def C(t):
        return C0 @ np.swapaxes(P(t), -1, -2)

    return ContinuousPeriodicSystem(A, B, C, period=period)


def assert_same_spectrum(actual, desired, rtol=1e-10, atol=0.0):
    """Compare two lists of eigenvalues as multisets (nearest-neighbour matching)."""
    actual = list(np.asarray(actual, dtype=complex))
    desired = np.asarray(desired, dtype=complex)
    assert len(actual) == len(desired)
    for d in desired:
        i = int(np.argmin([abs(a - d) for a in actual]))
        a = actual.pop(i)
        assert abs(a - d) <= atol + rtol * abs(d), f"eigenvalue {d} matched by {a}"


@pytest.fixture
def rng():
    return np.random.default_rng(20261212)

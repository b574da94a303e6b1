"""periodic.analysis.balancing: square-root balancing and balanced truncation of periodic systems.

References: the periodic H2 norm (periodic.analysis.h2) of the original system, and the defining
property of balanced coordinates (both gramians equal and diagonal), recomputed here
with the periodic Lyapunov solvers.
"""

import numpy as np
import pytest

from periodic import DiscretePeriodicSystem
from periodic.analysis.balancing import balanced_truncation
from periodic.equations.discrete_lyapunov import periodic_lyapunov_forward, periodic_lyapunov_reverse
from periodic.errors import InvalidArgumentError, NumericalError
from periodic.analysis.h2 import h2_norm


def stable_system(seed=0, N=3, n=5):
    rng = np.random.default_rng(seed)
    A = 0.45 * rng.standard_normal((N, n, n))
    return DiscretePeriodicSystem(A, rng.standard_normal((N, n, 2)), rng.standard_normal((N, 2, n)))


def test_full_order_is_balanced_and_keeps_the_h2_norm():
    G = stable_system()
    Gb, hsv = balanced_truncation(G, 5)
    assert float(h2_norm(Gb)) == pytest.approx(float(h2_norm(G)), rel=1e-9)
    S = periodic_lyapunov_forward(Gb.A, Gb.B @ np.swapaxes(Gb.B, 1, 2))
    P = periodic_lyapunov_reverse(Gb.A, np.swapaxes(Gb.C, 1, 2) @ Gb.C)
    for k in range(G.period):
        np.testing.assert_allclose(S[k], np.diag(hsv[k]), atol=1e-8 * hsv[k, 0])
        np.testing.assert_allclose(P[k], np.diag(hsv[k]), atol=1e-8 * hsv[k, 0])


def test_truncating_a_weak_mode_costs_little():
    G = stable_system(1)
    B = G.B.copy()
    C = G.C.copy()
    A = G.A.copy()
    A[:, -1, :] = 0.0
    A[:, :, -1] = 0.0
    A[:, -1, -1] = 0.5
    B[:, -1, :] = 1e-4  # a weakly excited, weakly seen state
    C[:, :, -1] = 1e-4
    G = DiscretePeriodicSystem(A, B, C)
    Gr, hsv = balanced_truncation(G, 4)
    assert Gr.n_states == 4
    assert abs(float(h2_norm(Gr)) - float(h2_norm(G))) < 1e-6 * float(h2_norm(G))


def test_order_checks():
    G = stable_system()
    with pytest.raises(InvalidArgumentError, match="order"):
        balanced_truncation(G, 6)
    # no input: every Hankel singular value is zero, T_k would divide by zero
    unreachable = DiscretePeriodicSystem(G.A, np.zeros_like(G.B), G.C)
    with pytest.raises(NumericalError, match="numerical order"):
        balanced_truncation(unreachable, 2)

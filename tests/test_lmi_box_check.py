"""lmi.design.box_check: a gain checked on a parameter grid.

The grid bookkeeping is checked against per-point evaluations and a hand-computed unstable
corner; the continuous (sampled) case against an independent ZOH discretization and a
monodromy product formed in the test.
"""

import numpy as np
import pytest

from lmi.design.box_check import check_box
from periodic import DiscretePeriodicSystem
from periodic.transforms.closed_loop import state_feedback_loop
from periodic.errors import InvalidArgumentError
from periodic.analysis.floquet import floquet
from periodic.analysis.h2 import h2_norm


def family(a: float = 1.0, b: float = 1.0) -> DiscretePeriodicSystem:
    """x+ = a x + b u + w, z = [x; u], period 2 (scalar)."""
    A = np.array([[[a]], [[0.5 * a]]])
    B = np.stack([np.array([[1.0, b]])] * 2)
    C = np.stack([np.array([[1.0], [0.0]])] * 2)
    D = np.stack([np.array([[0.0, 0.0], [0.0, 1.0]])] * 2)
    return DiscretePeriodicSystem(A, B, C, D, ncon=1)


def test_grid_values_equal_direct_computations():
    K = np.array([[[-0.6]], [[-0.2]]])
    check = check_box(family, {"a": (0.5, 2.5), "b": (0.5, 1.5)}, K, points=3)
    assert check.spectral_radius.shape == (3, 3)
    for i, a in enumerate(check.axes["a"]):
        for j, b in enumerate(check.axes["b"]):
            loop = state_feedback_loop(family(a, b), K)
            rho = floquet(loop).spectral_radius
            assert check.spectral_radius[i, j] == pytest.approx(rho, rel=1e-12)
            assert check.h2[i, j] == (pytest.approx(float(h2_norm(loop)), rel=1e-12) if rho < 1 else np.inf)
    # the closed-loop monodromy is (a - 0.6 b)(0.5 a - 0.2 b): unstable at a = 2.5, b = 0.5
    assert not check.stable
    assert check.worst()["point"] == {"a": 2.5, "b": 0.5}
    assert check.to_dict()["points"] == 9


def test_bad_arguments_are_named():
    K = np.zeros((2, 1, 1))
    with pytest.raises(InvalidArgumentError, match="points"):
        check_box(family, {"a": (0.5, 1.5)}, K, points=1)
    with pytest.raises(InvalidArgumentError, match="box"):
        check_box(family, {"a": (1.5, 0.5)}, K)
    with pytest.raises(InvalidArgumentError, match="K"):
        check_box(family, {"a": (0.5, 1.5)}, np.zeros((1, 1)))


def test_continuous_family_against_the_plain_zoh_discretization():
    """A continuous family (Mathieu) is sampled as the design was; the spectral radius is
    recomputed from zoh_discretize and a monodromy product formed here."""
    from periodic.transforms.discretize import zoh_discretize
    from plants import mathieu

    K = np.full((6, 1, 2), 0.0)
    K[:, 0, 1] = -0.4  # velocity feedback
    check = check_box(mathieu.system, {"q": (0.0, 0.3)}, K, points=3, fixed={"damping": 0.1})
    for i, q in enumerate(check.axes["q"]):
        z = zoh_discretize(mathieu.system(q=q, damping=0.1), 6)
        M = np.eye(2)
        for k in range(6):
            M = (z.A[k] + z.B2[k] @ K[k]) @ M
        assert check.spectral_radius[i] == pytest.approx(max(abs(np.linalg.eigvals(M))), rel=1e-8)


def test_malformed_boxes_and_families_are_named():
    K = np.zeros((2, 1, 1))
    with pytest.raises(InvalidArgumentError, match="pair of numbers"):
        check_box(family, {"a": (0.5,)}, K)
    with pytest.raises(InvalidArgumentError, match="pair of numbers"):
        check_box(family, {"a": ("x", 1.0)}, K)
    with pytest.raises(InvalidArgumentError, match="family"):
        check_box(family, {"a": (0.5, 1.5)}, np.zeros((3, 1, 1)))  # period 3 gain, period 2 plant

"""Parameter grids and Monte-Carlo sample sets: syntax, order, errors."""

import numpy as np
import pytest

from periodic import InvalidArgumentError
from robustness.grid import GridAxis, TensorGrid
from studio.commands.sweep import parse_axis  # the --grid option: errors name the flag
from robustness.montecarlo import SampleSet, parse_distribution


def test_linear_and_log_axes():
    a = parse_axis("alpha=0.001:70:15")
    assert a.name == "alpha" and len(a) == 15 and a.spacing == "linear"
    assert a.values[0] == 0.001 and a.values[-1] == 70.0
    np.testing.assert_allclose(np.diff(a.array), (70 - 0.001) / 14, rtol=1e-12)
    g = parse_axis("alpha=log:1e-3:10:5")
    assert g.spacing == "log" and g.values[0] == 1e-3 and g.values[-1] == 10.0
    np.testing.assert_allclose(g.array, [1e-3, 1e-2, 1e-1, 1.0, 10.0], rtol=1e-12)
    assert parse_axis("beta=2:2:1").values == (2.0,)


@pytest.mark.parametrize(
    "text, fragment",
    [
        ("alpha", "NAME=LO:HI:COUNT"),
        ("alpha=1:2", "NAME=LO:HI:COUNT"),
        ("alpha=1:2:x", "COUNT"),
        ("alpha=1:2:0", "at least 1"),
        ("alpha=a:2:3", "LO"),
        ("alpha=3:2:3", "LO must not exceed HI"),
        ("alpha=2:2:3", "one point"),
        ("alpha=log:0:2:3", "LO > 0"),
        ("1x=0:1:2", "not a valid parameter name"),
        ("alpha=0:inf:3", "finite"),
    ],
)
def test_bad_axes_name_the_problem(text, fragment):
    with pytest.raises(InvalidArgumentError) as err:
        parse_axis(text)
    assert fragment in str(err.value) and str(err.value).startswith("--grid")


def test_tensor_grid_is_c_order_first_axis_outermost():
    grid = TensorGrid((parse_axis("a=0:1:2"), parse_axis("b=10:30:3")))
    assert grid.shape == (2, 3) and grid.size == 6 and grid.names == ("a", "b")
    expected = [[0, 10], [0, 20], [0, 30], [1, 10], [1, 20], [1, 30]]
    np.testing.assert_array_equal(grid.points(), expected)
    np.testing.assert_array_equal(grid.points(2, 5), expected[2:5])
    assert grid.to_dict() == {"a": [0.0, 1.0], "b": [10.0, 20.0, 30.0]}
    with pytest.raises(InvalidArgumentError, match="more than once"):
        TensorGrid((GridAxis("a", (1.0,)), GridAxis("a", (2.0,))))


def test_sample_sets_are_reproducible_and_follow_their_distributions():
    dists = (parse_distribution("alpha=lognormal:2:0.1"), parse_distribution("beta=uniform:0.5:1.5"))
    s1, s2 = SampleSet(dists, 4000, seed=7), SampleSet(dists, 4000, seed=7)
    np.testing.assert_array_equal(s1.values, s2.values)
    assert not np.array_equal(s1.values, SampleSet(dists, 4000, seed=8).values)
    # lognormal: median 2, std of log 0.1; uniform: bounds and mean (statistical, 4000 draws)
    logs = np.log(s1.values[:, 0])
    assert abs(np.median(logs) - np.log(2)) < 0.01 and abs(np.std(logs) - 0.1) < 0.005
    b = s1.values[:, 1]
    assert b.min() >= 0.5 and b.max() <= 1.5 and abs(b.mean() - 1.0) < 0.02
    assert s1.dims == ("sample",) and s1.points(0, 3).shape == (3, 2)


@pytest.mark.parametrize(
    "text", ["alpha", "alpha=uniform:1", "alpha=gamma:1:2", "alpha=uniform:2:1", "alpha=lognormal:0:1", "alpha=normal:1:0"]
)
def test_bad_distributions(text):
    with pytest.raises(InvalidArgumentError):
        parse_distribution(text)

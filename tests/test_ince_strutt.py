"""Open-loop sweeps: the Ince--Strutt chart of the Mathieu equation against its known tongue edges.

x'' + c x' + (a - 2q cos 2t) x = 0 (``plants.mathieu``, period pi).  References, none of them
computed by the code under test:

* McLachlan (1947) small-q series of the transition curves: first tongue
  a = 1 -+ q - q^2/8 (next term -+q^3/64), second tongue a = 4 - q^2/12 and a = 4 + 5q^2/12
  (next terms 5q^4/13824 and -763q^4/13824);
* ``scipy.special.mathieu_a`` / ``mathieu_b`` (characteristic values by their own algorithm);
* the substitution x = exp(-ct/2) y, which maps the damped equation to the undamped one with
  a -> a - c^2/4 and scales every multiplier by exp(-c pi/2).
"""

import json

import numpy as np
import pytest

from periodic.analysis.floquet import floquet
from plants import mathieu
from robustness.grid import TensorGrid, parse_axis
from robustness.ince_strutt import characteristic_value, series_tongue_edges, unstable_by_chart
from robustness.sweep import SweepSpec, run_sweep
from studio.cli import main

#: a point is "growing" when gamma exceeds 1 by more than this (marginal points of the
#: undamped equation have |gamma - 1| ~ 1e-14; see test_marginal_points_sit_on_the_unit_circle)
GROWTH = 1e-9


def _growing(a: float, q: float) -> bool:
    return floquet(mathieu.system(a=a, q=q, damping=0.0), rtol=1e-12).spectral_radius > 1.0 + GROWTH


def _edge(stable: float, unstable: float, q: float, iterations: int = 34) -> float:
    """Bisection on a between a bounded (stable) and a growing (unstable) point at fixed q."""
    assert not _growing(stable, q) and _growing(unstable, q), "the bracket does not straddle an edge"
    for _ in range(iterations):
        mid = 0.5 * (stable + unstable)
        if _growing(mid, q):
            unstable = mid
        else:
            stable = mid
    return 0.5 * (stable + unstable)


@pytest.mark.parametrize(
    "order, lower_bracket, upper_bracket",  # brackets: (bounded a, growing a)
    [(1, (0.8, 1.0), (1.2, 1.0)), (2, (3.99, 4.0017), (4.01, 4.0017))],
)
def test_tongue_edges_at_q_0_1_match_mclachlan(order, lower_bracket, upper_bracket):
    """Both edges of tongue 1 (around a = 1) and tongue 2 (around a = 4) at q = 0.1.

    Tolerance: the truncated series is off by its first omitted term, q^3/64 = 1.6e-5
    (tongue 1) and 763 q^4/13824 = 5.5e-6 (tongue 2) at q = 0.1; we allow twice that
    (3.1e-5, 1.1e-5) -- far inside the 2e-3 a coarser check would use, so the test would
    catch an error in the q^2 coefficient (q^2/8 = 1.25e-3).  The bisection itself
    (34 halvings, 1e-11) and the Floquet accuracy (rtol 1e-12) are negligible beside it,
    as the comparison with scipy's characteristic values to 1e-7 shows.
    """
    q = 0.1
    lower = _edge(*lower_bracket, q)
    upper = _edge(*upper_bracket, q)
    s_lower, s_upper, omitted = series_tongue_edges(order, q)
    assert abs(lower - s_lower) <= 2 * omitted and abs(upper - s_upper) <= 2 * omitted
    assert lower == pytest.approx(float(characteristic_value("b", order, q)), abs=1e-7)
    assert upper == pytest.approx(float(characteristic_value("a", order, q)), abs=1e-7)
    if order == 1:  # the q^2 term matters at this tolerance: 1 -+ q alone is off by q^2/8
        assert abs(lower - (1 - q)) > 10 * omitted and abs(upper - (1 + q)) > 10 * omitted


def test_open_loop_sweep_command_is_the_ince_strutt_chart(tmp_path, capsys):
    """``pstudio sweep mathieu --param damping=0 --open-loop``: every grid point is classified as
    the transition curves predict, the marginal points sit on the unit circle, and the chart
    carries the curves."""
    code = main([
        "sweep", "mathieu", "--param", "damping=0", "--grid", "q=0:1:6", "--grid", "a=-0.5:3:15",
        "--open-loop", "--workers", "1", "--no-progress", "--out", str(tmp_path), "--json",
    ])
    out, err = capsys.readouterr()
    assert code == 0, err
    doc = json.loads(out)
    assert doc["loop"] == "open" and doc["controller"].startswith("none")
    q, a = np.array(doc["grid"]["q"]), np.array(doc["grid"]["a"])
    gamma = np.array(doc["spectral_radius"])
    assert gamma.shape == (6, 15)
    predicted = unstable_by_chart(a[None, :], q[:, None])
    growing = gamma > 1 + doc["stability_tolerance"]
    np.testing.assert_array_equal(growing, predicted)
    assert np.max(np.abs(gamma[~growing] - 1.0)) < 1e-12  # det = 1: bounded means |mu| = 1
    shares = doc["stability_fractions"]
    assert shares["asymptotic"] == 0 and shares["unstable"] == pytest.approx(predicted.mean())
    assert doc["unstable_fraction"] == shares["unstable"]
    assert {"a_0", "b_1", "a_1"} <= set(doc["reference_curves"])
    names = {f.rsplit("/", 1)[-1] for f in doc["files"]}
    assert {"sweep.nc", "stability_region.png", "gamma_surface.png"} <= names


def test_marginal_points_sit_on_the_unit_circle():
    """The stability tolerance of a sweep is far above the rounding of |mu| = 1 (det = 1)."""
    radii = [floquet(mathieu.system(a=a, q=q, damping=0.0), rtol=1e-10).spectral_radius for a, q in
             [(0.5, 0.1), (2.0, 0.2), (3.0, 0.9), (0.3, 0.6)]]
    assert max(abs(r - 1) for r in radii) < 1e-12 < GROWTH


def test_damped_open_loop_sweep_is_the_undamped_one_scaled(tmp_path):
    """x = exp(-ct/2) y: gamma(a, q, c) = exp(-c pi/2) gamma(a - c^2/4, q, 0), point by point,
    through the sweep machinery (per-point path, open loop)."""
    c = 0.2
    grid = TensorGrid((parse_axis("q=0.1:0.9:3"), parse_axis("a=0:2:5")))
    damped = run_sweep(
        SweepSpec("plants.mathieu:system", grid.names, None, fixed=(("damping", c),)), grid, tmp_path / "d",
        workers=1, progress=False,
    ).dataset
    assert damped.attrs["loop"] == "open"
    for q in grid.axes[0].values:
        for a in grid.axes[1].values:
            ref = floquet(mathieu.system(a=a - c * c / 4, q=q, damping=0.0)).spectral_radius * np.exp(-c * np.pi / 2)
            assert damped["spectral_radius"].sel(q=q, a=a).item() == pytest.approx(ref, rel=1e-9)
    stable = damped["stability"].values == 0
    np.testing.assert_array_equal(stable, damped["spectral_radius"].values < 1 - 1e-8)
    assert stable.any() and (~stable).any()


def test_open_loop_and_design_are_exclusive(capsys):
    code = main(["sweep", "mathieu", "--grid", "q=0:1:2", "--open-loop", "--design", "x.npz"])
    _, err = capsys.readouterr()
    assert code == 2 and err.startswith("error:") and "--design" in err and len(err.strip().splitlines()) == 1


def test_open_loop_on_the_batched_mechanical_path(tmp_path):
    """The rotor blade's alpha/beta open-loop sweep (batched mass/damping path, K = 0) gives the
    plant's own spectral radius, as floquet of the plant built at each point."""
    from plants import rotor_blade

    grid = TensorGrid((parse_axis("alpha=0.5:2:2"), parse_axis("beta=0.5:2:2")))
    spec = SweepSpec("plants.rotor_blade:system", grid.names, None, mechanical="plants.rotor_blade:mechanical_model")
    ds = run_sweep(spec, grid, tmp_path, workers=1, progress=False).dataset
    for a in grid.axes[0].values:
        for b in grid.axes[1].values:
            ref = floquet(rotor_blade.system(a, b)).spectral_radius
            assert ds["spectral_radius"].sel(alpha=a, beta=b).item() == pytest.approx(ref, rel=1e-9)

"""Monte-Carlo robustness: stable fraction and H2 quantiles against point-by-point analysis."""

import numpy as np
import pytest

from periodic.analysis.floquet import floquet
from periodic.analysis.h2 import h2_norm
from periodic.design.h2_feedback import h2_state_feedback
from plants import mathieu, rotor_blade
from robustness.controller import StateFeedbackGain
from robustness.montecarlo import SampleSet, monte_carlo, parse_distribution
from robustness.sweep import SweepSpec
from test_robustness_support import nominal_gain


def test_mathieu_fraction_stable_and_h2_quantiles(tmp_path):
    """Undamped to damped Mathieu oscillators around the first instability tongue."""
    design = h2_state_feedback(mathieu.system())
    gain = StateFeedbackGain(design.controller["K"], mathieu.PERIOD, "continuous", "mathieu nominal")
    samples = SampleSet((parse_distribution("q=uniform:0:3"), parse_distribution("damping=normal:0.1:0.05")), 12, seed=5)
    spec = SweepSpec("plants.mathieu:system", samples.names, gain, h2=True)
    res = monte_carlo(spec, samples, tmp_path, workers=1, progress=False)
    gammas, h2s = [], []
    for q, c in samples.values:
        closed = gain.closed_loop(mathieu.system(q=q, damping=c))
        gammas.append(floquet(closed).spectral_radius)
        h2s.append(h2_norm(closed) if gammas[-1] < 1 else np.inf)
    gammas, h2s = np.array(gammas), np.array(h2s)
    np.testing.assert_allclose(res.dataset["spectral_radius"].values, gammas, rtol=1e-10)
    assert res.fraction_stable == pytest.approx(np.mean(gammas < 1))
    assert 0 < res.fraction_stable < 1  # the sample reaches unstable plants: a meaningful test
    lo, hi = res.stable_interval
    assert lo < res.fraction_stable < hi
    for q, value in res.h2_quantiles.items():
        assert value == pytest.approx(np.quantile(h2s, q, method="inverted_cdf"), rel=1e-9)
    assert res.dataset["q"].dims == ("sample",)
    assert (tmp_path / "montecarlo.nc").is_file()


def test_rotor_mass_damping_perturbations_batched_path(tmp_path):
    samples = SampleSet((parse_distribution("alpha=lognormal:1:0.5"), parse_distribution("beta=uniform:0:2")), 16, seed=1)
    spec = SweepSpec("plants.rotor_blade:system", samples.names, nominal_gain(), mechanical="plants.rotor_blade:mechanical_model")
    res = monte_carlo(spec, samples, tmp_path, workers=1, progress=False)
    assert res.fraction_stable == 1.0 and res.h2_quantiles == {}  # alpha ~ 1 +- 50 %: far from alpha ~ 40
    a, b = samples.values[0]
    ref = floquet(nominal_gain().closed_loop(rotor_blade.system(a, b))).spectral_radius
    assert res.dataset["spectral_radius"].values[0] == pytest.approx(ref, rel=1e-9)
    assert res.to_dict()["samples"] == 16

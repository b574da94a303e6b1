"""Marginally stable plants are analysable and designable (undamped Mathieu / harmonic oscillator).

The open-loop H2 norm is infinite (multipliers on the unit circle), which must not stop
the designs: the continuous PRDE (Camino & Santos 2018, Lemma 6) and, on the exact
sampled-data plant, the discrete periodic Riccati equation and the cyclic LMI -- two
independent methods whose optima must agree.
"""

import numpy as np
import pytest

import lmi
import periodic
from periodic.analysis.floquet import floquet
from plants import mathieu


@pytest.mark.parametrize("a, q", [(2.0, 0.2), (1.0, 0.0)])
def test_continuous_riccati_design_of_an_undamped_plant(a, q):
    plant = mathieu.system(a=a, q=q, damping=0.0)
    assert floquet(plant).stability == "marginal"
    d = periodic.h2_state_feedback(plant)
    assert d.h2_open_loop == np.inf
    assert d.certificate.stable and d.certificate.spectral_radius < 0.2
    assert d.certificate.h2 == pytest.approx(d.objective, rel=1e-9)
    assert floquet(d.closed_loop).stability == "asymptotic"


def test_lmi_optimum_equals_the_discrete_riccati_optimum_on_the_sampled_undamped_plant():
    plant = mathieu.system(a=2.0, q=0.2, damping=0.0)
    sampled = lmi.sampled_data_plant(plant, 28)
    assert floquet(sampled).stability == "marginal"  # ZOH keeps the multipliers on the circle
    riccati = periodic.h2_state_feedback(sampled)
    design = lmi.lmi_state_feedback(sampled)
    assert riccati.h2_open_loop == np.inf and design.h2_open_loop == np.inf
    assert design.certificate.stable
    assert design.certificate.h2 == pytest.approx(riccati.objective, rel=1e-7)
    assert design.objective == pytest.approx(riccati.objective, rel=1e-6)
    # the sampled-data optimum is above the continuous one (a ZOH controller is a restriction)
    continuous = periodic.h2_state_feedback(plant).objective
    assert continuous < riccati.objective < 1.05 * continuous

"""LMI designs of the Camino--Santos rotor blade (continuous, T = 0.2 s, 12 states).

What is compared: the continuous-time H2 norm (mean convention) of the sampled-data loop
(continuous plant, ZOH control, sampled state, N samples per period), computed as the
discrete H2 norm of the exact sampled-data plant (lmi.design.sampled_data), against the
continuous-time optimum of the periodic Riccati differential equation
(periodic.design.h2_feedback.h2_state_feedback, an independent solver: Hamiltonian multiple
shooting), 15.5894202839.  The sampled-data optimum exceeds it by O(1/N) (the ZOH
intersample loss), which the test shows.
"""

import json

import numpy as np
import pytest

from studio.methods.lmi_methods import run_lmi_design
from lmi.errors import InfeasibleLMIError
from lmi.design.robust import robust_state_feedback
from lmi.design.sampled_data import sampled_data_plant
from periodic import DiscretePeriodicSystem
from periodic.transforms.discretize import zoh_discretize
from periodic.analysis.floquet import floquet
from periodic.analysis.h2 import h2_norm
from periodic.design.h2_feedback import h2_state_feedback
from plants import rotor_blade

BOX = {"alpha": (0.8, 1.25), "beta": (0.5, 2.0)}


@pytest.fixture(scope="module")
def continuous_optimum():
    return h2_state_feedback(rotor_blade.system()).h2_closed_loop


def test_sampled_data_plant_reproduces_the_continuous_open_loop_h2():
    c = rotor_blade.system()
    d = sampled_data_plant(c, 8)
    assert float(h2_norm(d.performance_channel())) == pytest.approx(float(h2_norm(c.performance_channel())), rel=1e-8)


def test_lmi_design_approaches_the_continuous_riccati_optimum(continuous_optimum):
    assert continuous_optimum == pytest.approx(15.5894202839, rel=1e-9)
    gaps = {}
    for N in (8, 16, 32):
        r = run_lmi_design(rotor_blade.system(), "lmi", {"steps": N})
        sd_riccati = h2_state_feedback(sampled_data_plant(rotor_blade.system(), N)).h2_closed_loop
        assert r.h2_closed_loop == pytest.approx(sd_riccati, rel=1e-6)  # LMI = discrete Riccati of the same plant
        assert r.details["sampled_data"]["steps"] == N
        gaps[N] = r.h2_closed_loop / continuous_optimum - 1
        assert r.details["sampled_data"]["excess_over_continuous"] == pytest.approx(gaps[N], rel=1e-9)
    # N: 8 -> 0.47, 16 -> 0.17, 32 -> 0.087 (relative excess over the continuous optimum)
    assert 0 < gaps[32] < gaps[16] < gaps[8]
    assert gaps[32] < 0.1
    assert 1.6 < gaps[16] / gaps[32] < 2.4  # first-order convergence in the sample time


def test_robust_design_over_the_mass_damping_box():
    N = 2  # coarse sampling keeps the test fast; the notebook runs N = 4
    corners = [rotor_blade.system(a, b) for a in BOX["alpha"] for b in BOX["beta"]]
    r = run_lmi_design(rotor_blade.system(), "robust-lmi", {"steps": N, "vertices": corners})
    K = r.controller["K"]
    assert K.shape == (N, 6, 12)
    json.dumps(r.to_dict())
    rows = r.details["vertices"]
    assert len(rows) == 4
    for row in rows:
        assert row["h2_certified"] <= row["h2_guaranteed"] * (1 + 1e-6)
        assert row["h2_guaranteed"] <= r.objective * (1 + 1e-6)
        assert row["spectral_radius"] < 1
    # the whole box on a 4 x 4 grid: the one gain stabilizes every sampled-data loop
    for a in np.linspace(*BOX["alpha"], 4):
        for b in np.linspace(*BOX["beta"], 4):
            z = zoh_discretize(rotor_blade.system(a, b), N, rtol=1e-10)
            loop = DiscretePeriodicSystem(z.A + z.B2 @ K)
            assert floquet(loop).spectral_radius < 1, (a, b)
    # the robust gain costs something at the nominal plant, not more than its guarantee
    nominal_opt = h2_state_feedback(sampled_data_plant(rotor_blade.system(), N)).h2_closed_loop
    assert nominal_opt <= r.h2_closed_loop <= r.objective


def test_one_vertex_guaranteed_cost_is_the_riccati_optimum_at_n28():
    """With one vertex the dilated LMI is exact (G = X): its guaranteed cost must equal the
    discrete Riccati optimum of the sampled-data plant (independent solver) from above.

    At N = 28 the sampled-data covariance is about 1e-3, so without the disturbance /
    performance normalization of lmi.design.scaling the solver's absolute tolerance let the
    "guarantee" fall 1.0e-6 (relative) below the optimum, and on the four corners of the
    box alpha in [0.9, 1.1], beta in [0.8, 1.2] a corner exceeded its guarantee by 2.3 %.
    """
    sd = sampled_data_plant(rotor_blade.system(), 28)
    r = robust_state_feedback([sd])
    optimum = h2_state_feedback(sd).h2_closed_loop
    assert optimum * (1 - 1e-9) <= r.objective <= optimum * (1 + 1e-6)
    assert r.h2_closed_loop == pytest.approx(optimum, rel=1e-8)
    assert r.details["signal_scaling"]["disturbance"] > 1  # the normalization was active


def test_infeasible_robust_box_is_a_typed_error():
    """x+ = 2x + b u with b in {-1, +1}: no common gain stabilizes both vertices."""
    def vertex(b):
        A = np.full((2, 1, 1), 2.0)
        B = np.concatenate([np.ones((2, 1, 1)), np.full((2, 1, 1), b)], axis=2)
        C = np.array([[[1.0]], [[0.0]]]).repeat(2, axis=0).reshape(2, 2, 1)
        D = np.zeros((2, 2, 2))
        D[:, 1, 1] = 1.0
        return DiscretePeriodicSystem(A, B, C, D, ncon=1)

    with pytest.raises(InfeasibleLMIError, match="no common periodic gain"):
        robust_state_feedback([vertex(-1.0), vertex(1.0)])

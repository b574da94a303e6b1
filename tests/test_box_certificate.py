"""lmi.design.box_certificate: a gain proved on a whole mass/damping box, cell by cell.

The plants are the studio's mechanical models (the damped Mathieu oscillator, whose
two states keep the file fast; the rotor blade for the Taylor model's value).  Expected
values come from independent methods: dense parameter grids of exact sampled-data
loops (:func:`lmi.design.box_check.check_box`: periodic Schur multipliers, H2 from a
periodic Lyapunov equation), central finite differences of plainly integrated
transitions, and a plain ZOH discretization (:func:`periodic.transforms.discretize.zoh_discretize`).
"""

import json

import numpy as np
import pytest

from lmi.design import box_certificate as bc
from lmi.design.box_certificate import certify_box
from periodic.linalg.sensitivity import transition_taylor
from lmi.design.box_check import check_box
from lmi.design.robust import robust_state_feedback
from lmi.design.sampled_data import sampled_data_plant
from periodic import DiscretePeriodicSystem
from periodic.analysis.floquet import floquet
from periodic.errors import InvalidArgumentError
from periodic.linalg.transition import transition_factors
from periodic.transforms.discretize import zoh_discretize
from plants import mathieu

BOX = {"alpha": (0.9, 1.1), "beta": (0.8, 1.2)}


def mechanical_model():
    """Damped Mathieu oscillator (a = 1, q = 0.2, c = 0.1) as a mass/damping family."""
    return mathieu.mechanical_model(a=1.0, q=0.2, damping=0.1)


def system(alpha: float = 1.0, beta: float = 1.0):
    """The plant of the family (a ``module:function`` plant for the command line)."""
    return mechanical_model().to_state_space(alpha=alpha, beta=beta)


@pytest.fixture(scope="module")
def robust_design():
    """Robust LMI gain over the corners of BOX, N = 2 samples per period."""
    N = 2
    corners = [sampled_data_plant(system(a, b), N) for a in BOX["alpha"] for b in BOX["beta"]]
    r = robust_state_feedback(corners, nominal=sampled_data_plant(system(), N))
    return r.controller["K"], r.objective


def test_acceptance_whole_box_proved_and_a_dense_grid_agrees(robust_design):
    """The cell certificate proves the robust gain on the whole box; an independent 21 x 21
    grid of exact sampled-data loops (Floquet multipliers by periodic Schur, H2 by a periodic
    Lyapunov equation) is stable everywhere, below the certified H2 and radius bounds."""
    K, corner_guarantee = robust_design
    cert = certify_box(mechanical_model(), BOX, K)
    assert cert.certified and not cert.unproved
    assert np.isfinite(cert.h2_bound) and cert.spectral_radius_bound < 1
    # the grid's plants sampled here to 1e-10 (the studio default 1e-12 costs 4x the time)
    grid = check_box(lambda alpha, beta: sampled_data_plant(system(alpha, beta), 2, rtol=1e-10), BOX, K, points=21)
    assert grid.stable
    assert np.max(grid.h2) <= cert.h2_bound
    assert np.max(grid.spectral_radius) <= cert.spectral_radius_bound
    # the corners are grid points: the LMI's corner guarantee holds there too
    corners = grid.h2[np.ix_([0, -1], [0, -1])]
    assert np.max(corners) <= corner_guarantee * (1 + 1e-6)
    # every cell's bound covers the grid points inside it
    for cell in cert.cells:
        inside = np.ix_(
            (grid.axes["alpha"] >= cell.alpha[0]) & (grid.axes["alpha"] <= cell.alpha[1]),
            (grid.axes["beta"] >= cell.beta[0]) & (grid.axes["beta"] <= cell.beta[1]),
        )
        assert np.all(grid.h2[inside] <= cell.h2_bound)
    doc = cert.to_dict()
    json.dumps(doc)
    assert doc["certified"] and doc["counts"]["certified"] == len(doc["certified_region"]) >= 1


def test_spectral_radius_bound_catches_an_interior_peak():
    """With the loop open (K = 0) and a mass range straddling the first Mathieu tongue
    (a/alpha from 0.8 to 1.25; damping 0.3 keeps it stable), the spectral radius peaks
    inside the range, far above its ends (dense grid of 41 exact sampled-data loops,
    periodic Schur).  The certificate's box-wide bound must be at least the grid's
    interior maximum (beta fixed at 1: a zero-width range)."""
    mech = mathieu.mechanical_model(a=1.0, q=0.2, damping=0.3)
    N = 2
    K = np.zeros((N, 1, 2))
    cert = certify_box(mech, {"alpha": (0.8, 1.25), "beta": (1.0, 1.0)}, K, max_depth=2)
    grid = check_box(
        lambda alpha: sampled_data_plant(mech.to_state_space(alpha, 1.0), N, rtol=1e-10), {"alpha": (0.8, 1.25)}, K, points=41
    )
    ends = grid.spectral_radius[[0, -1]]
    interior = float(np.max(grid.spectral_radius))
    assert interior > np.max(ends) + 0.05  # the peak the corners miss
    assert cert.certified
    assert cert.spectral_radius_bound >= interior
    assert cert.spectral_radius_bound < 1


def _finite_difference(F, E, grid, h):
    def phi(s):
        return transition_factors(lambda t: F(t) + s * E(t), grid, rtol=1e-13).factors

    return (phi(h) - phi(-h)) / (2 * h), (phi(h) - 2 * phi(0.0) + phi(-h)) / h**2, phi(0.0)


def test_taylor_model_against_finite_differences():
    """Value, gradient and Hessian of the block-triangular transitions against central
    finite differences of plainly integrated transitions (Mathieu family, 3 augmented
    states, time-varying stiffness)."""
    fam = bc.AffineMechanicalFamily.of(mechanical_model())
    theta = (1.05, 0.9)
    F = fam.coefficient(theta)
    directions = [lambda t: fam.generators(t)[1], lambda t: fam.generators(t)[2]]
    grid = np.linspace(0.0, mathieu.PERIOD, 3)
    tay = transition_taylor(F, directions, grid)
    for i, E in enumerate(directions):
        grad, second, value = _finite_difference(F, E, grid, 1e-4)
        assert tay.value == pytest.approx(value, rel=1e-9, abs=1e-11)
        assert tay.gradient[i] == pytest.approx(grad, rel=1e-6, abs=1e-8)
        _, second, _ = _finite_difference(F, E, grid, 1e-3)
        assert tay.hessian[i, i] == pytest.approx(second, rel=1e-4, abs=1e-6)
    # the mixed derivative: second difference along e_p + e_r
    both = lambda t: directions[0](t) + directions[1](t)  # noqa: E731
    _, second, _ = _finite_difference(F, both, grid, 1e-3)
    mixed = tay.hessian[0, 0] + 2 * tay.hessian[0, 1] + tay.hessian[1, 1]
    assert mixed == pytest.approx(second, rel=1e-4, abs=1e-6)


def test_remainder_bound_covers_the_true_error_at_the_vertices(robust_design):
    """The affine model plus the remainder bound must enclose the exact closed-loop step
    matrix at the corners of the (p, r) rectangle (plain ZOH discretization there)."""
    K, _ = robust_design
    mech = mechanical_model()
    fam = bc.AffineMechanicalFamily.of(mech)
    box = {"alpha": (0.8, 1.2), "beta": (0.5, 1.5)}
    bx = bc._Box(fam, K, 2, 16, bc._check_box(box), 32, 1e-10)
    cell = bc._Cell(bx, box["alpha"], box["beta"])
    (p0, r0), (hp, hr) = cell.theta, cell.half
    for k in range(2):
        vertices, _, rho = cell.steps[k]
        for (sp, sr), model in zip([(-1, -1), (-1, 1), (1, -1), (1, 1)], vertices):
            p, r = p0 + sp * hp, r0 + sr * hr
            z = zoh_discretize(mech.to_state_space(1 / p, r / p), 2)
            exact = bx.Wx @ (z.A[k] + z.B2[k] @ K[k]) @ bx.Wx_inv
            assert np.linalg.norm(exact - model, 2) <= rho


def test_an_unstable_part_of_the_box_is_never_certified():
    """Open loop, light damping: alpha in [1.15, 2] reaches into the first Mathieu tongue
    near alpha = 1.15 (unstable there by the periodic Schur multipliers of a plain ZOH
    discretization), while the centre is stable.  No certified cell may contain an
    unstable grid point, and the box is not certified."""
    mech = mathieu.mechanical_model(a=1.0, q=0.2, damping=0.05)
    box = {"alpha": (1.15, 2.0), "beta": (0.9, 1.1)}
    N = 2
    K = np.zeros((N, 1, 2))
    cert = certify_box(mech, box, K, max_depth=1)
    assert not cert.certified and cert.unproved
    alphas = np.linspace(*box["alpha"], 9)
    rho = {a: floquet(DiscretePeriodicSystem(zoh_discretize(mech.to_state_space(a, 1.0), N).A)).spectral_radius for a in alphas}
    assert rho[alphas[0]] > 1 > rho[alphas[4]]
    for cell in cert.cells:
        for a in alphas:
            if cell.alpha[0] <= a <= cell.alpha[1] and cell.beta[0] <= 1.0 <= cell.beta[1]:
                assert rho[a] < 1
                assert rho[a] <= cell.spectral_radius_bound
    assert any(u.alpha[0] == box["alpha"][0] for u in cert.unproved)


def test_bad_inputs_raise_typed_errors_naming_the_argument():
    """Unsupported families and malformed boxes or gains fail at once, naming the argument."""
    K = np.zeros((2, 1, 2))
    mech = mechanical_model()
    cases = [
        (lambda: certify_box(system(), BOX, K), "mechanical"),
        (lambda: certify_box(mech, {"q": (0.1, 0.2)}, K), "box"),
        (lambda: certify_box(mech, {"alpha": (1.1, 0.9)}, K), "box"),
        (lambda: certify_box(mech, {"alpha": (-1.0, 0.9)}, K), "box"),
        (lambda: certify_box(mech, {"alpha": "wide"}, K), "box"),
        (lambda: certify_box(mech, BOX, np.zeros((2, 2, 2))), "K"),
        (lambda: certify_box(mech, BOX, K, steps=3), "steps"),
        (lambda: certify_box(mech, BOX, K, max_depth=-1), "max_depth"),
        (lambda: certify_box(mech, BOX, K, substeps=0), "substeps"),
    ]
    for call, name in cases:
        with pytest.raises(InvalidArgumentError) as info:
            call()
        assert info.value.argument == name


def test_design_command_proves_the_box_by_default(capsys):
    """``pstudio design ... --method robust-lmi`` on a mass/damping family runs the cell
    certificate (JSON ``box_certificate``, ``box.check``); a box in other parameters falls
    back to the grid with the reason stated."""
    from studio.cli import main

    code = main([
        "design", f"{__name__}:system", "--method", "robust-lmi", "--param", "alpha=0.9:1.1",
        "--param", "beta=0.8:1.2", "--param", "steps=2", "--json",
    ])
    out, err = capsys.readouterr()
    assert code == 0, err
    doc = json.loads(out)
    assert doc["box"]["check"] == "cell certificate" and doc["box"]["certified"]
    assert doc["box"]["h2_bound"] == pytest.approx(doc["box_certificate"]["h2_bound"])
    assert doc["box"]["corner_guarantee"] == pytest.approx(doc["objective"])
    assert doc["box"]["h2_bound"] >= doc["h2_closed_loop"]
    assert "box_check" not in doc["details"]
    code = main(["design", "mathieu", "--method", "robust-lmi", "--param", "q=0.1:0.3", "--param", "steps=2", "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    doc = json.loads(out)
    assert doc["box_certificate"] is None and "alpha" in doc["box_certificate_reason"]
    assert doc["box"]["check"] == "grid" and not doc["box"]["certified"]


def test_centre_h2_of_the_pieces_equals_the_sampled_data_h2(robust_design):
    """The certificate's pieces (substep Van Loan integrals composed with the Taylor
    values) reassemble the centre's sampled-data H2 norm, computed independently from
    :func:`lmi.design.sampled_data.sampled_data_plant` and a periodic Lyapunov equation."""
    from periodic.analysis.h2 import h2_norm
    from periodic.transforms.closed_loop import state_feedback_loop

    K, _ = robust_design
    fam = bc.AffineMechanicalFamily.of(mechanical_model())
    bx = bc._Box(fam, K, 2, 16, bc._check_box(BOX), 32, 1e-10)
    cell = bc._Cell(bx, (0.95, 1.0), (0.9, 1.1))
    p, r = cell.theta
    loop = state_feedback_loop(sampled_data_plant(mechanical_model().to_state_space(1 / p, r / p), 2), K)
    assert cell.centre_h2() == pytest.approx(float(h2_norm(loop)), rel=1e-8)
    assert cell.h2() >= cell.centre_h2()

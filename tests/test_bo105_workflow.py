"""Bo105 individual-blade-control workflow (Brillante et al. 2015, 2016): identification, blade time shift,
design certificates, the quick end-to-end run and the notebook."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

from periodic import DiscretePeriodicSystem
from periodic.identification.subspace import validate
from plants import bo105
from studio.workflows.bo105 import closed_loop as cl
from studio.workflows.bo105 import models as bm
from studio.workflows.bo105 import workflow as wf

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def design_trim():
    return bo105.trim()


@pytest.fixture(scope="module")
def identified(design_trim):
    """Noise-free design-model data: blades 0-2 identify, blade 3 is the held-out record."""
    return wf.identification_step(design_trim, 8, 7)


def test_identification_reproduces_held_out_record(identified, design_trim):
    ident, Gf, held_bandpassed = identified
    assert ident.result.order == 6  # the singular-value gap: two flap modes and torsion
    assert ident.result.validation.error < 0.05
    assert held_bandpassed < 0.05
    # an independent record from another simulation, checked against the band-passed model
    u, y, ph = wf._records(design_trim, 4, 99)
    bp = bm.sensor_filter()
    err = validate(Gf, [u[0]], [bp.apply(y[0])], phase=[ph[0]]).error
    assert err < 0.05


def test_bandpassed_model_is_the_filter_after_the_model(rng):
    """Exact realization: compare with filtering the simulated outputs of a random periodic system."""
    N, n = 28, 3
    G = DiscretePeriodicSystem(0.4 * rng.standard_normal((N, n, n)), rng.standard_normal((N, n, 1)),
                               rng.standard_normal((N, 2, n)))
    bp = bm.sensor_filter()
    Gf = bm.bandpassed_model(G, bp.taps)
    assert Gf.n_states == n + N
    u = rng.standard_normal((5 * N, 1))
    x, y = np.zeros(n), []
    for t in range(u.shape[0]):
        y.append(G.C[t % N] @ x)
        x = G.A[t % N] @ x + G.B[t % N] @ u[t]
    want = bp.apply(np.array(y))  # zero history before t = 0 = zero initial state
    s, got = np.zeros(Gf.n_states), []
    for t in range(u.shape[0]):
        got.append(Gf.C[t % N] @ s)
        s = Gf.A[t % N] @ s + Gf.B[t % N] @ u[t]
    np.testing.assert_allclose(np.array(got), want, atol=1e-10 * np.abs(want).max())


def test_blade_phase_is_the_quarter_period_shift(rng):
    N = bm.CONTROL_STEPS
    assert bm.BLADE_SHIFT == N // 4 == 7
    Ac = rng.standard_normal((N, 3, 3))
    Bc = rng.standard_normal((N, 3, 6))
    Cc = rng.standard_normal((N, 1, 3))
    Dc = rng.standard_normal((N, 1, 6))
    ctrl = cl.DynamicController(0.3 * Ac, Bc, Cc, Dc)
    # blade b's controller = blade 0's shifted by N/4 * b (DiscretePeriodicSystem.shifted)
    shifted = [DiscretePeriodicSystem(0.3 * Ac, Bc, Cc, Dc).shifted(7 * b) for b in range(4)]
    xi = np.zeros((4, 3))
    ys = rng.standard_normal((2 * N + 5, 4, 6))
    for j, y in enumerate(ys):
        u = ctrl.step(j, y)
        for b in range(4):
            S = shifted[b]
            k = j % N  # the shifted system is indexed by the global step
            assert u[b] == pytest.approx(float((S.C[k] @ xi[b] + S.D[k] @ y[b])[0]), rel=1e-12, abs=1e-12)
            # explicit index: (j + 7 b) mod 28
            kb = (j + 7 * b) % 28
            assert u[b] == pytest.approx(float((Cc[kb] @ xi[b] + Dc[kb] @ y[b])[0]), rel=1e-12, abs=1e-12)
            xi[b] = S.A[k] @ xi[b] + S.B[k] @ y[b]
    # a constant static gain needs no shift; a periodic one is shifted the same way
    F = rng.standard_normal((N, 1, 6))
    stat = cl.StaticGainController(F)
    y = rng.standard_normal((4, 6))
    for j in (0, 5, 27, 40):
        np.testing.assert_allclose(stat.step(j, y), [(F[(j + 7 * b) % N] @ y[b])[0] for b in range(4)])


def test_blade_b_is_blade_0_a_quarter_revolution_later(design_trim):
    """The physics behind the shift: blade 1 at sample t is where blade 0 is at t + 35 (a
    quarter revolution), so in the design model a pulse on blade 1 at sample 15 gives blade 1
    the response blade 0 has to the same pulse at sample 50."""
    n = 3 * bm.SIM_STEPS
    base = bo105.simulate(design_trim, np.zeros((n, 4)))
    V = np.zeros((n, 4))
    V[50:55, 0] = 20.0  # blade 0 at samples 50..54
    V[15:20, 1] = 20.0  # blade 1 is at blade 0's azimuth of sample 50 at sample 15 (50 - 35)
    s = bo105.simulate(design_trim, V)
    d0 = s.blade_outputs[50:400, 0, :6] - base.blade_outputs[50:400, 0, :6]
    d1 = s.blade_outputs[15:365, 1, :6] - base.blade_outputs[15:365, 1, :6]
    np.testing.assert_allclose(d1, d0, atol=1e-6 * np.abs(d0).max())


@pytest.fixture(scope="module")
def quick_run():
    """The whole workflow in quick mode (short records), run once for the tests below."""
    return wf.run_workflow(wf.WorkflowConfig.quick_mode(), io.StringIO())


def test_every_design_is_certified_on_the_identified_model(quick_run):
    assert {d.name for d in quick_run.designs} >= {"H2", "POF"}
    for d in quick_run.designs:
        cert = d.result.certificate
        assert cert.stable and cert.spectral_radius < 1.0
        assert abs(cert.h2 - cert.h2_observability) <= 1e-6 * cert.h2
        assert cert.h2 < d.result.h2_open_loop
        # the physical-unit controller closes a stable loop on the identified band-passed model
        assert wf.spectral_radius_on(quick_run.bandpassed, d.controller) < 1.0
    pof = next(d for d in quick_run.designs if d.name == "POF")
    assert pof.controller.F.shape == (bm.CONTROL_STEPS, 1, 6)
    assert np.all(pof.controller.F == pof.controller.F[0])  # one constant 1x6 gain
    # the LMI design: one constant gain, certified on the design- and validation-level plants
    lmi = next(d for d in quick_run.designs if d.name == "POF-LMI (robust)")
    assert np.all(lmi.controller.F == lmi.controller.F[0])
    rows = lmi.result.details["models"]
    vplant = wf.plant_step(quick_run.bandpassed_validation, quick_run.trims["design"], quick_run.plant.weights)
    assert [r["n_states"] for r in rows] == [quick_run.plant.system.n_states, vplant.system.n_states]
    assert all(r["spectral_radius"] < 1.0 for r in rows)
    # only the worst case over the two plants is guaranteed not to increase
    assert max(r["h2_certified"] for r in rows) <= max(r["h2_start"] for r in rows) * (1 + 1e-9)


def test_quick_workflow_report(quick_run, tmp_path):
    files = wf.report_figures(quick_run, tmp_path)
    text = "\n".join(wf.report_lines(quick_run, files))
    assert "| model | controller | F_Z | M_X | M_Y | peak voltage (V) |" in text
    assert "| design | H2 |" in text and "| validation | POF |" in text
    for name in files.values():
        assert (tmp_path / name).stat().st_size > 1000
        assert f"]({name})" in text
    for d in quick_run.designs:
        assert d.closed_loop["design"].stable


def test_report_section_entry_point(tmp_path, monkeypatch):
    """``bo105_report_section`` (what studio/demo.py calls) wires run, figures and lines."""
    sentinel = object()
    monkeypatch.setattr(wf, "run_workflow", lambda config, log: sentinel)
    monkeypatch.setattr(wf, "report_figures", lambda res, out: {"sv": "x.png"})
    monkeypatch.setattr(wf, "report_lines", lambda res, files: ["## Bo105", str(res is sentinel)])
    lines = wf.bo105_report_section(tmp_path, io.StringIO(), quick=True)
    assert lines[:2] == ["## Bo105", "True"]


def test_notebook_executes(tmp_path, monkeypatch):
    nbformat = pytest.importorskip("nbformat")
    from nbclient import NotebookClient

    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("BO105_QUICK", "1")
    nb = nbformat.read(ROOT / "notebooks" / "bo105_ibc.ipynb", as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "commit notebooks without outputs"
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(ROOT)}}).execute()
    errors = [o for c in nb.cells for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors


def test_run_writes_results_json_with_the_design_keys(quick_run, tmp_path, monkeypatch):
    """``run(quick=True, out)`` (what ``pstudio bo105`` calls): results.json equals the returned dict,
    follows DESIGN.md's ``bo105`` keys, and its numbers are those of the typed result.

    The quick workflow itself is the module's ``quick_run`` (computed once for the whole module, ~90 s);
    ``run`` is checked on it so that this test costs only the figures and the files."""
    import json

    configs = []

    def computed(config, log):
        configs.append(config)
        return quick_run

    monkeypatch.setattr(wf, "run_workflow", computed)
    got = wf.run(True, tmp_path / "bo105", log=io.StringIO())
    assert configs == [wf.WorkflowConfig.quick_mode()]
    out = tmp_path / "bo105"
    on_disk = json.loads((out / "results.json").read_text())
    assert on_disk == got  # every number round-trips exactly
    assert json.loads(json.dumps(got, allow_nan=False)) == got
    assert (out / "bo105.md").read_text().startswith("## 3. Bo105")
    for key, name in got["files"].items():
        assert (out / name).is_file(), key

    # DESIGN.md: identification = {order, heldout_error}; per model baseline and controllers
    ident = quick_run.identification.result
    assert got["identification"]["order"] == ident.order
    assert got["identification"]["heldout_error"] == ident.validation.error
    loads = {"F_Z", "M_X", "M_Y"}
    for aero in ("design", "validation"):
        model = got[aero]
        base = quick_run.baselines[aero].hub_harmonics[0]
        assert model["baseline"] == dict(zip(("F_Z", "M_X", "M_Y"), base.tolist()))
        assert set(model["controllers"]) == {"h2", "pof", "lmi"}
        for key, c in model["controllers"].items():
            assert {"amplitude", "reduction_percent", "peak_voltage", "spectral_radius", "growth_per_rev"} <= set(c)
            d = next(d for d in quick_run.designs if d.key == key)
            run = d.runs[aero]
            assert run.stable and c["stable"]
            assert set(c["amplitude"]) == set(c["reduction_percent"]) == loads
            assert [c["amplitude"][k] for k in ("F_Z", "M_X", "M_Y")] == run.harmonics[0].tolist()
            assert [c["reduction_percent"][k] for k in ("F_Z", "M_X", "M_Y")] == run.reduction_percent.tolist()
            assert c["peak_voltage"] == run.peak_voltage
            # not computed by the workflow: null, and said so
            assert c["spectral_radius"] is None and c["growth_per_rev"] is None
    notes = " ".join(got["notes"])
    assert "spectral_radius is null" in notes and "growth_per_rev is null" in notes


def test_run_checks_its_arguments(tmp_path):
    from periodic.errors import InvalidArgumentError

    with pytest.raises(InvalidArgumentError, match="quick"):
        wf.run("sometimes", tmp_path)
    (tmp_path / "file").write_text("")
    with pytest.raises(InvalidArgumentError, match="out"):
        wf.run(True, tmp_path / "file")
    with pytest.raises(InvalidArgumentError, match="out"):
        wf.run(True, 3)

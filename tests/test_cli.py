"""The ``pstudio`` command-line contract (DESIGN.md): JSON keys and the error contract."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import assert_same_spectrum
from studio.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_analyze_discrete_npz_json(tmp_path, capsys, rng):
    A = 0.4 * rng.standard_normal((4, 3, 3))
    B = rng.standard_normal((4, 3, 1))
    path = tmp_path / "plant.npz"
    np.savez(path, A=A, B=B)
    code, out, err = run(capsys, "analyze", str(path), "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["time"] == "discrete" and doc["period"] == 4 and doc["n_states"] == 3
    assert set(doc["floquet"]) >= {"multipliers", "exponents", "spectral_radius", "stable"}
    mono = A[3] @ A[2] @ A[1] @ A[0]
    assert doc["floquet"]["spectral_radius"] == pytest.approx(max(abs(np.linalg.eigvals(mono))), rel=1e-10)
    assert (doc["h2_norm"] is None) == (not doc["floquet"]["stable"])


def test_analyze_json_file_and_unstable_h2_is_null(tmp_path, capsys):
    A = [[[0.0, 2.0], [0.0, 0.0]], [[0.0, 0.0], [2.0, 0.0]]]
    path = tmp_path / "plant.json"
    path.write_text(json.dumps({"A": A, "B": [[[1.0], [0.0]], [[0.0], [1.0]]]}))
    code, out, _ = run(capsys, "analyze", str(path), "--json")
    doc = json.loads(out)
    assert code == 0 and doc["floquet"]["stable"] is False and doc["h2_norm"] is None


def test_analyze_builtin_with_params(capsys):
    code, out, err = run(capsys, "analyze", "mathieu", "--param", "a=2", "--param", "q=0", "--param", "damping=0.3", "--json")
    assert code == 0, err
    doc = json.loads(out)
    lam = np.linalg.eigvals(np.array([[0.0, 1.0], [-2.0, -0.3]]))
    lam = lam.real + 1j * ((lam.imag + 1.0) % 2.0 - 1.0)  # exponents live in the strip |Im| <= pi/T = 1
    assert_same_spectrum([complex(*e) for e in doc["floquet"]["exponents"]], lam, rtol=1e-9)
    assert doc["time"] == "continuous" and doc["h2_norm"] > 0


def test_analyze_module_function(capsys):
    code, out, _ = run(capsys, "analyze", "plants.mathieu:system", "--param", "q=0.1", "--json")
    assert code == 0 and json.loads(out)["n_states"] == 2


def test_analyze_human_output(capsys):
    code, out, _ = run(capsys, "analyze", "mathieu")
    assert code == 0 and "spectral radius" in out and "H2 norm" in out


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["analyze", "no-such-plant"], "unknown plant"),
        (["analyze", "mathieu", "--param", "bogus=1"], "bogus"),
        (["analyze", "mathieu", "--param", "novalue"], "name=value"),
        (["analyze", "rotor-blade", "--param", "alpha=0"], "alpha"),
        (["analyze", "missing.npz"], "no such file"),
        (["analyze", "nomodule_xyz:f"], "cannot import"),
        (["frobnicate"], "invalid choice"),
        (["analyze"], "required"),
    ],
)
def test_bad_input_exit_2_one_error_line(capsys, argv, fragment):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and fragment in lines[0]


def _save(tmp_path, name, **arrays):
    path = tmp_path / name
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize(
    "arrays, fragment",
    [
        ({"A": np.zeros((3, 2, 3))}, "A: must be square"),
        ({"A": np.full((3, 2, 2), np.nan)}, "NaN"),
        ({"B": np.zeros((3, 2, 1))}, "no array 'A'"),
        ({"A": np.zeros((3, 2, 2)), "B": np.zeros((3, 4, 1))}, "B:"),
        ({"A": np.zeros((3, 2, 2)), "Q": np.zeros((3, 2, 2))}, "unknown keys"),
    ],
)
def test_bad_plant_files(tmp_path, capsys, arrays, fragment):
    code, _, err = run(capsys, "analyze", str(_save(tmp_path, "p.npz", **arrays)))
    assert code == 2 and err.startswith("error:") and fragment in err and len(err.strip().splitlines()) == 1


def test_pickle_inside_npz_is_refused(tmp_path, capsys):
    path = tmp_path / "evil.npz"
    np.savez(path, A=np.array([{"x": 1}], dtype=object))
    code, _, err = run(capsys, "analyze", str(path))
    assert code == 2 and "pickle" in err


def test_console_script_no_traceback(tmp_path):
    exe = Path(sys.executable).with_name("pstudio")
    res = subprocess.run([str(exe), "analyze", "rotor-blade", "--param", "alpha=-1"], capture_output=True, text=True)
    assert res.returncode == 2
    assert "Traceback" not in res.stderr and res.stderr.startswith("error:")


def _generalized_plant_file(tmp_path, rng, unstable_hidden=False):
    N, n = 4, 3
    arrays = {
        "A": 0.7 * rng.standard_normal((N, n, n)),
        "B1": rng.standard_normal((N, n, 2)),
        "B2": rng.standard_normal((N, n, 1)),
        "C1": np.concatenate([rng.standard_normal((N, 2, n)), np.zeros((N, 1, n))], axis=1),
        "D12": np.concatenate([np.zeros((N, 2, 1)), np.ones((N, 1, 1))], axis=1),
        "C2": rng.standard_normal((N, 1, n)),
        "D21": np.concatenate([np.zeros((N, 1, 1)), 0.3 * np.ones((N, 1, 1))], axis=2),
    }
    if unstable_hidden:  # an unstable mode that neither u nor y can touch
        arrays["A"][:, 0, :] = 0.0
        arrays["A"][:, :, 0] = 0.0
        arrays["A"][:, 0, 0] = 1.5
        arrays["B2"][:, 0, :] = 0.0
    path = tmp_path / "gplant.npz"
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize("method, extra", [("riccati", []), ("h2-output", []), ("pof", []), ("pof", ["--param", "constant=true"])])
def test_design_npz_generalized_plant(tmp_path, capsys, rng, method, extra):
    path = _generalized_plant_file(tmp_path, rng)
    save = tmp_path / "design.npz"
    code, out, err = run(capsys, "design", str(path), "--method", method, *extra, "--json", "--save", str(save))
    assert code == 0, err
    doc = json.loads(out)
    assert doc["method"] == method
    assert set(doc) >= {"h2_open_loop", "h2_closed_loop", "closed_loop", "certificate", "solver"}
    assert set(doc["solver"]) >= {"name", "status", "time_s"}
    assert doc["closed_loop"]["stable"] is True
    with np.load(save, allow_pickle=False) as data:
        assert str(data["method"]) == method


def test_design_ordering_of_methods(tmp_path, capsys, rng):
    """Dynamic output feedback <= static (periodic) <= static constant (nested classes)."""
    path = _generalized_plant_file(tmp_path, rng)
    values = {}
    for method, extra in [("h2-output", []), ("pof", []), ("pof-c", ["--param", "constant=true"])]:
        code, out, _ = run(capsys, "design", str(path), "--method", method.replace("-c", ""), *extra, "--json")
        values[method] = json.loads(out)["h2_closed_loop"]
    assert values["h2-output"] <= values["pof"] * (1 + 2e-9)
    assert values["pof"] <= values["pof-c"] * (1 + 1e-8)


def test_design_errors(tmp_path, capsys, rng):
    code, _, err = run(capsys, "design", "rotor-blade", "--method", "pof")
    assert code == 2 and "measured outputs" in err
    code, _, err = run(capsys, "design", "rotor-blade", "--method", "bogus")
    assert code == 2 and err.startswith("error:")
    path = _generalized_plant_file(tmp_path, rng, unstable_hidden=True)
    code, _, err = run(capsys, "design", str(path), "--method", "riccati")
    assert code == 1 and err.startswith("error:") and len(err.strip().splitlines()) == 1


def test_identify_command(tmp_path, capsys, rng):
    """Noise-free data of a known periodic system: the identified model has its multipliers."""
    N, n = 10, 3
    A = 0.5 * rng.standard_normal((N, n, n))
    B = rng.standard_normal((N, n, 1))
    C = rng.standard_normal((N, 2, n))
    u = rng.standard_normal((N * 60, 1))
    x, y = np.zeros(n), []
    for i in range(N * 60):
        y.append(C[i % N] @ x)
        x = A[i % N] @ x + B[i % N] @ u[i]
    data = tmp_path / "rec.npz"
    np.savez(data, u=u, y=np.array(y))
    code, out, err = run(capsys, "identify", str(data), "--period", str(N), "--out", str(tmp_path), "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["order"] == n and doc["fit"] < 1e-8 and len(doc["singular_values"]) == N
    mono = np.eye(n)
    for k in range(N):
        mono = A[k] @ mono
    assert_same_spectrum([complex(*m) for m in doc["floquet"]["multipliers"]], np.linalg.eigvals(mono), rtol=1e-7)
    assert Path(doc["model"]).is_file() and Path(doc["plot"]).is_file()
    code, _, err = run(capsys, "identify", str(tmp_path / "missing.npz"), "--period", "10")
    assert code == 2 and err.startswith("error:")


def test_lmi_methods_match_the_riccati_optimum(tmp_path, capsys, rng):
    """The cyclic and lifted LMI optima equal the periodic Riccati optimum (certified values)."""
    path = _generalized_plant_file(tmp_path, rng)
    values = {}
    for method in ("riccati", "lmi", "lmi-lifted"):
        code, out, err = run(capsys, "design", str(path), "--method", method, "--json")
        assert code == 0, err
        doc = json.loads(out)
        assert doc["closed_loop"]["stable"] and set(doc["solver"]) >= {"name", "status", "time_s"}
        values[method] = doc["h2_closed_loop"]
    assert values["lmi"] == pytest.approx(values["riccati"], rel=1e-6)
    assert values["lmi-lifted"] == pytest.approx(values["riccati"], rel=1e-6)


def test_robust_lmi_box_from_parameter_ranges(capsys, tmp_path):
    from periodic import DiscretePeriodicSystem
    from periodic.transforms.discretize import zoh_discretize
    from periodic.analysis.floquet import floquet
    from plants import mathieu

    saved = tmp_path / "robust.npz"
    code, out, err = run(
        capsys, "design", "mathieu", "--method", "robust-lmi", "--save", str(saved),
        "--param", "q=0.1:0.3", "--param", "damping=0.2", "--param", "steps=8", "--json",
    )
    assert code == 0, err
    doc = json.loads(out)
    assert doc["closed_loop"]["stable"]
    box = doc["details"]["box_check"]
    assert box["points"] == 4 and box["axes"]["q"] == pytest.approx([0.1, 0.1 + 0.2 / 3, 0.3 - 0.2 / 3, 0.3])
    # the grid holds the two corners, whose certified H2 the design reports separately
    corner_h2 = [row["h2_certified"] for row in doc["details"]["vertices"]]
    assert box["max_h2"] >= max(corner_h2) * (1 - 1e-9)
    # the grid's spectral radii recomputed with the plain ZOH discretization (independent of
    # the sampled-data plant used by the check)
    with np.load(saved, allow_pickle=False) as data:
        K = data["K"]
    rho = [
        floquet(DiscretePeriodicSystem(z.A + z.B2 @ K)).spectral_radius
        for z in (zoh_discretize(mathieu.system(q=q, damping=0.2), 8) for q in box["axes"]["q"])
    ]
    assert max(rho) == pytest.approx(box["max_spectral_radius"], rel=1e-8)
    assert box["stable"] == (max(rho) < 1)
    code, _, err = run(capsys, "design", "mathieu", "--method", "robust-lmi", "--param", "q=0.3:0.1")
    assert code == 2 and "LO < HI" in err
    code, _, err = run(capsys, "design", "mathieu", "--method", "robust-lmi", "--param", "q=0.1:0.3", "--box-points", "1")
    assert code == 2 and "--box-points" in err


def test_lmi_bad_inputs_follow_the_error_contract(tmp_path, capsys, rng):
    """Non-stabilizable plant -> exit 1 (numerical: the LMI is infeasible); D12 without full
    column rank -> exit 2 naming D12; an infeasible robust box -> exit 1; one line each."""
    hidden = _generalized_plant_file(tmp_path, rng, unstable_hidden=True)
    code, out, err = run(capsys, "design", str(hidden), "--method", "lmi")
    assert code == 1 and out == "" and "no stabilizing periodic state feedback" in err
    assert len(err.strip().splitlines()) == 1

    good = _generalized_plant_file(tmp_path, rng)
    with np.load(good) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["D12"] = np.zeros_like(arrays["D12"])
    rank = tmp_path / "rank.npz"
    np.savez(rank, **arrays)
    code, out, err = run(capsys, "design", str(rank), "--method", "lmi-lifted")
    assert code == 2 and "D12" in err and len(err.strip().splitlines()) == 1

    # Mathieu with no damping and a huge q range: no common gain at N = 2 samples per period
    code, out, err = run(
        capsys, "design", "mathieu", "--method", "robust-lmi",
        "--param", "q=-40:40", "--param", "a=-30", "--param", "steps=2",
    )
    assert code == 1 and "no common periodic gain" in err and len(err.strip().splitlines()) == 1


def test_boolean_for_a_numeric_plant_parameter_is_rejected(capsys):
    """``true`` would otherwise reach the plant as the number 1."""
    code, out, err = run(capsys, "analyze", "mathieu", "--param", "a=true")
    assert code == 2 and out == "" and "a must be a number" in err
    from studio.plant_loader import _numeric_parameter
    import inspect

    def f(x: "float | None" = None, flag: bool = False, n=3, s="text"):
        return None

    kinds = {k: _numeric_parameter(p) for k, p in inspect.signature(f).parameters.items()}
    assert kinds == {"x": True, "flag": False, "n": True, "s": False}
    code, out, err = run(capsys, "analyze", "mathieu", "--param", "nope=1")
    assert code == 2 and "no parameter 'nope'" in err


@pytest.mark.parametrize(
    "argv, name",
    [
        (["sweep", "rotor-blade", "--grid", "alpha=0.5:1:3", "--chunk-size", "0"], "--chunk-size"),
        (["sweep", "rotor-blade", "--grid", "alpha=0.5:1:3", "--workers", "0"], "--workers"),
        (["sweep", "rotor-blade", "--grid", "alpha=0.5:1:3", "--rtol", "0.5"], "--rtol"),
        (["bound", "rotor-blade", "--samples", "0"], "--samples"),
        (["bound", "rotor-blade", "--steps-per-period", "0"], "--steps-per-period"),
        (["bound", "rotor-blade", "--periods", "1"], "--periods"),
        (["bound", "rotor-blade", "--noise", "--noise-intensity", "-1"], "--noise-intensity"),
        (["bound", "rotor-blade", "--noise", "--noise-periods", "1"], "--noise-periods"),
    ],
)
def test_cheap_robustness_options_are_checked_before_the_nominal_design(capsys, monkeypatch, argv, name):
    import studio.commands._fixed_gain as rc

    def no_design(*_a, **_k):
        raise AssertionError("the nominal design ran before the option check")

    monkeypatch.setattr(rc, "_controller", no_design)
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == "" and name in err


def test_pof_lmi_over_a_parameter_box_is_multi_model(capsys, tmp_path, monkeypatch):
    """``--method pof-lmi`` with a range: one static gain over the centre and the corners,
    each model certified (recomputed here from the saved gain)."""
    module = tmp_path / "box_plants_for_test.py"
    module.write_text(
        "import numpy as np\n"
        "from periodic import DiscretePeriodicSystem\n"
        "def plant(a: float = 1.0):\n"
        "    rng = np.random.default_rng(5)\n"
        "    A = a * 0.35 * rng.standard_normal((3, 3, 3))\n"
        "    B = np.concatenate([rng.standard_normal((3, 3, 2)), rng.standard_normal((3, 3, 1))], axis=2)\n"
        "    C = np.concatenate([rng.standard_normal((3, 2, 3)), np.zeros((3, 1, 3)), rng.standard_normal((3, 1, 3))], axis=1)\n"
        "    D = np.zeros((3, 4, 3)); D[:, 2, 2] = 1.0; D[:, 3, 1] = 0.5\n"
        "    return DiscretePeriodicSystem(A, B, C, D, ncon=1, nmeas=1)\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    saved = tmp_path / "sof.npz"
    code, out, err = run(
        capsys, "design", "box_plants_for_test:plant", "--method", "pof-lmi", "--param", "a=0.9:1.1",
        "--param", "constant=true", "--param", "max_iter=5", "--save", str(saved), "--json",
    )
    assert code == 0, err
    doc = json.loads(out)
    rows = doc["details"]["models"]
    assert len(rows) == 3  # centre + 2 corners
    import importlib

    from periodic.transforms.closed_loop import static_output_feedback_loop
    from periodic.analysis.h2 import h2_norm

    make = importlib.import_module("box_plants_for_test").plant
    with np.load(saved, allow_pickle=False) as data:
        F = data["F"]
    for row, a in zip(rows, (1.0, 0.9, 1.1)):
        assert row["h2_certified"] == pytest.approx(float(h2_norm(static_output_feedback_loop(make(a), F))), rel=1e-8)
        assert row["h2_certified"] <= row["h2_guaranteed"] * (1 + 1e-6)


def test_h2_output_lmi_engine_equals_the_two_riccati_compensator(tmp_path, capsys, rng):
    """``--param engine=lmi``: the Scherer--Gahinet LMI through the CLI reaches the
    two-Riccati optimum (the default engine) to 1e-5."""
    path = _generalized_plant_file(tmp_path, rng)
    values = {}
    for extra in ([], ["--param", "engine=lmi"], ["--param", "engine=lmi", "--param", "solver=cvxopt"]):
        code, out, err = run(capsys, "design", str(path), "--method", "h2-output", *extra, "--json")
        assert code == 0, err
        doc = json.loads(out)
        values[" ".join(extra)] = (doc["method"], doc["h2_closed_loop"])
    ref = values[""][1]
    for key, (method, h2) in values.items():
        assert h2 == pytest.approx(ref, rel=1e-5), key
    assert values["--param engine=lmi"][0] == "dof-lmi"
    code, _, err = run(capsys, "design", str(path), "--method", "pof", "--param", "engine=lmi")
    assert code == 2 and "engine=lmi applies to --method h2-output" in err
    code, _, err = run(capsys, "design", str(path), "--method", "h2-output", "--param", "engine=magic")
    assert code == 2 and "engine must be" in err


def test_range_and_box_point_misuse_is_a_clear_error(capsys):
    code, _, err = run(capsys, "design", "mathieu", "--method", "riccati", "--param", "q=0.1:0.3")
    assert code == 2 and "ranges LO:HI apply to robust-lmi and pof-lmi only" in err
    code, _, err = run(capsys, "design", "mathieu", "--method", "robust-lmi", "--param", "q=0.1:0.2:0.3")
    assert code == 2 and "expected one range LO:HI" in err
    code, _, err = run(capsys, "design", "mathieu", "--method", "riccati", "--box-points", "3")
    assert code == 2 and "--box-points" in err


def test_lmi_control_variance_bound_through_the_cli(tmp_path, capsys, rng):
    path = _generalized_plant_file(tmp_path, rng)
    code, out, err = run(capsys, "design", str(path), "--method", "riccati", "--json")
    ref = json.loads(out)["h2_closed_loop"]
    code, out, err = run(capsys, "design", str(path), "--method", "lmi", "--param", "max_control_variance=1e9", "--json")
    assert code == 0, err
    loose = json.loads(out)
    assert loose["h2_closed_loop"] == pytest.approx(ref, rel=1e-6)
    v0 = loose["details"]["control_variance"]["certified_mean"]
    code, out, err = run(capsys, "design", str(path), "--method", "lmi", "--param", f"max_control_variance={v0 / 2}", "--json")
    tight = json.loads(out)["details"]["control_variance"]
    assert tight["active"] and tight["certified_mean"] <= v0 / 2 * (1 + 1e-5)
    code, _, err = run(capsys, "design", str(path), "--method", "lmi", "--param", "max_control_variance=1", "--param", "form=riccati")
    assert code == 2 and "form=dual" in err
    code, _, err = run(capsys, "design", str(path), "--method", "lmi", "--param", "per_step=true")
    assert code == 2 and "per_step" in err

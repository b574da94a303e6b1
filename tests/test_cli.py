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

"""``pstudio design --method hinf | h2-hinf | hinf-output`` and ``--param max_multiplier``: keys, values, errors.

The certified values are checked against the library drivers (``lmi.design.hinf``), whose
certificates are themselves independent of the solver (``tests/test_lmi_hinf.py``); the
H-infinity bracket is recomputed here by :func:`periodic.analysis.hinf.discrete_hinf_norm`
of the saved gain's closed loop, and the spectral radius by periodic Schur.
"""

import json

import numpy as np
import pytest

from periodic import DiscretePeriodicSystem
from periodic.analysis.floquet import floquet
from periodic.analysis.hinf import discrete_hinf_norm
from periodic.transforms.closed_loop import state_feedback_loop
from studio.cli import main

KEYS = {"method", "h2_open_loop", "h2_closed_loop", "closed_loop", "certificate", "solver", "hinf_closed_loop"}


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def _plant(tmp_path, N=4, n=3):
    rng = np.random.default_rng(42)
    arrays = {
        "A": 0.8 * rng.standard_normal((N, n, n)),
        "B1": rng.standard_normal((N, n, 2)),
        "B2": rng.standard_normal((N, n, 1)),
        "C1": np.concatenate([rng.standard_normal((N, 2, n)), np.zeros((N, 1, n))], axis=1),
        "D12": np.concatenate([np.zeros((N, 2, 1)), np.ones((N, 1, 1))], axis=1),
    }
    path = tmp_path / "gplant.npz"
    np.savez(path, **arrays)
    B = np.concatenate([arrays["B1"], arrays["B2"]], axis=2)
    D = np.zeros((N, 3, 3))
    D[:, 2, 2] = 1.0
    return path, DiscretePeriodicSystem(arrays["A"], B, arrays["C1"], D, ncon=1)


def test_hinf_json_keys_and_certified_bracket(tmp_path, capsys):
    path, plant = _plant(tmp_path)
    save = tmp_path / "d.npz"
    code, out, err = run(capsys, "design", str(path), "--method", "hinf", "--json", "--save", str(save))
    assert code == 0, err
    doc = json.loads(out)
    assert set(doc) >= KEYS and doc["method"] == "hinf"
    hi = doc["hinf_closed_loop"]
    assert set(hi) >= {"norm", "lower", "upper", "gamma_lmi", "peak_frequency"}
    assert hi["lower"] <= hi["norm"] <= hi["upper"] <= hi["gamma_lmi"] * (1 + 1e-6)
    with np.load(save, allow_pickle=False) as data:
        K = data["K"]
    again = discrete_hinf_norm(state_feedback_loop(plant, K))
    assert again.upper == pytest.approx(hi["upper"], rel=1e-8)


def test_h2_hinf_and_max_multiplier(tmp_path, capsys):
    path, plant = _plant(tmp_path)
    code, out, err = run(capsys, "design", str(path), "--method", "hinf", "--json")
    g = json.loads(out)["hinf_closed_loop"]["gamma_lmi"]
    code, out, err = run(capsys, "design", str(path), "--method", "h2-hinf", "--param", f"gamma={1.3 * g}", "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert set(doc) >= KEYS and doc["method"] == "h2-hinf"
    assert doc["hinf_closed_loop"]["upper"] <= 1.3 * g * (1 + 1e-6)
    assert doc["h2_closed_loop"] <= doc["objective"] * (1 + 1e-6)
    # the region option on the three methods that take it: 0.8 x each method's own free radius
    for method, extra in (("hinf", []), ("h2-hinf", ["--param", f"gamma={3 * g}"]), ("lmi", [])):
        code, out, err = run(capsys, "design", str(path), "--method", method, *extra, "--json")
        r = 0.8 * json.loads(out)["closed_loop"]["spectral_radius"]
        code, out, err = run(capsys, "design", str(path), "--method", method, *extra,
                             "--param", f"max_multiplier={r}", "--json")
        assert code == 0, (method, err)
        d = json.loads(out)
        assert d["closed_loop"]["spectral_radius"] <= r * (1 + 1e-6)
        assert d["details"]["max_multiplier"] == pytest.approx(r)


def test_human_output_prints_hinf(tmp_path, capsys):
    path, _ = _plant(tmp_path)
    code, out, err = run(capsys, "design", str(path), "--method", "hinf")
    assert code == 0, err
    assert "H-inf closed loop" in out and "certified bracket" in out


@pytest.mark.parametrize("value", ["abc", "-1", "0", "inf"])
def test_bad_gamma_is_exit_2_naming_param_gamma(tmp_path, capsys, value):
    path, _ = _plant(tmp_path)
    for method in ("hinf", "h2-hinf"):
        code, out, err = run(capsys, "design", str(path), "--method", method, "--param", f"gamma={value}")
        assert code == 2 and out == ""
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error:") and "--param gamma" in lines[0]


def test_option_errors(tmp_path, capsys):
    path, _ = _plant(tmp_path)
    code, _, err = run(capsys, "design", str(path), "--method", "h2-hinf")
    assert code == 2 and "gamma" in err
    code, _, err = run(capsys, "design", str(path), "--method", "lmi-lifted", "--param", "max_multiplier=0.5")
    assert code == 2 and "max_multiplier" in err
    code, _, err = run(capsys, "design", str(path), "--method", "hinf", "--param", "max_multiplier=-2")
    assert code == 2 and "--param max_multiplier" in err
    # an unachievable level is a numerical failure (infeasible LMI), exit 1
    code, _, err = run(capsys, "design", str(path), "--method", "hinf", "--param", "gamma=1e-3")
    assert code == 1 and err.startswith("error:")


def test_hinf_output_feedback_from_the_command_line(tmp_path, capsys):
    """``--method hinf-output`` on a generalized plant with one noisy measurement: the saved
    controller's closed loop (built here from Ac, Bc, Cc, Dc) has the reported certified
    bracket (recomputed by the level set) and respects ``max_multiplier`` (periodic Schur),
    and its certified norm is below the open loop's attained one.  Without measurements: exit 2."""
    from periodic.transforms.closed_loop import dynamic_output_feedback_loop

    rng = np.random.default_rng(7)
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
    path = tmp_path / "of.npz"
    np.savez(path, **arrays)
    save = tmp_path / "of_design.npz"
    code, out, err = run(capsys, "design", str(path), "--method", "hinf-output", "--param", "max_multiplier=0.6",
                         "--json", "--save", str(save))
    assert code == 0, err
    doc = json.loads(out)
    assert set(doc) >= KEYS and doc["method"] == "hinf-output"
    hi = doc["hinf_closed_loop"]
    assert hi["lower"] <= hi["norm"] <= hi["upper"] <= hi["gamma_lmi"] * (1 + 1e-6)
    B = np.concatenate([arrays["B1"], arrays["B2"]], axis=2)
    C = np.concatenate([arrays["C1"], arrays["C2"]], axis=1)
    D = np.zeros((N, 4, 3))
    D[:, :3, 2:] = arrays["D12"]
    D[:, 3:, :2] = arrays["D21"]
    plant = DiscretePeriodicSystem(arrays["A"], B, C, D, ncon=1, nmeas=1)
    with np.load(save, allow_pickle=False) as data:
        controller = {k: data[k] for k in ("Ac", "Bc", "Cc", "Dc")}
    loop = dynamic_output_feedback_loop(plant, **controller)
    again = discrete_hinf_norm(loop)
    assert again.upper == pytest.approx(hi["upper"], rel=1e-8)
    assert floquet(loop).spectral_radius <= 0.6 * (1 + 1e-6)
    open_loop = discrete_hinf_norm(plant.performance_channel())
    assert again.upper < open_loop.lower
    code, _, err = run(capsys, "design", str(_plant(tmp_path)[0]), "--method", "hinf-output")
    assert code == 2 and "measured outputs" in err

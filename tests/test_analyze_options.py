"""``pstudio analyze``: --rtol, --intervals, --breakpoints, the stability class, and an undefined H2 norm.

References independent of the code under test: the undamped Mathieu oscillator outside its
tongues has both multipliers on the unit circle (det = 1, McLachlan 1947); a scalar plant
with a piecewise-constant A(t) has the multiplier exp(int_0^T A dt).
"""

import json
import math

import pytest

from periodic import ContinuousPeriodicSystem
from studio.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_marginal_plant_is_analyzed_with_an_undefined_h2_norm(capsys):
    """Used to exit 1 with a singular Lyapunov equation; an undefined norm is a result."""
    code, out, err = run(capsys, "analyze", "mathieu", "--param", "a=2", "--param", "q=0.2", "--param", "damping=0", "--json")
    assert code == 0, err
    doc = json.loads(out)
    fl = doc["floquet"]
    assert set(fl) >= {"multipliers", "exponents", "spectral_radius", "stable", "stability"}
    assert fl["stability"] == "marginal" and fl["spectral_radius"] == pytest.approx(1.0, abs=1e-12)
    assert doc["h2_norm"] is None and "unit circle" in doc["h2_reason"]
    code, out, err = run(capsys, "analyze", "mathieu", "--param", "a=2", "--param", "q=0.2", "--param", "damping=0")
    assert code == 0 and "marginal" in out and "H2 norm: undefined (not asymptotically stable" in out


@pytest.mark.parametrize("params, stability", [(["a=1", "q=0.2", "damping=0"], "unstable"), (["damping=0.3"], "asymptotic")])
def test_stability_class_and_h2_reason_only_when_null(capsys, params, stability):
    argv = ["analyze", "mathieu", *[x for p in params for x in ("--param", p)], "--json"]
    code, out, err = run(capsys, *argv)
    assert code == 0, err
    doc = json.loads(out)
    assert doc["floquet"]["stability"] == stability
    assert (doc["h2_norm"] is None) == ("h2_reason" in doc) == (stability != "asymptotic")


def test_rtol_and_intervals_reach_floquet_and_h2(capsys):
    code, out, err = run(capsys, "analyze", "mathieu", "--param", "a=2", "--rtol", "1e-8", "--intervals", "5", "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["settings"]["rtol"] == 1e-8 and doc["settings"]["intervals"] == 5 and doc["floquet"]["factors"] == 5
    code, out2, _ = run(capsys, "analyze", "mathieu", "--param", "a=2", "--json")
    ref = json.loads(out2)
    assert doc["h2_norm"] == pytest.approx(ref["h2_norm"], rel=1e-6)
    assert doc["floquet"]["spectral_radius"] == pytest.approx(ref["floquet"]["spectral_radius"], rel=1e-7)


@pytest.mark.parametrize(
    "argv, flag",
    [
        (["analyze", "mathieu", "--rtol", "0"], "--rtol"),
        (["analyze", "mathieu", "--rtol", "2"], "--rtol"),
        (["analyze", "mathieu", "--intervals", "0"], "--intervals"),
        (["analyze", "mathieu", "--breakpoints", "0.5,x"], "--breakpoints"),
        (["analyze", "mathieu", "--intervals", "x"], "--intervals"),
    ],
)
def test_bad_analysis_settings_exit_2_naming_the_flag(capsys, argv, flag):
    code, out, err = run(capsys, *argv)
    lines = err.strip().splitlines()
    assert code == 2 and out == "" and len(lines) == 1 and lines[0].startswith("error:") and flag in lines[0], err


def test_continuous_settings_are_refused_for_a_discrete_plant(tmp_path, capsys):
    import numpy as np

    path = tmp_path / "p.npz"
    np.savez(path, A=0.5 * np.ones((3, 1, 1)))
    for option, value in (("--rtol", "1e-8"), ("--intervals", "4"), ("--breakpoints", "1")):
        code, _, err = run(capsys, "analyze", str(path), option, value)
        assert code == 2 and option in err and "continuous" in err


def _piecewise_module(tmp_path, monkeypatch):
    """A scalar plant whose A(t) jumps at t = 0.3 T (period 1): a module:function PLANT."""
    (tmp_path / "jump_plant_for_test.py").write_text(
        "import numpy as np\n"
        "from periodic import ContinuousPeriodicSystem\n"
        "def plant(low: float = -1.0, high: float = 0.5):\n"
        "    def A(t):\n"
        "        t = np.asarray(t, dtype=float)\n"
        "        return np.where(np.mod(t, 1.0) < 0.3, low, high)[..., None, None] * np.ones((1, 1))\n"
        "    return ContinuousPeriodicSystem(A, np.ones((1, 1)), np.ones((1, 1)), period=1.0)\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    return "jump_plant_for_test:plant"


@pytest.mark.skipif(
    not hasattr(ContinuousPeriodicSystem, "with_breakpoints"), reason="ContinuousPeriodicSystem.with_breakpoints not available"
)
def test_breakpoints_make_a_jump_exact(tmp_path, monkeypatch, capsys):
    """mu = exp(0.3 * low + 0.7 * high) exactly when the grid has the jump at t = 0.3."""
    plant = _piecewise_module(tmp_path, monkeypatch)
    code, out, err = run(capsys, "analyze", plant, "--breakpoints", "0.3", "--json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["settings"]["breakpoints"] == [0.3]
    mu = doc["floquet"]["multipliers"][0]
    assert mu[0] == pytest.approx(math.exp(0.3 * -1.0 + 0.7 * 0.5), rel=1e-11) and mu[1] == 0.0
    # the stable scalar loop x' = -x (low = high = -1): H2^2 = mean of C L C' = 1/2
    code, out, err = run(capsys, "analyze", plant, "--param", "high=-1", "--breakpoints", "0.3", "--json")
    assert json.loads(out)["h2_norm"] == pytest.approx(math.sqrt(0.5), rel=1e-10)

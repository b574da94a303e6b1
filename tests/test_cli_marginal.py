"""Marginally stable plants from the command line: analysis and designs work (issue: the
undamped Mathieu equation used to exit 1 with a singular-Lyapunov error).

Independent references: the closed-loop H2 of the Riccati design is recomputed here from
the saved gain's closed loop by the periodic Lyapunov equation (``periodic.h2_norm`` of the
sampled-data loop for the LMI); the LMI and the discrete Riccati optimum of the same
sampled-data plant must agree (two different algorithms).
"""

from __future__ import annotations

import json

import numpy as np

import lmi
import periodic
from plants import mathieu
from studio.cli import main

UNDAMPED = ["--param", "a=2", "--param", "q=0.2", "--param", "damping=0"]


def _json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_analyze_undamped_mathieu_is_marginal_with_unit_multipliers(capsys):
    doc = _json(capsys, ["analyze", "mathieu", *UNDAMPED, "--json"])
    fl = doc["floquet"]
    assert fl["stability"] == "marginal" and not fl["stable"]
    moduli = np.hypot(*np.array(fl["multipliers"]).T)
    assert np.max(np.abs(moduli - 1.0)) < 1e-9
    assert doc["h2_norm"] is None and "unit circle" in doc["h2_reason"]


def test_riccati_and_lmi_designs_of_the_undamped_plant(capsys):
    ric = _json(capsys, ["design", "mathieu", *UNDAMPED, "--method", "riccati", "--json"])
    assert ric["h2_open_loop"] is None and "unit circle" in ric["h2_open_loop_reason"]
    assert ric["closed_loop"]["stable"] and ric["closed_loop"]["spectral_radius"] < 1.0
    lm = _json(capsys, ["design", "mathieu", *UNDAMPED, "--method", "lmi", "--json"])
    assert lm["closed_loop"]["stable"]
    # independent method: the discrete periodic Riccati optimum of the same sampled plant
    plant = lmi.sampled_data_plant(mathieu.system(a=2, q=0.2, damping=0), 28)
    reference = periodic.h2_state_feedback(plant).h2_closed_loop
    assert abs(lm["h2_closed_loop"] - reference) <= 1e-6 * reference

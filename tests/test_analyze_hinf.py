"""``pstudio analyze --hinf``: the proved bracket in the JSON, and nulls with a reason.

Expected values come from an independent method: the discrete periodic plant is lifted
(:func:`periodic.transforms.lifting.lift`) and the lifted LTI frequency response is swept
densely and refined with a bounded scalar search.
"""

from __future__ import annotations

import json

import numpy as np
import scipy.optimize as so

from periodic import DiscretePeriodicSystem
from periodic.transforms.lifting import lift
from studio.cli import main


def _plant(tmp_path):
    rng = np.random.default_rng(7)
    N, n = 4, 3
    A = 0.5 * rng.standard_normal((N, n, n)) / np.sqrt(n)
    B = rng.standard_normal((N, n, 2))
    C = rng.standard_normal((N, 2, n))
    path = tmp_path / "plant.npz"
    np.savez(path, A=A, B=B, C=C)
    return path, DiscretePeriodicSystem(A, B, C)


def _lifted_norm(system) -> float:
    L = lift(system)
    A, B, C, D = (np.asarray(M) for M in (L.A, L.B, L.C, L.D))

    def sigma(theta):
        G = C @ np.linalg.solve(np.exp(1j * theta) * np.eye(A.shape[0]) - A, B) + D
        return np.linalg.norm(G, 2)

    grid = np.linspace(0.0, np.pi, 2001)
    values = [sigma(t) for t in grid]
    i = int(np.argmax(values))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    best = so.minimize_scalar(lambda t: -sigma(t), bounds=(lo, hi), method="bounded", options={"xatol": 1e-12})
    return max(values[i], -best.fun)


def test_analyze_hinf_json_brackets_the_lifted_norm(tmp_path, capsys):
    path, system = _plant(tmp_path)
    assert main(["analyze", str(path), "--hinf", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    h = doc["hinf"]
    reference = _lifted_norm(system)
    assert h["lower"] <= h["norm"] <= h["upper"]
    assert (h["upper"] - h["lower"]) / h["norm"] < 1e-8
    assert abs(h["norm"] - reference) <= 1e-8 * reference
    assert 0.0 <= h["peak_frequency"] <= np.pi


def test_analyze_hinf_of_a_marginal_plant_is_null_with_a_reason(capsys):
    argv = ["analyze", "mathieu", "--param", "a=2", "--param", "q=0.2", "--param", "damping=0", "--hinf", "--json"]
    assert main(argv) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["floquet"]["stability"] == "marginal"
    assert doc["hinf"]["norm"] is None and "marginal" in doc["hinf"]["reason"]
    assert doc["h2_norm"] is None and doc["h2_reason"]

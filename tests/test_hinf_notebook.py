"""notebooks/rotor_blade_hinf.ipynb runs end to end, and its designs check out by independent methods.

The notebook is executed once (nbclient, a per-cell timeout, no total-time assertion: speed
belongs to ``benchmarks/``) with one extra cell appended that saves its gains and certified
brackets.  The tests then rebuild the closed loops on the sampled-data rotor blade (in the
plant's own units) and recompute every figure with methods that
share no code with the notebook's certificates: the time-lifted LTI system formed by products (Meyer & Burrus 1975;
N = 4 keeps them accurate), its H2 norm from a dense discrete Lyapunov equation (SciPy),
its H-infinity norm by a dense frequency grid refined by bounded scalar maximization of
:math:`\\sigma_{\\max}(G_L(e^{i\\theta}))`, stability from the eigenvalues of the monodromy
product, and the H2 optimum from the periodic Riccati equation (Bittanti & Colaneri 2009).
"""

from pathlib import Path

import nbformat
import numpy as np
import pytest
import scipy.linalg as sla
from nbclient import NotebookClient
from scipy.optimize import minimize_scalar

from lmi.design.sampled_data import sampled_data_plant
from periodic import DiscretePeriodicSystem
from periodic.design.h2_feedback import h2_state_feedback
from plants import rotor_blade

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "rotor_blade_hinf.ipynb"
CELL_TIMEOUT_S = 600
DESIGNS = ("H2", "H-inf", "mixed")

#: Appended to the notebook: its gains, levels (plant units) and brackets.
DUMP = """
np.savez(
    {path!r}, N=N, gamma_max=gamma_max, gamma_lmi=gamma_lmi,
    K_H2=h2_design.controller["K"], K_Hinf=hinf_design.controller["K"], K_mixed=mixed_design.controller["K"],
    K_region=region_design.controller["K"], r_region=r_region,
    lower=np.array([rows[k]["hinf"].lower for k in {designs!r}]),
    upper=np.array([rows[k]["hinf"].upper for k in {designs!r}]),
    design_upper=hinf_design.hinf.upper,
    worst_U=rows["H-inf"]["hinf"].worst_case_input.U, worst_theta=rows["H-inf"]["hinf"].worst_case_input.frequency,
    worst_gain=rows["H-inf"]["hinf"].worst_case_input.gain,
)
"""


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    """The executed notebook, its saved figures, and the closed loops rebuilt in plant units."""
    out = tmp_path_factory.mktemp("hinf_notebook")
    dump = out / "designs.npz"
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nb.cells.append(nbformat.v4.new_code_cell(DUMP.format(path=str(dump), designs=DESIGNS)))
    with pytest.MonkeyPatch.context() as mp:  # figures as inline PNG outputs, whatever the caller's backend
        mp.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
        NotebookClient(nb, timeout=CELL_TIMEOUT_S, kernel_name="python3", resources={"metadata": {"path": str(out)}}).execute()
    data = dict(np.load(dump))
    plant = sampled_data_plant(rotor_blade.system(), int(data["N"]))
    gains = {"H2": data["K_H2"], "H-inf": data["K_Hinf"], "mixed": data["K_mixed"], "region": data["K_region"]}
    loops = {k: _closed_loop(plant, K) for k, K in gains.items()}
    return nb, data, plant, loops


def _closed_loop(plant: DiscretePeriodicSystem, K: np.ndarray):
    """(A + B2 K, B1, C1 + D12 K, D11) written out here, in the plant's own units."""
    return plant.A + plant.B2 @ K, plant.B1, plant.C1 + plant.D12 @ K, plant.D11


def _lifted(A, B, C, D):
    r"""Lifted :math:`(\Phi, B_L, C_L, D_L)` by products: input block l is :math:`w_l`, output block i is :math:`z_i`."""
    N, n, m = B.shape
    p = C.shape[1]

    def transition(i, j):  # Phi(i, j) = A_{i-1} ... A_j
        out = np.eye(n)
        for k in range(j, i):
            out = A[k] @ out
        return out

    Phi = transition(N, 0)
    BL = np.hstack([transition(N, l + 1) @ B[l] for l in range(N)])
    CL = np.vstack([C[i] @ transition(i, 0) for i in range(N)])
    DL = np.zeros((N * p, N * m))
    for i in range(N):
        for l in range(i + 1):
            DL[i * p:(i + 1) * p, l * m:(l + 1) * m] = D[i] if i == l else C[i] @ transition(i, l + 1) @ B[l]
    return Phi, BL, CL, DL


def _h2_lifted(loop) -> float:
    """H2 norm of the lifted LTI system (= the periodic sum-convention H2 norm), dense Lyapunov."""
    Phi, BL, CL, DL = _lifted(*loop)
    P = sla.solve_discrete_lyapunov(Phi, BL @ BL.T)
    return float(np.sqrt(np.trace(CL @ P @ CL.T) + np.sum(DL**2)))


def _response(lifted, theta: float) -> np.ndarray:
    Phi, BL, CL, DL = lifted
    return DL + CL @ np.linalg.solve(np.exp(1j * theta) * np.eye(Phi.shape[0]) - Phi, BL)


def _hinf_grid(loop, points: int = 1500) -> float:
    """max over [0, pi] of sigma_max(G_L): dense grid, then bounded Brent maximization around the best points."""
    lifted = _lifted(*loop)
    sigma = lambda t: float(np.linalg.svd(_response(lifted, t), compute_uv=False)[0])  # noqa: E731
    grid = np.linspace(0.0, np.pi, points)
    values = np.array([sigma(t) for t in grid])
    best = float(values.max())
    h = grid[1] - grid[0]
    for i in np.argsort(values)[-3:]:
        res = minimize_scalar(lambda t: -sigma(t), bounds=(max(grid[i] - h, 0.0), min(grid[i] + h, np.pi)),
                              method="bounded", options={"xatol": 1e-12})
        best = max(best, -float(res.fun))
    return best


def test_notebook_is_stored_without_outputs():
    """Committed clean (house rule of notebooks/): no outputs, no execution counts."""
    nb = nbformat.read(NOTEBOOK, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(not c.get("outputs") and c.get("execution_count") is None for c in code)


def test_notebook_runs_clean_and_its_checks_pass(executed):
    """No error output, the three figures are drawn, and the notebook's own check list shows no FAIL."""
    nb = executed[0]
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    assert sum("image/png" in o.get("data", {}) for o in outputs) == 3
    text = "\n".join(o.get("text", "") for o in outputs)
    verdicts = [line[:4] for line in text.splitlines() if line.startswith(("OK  ", "FAIL"))]
    assert len(verdicts) >= 5 and set(verdicts) == {"OK  "}


def test_h2_design_is_the_riccati_optimum(executed):
    """The H2 design's H2 norm (lifted dense Lyapunov) equals the periodic Riccati optimum of the sampled-data problem to 1e-6.

    Independent methods: the notebook's gain comes from an LMI solved by Clarabel; the optimum
    here from the periodic Riccati equation of the plant in its own units; the norm of the
    notebook's loop from the lifted system, not from the periodic Lyapunov solver.
    """
    _, _, plant, loops = executed
    optimum = h2_state_feedback(plant).objective
    assert abs(_h2_lifted(loops["H2"]) / optimum - 1) <= 1e-6


def test_every_closed_loop_is_stable(executed):
    """Eigenvalues of the monodromy product A_{N-1}...A_0 of each closed loop lie inside the unit circle.

    The region design's lie in |mu| <= r (1 + 1e-6), the bound its LMI imposes.
    """
    radius = {name: np.max(np.abs(np.linalg.eigvals(_lifted(*loop)[0]))) for name, loop in executed[3].items()}
    assert all(rho < 1.0 for rho in radius.values()), radius
    assert radius["region"] <= float(executed[1]["r_region"]) * (1 + 1e-6)


def test_mixed_lies_between_the_pure_designs(executed):
    """Mixed design between the pure ones on both norms (lifted Lyapunov H2, grid-and-refine H-infinity).

    Lower ends are theorems up to the solver's tolerance (no loop beats the H2 or the
    H-infinity optimum); the upper ends are what the mixed design achieves on this plant
    (H-infinity: certified by its gamma_max, chosen below the H2 design's norm).
    """
    loops = executed[3]
    h2 = {k: _h2_lifted(loops[k]) for k in DESIGNS}
    hinf = {k: _hinf_grid(loops[k]) for k in DESIGNS}
    tol = 1e-6
    assert h2["H2"] * (1 - tol) <= h2["mixed"] <= h2["H-inf"] * (1 + tol)
    assert hinf["H-inf"] * (1 - tol) <= hinf["mixed"] <= hinf["H2"] * (1 + tol)
    assert hinf["mixed"] <= float(executed[1]["gamma_max"]) * (1 + tol)


def test_hinf_brackets_agree_with_an_independent_peak_search(executed):
    """Each certified bracket [lower, upper] contains the peak found by the grid search, to 1e-6.

    The H-infinity design's certified upper bound is at most its LMI gamma (1 + 1e-6), and its
    worst-case input attains the lower bound on the lifted response formed here by products.
    """
    data, loops = executed[1], executed[3]
    for name, lower, upper in zip(DESIGNS, data["lower"], data["upper"]):
        peak = _hinf_grid(loops[name])
        assert lower * (1 - 1e-6) <= peak <= upper * (1 + 1e-9), name
    assert float(data["design_upper"]) <= float(data["gamma_lmi"]) * (1 + 1e-6)
    G = _response(_lifted(*loops["H-inf"]), float(data["worst_theta"]))
    U = data["worst_U"].reshape(-1)
    gain = np.linalg.norm(G @ U) / np.linalg.norm(U)
    assert abs(gain / float(data["worst_gain"]) - 1) <= 1e-9

"""notebooks/robustness_sweep.ipynb runs end to end on its small grid (PSTUDIO_NOTEBOOK_GRID=small)."""

import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "robustness_sweep.ipynb"


def test_notebook_is_stored_without_outputs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert all(not c.get("outputs") and c.get("execution_count") is None for c in nb.cells if c.cell_type == "code")


def test_notebook_runs_on_the_small_grid(tmp_path, monkeypatch):
    monkeypatch.setenv("PSTUDIO_NOTEBOOK_GRID", "small")
    monkeypatch.setenv("PSTUDIO_NOTEBOOK_OUT", str(tmp_path / "out"))
    monkeypatch.setenv("MPLBACKEND", "Agg")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    start = time.perf_counter()
    NotebookClient(nb, timeout=120, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    assert time.perf_counter() - start < 60
    text = "\n".join(
        o.get("text", "") + str(o.get("data", {}).get("text/plain", ""))
        for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
    )
    assert "small" in text and "max ||x(t)|| / rho_bar(t)" in text and "fraction_stable" in text
    images = sum("image/png" in o.get("data", {}) for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []))
    assert images == 6  # surface, zoom, region, bound, two noise responses
    for name in ("sweep/sweep.nc", "sweep/gamma_surface.png", "trajectory_bound.png", "montecarlo/montecarlo.nc"):
        assert (tmp_path / "out" / name).is_file()

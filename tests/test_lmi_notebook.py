"""The Riccati-vs-LMI notebook runs end to end (nbclient) and is committed without outputs.

Its run time is not asserted (it depends on the machine and its load; speed belongs to
``benchmarks/``): a cell that runs longer than ``CELL_TIMEOUT_S`` fails the test.
"""

from pathlib import Path

import nbformat
from nbclient import NotebookClient

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "riccati_vs_lmi.ipynb"
CELL_TIMEOUT_S = 900


def test_riccati_vs_lmi_notebook_executes():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(not c.get("outputs") and c.get("execution_count") is None for c in code)
    client = NotebookClient(nb, timeout=CELL_TIMEOUT_S, kernel_name="python3", resources={"metadata": {"path": str(NOTEBOOK.parent)}})
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors

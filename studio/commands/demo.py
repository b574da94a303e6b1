"""``pstudio demo``: the studio's main job, written as a report folder (Markdown + PNG).

:func:`run` runs :func:`studio.workflows.demo.run_demo` with progress on ``progress``
(stderr for the command line) and returns ``{"report": path}``; :func:`print_result`
names the report on stderr (stdout stays empty).
"""

from __future__ import annotations

import sys

__all__ = ["run", "print_result"]


def run(out="report", *, progress=None) -> dict:
    """Write the demo report into the folder ``out``; return ``{"report": path of README.md}``."""
    from studio.workflows.demo import run_demo

    return {"report": str(run_demo(out, progress=sys.stderr if progress is None else progress))}


def print_result(r: dict) -> None:
    """Name the report (on stderr, like the progress lines)."""
    print(f"report written to {r['report']}", file=sys.stderr)

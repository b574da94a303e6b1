"""The LMI section of the demo report (quick settings): what its tables claim holds.

Checked from the report's own rows, each pair computed by independent methods: LMI vs the
discrete Riccati solution of the same sampled-data plant, certified vs guaranteed H2 at
each corner (periodic Lyapunov equation vs the LMI bound).
"""

import io
import re

import pytest

from studio.workflows.lmi_report import lmi_report_section


def _table(lines, header):
    start = next(i for i, l in enumerate(lines) if l.startswith(header))
    rows = []
    for l in lines[start + 2:]:
        if not l.startswith("|"):
            break
        rows.append([c.strip() for c in l.strip("|").split("|")])
    return rows


def test_quick_lmi_section(tmp_path):
    log = io.StringIO()
    lines = lmi_report_section(tmp_path, log, quick=True)
    assert (tmp_path / "rotor_blade_lmi.png").stat().st_size > 10_000
    conv = _table(lines, "| N | LMI")
    assert [int(r[0]) for r in conv] == [4, 8]
    gaps = []
    for r in conv:
        assert float(r[1]) == pytest.approx(float(r[2]), rel=1e-6)  # LMI = discrete Riccati
        gaps.append(float(r[3].rstrip(" %")))
    assert 0 < gaps[1] < gaps[0]  # the ZOH loss shrinks with N
    corners = _table(lines, "| corner")
    assert len(corners) == 4
    for r in corners:
        assert float(r[1]) <= float(r[2]) * (1 + 1e-6) and float(r[3]) < 1
    grid = _table(lines, "| gain |")
    assert [r[0] for r in grid] == ["robust", "nominal"]
    worst = float(re.match(r"([\d.]+)", grid[0][3]).group(1))
    assert worst >= max(float(r[1]) for r in corners) * (1 - 1e-6)  # corners are grid points
    assert "rotor-blade robust LMI" in log.getvalue()
    var = _table(lines, "| design | mean-square control")
    (v0, h_free), (v1, h_bounded) = [(float(r[1].split()[0]), float(r[2])) for r in var]
    assert v1 <= 0.5 * v0 * (1 + 1e-5) and h_bounded > h_free

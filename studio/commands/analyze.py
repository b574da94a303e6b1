"""The ``analyze`` job: Floquet multipliers/exponents and the open-loop H2 norm."""

from __future__ import annotations

import math
import time

from periodic import ContinuousPeriodicSystem
from periodic.analysis.h2 import continuous_h2_norm
from periodic.analysis.floquet import floquet
from periodic.analysis.h2 import h2_norm

__all__ = ["analyze"]


def _finite_or_none(x: float):
    return float(x) if math.isfinite(x) else None


def analyze(system, *, rtol: float = 1e-12) -> dict:
    """Analysis summary with the keys of the ``pstudio analyze --json`` contract.

    The H2 norm is that of the w -> z channel with u = 0 for a generalized plant, else
    of the whole system; ``None`` when undefined (unstable, or a continuous feedthrough).
    It is computed from the controllability and the observability gramian and both
    are reported (``h2_norm_observability``) as a check.
    """
    t0 = time.perf_counter()
    fl = floquet(system, rtol=rtol) if isinstance(system, ContinuousPeriodicSystem) else floquet(system)
    t_floquet = time.perf_counter() - t0
    channel = system.performance_channel() if system.ncon else system
    t1 = time.perf_counter()
    if isinstance(system, ContinuousPeriodicSystem):
        h2 = continuous_h2_norm(channel, gramian="both", rtol=rtol)
    else:
        h2 = h2_norm(channel, gramian="both")
    t_h2 = time.perf_counter() - t1
    return {
        "time": system.time,
        "period": system.period,
        "n_states": system.n_states,
        "floquet": fl.to_dict(),
        "h2_norm": _finite_or_none(h2.controllability),
        "h2_norm_observability": _finite_or_none(h2.observability),
        "timing_s": {"floquet": t_floquet, "h2": t_h2},
    }

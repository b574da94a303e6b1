r"""Divergence test of the nonlinear Bo105 closed loop: does the run settle, and how fast does it grow?

A closed loop whose voltage stays below a threshold for 30 revolutions is not thereby stable:
a mode with multiplier 1.02 per revolution grows only by 1.8 in 30 revolutions.  This test
runs the nonlinear loop of :func:`studio.workflows.bo105.closed_loop.simulate_closed_loop` for
(at least) 100 revolutions and measures the growth of what is left of the transient.

Revolution-to-revolution change
-------------------------------
Let :math:`v_r \in \mathbb R^{28\cdot4}` be the voltages of revolution r at the controller rate
(or, with ``signal="outputs"``, the six sensors of every blade at 140/rev, each divided by its
RMS over the run).  A loop that converges to a periodic orbit has
:math:`\Delta_r = v_{r+1} - v_r \to 0`; near the orbit the loop is linear and

.. math::

    \Delta_r \approx \sum_i c_i\,\mu_i^{\,r}(\mu_i - 1)\,w_i ,

with :math:`\mu_i` the closed-loop Floquet multipliers (per revolution).  The growth rate per
revolution is fitted over the last ``fit_revolutions`` revolutions two ways:

* ``growth_per_rev`` = :math:`\exp(s)`, s the least-squares slope of
  :math:`\log\|\Delta_r\|` against r (simple; a complex pair makes :math:`\|\Delta_r\|`
  oscillate about the geometric trend, which the fit averages);
* ``dominant_multiplier``: the eigenvalue of largest modulus of the least-squares one-revolution
  map :math:`\Delta_{r+1} \approx T\Delta_r` on the leading singular subspace of the
  :math:`\Delta_r` (rank ``rank``; dynamic mode decomposition), which resolves a complex pair.

Classification (``verdict``): ``"unstable"`` when either estimate is >= 1 or the run was
stopped (voltage above ``max_voltage`` or not finite) -- a run that grows is never called
stable; otherwise ``"decaying"``, but only for a run of at least 100 revolutions: a shorter
run that does not grow is ``"not tested for 100 revolutions"`` (:func:`assess_run`; the quick
mode of the workflow).  The changes that fall below ``floor`` (relative to the
largest :math:`\|v_r\|`) are round-off: a run that has converged to its orbit to round-off is
``"decaying"``, fitted on the revolutions before.  The linear prediction of the growth is the
spectral radius of the exact linear loop (:func:`studio.workflows.bo105.exact_loop.loop_stability`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from periodic import InvalidArgumentError

from studio.workflows.bo105 import closed_loop as cl
from studio.workflows.bo105.models import CONTROL_STEPS, DECIMATION, MEASUREMENTS, SIM_STEPS

__all__ = [
    "MIN_REVOLUTIONS",
    "NOT_TESTED",
    "DivergenceResult",
    "revolution_changes",
    "growth_rate",
    "classify",
    "assess_run",
    "divergence_test",
]

#: Shortest run whose verdict may be "decaying".
MIN_REVOLUTIONS = 100
#: Verdict of a shorter run that did not grow: never "stable", never "decaying".
NOT_TESTED = "not tested for 100 revolutions"


class _Ramp:
    """Controller output times a linear ramp from 0 to 1 over the first ``revolutions``."""

    def __init__(self, inner, revolutions: int):
        self.inner, self.steps = inner, max(1, int(revolutions) * CONTROL_STEPS)

    def reset(self):
        self.inner.reset()

    def step(self, j, y):
        return min(1.0, j / self.steps) * self.inner.step(j, y)


def revolution_changes(result: cl.ClosedLoopResult, signal: str = "voltage") -> np.ndarray:
    r""":math:`\Delta_r = v_{r+1} - v_r` (module docstring), shape (whole revolutions - 1, dim)."""
    if signal == "voltage":
        v = np.asarray(result.voltages)[::DECIMATION]  # the held value of each controller step
        per_rev = CONTROL_STEPS
    elif signal == "outputs":
        v = np.asarray(result.blade_outputs)[:, :, : len(MEASUREMENTS)]
        v = v / np.maximum(np.sqrt(np.mean(v**2, axis=0)), 1e-300)
        per_rev = SIM_STEPS
    else:
        raise InvalidArgumentError("signal", f"must be 'voltage' or 'outputs', got {signal!r}")
    revs = v.shape[0] // per_rev
    V = v[: revs * per_rev].reshape(revs, -1)
    return np.diff(V, axis=0), V


def growth_rate(changes: np.ndarray, *, fit_revolutions: int = 40, rank: int = 6, floor: float = 0.0):
    r"""Growth per revolution of the changes :math:`\Delta_r` (module docstring).

    Returns ``(growth_per_rev, dominant_multiplier, (r0, r1))`` with the fit over rows
    r0..r1-1 of ``changes``: the last ``fit_revolutions`` rows whose norm exceeds ``floor``.
    """
    norms = np.linalg.norm(changes, axis=1)
    above = np.flatnonzero(norms > floor)
    if above.size < 3:
        return float("nan"), complex("nan"), (0, 0)
    r1 = int(above[-1]) + 1
    r0 = max(0, r1 - int(fit_revolutions))
    seg = np.arange(r0, r1)
    seg = seg[norms[seg] > floor]
    if seg.size < 3:
        return float("nan"), complex("nan"), (r0, r1)
    slope = np.polyfit(seg, np.log(norms[seg]), 1)[0]
    X, Y = changes[r0 : r1 - 1].T, changes[r0 + 1 : r1].T
    U, S, Wt = np.linalg.svd(X, full_matrices=False)
    q = int(min(rank, np.sum(S > 1e-10 * S[0])))
    T = U[:, :q].T @ Y @ Wt[:q].T / S[:q][None, :]
    ev = np.linalg.eigvals(T)
    dom = complex(ev[np.argmax(np.abs(ev))])
    return float(np.exp(slope)), dom, (r0, r1)


def classify(growth_per_rev: float, dominant_multiplier: complex, stopped_at, *, converged: bool = False) -> str:
    """``"unstable"`` or ``"decaying"`` (module docstring): a run that grows or was stopped is never stable.

    ``converged``: the changes fell to round-off before the fit window (nothing left to
    fit: ``"decaying"`` when the growth cannot be estimated).
    """
    if stopped_at is not None:
        return "unstable"
    g, m = float(growth_per_rev), abs(complex(dominant_multiplier))
    if not (np.isfinite(g) or np.isfinite(m)):
        return "decaying" if converged else "unstable"
    if (np.isfinite(g) and g >= 1.0) or (np.isfinite(m) and m >= 1.0):
        return "unstable"
    return "decaying"


@dataclass(frozen=True, eq=False)
class DivergenceResult:
    """The divergence test of one controller on one aerodynamic model (module docstring).

    ``changes`` the norms :math:`\\|\\Delta_r\\|`, ``fit`` the fitted rows (r0, r1),
    ``stopped_at`` the controller step where the run was stopped (None: ran to the end).
    """

    verdict: str
    growth_per_rev: float
    dominant_multiplier: complex
    changes: np.ndarray
    fit: tuple
    revolutions: int
    signal: str
    stopped_at: int | None
    time_s: float
    result: cl.ClosedLoopResult = field(repr=False)

    def to_dict(self) -> dict:
        return {
            "verdict": self.verdict,
            "growth_per_rev": self.growth_per_rev,
            "dominant_multiplier": [self.dominant_multiplier.real, self.dominant_multiplier.imag],
            "dominant_multiplier_modulus": abs(self.dominant_multiplier),
            "fit_revolutions": list(self.fit),
            "revolutions": self.revolutions,
            "signal": self.signal,
            "stopped_at": self.stopped_at,
            "time_s": self.time_s,
        }


def divergence_test(
    trim_result,
    controller,
    revolutions: int = 100,
    *,
    aero: str | None = None,
    signal: str = "voltage",
    fit_revolutions: int = 40,
    rank: int = 6,
    fade_in: int = 0,
    max_voltage: float = 1.0e5,
    floor: float = 1e-10,
) -> DivergenceResult:
    """Run the nonlinear closed loop ``revolutions`` revolutions and classify its growth (module docstring).

    Parameters
    ----------
    trim_result : plants.bo105.TrimResult
        Trim at 140 samples per revolution.
    controller : StaticGainController, DynamicController or None
        None: the open loop (use ``signal="outputs"``; its voltage is zero).
    revolutions : int
        At least 100.
    aero : str, optional
        Aerodynamic model of the run (default: that of the trim).
    signal : {"voltage", "outputs"}
    fit_revolutions, rank : int
        Fit window and DMD rank (:func:`growth_rate`).
    fade_in : int
        Revolutions of a linear ramp on the controller output (0: switched on at psi = 0,
        as in the exact linear loop).
    max_voltage : float
        The run is stopped (and reported unstable) above this voltage.
    floor : float
        Round-off floor of the changes, relative to the largest revolution vector.
    """
    if isinstance(revolutions, bool) or int(revolutions) != revolutions or revolutions < MIN_REVOLUTIONS:
        raise InvalidArgumentError("revolutions", f"must be an integer >= {MIN_REVOLUTIONS}, got {revolutions!r}")
    if isinstance(fit_revolutions, bool) or int(fit_revolutions) != fit_revolutions or not 5 <= fit_revolutions < revolutions:
        raise InvalidArgumentError("fit_revolutions", f"must be an integer in [5, revolutions), got {fit_revolutions!r}")
    if signal == "voltage" and controller is None:
        raise InvalidArgumentError("signal", "the open loop has no voltage: use signal='outputs'")
    t0 = time.perf_counter()
    ctrl = controller if (controller is None or fade_in <= 0) else _Ramp(controller, fade_in)
    res = cl.simulate_closed_loop(trim_result, ctrl, int(revolutions), aero=aero, max_voltage=max_voltage)
    out = assess_run(res, int(revolutions), signal=signal, fit_revolutions=fit_revolutions, rank=rank, floor=floor)
    return replace(out, time_s=time.perf_counter() - t0)


def assess_run(result: cl.ClosedLoopResult, revolutions: int, *, signal: str = "voltage", fit_revolutions: int = 40,
               rank: int = 6, floor: float = 1e-10) -> DivergenceResult:
    """Growth per revolution and verdict of a finished closed-loop run (module docstring).

    Parameters
    ----------
    result : studio.workflows.bo105.closed_loop.ClosedLoopResult
        The run (e.g. one of :func:`studio.workflows.bo105.closed_loop.simulate_closed_loops`).
    revolutions : int
        The revolutions the run was asked for (a stopped run has fewer).
    signal, fit_revolutions, rank, floor
        As in :func:`divergence_test`; ``fit_revolutions`` is capped at the revolutions
        recorded minus two.

    Returns
    -------
    DivergenceResult
        Verdict ``"unstable"`` (growth >= 1 or stopped), ``"decaying"`` (a run of at least
        ``MIN_REVOLUTIONS``) or ``NOT_TESTED`` (a shorter run that did not grow);
        ``time_s`` is 0 (the run was timed by its caller).
    """
    if isinstance(revolutions, bool) or int(revolutions) != revolutions or revolutions < 1:
        raise InvalidArgumentError("revolutions", f"must be a positive integer, got {revolutions!r}")
    dV, V = revolution_changes(result, signal)
    norms = np.linalg.norm(dV, axis=1)
    scale = float(np.max(np.linalg.norm(V, axis=1))) if V.size else 0.0
    fit_revs = max(3, min(int(fit_revolutions), norms.size))
    g, dom, fit = growth_rate(dV, fit_revolutions=fit_revs, rank=rank, floor=floor * scale)
    stopped = result.diverged_at
    verdict = classify(g, dom, stopped, converged=bool(norms.size) and bool(np.all(norms[-5:] <= floor * scale)))
    if verdict == "decaying" and int(revolutions) < MIN_REVOLUTIONS:
        verdict = NOT_TESTED
    return DivergenceResult(verdict, g, dom, norms, fit, int(revolutions), signal, stopped, 0.0, result)

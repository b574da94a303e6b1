"""``pstudio analyze``: Floquet multipliers, exponents, stability class and the open-loop H2 norm.

:func:`run` builds the plant and returns the JSON document of DESIGN.md (``time``,
``period``, ``n_states``, ``floquet`` = {multipliers, exponents, spectral_radius, stable,
stability}, ``h2_norm`` with ``h2_reason`` when it is undefined); :func:`print_result`
is the human summary.  The analysis never fails because a norm is undefined: an
unstable or marginal plant, or white noise through a continuous feedthrough, gives
``h2_norm = null`` and the reason (:func:`periodic.analysis.h2.h2_undefined_reason`).

Continuous-time settings: ``rtol`` (relative accuracy of the transition factors, default
1e-12), ``intervals`` (number K of monodromy factors, default from the frozen-time
stiffness) and ``breakpoints`` (times in [0, T) where A(t), B(t), C(t) or D(t) jump or
kink; the integration grid includes them, ``system.with_breakpoints(times)``), used by
both :func:`periodic.analysis.floquet.floquet` and
:func:`periodic.analysis.h2.continuous_h2_norm`.
"""

from __future__ import annotations

import math
import time

from periodic import ContinuousPeriodicSystem, InvalidArgumentError
from periodic.validation import positive_integer, positive_number

__all__ = ["DEFAULT_RTOL", "analyze", "run", "print_result"]

#: Relative accuracy of the transition factors when none is given.
DEFAULT_RTOL = 1e-12


def _finite_or_none(x: float):
    return float(x) if math.isfinite(x) else None


def analyze(system, *, rtol: float | None = None, intervals: int | None = None, hinf: bool = False) -> dict:
    """Analysis summary with the keys of the ``pstudio analyze --json`` contract.

    Parameters
    ----------
    system : ContinuousPeriodicSystem or DiscretePeriodicSystem
        For a generalized plant the H2 norm is that of the w -> z channel with u = 0,
        else of the whole system.
    rtol : float, optional
        Continuous time: relative accuracy of the transition factors (default 1e-12).
    intervals : int, optional
        Continuous time: number K of monodromy factors (and of the H2 integration grid).
    hinf : bool
        Also compute the H∞ norm of the same channel (:func:`periodic.analysis.hinf.hinf_norm`):
        ``hinf`` = {``norm``, ``lower``, ``upper`` (a proved bracket), ``peak_frequency``, ...};
        null values with ``reason`` when the norm is not finite or cannot be computed.

    Returns
    -------
    dict
        ``floquet`` adds ``stability`` ("asymptotic", "marginal" or "unstable",
        :attr:`periodic.analysis.floquet.FloquetResult.stability`) to the Floquet summary;
        ``h2_norm`` (from the controllability gramian; ``h2_norm_observability`` from the
        observability gramian, as a check) is ``None`` with ``h2_reason`` when undefined.

    Raises
    ------
    InvalidArgumentError
        Naming ``rtol`` or ``intervals``: a bad value, or given for a discrete plant.
    """
    from periodic.analysis.floquet import floquet
    from periodic.analysis.h2 import continuous_h2_norm, h2_norm, h2_undefined_reason
    from periodic.equations.discrete_lyapunov import SingularLyapunovError

    continuous = isinstance(system, ContinuousPeriodicSystem)
    if not continuous:
        for name, value in (("rtol", rtol), ("intervals", intervals)):
            if value is not None:
                raise InvalidArgumentError(name, "applies to continuous-time plants only")
    rtol = DEFAULT_RTOL if rtol is None else positive_number("rtol", rtol)
    if not rtol < 1.0:
        raise InvalidArgumentError("rtol", f"must be below 1, got {rtol!r}")
    if intervals is not None:
        intervals = positive_integer("intervals", intervals)

    t0 = time.perf_counter()
    fl = floquet(system, rtol=rtol, intervals=intervals) if continuous else floquet(system)
    t_floquet = time.perf_counter() - t0
    channel = system.performance_channel() if system.ncon else system  # the same A(t): the same multipliers
    t1 = time.perf_counter()
    reason = h2_undefined_reason(channel, fl)
    h2 = h2_obs = None
    if reason is None:
        try:
            if continuous:
                norms = continuous_h2_norm(channel, gramian="both", rtol=rtol, intervals=intervals)
            else:
                norms = h2_norm(channel, gramian="both")
        except SingularLyapunovError as exc:  # reciprocal multipliers: the gramian does not exist
            reason = f"the periodic Lyapunov equation of the gramian is singular ({exc})"
        else:
            h2, h2_obs = _finite_or_none(norms.controllability), _finite_or_none(norms.observability)
            if h2 is None:
                reason = "the H2 norm is infinite"
    t_h2 = time.perf_counter() - t1
    summary = fl.to_dict()
    summary["stability"] = fl.stability
    doc = {
        "time": system.time,
        "period": system.period,
        "n_states": system.n_states,
        "floquet": summary,
        "h2_norm": h2,
        "h2_norm_observability": h2_obs,
    }
    if h2 is None:
        doc["h2_reason"] = reason
    if continuous:
        doc["settings"] = {"rtol": rtol, "intervals": fl.factors, "breakpoints": list(getattr(system, "breakpoints", ()))}
    doc["timing_s"] = {"floquet": t_floquet, "h2": t_h2}
    if hinf:
        t2 = time.perf_counter()
        doc["hinf"] = _hinf_summary(channel, fl, rtol if continuous else None, intervals)
        doc["timing_s"]["hinf"] = time.perf_counter() - t2
    return doc


def _hinf_summary(channel, fl, rtol, intervals) -> dict:
    """The ``hinf`` object: the proved bracket, or nulls with the reason (never an exception)."""
    from periodic.analysis.hinf import hinf_norm
    from periodic.errors import NumericalError

    empty = {"norm": None, "lower": None, "upper": None, "peak_frequency": None}
    if not fl.stable:
        return {**empty, "reason": f"not asymptotically stable ({fl.stability}): the worst-case gain is infinite"}
    options = {} if rtol is None else {"integration_rtol": rtol, "intervals": intervals}
    try:
        return hinf_norm(channel, **options).to_dict()
    except NumericalError as exc:
        return {**empty, "reason": f"not computed: {exc}"}


def run(
    plant: str,
    params: dict | None = None,
    *,
    rtol: float | None = None,
    intervals: int | None = None,
    breakpoints=None,
    hinf: bool = False,
) -> dict:
    """``pstudio analyze PLANT``: build the plant and :func:`analyze` it.

    Parameters
    ----------
    plant : str
        Built-in name, plant file or ``module:function`` (:func:`studio.plant_loader.load_plant`).
    params : dict, optional
        Plant parameters.
    rtol, intervals
        As in :func:`analyze`.
    breakpoints : sequence of float, optional
        Times in [0, T) where the continuous plant's matrices are not smooth; the
        integration grids include them (``system.with_breakpoints(breakpoints)``).
    hinf : bool
        Also the H∞ norm (:func:`analyze`).
    """
    from studio.plant_loader import load_plant

    system = load_plant(plant, params)
    if breakpoints is not None:
        if not isinstance(system, ContinuousPeriodicSystem):
            raise InvalidArgumentError("breakpoints", "apply to continuous-time plants only")
        system = system.with_breakpoints(tuple(breakpoints))
    doc = analyze(system, rtol=rtol, intervals=intervals, hinf=hinf)
    doc["plant"] = plant
    return doc


_STABILITY_WORDS = {
    "asymptotic": "asymptotically stable",
    "marginal": "marginally stable (multipliers on the unit circle, bounded solutions)",
    "unstable": "UNSTABLE",
}


def print_result(r: dict) -> None:
    """Human summary of an ``analyze`` document."""
    unit = "s" if r["time"] == "continuous" else "samples"
    fl = r["floquet"]
    print(f"{r['time']} periodic system, period {r['period']} {unit}, {r['n_states']} states")
    print(f"spectral radius {fl['spectral_radius']:.12g} -> {_STABILITY_WORDS.get(fl['stability'], fl['stability'])}")
    label = "exponent log(mu)/T" if r["time"] == "continuous" else "exponent mu^(1/N)"
    print(f"{'multiplier':>36}   {label}")
    for (mr, mi), (er, ei) in zip(fl["multipliers"], fl["exponents"]):
        print(f"{mr:>17.10g} {mi:+.10g}j   {er:.10g} {ei:+.10g}j")
    h2 = r["h2_norm"]
    print("H2 norm: " + (f"undefined ({r.get('h2_reason')})" if h2 is None else f"{h2:.12g}"))
    print(f"Liouville check: relative error {fl['liouville_error']:.2e}")
    hinf = r.get("hinf")
    if hinf is not None:
        if hinf["norm"] is None:
            print(f"H-infinity norm: undefined ({hinf.get('reason')})")
        else:
            print(
                f"H-infinity norm: {hinf['norm']:.12g}, proved in [{hinf['lower']:.12g}, {hinf['upper']:.12g}], "
                f"peak at {hinf['peak_frequency']:.6g} "
                + ("rad per time unit (Bloch frequency)" if r["time"] == "continuous" else "rad per period (lifted)")
            )
    settings = r.get("settings")
    if settings:
        bps = settings["breakpoints"]
        print(
            f"settings: rtol {settings['rtol']:g}, {settings['intervals']} intervals"
            + (f", breakpoints {', '.join(f'{t:g}' for t in bps)}" if bps else "")
        )

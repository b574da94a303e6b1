r"""Bo105 workflow, step 4: the controllers designed on the identified generalized plant.

Three designs on the generalized plant of Brillante et al. 2016, eq. 3.8 (N = 28):

* :func:`design_h2` -- the periodic H2 compensator from the two periodic Riccati equations
  (:func:`periodic.design.h2_feedback.h2_output_feedback`; Brillante et al. 2016, Sec. 3.2 and
  Appendix), with the control weight R tuned;
* :func:`design_pof` -- periodic static output feedback with one constant 1x6 gain
  (:func:`periodic.design.static_output_feedback.periodic_output_feedback`; Varga & Pieters
  1998; Brillante et al. 2016, Sec. 3.3; Brillante et al. 2015), zero initial gain as in the
  papers for the first R of its grid, R tuned;
* :func:`design_lmi` -- one constant static gain with a worst-case H2 cost over the design- and
  the validation-level generalized plant, by convex--concave LMI steps started at the POF gain
  (what the Riccati methods cannot give), at the POF design's R and weights.

Tuning of R on the exact linearizations (:func:`tune`).  The designs are computed on the
identified model; whether a design is acceptable is judged on the **exact** linearization of
the rotor (:mod:`studio.workflows.bo105.verification`), never on an identified stand-in.
For every R of the method's grid the controller is closed on both exact loops (design and
validation aerodynamics); the linear periodic response of each gives the steady 4/rev hub
loads and voltage.  The R kept is the one with the largest *worst* 4/rev reduction (over both
models and the three loads) among those whose loops have spectral radius below
``robust_margin`` on both linearizations and whose voltage stays within ``voltage_limit``;
when no R qualifies, the one with the smallest largest spectral radius is kept and the report
says so.  The POF design of each further R starts from the gain of the previous one (the
plants differ only in R).  The papers' R = 5000 is in their (unstated) units of W_perf and
voltage and is not comparable.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from periodic import DiscretePeriodicSystem
from periodic.analysis.floquet import floquet
from periodic.design.h2_feedback import h2_output_feedback
from periodic.design.static_output_feedback import periodic_output_feedback
from plants import bo105

from studio.workflows.bo105 import closed_loop as cl
from studio.workflows.bo105 import models as bm
from studio.workflows.bo105.config import WorkflowConfig
from studio.workflows.bo105.results import MODELS, Design, TuningRow
from studio.workflows.bo105.steps import plant_step, progress

__all__ = ["spectral_radius_on", "tune", "design_h2", "design_pof", "design_lmi"]


def spectral_radius_on(model: DiscretePeriodicSystem, controller) -> float:
    r"""Closed-loop spectral radius of ``controller`` (physical units) on a band-passed blade model.

    Static gain: :math:`A + BFC`; dynamic: :math:`[A + BD^cC,\ BC^c;\ B^cC,\ A^c]` (D = 0).
    A secondary figure: the model is identified (no stability claim rests on it).
    """
    A, B, C = model.A, model.B, model.C
    if isinstance(controller, cl.StaticGainController):
        Acl = A + B @ controller.F @ C
    else:
        Ac, Bc, Cc, Dc = controller.Ac, controller.Bc, controller.Cc, controller.Dc
        top = np.concatenate([A + B @ Dc @ C, B @ Cc], axis=2)
        bot = np.concatenate([Bc @ C, Ac], axis=2)
        Acl = np.concatenate([top, bot], axis=1)
    return float(floquet(DiscretePeriodicSystem(Acl)).spectral_radius)


def _rho_on(validation_model, controller) -> float | None:
    return spectral_radius_on(validation_model, controller) if validation_model is not None else None


def _h2_controller(gp: bm.GeneralizedPlant, res) -> cl.DynamicController:
    c = res.controller
    return cl.DynamicController(*gp.physical_dynamic(c["Ac"], c["Bc"], c["Cc"], c["Dc"]))


def _linear_figures(checks: dict, exact_models) -> tuple[float, float]:
    """Worst 4/rev reduction (%) and largest voltage of the linear periodic responses; nan if not stable."""
    worst, peak = math.inf, 0.0
    for aero, chk in checks.items():
        if chk.response is None:
            return math.nan, math.nan
        base = bo105.harmonics(exact_models[aero].orbit.hub, bm.SIM_STEPS, [4])[0]
        worst = min(worst, float(np.min(100.0 * (1.0 - chk.linear_harmonics[0] / base))))
        peak = max(peak, float(chk.linear_peak_voltage))
    return worst, peak


def tune(method: str, designer, grid, exact_models, config: WorkflowConfig, log=None):
    """Design with every R of ``grid`` and keep the best on the exact linearizations (module docstring).

    Parameters
    ----------
    method : str
        "H2" or "POF" (the name in the rows).
    designer : callable
        ``designer(R) -> Design`` on the identified generalized plant with control weight R.
    grid : sequence of float
        Control weights R, V^-2, in the order tried.
    exact_models : studio.workflows.bo105.verification.ExactModels
    config : WorkflowConfig
        ``robust_margin`` (largest spectral radius on either exact loop) and ``voltage_limit``.
    log : text stream, optional

    Returns
    -------
    (Design, list of TuningRow)
        The design kept and one row per R.
    """
    from studio.workflows.bo105.verification import exact_check

    rows, designs = [], []
    for R in grid:
        t0 = time.perf_counter()
        d = designer(R)
        checks = {aero: exact_check(exact_models, aero, d.controller, check_step=False) for aero in MODELS}
        rho = {aero: c.spectral_radius for aero, c in checks.items()}
        worst, peak = _linear_figures(checks, exact_models)
        ok = all(r < config.robust_margin for r in rho.values()) and np.isfinite(peak) and peak <= config.voltage_limit
        rows.append(TuningRow(method, float(R), rho, worst, peak, float(d.result.certificate.h2), bool(ok),
                              time.perf_counter() - t0))
        designs.append(d)
        progress(log, f"{method} R={R:g}: rho exact {rho['design']:.4f} / {rho['validation']:.4f}, worst 4/rev "
                      f"reduction {worst:.1f} %, peak {peak:.1f} V (linear){'' if ok else ', not admissible'}")
    admissible = [i for i, r in enumerate(rows) if r.admissible]
    if admissible:
        best = max(admissible, key=lambda i: rows[i].worst_reduction)
        note = f"R = {rows[best].control_weight:g} kept (largest worst reduction of the admissible R)"
    else:
        best = min(range(len(rows)), key=lambda i: max(rows[i].rho.values()))
        note = (f"no R of the grid met rho < {config.robust_margin} on both exact loops and <= "
                f"{config.voltage_limit:g} V; R = {rows[best].control_weight:g} kept (smallest spectral radius)")
    progress(log, f"{method}: {note}")
    return replace(designs[best], notes=note), rows


def _h2_designer(bandpassed, trim_result, config: WorkflowConfig):
    def design(R):
        gp = plant_step(bandpassed, trim_result, replace(config.weights, control_weight=R))
        res = h2_output_feedback(gp.system)
        return Design("H2", _h2_controller(gp, res), res, R, key="h2")

    return design


def _pof_designer(bandpassed, trim_result, config: WorkflowConfig, log=None):
    last = {"F": None}

    def design(R):
        gp = plant_step(bandpassed, trim_result, replace(config.pof_weights, control_weight=R))
        start = None if last["F"] is None else last["F"][0]
        res = periodic_output_feedback(gp.system, constant=True, max_iter=config.pof_max_iter, initial=start)
        last["F"] = res.controller["F"]
        ctrl = cl.StaticGainController(gp.physical_static_gain(res.controller["F"]))
        progress(log, f"POF R={R:g}: {res.solver['status']} after {res.solver['iterations']} iterations "
                      f"({res.solver['time_s']:.1f} s), certified rho {res.certificate.spectral_radius:.4f}, gain "
                      f"{np.round(ctrl.F[0, 0], 4)} V per (N, m/s^2)")
        return Design("POF", ctrl, res, R, key="pof")

    return design


def design_h2(bandpassed, trim_result, config: WorkflowConfig, validation_model=None, log=None, exact_models=None):
    """Periodic H2 compensator with R tuned over ``config.R_grid`` on the exact linearizations.

    Parameters
    ----------
    bandpassed : DiscretePeriodicSystem
        The band-passed identified design-level blade model.
    trim_result : plants.bo105.TrimResult
        The design trim (its baseline shapes the disturbance filters and normalizes the
        performance weights).
    config : WorkflowConfig
    validation_model : DiscretePeriodicSystem, optional
        The band-passed validation-level identified model: the kept design's closed-loop
        spectral radius on it is recorded as a secondary figure.
    log : text stream, optional
    exact_models : studio.workflows.bo105.verification.ExactModels, optional
        The exact linearizations the tuning judges on; without them the first R of the grid
        is taken untuned.

    Returns
    -------
    (Design, list of TuningRow)
    """
    designer = _h2_designer(bandpassed, trim_result, config)
    if exact_models is None:
        d, rows = designer(config.R_grid[0]), []
    else:
        d, rows = tune("H2", designer, config.R_grid, exact_models, config, log)
    return replace(d, rho_validation_model=_rho_on(validation_model, d.controller)), rows


def design_pof(bandpassed, trim_result, config: WorkflowConfig, validation_model=None, log=None, exact_models=None):
    """Constant 1x6 periodic output feedback (Varga & Pieters 1998) with R tuned over ``config.R_pof_grid``.

    The generalized plant has the POF's own weights, ``config.pof_weights`` (Brillante et al.
    2016 hand-tune the POF's weighting separately from the H2's, Fig. 3.6; here the
    disturbance filters are narrower).  The first R starts from the zero
    gain (as in the papers), each further R from the gain of the previous one.  Parameters
    and returns as in :func:`design_h2`.
    """
    designer = _pof_designer(bandpassed, trim_result, config, log)
    if exact_models is None:
        d, rows = designer(config.R_pof_grid[0]), []
    else:
        d, rows = tune("POF", designer, config.R_pof_grid, exact_models, config, log)
    return replace(d, rho_validation_model=_rho_on(validation_model, d.controller)), rows


def _lmi_options(config: WorkflowConfig, vertices: list) -> dict:
    """Options of the multi-model design: one constant gain over the nominal plant and ``vertices``.

    ``config.lmi_step`` "exact": exact steps on the full plants; "sdp": SDP steps on
    ``config.lmi_order``-state truncations.
    """
    options = {
        "constant": True, "vertices": vertices, "max_iter": config.lmi_max_iter, "time_budget": config.lmi_time_budget,
        "step": config.lmi_step,
    }
    if config.lmi_step == "sdp":
        options["step_order"] = config.lmi_order
    return options


def _run_lmi(nominal, options: dict):
    """:func:`lmi.design.static_output_feedback.multimodel_static_output_feedback` with ``options``."""
    from lmi.design.static_output_feedback import multimodel_static_output_feedback

    opts = dict(options)
    vertices = opts.pop("vertices")
    return multimodel_static_output_feedback(nominal, vertices, **opts)


def _lmi_from_start(nominal, options: dict, F0, log):
    """Run ``pof-lmi`` from the gain ``F0``, or from the state-feedback projection if F0 fails.

    Returns ``(DesignResult, which start was used)``.
    """
    from periodic.errors import NotStabilizingError

    try:
        return _run_lmi(nominal, dict(options, start=np.asarray(F0)[0])), "POF gain"
    except NotStabilizingError as exc:
        progress(log, f"LMI: the POF gain does not stabilize both plants ({exc}); trying the state-feedback projection")
        res = _run_lmi(nominal, dict(options, start="state-feedback"))
        return res, "projection of the nominal optimal state feedback"


def _lmi_status(res, used: str, elapsed: float, config: WorkflowConfig, log) -> str:
    """Log line and status text of a finished ``pof-lmi`` design."""
    rows = res.details["models"]
    accepted = len([h for h in res.details["history"] if not h.get("rejected")]) - 1
    h2 = [r["h2_certified"] for r in rows]
    h2_start = [r["h2_start"] for r in rows]
    guaranteed = [r["h2_guaranteed"] for r in rows]
    progress(log, f"LMI static output feedback: {accepted} accepted step(s) in {elapsed:.1f} s "
                  f"({res.details['stopped']}); certified H2 {h2[0]:.6g} / {h2[1]:.6g} "
                  f"(start {h2_start[0]:.6g} / {h2_start[1]:.6g})"
                  + (f", guaranteed {guaranteed[0]:.6g} / {guaranteed[1]:.6g}" if guaranteed[0] is not None else ""))
    how = ("exact steps on the full plants, each gain's step LMIs certified" if res.details["step"] == "exact" else
           f"truncated to {config.lmi_order} states, accepted on the full plants")
    text = (f"{accepted} accepted convex step(s) ({how}) in {elapsed:.1f} s, {res.details['stopped']}; certified H2 "
            f"on the design / validation-level generalized plant {h2[0]:.5g} / {h2[1]:.5g} (start, {used}: "
            f"{h2_start[0]:.5g} / {h2_start[1]:.5g})")
    if guaranteed[0] is not None:
        text += f"; guaranteed H2 (step LMIs on the full plants) {guaranteed[0]:.5g} / {guaranteed[1]:.5g}"
    return text


def design_lmi(
    plant: bm.GeneralizedPlant, validation_plant: bm.GeneralizedPlant, config: WorkflowConfig, log=None, start=None
):
    r"""LMI design the Riccati methods cannot give: one constant static gain over both plants.

    Multi-model static output feedback by convex--concave LMI iterations
    (:func:`lmi.design.static_output_feedback.multimodel_static_output_feedback` through
    ``studio.methods.lmi_methods.run_lmi_design(..., "pof-lmi", {"constant": True, "vertices": [...]})``):
    each step minimizes the worst-case guaranteed H2 cost over the design-level and the
    validation-level generalized plant (same partition, 74 states with the six-per-rev blade, N = 28, one control,
    six measurements), starting from ``start`` (the POF gain of :func:`design_pof`; computed
    here when None), or from the projection of the nominal optimal state feedback when the
    POF gain does not stabilize both plants.

    Size: one step at 42-74 states posed as an SDP has 56 PSD blocks of size about 90-130
    per plant, and Clarabel's KKT system holds a dense svec-by-svec block per PSD cone: such a
    step exhausted 22 GB here.  With ``config.lmi_step = "exact"`` (the default) each step is
    solved exactly on the **full** plants without an SDP (:mod:`lmi.design.sof_exact_step`:
    periodic Lyapunov equations, well under 1 GB), every accepted gain with certificates
    that its step LMIs hold and a guaranteed worst-case H2 cost on the full plants; with
    ``"sdp"`` the steps are posed on ``config.lmi_order``-state truncations balanced at the
    current gain.  At most ``config.lmi_max_iter`` steps within ``config.lmi_time_budget``
    seconds, and a new gain is accepted only if the certified worst-case H2 norm of the
    full plants (periodic Lyapunov equations) does not increase.

    Returns
    -------
    (Design or None, str)
        The design and a status text; None when the method fails (the workflow continues
        without it) and the status says why.
    """
    from periodic.errors import InvalidArgumentError, NumericalError

    full = [plant.system, validation_plant.system]
    t0 = time.perf_counter()
    options = _lmi_options(config, full[1:])
    try:
        F0 = start if start is not None else periodic_output_feedback(
            full[0], constant=True, max_iter=config.pof_max_iter).controller["F"]
        res, used = _lmi_from_start(full[0], options, F0, log)
    except (NumericalError, InvalidArgumentError, MemoryError, np.linalg.LinAlgError) as exc:
        return None, f"failed after {time.perf_counter() - t0:.1f} s: {type(exc).__name__}: {exc}"
    res.details["start"] = used
    status = _lmi_status(res, used, time.perf_counter() - t0, config, log)
    ctrl = cl.StaticGainController(plant.physical_static_gain(res.controller["F"]))
    return Design("POF-LMI (robust)", ctrl, res, plant.weights.control_weight, key="lmi"), status

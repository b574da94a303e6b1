r"""Bo105 active-twist individual blade control: the end-to-end job of Brillante et al. 2015, 2016.

Brillante, Morandini, Mantegazza, "Periodic controllers for vibration reduction using actively
twisted blades", The Aeronautical Journal 120 (2016) (Secs 3-4) and "Periodic output
feedback control for helicopter vibration reduction", IFASD 2015.  The steps, the
functions that do them, and every modelling choice:

1. **Baseline** (:func:`baseline_step`).  The rotor of :mod:`plants.bo105` trimmed at
   :math:`\mu = 0.23` to :math:`T_Z` = 20 010 N, :math:`M_X` = 746 N m, :math:`M_Y` = -85 N m
   (Brillante et al. 2016, Sec. 3.1) with the design aerodynamics (BEM + Drees) and with the validation
   aerodynamics (Pitt--Peters dynamic inflow + indicial lift; the papers used a free wake).
   The hub-load harmonics 4, 8, 12/rev come from the trimmed periodic orbit.
2. **Identification** (:func:`identification_step`; Brillante et al. 2016, Sec. 3.1).  40 V peak random
   voltage low-passed at 6/rev, generated at the controller rate and held over the 5
   simulation samples (so the 28/rev model is the exact sample-and-hold model the controller
   sees; this is the 140 -> 28 decimation); all four blades excited independently in one run
   (design-model blades are independent), blades 0-2 identify, blade 3 is the held-out record;
   baseline subtracted; periodic MOESP with the order at the largest singular-value gap.
   The band-pass to 3/rev and 4/rev is applied to the identified model exactly
   (:func:`studio.workflows.bo105.models.bandpassed_model`; the reason -- it would *add* states here --
   is in :mod:`studio.workflows.bo105.models`).  The validation model is identified the same way
   (blades coupled through the inflow, so the other blades' inputs act as noise there): the
   "validation-level identified model", used for robustness checks and tuning.
3. **Generalized plant** (:func:`studio.workflows.bo105.models.generalized_plant`; Brillante et al. 2016, eq. 3.8,
   Fig. 3.3), N = 28: band-passed blade model (34 states), baseline-shaped output
   disturbance W_dist (4 states), sensor noise 0.1 N / 0.1 m s^-2, performance W_perf on the
   3/rev and 4/rev coefficients of F_z (4 states), control weight R: 42 states (Brillante et al. 2016: 44).
4. **Designs** on that plant: the periodic H2 compensator from the two periodic Riccati
   equations (:func:`periodic.design.h2_feedback.h2_output_feedback`, Brillante et al. 2016, Sec. 3.2, Appendix),
   with R tuned (:func:`design_h2`); periodic static output feedback with one constant 1x6
   gain (:func:`periodic.design.static_output_feedback.periodic_output_feedback`, Brillante et al. 2016, Sec. 3.3, seed
   001), zero initial gain as in the papers (:func:`design_pof`); an LMI design
   (:func:`design_lmi`: one constant static gain with a worst-case H2 cost over the design-
   and the validation-level generalized plant, convex--concave LMI steps started at the POF
   gain; the steps are posed on loop-balanced truncations and accepted on the full plants,
   see :func:`design_lmi` for why) through :mod:`lmi`.
5. **Closed loop** (:mod:`studio.workflows.bo105.closed_loop`): the four blades of the nonlinear rotor,
   each with its own controller (blade-0 controller time-shifted by N/4 = 7 samples per
   blade), 28/rev sample-and-hold on the 140/rev simulation, the sensor band-pass in the loop,
   the controller faded in over ``fade_in`` revolutions; first on the design model, then on
   the validation model; 4/rev (8, 12/rev) hub-load harmonics over the last
   ``harmonic_revolutions`` revolutions and the peak voltage over the same window.

Tuning of R (H2).  R is raised by decades from ``R_grid[0]`` until the H2 closed loop is
stable with margin (spectral radius <= ``robust_margin``) on the validation-level identified
model -- the papers tuned on the design model only; we use the second model because the most
aggressive H2 compensators destabilize our validation model (the report shows the sweep).
The static output feedback is insensitive to R over 1e-4 .. 1e-2 V^-2 in our trials (its
reduction is limited by the fixed 1x6 gain, not by the control weight); it uses
``R_pof``.  The papers' R = 5000 is in their (unstated) units of W_perf and voltage and is
not comparable.

``WorkflowConfig.quick()`` shortens every record (test and notebook mode); the full
configuration is the demo's.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from periodic import DiscretePeriodicSystem
from periodic.analysis.floquet import floquet
from periodic.design.h2_feedback import h2_output_feedback
from periodic.design.static_output_feedback import periodic_output_feedback
from plants import bo105

from studio.workflows.bo105 import closed_loop as cl
from studio.workflows.bo105 import models as bm

__all__ = [
    "PUBLISHED",
    "WorkflowConfig",
    "Design",
    "WorkflowResult",
    "baseline_step",
    "identification_step",
    "plant_step",
    "design_h2",
    "design_pof",
    "design_lmi",
    "closed_loop_step",
    "spectral_radius_on",
    "disturbance_check",
    "blade_authority",
    "inflow_coupling",
    "run_workflow",
    "report_figures",
    "report_lines",
    "bo105_report_section",
]

#: Brillante et al. 2016, Sec. 4: 4/rev reductions (F_Z, M_X, M_Y) in %, and voltage bounds.
PUBLISHED = {
    "design": {"H2": (24, 60, 86), "POF": (43, 65, 58), "max_voltage": 80.0},
    "validation": {"M_X_reduction_min": 75, "max_voltage": 800.0},
    "identified_order": 14,
    "plant_order": 44,
    "R_pof": 5000,
}
LOADS = ("F_Z", "M_X", "M_Y")


@dataclass(frozen=True)
class WorkflowConfig:
    """Record lengths, weights and tuning grid (module docstring)."""

    identification_revolutions: int = 16
    validation_identification_revolutions: int = 16
    closed_loop_revolutions: int = 30
    harmonic_revolutions: int = 10
    fade_in: int = 2
    seed: int = 2016
    R_grid: tuple = (1e-2, 1e-1, 1.0, 10.0)
    R_pof: float = 1e-2
    robust_margin: float = 0.95
    pof_max_iter: int = 500
    validation_order: int = 8
    weights: bm.PlantWeights = field(default_factory=bm.PlantWeights)
    lmi: bool = True
    lmi_order: int = 10
    lmi_max_iter: int = 5
    lmi_time_budget: float = 90.0
    quick: bool = False

    @classmethod
    def quick_mode(cls) -> "WorkflowConfig":
        """Short records for tests and the notebook (minutes -> seconds); same steps."""
        return cls(
            identification_revolutions=8,
            validation_identification_revolutions=8,
            closed_loop_revolutions=6,
            harmonic_revolutions=2,
            fade_in=1,
            R_grid=(1.0,),
            pof_max_iter=8,
            lmi_max_iter=1,
            quick=True,
        )


@dataclass
class Design:
    """A controller, its design record and its closed-loop results."""

    name: str
    controller: object  # StaticGainController or DynamicController (physical units)
    result: object  # periodic.design.certificate.DesignResult (scaled plant)
    control_weight: float
    rho_validation_model: float | None = None
    notes: str = ""
    closed_loop: dict = field(default_factory=dict)  # aero -> ClosedLoopResult
    harmonics: dict = field(default_factory=dict)  # aero -> (3 orders, 3 loads)


@dataclass
class WorkflowResult:
    config: WorkflowConfig
    trims: dict
    baseline_harmonics: dict
    identification: object
    validation_identification: object
    bandpassed: DiscretePeriodicSystem
    bandpassed_validation: DiscretePeriodicSystem
    heldout_bandpassed_error: float
    plant: bm.GeneralizedPlant
    designs: list
    tuning: list
    timings: dict
    lmi_status: str = ""
    disturbance_checks: dict = field(default_factory=dict)  # design name -> {aero: |F_z| (3, 4)/rev}
    authority: dict = field(default_factory=dict)  # aero -> |F_z|/V at (3, 4)/rev of the identified model
    inflow_coupling: float | None = None


def _log(log, msg: str) -> None:
    if log is not None:
        print(f"[bo105] {msg}", file=log, flush=True)


# ---------------------------------------------------------------------------------------
# Steps
# ---------------------------------------------------------------------------------------


def baseline_step(log=None) -> tuple[dict, dict]:
    """Trims (design, validation) and their 4/8/12-rev hub-load harmonics, shape (3, 3)."""
    trims = {"design": bo105.trim(aero="design"), "validation": bo105.trim(aero="validation")}
    harm = {k: bo105.harmonics(t.hub, bm.SIM_STEPS, [4, 8, 12]) for k, t in trims.items()}
    for k, h in harm.items():
        _log(log, f"baseline {k}: 4/rev F_Z, M_X, M_Y = {np.round(h[0], 2)}")
    return trims, harm


def _records(trim_result, revolutions: int, seed: int):
    rng = np.random.default_rng(seed)
    V_sim, V_ctrl = bm.excitation(revolutions, rng)
    sim = bo105.simulate(trim_result, V_sim)
    return bm.perturbation_records(trim_result, sim, V_ctrl)


def identification_step(trim_result, revolutions: int, seed: int, *, order=None, log=None):
    """Identify blade 0..2's records, hold out blade 3 (module docstring, step 2).

    Returns ``(BladeIdentification, band-passed model, held-out band-passed error)``.
    """
    from periodic.identification.subspace import validate

    u, y, ph = _records(trim_result, revolutions, seed)
    ident = bm.identify_blade(u[:3], y[:3], ph[:3], order=order, validation=(u[3:], y[3:], ph[3:]))
    bp = bm.sensor_filter()
    Gf = bm.bandpassed_model(ident.model, bp.taps)
    held = validate(Gf, [u[3]], [bp.apply(y[3])], phase=[ph[3]]).error
    _log(log, f"identified ({trim_result.aero}) order {ident.result.order}, held-out error "
              f"{ident.result.validation.error:.2e} (raw) / {held:.2e} (band-passed)")
    return ident, Gf, held


def plant_step(bandpassed_model, trim_result, weights: bm.PlantWeights) -> bm.GeneralizedPlant:
    """Generalized plant (eq. 3.8) around the band-passed model with the design baseline."""
    return bm.generalized_plant(bandpassed_model, bm.baseline_harmonics(trim_result), weights)


def spectral_radius_on(model: DiscretePeriodicSystem, controller) -> float:
    r"""Closed-loop spectral radius of ``controller`` (physical units) on a band-passed blade model.

    Static gain: :math:`A + BFC`; dynamic: :math:`[A + BD^cC,\ BC^c;\ B^cC,\ A^c]` (D = 0).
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


def _h2_controller(gp: bm.GeneralizedPlant, res) -> cl.DynamicController:
    c = res.controller
    return cl.DynamicController(*gp.physical_dynamic(c["Ac"], c["Bc"], c["Cc"], c["Dc"]))


def design_h2(bandpassed, trim_result, config: WorkflowConfig, validation_model=None, log=None):
    """Periodic H2 compensator with R tuned over ``config.R_grid`` (module docstring).

    Returns ``(Design, tuning rows)``; each row = (R, spectral radius on the validation-level
    model, H2 closed loop, time).
    """
    rows, chosen = [], None
    for R in config.R_grid:
        gp = plant_step(bandpassed, trim_result, replace(config.weights, control_weight=R))
        t0 = time.perf_counter()
        res = h2_output_feedback(gp.system)
        ctrl = _h2_controller(gp, res)
        rho_v = spectral_radius_on(validation_model, ctrl) if validation_model is not None else None
        rows.append((R, rho_v, res.h2_closed_loop, time.perf_counter() - t0))
        _log(log, f"H2 R={R:g}: certified rho {res.certificate.spectral_radius:.4f}, rho on validation-level "
                  f"model {rho_v if rho_v is None else round(rho_v, 4)}")
        chosen = Design("H2", ctrl, res, R, rho_v)
        if rho_v is None or rho_v <= config.robust_margin:
            break
    return chosen, rows


def design_pof(bandpassed, trim_result, config: WorkflowConfig, validation_model=None, log=None) -> Design:
    """Constant 1x6 periodic output feedback (Varga-Pieters), zero start, R = ``config.R_pof``."""
    gp = plant_step(bandpassed, trim_result, replace(config.weights, control_weight=config.R_pof))
    res = periodic_output_feedback(gp.system, constant=True, max_iter=config.pof_max_iter)
    ctrl = cl.StaticGainController(gp.physical_static_gain(res.controller["F"]))
    rho_v = spectral_radius_on(validation_model, ctrl) if validation_model is not None else None
    _log(log, f"POF: {res.solver['status']} after {res.solver['iterations']} iterations, certified rho "
              f"{res.certificate.spectral_radius:.4f}, gain {np.round(ctrl.F[0, 0], 4)} V per (N, m/s^2)")
    return Design("POF", ctrl, res, config.R_pof, rho_v)


def design_lmi(
    plant: bm.GeneralizedPlant, validation_plant: bm.GeneralizedPlant, config: WorkflowConfig, log=None, start=None
):
    r"""LMI design the Riccati methods cannot give: one constant static gain over both plants.

    Multi-model static output feedback by convex--concave LMI iterations
    (:func:`lmi.design.static_output_feedback.multimodel_static_output_feedback` through
    ``studio.methods.lmi_methods.run_lmi_design(..., "pof-lmi", {"constant": True, "vertices": [...]})``):
    each step minimizes the worst-case guaranteed H2 cost over the design-level and the
    validation-level generalized plant (same partition, 42/44 states, N = 28, one control,
    six measurements), starting from ``start`` (the POF gain of :func:`design_pof`; computed
    here when None), or from the projection of the nominal optimal state feedback when the
    POF gain does not stabilize both plants.

    Size: one exact step at 42/44 states is an SDP with 56 PSD blocks of size about 90 per
    plant, and Clarabel's KKT system holds a dense svec-by-svec block per PSD cone: such a
    step exhausted 22 GB here.  So the steps are posed on ``config.lmi_order``-state
    truncations balanced at the current gain (``step_order``), at most
    ``config.lmi_max_iter`` of them within ``config.lmi_time_budget`` seconds, and a new
    gain is accepted only if the certified worst-case H2 norm of the **full** plants
    (periodic Lyapunov equations) does not increase.  Returns ``(Design or None, status
    text)``; None when the method fails (the workflow continues without it).
    """
    from studio.methods.lmi_methods import run_lmi_design
    from periodic.errors import InvalidArgumentError, NotStabilizingError, NumericalError

    full = [plant.system, validation_plant.system]
    t0 = time.perf_counter()
    options = {
        "constant": True, "vertices": full[1:], "step_order": config.lmi_order, "max_iter": config.lmi_max_iter,
        "time_budget": config.lmi_time_budget,
    }
    try:
        F0 = start if start is not None else periodic_output_feedback(
            full[0], constant=True, max_iter=config.pof_max_iter).controller["F"]
        try:
            res = run_lmi_design(full[0], "pof-lmi", dict(options, start=np.asarray(F0)[0]))
            used = "POF gain"
        except NotStabilizingError as exc:
            _log(log, f"LMI: the POF gain does not stabilize both plants ({exc}); trying the state-feedback projection")
            res = run_lmi_design(full[0], "pof-lmi", dict(options, start="state-feedback"))
            used = "projection of the nominal optimal state feedback"
    except (NumericalError, InvalidArgumentError, MemoryError, np.linalg.LinAlgError) as exc:
        return None, f"failed after {time.perf_counter() - t0:.1f} s: {type(exc).__name__}: {exc}"
    res.details["start"] = used
    rows = res.details["models"]
    accepted = len([h for h in res.details["history"] if not h.get("rejected")]) - 1
    elapsed = time.perf_counter() - t0
    h2 = [r["h2_certified"] for r in rows]
    h2_start = [r["h2_start"] for r in rows]
    _log(log, f"LMI static output feedback: {accepted} accepted step(s) in {elapsed:.1f} s "
              f"({res.details['stopped']}); certified H2 {h2[0]:.6g} / {h2[1]:.6g} "
              f"(start {h2_start[0]:.6g} / {h2_start[1]:.6g})")
    status = (f"{accepted} accepted convex step(s) (truncated to {config.lmi_order} states, accepted on "
              f"the full plants) in {elapsed:.1f} s, {res.details['stopped']}; certified H2 on the design / "
              f"validation-level generalized plant {h2[0]:.5g} / {h2[1]:.5g} (start, {used}: "
              f"{h2_start[0]:.5g} / {h2_start[1]:.5g})")
    ctrl = cl.StaticGainController(plant.physical_static_gain(res.controller["F"]))
    return Design("POF-LMI (robust)", ctrl, res, plant.weights.control_weight), status


def closed_loop_step(design: Design | None, trims: dict, config: WorkflowConfig, log=None) -> dict:
    """Closed-loop runs of ``design`` (None = open loop) on the design and validation models."""
    out = {}
    for aero in ("design", "validation"):
        ctrl = None if design is None else _FadeIn(design.controller, config.fade_in)
        t0 = time.perf_counter()
        res = cl.simulate_closed_loop(trims[aero], ctrl, config.closed_loop_revolutions)
        out[aero] = res
        name = "open loop" if design is None else design.name
        _log(log, f"{name} on the {aero} model: {'stable' if res.stable else 'DIVERGED'} "
                  f"({time.perf_counter() - t0:.1f} s)")
    return out


def disturbance_check(model: DiscretePeriodicSystem, controller, trim_result, revolutions: int = 40) -> np.ndarray:
    r"""Steady 3/rev and 4/rev blade root shear of the *linear* band-passed model under a baseline.

    The output disturbance is the 3/rev + 4/rev content of ``trim_result``'s measurements
    (deterministic, as the trimmed rotor produces it); the loop is blade 0 with ``controller``.
    With the design-model baseline this predicts the design-model result; with the
    validation-model baseline on the *design* model it separates the effect of the changed
    disturbance from that of the changed dynamics.  Returns |F_z| at (3, 4)/rev, N.
    """
    from periodic.identification.excitation import harmonic_coefficients

    N = bm.CONTROL_STEPS
    coef = bm.baseline_harmonics(trim_result)
    t = np.arange(revolutions * N)
    dist = np.real(np.exp(2j * np.pi * np.outer(t, bm.HARMONICS) / N) @ coef)
    x = np.zeros(model.n_states)
    controller.reset()
    Y = np.zeros((controller.blades, len(bm.MEASUREMENTS)))
    fz = np.empty(t.size)
    for j in t:
        k = j % N
        y = model.C[k] @ x + dist[j]
        Y[0] = y
        u = controller.step(j, Y)[:1]
        fz[j] = y[0]
        x = model.A[k] @ x + model.B[k] @ u
    controller.reset()
    return np.abs(harmonic_coefficients(fz[-10 * N :], N, bm.HARMONICS))[:, 0]


def blade_authority(model: DiscretePeriodicSystem, revolutions: int = 30) -> np.ndarray:
    """|F_z| per volt of the linear band-passed model at 3/rev and 4/rev (same harmonic in and out)."""
    from periodic.identification.excitation import harmonic_coefficients
    from periodic.simulation.discrete import simulate

    N = bm.CONTROL_STEPS
    t = np.arange(revolutions * N)
    out = []
    for h in bm.HARMONICS:
        _, y = simulate(model, np.cos(2 * np.pi * h * t / N)[:, None])
        out.append(abs(harmonic_coefficients(y[-10 * N :, 0], N, (h,))[0, 0]))
    return np.array(out)


def inflow_coupling(trim_result, volts: float = 10.0, revolutions: int = 10) -> float:
    """Relative change of blade 0's 4/rev root shear when all blades get the same 4/rev voltage.

    Nonlinear rotor: ``volts`` at 4/rev on blade 0 alone, then on all four blades in phase
    (the collective pattern that builds F_Z); 0 means the blades do not interact.
    """
    n = revolutions * bm.SIM_STEPS
    psi = 2 * np.pi * np.arange(n) / bm.SIM_STEPS
    base = bo105.simulate(trim_result, np.zeros((n, 4))).blade_outputs[-4 * bm.SIM_STEPS :, 0, 0]
    amp = []
    for blades in (1, 4):
        V = np.zeros((n, 4))
        for b in range(blades):
            V[:, b] = volts * np.cos(4 * (psi + b * np.pi / 2))
        y = bo105.simulate(trim_result, V).blade_outputs[-4 * bm.SIM_STEPS :, 0, 0] - base
        amp.append(bo105.harmonics(y[:, None], bm.SIM_STEPS, [4])[0, 0])
    return float(abs(amp[1] - amp[0]) / amp[0])


class _FadeIn:
    """Controller output multiplied by a linear ramp from 0 to 1 over the first revolutions."""

    def __init__(self, inner, revolutions: int):
        self.inner, self.steps = inner, max(1, revolutions * bm.CONTROL_STEPS)

    def reset(self):
        self.inner.reset()

    def step(self, j, y):
        return min(1.0, j / self.steps) * self.inner.step(j, y)


# ---------------------------------------------------------------------------------------
# The whole job
# ---------------------------------------------------------------------------------------


def run_workflow(config: WorkflowConfig = WorkflowConfig(), log=None) -> WorkflowResult:
    """Run steps 1-5 (module docstring) and return everything the report needs."""
    timings = {}
    t = time.perf_counter()
    trims, base_h = baseline_step(log)
    timings["baseline (trims)"] = time.perf_counter() - t

    t = time.perf_counter()
    ident, Gf, held = identification_step(trims["design"], config.identification_revolutions, config.seed, log=log)
    vident, Gfv, _ = identification_step(
        trims["validation"], config.validation_identification_revolutions, config.seed + 1,
        order=config.validation_order, log=log,
    )
    timings["identification"] = time.perf_counter() - t

    plant = plant_step(Gf, trims["design"], replace(config.weights, control_weight=config.R_pof))

    t = time.perf_counter()
    h2, tuning = design_h2(Gf, trims["design"], config, Gfv, log)
    timings["H2 design (incl. R tuning)"] = time.perf_counter() - t
    t = time.perf_counter()
    pof = design_pof(Gf, trims["design"], config, Gfv, log)
    timings["POF design"] = time.perf_counter() - t
    designs = [h2, pof]
    lmi_status = "not requested"
    if config.lmi:
        t = time.perf_counter()
        vplant = plant_step(Gfv, trims["design"], replace(config.weights, control_weight=config.R_pof))
        lmi_design, lmi_status = design_lmi(plant, vplant, config, log, start=pof.result.controller["F"])
        timings["LMI design"] = time.perf_counter() - t
        if lmi_design is not None:
            lmi_design.rho_validation_model = spectral_radius_on(Gfv, lmi_design.controller)
            designs.append(lmi_design)

    t = time.perf_counter()
    for d in designs:
        d.closed_loop = closed_loop_step(d, trims, config, log)
        d.harmonics = {
            aero: (cl.hub_harmonics(r, (4, 8, 12), config.harmonic_revolutions) if r.stable else None)
            for aero, r in d.closed_loop.items()
        }
    timings["closed-loop simulations"] = time.perf_counter() - t
    t = time.perf_counter()
    checks = {d.name: {aero: disturbance_check(Gf, d.controller, trims[aero]) for aero in trims} for d in designs}
    authority = {"design": blade_authority(Gf), "validation": blade_authority(Gfv)}
    coupling = None if config.quick else inflow_coupling(trims["validation"])
    timings["checks"] = time.perf_counter() - t
    return WorkflowResult(
        config, trims, base_h, ident, vident, Gf, Gfv, held, plant, designs, tuning, timings, lmi_status, checks,
        authority, coupling,
    )


# ---------------------------------------------------------------------------------------
# Figures and report
# ---------------------------------------------------------------------------------------


def report_figures(res: WorkflowResult, out: Path) -> dict:
    """Write the section's PNGs into ``out`` (singular values, hub-load bars, blade-1 voltage); returns file names."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    files = {}
    # Fig. 3.2-like: singular values
    fig = Figure(figsize=(6.4, 4.2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for label, ident in (("design model", res.identification), ("validation model", res.validation_identification)):
        sv = ident.mean_singular_values
        ax.semilogy(np.arange(1, sv.size + 1), sv, "o-", ms=3, lw=1, label=f"{label} (order {ident.result.order})")
    s0 = np.asarray(res.identification.result.singular_values[0])
    ax.semilogy(np.arange(1, s0.size + 1), s0 / s0[0], "k.", ms=3, label="design model, k = 0 only")
    ax.axvline(res.identification.result.order + 0.5, color="gray", ls="--")
    ax.set_xlabel("index i")
    ax.set_ylabel(r"$\sigma_i(R_{22k})/\sigma_1$ (log-mean over k)")
    ax.set_title(f"Identification singular values (horizon {res.identification.result.horizon})")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    files["sv"] = "bo105_singular_values.png"
    fig.savefig(out / files["sv"], dpi=110)

    # Figs 4.1 / 4.4-like: bar charts
    for aero in ("design", "validation"):
        fig = Figure(figsize=(11, 3.6))
        FigureCanvasAgg(fig)
        axes = fig.subplots(1, 3)
        series = [("baseline", res.baseline_harmonics[aero])] + [
            (d.name, d.harmonics.get(aero)) for d in res.designs
        ]
        width = 0.8 / len(series)
        for li, (ax, load) in enumerate(zip(axes, LOADS)):
            for si, (name, h) in enumerate(series):
                vals = np.full(3, np.nan) if h is None else h[:, li]
                ax.bar(np.arange(3) + (si - (len(series) - 1) / 2) * width, vals, width, label=name)
            ax.set_xticks(range(3), ["4/rev", "8/rev", "12/rev"])
            ax.set_yscale("log")
            ax.set_title(f"{load} ({'N' if load == 'F_Z' else 'N m'})")
            ax.grid(True, axis="y", which="both", alpha=0.3)
        axes[0].legend(fontsize=7)
        fig.suptitle(f"Hub-load harmonics, {aero} model, mu = 0.23 (cf. Brillante et al. 2016, Fig. {'4.1' if aero == 'design' else '4.4'})")
        fig.tight_layout()
        files[f"bars_{aero}"] = f"bo105_hub_loads_{aero}.png"
        fig.savefig(out / files[f"bars_{aero}"], dpi=110)

    # Figs 4.2 / 4.5-like: blade-1 voltage
    fig = Figure(figsize=(10, 5))
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 1, sharex=True)
    for ax, aero in zip(axes, ("design", "validation")):
        for d in res.designs:
            r = d.closed_loop.get(aero)
            if r is None:
                continue
            n = min(4 * bm.SIM_STEPS, r.voltages.shape[0])
            revs = r.psi[-n:] / (2 * np.pi)
            ax.step(revs, r.voltages[-n:, 0], where="post", lw=0.9, label=d.name)
        ax.set_ylabel(f"blade 1 voltage (V), {aero}")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[-1].set_xlabel("revolutions")
    fig.suptitle("Applied voltage on blade 1, last revolutions (cf. Brillante et al. 2016, Figs 4.2, 4.5)")
    fig.tight_layout()
    files["voltage"] = "bo105_voltage.png"
    fig.savefig(out / files["voltage"], dpi=110)
    return files


def _reduction(base: np.ndarray, h) -> np.ndarray | None:
    return None if h is None else 100.0 * (1.0 - h[0] / base[0])


def _peak_voltage(r, config: WorkflowConfig) -> float:
    if not r.stable:
        return math.inf
    tail = r.voltages[-config.harmonic_revolutions * bm.SIM_STEPS :]
    return float(np.max(np.abs(tail)))


def report_lines(res: WorkflowResult, files: dict) -> list[str]:
    """Markdown of the Bo105 section (table, figures, modelling choices, discussion)."""
    cfg = res.config
    ident = res.identification
    pub = PUBLISHED
    L = [
        "## 3. Bo105 active-twist individual blade control (Brillante et al. 2015, 2016)",
        "",
        ("_Quick mode: shortened records; the numbers are indicative only._" if cfg.quick else ""),
        "",
        "Workflow of Brillante et al. 2016, Secs 3-4 on the stand-in rotor of `plants.bo105` (not MBDyn): trim at mu = 0.23 "
        "(T_Z = 20 010 N, M_X = 746 N m, M_Y = -85 N m), identification of the blade response, generalized plant "
        "(eq. 3.8), periodic H2 compensator (two periodic Riccati equations), constant 1x6 periodic output "
        "feedback, closed loop on all four blades of the nonlinear rotor with the design (BEM + Drees) and the "
        "validation (Pitt-Peters dynamic inflow + indicial lift) aerodynamics.",
        "",
        "### Modelling choices",
        "",
        "- Rates: simulation 140 samples/rev, controller 28 samples/rev (N = 28); the controller samples the "
        "sensors at the first of every 5 simulation samples and its voltage is held over the 5 (sample-and-hold).",
        f"- Identification: 40 V peak Gaussian noise low-passed at 6/rev, generated at 28/rev and held, "
        f"{cfg.identification_revolutions} revolutions, all four blades excited independently in one run (blades "
        "0-2 identify, blade 3 is held out); baseline subtracted; outputs F_z, a_1..a_5; periodic MOESP, order "
        "at the largest singular-value gap.",
        "- Band-pass to 3/rev and 4/rev: the causal one-revolution harmonic FIR (29 taps at 28/rev: gain 1 and phase "
        "0 at 3 and 4/rev, exactly 0 at every other integer harmonic), in the loop and in the design model. It is "
        "applied to the identified model exactly (34 states) instead of to the data before identifying: here the "
        "raw blade response is of order 6, and the FIR adds its 28-sample delay line; identified directly from "
        "band-passed data the models showed no singular-value gap and fitted held-out data to only 3-4 % at "
        "order 18 in our trials, and balanced truncation of the 34-state model to 14-18 states (the paper's 14) "
        "gave H2 compensators that destabilize the exact linearization.",
        f"- W_dist: per harmonic (3, 4/rev) a random complex amplitude (2 states, pole {cfg.weights.r_dist}) mapped to "
        "the six measurements with the baseline's harmonic coefficients (amplitudes and relative phases); sensor "
        f"noise {cfg.weights.noise} (N, m/s^2) on each measurement; W_perf: demodulated 3/rev and 4/rev coefficients "
        f"of F_z (forgetting factor {cfg.weights.r_perf}), weights {cfg.weights.perf_weights} N^-1; z_u = sqrt(R) V. "
        f"Generalized plant order {res.plant.system.n_states} (paper: {pub['plant_order']}).",
        f"- R tuning (H2): raised by decades from {cfg.R_grid[0]:g} V^-2 until the H2 closed loop has spectral radius "
        f"<= {cfg.robust_margin} on the validation-level identified model (order {cfg.validation_order}). POF: "
        f"R = {cfg.R_pof:g} V^-2 (insensitive over 1e-4 .. 1e-2 in our trials); the paper's R = 5000 is in its own units.",
        f"- Blade b uses blade 0's controller time-shifted by 7b controller samples (N/4 per blade); controllers "
        f"are faded in over {cfg.fade_in} revolution(s); closed-loop runs of {cfg.closed_loop_revolutions} revolutions, "
        f"harmonics and peak voltage over the last {cfg.harmonic_revolutions}.",
        "",
        "### Identification",
        "",
        f"Order {ident.result.order} (paper: {pub['identified_order']}), horizon {ident.result.horizon}; normalized "
        f"output error {ident.result.fit.error:.2e} on the identification records, **{ident.result.validation.error:.2e} "
        f"on the held-out record** (raw) and **{res.heldout_bandpassed_error:.2e}** band-passed. Validation-level model: "
        f"order {res.validation_identification.result.order}, held-out error "
        f"{res.validation_identification.result.validation.error:.3f} (the other blades' inputs reach the blade through "
        "the shared inflow and act as unmodelled input there).",
        "",
        f"![singular values]({files['sv']})",
        "",
        "### Designs and certificates (on the identified generalized plant)",
        "",
        "| design | R (V^-2) | H2 open -> closed (certified) | closed-loop spectral radius (certificate) | "
        "spectral radius on validation-level model | solver |",
        "|---|---|---|---|---|---|",
    ]
    for d in res.designs:
        c = d.result.certificate
        rv = "n/a" if d.rho_validation_model is None else f"{d.rho_validation_model:.4f}"
        L.append(
            f"| {d.name} | {d.control_weight:g} | {d.result.h2_open_loop:.4g} -> {c.h2:.4g} | {c.spectral_radius:.4f} | "
            f"{rv} | {d.result.solver.get('name', '')}, {d.result.solver.get('time_s', 0):.1f} s |"
        )
    L += ["", "H2 tuning sweep: " + "; ".join(
        f"R = {R:g}: rho(validation-level) = {'n/a' if rv is None else f'{rv:.3f}'}, H2 = {h:.4g}" for R, rv, h, _ in res.tuning
    ) + ".", ""]
    L.append(f"LMI design: {res.lmi_status}.")
    lmi = next((d for d in res.designs if d.result.method == "pof-lmi"), None)
    if lmi is not None and "models" in lmi.result.details:
        det = lmi.result.details
        L += [
            "",
            f"Multi-model static output feedback (one constant 1x6 gain for both generalized plants; start: "
            f"{det.get('start', '')}); certified H2 norms from the periodic Lyapunov equations of the full closed loops "
            f"(the LMI guaranteed costs hold for the {det.get('step_order', '?')}-state truncations the steps are posed on):",
            "",
            "| generalized plant | states | start H2 | POF-LMI H2 | POF-LMI spectral radius |",
            "|---|---|---|---|---|",
        ]
        for row, label in zip(det["models"], ("design-level", "validation-level")):
            L.append(f"| {label} | {row['n_states']} | {row['h2_start']:.5g} | {row['h2_certified']:.5g} | "
                     f"{row['spectral_radius']:.4f} |")
        hist = [h for h in det.get("history", []) if not h.get("rejected")]
        if hist:
            L.append("")
            L.append("Worst-case certified H2 over the accepted steps: "
                     + " -> ".join(f"{h['h2']:.5g}" for h in hist) + ".")
    L += ["", "### Closed loop: 4/rev hub-load reductions and voltage", ""]
    L += [
        "| model | controller | F_Z | M_X | M_Y | peak voltage (V) | paper (F_Z / M_X / M_Y, voltage) |",
        "|---|---|---|---|---|---|---|",
    ]
    for aero in ("design", "validation"):
        b = res.baseline_harmonics[aero]
        L.append(f"| {aero} | baseline 4/rev amplitude | {b[0, 0]:.2f} N | {b[0, 1]:.1f} N m | {b[0, 2]:.1f} N m | 0 | |")
        for d in res.designs:
            red = _reduction(b, d.harmonics.get(aero))
            r = d.closed_loop[aero]
            if aero == "design" and d.name in pub["design"]:
                p = pub["design"][d.name]
                paper = f"{p[0]} / {p[1]} / {p[2]} %, < {pub['design']['max_voltage']:.0f} V"
            elif aero == "validation" and d.name in ("H2", "POF"):
                paper = f"M_X > {pub['validation']['M_X_reduction_min']} %, < {pub['validation']['max_voltage']:.0f} V"
            else:
                paper = ""
            if red is None:
                L.append(f"| {aero} | {d.name} | unstable | unstable | unstable | diverged at step {r.diverged_at} | {paper} |")
            else:
                L.append(
                    f"| {aero} | {d.name} | {red[0]:.0f} % | {red[1]:.0f} % | {red[2]:.0f} % | {_peak_voltage(r, cfg):.1f} | {paper} |"
                )
    L += [
        "",
        f"![design model]({files['bars_design']})",
        "",
        f"![validation model]({files['bars_validation']})",
        "",
        f"![voltage]({files['voltage']})",
        "",
    ]
    L += _discussion(res)
    L += ["", "Timings: " + ", ".join(f"{k} {v:.1f} s" for k, v in res.timings.items()) + ".", ""]
    return L


def _discussion(res: WorkflowResult) -> list[str]:
    """Where the papers' qualitative result holds and where it does not, from the numbers."""
    cfg = res.config
    lines = ["### Discussion", ""]
    b_d, b_v = res.baseline_harmonics["design"], res.baseline_harmonics["validation"]
    auth = res.authority.get("design", np.full(2, np.nan))
    auth_v = res.authority.get("validation", np.full(2, np.nan))
    cd = bm.baseline_harmonics(res.trims["design"])[:, 0]
    cv = bm.baseline_harmonics(res.trims["validation"])[:, 0]
    ratio = np.abs(cd) / np.abs(cv)
    shift = np.rad2deg(np.angle(cv / cd))
    cd = np.abs(cd)
    lines.append(
        f"Baseline: our 4/rev hub loads are {b_d[0, 0]:.1f} N, {b_d[0, 1]:.0f} N m, {b_d[0, 2]:.0f} N m on the design model "
        f"and {b_v[0, 0]:.1f} N, {b_v[0, 1]:.0f} N m, {b_v[0, 2]:.0f} N m on the validation model: the validation "
        "aerodynamics (dynamic inflow and indicial lift, no wake) *lowers* the 4/rev loads, whereas the papers' free "
        "wake raised them tenfold (Brillante et al. 2016, Sec. 4.2). The plant is not MBDyn's, so the numbers differ. The blade "
        f"authority (identified model) is {auth[0]:.2f} N of root shear per volt at 3/rev and {auth[1]:.2f} N/V at 4/rev, "
        f"against {cd[0]:.0f} N (3/rev) and {cd[1]:.1f} N (4/rev) of baseline root shear: voltages of tens of volts "
        "suffice, far below the papers' 80 V / 800 V."
    )
    lines.append("")
    red = {}
    for d in res.designs:
        red[d.name] = {a: _reduction(res.baseline_harmonics[a], d.harmonics.get(a)) for a in ("design", "validation")}
        txt = f"- **{d.name}**: "
        for aero in ("design", "validation"):
            r = red[d.name][aero]
            if r is None:
                txt += f"**unstable on the {aero} model**; "
            else:
                txt += (f"{aero} model {r[0]:.0f} / {r[1]:.0f} / {r[2]:.0f} % (F_Z / M_X / M_Y) at "
                        f"{_peak_voltage(d.closed_loop[aero], cfg):.0f} V; ")
        lines.append(txt.rstrip("; ") + ".")
    lines.append("")
    main = [n for n in ("H2", "POF") if n in red]
    design_ok = all(red[n]["design"] is not None and np.all(red[n]["design"] > 30) for n in main)
    stable_v = all(red[n]["validation"] is not None for n in main)
    moments_v = stable_v and all(np.all(red[n]["validation"][1:] > 0) for n in main)
    mx_75 = stable_v and all(red[n]["validation"][1] > 75 for n in main)
    fz_up = stable_v and any(red[n]["validation"][0] < 0 for n in main)
    holds, fails = [], []
    (holds if design_ok else fails).append(
        "on the design model both periodic controllers reduce all three 4/rev hub loads by more than 30 % "
        "with modest voltage" if design_ok else
        "on the design model not every 4/rev hub load is reduced by more than 30 % by both controllers")
    (holds if stable_v else fails).append(
        "both remain stable on the validation model" if stable_v else "not both controllers are stable on the validation model")
    if stable_v:
        (holds if moments_v else fails).append(
            "both keep reducing M_X and M_Y there" if moments_v else "not both keep reducing M_X and M_Y there")
        if not mx_75:
            fails.append("the validation-model reduction of M_X stays below the papers' 75 %")
    if fz_up:
        fails.append("F_Z 4/rev *increases* on the validation model")
    lines.append("What holds: " + ("; ".join(holds) if holds else "none of the papers' qualitative claims") + ". "
                 "What does not: " + ("; ".join(fails) if fails else "nothing") + ".")
    lines.append("")
    if res.disturbance_checks:
        lines += [
            "Why the validation results differ -- a linear check: the identified *design* model in closed loop, "
            "driven once by the design-model baseline and once by the validation-model baseline (3/rev and "
            "4/rev content of the six measurements), steady blade root shear |F_z| at 3/rev and 4/rev (N):",
            "",
            "| controller | baseline of | open loop 3/rev, 4/rev | closed loop 3/rev, 4/rev |",
            "|---|---|---|---|",
        ]
        for name, chk in res.disturbance_checks.items():
            for aero, v in chk.items():
                c = np.abs(bm.baseline_harmonics(res.trims[aero])[:, 0])
                lines.append(f"| {name} | {aero} model | {c[0]:.1f}, {c[1]:.2f} | {v[0]:.1f}, {v[1]:.2f} |")
        lines += [
            "",
            "The controllers act mostly on the dominant 3/rev root shear, and their voltage also produces 4/rev root "
            "shear through the periodic coefficients of the blade (about 0.2 N per volt of 3/rev voltage). With the "
            "design baseline that side effect partly cancels the 4/rev baseline; the validation baseline's 3/rev root "
            f"shear is {ratio[0]:.2f} times smaller and shifted by {shift[0]:+.0f} deg, its 4/rev {ratio[1]:.1f} times "
            f"smaller and shifted by {shift[1]:+.0f} deg, so the same side effect no longer cancels -- on the very same "
            "linear design model. The blade's own response to voltage changes little between the two aerodynamic "
            f"models (identified: {auth[0]:.2f} vs {auth_v[0]:.2f} N/V at 3/rev, {auth[1]:.2f} vs {auth_v[1]:.2f} N/V "
            "at 4/rev"
            + ("" if res.inflow_coupling is None else
               f"; exciting all four blades in phase at 4/rev changes blade 0's response by {100 * res.inflow_coupling:.1f} %, "
               "so the shared inflow adds little multi-blade coupling")
            + "). The H2 compensator also loses 3/rev reduction because its W_dist "
            "encodes the design baseline's relative phases between the six sensors. The most aggressive H2 "
            "compensators (small R) destabilize the validation model; R was therefore tuned against the "
            "validation-level identified model (the papers did not need to).",
        ]
    return lines


def bo105_report_section(out: Path, log=None, quick: bool = False) -> list[str]:
    """Run the Bo105 workflow and return its Markdown lines; PNGs are written into ``out``.

    ``quick=True`` uses :meth:`WorkflowConfig.quick_mode` (short records).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    config = WorkflowConfig.quick_mode() if quick else WorkflowConfig()
    res = run_workflow(config, log)
    files = report_figures(res, out)
    lines = report_lines(res, files)
    lines.append(f"_Bo105 section computed in {time.perf_counter() - t0:.1f} s._")
    lines.append("")
    return lines

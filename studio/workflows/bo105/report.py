r"""The Bo105 section of the demo report: Markdown prose filled from the typed results.

The text states the modelling choices of the workflow, its identification and design
figures, the closed-loop hub-load reductions beside the published ones (Brillante et al. 2016,
Sec. 4; Brillante et al. 2015), and a discussion of where the papers' qualitative result holds
on the stand-in rotor of :mod:`plants.bo105`.  Nothing is computed here: every number comes
from a :class:`~studio.workflows.bo105.results.WorkflowResult`, and every section is one
function (:func:`report_lines` strings them together).  The fixed prose is in module-level
templates filled with :meth:`str.format`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Mapping

import numpy as np

from studio.workflows.bo105.divergence import MIN_REVOLUTIONS, NOT_TESTED
from studio.workflows.bo105.models import disturbance_poles
from studio.workflows.bo105.results import MODELS, Design, WorkflowResult

__all__ = [
    "PublishedFigures",
    "PUBLISHED",
    "report_lines",
    "header_section",
    "modelling_section",
    "identification_section",
    "designs_section",
    "closed_loop_section",
    "stability_section",
    "discussion_section",
    "acceptance_section",
    "timings_section",
]


@dataclass(frozen=True)
class PublishedFigures:
    """What Brillante et al. 2016 (Secs 3-4) report, for comparison.

    Attributes
    ----------
    design_reductions : mapping of str to tuple of int
        4/rev reductions (F_Z, M_X, M_Y) in % on the design model, per controller.
    design_max_voltage : float
        Voltage bound on the design model, V.
    validation_M_X_reduction_min : int
        Smallest 4/rev M_X reduction on the validation (free-wake) model, %.
    validation_max_voltage : float
        Voltage bound on the validation model, V.
    identified_order, plant_order : int
        Order of the identified blade model and of the generalized plant.
    R_pof : float
        The papers' control weight (their own units).
    """

    design_reductions: Mapping[str, tuple] = field(default_factory=lambda: {"H2": (24, 60, 86), "POF": (43, 65, 58)})
    design_max_voltage: float = 80.0
    validation_M_X_reduction_min: int = 75
    validation_max_voltage: float = 800.0
    identified_order: int = 14
    plant_order: int = 44
    R_pof: float = 5000


#: Brillante et al. 2016, Sec. 4.
PUBLISHED = PublishedFigures()

# ---------------------------------------------------------------------------------------
# Templates
# ---------------------------------------------------------------------------------------

_TITLE = "## 3. Bo105 active-twist individual blade control (Brillante et al. 2015, 2016)"
_QUICK = "_Quick mode: shortened records; the numbers are indicative only._"
_INTRO = (
    "Workflow of Brillante et al. 2016, Secs 3-4 on the stand-in rotor of `plants.bo105` (not MBDyn): trim at mu = 0.23 "
    "(T_Z = 20 010 N, M_X = 746 N m, M_Y = -85 N m), identification of the blade response, generalized plant "
    "(eq. 3.8), periodic H2 compensator (two periodic Riccati equations), constant 1x6 periodic output "
    "feedback, closed loop on all four blades of the nonlinear rotor with the design (BEM + Drees) and the "
    "validation ({validation_aero}) aerodynamics."
)
#: What each validation aerodynamics of :mod:`plants.bo105` is (``WorkflowConfig.validation_aero``).
_VALIDATION_AERO = {
    "validation": "Pitt-Peters dynamic inflow + indicial lift",
    "wake": "Pitt-Peters dynamic inflow + indicial lift + the higher-harmonic inflow of a prescribed tip-vortex wake",
}
_WAKE = (
    "the prescribed tip-vortex wake of `plants.bo105_wake` (Brillante et al. 2016, Sec. 2.2): one tip vortex per "
    "blade with 80 % of the peak outer bound circulation, a 50 %-chord core growing by Squire's law and a far wake "
    "after 30 deg of age, on a geometry prescribed by Beddoes' descent rule (Beddoes 1985); its Biot-Savart inflow "
    "above 1/rev is added to Pitt-Peters', frozen on the trimmed orbit (trim and wake iterated), so it acts on the "
    "controlled blades as periodic forcing"
)
_VALIDATION_MODEL = {
    "validation": ("- Validation aerodynamics: `validation` (Pitt-Peters dynamic inflow + indicial lift, no wake). "
                   "The alternative, `WorkflowConfig(validation_aero=\"wake\")`, adds " + _WAKE + "."),
    "wake": "- Validation aerodynamics: `wake`, Pitt-Peters dynamic inflow + indicial lift + " + _WAKE + ".",
}
_BLADE = {
    "table-1": ("Blade: Brillante et al.'s (2016) Table 1 frequencies on a uniform blade, two flap modes, one lag "
                "mode and one torsion mode (no mode above 4/rev; `plants.bo105`)."),
    "six-per-rev": ("Blade: the modes up to about 6/rev (`Bo105Rotor.six_per_rev`): three flap (1.10, 2.91, 5.61/rev), "
                    "two lag (0.73, 4.20/rev) and two torsion modes (3.89, 12.05/rev) of the uniform blade with a "
                    "flexible pitch link carrying 25 % of the torsional flexibility (assumed); the higher frequencies "
                    "are those of the uniform blade, not published Bo105 values."),
}
_MODELLING = (
    "- {blade}",
    "- Rates: simulation 140 samples/rev, controller 28 samples/rev (N = 28); the controller samples the "
    "sensors at the first of every 5 simulation samples and its voltage is held over the 5 (sample-and-hold).",
    "- Identification: 40 V peak Gaussian noise low-passed at 6/rev, generated at 28/rev and held, "
    "{identification_revolutions} revolutions, all four blades excited independently (blades "
    "0-2 identify, blade 3 is held out); the rotor is run with +V and with -V and the records are the odd "
    "part (y(V) - y(-V))/2, which removes the baseline and the even-order nonlinear response; outputs F_z, "
    "a_1..a_5; periodic MOESP; order: the smallest clear singular-value gap (ratio >= 3) whose band-passed "
    "model fits the band-passed held-out record to 1 %, else the smallest order that does (the held-out "
    "error is then also the selection criterion).",
    "- Band-pass to 3/rev and 4/rev: the causal one-revolution harmonic FIR (29 taps at 28/rev: gain 1 and phase "
    "0 at 3 and 4/rev, exactly 0 at every other integer harmonic), in the loop and in the design model. It is "
    "applied to the identified model exactly (order + 28 states) instead of to the data before identifying: here the "
    "raw blade response is of low order (6 with the Table 1 blade), and the FIR adds its 28-sample delay line; identified directly from "
    "band-passed data the models showed no singular-value gap and fitted held-out data to only 3-4 % at "
    "order 18 in our trials, and (Table 1 blade) balanced truncation of the 34-state model to 14-18 states "
    "(the paper's 14) gave H2 compensators that destabilize the exact linearization.",
    "- W_dist: {w_dist}; sensor noise {noise} (N, m/s^2) on each measurement; W_perf: demodulated 3/rev and "
    "4/rev coefficients of F_z (forgetting factor {r_perf}), {perf}; z_u = sqrt(R) V. "
    "Generalized plant order {plant_order} (paper: {paper_plant_order}); the validation-level plant is built the "
    "same way around the validation-level identified model with the validation model's own baseline.",
    "- R tuning: {tuning}",
    "- Stability: every closed loop is certified on the exact linearization of the four-blade rotor about its trim "
    "(central differences of the nonlinear sample map, {n_design} states design / {n_validation} validation at "
    "140/rev, lifted with the sample-and-hold; the loop holds the 29-tap band-pass delay line, the per-blade "
    "phase shift and four controller copies): dominant Floquet multipliers by Arnoldi on the factor-wise "
    "monodromy (residual-checked), spectral radius rho and margin 1 - rho. The identified models give secondary "
    "figures only.",
    "- Blade b uses blade 0's controller time-shifted by 7b controller samples (N/4 per blade); controllers "
    "are faded in over {fade_in} revolution(s); nonlinear closed-loop runs of {closed_loop_revolutions} revolutions "
    "(all controllers of a model in one batch), harmonics and peak voltage over the last {harmonic_revolutions}, "
    "growth per revolution fitted over the last {fit_revolutions}{divergence_note}.",
)
_IDENTIFICATION = (
    "Order {order} (paper: {paper_order}), horizon {horizon}; normalized "
    "output error {fit:.2e} on the identification records, **{heldout:.2e} "
    "on the held-out record** (raw) and **{heldout_bandpassed:.2e}** band-passed (the band-passed held-out "
    "error also chose the order, so it is a cross-validation figure, not an independent test). Validation-level model: "
    "order {validation_order}, held-out error "
    "{validation_heldout:.3f} (the other blades' inputs reach the blade through "
    "the shared inflow and act as unmodelled input there)."
)
_DESIGN_TABLE = (
    "| design | R (V^-2) | H2 open -> closed (certified, identified plant) | spectral radius, identified "
    "design-level plant (certificate) | spectral radius, identified validation-level model (secondary) | solver |",
    "|---|---|---|---|---|---|",
)
_DESIGN_ROW = "| {name} | {R:g} | {h2_open:.4g} -> {h2:.4g} | {rho:.4f} | {rho_v} | {solver}, {time:.1f} s |"
_LMI_INTRO = (
    "Multi-model static output feedback (one constant 1x6 gain for both generalized plants; start: "
    "{start}); certified H2 norms from the periodic Lyapunov equations of the full closed loops "
    "(LMI guaranteed costs: {guarantee}):"
)
_LMI_TABLE = (
    "| generalized plant | states | start H2 | POF-LMI H2 | POF-LMI spectral radius |",
    "|---|---|---|---|---|",
)
_LMI_ROW = "| {label} | {n_states} | {h2_start:.5g} | {h2_certified:.5g} | {spectral_radius:.4f} |"
_CLOSED_LOOP_TABLE = (
    "4/rev hub-load amplitudes of the nonlinear rotor (over the last {harmonic_revolutions} revolutions of a "
    "{revolutions}-revolution run) and, in parentheses, the reduction against the baseline of the same model "
    "(negative: an increase). A loop that is not stable (exact linearization or nonlinear run) has no steady "
    "amplitude: its row says so and gives what the run measured at its end.",
    "",
    "| model | controller | F_Z | M_X | M_Y | peak voltage (V) | stability | paper (F_Z / M_X / M_Y, voltage) |",
    "|---|---|---|---|---|---|---|---|",
)
_BASELINE_ROW = ("| {aero} | baseline 4/rev amplitude | {F_Z:.2f} N | {M_X:.1f} N m | {M_Y:.1f} N m | 0 | "
                 "open loop rho {rho} | |")
_STOPPED_ROW = "| {aero} | {name} | unstable | unstable | unstable | stopped at step {step} | {verdict} | {paper} |"
_UNSTABLE_ROW = ("| {aero} | {name} | not steady (end of run: {F_Z:.2f} N) | not steady ({M_X:.1f} N m) | "
                 "not steady ({M_Y:.1f} N m) | ({volts:.1f}) | **{verdict}** | {paper} |")
_REDUCTION_ROW = ("| {aero} | {name} | {F_Z:.2f} N ({rF_Z:.0f} %) | {M_X:.1f} N m ({rM_X:.0f} %) | "
                  "{M_Y:.1f} N m ({rM_Y:.0f} %) | {volts:.1f} | {verdict} | {paper} |")
_STABILITY_INTRO = (
    "Every closed loop on the exact linearization of each model (the certificate of every stability statement), "
    "beside the nonlinear divergence test (growth per revolution of the revolution-to-revolution change, fitted "
    "over the last revolutions of the run; < 1 decays). rho: spectral radius (per revolution), margin 1 - rho; the "
    "largest multipliers as |mu| at arg(mu)/2pi per rev; dominant mode: where its energy is."
)
_STABILITY_TABLE = (
    "| model | controller | rho (exact) | margin | largest multipliers | dominant mode | nonlinear growth/rev "
    "(revolutions) | verdict |",
    "|---|---|---|---|---|---|---|---|",
)
_STABILITY_ROW = ("| {aero} | {name} | {rho:.5f}{check} | {margin:+.4f} | {multipliers} | {mode} | {growth} | "
                  "{verdict} |")
_LINEAR_INTRO = (
    "The linear 4/rev prediction of the exact loop (its periodic response to the band-passed baseline) against the "
    "nonlinear run:"
)
_LINEAR_TABLE = (
    "| model | controller | linear F_Z / M_X / M_Y | nonlinear F_Z / M_X / M_Y | difference F_Z / M_X / M_Y | "
    "linear peak V |",
    "|---|---|---|---|---|---|",
)
_LINEAR_ROW = ("| {aero} | {name} | {l0:.3f} N / {l1:.2f} / {l2:.2f} N m | {n0:.3f} N / {n1:.2f} / {n2:.2f} N m | "
               "{d0:.3g} / {d1:.3g} / {d2:.3g} % | {v:.1f} |")
_LINEAR_NA_ROW = "| {aero} | {name} | no steady state ({verdict}) | | | |"
_ACCEPTANCE_INTRO = "Targets (every figure from the exact linearizations and the nonlinear runs above):"
_PAPER_DESIGN = "{0} / {1} / {2} %, < {volts:.0f} V"
_PAPER_VALIDATION = "M_X > {mx} %, < {volts:.0f} V"
_FIGURES = (
    "![design model]({bars_design})",
    "",
    "![validation model]({bars_validation})",
    "",
    "![voltage]({voltage})",
)
_BASELINE_DISCUSSION = (
    "Baseline: our 4/rev hub loads are {d_fz:.1f} N, {d_mx:.0f} N m, {d_my:.0f} N m on the design model "
    "and {v_fz:.1f} N, {v_mx:.0f} N m, {v_my:.0f} N m on the validation model: the validation "
    "aerodynamics ({validation_aero}) {change} the 4/rev loads ({ratios} times the design model's, F_Z / M_X / "
    "M_Y), {paper} the papers' free wake raised them tenfold (Brillante et al. 2016, Sec. 4.2). The plant is not "
    "MBDyn's, so the numbers differ. The blade "
    "authority (identified model) is {auth3:.2f} N of root shear per volt at 3/rev and {auth4:.2f} N/V at 4/rev, "
    "against {shear3:.0f} N (3/rev) and {shear4:.1f} N (4/rev) of design-model baseline root shear: voltages of "
    "tens of volts suffice there, far below the papers' 80 V."
)
_CLAIMS = {
    "design_ok": ("on the design model both periodic controllers reduce all three 4/rev hub loads by more than 30 % "
                  "with modest voltage",
                  "on the design model not every 4/rev hub load is reduced by more than 30 % by both controllers"),
    "stable_v": ("both remain stable on the validation model",
                 "not both controllers are stable on the validation model (exact linearization or nonlinear run)"),
    "moments_v": ("both keep reducing M_X and M_Y there", "not both keep reducing M_X and M_Y there"),
    "mx_below": "the validation-model reduction of M_X stays below the papers' 75 %",
    "fz_up": "F_Z 4/rev *increases* on the validation model",
}
_DISTURBANCE_INTRO = (
    "Why the validation results differ -- a linear check: the identified *design* model in closed loop, "
    "driven once by the design-model baseline and once by the validation-model baseline (3/rev and "
    "4/rev content of the six measurements), steady blade root shear |F_z| at 3/rev and 4/rev (N):"
)
_DISTURBANCE_TABLE = (
    "| controller | baseline of | open loop 3/rev, 4/rev | closed loop 3/rev, 4/rev |",
    "|---|---|---|---|",
)
_DISTURBANCE_ROW = "| {name} | {aero} model | {open3:.1f}, {open4:.2f} | {closed3:.1f}, {closed4:.2f} |"
_DISTURBANCE_EXPLANATION = (
    "The validation baseline's 3/rev root shear is {ratio3} than the design baseline's and "
    "shifted by {shift3:+.0f} deg, its 4/rev {ratio4} and shifted by {shift4:+.0f} deg: the same "
    "controller meets a different disturbance on the very same linear design model (table). The blade's own "
    "response to voltage changes by at most {auth_change:.0f} % between the two aerodynamic models "
    "(identified: {auth3:.2f} vs "
    "{auth3_v:.2f} N/V at 3/rev, {auth4:.2f} vs {auth4_v:.2f} N/V at 4/rev"
    "{coupling}"
    "). {w_dist}"
)
_W_DIST_NOTE = {
    "coherent": ("W_dist here shares one amplitude per harmonic between the six sensors, so the H2 estimator and "
                 "the gains encode the design baseline's sensor-to-sensor phase pattern."),
    "per-measurement": ("W_dist here has one independent shaping filter per measurement, so the H2 estimator is not "
                        "tied to the design baseline's sensor-to-sensor phase pattern; to a constant static gain, the "
                        "independent accelerometer disturbances of that model are noise it cannot average out, and "
                        "the POF gain is {pof_gain} V per (N, m/s^2)."),
    "mixed": ("The POF's W_dist is the sum of a shared amplitude per harmonic (the design baseline's sensor-to-sensor "
              "pattern) and one independent shaping filter per measurement, correlation {coherence:g} between the "
              "sensors' complex amplitudes: a constant static gain can combine the sensors only where their disturbances are correlated, "
              "and the independent part keeps the estimator and the gains from being locked to the design pattern "
              "(the measured trade-off is in the docstring of `studio.workflows.bo105.models`). The POF gain is "
              "{pof_gain} V per (N, m/s^2)."),
}
_COUPLING = (
    "; exciting all four blades in phase at 4/rev changes blade 0's response by {percent:.1f} %: the multi-blade "
    "coupling of the shared inflow"
)


def _times(ratio: float, digits: str) -> str:
    """``ratio`` = design / validation as "2.4 times smaller" or "2.4 times larger"."""
    return f"{ratio:{digits}} times smaller" if ratio >= 1 else f"{1 / ratio:{digits}} times larger"

# ---------------------------------------------------------------------------------------
# Sections
# ---------------------------------------------------------------------------------------


def header_section(res: WorkflowResult) -> list[str]:
    """Title, quick-mode note and what the workflow does."""
    intro = _INTRO.format(validation_aero=_VALIDATION_AERO[_validation_aero(res)])
    return [_TITLE, "", (_QUICK if res.config.quick else ""), "", intro, ""]


def _validation_aero(res: WorkflowResult) -> str:
    """The aerodynamics of the validation model (that of its trim)."""
    return res.baselines["validation"].trim.aero


def _one_w_dist(w) -> str:
    """W_dist of the weights ``w`` in words, with its state count and poles (:func:`studio.workflows.bo105.models.disturbance_poles`)."""
    poles = disturbance_poles(w)
    nd = poles.size
    if w.disturbance == "coherent":
        return (f"per harmonic (3, 4/rev) one random complex amplitude shared by all six measurements (2 states, "
                f"pole {w.r_dist}) mapped with the baseline's harmonic coefficients (amplitudes and relative phases "
                f"between the sensors), {nd} states")
    span = f"{nd} states with distinct poles from {poles.max():g} down to {poles.min():.4f} (simple multipliers for the " \
           f"Riccati solvers)"
    if w.disturbance == "mixed":
        return (f"per harmonic (3, 4/rev) one random complex amplitude shared by all six measurements (the "
                f"baseline's pattern: amplitudes and relative phases between the sensors) plus one shaping filter per "
                f"measurement (Brillante et al. 2016, Fig. 3.4: an independent amplitude scaled by that measurement's "
                f"own baseline harmonic), mean squares {w.coherence:g} and {1 - w.coherence:.2g} of the baseline's, "
                f"i.e. the sensors' complex harmonic amplitudes have correlation {w.coherence:g}; {span}")
    return (f"one shaping filter per measurement (Brillante et al. 2016, Fig. 3.4): per measurement and harmonic "
            f"(3, 4/rev) an independent random complex amplitude (2 states) scaled by that measurement's own "
            f"baseline harmonic, {span}")


def _w_dist_text(res: WorkflowResult) -> str:
    """W_dist of the H2 design and, when its weights differ, of the POF and LMI designs."""
    cfg = res.config
    if cfg.pof_weights == cfg.weights:
        return _one_w_dist(cfg.weights)
    w = cfg.weights
    same = ("" if replace(cfg.pof_weights, r_dist=w.r_dist, control_weight=w.control_weight) == w
            else "; other weights differ too")
    return (f"H2: {_one_w_dist(w)}. POF and LMI (their own weights, as the paper tunes the POF's weighting "
            f"separately, Fig. 3.6): {_one_w_dist(cfg.pof_weights)}{same}")


def _perf_text(res: WorkflowResult) -> str:
    w = res.config.weights
    if not w.normalized:
        return f"weights {tuple(w.perf_weights)} N^-1"
    c = np.abs(res.baselines["design"].root_shear)
    eff = np.asarray(w.perf_weights, dtype=float) / c
    return (f"relative weights {tuple(w.perf_weights)} on the coefficients divided by their own baseline amplitudes "
            f"(design model {c[0]:.1f} N at 3/rev, {c[1]:.2f} N at 4/rev: {eff[0]:.3g} and {eff[1]:.3g} N^-1), so the "
            f"4/rev root shear, which builds the 4/rev hub force, weighs as much as the 3/rev one, which builds the "
            f"4/rev hub moments")


def _tuning_text(res: WorkflowResult) -> str:
    cfg = res.config
    grids = "; ".join(f"{m}: {', '.join(f'{R:g}' for R in grid)} V^-2"
                      for m, grid in (("H2", cfg.R_grid), ("POF", cfg.R_pof_grid)))
    if not res.tuning:
        return f"none (the first R of each grid: {grids}); the LMI design uses the R of the POF design."
    return (f"on the exact linearizations -- for each design method and each R of its grid ({grids}) the design is "
            f"closed on both exact loops, and the R kept is the one with the largest worst 4/rev hub-load reduction "
            f"of the linear periodic responses (both models, all three loads) among those with rho < "
            f"{cfg.robust_margin} on both and voltage <= {cfg.voltage_limit:.0f} V (table below); the POF design "
            f"starts from the zero gain for the first R and from the previous gain for the others. The LMI design "
            f"uses the R of the POF design. The paper's R = 5000 is in its own units.")


def modelling_section(res: WorkflowResult) -> list[str]:
    """The modelling choices, with the configured record lengths and weights."""
    cfg, w = res.config, res.config.weights
    ex = res.exact_models
    n = {aero: ("?" if ex is None or aero not in ex else ex[aero].system.n_states) for aero in MODELS}
    short = cfg.closed_loop_revolutions < MIN_REVOLUTIONS
    fields = dict(
        blade=_BLADE[cfg.blade],
        identification_revolutions=cfg.identification_revolutions, noise=w.noise, r_perf=w.r_perf,
        w_dist=_w_dist_text(res), perf=_perf_text(res), tuning=_tuning_text(res),
        plant_order=res.plant.system.n_states, paper_plant_order=PUBLISHED.plant_order,
        n_design=n["design"], n_validation=n["validation"], fade_in=cfg.fade_in,
        closed_loop_revolutions=cfg.closed_loop_revolutions, harmonic_revolutions=cfg.harmonic_revolutions,
        fit_revolutions=cfg.divergence_fit_revolutions,
        divergence_note=(f" -- shorter than {MIN_REVOLUTIONS} revolutions, so no run is called decaying: "
                         f"**{NOT_TESTED}**" if short else ""),
    )
    return (["### Modelling choices", "", _VALIDATION_MODEL[_validation_aero(res)]]
            + [t.format(**fields) for t in _MODELLING] + [""])


def identification_section(res: WorkflowResult, files: Mapping[str, str]) -> list[str]:
    """Identified orders and held-out errors, and the singular-value figure."""
    ident, vident = res.identification.result, res.validation_identification.result
    text = _IDENTIFICATION.format(
        order=ident.order, paper_order=PUBLISHED.identified_order, horizon=ident.horizon, fit=ident.fit.error,
        heldout=ident.validation.error, heldout_bandpassed=res.heldout_bandpassed_error,
        validation_order=vident.order, validation_heldout=vident.validation.error,
    )
    return ["### Identification", "", text, "", f"![singular values]({files['sv']})", ""]


def _design_row(d: Design) -> str:
    c = d.result.certificate
    rv = "n/a" if d.rho_validation_model is None else f"{d.rho_validation_model:.4f}"
    return _DESIGN_ROW.format(name=d.name, R=d.control_weight, h2_open=d.result.h2_open_loop, h2=c.h2,
                              rho=c.spectral_radius, rho_v=rv, solver=d.solver_name, time=d.solver_time_s)


def _tuning_lines(res: WorkflowResult) -> list[str]:
    if not res.tuning:
        return []
    chosen = {d.name: d.control_weight for d in res.designs}
    lines = ["Tuning of R on the exact linearizations (linear periodic responses of the exact loops):", "",
             "| method | R (V^-2) | rho design | rho validation | worst 4/rev reduction | peak V (linear) | "
             "H2 (identified plant) | admissible | kept |", "|---|---|---|---|---|---|---|---|---|"]
    for row in res.tuning:
        rho = [row.rho.get(a, float("nan")) for a in MODELS]
        kept = "**yes**" if chosen.get(row.method) == row.control_weight else ""
        lines.append(f"| {row.method} | {row.control_weight:g} | {rho[0]:.4f} | {rho[1]:.4f} | "
                     f"{_pct(row.worst_reduction)} | {_v(row.peak_voltage)} | {row.h2_closed_loop:.4g} | "
                     f"{'yes' if row.admissible else 'no'} | {kept} |")
    notes = [f"{d.name}: {d.notes}." for d in res.designs if d.notes]
    return lines + [""] + ([" ".join(notes), ""] if notes else [])


def _pct(x) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.1f} %"


def _v(x) -> str:
    return "n/a" if x is None or not np.isfinite(x) else f"{x:.1f} V"


def _lmi_lines(res: WorkflowResult) -> list[str]:
    s = res.lmi
    if s is None:
        return []
    lines = ["", _LMI_INTRO.format(start=s.start, guarantee=s.guarantee), "", *_LMI_TABLE]
    lines += [_LMI_ROW.format(label=r.label, n_states=r.n_states, h2_start=r.h2_start, h2_certified=r.h2_certified,
                              spectral_radius=r.spectral_radius) for r in s.plants]
    if s.accepted_h2:
        lines += ["", "Worst-case certified H2 over the accepted steps: "
                  + " -> ".join(f"{h:.5g}" for h in s.accepted_h2) + "."]
    return lines


def designs_section(res: WorkflowResult) -> list[str]:
    """Certificates of every design, the H2 tuning sweep and the LMI design's record."""
    lines = ["### Designs and certificates (on the identified generalized plant)", "", *_DESIGN_TABLE]
    lines += [_design_row(d) for d in res.designs]
    status = res.lmi_status
    if status == "not requested":
        status += (" (off by default: it costs more than the other designs together, see `WorkflowConfig.lmi`; "
                   "`WorkflowConfig(lmi=True)` runs it)")
    lines += _identified_disagreements(res)
    lines += ["", *_tuning_lines(res), f"LMI design: {status}."]
    return lines + _lmi_lines(res)


def _identified_disagreements(res: WorkflowResult) -> list[str]:
    """A sentence for every design whose identified-model radius contradicts the exact linearization's."""
    out = []
    err = res.validation_identification.result.validation.error
    for d in res.designs:
        run = d.runs.get("validation")
        rho_id = d.rho_validation_model
        if run is None or run.exact is None or rho_id is None:
            continue
        if (rho_id >= 1.0) != (run.exact.spectral_radius >= 1.0):
            out.append(f"{d.name}: the validation-level *identified* model (held-out error {err:.3f}) gives a "
                       f"closed-loop spectral radius of {rho_id:.4g}, the exact linearization of the validation "
                       f"rotor {run.exact.spectral_radius:.4f} -- the identified stand-in is wrong about stability "
                       f"here, which is why no verdict rests on it.")
    return ["", " ".join(out)] if out else []


def _paper_column(aero: str, name: str) -> str:
    if aero == "design" and name in PUBLISHED.design_reductions:
        return _PAPER_DESIGN.format(*PUBLISHED.design_reductions[name], volts=PUBLISHED.design_max_voltage)
    if aero == "validation" and name in ("H2", "POF"):
        return _PAPER_VALIDATION.format(mx=PUBLISHED.validation_M_X_reduction_min,
                                        volts=PUBLISHED.validation_max_voltage)
    return ""


def _closed_loop_row(aero: str, d: Design, baseline: np.ndarray, label: str | None = None) -> str:
    """Row of ``d`` on model ``aero``; ``label`` names the model in the table (default ``aero``)."""
    run, paper = d.runs[aero], _paper_column(aero, d.name)
    label = aero if label is None else label
    if run.stopped:
        return _STOPPED_ROW.format(aero=label, name=d.name, step=run.diverged_at, verdict=run.verdict, paper=paper)
    h = run.harmonics[0]
    if not run.stable:
        return _UNSTABLE_ROW.format(aero=label, name=d.name, F_Z=h[0], M_X=h[1], M_Y=h[2], volts=run.peak_voltage,
                                    verdict=_short_verdict(run), paper=paper)
    red = run.reduction_percent
    return _REDUCTION_ROW.format(aero=label, name=d.name, F_Z=h[0], M_X=h[1], M_Y=h[2], rF_Z=red[0], rM_X=red[1],
                                 rM_Y=red[2], volts=run.peak_voltage, verdict=_short_verdict(run), paper=paper)


def _short_verdict(run) -> str:
    """The verdict with the figure behind it: exact rho and nonlinear growth per revolution."""
    parts = []
    if run.exact is not None:
        parts.append(f"rho {run.exact.spectral_radius:.4f}")
    if run.stopped:
        parts.append(f"nonlinear run stopped at controller step {run.diverged_at}")
    elif run.divergence is not None:
        parts.append(f"growth {run.divergence.growth_per_rev:.4f}/rev")
    return f"{run.verdict} ({', '.join(parts)})" if parts else run.verdict


def _open_loop_rho(res: WorkflowResult, aero: str) -> str:
    rho = res.open_loop_rho.get(aero) if res.open_loop_rho else None
    return "n/a" if rho is None else f"{rho:.4f}"


def closed_loop_section(res: WorkflowResult, files: Mapping[str, str]) -> list[str]:
    """4/rev amplitudes (and reductions) with peak voltages and verdicts beside the papers', and the figures."""
    cfg = res.config
    lines = ["", "### Closed loop: 4/rev hub loads and voltage", ""]
    lines += [t.format(harmonic_revolutions=cfg.harmonic_revolutions, revolutions=cfg.closed_loop_revolutions)
              for t in _CLOSED_LOOP_TABLE]
    for aero in MODELS:
        b = res.baselines[aero].hub_harmonics
        label = res.model_label(aero)
        lines.append(_BASELINE_ROW.format(aero=label, F_Z=b[0, 0], M_X=b[0, 1], M_Y=b[0, 2],
                                          rho=_open_loop_rho(res, aero)))
        lines += [_closed_loop_row(aero, d, b[0], label) for d in res.designs if aero in d.runs]
    return lines + ["", *(t.format(**files) for t in _FIGURES), ""]


def _multiplier_text(mu, count: int = 4) -> str:
    out, seen = [], 0
    for m in mu:
        if seen >= count:
            break
        if m.imag < -1e-12 * abs(m):
            continue  # the conjugate of one listed
        ang = np.angle(m) / (2 * np.pi)
        out.append(f"{abs(m):.4f}" + ("" if abs(m.imag) <= 1e-12 * abs(m) else f" at ±{abs(ang):.3f}"))
        seen += 1
    return ", ".join(out)


def _mode_text(chk) -> str:
    mode = chk.stability.dominant_mode
    if mode is None:
        return ""
    name, frac = max(mode.groups.items(), key=lambda kv: kv[1])
    return f"{name} {100 * frac:.0f} %, {mode.frequency:.2f}/rev"


def _nonlinear_disagreements(res: WorkflowResult, rows) -> list[str]:
    """A sentence for every loop that is stable on the exact linearization but whose nonlinear run is not."""
    out = []
    for aero, d in rows:
        run = d.runs[aero]
        if run.exact is None or run.exact.verdict != "stable" or run.divergence is None:
            continue
        if run.stopped:
            how = (f"was stopped at controller step {run.diverged_at} (voltage above {res.config.max_voltage:g} V or "
                   f"state not finite)")
        elif run.divergence.verdict == "unstable":
            how = f"grows by {run.divergence.growth_per_rev:.4f} per revolution"
        else:
            continue
        peak = run.exact.linear_peak_voltage
        out.append(f"{d.name} on the {res.model_label(aero)} model: stable on the exact linearization (rho "
                   f"{run.exact.spectral_radius:.4f}"
                   + ("" if peak is None else f", linear peak voltage {peak:.0f} V")
                   + f"), but its nonlinear run {how}: the loop leaves the range where the linearization about the "
                   f"trim holds, so it is reported unstable.")
    return ["", " ".join(out)] if out else []


def stability_section(res: WorkflowResult) -> list[str]:
    """Closed-loop multipliers of every controller on both exact linearizations, and the divergence tests."""
    rows = [(aero, d) for aero in MODELS for d in res.designs if aero in d.runs]
    if not any(d.runs[aero].exact is not None for aero, d in rows):
        return []
    lines = ["", "### Stability on the exact linearization and divergence test", "", _STABILITY_INTRO, "",
             *_STABILITY_TABLE]
    for aero, d in rows:
        run = d.runs[aero]
        chk, div = run.exact, run.divergence
        if chk is None:
            continue
        check = ("" if chk.spectral_radius_check_step is None
                 else f" (check step {chk.spectral_radius_check_step:.5f})")
        growth = "not run" if div is None else (
            f"{div.growth_per_rev:.4f} ({div.revolutions}; {div.verdict})" if div.stopped_at is None
            else f"stopped at step {div.stopped_at} ({div.verdict})")
        lines.append(_STABILITY_ROW.format(aero=res.model_label(aero), name=d.name, rho=chk.spectral_radius, check=check,
                                           margin=chk.margin, multipliers=_multiplier_text(chk.multipliers),
                                           mode=_mode_text(chk), growth=growth, verdict=f"**{run.verdict}**"))
    lines += _nonlinear_disagreements(res, rows)
    lines += ["", _LINEAR_INTRO, "", *_LINEAR_TABLE]
    for aero, d in rows:
        run = d.runs[aero]
        agree = run.linear_agreement
        if agree is None:
            lines.append(_LINEAR_NA_ROW.format(aero=res.model_label(aero), name=d.name, verdict=run.verdict))
            continue
        lin, nl = run.exact.linear_harmonics[0], run.harmonics[0]
        lines.append(_LINEAR_ROW.format(aero=res.model_label(aero), name=d.name, l0=lin[0], l1=lin[1], l2=lin[2],
                                        n0=nl[0], n1=nl[1],
                                        n2=nl[2], d0=100 * agree[0], d1=100 * agree[1], d2=100 * agree[2],
                                        v=run.exact.linear_peak_voltage))
    return lines + [""]


def acceptance_section(res: WorkflowResult) -> list[str]:
    """Every target, met or not, with its figure (:mod:`studio.workflows.bo105.acceptance`)."""
    from studio.workflows.bo105.acceptance import acceptance

    lines = ["", "### Targets", "", _ACCEPTANCE_INTRO, ""]
    for item in acceptance(res):
        mark = "met" if item.met else ("**not met**" if item.met is False else "not measured")
        lines.append(f"- {item.target}: {mark} -- {item.figure}.")
    return lines + [""]


def _baseline_paragraph(res: WorkflowResult) -> str:
    b_d, b_v = res.baselines["design"].hub_harmonics, res.baselines["validation"].hub_harmonics
    auth = res.checks.authority.get("design", np.full(2, np.nan))
    shear = np.abs(res.baselines["design"].root_shear)
    ratio = b_v[0] / b_d[0]
    change = ("*raises*" if np.all(ratio > 1) else "*lowers*" if np.all(ratio < 1) else "raises some and lowers some of")
    return _BASELINE_DISCUSSION.format(
        d_fz=b_d[0, 0], d_mx=b_d[0, 1], d_my=b_d[0, 2], v_fz=b_v[0, 0], v_mx=b_v[0, 1], v_my=b_v[0, 2],
        validation_aero=_VALIDATION_AERO[_validation_aero(res)], change=change,
        ratios=" / ".join(f"{r:.2g}" for r in ratio), paper="as" if np.all(ratio > 1) else "whereas",
        auth3=auth[0], auth4=auth[1], shear3=shear[0], shear4=shear[1],
    )


def _design_bullet(d: Design) -> str:
    txt = f"- **{d.name}**: "
    for aero in MODELS:
        run = d.runs.get(aero)
        if run is None:
            continue
        if not run.stable:
            txt += f"**{_short_verdict(run)} on the {aero} model**; "
            continue
        h, r = run.harmonics[0], run.reduction_percent
        txt += (f"{aero} model {h[0]:.2f} N / {h[1]:.1f} N m / {h[2]:.1f} N m ({r[0]:.0f} / {r[1]:.0f} / {r[2]:.0f} %, "
                f"F_Z / M_X / M_Y) at {run.peak_voltage:.0f} V, rho {run.exact.spectral_radius:.4f}; ")
    return txt.rstrip("; ") + "."


def _verdict(res: WorkflowResult) -> str:
    """What holds of the papers' qualitative result for the two periodic controllers (H2, POF), and what does not.

    Stability comes from the exact linearization and the divergence test
    (:attr:`~studio.workflows.bo105.results.ClosedLoopRun.stable`), never from the identified models.
    """
    runs = {d.name: d.runs for d in res.designs}
    main = [n for n in ("H2", "POF") if n in runs]
    red = {n: {aero: runs[n][aero].steady_reduction for aero in MODELS} for n in main}
    design_ok = all(red[n]["design"] is not None and np.all(red[n]["design"] > 30) for n in main)
    stable_v = all(runs[n]["validation"].stable for n in main)
    moments_v = stable_v and all(np.all(red[n]["validation"][1:] > 0) for n in main)
    mx_75 = stable_v and all(red[n]["validation"][1] > 75 for n in main)
    fz_up = stable_v and any(red[n]["validation"][0] < 0 for n in main)
    holds, fails = [], []

    def claim(key, ok):
        (holds if ok else fails).append(_CLAIMS[key][0] if ok else _CLAIMS[key][1])

    claim("design_ok", design_ok)
    claim("stable_v", stable_v)
    if stable_v and not all(runs[n]["validation"].verdict == "stable" for n in main):
        holds[-1] += f" on the exact linearization (nonlinear runs {NOT_TESTED})"
    if stable_v:
        claim("moments_v", moments_v)
        if not mx_75:
            fails.append(_CLAIMS["mx_below"])
    else:
        bad = [f"{n} ({_short_verdict(runs[n]['validation'])})" for n in main if not runs[n]["validation"].stable]
        fails.append("unstable on the validation model: " + ", ".join(bad))
    if fz_up:
        fails.append(_CLAIMS["fz_up"])
    return ("What holds: " + ("; ".join(holds) if holds else "none of the papers' qualitative claims") + ". "
            "What does not: " + ("; ".join(fails) if fails else "nothing") + ".")


def _disturbance_lines(res: WorkflowResult) -> list[str]:
    chk = res.checks
    if not chk.disturbance:
        return []
    lines = [_DISTURBANCE_INTRO, "", *_DISTURBANCE_TABLE]
    for name, per_model in chk.disturbance.items():
        for aero, v in per_model.items():
            c = np.abs(res.baselines[aero].root_shear)
            lines.append(_DISTURBANCE_ROW.format(name=name, aero=aero, open3=c[0], open4=c[1],
                                                 closed3=v[0], closed4=v[1]))
    cd, cv = res.baselines["design"].root_shear, res.baselines["validation"].root_shear
    ratio = np.abs(cd) / np.abs(cv)
    shift = np.rad2deg(np.angle(cv / cd))
    auth = chk.authority.get("design", np.full(2, np.nan))
    auth_v = chk.authority.get("validation", np.full(2, np.nan))
    coupling = "" if chk.inflow_coupling is None else _COUPLING.format(percent=100 * chk.inflow_coupling)
    pof = next((d for d in res.designs if d.name == "POF"), None)
    gain = "n/a" if pof is None else "[" + ", ".join(f"{g:.3g}" for g in np.asarray(pof.controller.F)[0, 0]) + "]"
    w = res.config.pof_weights  # the note explains the POF gain
    note = _W_DIST_NOTE[w.disturbance].format(pof_gain=gain, coherence=w.coherence)
    auth_change = 100 * float(np.max(np.abs(np.asarray(auth_v) / np.asarray(auth) - 1)))
    text = _DISTURBANCE_EXPLANATION.format(ratio3=_times(ratio[0], ".2f"), shift3=shift[0],
                                           ratio4=_times(ratio[1], ".1f"), shift4=shift[1], auth_change=auth_change,
                                           auth3=auth[0], auth3_v=auth_v[0], auth4=auth[1], auth4_v=auth_v[1],
                                           coupling=coupling, w_dist=note)
    return lines + ["", text]


def discussion_section(res: WorkflowResult) -> list[str]:
    """Where the papers' qualitative result holds and where it does not, from the numbers."""
    lines = ["### Discussion", "", _baseline_paragraph(res), ""]
    lines += [_design_bullet(d) for d in res.designs]
    lines += ["", _verdict(res), ""]
    return lines + _disturbance_lines(res)


def timings_section(res: WorkflowResult) -> list[str]:
    """Seconds per step (wall clock, and CPU where recorded)."""
    cpu = res.cpu_timings or {}
    parts = [f"{k} {v:.1f} s" + (f" (CPU {cpu[k]:.1f} s)" if k in cpu else "") for k, v in res.timings.items()]
    return ["", "Timings: " + ", ".join(parts) + ".", ""]


def report_lines(res: WorkflowResult, files: Mapping[str, str]) -> list[str]:
    """Markdown lines of the Bo105 section (``files``: figure key -> file name, from ``report_figures``)."""
    return (header_section(res) + modelling_section(res) + identification_section(res, files)
            + designs_section(res) + closed_loop_section(res, files) + stability_section(res)
            + discussion_section(res) + acceptance_section(res) + timings_section(res))

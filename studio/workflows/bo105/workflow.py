r"""Bo105 active-twist individual blade control: the end-to-end job of Brillante et al. 2015, 2016.

Brillante, Morandini & Mantegazza, "Periodic controllers for vibration reduction using actively
twisted blades", The Aeronautical Journal 120 (2016) (Secs 3-4) and "Periodic output
feedback control for helicopter vibration reduction", IFASD 2015.  This module runs the steps
in order (:func:`run_workflow`), writes the report section (:func:`bo105_report_section`, what
``pstudio demo`` calls) and runs the workflow alone with its machine-readable results
(:func:`run`, what ``pstudio bo105`` calls).  The steps and every modelling choice:

1. **Baseline** (:func:`~studio.workflows.bo105.steps.baseline_step`).  The rotor of
   :mod:`plants.bo105` with the blade :attr:`WorkflowConfig.blade` (default the modes up to
   6/rev, :meth:`plants.bo105.Bo105Rotor.six_per_rev`; ``"table-1"`` the four-mode blade) trimmed at :math:`\mu = 0.23` to :math:`T_Z` = 20 010 N,
   :math:`M_X` = 746 N m, :math:`M_Y` = -85 N m (Brillante et al. 2016, Sec. 3.1) with the
   design aerodynamics (BEM + Drees) and with the validation aerodynamics
   (:attr:`WorkflowConfig.validation_aero`: ``"validation"``, Pitt--Peters dynamic inflow +
   indicial lift, or ``"wake"``, the same plus the frozen higher-harmonic inflow of the
   prescribed tip-vortex wake of :mod:`plants.bo105_wake`, Brillante et al. 2016, Sec. 2.2
   and Beddoes 1985; the papers used a free wake).  Every later step keyed ``"validation"``
   uses that trim.  The hub-load harmonics 4, 8, 12/rev come from the trimmed periodic orbit.
2. **Identification** (:func:`~studio.workflows.bo105.steps.identification_step`; Brillante et
   al. 2016, Sec. 3.1).  40 V peak random voltage low-passed at 6/rev, generated at the
   controller rate and held over the 5 simulation samples (so the 28/rev model is the exact
   sample-and-hold model the controller sees; this is the 140 -> 28 decimation); all four
   blades excited independently (design-model blades are independent), blades 0-2 identify,
   blade 3 is the held-out record; the records are the odd part of a run with +V and one with
   -V (baseline and even-order nonlinear response cancel); periodic MOESP with the order at
   the smallest clear singular-value gap whose band-passed model fits the band-passed held-out
   record to 1 % (:func:`studio.workflows.bo105.models.identify_blade`; 14 for the six-per-rev
   blade, 6 for Table 1's).  The band-pass to 3/rev and 4/rev is applied to
   the identified model exactly (:func:`studio.workflows.bo105.models.bandpassed_model`; the
   reason -- it would *add* states here -- is in :mod:`studio.workflows.bo105.models`).  The
   validation model is identified the same way (blades coupled through the inflow, so the
   other blades' inputs act as noise there): the "validation-level identified model", around
   which the LMI design's second plant is built (it also gives secondary spectral radii; no
   stability claim rests on it).
3. **Generalized plant** (:func:`studio.workflows.bo105.models.generalized_plant`; Brillante et
   al. 2016, eq. 3.8, Fig. 3.3), N = 28: band-passed blade model (order + 28 states: 42 with
   the six-per-rev blade, 34 with Table 1's), W_dist built from that model's own baseline: a
   shared amplitude per harmonic plus one shaping filter per measurement (28 states with
   distinct poles; Brillante et al. 2016, Fig. 3.4), sensor noise 0.1 N / 0.1 m s^-2,
   performance W_perf on the 3/rev and 4/rev coefficients of F_z normalized by their baseline
   amplitudes (4 states), control weight R: 74 states (66 with Table 1's blade; Brillante et
   al. 2016: 44 = 14 + 30 filter states).  The POF and LMI designs use their own weights
   (``WorkflowConfig.pof_weights``: narrower disturbance filters).
   The validation-level plant is built the same way around the validation-level identified
   model with the validation baseline.
4. **Exact linearization** (:func:`studio.workflows.bo105.verification.linearization_step`): the
   trimmed four-blade rotor of each aerodynamic model linearized about its orbit (56 and 219
   states at 140/rev with the six-per-rev blade, 32 and 195 with Table 1's; step-size check),
   once, reused by every loop below.
5. **Designs** (:mod:`studio.workflows.bo105.designs`) on the design-level plant: the periodic H2
   compensator from the two periodic Riccati equations (Brillante et al. 2016, Sec. 3.2,
   Appendix) and periodic static output feedback with one constant 1x6 gain (Brillante et al.
   2016, Sec. 3.3; Brillante et al. 2015), each with R tuned on the exact linearizations
   (:func:`~studio.workflows.bo105.designs.tune`: the largest worst 4/rev reduction with
   rho < ``robust_margin`` on both exact loops and voltage <= ``voltage_limit``); optionally
   an LMI design (:func:`~studio.workflows.bo105.designs.design_lmi`: one constant static gain
   with a worst-case H2 cost over the design- and the validation-level generalized plant,
   convex--concave LMI steps started at the POF gain) through :mod:`lmi`.
6. **Verification** (:mod:`studio.workflows.bo105.verification`,
   :mod:`studio.workflows.bo105.evaluation`): every controller closed on both exact
   linearizations (dominant Floquet multipliers, spectral radius and margin, the linear 4/rev
   prediction) and on the nonlinear rotor of both models (:mod:`studio.workflows.bo105.closed_loop`:
   the four blades, blade-0 controller time-shifted by N/4 = 7 samples per blade, 28/rev
   sample-and-hold on the 140/rev simulation, the sensor band-pass in the loop, faded in over
   ``fade_in`` revolutions, ``closed_loop_revolutions`` = 100 revolutions, all controllers of
   one model in one batch), with the divergence test (growth per revolution;
   :mod:`studio.workflows.bo105.divergence`); 4/rev (8, 12/rev) hub-load harmonics and the peak
   voltage over the last ``harmonic_revolutions``; then the linear checks the report's
   discussion uses.  A loop is called stable only when its exact-loop spectral radius is below
   1 and its nonlinear run decays; the targets are checked by
   :mod:`studio.workflows.bo105.acceptance`.

Where the rest lives: the configuration in :mod:`~studio.workflows.bo105.config`, the typed
results in :mod:`~studio.workflows.bo105.results`, the report prose in
:mod:`~studio.workflows.bo105.report`, the figures in :mod:`~studio.workflows.bo105.figures`,
the JSON results in :mod:`~studio.workflows.bo105.summary`.  The names of the steps are
re-exported here, so ``workflow.design_h2`` etc. keep working.
"""

from __future__ import annotations

import json
import os
import time
from contextlib import contextmanager
from dataclasses import replace
from pathlib import Path
from typing import TextIO

from periodic.errors import InvalidArgumentError
from periodic.validation import instance

from studio.workflows.bo105.config import WorkflowConfig, rotor_of
from studio.workflows.bo105.designs import design_h2, design_lmi, design_pof, spectral_radius_on
from studio.workflows.bo105.evaluation import (
    blade_authority,
    closed_loop_step,
    disturbance_check,
    evaluate_design,
    evaluate_designs,
    inflow_coupling,
    linear_checks,
)
from studio.workflows.bo105.figures import report_figures
from studio.workflows.bo105.report import PUBLISHED, report_lines
from studio.workflows.bo105.results import (
    LOADS,
    Baseline,
    ClosedLoopRun,
    Design,
    IdentificationStep,
    LinearChecks,
    LmiSummary,
    TuningRow,
    WorkflowResult,
)
from studio.workflows.bo105.steps import _records  # noqa: F401  (re-exported for the tests)
from studio.workflows.bo105.steps import baseline_step, identification_step, plant_step, progress
from studio.workflows.bo105.summary import results_dict
from studio.workflows.bo105.verification import ExactModels, exact_check, linearization_step

__all__ = [
    "PUBLISHED",
    "LOADS",
    "REPORT_FILE",
    "RESULTS_FILE",
    "WorkflowConfig",
    "Baseline",
    "IdentificationStep",
    "TuningRow",
    "ClosedLoopRun",
    "Design",
    "LmiSummary",
    "LinearChecks",
    "WorkflowResult",
    "baseline_step",
    "identification_step",
    "plant_step",
    "design_h2",
    "design_pof",
    "design_lmi",
    "closed_loop_step",
    "evaluate_design",
    "evaluate_designs",
    "linearization_step",
    "exact_check",
    "ExactModels",
    "spectral_radius_on",
    "disturbance_check",
    "blade_authority",
    "inflow_coupling",
    "linear_checks",
    "run_workflow",
    "report_figures",
    "report_lines",
    "results_dict",
    "bo105_report_section",
    "run",
]

#: File names :func:`run` writes into its output directory (besides the figures).
REPORT_FILE = "bo105.md"
RESULTS_FILE = "results.json"


@contextmanager
def _timed(timings: dict, label: str, cpu: dict | None = None):
    """Set ``timings[label]`` to the wall-clock seconds of the ``with`` block (``cpu[label]``: CPU seconds)."""
    t, c = time.perf_counter(), time.process_time()
    yield
    timings[label] = time.perf_counter() - t
    if cpu is not None:
        cpu[label] = time.process_time() - c


# ---------------------------------------------------------------------------------------
# The whole job, as named stages
# ---------------------------------------------------------------------------------------


def _identify(baselines: dict, config: WorkflowConfig, log) -> tuple[IdentificationStep, IdentificationStep]:
    """Step 2 on the design model (order from the singular values) and on the validation model."""
    design = identification_step(baselines["design"].trim, config.identification_revolutions, config.seed, log=log)
    validation = identification_step(
        baselines["validation"].trim, config.validation_identification_revolutions, config.seed + 1,
        order=config.validation_order, log=log,
    )
    return design, validation


def _lmi_stage(plant, bandpassed_validation, validation_trim, config: WorkflowConfig, pof: Design, log):
    """The LMI design from the POF gain at the POF's R; ``(Design or None, status)``.

    The validation-level generalized plant is built around the validation-level identified
    model with the *validation* model's own baseline (as the design-level one is with the
    design baseline).
    """
    vplant = plant_step(bandpassed_validation, validation_trim, plant.weights)
    design, status = design_lmi(plant, vplant, config, log, start=pof.result.controller["F"])
    if design is not None:
        design = replace(design, rho_validation_model=spectral_radius_on(bandpassed_validation, design.controller))
    return design, status


def _design(Gf, Gfv, trims, config: WorkflowConfig, timings: dict, log, exact, cpu=None):
    """Step 4: H2 and POF (R tuned on the exact linearizations) and, if configured, the LMI design.

    Returns ``(designs, tuning rows, lmi status, generalized plant at the POF's R)``.
    """
    trim = trims["design"]
    with _timed(timings, "H2 design (incl. R tuning)", cpu):
        h2, tuning = design_h2(Gf, trim, config, Gfv, log, exact_models=exact)
    with _timed(timings, "POF design (incl. R tuning)", cpu):
        pof, pof_tuning = design_pof(Gf, trim, config, Gfv, log, exact_models=exact)
    plant = plant_step(Gf, trim, replace(config.pof_weights, control_weight=pof.control_weight))
    designs = [h2, pof]
    status = "not requested"
    if config.lmi:
        with _timed(timings, "LMI design", cpu):
            lmi, status = _lmi_stage(plant, Gfv, trims["validation"], config, pof, log)
        if lmi is not None:
            designs.append(lmi)
    return designs, list(tuning) + list(pof_tuning), status, plant


def _lmi_summary(designs) -> LmiSummary | None:
    lmi = next((d for d in designs if d.result.method == "pof-lmi"), None)
    return None if lmi is None else LmiSummary.from_details(lmi.result.details)


def run_workflow(config: WorkflowConfig = WorkflowConfig(), log=None) -> WorkflowResult:
    """Run steps 1-6 (module docstring) and return everything the report needs.

    Parameters
    ----------
    config : WorkflowConfig
        Record lengths and weights; :meth:`WorkflowConfig.quick_mode` for short records.
    log : text stream, optional
        Progress lines (``[bo105] ...``) go there.

    Returns
    -------
    WorkflowResult
    """
    timings, cpu = {}, {}
    with _timed(timings, "baseline (trims)", cpu):
        baselines = baseline_step(log, config.validation_aero, rotor_of(config.blade))
    trims = {aero: b.trim for aero, b in baselines.items()}
    with _timed(timings, "identification", cpu):
        ident, vident = _identify(baselines, config, log)
    Gf, Gfv = ident.bandpassed, vident.bandpassed
    with _timed(timings, "exact linearization", cpu):
        exact = linearization_step(trims, check_step=config.check_step, log=log)
        open_loop = {aero: exact_check(exact, aero, None, response=False, check_step=False).spectral_radius
                     for aero in trims}
    progress(log, "open loop on the exact linearizations: rho " + ", ".join(
        f"{aero} {rho:.5f}" for aero, rho in open_loop.items()))
    designs, tuning, lmi_status, plant = _design(Gf, Gfv, trims, config, timings, log, exact, cpu)
    with _timed(timings, "exact loops and nonlinear runs", cpu):
        designs = evaluate_designs(designs, baselines, exact, config, log)
    with _timed(timings, "checks", cpu):
        checks = linear_checks(designs, Gf, Gfv, trims, config)
    return WorkflowResult(
        config=config, baselines=baselines, identification=ident.identification,
        validation_identification=vident.identification, bandpassed=Gf, bandpassed_validation=Gfv,
        heldout_bandpassed_error=ident.heldout_error, plant=plant, designs=tuple(designs), tuning=tuple(tuning),
        timings=timings, lmi_status=lmi_status, lmi=_lmi_summary(designs), checks=checks,
        validation_heldout_bandpassed_error=vident.heldout_error, exact_models=exact, open_loop_rho=open_loop,
        cpu_timings=cpu,
    )


# ---------------------------------------------------------------------------------------
# Entry points: the demo's report section, and the workflow alone
# ---------------------------------------------------------------------------------------


def _computed_section(config: WorkflowConfig, out: Path, log):
    """Run the workflow, write its figures into ``out``; ``(result, figure files, Markdown lines)``."""
    t0 = time.perf_counter()
    res = run_workflow(config, log)
    files = report_figures(res, out)
    lines = report_lines(res, files)
    lines.append(f"_Bo105 section computed in {time.perf_counter() - t0:.1f} s._")
    lines.append("")
    return res, files, lines


def _output_dir(out) -> Path:
    out = Path(instance("out", out, (str, os.PathLike), "a directory path"))
    if out.exists() and not out.is_dir():
        raise InvalidArgumentError("out", f"is not a directory: {out}")
    out.mkdir(parents=True, exist_ok=True)
    return out


def bo105_report_section(out: Path, log=None, quick: bool = False) -> list[str]:
    """Run the Bo105 workflow and return its Markdown lines; PNGs are written into ``out``.

    ``quick=True`` uses :meth:`WorkflowConfig.quick_mode` (short records).  This is the
    section ``pstudio demo`` writes (:func:`studio.workflows.demo.run_demo`).
    """
    out = _output_dir(out)
    return _computed_section(WorkflowConfig.for_mode(quick), out, log)[2]


def run(quick: bool = False, out: str | os.PathLike = "bo105", *, log: TextIO | None = None,
        validation_aero: str = "validation", blade: str = "six-per-rev") -> dict:
    """Run the Bo105 workflow alone: report section, figures and ``results.json`` in ``out``.

    Parameters
    ----------
    quick : bool
        Short records (:meth:`WorkflowConfig.quick_mode`); the numbers are indicative only.
    out : str or path-like
        Output directory, created if missing.  Receives ``bo105.md`` (the report section),
        its PNG figures and ``results.json``.
    log : text stream, optional
        Progress lines (``[bo105] ...``); None for silence.
    validation_aero : {"validation", "wake"}
        Aerodynamics of the validation model (:attr:`WorkflowConfig.validation_aero`).
    blade : {"six-per-rev", "table-1"}
        The blade (:attr:`WorkflowConfig.blade`).

    Returns
    -------
    dict
        The JSON-ready results, equal to the content of ``out/results.json``: DESIGN.md's
        ``bo105`` keys (``identification`` = {``order``, ``heldout_error``}; ``design`` and
        ``validation``, each {``baseline`` = {F_Z, M_X, M_Y}, ``controllers`` = {``h2``,
        ``pof``, ``lmi``: {``amplitude``, ``reduction_percent``, ``peak_voltage``,
        ``spectral_radius``, ``growth_per_rev``}}}), more figures, and ``notes`` on the keys
        that are null (:mod:`studio.workflows.bo105.summary`).

    Raises
    ------
    periodic.errors.InvalidArgumentError
        If ``quick`` is not a boolean, ``out`` is not a directory path, ``validation_aero``
        is not one of :data:`~studio.workflows.bo105.config.VALIDATION_AERO` or ``blade`` not
        one of :data:`~studio.workflows.bo105.config.BLADES`.
    """
    config = WorkflowConfig.for_mode(quick, validation_aero, blade)
    out = _output_dir(out)
    res, figures, lines = _computed_section(config, out, log)
    (out / REPORT_FILE).write_text("\n".join(lines))
    files = {"report": REPORT_FILE, "results": RESULTS_FILE, **{f"figure_{k}": v for k, v in figures.items()}}
    summary = results_dict(res, files)
    tmp = out / (RESULTS_FILE + ".tmp")
    tmp.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    os.replace(tmp, out / RESULTS_FILE)
    progress(log, f"wrote {out / REPORT_FILE} and {out / RESULTS_FILE}")
    return summary

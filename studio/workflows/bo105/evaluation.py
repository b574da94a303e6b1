r"""Bo105 workflow, step 5: the controllers on the nonlinear rotor and on its exact linearization.

Closed loop (:func:`evaluate_designs`; Brillante et al. 2016, Sec. 4): the four blades of the
nonlinear rotor (:mod:`studio.workflows.bo105.closed_loop`), each with its own controller
(blade-0 controller time-shifted by N/4 = 7 samples per blade), 28/rev sample-and-hold on the
140/rev simulation, the sensor band-pass in the loop, the controller faded in over
``fade_in`` revolutions, ``closed_loop_revolutions`` revolutions (100 in the full workflow);
on the design model, then on the validation model; 4, 8, 12/rev hub-load harmonics and the
peak voltage over the last ``harmonic_revolutions`` revolutions.  Every loop is also closed on
the exact linearization of the rotor and its run tested for divergence
(:mod:`studio.workflows.bo105.verification`): the stability verdicts come from there.

Linear checks (:func:`linear_checks`): the identified design model in closed loop under the
design- and the validation-model baseline (:func:`disturbance_check`), the blade's authority
in N per volt (:func:`blade_authority`), and the inflow coupling of the blades on the
nonlinear validation rotor (:func:`inflow_coupling`).  They explain, in the report's
discussion, why the validation results differ from the design results.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from periodic import DiscretePeriodicSystem
from plants import bo105

from studio.workflows.bo105 import closed_loop as cl
from studio.workflows.bo105 import models as bm
from studio.workflows.bo105.config import WorkflowConfig
from studio.workflows.bo105.results import HUB_ORDERS, Baseline, ClosedLoopRun, Design, LinearChecks, reduction_percent
from studio.workflows.bo105.steps import progress

__all__ = [
    "FadeIn",
    "closed_loop_step",
    "peak_voltage",
    "evaluate_designs",
    "evaluate_design",
    "disturbance_check",
    "blade_authority",
    "inflow_coupling",
    "linear_checks",
]


class FadeIn:
    """Controller output multiplied by a linear ramp from 0 to 1 over the first ``revolutions``."""

    def __init__(self, inner, revolutions: int):
        self.inner, self.steps = inner, max(1, revolutions * bm.CONTROL_STEPS)

    def reset(self):
        self.inner.reset()

    def step(self, j, y):
        return min(1.0, j / self.steps) * self.inner.step(j, y)


def closed_loop_step(design: Design | None, trims: dict, config: WorkflowConfig, log=None) -> dict:
    """Nonlinear runs of ``design`` (None = open loop) on the design and validation models.

    ``config.closed_loop_revolutions`` revolutions, faded in over ``config.fade_in``.

    Returns
    -------
    dict of str to ClosedLoopResult
        Per aerodynamic model.
    """
    out = {}
    for aero in ("design", "validation"):
        ctrl = None if design is None else FadeIn(design.controller, config.fade_in)
        t0 = time.perf_counter()
        res = cl.simulate_closed_loop(trims[aero], ctrl, config.closed_loop_revolutions, max_voltage=config.max_voltage)
        out[aero] = res
        name = "open loop" if design is None else design.name
        progress(log, f"{name} on the {aero} model: {'ran to the end' if res.stable else 'STOPPED (diverged)'} "
                      f"({time.perf_counter() - t0:.1f} s)")
    return out


def peak_voltage(result: cl.ClosedLoopResult, config: WorkflowConfig) -> float:
    """Largest |voltage| over the last ``config.harmonic_revolutions`` revolutions; inf if the run diverged."""
    if not result.stable:
        return math.inf
    tail = result.voltages[-config.harmonic_revolutions * bm.SIM_STEPS :]
    return float(np.max(np.abs(tail)))


def _run_figures(result: cl.ClosedLoopResult, baseline: Baseline, config: WorkflowConfig, exact=None,
                 divergence=None) -> ClosedLoopRun:
    h = cl.hub_harmonics(result, HUB_ORDERS, config.harmonic_revolutions) if result.stable else None
    return ClosedLoopRun(result, h, peak_voltage(result, config), reduction_percent(baseline.hub_harmonics, h),
                         exact, divergence)


def evaluate_designs(designs, baselines: dict, exact_models, config: WorkflowConfig, log=None) -> list:
    """``designs`` with their runs on both models: exact loop, nonlinear run, divergence test.

    Parameters
    ----------
    designs : sequence of Design
    baselines : dict of str to Baseline
        From :func:`studio.workflows.bo105.steps.baseline_step`.
    exact_models : studio.workflows.bo105.verification.ExactModels
        The exact linearizations (:func:`studio.workflows.bo105.verification.linearization_step`).
    config : WorkflowConfig
    log : text stream, optional

    Returns
    -------
    list of Design
        Copies with ``runs`` filled (:class:`ClosedLoopRun` per model, with ``exact`` and
        ``divergence``).
    """
    from studio.workflows.bo105.verification import dominant_summary, exact_check, nonlinear_runs

    designs = list(designs)
    exact = {}
    for d in designs:
        for aero in baselines:
            chk = exact_check(exact_models, aero, d.controller)
            exact[(d.key, aero)] = chk
            progress(log, f"{d.name} on the exact {aero} linearization ({chk.n_states} states): rho "
                          f"{chk.spectral_radius:.5f} ({chk.verdict}), multipliers {dominant_summary(chk)} "
                          f"({chk.time_s:.1f} s)")
    runs = nonlinear_runs(designs, {aero: b.trim for aero, b in baselines.items()}, config, log)
    out = []
    for d in designs:
        figs = {}
        for aero, b in baselines.items():
            sim, div = runs[(d.key, aero)]
            figs[aero] = _run_figures(sim, b, config, exact[(d.key, aero)], div)
        out.append(replace(d, runs=figs))
    return out


def evaluate_design(design: Design, baselines: dict, config: WorkflowConfig, log=None, exact_models=None) -> Design:
    """:func:`evaluate_designs` of one design (the exact linearizations are computed when not given)."""
    if exact_models is None:
        from studio.workflows.bo105.verification import linearization_step

        exact_models = linearization_step({aero: b.trim for aero, b in baselines.items()},
                                          check_step=config.check_step, log=log)
    return evaluate_designs([design], baselines, exact_models, config, log)[0]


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


def linear_checks(designs, bandpassed: DiscretePeriodicSystem, bandpassed_validation: DiscretePeriodicSystem,
                  trims: dict, config: WorkflowConfig) -> LinearChecks:
    """The checks of the module docstring for every design (the inflow coupling only outside quick mode)."""
    disturbance = {d.name: {aero: disturbance_check(bandpassed, d.controller, trims[aero]) for aero in trims}
                   for d in designs}
    authority = {"design": blade_authority(bandpassed), "validation": blade_authority(bandpassed_validation)}
    coupling = None if config.quick else inflow_coupling(trims["validation"])
    return LinearChecks(disturbance, authority, coupling)

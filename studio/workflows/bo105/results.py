r"""Typed results of the Bo105 workflow (Brillante et al. 2015, 2016): what each step returns.

Every result is immutable.  The steps (:mod:`studio.workflows.bo105.steps`,
:mod:`~studio.workflows.bo105.designs`, :mod:`~studio.workflows.bo105.evaluation`) build them;
the report (:mod:`~studio.workflows.bo105.report`), the figures
(:mod:`~studio.workflows.bo105.figures`) and the machine-readable summary
(:mod:`~studio.workflows.bo105.summary`) only read them.  Mappings keyed by ``"design"`` /
``"validation"`` are keyed by the aerodynamic model of the rotor (``MODELS``).

Units: hub loads in N (F_Z) and N m (M_X, M_Y), voltages in V, control weights in V^-2.
Hub-load harmonic arrays have shape (3, 3): rows the 4, 8, 12/rev harmonics, columns
``LOADS`` = (F_Z, M_X, M_Y).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, NamedTuple

import numpy as np

from periodic import DiscretePeriodicSystem
from periodic.design.certificate import DesignResult
from plants.bo105 import TrimResult

from studio.workflows.bo105 import models as bm
from studio.workflows.bo105.closed_loop import ClosedLoopResult, DynamicController, StaticGainController
from studio.workflows.bo105.config import WorkflowConfig
from studio.workflows.bo105.divergence import NOT_TESTED, DivergenceResult
from studio.workflows.bo105.exact_loop import LinearResponse, LoopStability

__all__ = [
    "LOADS",
    "MODELS",
    "HUB_ORDERS",
    "Baseline",
    "IdentificationStep",
    "TuningRow",
    "ExactLoopCheck",
    "ClosedLoopRun",
    "Design",
    "LmiPlantRow",
    "LmiSummary",
    "LinearChecks",
    "WorkflowResult",
    "reduction_percent",
]

#: The three hub loads, in the column order of every harmonic array.
LOADS = ("F_Z", "M_X", "M_Y")
#: The two aerodynamic models of the rotor (design: BEM + Drees; validation: Pitt--Peters + indicial lift).
MODELS = ("design", "validation")
#: Hub-load harmonics kept (per revolution), the row order of every harmonic array.
HUB_ORDERS = (4, 8, 12)


def reduction_percent(baseline: np.ndarray, harmonics: np.ndarray | None) -> np.ndarray | None:
    r"""4/rev reduction :math:`100\,(1 - h_4/h_4^{\mathrm{baseline}})` per load, or None for a diverged run."""
    return None if harmonics is None else 100.0 * (1.0 - harmonics[0] / baseline[0])


@dataclass(frozen=True)
class Baseline:
    """The trimmed (uncontrolled) rotor of one aerodynamic model and its vibration.

    Attributes
    ----------
    trim : plants.bo105.TrimResult
        Trimmed periodic orbit at mu = 0.23 (Brillante et al. 2016, Sec. 3.1).
    hub_harmonics : ndarray, shape (3, 3)
        4, 8, 12/rev hub-load amplitudes of the trimmed orbit.
    root_shear : ndarray, complex, shape (2,)
        3/rev and 4/rev coefficients of blade 0's root shear F_z at 28/rev
        (:func:`studio.workflows.bo105.models.baseline_harmonics`, first measurement).
    """

    trim: TrimResult
    hub_harmonics: np.ndarray
    root_shear: np.ndarray


class IdentificationStep(NamedTuple):
    """The identified blade of one aerodynamic model (unpacks as ``ident, model, error``).

    Attributes
    ----------
    identification : studio.workflows.bo105.models.BladeIdentification
        Periodic MOESP model in physical units, with its singular values.
    bandpassed : DiscretePeriodicSystem
        That model followed by the sensor band-pass, exactly (6 + 28 states).
    heldout_error : float
        Normalized output error of ``bandpassed`` on the band-passed held-out record (blade 3).
    """

    identification: bm.BladeIdentification
    bandpassed: DiscretePeriodicSystem
    heldout_error: float


class TuningRow(NamedTuple):
    """One control weight R of the tuning sweep, judged on the exact linearizations.

    Attributes
    ----------
    method : str
        "H2" or "POF".
    control_weight : float
        R, V^-2.
    rho : mapping of str to float
        Aerodynamic model -> closed-loop spectral radius on its exact linearization.
    worst_reduction : float
        Smallest 4/rev hub-load reduction (%) over both models and the three loads, from the
        linear periodic response of the exact loops (nan when a loop is not stable).
    peak_voltage : float
        Largest |voltage| of the linear periodic responses of both models, V.
    h2_closed_loop : float
        Certified closed-loop H2 norm on the design-level generalized plant.
    admissible : bool
        Spectral radius below the margin on both exact loops and voltage within the limit.
    time_s : float
        Seconds for the design and its checks.
    rho_validation_identified : float or None
        Secondary figure: closed loop on the validation-level *identified* model.
    """

    method: str
    control_weight: float
    rho: Mapping[str, float]
    worst_reduction: float
    peak_voltage: float
    h2_closed_loop: float
    admissible: bool
    time_s: float
    rho_validation_identified: float | None = None


@dataclass(frozen=True)
class ExactLoopCheck:
    """A controller's closed loop on the exact linearization of one aerodynamic model.

    The loop of :func:`studio.workflows.bo105.exact_loop.exact_closed_loop`: the four-blade
    rotor linearized about its trim (nothing identified), the filter's delay line, the
    per-blade phase shift and the four controller copies.  Every stability statement of the
    workflow comes from here.

    Attributes
    ----------
    aero : str
    stability : studio.workflows.bo105.exact_loop.LoopStability
        Dominant Floquet multipliers (Arnoldi on the factor-wise monodromy, residual-checked),
        spectral radius, margin 1 - rho and verdict.
    spectral_radius_check_step : float or None
        The same radius on the linearization with the second difference step (None: not
        computed); the verdict's tolerance is the difference.
    response : studio.workflows.bo105.exact_loop.LinearResponse or None
        Steady periodic response to the band-passed baseline (the linear 4/rev prediction);
        None when the loop is not stable (no steady state to predict).
    n_states : int
    time_s : float
    """

    aero: str
    stability: LoopStability
    spectral_radius_check_step: float | None
    response: LinearResponse | None
    n_states: int
    time_s: float

    @property
    def spectral_radius(self) -> float:
        return self.stability.spectral_radius

    @property
    def margin(self) -> float:
        """1 - spectral radius (negative: unstable)."""
        return self.stability.margin

    @property
    def verdict(self) -> str:
        """"stable", "marginal" (within the tolerance of 1) or "unstable"."""
        return self.stability.stability

    @property
    def multipliers(self) -> np.ndarray:
        """The dominant multipliers, largest modulus first."""
        return self.stability.multipliers

    @property
    def linear_harmonics(self) -> np.ndarray | None:
        """4, 8, 12/rev hub-load amplitudes (3, 3) of the linear periodic response."""
        return None if self.response is None else self.response.harmonics

    @property
    def linear_peak_voltage(self) -> float | None:
        return None if self.response is None else self.response.peak_voltage


@dataclass(frozen=True)
class ClosedLoopRun:
    """One controller on one aerodynamic model: the exact loop, the nonlinear run, their figures.

    Attributes
    ----------
    simulation : studio.workflows.bo105.closed_loop.ClosedLoopResult
        The nonlinear run's time histories.
    harmonics : ndarray, shape (3, 3), or None
        4, 8, 12/rev hub-load amplitudes over the run's last ``harmonic_revolutions``; None
        when the run was stopped.  A steady figure only when :attr:`stable`
        (:attr:`steady_harmonics`).
    peak_voltage : float
        Largest |voltage| over the same revolutions, V; inf when the run was stopped.
    reduction_percent : ndarray, shape (3,), or None
        4/rev reduction of (F_Z, M_X, M_Y) against the baseline of the same model, %.
    exact : ExactLoopCheck or None
        The closed loop on the exact linearization (None: not computed).
    divergence : studio.workflows.bo105.divergence.DivergenceResult or None
        Growth per revolution of the nonlinear run and its verdict.
    """

    simulation: ClosedLoopResult
    harmonics: np.ndarray | None
    peak_voltage: float
    reduction_percent: np.ndarray | None
    exact: ExactLoopCheck | None = None
    divergence: DivergenceResult | None = None

    @property
    def stopped(self) -> bool:
        """True when the nonlinear run was stopped (voltage above the limit or not finite)."""
        return self.simulation.diverged_at is not None

    @property
    def diverged_at(self) -> int | None:
        """Controller step at which a diverging run was stopped (None if it was not)."""
        return self.simulation.diverged_at

    @property
    def stable(self) -> bool:
        """True only when the exact loop is stable and the nonlinear run does not grow.

        The certificate is the exact linearization's spectral radius; a nonlinear run that
        grows or was stopped makes the loop unstable whatever the radius says.  Without an
        exact check the loop is not called stable.
        """
        return self.verdict.startswith("stable")

    @property
    def verdict(self) -> str:
        """``"stable"``, ``"stable on the exact linearization; not tested for 100 revolutions"``,
        ``"unstable"`` or ``"not checked on the exact linearization"``."""
        if self.stopped or (self.divergence is not None and self.divergence.verdict == "unstable"):
            return "unstable"
        if self.exact is None:
            return "not checked on the exact linearization"
        if self.exact.verdict != "stable":
            return "unstable"
        if self.divergence is None or self.divergence.verdict == NOT_TESTED:
            return f"stable on the exact linearization; nonlinear run {NOT_TESTED}"
        return "stable"

    @property
    def steady_harmonics(self) -> np.ndarray | None:
        """:attr:`harmonics` when the loop is :attr:`stable` (a steady state), else None."""
        return self.harmonics if self.stable else None

    @property
    def steady_reduction(self) -> np.ndarray | None:
        """:attr:`reduction_percent` when the loop is :attr:`stable`, else None."""
        return self.reduction_percent if self.stable else None

    @property
    def growth_per_rev(self) -> float | None:
        """Fitted growth per revolution of the nonlinear run (None: no divergence test)."""
        return None if self.divergence is None else self.divergence.growth_per_rev

    @property
    def linear_agreement(self) -> np.ndarray | None:
        """|linear - nonlinear| / nonlinear 4/rev amplitude per load (F_Z, M_X, M_Y), or None.

        Linear: the exact loop's periodic response; nonlinear: the run's last revolutions.
        Only for a stable loop (else there is no steady state to compare).
        """
        if not self.stable or self.exact is None or self.exact.linear_harmonics is None or self.harmonics is None:
            return None
        return np.abs(self.exact.linear_harmonics[0] - self.harmonics[0]) / np.abs(self.harmonics[0])


@dataclass(frozen=True)
class Design:
    """A controller, its design record and (once evaluated) its closed-loop runs.

    Attributes
    ----------
    name : str
        Name in the report ("H2", "POF", "POF-LMI (robust)").
    controller : StaticGainController or DynamicController
        Blade-0 controller in physical units (V from N and m/s^2).
    result : periodic.design.certificate.DesignResult
        The design on the scaled generalized plant, with its certificate.
    control_weight : float
        R of the generalized plant it was designed on, V^-2.
    rho_validation_model : float or None
        Closed-loop spectral radius on the validation-level identified band-passed model.
    notes : str
    key : str
        Name in the machine-readable results (DESIGN.md: ``h2``, ``pof``, ``lmi``).
    runs : mapping of str to ClosedLoopRun
        Per aerodynamic model; empty until
        :func:`studio.workflows.bo105.evaluation.evaluate_design` has run.
    """

    name: str
    controller: StaticGainController | DynamicController
    result: DesignResult
    control_weight: float
    rho_validation_model: float | None = None
    notes: str = ""
    key: str = ""
    runs: Mapping[str, ClosedLoopRun] = field(default_factory=dict)

    @property
    def closed_loop(self) -> dict:
        """Aerodynamic model -> :class:`~studio.workflows.bo105.closed_loop.ClosedLoopResult`."""
        return {aero: run.simulation for aero, run in self.runs.items()}

    @property
    def harmonics(self) -> dict:
        """Aerodynamic model -> hub-load harmonics (3, 3), None for a diverged run."""
        return {aero: run.harmonics for aero, run in self.runs.items()}

    @property
    def certified_spectral_radius(self) -> float:
        """Closed-loop spectral radius on the identified generalized plant (the certificate)."""
        return self.result.certificate.spectral_radius

    @property
    def solver_name(self) -> str:
        """The design method's solver, as it names itself ("" if it does not)."""
        return self.result.solver.get("name", "")

    @property
    def solver_time_s(self) -> float:
        """Seconds the solver took (0 if not recorded)."""
        return self.result.solver.get("time_s", 0)


@dataclass(frozen=True)
class LmiPlantRow:
    """The LMI design on one generalized plant (certified on the full plant).

    Attributes
    ----------
    label : str
        "design-level" or "validation-level".
    n_states : int
    h2_start, h2_certified : float
        Certified H2 norm of the start gain and of the LMI gain.
    spectral_radius : float
        Closed-loop spectral radius with the LMI gain.
    """

    label: str
    n_states: int
    h2_start: float
    h2_certified: float
    spectral_radius: float


@dataclass(frozen=True)
class LmiSummary:
    """What the multi-model LMI design did (read from its ``DesignResult.details``).

    Attributes
    ----------
    start : str
        Which start gain was used.
    guarantee : str
        What the LMI guaranteed costs hold for: every full model (exact steps) or the
        truncations the SDP steps were posed on (the design's ``details["lmi_bound"]``).
    plants : tuple of LmiPlantRow
        Design-level then validation-level generalized plant.
    accepted_h2 : tuple of float
        Worst-case certified H2 norm after each accepted step (the start first).
    """

    start: str
    guarantee: str
    plants: tuple
    accepted_h2: tuple

    @classmethod
    def from_details(cls, details: Mapping) -> "LmiSummary | None":
        """Summary of a ``pof-lmi`` design's details; None when they hold no per-plant rows."""
        if "models" not in details:
            return None
        rows = tuple(
            LmiPlantRow(label, r["n_states"], r["h2_start"], r["h2_certified"], r["spectral_radius"])
            for r, label in zip(details["models"], ("design-level", "validation-level"))
        )
        hist = tuple(h["h2"] for h in details.get("history", []) if not h.get("rejected"))
        return cls(details.get("start", ""), details.get("lmi_bound", "not recorded"), rows, hist)


@dataclass(frozen=True)
class LinearChecks:
    """Linear checks that explain the closed-loop results (report, "Discussion").

    Attributes
    ----------
    disturbance : mapping of str to mapping of str to ndarray
        Design name -> baseline of which model -> steady closed-loop |F_z| at (3, 4)/rev of
        the identified *design* model driven by that baseline, N
        (:func:`studio.workflows.bo105.evaluation.disturbance_check`).
    authority : mapping of str to ndarray
        Aerodynamic model -> |F_z| per volt at (3, 4)/rev of its identified model, N/V.
    inflow_coupling : float or None
        Relative change of blade 0's 4/rev root shear when all four blades get the same
        4/rev voltage (None: not computed, quick mode).
    """

    disturbance: Mapping[str, Mapping[str, np.ndarray]] = field(default_factory=dict)
    authority: Mapping[str, np.ndarray] = field(default_factory=dict)
    inflow_coupling: float | None = None


@dataclass(frozen=True)
class WorkflowResult:
    """Everything the Bo105 workflow computed (:func:`studio.workflows.bo105.workflow.run_workflow`).

    Attributes
    ----------
    config : WorkflowConfig
    baselines : mapping of str to Baseline
        Per aerodynamic model.
    identification, validation_identification : BladeIdentification
        The identified design- and validation-level blade models.
    bandpassed, bandpassed_validation : DiscretePeriodicSystem
        The same followed by the sensor band-pass.
    heldout_bandpassed_error : float
        Held-out error of ``bandpassed`` on band-passed data.
    plant : GeneralizedPlant
        The generalized plant (eq. 3.8) around ``bandpassed`` at the R kept for the POF design.
    designs : tuple of Design
        H2, POF and (if it succeeded) the LMI design, each with its closed-loop runs.
    tuning : tuple of TuningRow
        The H2 R sweep.
    timings : mapping of str to float
        Seconds per step, in the order run.
    lmi_status : str
        One line on the LMI design ("not requested", its figures, or why it failed).
    lmi : LmiSummary or None
    checks : LinearChecks
    validation_heldout_bandpassed_error : float
        Held-out error of ``bandpassed_validation`` on band-passed data.
    exact_models : studio.workflows.bo105.verification.ExactModels or None
        The exact linearizations of the rotor every loop was certified on.
    open_loop_rho : mapping of str to float
        Aerodynamic model -> spectral radius of the open loop (zero controller) on its exact
        linearization.
    cpu_timings : mapping of str to float
        CPU seconds per step (same keys as ``timings``).
    """

    config: WorkflowConfig
    baselines: Mapping[str, Baseline]
    identification: bm.BladeIdentification
    validation_identification: bm.BladeIdentification
    bandpassed: DiscretePeriodicSystem
    bandpassed_validation: DiscretePeriodicSystem
    heldout_bandpassed_error: float
    plant: bm.GeneralizedPlant
    designs: tuple
    tuning: tuple
    timings: Mapping[str, float] = field(default_factory=dict)
    lmi_status: str = ""
    lmi: LmiSummary | None = None
    checks: LinearChecks = field(default_factory=LinearChecks)
    validation_heldout_bandpassed_error: float = math.nan
    exact_models: object = None
    open_loop_rho: Mapping[str, float] = field(default_factory=dict)
    cpu_timings: Mapping[str, float] = field(default_factory=dict)

    @property
    def trims(self) -> dict:
        """Aerodynamic model -> trim."""
        return {aero: b.trim for aero, b in self.baselines.items()}

    @property
    def baseline_harmonics(self) -> dict:
        """Aerodynamic model -> baseline hub-load harmonics (3, 3)."""
        return {aero: b.hub_harmonics for aero, b in self.baselines.items()}

    def model_label(self, aero: str) -> str:
        """``aero`` (the model's role) with its aerodynamics when that has another name: "validation (wake)"."""
        name = self.baselines[aero].trim.aero
        return aero if name == aero else f"{aero} ({name})"

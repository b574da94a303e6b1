"""Configuration of the Bo105 workflow: record lengths, design weights and the tuning grid.

The steps these numbers configure are those of Brillante et al. 2016, Secs 3-4 (see
:mod:`studio.workflows.bo105.workflow`).  :meth:`WorkflowConfig.quick_mode` shortens every
record (tests and the notebook); the default configuration is the demo's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from periodic.errors import InvalidArgumentError
from periodic.validation import boolean

from studio.workflows.bo105 import models as bm

__all__ = ["BLADES", "VALIDATION_AERO", "WorkflowConfig", "check_blade", "check_validation_aero", "rotor_of"]

#: The aerodynamic models of :mod:`plants.bo105` the workflow can validate on.
VALIDATION_AERO = ("validation", "wake")
#: Pole of the POF's disturbance filters (:attr:`WorkflowConfig.pof_weights`).
POF_R_DIST = 0.998
#: The blades of :mod:`plants.bo105`: the one with the modes up to 6/rev (the workflow's default) and Table 1's four-mode blade.
BLADES = ("six-per-rev", "table-1")


def check_blade(value) -> str:
    """``value`` if it is one of :data:`BLADES` (InvalidArgumentError naming ``blade``)."""
    if not isinstance(value, str) or value not in BLADES:
        raise InvalidArgumentError("blade", f"must be one of {', '.join(BLADES)}, got {value!r}")
    return value


def rotor_of(blade: str):
    """The :class:`plants.bo105.Bo105Rotor` of ``blade`` (:data:`BLADES`)."""
    from plants.bo105 import Bo105Rotor

    return Bo105Rotor() if check_blade(blade) == "table-1" else Bo105Rotor.six_per_rev()


def check_validation_aero(value) -> str:
    """``value`` if it is one of :data:`VALIDATION_AERO` (InvalidArgumentError naming ``validation_aero``)."""
    if not isinstance(value, str) or value not in VALIDATION_AERO:
        raise InvalidArgumentError("validation_aero", f"must be one of {', '.join(VALIDATION_AERO)}, got {value!r}")
    return value


@dataclass(frozen=True)
class WorkflowConfig:
    """Record lengths, weights and tuning grid of the Bo105 workflow.

    Attributes
    ----------
    identification_revolutions, validation_identification_revolutions : int
        Length of the identification record on the design and on the validation model.
    closed_loop_revolutions : int
        Length of every closed-loop run of the nonlinear rotor; at least 100 for a divergence
        test (:mod:`studio.workflows.bo105.divergence`; a shorter run is reported "not tested
        for 100 revolutions").
    harmonic_revolutions : int
        The last revolutions of a closed-loop run over which hub-load harmonics and the peak
        voltage are taken.
    divergence_fit_revolutions : int
        The last revolutions over which the growth per revolution is fitted.
    max_voltage : float
        A nonlinear run is stopped (and its loop reported unstable) above this voltage, V.
    check_step : bool
        Linearize the rotor with a second difference step too (the step-size check; the
        tolerance of every exact-loop verdict).
    fade_in : int
        Revolutions over which a controller's output is ramped from 0 to 1.
    seed : int
        Seed of the design-model excitation (the validation model uses ``seed + 1``).
    R_grid : tuple of float
        Control weights R (V^-2) the H2 design is tuned over
        (:func:`studio.workflows.bo105.designs.tune`, on the exact linearizations).  The six-per-rev
        blade's H2 loops at smaller R are unstable through its 12/rev second torsion mode: with
        the default weights rho 1.54 / 1.46 at R = 1e-4 and 1.12 / 1.11 at 3e-4 (design /
        validation exact loop), 0.933 / 0.937 at 1e-3 (with the per-measurement filters alone,
        r_dist 0.98: 3.42, 2.04, 1.29, 0.994, 0.933 at R = 1e-5, 3e-5, 1e-4, 3e-4, 1e-3).
    R_pof_grid : tuple of float
        The same for the static output feedback (tried in this order, each started from the
        previous gain); the LMI design uses the R kept for it.
    robust_margin : float
        Largest closed-loop spectral radius, on the exact linearization of either aerodynamic
        model, of an admissible R.
    voltage_limit : float
        Largest voltage (V) of the linear periodic response of an admissible R.
    pof_max_iter : int
        Iterations of the periodic output-feedback gradient method.
    validation_order : int or None
        Order of the validation-level identified model; None (default) chooses it as for the
        design level (:func:`studio.workflows.bo105.models.identify_blade`).  Its blades
        interact through the inflow, so no order fits the held-out blade to 1 % and the order
        with the best band-passed held-out fit is kept (six-per-rev blade: order 10, 9.9 %
        raw, 4.6 % band-passed; fixed orders 8 and 14 give 5.4 % band-passed).
    weights, pof_weights : PlantWeights
        Generalized-plant weights (:class:`studio.workflows.bo105.models.PlantWeights`) of the
        H2 design, and of the POF and LMI designs (Brillante et al. 2016 hand-tune the POF's
        weighting separately, Fig. 3.6).  Both default to the mixed disturbance model (a shared
        and a per-measurement part; the sensors' complex harmonic amplitudes have correlation
        0.8); the largest disturbance pole is 0.99 for the H2 and 0.998 (narrower-band filters)
        for the POF, all else equal.  Measured on the
        six-per-rev blade (exact linearizations, F_Z/M_X/M_Y reductions, design; validation):
        POF 42/36/36; 39/43/44 % at r_dist 0.98, 46/40/40; 42/45/46 % at 0.99, 49/42/43;
        44/46/48 % at 0.995, 51/44/45; 45/47/49 % at 0.998; H2 (R = 1e-3) 61/55/56; 41/56/55 %
        at 0.98, 68/63/64; 46/60/59 % at 0.99, and rho 0.958 / 0.969 (not admissible) at 0.995.
    lmi : bool
        Whether the multi-model LMI design is run.  Off by default: with the per-measurement
        disturbance filters (24 disturbance inputs in every LMI block; the default mixed model has
        28; the figures here were measured with 24) one truncated SDP step
        took 204 s on this machine (Clarabel), more than the rest of the workflow's designs
        together.  The exact step on the full 62/64-state plants (Table 1's blade) (``lmi_step``) measured 35 s and
        0.25 GB per step (``benchmarks/lmi_sof.py``; 118-131 s wall on the shared, loaded
        machine), plus about 2 minutes of loop set-up and certification, and it moves the POF
        gain little (certified worst case 68.667 -> 68.655 in two steps);
        ``WorkflowConfig(lmi=True)`` runs it.
    lmi_step : {"exact", "sdp"}
        How the LMI steps are solved: exactly on the full plants
        (:mod:`lmi.design.sof_exact_step`), or as SDPs on truncations (``lmi_order``).
    lmi_order, lmi_max_iter : int
        State order of the truncations the SDP steps are posed on, and the most steps.
    lmi_time_budget : float
        Seconds after which no further LMI step is started.
    quick : bool
        True for :meth:`quick_mode` (the report says so).
    validation_aero : {"validation", "wake"}
        Aerodynamics of the validation model (the ``aero`` of :func:`plants.bo105.trim`):
        ``"validation"`` (Pitt--Peters dynamic inflow + Jones indicial lift) or ``"wake"`` (the
        same plus the frozen higher-harmonic inflow of a prescribed tip-vortex wake).  Every
        step keyed ``"validation"`` (trim, identification, exact linearization, nonlinear runs,
        report and ``results.json``) uses it.
    blade : {"six-per-rev", "table-1"}
        The blade of both models (:func:`rotor_of`): :meth:`plants.bo105.Bo105Rotor.six_per_rev`
        (three flap, two lag, two torsion modes and a flexible pitch link; default: its
        identified order is 14 with a 0.1 % held-out error, the paper's 14), or the default
        :class:`plants.bo105.Bo105Rotor`, Brillante et al.'s (2016) Table 1 frequencies with two
        flap, one lag and one torsion mode (identified order 6).

    Raises
    ------
    periodic.errors.InvalidArgumentError
        If ``validation_aero`` is not one of :data:`VALIDATION_AERO` or ``blade`` not one of
        :data:`BLADES`.
    """

    identification_revolutions: int = 16
    validation_identification_revolutions: int = 16
    closed_loop_revolutions: int = 100
    harmonic_revolutions: int = 10
    divergence_fit_revolutions: int = 40
    max_voltage: float = 5000.0
    check_step: bool = True
    fade_in: int = 2
    seed: int = 2016
    R_grid: tuple = (1e-3, 3e-3)
    R_pof_grid: tuple = (1e-4, 1e-6)
    robust_margin: float = 0.95
    voltage_limit: float = 80.0
    pof_max_iter: int = 500
    validation_order: int | None = None
    weights: bm.PlantWeights = field(default_factory=bm.PlantWeights)
    pof_weights: bm.PlantWeights = field(default_factory=lambda: bm.PlantWeights(r_dist=POF_R_DIST))
    lmi: bool = False
    lmi_step: str = "exact"
    lmi_order: int = 10
    lmi_max_iter: int = 5
    lmi_time_budget: float = 90.0
    quick: bool = False
    validation_aero: str = "validation"
    blade: str = "six-per-rev"

    def __post_init__(self):
        check_validation_aero(self.validation_aero)
        check_blade(self.blade)

    @classmethod
    def quick_mode(cls, validation_aero: str = "validation", blade: str = "six-per-rev") -> "WorkflowConfig":
        """Short records for tests and the notebook: the same steps, but one R per design, 4 POF
        iterations and 12-revolution nonlinear runs (reported "not tested for 100 revolutions",
        never "decaying"); the exact linearizations without the step check."""
        return cls(
            identification_revolutions=8,
            validation_identification_revolutions=8,
            closed_loop_revolutions=12,
            harmonic_revolutions=4,
            divergence_fit_revolutions=8,
            check_step=False,
            fade_in=1,
            R_grid=(1e-3,),
            R_pof_grid=(1e-4,),
            pof_max_iter=4,
            lmi_max_iter=1,
            quick=True,
            validation_aero=validation_aero,
            blade=blade,
        )

    @classmethod
    def for_mode(cls, quick: bool, validation_aero: str = "validation", blade: str = "six-per-rev") -> "WorkflowConfig":
        """:meth:`quick_mode` when ``quick`` is true, else the full (demo) configuration, each
        with the validation aerodynamics ``validation_aero`` and the blade ``blade``.

        Raises
        ------
        periodic.errors.InvalidArgumentError
            If ``quick`` is not a boolean, ``validation_aero`` is not one of
            :data:`VALIDATION_AERO` or ``blade`` not one of :data:`BLADES`.
        """
        if boolean("quick", quick):
            return cls.quick_mode(validation_aero, blade)
        return cls(validation_aero=validation_aero, blade=blade)

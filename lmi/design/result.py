r"""What a certified LMI design returns: :class:`LMIDesignResult` and its typed parts.

:class:`LMIDesignResult` is a :class:`periodic.design.certificate.DesignResult` (controller,
closed loop, LMI objective, independent certificate, solver report) with the figures that
callers read by name as typed attributes:

* ``formulation`` -- what was solved (the SDP's name; for ``form="auto"`` of
  :func:`lmi.design.state_feedback.lmi_state_feedback` the choice and why), and
  ``formulation_choice`` -- the :class:`lmi.design.selection.FormulationChoice`
  itself when one was made;
* ``vertices`` -- per vertex of a robust design, a :class:`VertexCertificate`;
* ``control_variance`` -- for a variance-bounded design, a
  :class:`ControlVarianceCertificate`.

``details`` keeps free-form extras (scalings, iteration histories, condition numbers); the
typed fields are also mirrored into it under their names, as plain dicts, so that the
``pstudio design --json`` object (``to_dict``) is unchanged.

:data:`CERTIFICATE_RTOL` is the largest accepted relative gap between a certified H2 norm
and an LMI's own value, per solver -- the tolerance every driver of :mod:`lmi.design` uses.
"""

from __future__ import annotations

from dataclasses import dataclass

from periodic.design.certificate import DesignResult

__all__ = ["CERTIFICATE_RTOL", "VertexCertificate", "ControlVarianceCertificate", "LMIDesignResult"]

#: Largest accepted |certified - LMI bound| / certified (H2 norms) per solver.
#: The structured path meets Clarabel's accuracy (``tests/test_structured_backend.py``).
CERTIFICATE_RTOL = {"clarabel": 1e-4, "clarabel-cvxpy": 1e-4, "cvxopt": 1e-4, "structured": 1e-4, "scs": 1e-2}


@dataclass(frozen=True)
class VertexCertificate:
    """One vertex of a robust design: certified H2 norm and spectral radius, guaranteed cost.

    ``h2_certified <= h2_guaranteed`` up to the solver tolerance (the driver raises
    otherwise).
    """

    vertex: int
    h2_certified: float
    spectral_radius: float
    h2_guaranteed: float

    def to_dict(self) -> dict:
        return {
            "vertex": self.vertex,
            "h2_certified": self.h2_certified,
            "spectral_radius": self.spectral_radius,
            "h2_guaranteed": self.h2_guaranteed,
        }


@dataclass(frozen=True)
class ControlVarianceCertificate:
    r"""The control variance of a variance-bounded design, from the closed-loop Lyapunov equation.

    ``certified_per_step[k]`` is :math:`E|u_k|^2 = \operatorname{tr}K_k\Sigma_kK_k^T`;
    ``certified_mean`` their mean over the period; ``active`` when the bounded quantity
    (the mean, or the largest step with ``per_step``) is within 1e-3 of ``bound``.
    """

    bound: float
    per_step: bool
    certified_mean: float
    certified_per_step: tuple[float, ...]
    active: bool

    def to_dict(self) -> dict:
        return {
            "bound": self.bound,
            "per_step": self.per_step,
            "certified_mean": self.certified_mean,
            "certified_per_step": list(self.certified_per_step),
            "active": self.active,
        }


@dataclass(frozen=True)
class LMIDesignResult(DesignResult):
    """A certified LMI design (module docstring); all of :class:`DesignResult`, plus:

    Attributes
    ----------
    formulation : str
        What was solved, as reported in ``solver["formulation"]``.
    reference : str
        The papers the formulation follows.
    formulation_choice : FormulationChoice or None
        The automatic choice (:func:`lmi.design.selection.choose_state_feedback_formulation`)
        when the caller named no formulation.
    vertices : tuple of VertexCertificate
        Robust designs: one per vertex (empty otherwise).
    control_variance : ControlVarianceCertificate or None
        Variance-bounded designs.
    """

    formulation: str = ""
    reference: str = ""
    formulation_choice: object | None = None
    vertices: tuple[VertexCertificate, ...] = ()
    control_variance: ControlVarianceCertificate | None = None

    def __post_init__(self) -> None:
        # mirror the typed fields into details (the --json object and older readers)
        if self.formulation:
            self.details.setdefault("formulation", self.formulation)
        if self.reference:
            self.details.setdefault("reference", self.reference)
        if self.vertices:
            self.details["vertices"] = [v.to_dict() for v in self.vertices]
        if self.control_variance is not None:
            self.details["control_variance"] = self.control_variance.to_dict()
        if self.formulation_choice is not None:
            self.details["formulation_choice"] = self.formulation_choice.to_dict()

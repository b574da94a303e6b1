"""Design results and their independent certificates.

Every design (Riccati or LMI) comes back as a :class:`DesignResult` that carries the
controller, the w -> z closed loop, the design's own objective (Riccati cost or LMI
bound) and a :class:`Certificate` computed from the closed loop alone: the Floquet
multipliers (periodic Schur of the monodromy factors) and the H2 norm from both
periodic gramians (periodic Lyapunov equations, never the Riccati solution or the solver
output).  :func:`certify` raises when the certificate contradicts the design.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from periodic.errors import NotStabilizingError, SelfCheckError
from periodic.analysis.floquet import floquet
from periodic.analysis.h2 import h2_norm

__all__ = ["Certificate", "DesignResult", "certify"]


@dataclass(frozen=True)
class Certificate:
    """Closed-loop figures verified independently of the design method.

    Attributes
    ----------
    spectral_radius : float
        Of the closed-loop monodromy.
    stable : bool
    h2 : float
        Closed-loop H2 norm from the controllability gramian (periodic Lyapunov).
    h2_observability : float
        The same from the observability gramian.
    objective_gap : float or None
        |h2 - design objective| / h2 when the design predicts its H2 norm.
    method : str
        How the figures were obtained.
    """

    spectral_radius: float
    stable: bool
    h2: float
    h2_observability: float
    objective_gap: float | None
    method: str

    def to_dict(self) -> dict:
        return {
            "spectral_radius": self.spectral_radius,
            "stable": self.stable,
            "h2_controllability_gramian": self.h2,
            "h2_observability_gramian": self.h2_observability,
            "objective_gap": self.objective_gap,
            "method": self.method,
        }


def certify(closed_loop, objective: float | None = None, *, rtol: float = 1e-6) -> Certificate:
    """Certify a w -> z closed loop; check it against the design's predicted H2 norm.

    Parameters
    ----------
    closed_loop : DiscretePeriodicSystem or ContinuousPeriodicSystem
    objective : float, optional
        The H2 norm the design method predicts (Riccati cost, LMI bound).
    rtol : float
        Largest accepted |certified - objective| / certified.  LMI bounds are upper
        bounds; their callers pass a looser tolerance or ``objective=None``.

    Raises
    ------
    NotStabilizingError
        The closed loop is not asymptotically stable.
    SelfCheckError
        The certified H2 norm contradicts ``objective``.
    """
    fl = floquet(closed_loop)
    if not fl.stable:
        raise NotStabilizingError(
            f"the designed closed loop is unstable: spectral radius {fl.spectral_radius:.6g}"
        )
    h = h2_norm(closed_loop, gramian="both")
    scale = max(h.controllability, np.finfo(float).tiny)
    if abs(h.controllability - h.observability) > 1e-8 * scale:
        raise SelfCheckError(
            f"the closed-loop gramians disagree: H2 {h.controllability:.12g} (controllability) vs "
            f"{h.observability:.12g} (observability)"
        )
    gap = None
    if objective is not None:
        gap = abs(h.controllability - objective) / scale
        if gap > rtol and abs(h.controllability - objective) > 1e-14:
            raise SelfCheckError(
                f"certified closed-loop H2 norm {h.controllability:.10g} disagrees with the design's "
                f"{objective:.10g} (relative gap {gap:.2e} > {rtol:g})"
            )
    kind = "continuous (mean)" if closed_loop.time == "continuous" else "discrete (sum over the period)"
    return Certificate(
        fl.spectral_radius,
        fl.stable,
        float(h.controllability),
        float(h.observability),
        gap,
        f"closed-loop Floquet multipliers ({fl.method}); H2 {kind} from the controllability and "
        "observability periodic Lyapunov equations of the closed loop",
    )


@dataclass(frozen=True)
class DesignResult:
    """A controller with its closed loop and certificate.

    Attributes
    ----------
    method : str
        The ``pstudio design --method`` name.
    controller : dict
        Gains as arrays: ``K`` (state feedback, shape (N, m, n), or samples (M, m, n) of a
        continuous gain on a uniform grid), ``F`` (static output feedback, (N, m, p)), or
        ``Ac, Bc, Cc, Dc`` (dynamic).  Signs as in DESIGN.md (u = K x, u = F y).
    closed_loop : system
        The w -> z closed loop.
    h2_open_loop : float
        H2 norm of the w -> z channel with u = 0 (inf if unstable).
    objective : float or None
        The design method's own prediction of the closed-loop H2 norm.
    certificate : Certificate
    solver : dict
        ``name``, ``status``, ``time_s`` and method-specific entries.
    details : dict
        Extra figures (iteration history, residuals, ...).
    box_check : object or None
        The gain checked on a grid of a parameter box (robust designs), e.g. an
        ``lmi.design.box_check.BoxCheck``: any object with ``stable`` (bool),
        ``worst()`` and a JSON-ready ``to_dict()``; listed in :meth:`to_dict` as
        ``details["box_check"]``.  Set with ``dataclasses.replace(result, box_check=...)``.
    """

    method: str
    controller: dict
    closed_loop: object
    h2_open_loop: float
    objective: float | None
    certificate: Certificate
    solver: dict
    details: dict = field(default_factory=dict)
    box_check: object | None = None

    @property
    def h2_closed_loop(self) -> float:
        """The certified closed-loop H2 norm."""
        return self.certificate.h2

    def to_dict(self) -> dict:
        """The ``pstudio design --json`` object."""

        def num(x):
            return None if x is None or not math.isfinite(x) else float(x)

        return {
            "method": self.method,
            "time": self.closed_loop.time,
            "h2_open_loop": num(self.h2_open_loop),
            "h2_closed_loop": num(self.certificate.h2),
            "objective": num(self.objective),
            "closed_loop": {"spectral_radius": self.certificate.spectral_radius, "stable": self.certificate.stable},
            "certificate": self.certificate.to_dict(),
            "solver": self.solver,
            "controller": {k: list(np.shape(v)) for k, v in self.controller.items() if isinstance(v, np.ndarray)},
            "details": self.details if self.box_check is None else {**self.details, "box_check": self.box_check.to_dict()},
        }

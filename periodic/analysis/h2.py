r"""H2 norm of periodic systems.

Discrete time (DESIGN.md; the sum convention of Varga's PeriodicSystems.jl ``psh2norm``):
the squared norm is the output energy summed over one period, for unit impulses applied
at each of the N input times,

.. math::

    \|G\|_2^2 = \sum_{k=0}^{N-1}\operatorname{tr}\big(C_kP_kC_k^T + D_kD_k^T\big),
    \qquad P_{k+1} = A_kP_kA_k^T + B_kB_k^T \quad\text{(controllability gramian)}

.. math::

    \phantom{\|G\|_2^2} = \sum_{k=0}^{N-1}\operatorname{tr}\big(B_k^TQ_{k+1}B_k + D_k^TD_k\big),
    \qquad Q_k = A_k^TQ_{k+1}A_k + C_k^TC_k \quad\text{(observability gramian)}.

This is the H2 norm of the time-lifted LTI system (:func:`periodic.transforms.lifting.lift`) and of
the cyclic reformulation (:func:`periodic.transforms.lifting.cyclic_reformulation`); an LTI system
embedded with period N gets :math:`\sqrt N` times its LTI H2 norm.  (Bittanti &
Colaneri, *Periodic Systems: Filtering and Control*, Springer 2009, Ch. 9.)

Continuous time is the mean convention of Camino & Santos (2018, Lemma 5), computed
by :func:`continuous_h2_norm` from the exact interval integrals of
:func:`periodic.equations.continuous_lyapunov.gramian_increments`; :func:`h2_norm` dispatches
to it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from periodic.equations.continuous_lyapunov import gramian_increments
from periodic.equations.discrete_lyapunov import (
    RECIPROCAL_TOL,
    SingularLyapunovError,
    periodic_lyapunov_forward,
    periodic_lyapunov_reverse,
)
from periodic.errors import InvalidArgumentError
from periodic.analysis.floquet import FloquetResult, floquet
from periodic.linalg.monodromy import default_intervals, factor_grid
from periodic.systems import ContinuousPeriodicSystem, DiscretePeriodicSystem

__all__ = ["H2Norms", "ContinuousH2", "h2_norm", "continuous_h2_norm", "h2_undefined_reason", "H2_LOG_RADIUS_LIMIT"]

#: The H2 norm is reported infinite when :math:`\log\rho \ge` this (:math:`\rho^2 \ge 1 -`
#: ``RECIPROCAL_TOL``): there the periodic Lyapunov equation of the gramian is singular to
#: working precision (a pair :math:`\mu_i\bar\mu_i` within ``RECIPROCAL_TOL`` of 1).
H2_LOG_RADIUS_LIMIT = 0.5 * math.log1p(-RECIPROCAL_TOL)

_GRAMIANS = ("controllability", "observability", "both")


@dataclass(frozen=True)
class H2Norms:
    """H2 norm computed from both periodic gramians (discrete or continuous).

    Attributes
    ----------
    controllability, observability : float
        The norm from the controllability and from the observability gramian; equal in
        exact arithmetic.
    """

    controllability: float
    observability: float

    @property
    def value(self) -> float:
        """The norm (from the controllability gramian)."""
        return self.controllability

    @property
    def relative_gap(self) -> float:
        """:math:`|h_c - h_o| / h_c` (0 when both are 0 or both are infinite)."""
        c, o = self.controllability, self.observability
        if c == o:
            return 0.0
        return abs(c - o) / c if c > 0 else math.inf


def _controllability_h2(system: DiscretePeriodicSystem) -> float:
    A, B, C, D = system.A, system.B, system.C, system.D
    P = periodic_lyapunov_forward(A, B @ B.transpose(0, 2, 1))
    total = np.einsum("kij,kjl,kil->", C, P, C) + np.sum(D * D)
    return math.sqrt(max(0.0, float(total)))


def _observability_h2(system: DiscretePeriodicSystem) -> float:
    A, B, C, D = system.A, system.B, system.C, system.D
    Q = periodic_lyapunov_reverse(A, C.transpose(0, 2, 1) @ C)
    Q_next = np.roll(Q, -1, axis=0)
    total = np.einsum("kji,kjl,kli->", B, Q_next, B) + np.sum(D * D)
    return math.sqrt(max(0.0, float(total)))


def h2_norm(system, *, gramian: str = "controllability") -> float | H2Norms:
    r"""H2 norm of a periodic system.

    Discrete time, sum over one period (module docstring):

    .. math::

        \|G\|_2 = \Big(\sum_{k=0}^{N-1}\operatorname{tr}(C_kP_kC_k^T + D_kD_k^T)\Big)^{1/2},
        \qquad P_{k+1 \bmod N} = A_kP_kA_k^T + B_kB_k^T,

    which equals the H2 norm of the lifted LTI system; continuous time, mean over the
    period :math:`\big(\frac1T\int_0^T\operatorname{tr}(CL_cC^T)dt\big)^{1/2}`
    (delegated to :func:`continuous_h2_norm`).

    Parameters
    ----------
    system : DiscretePeriodicSystem or ContinuousPeriodicSystem
        All inputs are treated as disturbances and all outputs as performance outputs
        (for a generalized plant, pass ``system.performance_channel()``).
    gramian : {"controllability", "observability", "both"}
        Which periodic gramian to use.  ``"both"`` returns a :class:`H2Norms` (for a
        continuous system, the continuous module's result object) holding both values.

    Returns
    -------
    float or H2Norms
        ``math.inf`` when the system is not asymptotically stable -- unstable, or
        marginally stable (multipliers on the unit circle, e.g. an undamped oscillator) --
        i.e. when the spectral radius of the monodromy is at least
        :math:`(1 - \sqrt\varepsilon)^{1/2} \approx 1 - \sqrt\varepsilon/2`
        (:data:`H2_LOG_RADIUS_LIMIT`; there the periodic Lyapunov equation is singular to
        working precision), or (continuous time) D(t) is not zero.  Never raises for such
        systems; :func:`h2_undefined_reason` says why (the command line prints ``null``
        and the reason).

    Raises
    ------
    InvalidArgumentError
        ``system`` is not a periodic system, or ``gramian`` is unknown.
    SelfCheckError
        The periodic Lyapunov equation could not be solved to its tolerance.

    Examples
    --------
    >>> import numpy as np
    >>> from periodic import DiscretePeriodicSystem
    >>> lti = DiscretePeriodicSystem(np.full((3, 1, 1), 0.5), np.ones((3, 1, 1)), np.ones((3, 1, 1)))
    >>> round(h2_norm(lti) ** 2, 12)   # N * sum_k 0.25^k = 3 * 4/3
    4.0
    """
    if isinstance(system, ContinuousPeriodicSystem):
        return continuous_h2_norm(system, gramian=gramian)
    if not isinstance(system, DiscretePeriodicSystem):
        raise InvalidArgumentError(
            "system", f"must be a DiscretePeriodicSystem or ContinuousPeriodicSystem, got {type(system).__name__}"
        )
    if gramian not in _GRAMIANS:
        raise InvalidArgumentError("gramian", f"must be one of {_GRAMIANS}, got {gramian!r}")
    infinite = H2Norms(math.inf, math.inf) if gramian == "both" else math.inf
    if system.n_states:
        log_rho = float(np.max(floquet(system).log_multipliers.real))
        if log_rho >= H2_LOG_RADIUS_LIMIT:
            return infinite
    try:
        if gramian == "controllability":
            return _controllability_h2(system)
        if gramian == "observability":
            return _observability_h2(system)
        return H2Norms(_controllability_h2(system), _observability_h2(system))
    except SingularLyapunovError:  # reciprocal multipliers: not asymptotically stable to working precision
        return infinite

@dataclass(frozen=True)
class ContinuousH2(H2Norms):
    """Continuous H2 norm from both gramians, with the integration details."""

    intervals: int = 0
    steps_per_interval: int = 0
    error_estimate: float = 0.0


def continuous_h2_norm(
    system: ContinuousPeriodicSystem,
    *,
    gramian: str = "controllability",
    intervals: int | None = None,
    rtol: float = 1e-12,
):
    r"""H2 norm of a continuous periodic system, mean convention (Camino & Santos 2018, Lemma 5).

    .. math:: \|H\|_2 = \Big(\frac1T\int_0^T \operatorname{tr}(C L_c C^T)\,dt\Big)^{1/2}

    Parameters
    ----------
    system : ContinuousPeriodicSystem
        All inputs are disturbances and all outputs performance outputs (use
        ``performance_channel()`` of a generalized plant first).
    gramian : {"controllability", "observability", "both"}
        Which periodic gramian to use; ``"both"`` returns a :class:`ContinuousH2` with
        the two values (they agree to the integration tolerance).
    intervals : int, optional
        Grid intervals K (default from the frozen-time stiffness, at least 32).
    rtol : float
        Relative accuracy of the interval integrals (default 1e-12).

    Returns
    -------
    float or ContinuousH2
        ``inf`` when the system is not exponentially stable -- unstable, or marginal
        (multipliers on the unit circle; spectral radius at least
        :math:`e^{H2\_LOG\_RADIUS\_LIMIT} \approx 1 - 7.5\cdot10^{-9}`) -- or D(t) is not
        zero (white noise through a feedthrough has infinite variance); never an error
        for such systems (:func:`h2_undefined_reason` says which).  The integration grid
        contains the system's breakpoints (:func:`periodic.linalg.monodromy.factor_grid`).
    """
    if not isinstance(system, ContinuousPeriodicSystem):
        raise InvalidArgumentError("system", f"must be a ContinuousPeriodicSystem, got {type(system).__name__}")
    if gramian not in ("controllability", "observability", "both"):
        raise InvalidArgumentError("gramian", f"must be 'controllability', 'observability' or 'both', got {gramian!r}")
    T = system.period
    inf = float("inf")
    infinite = ContinuousH2(inf, inf, 0, 0, 0.0) if gramian == "both" else inf
    fl = floquet(system, intervals=intervals, rtol=rtol)
    if _feedthrough(system) or float(np.max(fl.log_multipliers.real, initial=-np.inf)) >= H2_LOG_RADIUS_LIMIT:
        return infinite
    K = default_intervals(system.A, system.period) if intervals is None else int(intervals)
    grid = factor_grid(T, K, system.breakpoints)
    inc = gramian_increments(
        system.A, system.B, system.C, grid, rtol=rtol, breakpoints=system.breakpoints, period=T
    )
    values = {}
    try:
        if gramian in ("controllability", "both"):
            L = periodic_lyapunov_forward(inc.Phi, inc.W)
            values["controllability"] = np.sqrt(max(0.0, (np.sum(np.einsum("kij,kji->k", L, inc.G)) + np.sum(inc.q)) / T))
        if gramian in ("observability", "both"):
            P = periodic_lyapunov_reverse(inc.Phi, inc.G)
            Pnext = np.roll(P, -1, axis=0)
            values["observability"] = np.sqrt(
                max(0.0, (np.sum(np.einsum("kij,kji->k", Pnext, inc.W)) + np.sum(inc.q)) / T)
            )
    except SingularLyapunovError:  # reciprocal multipliers: not asymptotically stable to working precision
        return infinite
    if gramian != "both":
        return float(values[gramian])
    return ContinuousH2(
        float(values["controllability"]), float(values["observability"]), grid.size - 1, inc.steps, inc.error_estimate
    )


def _feedthrough(system: ContinuousPeriodicSystem) -> bool:
    """D(t) != 0 somewhere (probed on 33 times and at both sides of every breakpoint)."""
    T = system.period
    probe = np.linspace(0.0, T, 33)
    if system.breakpoints:
        bp = np.asarray(system.breakpoints)
        probe = np.concatenate([probe, bp + 1e-9 * T, np.mod(bp - 1e-9 * T, T)])
    return bool(np.any(system.D(probe) != 0.0))


def h2_undefined_reason(system, floquet_result: FloquetResult | None = None) -> str | None:
    r"""Why the H2 norm of ``system`` is not finite, or ``None`` when it is.

    The conditions are exactly those under which :func:`h2_norm` and
    :func:`continuous_h2_norm` return ``inf``:

    * ``"unstable (spectral radius R)"`` -- a multiplier outside the unit circle, or a
      Jordan block on it (``FloquetResult.stability == "unstable"``);
    * ``"not asymptotically stable: K multiplier(s) on the unit circle (|mu| = 1 within
      TOL)"`` -- marginally stable (``stability == "marginal"``, e.g. an undamped
      oscillator; TOL is ``FloquetResult.unit_circle_tol``);
    * ``"not asymptotically stable to working precision: ..."`` -- classified asymptotic,
      but the spectral radius is within :data:`H2_LOG_RADIUS_LIMIT` of the circle;
    * ``"continuous feedthrough D(t) != 0"`` -- white noise through a feedthrough has
      infinite variance (continuous time only).

    Several reasons are joined with ``"; "``.

    Parameters
    ----------
    system : DiscretePeriodicSystem or ContinuousPeriodicSystem
        The system whose norm is asked for, as for :func:`h2_norm` (for a generalized
        plant, its ``performance_channel()``).
    floquet_result : FloquetResult, optional
        :func:`periodic.analysis.floquet.floquet` of the system (or of any system with
        the same A, e.g. the generalized plant); computed when not given.

    Returns
    -------
    str or None
    """
    if not isinstance(system, (DiscretePeriodicSystem, ContinuousPeriodicSystem)):
        raise InvalidArgumentError(
            "system", f"must be a DiscretePeriodicSystem or ContinuousPeriodicSystem, got {type(system).__name__}"
        )
    if floquet_result is not None and not isinstance(floquet_result, FloquetResult):
        raise InvalidArgumentError("floquet_result", f"must be a FloquetResult, got {type(floquet_result).__name__}")
    reasons = []
    if system.n_states:
        fl = floquet(system) if floquet_result is None else floquet_result
        rho = fl.spectral_radius
        if fl.stability == "unstable":
            jordan = [c for c in fl.details.get("circle_clusters", []) if not c["semisimple"]]
            if jordan and not np.any(fl.log_multipliers.real > fl.unit_circle_tol):
                reasons.append(
                    f"unstable (spectral radius {rho:.12g}: a Jordan block on the unit circle, "
                    "solutions grow polynomially)"
                )
            else:
                reasons.append(f"unstable (spectral radius {rho:.12g})")
        elif fl.stability == "marginal":
            count = int(np.sum(np.abs(fl.log_multipliers.real) <= fl.unit_circle_tol))
            reasons.append(
                f"not asymptotically stable: {count} multiplier(s) on the unit circle "
                f"(|mu| = 1 within {fl.unit_circle_tol:.1e})"
            )
        elif float(np.max(fl.log_multipliers.real)) >= H2_LOG_RADIUS_LIMIT:
            reasons.append(
                f"not asymptotically stable to working precision: spectral radius {rho:.12g} is within "
                f"{-math.expm1(H2_LOG_RADIUS_LIMIT):.1e} of the unit circle (the gramian's Lyapunov equation "
                "is singular there)"
            )
    if isinstance(system, ContinuousPeriodicSystem) and _feedthrough(system):
        reasons.append("continuous feedthrough D(t) != 0 (white noise through it has infinite variance)")
    return "; ".join(reasons) if reasons else None

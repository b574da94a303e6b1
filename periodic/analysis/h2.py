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
from periodic.equations.discrete_lyapunov import RECIPROCAL_TOL, periodic_lyapunov_forward, periodic_lyapunov_reverse
from periodic.errors import InvalidArgumentError
from periodic.analysis.floquet import floquet
from periodic.linalg.monodromy import default_intervals
from periodic.systems import ContinuousPeriodicSystem, DiscretePeriodicSystem

__all__ = ["H2Norms", "ContinuousH2", "h2_norm", "continuous_h2_norm"]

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
        ``math.inf`` when the system is not asymptotically stable, i.e. when the
        spectral radius of the monodromy is at least :math:`1 - \sqrt\varepsilon/2`
        (there the periodic Lyapunov equation is singular to working precision; the
        command line prints ``null``).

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
    if system.n_states:
        log_rho = float(np.max(floquet(system).log_multipliers.real))
        if log_rho >= 0.5 * math.log1p(-RECIPROCAL_TOL):
            return H2Norms(math.inf, math.inf) if gramian == "both" else math.inf
    if gramian == "controllability":
        return _controllability_h2(system)
    if gramian == "observability":
        return _observability_h2(system)
    return H2Norms(_controllability_h2(system), _observability_h2(system))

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
        ``inf`` when the system is not exponentially stable or D(t) is not zero
        (white noise through a feedthrough has infinite variance).
    """
    if not isinstance(system, ContinuousPeriodicSystem):
        raise InvalidArgumentError("system", f"must be a ContinuousPeriodicSystem, got {type(system).__name__}")
    if gramian not in ("controllability", "observability", "both"):
        raise InvalidArgumentError("gramian", f"must be 'controllability', 'observability' or 'both', got {gramian!r}")
    T = system.period
    dprobe = system.D(np.linspace(0.0, T, 33))
    unstable = not floquet(system, intervals=intervals, rtol=rtol).stable
    if unstable or np.any(dprobe != 0.0):
        inf = float("inf")
        return ContinuousH2(inf, inf, 0, 0, 0.0) if gramian == "both" else inf
    K = default_intervals(system.A, system.period) if intervals is None else int(intervals)
    grid = np.linspace(0.0, T, K + 1)
    inc = gramian_increments(system.A, system.B, system.C, grid, rtol=rtol)
    values = {}
    if gramian in ("controllability", "both"):
        L = periodic_lyapunov_forward(inc.Phi, inc.W)
        values["controllability"] = np.sqrt(max(0.0, (np.sum(np.einsum("kij,kji->k", L, inc.G)) + np.sum(inc.q)) / T))
    if gramian in ("observability", "both"):
        P = periodic_lyapunov_reverse(inc.Phi, inc.G)
        Pnext = np.roll(P, -1, axis=0)
        values["observability"] = np.sqrt(max(0.0, (np.sum(np.einsum("kij,kji->k", Pnext, inc.W)) + np.sum(inc.q)) / T))
    if gramian != "both":
        return float(values[gramian])
    return ContinuousH2(
        float(values["controllability"]), float(values["observability"]), K, inc.steps, inc.error_estimate
    )

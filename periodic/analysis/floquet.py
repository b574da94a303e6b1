r"""Floquet analysis: characteristic multipliers and exponents, computed factor-wise.

Definitions (DESIGN.md):

* multipliers :math:`\mu_i` = eigenvalues of the monodromy matrix, :math:`\Phi(T, 0)`
  (continuous) or :math:`A_{N-1}\cdots A_0` (discrete);
* continuous characteristic exponents :math:`\log(\mu_i)/T` with imaginary part in
  :math:`(-\pi/T, \pi/T]`; discrete characteristic exponents :math:`\mu_i^{1/N}`
  (principal root);
* stability margin = spectral radius :math:`\max_i|\mu_i|`; stable iff it is < 1.

The monodromy is never formed.  Continuous time: the transition matrix is integrated
on K sub-intervals to a stated relative tolerance (sixth-order Magnus, step doubling,
:mod:`periodic.linalg.transition`), and the eigenvalues of the product of the K factors are
computed from a periodic Schur decomposition (triangular factors: each multiplier is a
product of diagonal entries, accumulated in log space, so multipliers spanning hundreds
of orders of magnitude keep their relative digits).  Discrete time: the same on the N
matrices A_k.

Self-check (Liouville / Abel--Jacobi): :math:`\sum_i \log|\mu_i| = \int_0^T \operatorname{tr}
A(t)\,dt` (continuous) or :math:`\sum_k \log|\det A_k|` (discrete).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from periodic.errors import InvalidArgumentError
from periodic.systems import ContinuousPeriodicSystem, DiscretePeriodicSystem
from periodic.linalg.monodromy import default_intervals, product_log_eigenvalues
from periodic.linalg.transition import transition_factors

__all__ = ["FloquetResult", "floquet"]



@dataclass(frozen=True)
class FloquetResult:
    r"""Characteristic multipliers and exponents of a periodic system.

    Attributes
    ----------
    time : {"continuous", "discrete"}
    period : float or int
        T (continuous) or N (discrete).
    log_multipliers : ndarray, complex, shape (n,)
        :math:`\log\mu_i`, sorted by decreasing modulus of :math:`\mu_i`
        (the primary data: finite even when :math:`\mu_i` over/underflows).
    liouville_error : float
        :math:`|\sum_i\log|\mu_i| - \int\operatorname{tr}A| / \max(1, |\int\operatorname{tr}A|)`.
    method : str
        How the multipliers were computed (integrator, tolerance, eigen-solver).
    factors : int
        Number of factors of the monodromy (K sub-intervals, or N).
    """

    time: str
    period: float
    log_multipliers: np.ndarray
    liouville_error: float
    method: str
    factors: int
    details: dict = field(default_factory=dict)

    @property
    def multipliers(self) -> np.ndarray:
        """The characteristic multipliers :math:`\\mu_i` (real ones with zero imaginary part)."""
        mu = np.exp(self.log_multipliers)
        real = np.isin(np.abs(self.log_multipliers.imag), (0.0, np.pi))
        return np.where(real, mu.real + 0j, mu)

    @property
    def exponents(self) -> np.ndarray:
        """Continuous: :math:`\\log\\mu/T` (Im in (-pi/T, pi/T]); discrete: :math:`\\mu^{1/N}`."""
        scaled = self.log_multipliers.real / self.period + 1j * (self.log_multipliers.imag / self.period)
        return scaled if self.time == "continuous" else np.exp(scaled)

    @property
    def spectral_radius(self) -> float:
        """:math:`\\max_i |\\mu_i|`."""
        return float(np.exp(np.max(self.log_multipliers.real)))

    @property
    def stable(self) -> bool:
        """Asymptotic stability: spectral radius strictly below one."""
        return bool(np.max(self.log_multipliers.real) < 0.0)

    def to_dict(self) -> dict:
        """JSON-ready summary (the `pstudio analyze` ``floquet`` object)."""

        def pairs(z):
            return [[float(v.real), float(v.imag)] for v in z]

        return {
            "multipliers": pairs(self.multipliers),
            "exponents": pairs(self.exponents),
            "spectral_radius": self.spectral_radius,
            "log_spectral_radius": float(np.max(self.log_multipliers.real)),
            "stable": self.stable,
            "liouville_error": self.liouville_error,
            "method": self.method,
            "factors": self.factors,
        }



def _trace_integral(system: ContinuousPeriodicSystem, panels: int) -> float:
    x, w = np.polynomial.legendre.leggauss(5)
    edges = np.linspace(0.0, system.period, panels + 1)
    h = np.diff(edges)
    nodes = (edges[:-1, None] + 0.5 * h[:, None] * (x[None, :] + 1.0)).reshape(-1)
    tr = np.trace(system.A(nodes), axis1=-2, axis2=-1).reshape(panels, 5)
    return float(np.sum(0.5 * h[:, None] * w[None, :] * tr))


def floquet(system, *, intervals: int | None = None, rtol: float = 1e-12) -> FloquetResult:
    r"""Floquet multipliers and exponents of a periodic system.

    Parameters
    ----------
    system : ContinuousPeriodicSystem or DiscretePeriodicSystem
    intervals : int, optional
        Continuous time: number K of sub-intervals (monodromy factors); default from
        :func:`default_intervals`.
    rtol : float
        Continuous time: relative accuracy of each transition factor (default 1e-12).

    Returns
    -------
    FloquetResult

    Examples
    --------
    >>> import numpy as np
    >>> from periodic import DiscretePeriodicSystem
    >>> A = np.array([[[0.0, 2.0], [0.0, 0.0]], [[0.0, 0.0], [2.0, 0.0]]])
    >>> r = floquet(DiscretePeriodicSystem(A))  # frozen matrices are nilpotent...
    >>> round(r.spectral_radius, 12)            # ... but the product is diag(0, 4)
    4.0
    """
    if isinstance(system, DiscretePeriodicSystem):
        logs, eig_method = product_log_eigenvalues(np.asarray(system.A))
        sign, logdet = np.linalg.slogdet(system.A)
        expected = float(np.sum(logdet)) if np.all(sign != 0) else -np.inf
        got = float(np.sum(logs.real))
        if np.isfinite(expected):
            err = abs(got - expected) / max(1.0, abs(expected))
        else:
            err = 0.0 if got == -np.inf else float("inf")
        return FloquetResult("discrete", system.period, logs, err, eig_method, system.period)
    if not isinstance(system, ContinuousPeriodicSystem):
        raise InvalidArgumentError("system", f"must be a periodic system, got {type(system).__name__}")
    K = default_intervals(system.A, system.period) if intervals is None else int(intervals)
    if K < 1:
        raise InvalidArgumentError("intervals", f"must be a positive integer, got {intervals}")
    grid = np.linspace(0.0, system.period, K + 1)
    tf = transition_factors(system.A, grid, rtol=rtol)
    logs, eig_method = product_log_eigenvalues(tf.factors)
    panels = max(256, 4 * K)
    trace_int = _trace_integral(system, panels)
    err = abs(float(np.sum(logs.real)) - trace_int) / max(1.0, abs(trace_int))
    method = (
        f"Magnus-6 transition factors on K={K} sub-intervals ({tf.steps} steps each, "
        f"estimated relative error {tf.error_estimate:.1e} <= rtol={rtol:g}); {eig_method}"
    )
    return FloquetResult(
        "continuous",
        system.period,
        logs,
        err,
        method,
        K,
        {"steps_per_interval": tf.steps, "factor_error_estimate": tf.error_estimate, "trace_integral": trace_int},
    )

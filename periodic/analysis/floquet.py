r"""Floquet analysis: characteristic multipliers and exponents, computed factor-wise.

Definitions (DESIGN.md):

* multipliers :math:`\mu_i` = eigenvalues of the monodromy matrix, :math:`\Phi(T, 0)`
  (continuous) or :math:`A_{N-1}\cdots A_0` (discrete);
* continuous characteristic exponents :math:`\log(\mu_i)/T` with imaginary part in
  :math:`(-\pi/T, \pi/T]`; discrete characteristic exponents :math:`\mu_i^{1/N}`
  (principal root);
* stability margin = spectral radius :math:`\max_i|\mu_i|`; ``stable`` iff it is < 1
  by more than the unit-circle tolerance (asymptotic stability);
* stability classification (``stability``): ``"asymptotic"`` (every :math:`|\mu_i| < 1`),
  ``"marginal"`` (every :math:`|\mu_i| \le 1`, and the multipliers on the unit circle are
  semisimple, so that :math:`\|\Phi(kT,0)\|` stays bounded), ``"unstable"`` (otherwise:
  a multiplier outside, or a Jordan block on the circle, whose solutions grow like
  :math:`k^{j}`).  See :func:`stability_classification` for the tolerances.

The monodromy is never formed for the multipliers.  Continuous time: the transition
matrix is integrated on the sub-intervals of
:func:`periodic.linalg.monodromy.factor_grid` (K equal ones plus the switching times of
the system) to a stated relative tolerance (sixth-order Magnus, step doubling and
adaptive bisection, :mod:`periodic.linalg.transition`), and the eigenvalues of the
product of the factors are computed from a periodic Schur decomposition (triangular
factors: each multiplier is a product of diagonal entries, accumulated in log space, so
multipliers spanning hundreds of orders of magnitude keep their relative digits).
Discrete time: the same on the N matrices A_k.

Self-check (Liouville / Abel--Jacobi): :math:`\sum_i \log|\mu_i| = \int_0^T \operatorname{tr}
A(t)\,dt` (continuous) or :math:`\sum_k \log|\det A_k|` (discrete).  The check is enforced:
:func:`floquet` raises :class:`~periodic.errors.SelfCheckError` when the deviation exceeds
the tolerance of :func:`liouville_tolerance`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from periodic.errors import InvalidArgumentError, SelfCheckError
from periodic.linalg.monodromy import default_intervals, factor_grid, product_log_eigenvalues
from periodic.linalg.transition import transition_factors
from periodic.systems import ContinuousPeriodicSystem, DiscretePeriodicSystem
from periodic.validation import positive_number

__all__ = [
    "FloquetResult",
    "floquet",
    "stability_classification",
    "liouville_tolerance",
    "UNIT_CIRCLE_TOL",
    "STABILITY_CLASSES",
]

_EPS = float(np.finfo(float).eps)

#: Default (and smallest) tolerance on :math:`|\log|\mu|| ` for "on the unit circle".
UNIT_CIRCLE_TOL = 1e-9
#: The values of ``FloquetResult.stability``.
STABILITY_CLASSES = ("asymptotic", "marginal", "unstable")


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
        Number of factors of the monodromy (sub-intervals, or N).
    details : dict
        Integration details, the trace integral, and the unit-circle clusters examined
        by the classification (``"circle_clusters"``).
    stability : {"asymptotic", "marginal", "unstable"}
        See :func:`stability_classification`.
    unit_circle_tol : float
        The tolerance used: :math:`\mu` is on the unit circle iff
        :math:`|\log|\mu|| \le` ``unit_circle_tol``.
    liouville_tol : float
        The tolerance the Liouville error was checked against.
    """

    time: str
    period: float
    log_multipliers: np.ndarray
    liouville_error: float
    method: str
    factors: int
    details: dict = field(default_factory=dict)
    stability: str = ""
    unit_circle_tol: float = UNIT_CIRCLE_TOL
    liouville_tol: float = math.inf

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
        r"""Asymptotic stability: ``stability == "asymptotic"``.

        Every :math:`\log|\mu_i| < -` ``unit_circle_tol``: a spectral radius below one by
        less than the tolerance is numerically on the circle (marginal), not stable.
        """
        if self.stability:
            return self.stability == "asymptotic"
        return bool(np.max(self.log_multipliers.real) < -self.unit_circle_tol)

    @property
    def on_unit_circle(self) -> np.ndarray:
        """Boolean mask of the multipliers with :math:`|\\log|\\mu|| \\le` ``unit_circle_tol``."""
        return np.abs(self.log_multipliers.real) <= self.unit_circle_tol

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
            "stability": self.stability,
            "unit_circle_tol": float(self.unit_circle_tol),
            "liouville_error": float(self.liouville_error),
            "liouville_tol": float(self.liouville_tol),
            "method": self.method,
            "factors": self.factors,
        }


# -- stability classification ---------------------------------------------------------------


def _clusters(points: np.ndarray, radius: float) -> list[np.ndarray]:
    """Single-linkage clusters (index arrays) of complex points at distance <= radius."""
    n = points.size
    label = -np.ones(n, dtype=int)
    current = 0
    for i in range(n):
        if label[i] >= 0:
            continue
        stack = [i]
        label[i] = current
        while stack:
            j = stack.pop()
            near = np.nonzero((label < 0) & (np.abs(points - points[j]) <= radius))[0]
            label[near] = current
            stack.extend(near.tolist())
        current += 1
    return [np.nonzero(label == c)[0] for c in range(current)]


def _cluster_departure(M: np.ndarray, center: complex, size: int) -> tuple[float, float]:
    r"""Departure from normality of M restricted to its invariant subspace near ``center``.

    The complex Schur form of the (diagonally balanced) M is reordered so that the
    ``size`` eigenvalues nearest to ``center`` come first; R is that leading block.
    Returns :math:`(\|R - \operatorname{diag}(R)\|_F,\ \|M\|_2)` -- the Frobenius norm of
    the strictly upper part, which is Henrici's departure from normality of R and does not
    depend on the Schur basis chosen.
    """
    Mb, _ = sla.matrix_balance(M, permute=False)
    norm = float(np.linalg.norm(Mb, 2))
    if size >= Mb.shape[0]:
        T, _ = sla.schur(Mb, output="complex")
        return float(np.linalg.norm(np.triu(T, 1))), norm
    dist = np.sort(np.abs(np.linalg.eigvals(Mb) - center))
    cut = 0.5 * (dist[size - 1] + dist[size])
    T, _, sdim = sla.schur(Mb, output="complex", sort=lambda z: abs(z - center) <= cut)
    R = T[: max(int(sdim), size), : max(int(sdim), size)]  # (never fewer than the cluster)
    return float(np.linalg.norm(np.triu(R, 1))), norm


def stability_classification(logs: np.ndarray, factors: np.ndarray, unit_circle_tol: float = UNIT_CIRCLE_TOL):
    r"""Classify a monodromy as asymptotically stable, marginally stable or unstable.

    Parameters
    ----------
    logs : ndarray, complex, shape (n,)
        :math:`\log\mu_i` of the multipliers (from the periodic Schur form).
    factors : ndarray, shape (K, n, n)
        The monodromy factors :math:`F_0, \dots, F_{K-1}` (the product is formed only when
        the classification needs it, see below).
    unit_circle_tol : float
        :math:`\tau`: a multiplier is on the unit circle iff :math:`|\log|\mu|| \le \tau`.

    Returns
    -------
    stability : {"asymptotic", "marginal", "unstable"}
    clusters : list of dict
        The clusters on the unit circle that were tested for semisimplicity (centre,
        size, departure from normality, verdict).

    Notes
    -----
    * Some :math:`\log|\mu_i| > \tau`: ``"unstable"``.  All :math:`\log|\mu_i| < -\tau`:
      ``"asymptotic"``.  Otherwise the multipliers on the circle decide.
    * A *simple* multiplier on the circle is semisimple.  Repeated ones are never exactly
      equal in floating point, so semisimplicity is decided on clusters: a 2-by-2 Jordan
      block perturbed by a relative :math:`\varepsilon` splits into two eigenvalues
      :math:`\pm\sqrt{\varepsilon}` apart, and perturbations up to :math:`\tau` are below
      what the computation can resolve; hence the multipliers within
      :math:`|\log|\mu|| \le \delta` are grouped by single linkage at distance
      :math:`\delta = 2\sqrt\tau` (6.3e-5 for :math:`\tau = 10^{-9}`), and every cluster
      that contains a multiplier on the circle and has two or more members is tested.
    * Test: R = the block of the (complex, diagonally balanced) Schur form of the
      monodromy M belonging to the cluster, i.e. M restricted to the cluster's invariant
      subspace in an orthonormal basis.  The cluster is semisimple with bounded powers
      iff R is (numerically) normal: :math:`R = cI + N` with N strictly upper
      triangular, and :math:`\|R^k\| \approx \|I + kN/c\|` grows linearly for a Jordan
      block, while for a semisimple cluster N is rounding noise (a semisimple but
      non-normal pair of distinct eigenvalues :math:`\delta` apart has
      :math:`\sup_k\|R^k\| \approx \|N\|/\delta`).  The cluster is accepted as semisimple
      iff Henrici's departure from normality (Henrici 1962) :math:`\|N\|_F \le \delta\max(1, \|M\|_2)`,
      i.e. its powers grow by less than a factor 2 over :math:`1/\delta` periods.  This is
      a rank test of :math:`R - cI` with threshold :math:`\delta` -- geometric
      multiplicity equal to algebraic multiplicity -- that never compares eigenvalues
      for equality.
    * Only for this test is the monodromy formed, and only when every multiplier is in
      the closed disc (a product of factors whose eigenvalues are all of modulus <= 1
      loses no digits of the multipliers on the circle).  Jordan blocks of order
      :math:`k > 2` split by :math:`\varepsilon^{1/k}` and are recognized when that is
      below :math:`\delta`.
    """
    tau = positive_number("unit_circle_tol", unit_circle_tol)
    logs = np.asarray(logs)
    if logs.size == 0:
        return "asymptotic", []
    radii = logs.real
    if np.any(radii > tau):
        return "unstable", []
    on = np.abs(radii) <= tau
    if not np.any(on):
        return "asymptotic", []
    delta = 2.0 * math.sqrt(tau)
    band = np.nonzero(np.abs(radii) <= delta)[0]
    mu = np.exp(logs[band])
    reports = []
    product = None
    verdict = "marginal"
    for members in _clusters(mu, delta):
        idx = band[members]
        if members.size < 2 or not np.any(on[idx]):
            continue
        if product is None:
            product = np.eye(factors.shape[-1])
            for F in np.asarray(factors, dtype=float):
                product = F @ product
        center = complex(np.mean(mu[members]))
        departure, size = _cluster_departure(product, center, members.size)
        semisimple = departure <= delta * max(1.0, size)
        reports.append(
            {
                "center": [center.real, center.imag],
                "size": int(members.size),
                "departure_from_normality": departure,
                "threshold": delta * max(1.0, size),
                "semisimple": bool(semisimple),
            }
        )
        if not semisimple:
            verdict = "unstable"
    return verdict, reports


# -- Liouville self-check ------------------------------------------------------------------


def liouville_tolerance(factors: np.ndarray, factor_errors, trace_integral: float) -> float:
    r"""Tolerance of the Liouville check implied by the accuracy of the factors.

    A relative error :math:`\epsilon_k` of the factor :math:`F_k` (Frobenius norm) changes
    :math:`\log|\det F_k|` by at most about :math:`n\,\kappa_2(F_k)\,\epsilon_k` (first
    order: :math:`|\operatorname{tr}(F_k^{-1}E_k)| \le n\|F_k^{-1}\|\|E_k\|`), and so the
    sum of the log-moduli of the multipliers by the sum of those.  With a safety factor
    100 (the :math:`\epsilon_k` are estimates) and the normalization of
    ``liouville_error``:

    .. math::

        \mathrm{tol} = \max\Big(10^{-12},\ \frac{100\,n\sum_k \kappa_2(F_k)\max(\epsilon_k, \varepsilon)}
                       {\max(1, |\int_0^T\operatorname{tr}A|)}\Big).

    For the default ``rtol = 1e-12`` and well-conditioned factors this is about
    :math:`10^{-10}\,nK`, far above the achieved errors (1e-14 to 1e-12) and far below the
    effect of a wrong factor.  A factor with :math:`\kappa_2 \ge 10^{-3}/\varepsilon` gives an
    infinite tolerance (the check is then vacuous: the periodic Schur form may set its
    tiny diagonal entries to zero, within its backward error, while the determinant is
    still finite).
    """
    factors = np.asarray(factors, dtype=float)
    K, n = factors.shape[0], factors.shape[-1]
    if n == 0:
        return math.inf
    with np.errstate(all="ignore"):
        kappa = np.linalg.cond(factors)
    if not np.all(np.isfinite(kappa)) or np.any(kappa * _EPS >= 1e-3):
        return math.inf  # a (numerically) singular factor: its small multipliers carry no digits
    errors = np.maximum(np.broadcast_to(np.asarray(factor_errors, dtype=float), (K,)), _EPS)
    bound = 100.0 * n * float(np.sum(kappa * errors))
    return max(1e-12, bound / max(1.0, abs(float(trace_integral))))


def _trace_integral(system: ContinuousPeriodicSystem, edges: np.ndarray) -> float:
    x, w = np.polynomial.legendre.leggauss(5)
    h = np.diff(edges)
    nodes = (edges[:-1, None] + 0.5 * h[:, None] * (x[None, :] + 1.0)).reshape(-1)
    tr = np.trace(system.A(nodes), axis1=-2, axis2=-1).reshape(h.size, 5)
    return float(np.sum(0.5 * h[:, None] * w[None, :] * tr))


def _default_circle_tol(accuracy: float) -> float:
    return max(UNIT_CIRCLE_TOL, 100.0 * accuracy)


def floquet(
    system,
    *,
    intervals: int | None = None,
    rtol: float = 1e-12,
    unit_circle_tol: float | None = None,
    liouville_tol: float | None = None,
) -> FloquetResult:
    r"""Floquet multipliers and exponents of a periodic system, with a stability class.

    Parameters
    ----------
    system : ContinuousPeriodicSystem or DiscretePeriodicSystem
    intervals : int, optional
        Continuous time: number K of equal sub-intervals (monodromy factors; the
        system's breakpoints are added, see :func:`periodic.linalg.monodromy.factor_grid`);
        default from :func:`periodic.linalg.monodromy.default_intervals`.
    rtol : float
        Continuous time: relative accuracy of each transition factor (default 1e-12).
    unit_circle_tol : float, optional
        :math:`\tau` of :func:`stability_classification`.  Default
        :math:`\max(10^{-9}, 100\,\eta)` with :math:`\eta` the accuracy of the monodromy:
        the sum over the factors of their estimated relative errors (continuous), or
        :math:`nN\varepsilon` (discrete, the backward error of the periodic Schur form).
        A simple multiplier on the circle moves by about :math:`\kappa\eta`
        (:math:`\kappa` its condition number), i.e. 1e-13 to 1e-12 at the default rtol,
        so 1e-9 leaves a wide margin; and a multiplier with :math:`|\mu| = 1 \pm 10^{-9}`
        changes the state by a factor e only after :math:`10^9` periods.
    liouville_tol : float, optional
        Largest accepted ``liouville_error``; default :func:`liouville_tolerance` (from the
        factors' estimated errors and condition numbers).  ``math.inf`` disables the check.

    Returns
    -------
    FloquetResult

    Raises
    ------
    InvalidArgumentError
        Not a periodic system, or a bad ``intervals`` / tolerance.
    SelfCheckError
        The Liouville error exceeds ``liouville_tol``: the multipliers are not as accurate
        as the factors claim (e.g. a factor is wrong, or the error estimate was fooled).
    ConvergenceError
        A transition factor could not be integrated to ``rtol`` (the message names the
        time window).

    Examples
    --------
    >>> import numpy as np
    >>> from periodic import DiscretePeriodicSystem
    >>> A = np.array([[[0.0, 2.0], [0.0, 0.0]], [[0.0, 0.0], [2.0, 0.0]]])
    >>> r = floquet(DiscretePeriodicSystem(A))  # frozen matrices are nilpotent...
    >>> round(r.spectral_radius, 12)            # ... but the product is diag(0, 4)
    4.0
    >>> r.stability
    'unstable'
    """
    if unit_circle_tol is not None:
        unit_circle_tol = positive_number("unit_circle_tol", unit_circle_tol)
    if liouville_tol is not None and not (isinstance(liouville_tol, float) and math.isinf(liouville_tol)):
        liouville_tol = positive_number("liouville_tol", liouville_tol)
    if isinstance(system, DiscretePeriodicSystem):
        factors = np.asarray(system.A)
        logs, eig_method = product_log_eigenvalues(factors)
        sign, logdet = np.linalg.slogdet(factors)
        expected = float(np.sum(logdet)) if np.all(sign != 0) else -np.inf
        got = float(np.sum(logs.real))
        if np.isfinite(expected):
            err = abs(got - expected) / max(1.0, abs(expected))
        else:
            err = 0.0 if got == -np.inf else float("inf")
        n, N = system.n_states, system.period
        tau = unit_circle_tol if unit_circle_tol is not None else _default_circle_tol(n * N * _EPS)
        ltol = liouville_tol if liouville_tol is not None else (
            liouville_tolerance(factors, _EPS, expected) if np.isfinite(expected) else math.inf
        )
        _check_liouville(err, ltol)
        stability, clusters = stability_classification(logs, factors, tau)
        return FloquetResult(
            "discrete", N, logs, err, eig_method, N, {"circle_clusters": clusters}, stability, tau, ltol
        )
    if not isinstance(system, ContinuousPeriodicSystem):
        raise InvalidArgumentError("system", f"must be a periodic system, got {type(system).__name__}")
    K = default_intervals(system.A, system.period) if intervals is None else intervals
    if isinstance(K, bool) or int(K) != K or int(K) < 1:
        raise InvalidArgumentError("intervals", f"must be a positive integer, got {intervals}")
    K = int(K)
    T = system.period
    grid = factor_grid(T, K, system.breakpoints)
    tf = transition_factors(system.A, grid, rtol=rtol, breakpoints=system.breakpoints, period=T)
    logs, eig_method = product_log_eigenvalues(tf.factors)
    # trace quadrature on panels that contain every breakpoint and every refinement point
    edges = np.union1d(np.linspace(0.0, T, max(256, 4 * K) + 1), tf.refined_grid)
    trace_int = _trace_integral(system, edges)
    err = abs(float(np.sum(logs.real)) - trace_int) / max(1.0, abs(trace_int))
    interval_errors = tf.interval_errors if tf.interval_errors is not None else tf.error_estimate
    accuracy = float(np.sum(np.maximum(np.broadcast_to(interval_errors, (tf.factors.shape[0],)), _EPS)))
    tau = unit_circle_tol if unit_circle_tol is not None else _default_circle_tol(accuracy)
    ltol = liouville_tol if liouville_tol is not None else liouville_tolerance(tf.factors, interval_errors, trace_int)
    _check_liouville(err, ltol)
    stability, clusters = stability_classification(logs, tf.factors, tau)
    nfac = tf.factors.shape[0]
    refined = f", refined to {tf.pieces} pieces" if tf.pieces > nfac else ""
    located = f", {tf.jumps.size} jump(s) located" if tf.jumps is not None and tf.jumps.size else ""
    method = (
        f"Magnus-6 transition factors on {nfac} sub-intervals (K={K} equal"
        f"{f' + {nfac - K} at breakpoints' if nfac > K else ''}{refined}{located}; up to {tf.steps} steps "
        f"each, estimated relative error {tf.error_estimate:.1e}, rtol={rtol:g}); {eig_method}"
    )
    return FloquetResult(
        "continuous",
        T,
        logs,
        err,
        method,
        nfac,
        {
            "steps_per_interval": tf.steps,
            "factor_error_estimate": tf.error_estimate,
            "trace_integral": trace_int,
            "pieces": tf.pieces,
            "breakpoints": list(system.breakpoints),
            "located_jumps": [] if tf.jumps is None else tf.jumps.tolist(),
            "circle_clusters": clusters,
        },
        stability,
        tau,
        ltol,
    )


def _check_liouville(err: float, tol: float) -> None:
    if not err <= tol:
        raise SelfCheckError(
            f"Liouville self-check failed: sum(log|mu|) deviates from the trace integral by {err:.2e} "
            f"(relative), more than liouville_tol={tol:.2e} implied by the factors' accuracy -- the "
            "multipliers are not trustworthy (a wrong factor, or an integration error above its estimate); "
            "tighten rtol or use more intervals"
        )

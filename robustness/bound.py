r"""Trajectory bounds (Camino & Santos 2018, Lemma 7) and white-noise time responses (Figs 2--4).

Lemma 7 (Camino & Santos, ISMA 2018, after Garcia, Peres & Tarbouriech, CDC 2008).  For
:math:`\dot x = A(t)x` and :math:`\rho_0 > 0` let

.. math::

    \bar\rho(t) = \rho_0\,\lambda_{\max}^{1/2}(X(t, t_0)),\qquad
    \frac{\partial}{\partial t}X(t, t_0) = A(t)X + XA^T(t),\quad X(t_0, t_0) = I .

Since :math:`X(t, t_0) = \Phi(t, t_0)\Phi(t, t_0)^T`,
:math:`\bar\rho(t) = \rho_0\,\sigma_{\max}(\Phi(t, t_0))`, so every trajectory with
:math:`\|x(t_0)\| \le \rho_0` satisfies :math:`\|x(t)\| \le \bar\rho(t)`, with equality at
any given t for :math:`x(t_0) = \rho_0 v_1` (v_1 the leading right singular vector of
:math:`\Phi(t, t_0)`).  :func:`trajectory_bound` computes :math:`\Phi(t, t_0)` on a uniform
grid of P periods from Magnus-6 transition factors of one period
(:func:`periodic.linalg.transition.transition_factors`, rtol = 1e-12), reusing the factors
period after period, and the norms of S random trajectories from the sphere
:math:`\|x_0\| = \rho_0` (reproducible: drawn by ``numpy.random.default_rng(seed)``).  The trajectories are propagated independently of
:math:`\Phi`: a vector recursion with its own transition factors on a grid twice as
fine, so ``max_ratio`` = max ||x(t)|| / rho_bar(t) <= 1 is a genuine check of the bound.

The lemma also states that the T-periodic system is asymptotically stable *if and only
if* :math:`\bar\rho` is bounded and :math:`\bar\rho(t_1 + T) < \bar\rho(t_1)` for all
:math:`t_1 \ge t_0`.  Neither direction is automatic.  Sufficiency needs the decrease
to be uniform (a ratio :math:`\bar\rho(t_1+T)/\bar\rho(t_1) \le c < 1`): a strict
decrease towards a positive limit is possible with a multiplier on the unit circle.
Necessity fails for non-normal loops: an asymptotically stable system can amplify over
one period (transient growth), and with a dominant complex pair of multipliers the ratio
oscillates around :math:`|\mu_1|` and can exceed one again and again.
:func:`trajectory_bound` therefore evaluates the condition numerically on the grid of
:math:`t_1` and reports where it holds (:class:`DecreaseCondition`) instead of assuming
it.

White noise (Figs 2--3).  :func:`white_noise_responses` simulates the open loop (u = 0)
and the closed loop (u = K x) driven by the *same* realization of continuous white noise
w of intensity W (:math:`E[w(t)w(s)^T] = W\delta(t-s)`), from x(0) = 0, exactly at the
sample times: the two loops are stacked into one system, discretized exactly
(:func:`periodic.transforms.discretize.zoh_discretize`) and its sampled noise is drawn with the
exact covariance :math:`Q_k = \int\Phi(t_{k+1},s)B_wWB_w^T\Phi(t_{k+1},s)^Tds`
(:func:`periodic.transforms.discretize.sampled_noise_covariance`), then propagated by
:func:`periodic.simulation.discrete.white_noise_response`.  The steady-state RMS values predicted
by the periodic Lyapunov equation :math:`P_{k+1} = \Phi_kP_k\Phi_k^T + Q_k` are returned
alongside the sample RMS.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from periodic import ContinuousPeriodicSystem, DiscretePeriodicSystem
from periodic.equations.discrete_lyapunov import periodic_lyapunov_forward
from periodic.transforms.discretize import sampled_noise_covariance, zoh_discretize
from periodic.errors import InvalidArgumentError
from periodic.simulation.discrete import white_noise_response
from periodic.validation import integer, positive_integer, positive_number
from periodic.linalg.transition import transition_factors

__all__ = [
    "DecreaseCondition",
    "TrajectoryBound",
    "trajectory_bound",
    "NoiseResponse",
    "white_noise_responses",
]


@dataclass(frozen=True)
class DecreaseCondition:
    r"""The condition :math:`\bar\rho(t_1 + T) < \bar\rho(t_1)` of Lemma 7 on a grid of :math:`t_1`.

    Attributes
    ----------
    t1 : ndarray
        :math:`t_1 \in [t_0, t_0 + (P-1)T]`.
    ratio : ndarray
        :math:`\bar\rho(t_1 + T)/\bar\rho(t_1)`.
    holds : ndarray of bool
        ``ratio < 1``.
    """

    t1: np.ndarray
    ratio: np.ndarray
    holds: np.ndarray

    @property
    def fraction(self) -> float:
        """Share of the grid points :math:`t_1` where the condition holds."""
        return float(np.mean(self.holds))

    @property
    def failing_intervals(self) -> list[tuple[float, float]]:
        """Maximal runs of grid points :math:`t_1` where it fails, as (first, last)."""
        bad = np.concatenate([[False], ~self.holds, [False]])
        edges = np.flatnonzero(np.diff(bad.astype(int)))
        return [(float(self.t1[a]), float(self.t1[b - 1])) for a, b in zip(edges[::2], edges[1::2])]

    @property
    def holds_from(self) -> float | None:
        r"""Smallest grid :math:`t^*` with the condition holding for all grid :math:`t_1 \ge t^*`
        (None when it fails at the end of the horizon)."""
        if not self.holds[-1]:
            return None
        bad = np.flatnonzero(~self.holds)
        return float(self.t1[0] if bad.size == 0 else self.t1[bad[-1] + 1])

    def to_dict(self) -> dict:
        return {
            "fraction_holds": self.fraction,
            "holds_for_all_t1": bool(np.all(self.holds)),
            "holds_from_t1": self.holds_from,
            "failing_t1_intervals": self.failing_intervals,
            "max_ratio": float(np.max(self.ratio)),
            "min_ratio": float(np.min(self.ratio)),
            "t1_range": [float(self.t1[0]), float(self.t1[-1])],
        }


@dataclass(frozen=True)
class TrajectoryBound:
    r"""Lemma 7 bound on a time grid and sampled trajectory norms.

    Attributes
    ----------
    t : ndarray, shape (P*N + 1,)
        Uniform grid :math:`t_0 + jT/N`.
    rho_bar : ndarray
        :math:`\bar\rho(t)`.
    norms : ndarray, shape (S, P*N + 1)
        :math:`\|x(t)\|_2` of the sampled trajectories.
    max_ratio : float
        :math:`\max \|x(t)\|/\bar\rho(t)` over samples and grid (<= 1 by the lemma).
    rho0 : float
    period : float
    decrease : DecreaseCondition
    """

    t: np.ndarray
    rho_bar: np.ndarray
    norms: np.ndarray
    max_ratio: float
    rho0: float
    period: float
    decrease: DecreaseCondition


def trajectory_bound(
    closed_loop: ContinuousPeriodicSystem,
    *,
    periods: int = 10,
    samples: int = 100,
    rho0: float = 1.0,
    steps_per_period: int = 200,
    t0: float = 0.0,
    seed: int = 0,
    rtol: float = 1e-12,
) -> TrajectoryBound:
    r"""The bound :math:`\bar\rho(t)` of Lemma 7 over ``periods`` periods, and sampled trajectories.

    Parameters
    ----------
    closed_loop : ContinuousPeriodicSystem
        Only its A(t) is used (the homogeneous closed loop :math:`\dot x = A(t)x`).
    periods : int
        P, length of the horizon in periods (>= 2, so that the decrease condition has a
        :math:`t_1` range).
    samples : int
        S, random initial conditions, uniform on the sphere :math:`\|x_0\| = \rho_0`.
    rho0 : float
        :math:`\rho_0 > 0`.
    steps_per_period : int
        N, grid points per period (the bound is exact at the grid points).
    t0 : float
        Initial time :math:`t_0`.
    seed : int
        Initial conditions are drawn by ``numpy.random.default_rng(seed)`` (reproducible).
    rtol : float
        Relative accuracy of the transition factors.

    Returns
    -------
    TrajectoryBound
    """
    if not isinstance(closed_loop, ContinuousPeriodicSystem):
        raise InvalidArgumentError("closed_loop", f"must be a ContinuousPeriodicSystem, got {type(closed_loop).__name__}")
    P = integer("periods", periods, minimum=2)
    S = positive_integer("samples", samples)
    N = positive_integer("steps_per_period", steps_per_period)
    rho0 = positive_number("rho0", rho0)
    T, n = closed_loop.period, closed_loop.n_states
    grid = t0 + T * np.arange(N + 1) / N
    factors = transition_factors(closed_loop.A, grid, rtol=rtol, breakpoints=closed_loop.breakpoints, period=T).factors
    Phi = np.empty((P * N + 1, n, n))
    Phi[0] = np.eye(n)
    for j in range(P * N):
        Phi[j + 1] = factors[j % N] @ Phi[j]
    rho_bar = rho0 * np.linalg.norm(Phi, ord=2, axis=(1, 2))
    rng = np.random.default_rng(seed)
    x0 = rng.standard_normal((S, n))
    x0 *= rho0 / np.linalg.norm(x0, axis=1, keepdims=True)
    # Keep the rounded points inside the ball ||x0|| <= rho0 of the lemma (one ulp inward).
    while np.any(outside := np.linalg.norm(x0, axis=1) > rho0):
        x0[outside] *= np.nextafter(1.0, 0.0)
    # The trajectories are propagated independently of Phi: vector recursion on a grid
    # twice as fine (its own transition factors), sampled at the bound's grid points.
    fine = transition_factors(
        closed_loop.A, t0 + T * np.arange(2 * N + 1) / (2 * N), rtol=rtol, breakpoints=closed_loop.breakpoints, period=T
    ).factors
    states = np.empty((P * N + 1, S, n))
    states[0] = x0
    x = x0.T.copy()
    for j in range(2 * P * N):
        x = fine[j % (2 * N)] @ x
        if j % 2 == 1:
            states[(j + 1) // 2] = x.T
    norms = np.linalg.norm(np.swapaxes(states, 0, 1), axis=-1)
    t = t0 + T * np.arange(P * N + 1) / N
    k = (P - 1) * N + 1
    ratio = rho_bar[N : N + k] / rho_bar[:k]
    decrease = DecreaseCondition(t[:k], ratio, ratio < 1.0)
    return TrajectoryBound(t, rho_bar, norms, float(np.max(norms / rho_bar)), float(rho0), float(T), decrease)


@dataclass(frozen=True)
class NoiseResponse:
    """Open- and closed-loop responses to one white-noise realization.

    Attributes
    ----------
    t : ndarray, shape (steps,)
        Sample times.
    open_loop, closed_loop : ndarray, shape (steps, k)
        The selected state components.
    labels : tuple of str
    intensity : float
        W = intensity * I.
    rms_open, rms_closed : ndarray, shape (k,)
        Sample RMS over the second half of the record (after the transient from x0 = 0).
    rms_open_theory, rms_closed_theory : ndarray, shape (k,)
        Steady-state RMS from the periodic Lyapunov equation of the sampled system
        (mean over the phases of the period).
    """

    t: np.ndarray
    open_loop: np.ndarray
    closed_loop: np.ndarray
    labels: tuple[str, ...]
    intensity: float
    rms_open: np.ndarray
    rms_closed: np.ndarray
    rms_open_theory: np.ndarray
    rms_closed_theory: np.ndarray

    def to_dict(self) -> dict:
        return {
            "intensity": self.intensity,
            "duration_s": float(self.t[-1] + (self.t[1] - self.t[0])),
            "outputs": list(self.labels),
            "rms_open_loop": self.rms_open.tolist(),
            "rms_closed_loop": self.rms_closed.tolist(),
            "rms_open_loop_steady_state": self.rms_open_theory.tolist(),
            "rms_closed_loop_steady_state": self.rms_closed_theory.tolist(),
        }


def white_noise_responses(
    plant: ContinuousPeriodicSystem,
    gain,
    outputs: dict[str, int],
    *,
    periods: int = 50,
    steps_per_period: int = 100,
    intensity: float = 100.0,
    seed: int = 0,
) -> NoiseResponse:
    r"""Responses of selected states to white noise on the disturbance inputs (Camino & Santos 2018, Figs 2--3).

    Parameters
    ----------
    plant : ContinuousPeriodicSystem
        Generalized plant (disturbances w first, ``ncon`` controls u last).
    gain : callable
        K(t) of ``u = K x`` (e.g. :class:`robustness.controller.StateFeedbackGain`).
    outputs : dict
        ``{label: state index}``, e.g. ``{"hub x-position [m]": 0, "blade 1 tip [m]": 2}``.
    periods, steps_per_period : int
        Record length and samples per period.
    intensity : float
        Noise intensity: :math:`W = \mathrm{intensity}\cdot I` (Camino & Santos 2018: 100).
    seed : int
        The noise is drawn by ``numpy.random.default_rng(seed)`` (reproducible).

    Returns
    -------
    NoiseResponse
    """
    if not isinstance(plant, ContinuousPeriodicSystem) or plant.ncon == 0 or plant.n_disturbances == 0:
        raise InvalidArgumentError("plant", "white-noise responses need a continuous plant with disturbances and controls")
    intensity = positive_number("intensity", intensity)
    periods = integer("periods", periods, minimum=2)
    steps_per_period = integer("steps_per_period", steps_per_period, minimum=2)
    n, T = plant.n_states, plant.period
    idx = list(outputs.values())
    if not idx or min(idx) < 0 or max(idx) >= n:
        raise InvalidArgumentError("outputs", f"state indices must lie in 0..{n - 1}, got {idx}")
    blocks = plant.blocks()
    B1, B2 = blocks["B1"], blocks["B2"]

    def A(t):
        a = plant.A(t)
        out = np.zeros(np.shape(a)[:-2] + (2 * n, 2 * n))
        out[..., :n, :n] = a
        out[..., n:, n:] = a + B2(t) @ gain(t)
        return out

    def B(t):
        b = B1(t)
        return np.concatenate([b, b], axis=-2)

    C = np.zeros((2 * len(idx), 2 * n))
    for r, i in enumerate(idx):
        C[r, i] = 1.0
        C[len(idx) + r, n + i] = 1.0
    stacked = ContinuousPeriodicSystem(A, B, C, period=T, breakpoints=plant.breakpoints)
    N = int(steps_per_period)
    disc = zoh_discretize(stacked, N)
    W = float(intensity) * np.eye(plant.n_disturbances)
    Q = sampled_noise_covariance(stacked, N, W)
    Q = 0.5 * (Q + np.swapaxes(Q, -1, -2))
    lam, V = np.linalg.eigh(Q)
    root = V * np.sqrt(np.clip(lam, 0.0, None))[:, None, :]
    noise_model = DiscretePeriodicSystem(disc.A, root, C)
    steps = int(periods) * N
    _, y, _ = white_noise_response(noise_model, steps, covariance=np.eye(2 * n), rng=seed)
    P = periodic_lyapunov_forward(disc.A, Q)
    var = np.einsum("ri,kij,rj->r", C, P, C) / N
    k = len(idx)
    tail = y[steps // 2 :]
    rms = np.sqrt(np.mean(tail**2, axis=0))
    return NoiseResponse(
        T * np.arange(steps) / N,
        y[:, :k],
        y[:, k:],
        tuple(outputs),
        float(intensity),
        rms[:k],
        rms[k:],
        np.sqrt(var[:k]),
        np.sqrt(var[k:]),
    )

r"""Exact sampled simulation of continuous periodic systems.

Inputs are held constant between samples (zero-order hold) and the state is sampled at
:math:`t_k = kT/N`; with the ZOH discretization (:mod:`periodic.transforms.discretize`) the sampled
state recursion is then exact, not an integration-error approximation.  For white noise
:math:`w` of intensity :math:`W` (:math:`E[w(t)w(s)^T] = W\delta(t-s)`), the sampled
state noise :math:`v_k = \int_{t_k}^{t_{k+1}}\Phi(t_{k+1},s)B(s)w(s)\,ds` is Gaussian with
the exact covariance :math:`Q_k` of :func:`periodic.transforms.discretize.sampled_noise_covariance`,
so :math:`x_{k+1} = \Phi_k x_k + Q_k^{1/2}\xi_k` with standard normal :math:`\xi_k`.
"""

from __future__ import annotations

import numpy as np

from periodic.transforms.discretize import sampled_noise_covariance, zoh_discretize
from periodic.errors import InvalidArgumentError
from periodic.simulation.discrete import simulate
from periodic.systems import ContinuousPeriodicSystem, DiscretePeriodicSystem

__all__ = ["white_noise_response_continuous", "forced_response_continuous"]


def _psd_root(Q: np.ndarray) -> np.ndarray:
    w, v = np.linalg.eigh(0.5 * (Q + np.swapaxes(Q, -1, -2)))
    return v * np.sqrt(np.clip(w, 0.0, None))[..., None, :]


def white_noise_response_continuous(
    system: ContinuousPeriodicSystem,
    *,
    steps: int,
    periods: int,
    intensity=None,
    rng=None,
    draws: np.ndarray | None = None,
    x0=None,
) -> tuple[np.ndarray, np.ndarray]:
    r"""State at the samples of a continuous periodic system driven by white noise.

    Parameters
    ----------
    system : ContinuousPeriodicSystem
        All inputs carry noise (pass the w-channel of a generalized plant).
    steps : int
        Samples per period N.
    periods : int
        Number of periods simulated.
    intensity : array_like, optional
        Noise intensity W (m x m), default identity.
    rng : numpy.random.Generator or int, optional
        Source of the standard normal draws (ignored when ``draws`` is given).
    draws : ndarray, shape (steps*periods, n), optional
        Standard normal draws :math:`\xi_k` to reuse (e.g. the same realization for an
        open and a closed loop).
    x0 : array_like, optional
        Initial state (default zero).

    Returns
    -------
    t : ndarray, shape (steps*periods + 1,)
    x : ndarray, shape (steps*periods + 1, n)
    """
    if not isinstance(system, ContinuousPeriodicSystem):
        raise InvalidArgumentError("system", f"must be a ContinuousPeriodicSystem, got {type(system).__name__}")
    for label, v in (("steps", steps), ("periods", periods)):
        if isinstance(v, bool) or int(v) != v or int(v) < 1:
            raise InvalidArgumentError(label, f"must be a positive integer, got {v!r}")
    steps, periods = int(steps), int(periods)
    n, total = system.n_states, int(steps) * int(periods)
    if draws is None:
        gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        draws = gen.standard_normal((total, n))
    draws = np.asarray(draws, dtype=float)
    if draws.shape != (total, n):
        raise InvalidArgumentError("draws", f"must have shape ({total}, {n}), got {draws.shape}")
    d = zoh_discretize(system, steps)
    roots = _psd_root(sampled_noise_covariance(system, steps, intensity, inputs=slice(0, system.n_inputs)))
    x, _ = simulate(DiscretePeriodicSystem(d.A, roots), draws, x0=x0)
    t = np.arange(total + 1) * system.period / steps
    return t, x


def forced_response_continuous(
    system: ContinuousPeriodicSystem, u: np.ndarray, *, steps: int, x0=None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact response to a zero-order-held input sequence ``u`` (shape (samples, m)).

    Returns ``t`` (samples + 1,), ``x`` (samples + 1, n) and ``y`` (samples, p) with
    :math:`y_k = C(t_k)x_k + D(t_k)u_k`; the first sample is at t = 0.
    """
    if not isinstance(system, ContinuousPeriodicSystem):
        raise InvalidArgumentError("system", f"must be a ContinuousPeriodicSystem, got {type(system).__name__}")
    u = np.asarray(u, dtype=float)
    if u.ndim != 2 or u.shape[1] != system.n_inputs or not np.all(np.isfinite(u)):
        raise InvalidArgumentError("u", f"must be a finite array of shape (samples, {system.n_inputs})")
    d = zoh_discretize(system, steps)
    x, y = simulate(d, u, x0=x0)
    return np.arange(u.shape[0] + 1) * system.period / steps, x, y

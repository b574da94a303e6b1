r"""Exact zero-order-hold discretization of a continuous periodic system.

With N samples per period, :math:`t_k = kT/N`, the input held constant on
:math:`[t_k, t_{k+1})` and the output sampled at :math:`t_k`:

.. math::

    x_{k+1} = \Phi(t_{k+1}, t_k)\,x_k + \Gamma_k u_k,\qquad
    \Gamma_k = \int_{t_k}^{t_{k+1}} \Phi(t_{k+1}, s) B(s)\,ds,\qquad
    y_k = C(t_k) x_k + D(t_k) u_k,

an N-periodic discrete system.  :math:`\Phi` and :math:`\Gamma` come from one transition
matrix of the augmented generator :math:`\begin{bmatrix} A & B \\ 0 & 0\end{bmatrix}`
(:mod:`periodic.linalg.transition`, Magnus-6 to a stated relative tolerance; a sampling
interval that contains a switching time of the system is integrated in pieces split
there, so the samples need not be aligned with the switching).  For a
continuous white-noise input of intensity :math:`W` the sampled state noise has the
exact covariance :math:`\int \Phi(t_{k+1},s)B W B^T\Phi(t_{k+1},s)^T ds`
(:func:`sampled_noise_covariance`; Van Loan, IEEE TAC 23, 1978).
"""

from __future__ import annotations

import numpy as np

from periodic.equations.continuous_lyapunov import gramian_increments
from periodic.errors import InvalidArgumentError
from periodic.systems import ContinuousPeriodicSystem, DiscretePeriodicSystem
from periodic.linalg.monodromy import factor_grid
from periodic.linalg.transition import transition_factors

__all__ = ["zoh_discretize", "sampled_noise_covariance"]


def _check(system, steps) -> int:
    if not isinstance(system, ContinuousPeriodicSystem):
        raise InvalidArgumentError("system", f"must be a ContinuousPeriodicSystem, got {type(system).__name__}")
    if isinstance(steps, bool) or int(steps) != steps or int(steps) < 1:
        raise InvalidArgumentError("steps", f"must be a positive integer (samples per period), got {steps!r}")
    return int(steps)


def zoh_discretize(system: ContinuousPeriodicSystem, steps: int, *, rtol: float = 1e-12) -> DiscretePeriodicSystem:
    """ZOH discretization with ``steps`` samples per period (see the module docstring).

    The generalized-plant partition (``ncon``, ``nmeas``) is kept.

    Parameters
    ----------
    system : ContinuousPeriodicSystem
    steps : int
        N, samples per period.
    rtol : float
        Relative accuracy of the transition matrices.

    Returns
    -------
    DiscretePeriodicSystem
        Period N.
    """
    N = _check(system, steps)
    n, m = system.n_states, system.n_inputs
    fa, fb = system.A, system.B

    def F(t):
        a = fa(t)
        out = np.zeros(a.shape[:-2] + (n + m, n + m))
        out[..., :n, :n] = a
        out[..., :n, n:] = fb(t)
        return out

    grid = factor_grid(system.period, N)  # the sample times; switching times split inside
    Z = transition_factors(F, grid, rtol=rtol, breakpoints=system.breakpoints, period=system.period).factors
    tk = grid[:-1]
    return DiscretePeriodicSystem(
        Z[:, :n, :n], Z[:, :n, n:], system.C(tk), system.D(tk), ncon=system.ncon, nmeas=system.nmeas
    )


def sampled_noise_covariance(
    system: ContinuousPeriodicSystem, steps: int, intensity=None, *, inputs: slice | None = None, rtol: float = 1e-12
) -> np.ndarray:
    r"""Covariances :math:`Q_k` of the sampled state noise for white-noise inputs.

    Parameters
    ----------
    system : ContinuousPeriodicSystem
    steps : int
        N, samples per period.
    intensity : array_like, optional
        Noise intensity W (m_w x m_w, symmetric PSD); default identity.
    inputs : slice, optional
        Which inputs carry the noise (default: the disturbance inputs w of a generalized
        plant, i.e. all but the last ``ncon``).

    Returns
    -------
    ndarray, shape (N, n, n)
        :math:`Q_k = \int_{t_k}^{t_{k+1}} \Phi(t_{k+1},s)B_w W B_w^T\Phi(t_{k+1},s)^T ds`.
    """
    N = _check(system, steps)
    n = system.n_states
    sl = inputs if inputs is not None else slice(0, system.n_inputs - system.ncon)
    mw = len(range(system.n_inputs)[sl])
    W = np.eye(mw) if intensity is None else np.asarray(intensity, dtype=float)
    if W.shape != (mw, mw) or not np.all(np.isfinite(W)):
        raise InvalidArgumentError("intensity", f"must be a finite ({mw}, {mw}) matrix, got shape {W.shape}")
    if not np.allclose(W, W.T) or np.min(np.linalg.eigvalsh(0.5 * (W + W.T))) < -1e-12 * max(1.0, np.abs(W).max()):
        raise InvalidArgumentError("intensity", "must be symmetric positive semidefinite")
    w, v = np.linalg.eigh(0.5 * (W + W.T))
    root = v * np.sqrt(np.clip(w, 0.0, None))
    fb = system.B
    grid = factor_grid(system.period, N)  # the sample times; switching times split inside
    zero_c = np.zeros((1, n))
    inc = gramian_increments(
        system.A, lambda t: fb(t)[..., :, sl] @ root, lambda t: np.broadcast_to(zero_c, np.shape(t) + (1, n)), grid,
        rtol=rtol, breakpoints=system.breakpoints, period=system.period,
    )
    return inc.W

r"""Time responses of discrete periodic systems.

.. math::

    x_{t+1} = A_{k_0+t}\,x_t + B_{k_0+t}\,u_t, \qquad y_t = C_{k_0+t}\,x_t + D_{k_0+t}\,u_t,
    \qquad t = 0, 1, \dots

with the matrices indexed mod N (DESIGN.md); :math:`k_0` is the phase (time index) of the
first sample.  The state recursion is evaluated exactly as written, one step at a time
and without forming products of the :math:`A_k`; the input and output maps are applied
to all samples of one phase at once.
"""

from __future__ import annotations

import numbers

import numpy as np

from periodic.errors import InvalidArgumentError
from periodic.validation import finite_array as _finite
from periodic.validation import integer as _integer
from periodic.systems import DiscretePeriodicSystem

__all__ = ["simulate", "white_noise_response"]


def _check_system(system) -> DiscretePeriodicSystem:
    if not isinstance(system, DiscretePeriodicSystem):
        raise InvalidArgumentError("system", f"must be a DiscretePeriodicSystem, got {type(system).__name__}")
    return system




def simulate(system: DiscretePeriodicSystem, u, *, x0=None, k0: int = 0) -> tuple[np.ndarray, np.ndarray]:
    r"""Response of a discrete periodic system to an input sequence.

    Parameters
    ----------
    system : DiscretePeriodicSystem
        Period N, n states, m inputs, p outputs.
    u : array_like, shape (steps, m)
        :math:`u_0, \dots, u_{steps-1}`; shape (steps,) is accepted when m = 1.
    x0 : array_like, shape (n,), optional
        Initial state :math:`x_0` (default 0).
    k0 : int
        Time index of the first sample (phase, taken mod N).

    Returns
    -------
    x : ndarray, shape (steps + 1, n)
        :math:`x_0, \dots, x_{steps}`.
    y : ndarray, shape (steps, p)
        :math:`y_0, \dots, y_{steps-1}`.

    Raises
    ------
    InvalidArgumentError
        Wrong shapes or non-finite values of ``u``/``x0``, non-integer ``k0``.

    Examples
    --------
    >>> import numpy as np
    >>> from periodic import DiscretePeriodicSystem
    >>> s = DiscretePeriodicSystem(np.array([[[0.5]], [[2.0]]]), np.ones((2, 1, 1)))
    >>> x, y = simulate(s, np.zeros((3, 1)), x0=[1.0])
    >>> x[:, 0].tolist()
    [1.0, 0.5, 1.0, 0.5]
    """
    s = _check_system(system)
    N, n, m, p = s.period, s.n_states, s.n_inputs, s.n_outputs
    u = _finite("u", u)
    if u.ndim == 1 and m == 1:
        u = u[:, None]
    if u.ndim != 2 or u.shape[1] != m:
        raise InvalidArgumentError("u", f"must have shape (steps, {m}), got {u.shape}")
    steps = u.shape[0]
    x_init = np.zeros(n) if x0 is None else _finite("x0", x0)
    if x_init.shape != (n,):
        raise InvalidArgumentError("x0", f"must have shape ({n},), got {x_init.shape}")
    k0 = _integer("k0", k0) % N

    # Sample t has phase (k0 + t) mod N; phase i owns the strided slice starting at (i - k0) mod N.
    phases = [(i, slice((i - k0) % N, steps, N)) for i in range(N)]
    Bu = np.empty((steps, n))
    for i, sl in phases:
        Bu[sl] = u[sl] @ s.B[i].T
    A = [s.A[(k0 + t) % N] for t in range(min(N, steps))]
    x = np.empty((steps + 1, n))
    x[0] = x_init
    xt = x_init
    for t in range(steps):
        xt = A[t % N] @ xt + Bu[t]
        x[t + 1] = xt
    y = np.empty((steps, p))
    for i, sl in phases:
        y[sl] = x[:-1][sl] @ s.C[i].T + u[sl] @ s.D[i].T
    return x, y


def white_noise_response(
    system: DiscretePeriodicSystem, steps: int, *, covariance, rng, x0=None, k0: int = 0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""Response to Gaussian white noise :math:`w_t \sim \mathcal N(0, W)`, i.i.d.

    In steady state the state covariance at phase k is the solution :math:`P_k` of the
    forward periodic Lyapunov equation :math:`P_{k+1} = A_kP_kA_k^T + B_kWB_k^T`
    (:func:`periodic.equations.discrete_lyapunov.periodic_lyapunov_forward`).

    Parameters
    ----------
    system : DiscretePeriodicSystem
    steps : int
        Number of samples (>= 0).
    covariance : float or array_like, shape (m, m)
        :math:`W`, symmetric positive semidefinite; a scalar means :math:`W = wI`.
    rng : numpy.random.Generator or int
        Source of the noise (an int is a seed); required, so that every run can be
        reproduced.
    x0, k0
        As in :func:`simulate`.

    Returns
    -------
    x : ndarray, shape (steps + 1, n)
    y : ndarray, shape (steps, p)
    w : ndarray, shape (steps, m)
        The noise that was applied.

    Raises
    ------
    InvalidArgumentError
        Bad ``steps``, a covariance that is not symmetric positive semidefinite or has
        the wrong shape, or an ``rng`` that is neither a Generator nor an int.
    """
    s = _check_system(system)
    m = s.n_inputs
    steps = _integer("steps", steps, minimum=0)
    W = _finite("covariance", covariance)
    if W.ndim == 0:
        if W < 0:
            raise InvalidArgumentError("covariance", f"must be nonnegative, got {float(W)}")
        W = float(W) * np.eye(m)
    if W.shape != (m, m):
        raise InvalidArgumentError("covariance", f"must be a scalar or have shape ({m}, {m}), got {W.shape}")
    if not np.allclose(W, W.T, rtol=1e-10, atol=0.0):
        raise InvalidArgumentError("covariance", "must be symmetric")
    lam, V = np.linalg.eigh(0.5 * (W + W.T))
    if lam.size and lam.min() < -1e-10 * max(lam.max(), 0.0):
        raise InvalidArgumentError("covariance", f"must be positive semidefinite (eigenvalue {lam.min():.3g})")
    if isinstance(rng, bool) or not isinstance(rng, (np.random.Generator, numbers.Integral)):
        raise InvalidArgumentError("rng", f"must be a numpy.random.Generator or an int seed, got {rng!r}")
    gen = np.random.default_rng(rng)
    factor = V * np.sqrt(np.clip(lam, 0.0, None))  # W = factor @ factor.T
    w = gen.standard_normal((steps, m)) @ factor.T
    x, y = simulate(s, w, x0=x0, k0=k0)
    return x, y, w

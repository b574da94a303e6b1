r"""Check a robust state-feedback gain on a grid of a parameter box, not only at its corners.

The robust LMI (:mod:`lmi.design.robust`) guarantees its cost at the vertex plants.  For a
physical box -- mass and damping scalings :math:`(\alpha, \beta)` of a mechanical plant --
the plants inside the box are not convex combinations of the corner plants (they depend
on the parameters through :math:`M^{-1}` and the matrix exponential), so the interior is
checked point by point: at every grid point the plant is built, sampled as the design was
(:func:`lmi.design.sampled_data.sampled_data_plant` for a continuous plant), closed with the gain,
and its Floquet spectral radius (periodic Schur, :func:`periodic.analysis.floquet.floquet`) and H2
norm (periodic Lyapunov equation, :func:`periodic.analysis.h2.h2_norm`) are computed.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

from periodic.transforms.closed_loop import state_feedback_loop
from periodic.errors import InvalidArgumentError
from periodic.analysis.floquet import floquet
from periodic.analysis.h2 import h2_norm
from periodic.systems import ContinuousPeriodicSystem, DiscretePeriodicSystem

from lmi.design.sampled_data import sampled_data_plant

__all__ = ["BoxCheck", "check_box", "check_box_gains"]


@dataclass(frozen=True)
class BoxCheck:
    """Closed-loop spectral radius and H2 norm of one gain on a parameter grid.

    Attributes
    ----------
    axes : dict
        Parameter name -> grid values (ascending).
    spectral_radius, h2 : ndarray
        Shape ``tuple(len(v) for v in axes.values())``; H2 is inf where the loop is unstable.
    """

    axes: dict
    spectral_radius: np.ndarray
    h2: np.ndarray

    @property
    def stable(self) -> bool:
        """Every grid point has a spectral radius below 1."""
        return bool(np.all(self.spectral_radius < 1.0))

    def worst(self) -> dict:
        """The grid point with the largest H2 norm (or spectral radius when one is unstable)."""
        key = self.h2 if self.stable else self.spectral_radius
        idx = np.unravel_index(int(np.argmax(key)), key.shape)
        point = {name: float(values[i]) for (name, values), i in zip(self.axes.items(), idx)}
        return {"point": point, "h2": float(self.h2[idx]), "spectral_radius": float(self.spectral_radius[idx])}

    def to_dict(self) -> dict:
        return {
            "axes": {k: [float(x) for x in v] for k, v in self.axes.items()},
            "points": int(self.h2.size),
            "stable": self.stable,
            "max_spectral_radius": float(np.max(self.spectral_radius)),
            "max_h2": float(np.max(self.h2)),
            "worst": self.worst(),
        }


def check_box(
    family: Callable[..., object],
    box: Mapping[str, tuple[float, float]],
    K: np.ndarray,
    *,
    points: int = 5,
    steps: int | None = None,
    fixed: Mapping | None = None,
) -> BoxCheck:
    r"""Spectral radius and H2 norm of ``u = K_k x`` at ``points`` per axis of the box.

    Parameters
    ----------
    family : callable
        ``family(**params)`` returns the plant (discrete, or continuous sampled with
        ``steps`` per period as in the design).
    box : mapping
        Parameter name -> (low, high).
    K : ndarray, shape (N, m, n)
        The discrete (sampled-data) gain.
    points : int
        Grid points per axis (>= 2; the corners are included).
    steps : int, optional
        Samples per period for a continuous family (default: ``K.shape[0]``; unused for
        a discrete family, whose period must be ``K.shape[0]``).
    fixed : mapping, optional
        Further keyword arguments of ``family``.

    Returns
    -------
    BoxCheck
    """
    return check_box_gains(family, box, {"K": K}, points=points, steps=steps, fixed=fixed)["K"]


def check_box_gains(
    family: Callable[..., object],
    box: Mapping[str, tuple[float, float]],
    gains: Mapping[str, np.ndarray],
    *,
    points: int = 5,
    steps: int | None = None,
    fixed: Mapping | None = None,
) -> dict[str, BoxCheck]:
    """:func:`check_box` for several gains of the same shape, each plant built once.

    Returns a dict name -> :class:`BoxCheck` in the order of ``gains``.
    """
    if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or points < 2:
        raise InvalidArgumentError("points", f"must be an integer >= 2, got {points!r}")
    if not gains:
        raise InvalidArgumentError("gains", "needs at least one gain")
    Ks = {name: np.asarray(K, dtype=float) for name, K in gains.items()}
    shapes = {K.shape for K in Ks.values()}
    if len(shapes) != 1 or any(K.ndim != 3 for K in Ks.values()):
        raise InvalidArgumentError("K", f"must have one shape (N, m, n), got {sorted(shapes)}")
    if not box:
        raise InvalidArgumentError("box", "needs at least one parameter range")
    axes = {}
    for name, bounds in box.items():
        try:
            lo, hi = (float(b) for b in bounds)
        except (TypeError, ValueError):
            raise InvalidArgumentError("box", f"{name}: need a pair of numbers (LO, HI), got {bounds!r}") from None
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise InvalidArgumentError("box", f"{name}: need finite LO < HI, got ({lo}, {hi})")
        axes[name] = np.linspace(lo, hi, int(points))
    K_shape = shapes.pop()
    steps = K_shape[0] if steps is None else steps
    shape = tuple(len(v) for v in axes.values())
    rho = {name: np.empty(shape) for name in Ks}
    h2 = {name: np.empty(shape) for name in Ks}
    for idx in itertools.product(*(range(s) for s in shape)):
        params = dict(fixed or {}, **{name: float(axes[name][i]) for name, i in zip(axes, idx)})
        plant = family(**params)
        if isinstance(plant, ContinuousPeriodicSystem):
            plant = sampled_data_plant(plant, steps)
        if not isinstance(plant, DiscretePeriodicSystem):
            raise InvalidArgumentError("family", f"must return a periodic system, got {type(plant).__name__}")
        if plant.period != K_shape[0] or (plant.ncon, plant.n_states) != K_shape[1:]:
            raise InvalidArgumentError(
                "family", f"at {params}: plant period {plant.period}, {plant.ncon} controls, {plant.n_states} states "
                f"do not fit the gain of shape {K_shape}"
            )
        for name, K in Ks.items():
            loop = state_feedback_loop(plant, K)
            rho[name][idx] = floquet(loop).spectral_radius
            h2[name][idx] = float(h2_norm(loop)) if rho[name][idx] < 1.0 else np.inf
    return {name: BoxCheck(axes, rho[name], h2[name]) for name in Ks}

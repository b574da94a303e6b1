r"""The fixed controller of a robustness study and the closed loops it makes.

A robustness sweep keeps the controller fixed -- the periodic state feedback
:math:`u = K(t)x` designed at the nominal plant (Camino & Santos 2018, Sec. 2.3: "the feedback
connection of each uncertain open-loop model with the H2 controller") -- and varies the
plant.  The gain is stored as it is saved by ``pstudio design --save``:

* continuous time: samples :math:`K_j = K(jT/M)`, j = 0..M-1, on a uniform grid of the
  period; between samples K(t) is their trigonometric interpolant
  (:class:`periodic.equations.continuous_riccati.TrigonometricInterpolant`), which converges
  geometrically for the smooth periodic gains of a periodic Riccati design;
* discrete time: the N gains :math:`K_k`.

Sign convention (DESIGN.md): ``u = K x``, closed loop :math:`A + B_2K`.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from periodic import ContinuousPeriodicSystem, DiscretePeriodicSystem
from periodic.transforms.closed_loop import state_feedback_loop
from periodic.equations.continuous_riccati import TrigonometricInterpolant
from periodic.errors import InvalidArgumentError

__all__ = ["StateFeedbackGain"]


@dataclass(frozen=True, eq=False)
class StateFeedbackGain:
    r"""A periodic state-feedback gain ``u = K x`` given by its samples.

    Attributes
    ----------
    samples : ndarray, shape (M, m, n)
        Continuous: :math:`K(jT/M)`; discrete: :math:`K_k` (M = N).
    period : float
        T (continuous) or N (discrete).
    time : {"continuous", "discrete"}
    source : str
        Where the gain comes from (design file, nominal design), for the records.
    """

    samples: np.ndarray
    period: float
    time: str
    source: str = ""
    _interp: TrigonometricInterpolant | None = field(default=None, init=False, repr=False)

    def __post_init__(self):
        K = np.array(self.samples, dtype=float, copy=True)
        if K.ndim != 3 or K.shape[0] < 1:
            raise InvalidArgumentError("K", f"must have shape (M, m, n), got {K.shape}")
        if not np.all(np.isfinite(K)):
            raise InvalidArgumentError("K", "contains NaN or inf")
        if self.time not in ("continuous", "discrete"):
            raise InvalidArgumentError("time", f"must be 'continuous' or 'discrete', got {self.time!r}")
        if not (np.isfinite(self.period) and self.period > 0):
            raise InvalidArgumentError("period", f"must be positive, got {self.period}")
        K.setflags(write=False)
        object.__setattr__(self, "samples", K)
        if self.time == "continuous":
            object.__setattr__(self, "_interp", TrigonometricInterpolant(K, float(self.period)))

    @classmethod
    def from_design(cls, design: Mapping, source: str = "") -> "StateFeedbackGain":
        """From the arrays of a design file (``studio.commands.design.load_design``) or a
        :class:`periodic.design.certificate.DesignResult` ``controller`` dict plus ``time``/``period``.

        Raises
        ------
        InvalidArgumentError
            Naming ``design``: it holds no state-feedback gain ``K`` (e.g. a dynamic controller).
        """
        if "K" not in design:
            found = ", ".join(sorted(k for k in design if isinstance(design[k], np.ndarray) and design[k].ndim == 3))
            raise InvalidArgumentError(
                "design", f"holds no state-feedback gain K (found {found or 'no gains'}); sweeps need u = K x"
            )
        return cls(np.asarray(design["K"]), float(design["period"]), str(design["time"]), source)

    @property
    def n_controls(self) -> int:
        return self.samples.shape[1]

    @property
    def n_states(self) -> int:
        return self.samples.shape[2]

    def __call__(self, t):
        """K(t) (continuous; vectorized over an array of times)."""
        if self._interp is None:
            raise InvalidArgumentError("K", "a discrete gain is indexed, not called")
        return self._interp(t)

    def fingerprint(self) -> str:
        """SHA-256 of the samples, period and time kind (identifies a sweep's controller)."""
        h = hashlib.sha256()
        h.update(np.ascontiguousarray(self.samples).tobytes())
        h.update(repr((self.samples.shape, float(self.period), self.time)).encode())
        return h.hexdigest()

    def check_plant(self, plant) -> None:
        """Raise unless the gain fits the plant (time kind, period, dimensions).

        Raises
        ------
        InvalidArgumentError
            Naming ``gain`` (this gain does not fit: time kind, shape, period) or
            ``plant`` (it has no control inputs).
        """
        if plant.time != self.time:
            raise InvalidArgumentError("gain", f"is a {self.time}-time gain, but the plant is {plant.time}-time")
        if plant.ncon == 0:
            raise InvalidArgumentError("plant", "has no control inputs (ncon = 0)")
        if (self.n_controls, self.n_states) != (plant.ncon, plant.n_states):
            raise InvalidArgumentError(
                "gain",
                f"has shape {self.n_controls} x {self.n_states}, the plant needs {plant.ncon} x {plant.n_states}",
            )
        if self.time == "continuous" and getattr(plant, "breakpoints", ()):
            # The gain is stored as uniform samples with a trigonometric interpolant, which
            # is accurate only for a smooth K(t); a switched plant's gain jumps.
            raise InvalidArgumentError(
                "plant",
                "has breakpoints (switching coefficients): a gain stored as uniform samples cannot represent its "
                "discontinuous K(t); design and sweep the sampled-data plant instead",
            )
        same = abs(float(plant.period) - float(self.period)) <= 1e-12 * max(1.0, float(self.period))
        if not same:
            raise InvalidArgumentError("gain", f"period {self.period} differs from the plant's {plant.period}")

    def closed_loop(self, plant):
        """The w -> z closed loop (A + B2 K, B1, C1 + D12 K, D11) of ``plant`` with this gain.

        Returns a :class:`ContinuousPeriodicSystem` or :class:`DiscretePeriodicSystem`.
        """
        self.check_plant(plant)
        if isinstance(plant, DiscretePeriodicSystem):
            return state_feedback_loop(plant, self.samples)
        if not isinstance(plant, ContinuousPeriodicSystem):
            raise InvalidArgumentError("plant", f"must be a periodic system, got {type(plant).__name__}")
        return state_feedback_loop(plant, self)

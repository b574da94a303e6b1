r"""Parameter grids of a robustness sweep: axes, tensor grids and their chunks.

A sweep evaluates the closed loop at every point of a tensor grid
:math:`\{(p_1, \dots, p_d)\} = P_1 \times \dots \times P_d`; the first axis is the
outermost (C order), as in the ``pstudio sweep`` JSON contract (DESIGN.md).  An axis is
written on the command line as ``NAME=LO:HI:COUNT`` (``COUNT`` points evenly spaced
from ``LO`` to ``HI``, both included) or ``NAME=log:LO:HI:COUNT`` (geometric spacing,
``0 < LO``), e.g. the mass/damping box of Camino & Santos 2018, Sec. 4:
``alpha=0.001:70:15 beta=0:15:11``.

Points are numbered in C order and cut into consecutive chunks of ``chunk_size``
points; a chunk is the unit of work that is computed, written to disk and skipped on
resume (:mod:`robustness.store`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from periodic.errors import InvalidArgumentError

__all__ = ["GridAxis", "TensorGrid", "parse_axis"]


@dataclass(frozen=True)
class GridAxis:
    """One parameter axis.

    Attributes
    ----------
    name : str
        The plant parameter (a keyword of the plant function).
    values : tuple of float
        The grid values, in order.
    spacing : {"linear", "log", "explicit"}
        How the values were generated (kept for the dataset attributes).
    """

    name: str
    values: tuple[float, ...]
    spacing: str = "explicit"

    def __post_init__(self):
        if not self.name.isidentifier():
            raise InvalidArgumentError("name", f"{self.name!r} is not a valid parameter name")
        if len(self.values) < 1:
            raise InvalidArgumentError("values", f"axis {self.name!r} has no values")
        if not all(math.isfinite(v) for v in self.values):
            raise InvalidArgumentError("values", f"axis {self.name!r} has non-finite values")

    @property
    def array(self) -> np.ndarray:
        """The values as a float array."""
        return np.asarray(self.values, dtype=float)

    def __len__(self) -> int:
        return len(self.values)


def _number(text: str, what: str, spec: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InvalidArgumentError("spec", f"{spec!r}: {what} {text!r} is not a number") from None
    if not math.isfinite(value):
        raise InvalidArgumentError("spec", f"{spec!r}: {what} must be finite")
    return value


def parse_axis(spec: str) -> GridAxis:
    """Parse ``NAME=LO:HI:COUNT`` or ``NAME=log:LO:HI:COUNT`` into a :class:`GridAxis`.

    Parameters
    ----------
    spec : str
        The axis: ``COUNT`` values from ``LO`` to ``HI`` (both included), evenly spaced,
        or geometrically spaced after ``log:``.

    Returns
    -------
    GridAxis

    Raises
    ------
    InvalidArgumentError
        Naming ``spec``: malformed text, a non-integer or non-positive count, ``LO > HI``, ``LO == HI``
        with more than one point, or a log axis with ``LO <= 0``.

    Examples
    --------
    >>> parse_axis("beta=0:15:4").values
    (0.0, 5.0, 10.0, 15.0)
    >>> parse_axis("alpha=log:0.01:1:3").values
    (0.01, 0.1, 1.0)
    """
    if "=" not in spec:
        raise InvalidArgumentError("spec", f"expected NAME=LO:HI:COUNT or NAME=log:LO:HI:COUNT, got {spec!r}")
    name, _, body = spec.partition("=")
    name = name.strip()
    if not name.isidentifier():
        raise InvalidArgumentError("spec", f"{spec!r}: {name!r} is not a valid parameter name")
    parts = [p.strip() for p in body.split(":")]
    spacing = "linear"
    if parts and parts[0].lower() == "log":
        spacing, parts = "log", parts[1:]
    if len(parts) != 3:
        raise InvalidArgumentError("spec", f"expected NAME=LO:HI:COUNT or NAME=log:LO:HI:COUNT, got {spec!r}")
    lo = _number(parts[0], "LO", spec)
    hi = _number(parts[1], "HI", spec)
    try:
        count = int(parts[2])
    except ValueError:
        raise InvalidArgumentError("spec", f"{spec!r}: COUNT {parts[2]!r} is not an integer") from None
    if count < 1:
        raise InvalidArgumentError("spec", f"{spec!r}: COUNT must be at least 1, got {count}")
    if lo > hi:
        raise InvalidArgumentError("spec", f"{spec!r}: LO must not exceed HI")
    if lo == hi and count > 1:
        raise InvalidArgumentError("spec", f"{spec!r}: LO == HI gives one point, not {count}")
    if spacing == "log":
        if lo <= 0:
            raise InvalidArgumentError("spec", f"{spec!r}: a log axis needs LO > 0")
        values = np.geomspace(lo, hi, count)
    else:
        values = np.linspace(lo, hi, count)
    if count > 1:  # exact end points, not LO*(HI/LO)**1 rounded
        values[0], values[-1] = lo, hi
    return GridAxis(name, tuple(float(v) for v in values), spacing)


@dataclass(frozen=True)
class TensorGrid:
    """The tensor product of axes; point i is the C-order (first axis outermost) index.

    Attributes
    ----------
    axes : tuple of GridAxis
        Distinct names.
    """

    axes: tuple[GridAxis, ...]

    def __post_init__(self):
        if not self.axes:
            raise InvalidArgumentError("axes", "at least one axis is required")
        names = [a.name for a in self.axes]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise InvalidArgumentError("axes", f"parameter {dup[0]!r} is given more than once")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.axes)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(a) for a in self.axes)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape))

    def points(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        """Parameter values of points ``start .. stop-1``, shape (count, d)."""
        stop = self.size if stop is None else min(stop, self.size)
        idx = np.unravel_index(np.arange(start, stop), self.shape)
        return np.stack([a.array[i] for a, i in zip(self.axes, idx)], axis=-1)

    @property
    def dims(self) -> tuple[str, ...]:
        """Dataset dimensions: one per axis."""
        return self.names

    def coords(self) -> dict:
        """Dataset coordinates: each axis indexes its own dimension."""
        return {a.name: (a.name, a.array, {"spacing": a.spacing}) for a in self.axes}

    def to_dict(self) -> dict[str, list[float]]:
        """``{name: [values...]}`` (the ``grid`` key of ``pstudio sweep --json``)."""
        return {a.name: list(a.values) for a in self.axes}

    def describe(self) -> dict:
        """JSON-ready identity of the grid (for the sweep manifest and fingerprint)."""
        return {"kind": "tensor", "axes": [{"name": a.name, "spacing": a.spacing, "values": list(a.values)} for a in self.axes]}

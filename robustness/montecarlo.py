r"""Monte-Carlo robustness: random plant parameters, fraction stable, H2 quantiles.

The fixed controller of the nominal design is connected to plants whose parameters are
drawn independently from stated distributions (written ``NAME=KIND:A:B``):

============  ==============================================  ====================
KIND          distribution of the parameter                   A, B
============  ==============================================  ====================
``uniform``   :math:`\mathcal U(A, B)`                        bounds, A < B
``loguniform``:math:`\exp\mathcal U(\log A, \log B)`          bounds, 0 < A < B
``normal``    :math:`\mathcal N(A, B^2)`                      mean, std > 0
``lognormal`` :math:`\exp\mathcal N(\log A, B^2)` (median A)  median > 0, std of log
============  ==============================================  ====================

e.g. ``alpha=lognormal:1:0.3 beta=uniform:0.5:2`` for the rotor blade's mass and
damping scalings (Camino & Santos 2018, Sec. 2.3).  For every sample the closed-loop spectral radius
:math:`\gamma` and, by default, the closed-loop H2 norm (mean convention, Camino & Santos 2018
Lemma 5, via :func:`periodic.analysis.h2.h2_norm`; ``inf`` for an unstable loop) are computed by
the sweep machinery (:func:`robustness.sweep.run_sweep`: chunks on disk, resumable,
local processes or Dask).  The summary gives the fraction of stable samples (with a
95 % Wilson score interval) and empirical quantiles of the H2 norm over *all* samples,
unstable ones counting as :math:`+\infty` -- so a quantile is finite only if that share
of the samples is stable.  H2 norms cost one periodic Lyapunov solve per sample, so the
default sample count is small.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from periodic.errors import InvalidArgumentError

from robustness.sweep import SweepSpec, run_sweep

__all__ = ["Distribution", "parse_distribution", "SampleSet", "MonteCarloResult", "monte_carlo"]

_KINDS = ("uniform", "loguniform", "normal", "lognormal")


@dataclass(frozen=True)
class Distribution:
    """The distribution of one parameter (see the module docstring for the kinds)."""

    name: str
    kind: str
    a: float
    b: float

    def __post_init__(self):
        if self.kind not in _KINDS:
            raise InvalidArgumentError("kind", f"unknown distribution {self.kind!r} (one of {', '.join(_KINDS)})")
        if not (math.isfinite(self.a) and math.isfinite(self.b)):
            raise InvalidArgumentError("a", f"{self.name}: the distribution parameters A and B must be finite")
        if self.kind in ("uniform", "loguniform") and not self.a < self.b:
            raise InvalidArgumentError("b", f"{self.name}: {self.kind} needs A < B")
        if self.kind in ("loguniform", "lognormal") and self.a <= 0:
            raise InvalidArgumentError("a", f"{self.name}: {self.kind} needs A > 0")
        if self.kind in ("normal", "lognormal") and self.b <= 0:
            raise InvalidArgumentError("b", f"{self.name}: {self.kind} needs a positive spread B")

    def sample(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """``size`` independent draws."""
        if self.kind == "uniform":
            return rng.uniform(self.a, self.b, size)
        if self.kind == "loguniform":
            return np.exp(rng.uniform(np.log(self.a), np.log(self.b), size))
        if self.kind == "normal":
            return rng.normal(self.a, self.b, size)
        return np.exp(rng.normal(np.log(self.a), self.b, size))

    def __str__(self) -> str:
        return f"{self.name}={self.kind}:{self.a:g}:{self.b:g}"


def parse_distribution(spec: str) -> Distribution:
    """Parse ``NAME=KIND:A:B`` (e.g. ``alpha=lognormal:1:0.3``); errors name ``spec``."""
    name, sep, body = spec.partition("=")
    parts = body.split(":")
    if not sep or len(parts) != 3 or not name.strip().isidentifier():
        raise InvalidArgumentError("spec", f"expected NAME=KIND:A:B, got {spec!r}")
    try:
        a, b = float(parts[1]), float(parts[2])
    except ValueError:
        raise InvalidArgumentError("spec", f"{spec!r}: A and B must be numbers") from None
    return Distribution(name.strip(), parts[0].strip().lower(), a, b)


@dataclass(frozen=True, eq=False)
class SampleSet:
    """Random parameter points: the point set of a Monte-Carlo run (dimension ``sample``).

    Attributes
    ----------
    distributions : tuple of Distribution
    count : int
    seed : int
        The draws come from ``numpy.random.default_rng(seed)`` (reproducible).
    """

    distributions: tuple[Distribution, ...]
    count: int
    seed: int = 0

    def __post_init__(self):
        if not self.distributions:
            raise InvalidArgumentError("distributions", "at least one perturbed parameter is required")
        names = [d.name for d in self.distributions]
        if len(set(names)) != len(names):
            raise InvalidArgumentError("distributions", "a parameter is perturbed twice")
        if isinstance(self.count, bool) or int(self.count) != self.count or self.count < 1:
            raise InvalidArgumentError("count", f"must be a positive integer, got {self.count!r}")
        rng = np.random.default_rng(self.seed)
        values = np.stack([d.sample(rng, int(self.count)) for d in self.distributions], axis=-1)
        values.setflags(write=False)
        object.__setattr__(self, "_values", values)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(d.name for d in self.distributions)

    @property
    def size(self) -> int:
        return int(self.count)

    @property
    def shape(self) -> tuple[int, ...]:
        return (int(self.count),)

    @property
    def dims(self) -> tuple[str, ...]:
        return ("sample",)

    @property
    def values(self) -> np.ndarray:
        """The drawn parameters, shape (count, d)."""
        return self._values

    def points(self, start: int = 0, stop: int | None = None) -> np.ndarray:
        return self._values[start:stop]

    def coords(self) -> dict:
        coords = {"sample": ("sample", np.arange(self.size))}
        for j, d in enumerate(self.distributions):
            coords[d.name] = ("sample", self._values[:, j], {"distribution": str(d)})
        return coords

    def describe(self) -> dict:
        return {"kind": "monte-carlo", "distributions": [str(d) for d in self.distributions], "count": self.size, "seed": self.seed}


@dataclass(frozen=True)
class MonteCarloResult:
    """Summary of a Monte-Carlo run.

    Attributes
    ----------
    dataset : xarray.Dataset
        Per-sample results (dimension ``sample``; see :func:`robustness.sweep.assemble_dataset`).
    fraction_stable : float
    stable_interval : tuple of float
        95 % Wilson score interval of the stable fraction.
    h2_quantiles : dict
        ``{q: value}`` empirical quantiles of the H2 norm (unstable samples = inf), or
        empty when H2 was not computed.
    """

    dataset: object
    fraction_stable: float
    stable_interval: tuple[float, float]
    h2_quantiles: dict[float, float]

    def to_dict(self) -> dict:
        return {
            "samples": int(self.dataset.sizes["sample"]),
            "fraction_stable": self.fraction_stable,
            "fraction_stable_95ci": list(self.stable_interval),
            "h2_quantiles": {str(q): v for q, v in self.h2_quantiles.items()},
        }


def _wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion k/n."""
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def monte_carlo(
    spec: SweepSpec,
    samples: SampleSet,
    out_dir,
    *,
    quantiles=(0.05, 0.5, 0.95),
    **run_options,
) -> MonteCarloResult:
    """Run the Monte-Carlo study ``samples`` of ``spec`` (see the module docstring).

    Parameters
    ----------
    spec : SweepSpec
        ``names`` must be the perturbed parameters; ``spec.h2`` selects the H2 norms.
    samples : SampleSet
    out_dir : path
        Chunk files and ``montecarlo.nc``.
    quantiles : sequence of float
        H2 quantiles to report.
    **run_options
        ``chunk_size``, ``workers``, ``dask``, ``resume``, ``progress`` of
        :func:`robustness.sweep.run_sweep`.
    """
    run_options.setdefault("chunk_size", 4)
    result = run_sweep(spec, samples, out_dir, dataset_name="montecarlo.nc", **run_options)
    ds = result.dataset
    stable = ds["stable"].values
    k, n = int(stable.sum()), stable.size
    h2q = {}
    if "h2_norm" in ds:
        h2 = np.where(stable, ds["h2_norm"].values, np.inf)
        h2q = {float(q): float(np.quantile(h2, q, method="inverted_cdf")) for q in quantiles}
    return MonteCarloResult(ds, k / n, _wilson(k, n), h2q)

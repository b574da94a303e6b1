r"""Robustness sweeps: Floquet multipliers over a set of plant parameters.

Camino & Santos 2018, Sec. 2.3 and Figs 5--7: the controller :math:`u = K(t)x` designed at the
nominal plant is connected to every plant of a parameter set, and the closed-loop
stability margin :math:`\gamma = \max_i|\mu_i|` (spectral radius of the closed-loop
monodromy; stable iff :math:`\gamma < 1`) is computed at every point, with the
multipliers :math:`\mu_i` and, optionally, the closed-loop H2 norm (mean convention,
Camino & Santos 2018, Lemma 5; ``inf`` for an unstable loop).  Without a controller
(``gain=None``) the sweep is of the plant's own multipliers (u = 0): e.g. the
Ince--Strutt stability chart of the Mathieu equation (McLachlan 1947), whose undamped
stable region is *marginal* (:math:`\gamma = 1`), so every point is also classified
as asymptotically stable, marginal or unstable (:func:`classify_stability`).

Two evaluation paths, chosen by the caller through :class:`SweepSpec`:

* ``mechanical`` -- the plant is a mechanical model whose parameters ``alpha`` and
  ``beta`` scale mass and damping exactly (:math:`M \to \alpha M`, :math:`D \to \beta D`);
  all points of a chunk are integrated together (:mod:`robustness.mechanical`: node
  tables computed once, batched Magnus-6 with per-point step doubling, batched pencil
  reduction, QZ per point);
* ``per-point`` -- any plant function ``module:function``: the plant is built at each
  point and analysed with :func:`periodic.analysis.floquet.floquet` (Magnus-6 factors to the
  sweep's ``rtol``, periodic Schur).

Either way the points are cut into chunks that are computed by an executor
(:mod:`robustness.executors`), written to disk as they finish and skipped on resume
(:mod:`robustness.store`); the result is an ``xarray.Dataset`` labelled by the parameter
values.  The chunk results depend only on the points of the chunk, so an interrupted
and resumed run gives exactly the dataset of an uninterrupted one.
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from periodic.errors import InvalidArgumentError
from periodic.analysis.floquet import UNIT_CIRCLE_TOL, floquet
from periodic.analysis.h2 import h2_norm, h2_undefined_reason
from plants.loader import resolve

from robustness.controller import StateFeedbackGain
from robustness.executors import make_executor
from robustness.mechanical import ScaledMechanicalLoop
from robustness.store import ChunkStore

__all__ = [
    "SweepSpec", "SweepResult", "STABILITY_CLASSES", "check_accuracy", "classify_stability",
    "evaluate_chunk", "run_sweep", "assemble_dataset",
]

#: The parameters of the exact mass/damping scaling (Camino & Santos 2018, Sec. 2.3).
SCALING_PARAMETERS = ("alpha", "beta")

#: Codes of the dataset variable ``stability`` (its ``flag_values``/``flag_meanings``).
STABILITY_CLASSES = ("asymptotic", "marginal", "unstable")


def check_accuracy(rtol: float, atol: float = 0.0) -> tuple[float, float]:
    """Validate the accuracy target of a sweep (see :class:`SweepSpec`); return it as floats.

    Raises
    ------
    InvalidArgumentError
        Naming ``rtol`` (not in (0, 1e-2)) or ``atol`` (negative or not finite).
    """
    try:
        r, a = float(rtol), float(atol)
    except (TypeError, ValueError):
        raise InvalidArgumentError("rtol", f"rtol and atol must be numbers, got {rtol!r}, {atol!r}") from None
    if not (np.isfinite(r) and 0 < r < 1e-2):
        raise InvalidArgumentError("rtol", f"must lie in (0, 1e-2), got {rtol}")
    if not (np.isfinite(a) and a >= 0):
        raise InvalidArgumentError("atol", f"must be a nonnegative number, got {atol}")
    return r, a


def classify_stability(spectral_radius, tolerance: float) -> np.ndarray:
    r"""Stability class codes (indices into :data:`STABILITY_CLASSES`) from :math:`\gamma`.

    ``asymptotic`` when :math:`\gamma < 1 - \tau`, ``marginal`` when
    :math:`|\gamma - 1| \le \tau` (multipliers on the unit circle to the accuracy of the
    computation: bounded solutions, the stable region of an undamped Mathieu or Hill
    equation), ``unstable`` when :math:`\gamma > 1 + \tau` (growing solutions).  A
    non-semisimple multiplier on the unit circle (linear growth, at the edges of a
    Mathieu instability tongue) cannot be told from a semisimple one by :math:`\gamma`
    alone and is classified marginal.

    Parameters
    ----------
    spectral_radius : array_like
        :math:`\gamma` at each point.
    tolerance : float
        :math:`\tau \ge 0`, the accuracy of :math:`\gamma`.
    """
    gamma = np.asarray(spectral_radius, dtype=float)
    codes = np.full(gamma.shape, 1, dtype=np.int8)
    codes[gamma < 1.0 - tolerance] = 0
    codes[~(gamma <= 1.0 + tolerance)] = 2  # includes NaN / inf
    return codes


@dataclass(frozen=True, eq=False)
class SweepSpec:
    """What to evaluate at each point (plain, picklable data; workers rebuild the rest).

    Attributes
    ----------
    plant : str
        ``"package.module:function"`` returning the plant for keyword parameters (text,
        so that the spec pickles for worker processes and Dask; resolved there by
        :func:`plants.loader.resolve`).
    names : tuple of str
        The swept parameters (columns of a point array).
    gain : StateFeedbackGain or None
        The fixed controller ``u = K x``; ``None`` sweeps the open-loop plant (u = 0).
    fixed : tuple of (str, value)
        Parameters held fixed (passed to the plant function at every point).
    mechanical : str or None
        ``"package.module:function"`` returning a :class:`periodic.systems.MechanicalSystem`
        whose ``to_state_space(alpha, beta)`` is the plant: selects the batched path.
        Then ``names`` must be among ``alpha``, ``beta``; fixed ``alpha``/``beta`` are
        the scalings held fixed, the other fixed parameters go to this function.
    rtol, atol : float
        Accuracy target.  Mechanical path: error of gamma below ``atol + rtol * gamma``
        (step doubling, :mod:`robustness.mechanical`; defaults 1e-10 and 0); per-point
        path: relative accuracy ``rtol`` of the transition factors
        (:func:`periodic.analysis.floquet.floquet`).
    h2 : bool
        Also compute the H2 norm of the loop (closed, or the plant's w -> z channel in an
        open-loop sweep) at every point (slow: one periodic Lyapunov solve per point).
    label : str
        How the plant was named by the user (for the records only).

    Raises
    ------
    InvalidArgumentError
        Naming ``fixed`` (a parameter both swept and fixed), ``names`` (not a scaling
        on the mechanical path) or ``rtol``/``atol`` (:func:`check_accuracy`).
    """

    plant: str
    names: tuple[str, ...]
    gain: StateFeedbackGain | None
    fixed: tuple[tuple[str, object], ...] = ()
    mechanical: str | None = None
    rtol: float = 1e-10
    atol: float = 0.0
    h2: bool = False
    label: str = ""

    def __post_init__(self):
        object.__setattr__(self, "names", tuple(self.names))
        object.__setattr__(self, "fixed", tuple(sorted(dict(self.fixed).items())))
        clash = sorted(set(self.names) & set(dict(self.fixed)))
        if clash:
            raise InvalidArgumentError("fixed", f"{clash[0]!r} is both swept and held fixed")
        if self.mechanical is not None:
            extra = sorted(set(self.names) - set(SCALING_PARAMETERS))
            if extra:
                raise InvalidArgumentError("names", f"the scaled-mechanical path sweeps alpha/beta only, not {extra[0]!r}")
        check_accuracy(self.rtol, self.atol)

    @property
    def path(self) -> str:
        return "mechanical" if self.mechanical is not None else "per-point"

    @property
    def open_loop(self) -> bool:
        """No controller: the plant's own multipliers (u = 0)."""
        return self.gain is None

    @property
    def stability_tolerance(self) -> float:
        r"""Half-width :math:`\tau` of the marginal band :math:`|\gamma - 1| \le \tau`
        (:func:`classify_stability`): the unit-circle tolerance of
        :attr:`periodic.analysis.floquet.FloquetResult.stability`
        (:data:`periodic.analysis.floquet.UNIT_CIRCLE_TOL`), or ten times the accuracy
        target of :math:`\gamma` (``rtol + atol``) when that is larger."""
        return max(UNIT_CIRCLE_TOL, 10.0 * (self.rtol + self.atol))

    def identity(self) -> dict:
        """What determines the results (JSON-ready): the fingerprint of a run hashes this."""
        desc = self.describe()
        for cosmetic in ("plant_label", "controller", "loop"):  # "loop" follows from controller_sha256
            desc.pop(cosmetic)
        return desc

    def describe(self) -> dict:
        """JSON-ready description (manifest and dataset attributes): :meth:`identity` plus labels."""
        method = (
            "closed-loop generator E + G(t)/alpha + beta H(t)/alpha from node tables; batched Magnus-6 "
            "with per-point step doubling on gamma; batched orthogonal pencil reduction + QZ per point"
            if self.mechanical is not None
            else "plant built per point; periodic.analysis.floquet.floquet (Magnus-6 factors, periodic Schur)"
        )
        return {
            "plant": self.plant,
            "plant_label": self.label or self.plant,
            "path": self.path,
            "loop": "open" if self.open_loop else "closed",
            "mechanical_model": self.mechanical,
            "names": list(self.names),
            "fixed": {k: v for k, v in self.fixed},
            "controller": "none (open loop, u = 0)" if self.open_loop else self.gain.source,
            "controller_sha256": None if self.open_loop else self.gain.fingerprint(),
            "rtol": self.rtol,
            "atol": self.atol,
            "h2": self.h2,
            "method": method,
        }

    def key(self) -> str:
        """A hash of everything that determines a point's result."""
        return hashlib.sha256(json.dumps(self.identity(), sort_keys=True, default=str).encode()).hexdigest()


class _MechanicalEvaluator:
    """Batched path: all points of a chunk through one :class:`ScaledMechanicalLoop`."""

    def __init__(self, spec: SweepSpec):
        fixed = dict(spec.fixed)
        self.nominal = {p: float(fixed.pop(p, 1.0)) for p in SCALING_PARAMETERS}
        self.model = resolve(spec.mechanical)(**fixed)
        self.loop = ScaledMechanicalLoop(self.model, spec.gain, rtol=spec.rtol, atol=spec.atol)
        self.spec = spec

    def __call__(self, points: np.ndarray) -> dict[str, np.ndarray]:
        cols = {p: np.full(points.shape[0], v) for p, v in self.nominal.items()}
        for j, name in enumerate(self.spec.names):
            cols[name] = points[:, j]
        res = self.loop.spectra(cols["alpha"], cols["beta"])
        out = {
            "log_multipliers": res.log_multipliers,
            "spectral_radius": res.spectral_radius,
            "steps": res.steps,
            "error_estimate": res.error_estimate,
            "converged": res.converged,
        }
        if self.spec.h2:
            out["h2_norm"] = np.array(
                [
                    _h2(_loop(self.spec.gain, self.model.to_state_space(alpha=a, beta=b)), g, self.spec.stability_tolerance)
                    for a, b, g in zip(cols["alpha"], cols["beta"], res.spectral_radius)
                ]
            )
        return out


def _loop(gain, plant):
    """The loop a sweep analyses: the closed loop with ``gain``, or the plant's w -> z
    channel (all of it for a plant without controls) in an open-loop sweep."""
    if gain is not None:
        return gain.closed_loop(plant)
    return plant.performance_channel() if plant.ncon else plant


class _PerPointEvaluator:
    """Generic path: build the plant at each point, Floquet analysis of the (closed) loop."""

    def __init__(self, spec: SweepSpec):
        self.factory = resolve(spec.plant)
        self.spec = spec

    def __call__(self, points: np.ndarray) -> dict[str, np.ndarray]:
        n = None if self.spec.open_loop else self.spec.gain.n_states
        P = points.shape[0]
        out = {
            "spectral_radius": np.empty(P),
            "steps": np.zeros(P, dtype=np.int64),
            "error_estimate": np.zeros(P),
            "converged": np.ones(P, dtype=bool),
        }
        logs = []
        h2 = np.empty(P)
        fixed = dict(self.spec.fixed)
        for i, point in enumerate(points):
            params = {**fixed, **{name: float(v) for name, v in zip(self.spec.names, point)}}
            try:
                plant = self.factory(**params)
            except (TypeError, ValueError) as exc:
                raise InvalidArgumentError("points", f"{self.spec.plant} at {params}: {exc}") from None
            loop = _loop(self.spec.gain, plant)
            fl = floquet(loop, rtol=self.spec.rtol)
            if n is None:
                n = fl.log_multipliers.size
            elif fl.log_multipliers.size != n:
                raise InvalidArgumentError(
                    "points", f"{self.spec.plant} at {params} has {fl.log_multipliers.size} states, not {n} as elsewhere"
                )
            logs.append(fl.log_multipliers)
            out["spectral_radius"][i] = fl.spectral_radius
            if fl.time == "continuous":
                out["steps"][i] = fl.factors * fl.details["steps_per_interval"]
                out["error_estimate"][i] = fl.details["factor_error_estimate"]
            if self.spec.h2:
                h2[i] = _h2(loop, fl.spectral_radius, self.spec.stability_tolerance, fl)
        out["log_multipliers"] = np.array(logs, dtype=complex).reshape(P, n or 0)
        if self.spec.h2:
            out["h2_norm"] = h2
        return out


def _h2(loop, gamma: float, tolerance: float, fl=None) -> float:
    """H2 norm of the loop; inf where it is undefined: not asymptotically stable
    (:math:`\\gamma \\ge 1 -` ``tolerance``, the periodic gramian does not exist) or, from the
    point's Floquet result ``fl``, any reason of :func:`periodic.analysis.h2.h2_undefined_reason`."""
    if not gamma < 1.0 - tolerance:
        return float("inf")
    if fl is not None and h2_undefined_reason(loop, fl) is not None:
        return float("inf")
    return float(h2_norm(loop))


_EVALUATORS: dict[str, object] = {}


class _WorkerArgumentError(Exception):
    """An :class:`InvalidArgumentError` raised in a worker, in a form that pickles.

    (``InvalidArgumentError(argument, message)`` does not survive the round trip through
    pickle, which rebuilds exceptions from their single formatted message.)
    """

    def __init__(self, argument: str, message: str):
        super().__init__(argument, message)

    def original(self) -> InvalidArgumentError:
        return InvalidArgumentError(*self.args)


def evaluate_chunk(spec: SweepSpec, points: np.ndarray) -> dict[str, np.ndarray]:
    """Results at ``points`` (shape (P, d)): the task a worker runs for one chunk.

    Returns plain arrays: ``log_modulus`` and ``angle`` (P, n) of the multipliers
    (:math:`\\mu = e^{\\mathrm{log\\_modulus} + i\\,\\mathrm{angle}}`, sorted by decreasing
    modulus), ``spectral_radius`` (P,), ``steps`` (Magnus steps per period), ``error_estimate``,
    ``converged`` and, with ``spec.h2``, ``h2_norm``.  The evaluator (node tables, plant
    function) is built once per process and reused for later chunks.

    BLAS runs single-threaded here: the executors parallelize over chunks, and the
    rounding of multithreaded BLAS calls (e.g. the trigonometric interpolation of K(t))
    depends on the thread count, which differs between this process, spawned workers
    and Dask workers -- with one thread everywhere, a chunk gives bit-identical results
    wherever it runs, so a run resumed on another executor reproduces the original.
    """
    from threadpoolctl import threadpool_limits

    key = spec.key()
    try:
        with threadpool_limits(limits=1, user_api="blas"):
            if key not in _EVALUATORS:
                _EVALUATORS.clear()
                _EVALUATORS[key] = _MechanicalEvaluator(spec) if spec.mechanical is not None else _PerPointEvaluator(spec)
            res = _EVALUATORS[key](np.asarray(points, dtype=float))
    except InvalidArgumentError as exc:
        raise _WorkerArgumentError(exc.argument, str(exc)[len(exc.argument) + 2 :]) from None
    logs = res.pop("log_multipliers")
    return {"log_modulus": logs.real.copy(), "angle": logs.imag.copy(), **res}


@dataclass(frozen=True)
class SweepResult:
    """A finished sweep.

    Attributes
    ----------
    dataset : xarray.Dataset
        Labelled results (see :func:`assemble_dataset`).
    path : Path
        The netCDF file.
    computed : list of int
        Chunks computed by this run (the others were found on disk).
    reused : list of int
        Chunks taken from an earlier, interrupted run.
    executor : str
        Where the chunks ran.
    elapsed_s : float
    """

    dataset: object
    path: Path
    computed: list[int]
    reused: list[int]
    executor: str
    elapsed_s: float


def run_sweep(
    spec: SweepSpec,
    points,
    out_dir,
    *,
    chunk_size: int = 16,
    workers: int | None = None,
    dask: str | None = None,
    resume: bool = False,
    progress: bool = True,
    dataset_name: str = "sweep.nc",
) -> SweepResult:
    """Evaluate ``spec`` at every point of ``points`` in chunks; write and return the dataset.

    Parameters
    ----------
    spec : SweepSpec
    points : robustness.grid.TensorGrid or robustness.montecarlo.SampleSet
        The parameter points (``names`` must equal ``spec.names``).
    out_dir : path
        Output folder (manifest, chunk files, dataset).
    chunk_size : int
        Points per chunk (default 16): the unit of work, of writing and of resuming; small
        chunks spread the costly stiff points over the workers.
    workers : int, optional
        Local worker processes (default: the CPUs available; 1 = in this process), or
        Dask LocalCluster workers with ``dask="local"``.
    dask : str, optional
        ``"local"`` or a scheduler address.
    resume : bool
        Continue the run found in ``out_dir`` (same fingerprint), computing only the
        missing chunks.
    progress : bool
        tqdm progress bar on stderr.
    dataset_name : str
        File name of the netCDF dataset in ``out_dir``.

    Returns
    -------
    SweepResult

    Notes
    -----
    Local worker processes are *spawned*: in a script, call this under
    ``if __name__ == "__main__":`` (the workers import the main module).
    """
    from tqdm import tqdm

    if tuple(points.names) != spec.names:
        raise InvalidArgumentError("points", f"are over {points.names}, the spec sweeps {spec.names}")
    chunk_size = int(chunk_size)
    if chunk_size < 1:
        raise InvalidArgumentError("chunk_size", f"must be at least 1, got {chunk_size}")
    n_chunks = -(-points.size // chunk_size)
    identity = {"spec": spec.identity(), "points": points.describe(), "chunk_size": chunk_size}
    fingerprint = hashlib.sha256(json.dumps(identity, sort_keys=True, default=str).encode()).hexdigest()
    manifest = {
        **identity, "description": spec.describe(), "fingerprint": fingerprint, "n_points": points.size, "n_chunks": n_chunks,
    }
    store = ChunkStore.open(out_dir, manifest, resume=resume)
    reused = store.finished() if resume else []
    todo = [i for i in range(n_chunks) if i not in set(reused)]

    def tasks():
        for i in todo:
            yield i, points.points(i * chunk_size, (i + 1) * chunk_size)

    t0 = time.perf_counter()
    done_points = sum(min(chunk_size, points.size - i * chunk_size) for i in reused)
    executor = make_executor(workers, dask)
    with executor as ex:  # connect first: a failing cluster leaves no progress bar behind
        with tqdm(
            total=points.size, initial=done_points, unit="pt", desc="sweep", file=sys.stderr, disable=not progress,
            mininterval=0.5, dynamic_ncols=True,
        ) as bar:
            try:
                for index, result in ex.map_unordered(evaluate_chunk, spec, tasks()):
                    store.write(index, result)
                    bar.update(len(result["spectral_radius"]))
            except _WorkerArgumentError as exc:
                raise exc.original() from None
    dataset = assemble_dataset(store, points, spec)
    path = store.write_dataset(dataset, dataset_name)
    return SweepResult(dataset, path, todo, reused, executor.description, time.perf_counter() - t0)


def assemble_dataset(store: ChunkStore, points, spec: SweepSpec):
    """The labelled dataset of a finished run, read from its chunk files.

    Variables (dimensions: the parameter axes, ``sample`` for Monte-Carlo sets, and
    ``multiplier``): ``spectral_radius`` (gamma), ``stable`` (asymptotically: gamma < 1 - tol),
    ``multipliers_real``/``multipliers_imag`` (sorted by decreasing modulus),
    ``multiplier_log_modulus`` (log|mu|, finite where mu underflows), ``steps``,
    ``error_estimate`` (absolute error of gamma on the mechanical path, relative error of
    the transition factors on the per-point path), ``converged``, ``stability`` (codes
    0, 1, 2 = :data:`STABILITY_CLASSES`, :func:`classify_stability` with the spec's
    :attr:`SweepSpec.stability_tolerance`) and optionally ``h2_norm``.
    """
    import xarray as xr

    missing = sorted(set(range(store.n_chunks)) - set(store.finished()))
    if missing:
        raise InvalidArgumentError("store", f"chunks {missing[:5]} are missing from {store.directory}")
    parts = [store.read(i) for i in range(store.n_chunks)]
    data = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    shape, dims = tuple(points.shape), tuple(points.dims)
    n = data["log_modulus"].shape[1]
    with np.errstate(over="ignore", under="ignore"):
        modulus = np.exp(data["log_modulus"])
    mdims = dims + ("multiplier",)

    def grid(a):
        return a.reshape(shape + a.shape[1:])

    gamma = grid(data["spectral_radius"])
    error_meaning = (
        "estimated absolute error of gamma (step doubling)"
        if spec.mechanical is not None
        else "estimated relative error of the monodromy factors (periodic.analysis.floquet)"
    )
    loop = "open-loop" if spec.open_loop else "closed-loop"
    tol = spec.stability_tolerance
    codes = classify_stability(gamma, tol)
    variables = {
        "spectral_radius": (dims, gamma, {"long_name": f"{loop} spectral radius gamma = max|mu_i|"}),
        "stable": (dims, codes == 0, {"long_name": f"asymptotically stable (gamma < 1 - tol, tol = {tol:g})"}),
        "stability": (
            dims,
            codes,
            {
                "long_name": f"stability class: asymptotic gamma < 1 - tol, marginal |gamma - 1| <= tol, unstable; tol = {tol:g}",
                "flag_values": np.arange(len(STABILITY_CLASSES), dtype=np.int8),
                "flag_meanings": " ".join(STABILITY_CLASSES),
            },
        ),
        "multipliers_real": (mdims, grid(modulus * np.cos(data["angle"])), {"long_name": "Re mu_i"}),
        "multipliers_imag": (mdims, grid(modulus * np.sin(data["angle"])), {"long_name": "Im mu_i"}),
        "multiplier_log_modulus": (mdims, grid(data["log_modulus"]), {"long_name": "log|mu_i|"}),
        "steps": (dims, grid(data["steps"]), {"long_name": "Magnus steps per period"}),
        "error_estimate": (dims, grid(data["error_estimate"]), {"long_name": error_meaning}),
        "converged": (dims, grid(data["converged"]), {"long_name": "error estimate <= rtol"}),
    }
    if "h2_norm" in data:
        variables["h2_norm"] = (dims, grid(data["h2_norm"]), {"long_name": f"{loop} H2 norm (mean convention)"})
    coords = dict(points.coords())
    coords["multiplier"] = ("multiplier", np.arange(n))
    desc = spec.describe()
    if spec.open_loop:
        convention = "mu = eigenvalues of the plant's monodromy (open loop, u = 0); stable iff gamma < 1"
        reference = "McLachlan 1947 (Ince-Strutt chart of the Mathieu equation); Camino & Santos 2018, Sec. 2.3"
    else:
        convention = "mu = eigenvalues of the closed-loop monodromy (u = K x); stable iff gamma < 1"
        reference = "Camino & Santos, ISMA 2018, Sec. 2.3 and Figs 5-7"
    attrs = {
        "title": f"{loop} Floquet sweep of {desc['plant_label']}",
        "loop": "open" if spec.open_loop else "closed",
        "convention": convention,
        "reference": reference,
        "spec": json.dumps(desc, sort_keys=True, default=str),
        "fingerprint": store.fingerprint,
    }
    return xr.Dataset(variables, coords=coords, attrs=attrs)

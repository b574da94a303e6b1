"""Resolve the ``PLANT`` argument of ``pstudio``: built-in name, plant file, or callable.

* a built-in name from :data:`plants.BUILTIN` (``rotor-blade``, ``mathieu``, ...);
* a discrete plant file, ``.npz`` (read with ``allow_pickle=False``) or ``.json`` (the same
  keys as nested lists), holding arrays of shape (N, rows, cols):
  ``A`` and optionally ``B``, ``C``, ``D`` (analysis), or a generalized plant
  ``A, B1, B2, C1, D11, D12`` and optionally ``C2, D21, D22`` (missing D blocks are zero,
  missing ``C2`` means state feedback);
* ``package.module:function`` returning a periodic system; ``--param name=value`` are
  passed to it (and to built-in plants) as keyword arguments.

Names and ``module:function`` references are resolved by :func:`plants.loader.resolve`
(the one resolver, shared with the sweeps); this module adds the command-line side:
``--param`` parsing, plant files, and checks of the parameters against the function's
signature.
"""

from __future__ import annotations

import inspect
import json
import re
from pathlib import Path

import numpy as np

from periodic import ContinuousPeriodicSystem, DiscretePeriodicSystem, InvalidArgumentError

__all__ = ["parse_params", "parse_value", "load_plant", "load_plant_file", "plant_from_arrays", "plant_reference"]

_GENERALIZED_KEYS = ("B1", "B2", "C1", "C2", "D11", "D12", "D21", "D22")


def parse_value(text: str):
    """``true``/``false`` -> bool, numbers -> int/float, JSON lists -> lists, else the string."""
    low = text.strip().lower()
    if low in ("true", "yes", "on"):
        return True
    if low in ("false", "no", "off"):
        return False
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def parse_params(items: list[str] | None) -> dict:
    """Parse repeated ``--param name=value`` options."""
    params = {}
    for item in items or []:
        if "=" not in item:
            raise InvalidArgumentError("--param", f"expected name=value, got {item!r}")
        name, value = item.split("=", 1)
        name = name.strip()
        if not name.isidentifier():
            raise InvalidArgumentError("--param", f"{name!r} is not a valid parameter name")
        params[name] = parse_value(value)
    return params


def plant_from_arrays(arrays: dict, source: str) -> DiscretePeriodicSystem:
    """Build a discrete (generalized) plant from a mapping of arrays."""
    keys = set(arrays)
    if "A" not in keys:
        raise InvalidArgumentError("PLANT", f"{source}: no array 'A' (found {sorted(keys)})")
    unknown = keys - {"A", "B", "C", "D", *_GENERALIZED_KEYS}
    if unknown:
        raise InvalidArgumentError("PLANT", f"{source}: unknown keys {sorted(unknown)}")
    A = arrays["A"]
    if np.ndim(A) != 3:
        raise InvalidArgumentError("A", f"plant files hold arrays of shape (N, rows, cols); got A with shape {np.shape(A)}")
    if not keys & set(_GENERALIZED_KEYS):
        return DiscretePeriodicSystem(A, arrays.get("B"), arrays.get("C"), arrays.get("D"))
    for need in ("B1", "B2", "C1"):
        if need not in keys:
            raise InvalidArgumentError("PLANT", f"{source}: a generalized plant needs {need}")
    if {"B", "C", "D"} & keys:
        raise InvalidArgumentError("PLANT", f"{source}: mix of B/C/D and generalized-plant keys")
    try:
        A = np.asarray(A, dtype=float)
        B1, B2, C1 = (np.asarray(arrays[k], dtype=float) for k in ("B1", "B2", "C1"))
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError("PLANT", f"{source}: arrays must be numeric ({exc})") from None
    if A.ndim != 3:
        raise InvalidArgumentError("A", f"must have shape (N, n, n), got {A.shape}")
    N = A.shape[0]
    for name, arr in (("B1", B1), ("B2", B2), ("C1", C1)):
        if arr.ndim != 3 or arr.shape[0] != N:
            raise InvalidArgumentError(name, f"must have shape ({N}, rows, cols), got {arr.shape}")
    mw, mu, pz = B1.shape[2], B2.shape[2], C1.shape[1]
    feedback = "C2" in keys
    if not feedback:
        for k in ("D21", "D22"):
            if k in keys:
                raise InvalidArgumentError(k, "given without C2")
    C2 = np.asarray(arrays["C2"], dtype=float) if feedback else np.zeros((N, 0, A.shape[1]))
    if C2.ndim != 3 or C2.shape[0] != N:
        raise InvalidArgumentError("C2", f"must have shape ({N}, rows, cols), got {C2.shape}")
    py = C2.shape[1]

    def block(name, shape):
        if name not in arrays:
            return np.zeros((N,) + shape)
        arr = np.asarray(arrays[name], dtype=float)
        if arr.shape != (N,) + shape:
            raise InvalidArgumentError(name, f"must have shape {(N,) + shape}, got {arr.shape}")
        return arr

    D11, D12 = block("D11", (pz, mw)), block("D12", (pz, mu))
    D21, D22 = block("D21", (py, mw)), block("D22", (py, mu))
    B = np.concatenate([B1, B2], axis=2)
    C = np.concatenate([C1, C2], axis=1)
    D = np.concatenate([np.concatenate([D11, D12], axis=2), np.concatenate([D21, D22], axis=2)], axis=1)
    return DiscretePeriodicSystem(A, B, C, D, ncon=mu, nmeas=py)


def load_plant_file(path: Path) -> DiscretePeriodicSystem:
    """Read a ``.npz`` (no pickles) or ``.json`` discrete plant file."""
    if not path.is_file():
        raise InvalidArgumentError("PLANT", f"no such file: {path}")
    suffix = path.suffix.lower()
    if suffix == ".npz":
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
        except ValueError as exc:
            if "allow_pickle" in str(exc):
                raise InvalidArgumentError("PLANT", f"{path}: contains pickled objects; refusing to load them") from None
            raise InvalidArgumentError("PLANT", f"{path}: not a valid .npz file ({exc})") from None
        except (OSError, EOFError) as exc:
            raise InvalidArgumentError("PLANT", f"{path}: not a valid .npz file ({exc})") from None
    elif suffix == ".json":
        try:
            raw = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise InvalidArgumentError("PLANT", f"{path}: not valid JSON ({exc})") from None
        if not isinstance(raw, dict):
            raise InvalidArgumentError("PLANT", f"{path}: the JSON document must be an object of arrays")
        arrays = {}
        for k, v in raw.items():
            try:
                arr = np.array(v, dtype=float)
            except (TypeError, ValueError):
                raise InvalidArgumentError(k, f"{path}: must be a numeric (N, rows, cols) nested list") from None
            arrays[k] = arr
    else:
        raise InvalidArgumentError("PLANT", f"{path}: plant files must be .npz or .json")
    return plant_from_arrays(arrays, str(path))


def _numeric_parameter(spec: inspect.Parameter) -> bool:
    """The parameter is annotated int/float (also ``float | None``, string annotations) or
    has a numeric, non-boolean default."""
    ann = spec.annotation
    text = ann if isinstance(ann, str) else getattr(ann, "__name__", None) or str(ann)
    words = set(re.findall(r"[A-Za-z_]+", text)) if ann is not inspect.Parameter.empty else set()
    if "bool" in words:
        return False
    if words & {"float", "int"}:
        return True
    return isinstance(spec.default, (int, float)) and not isinstance(spec.default, bool)


def _call(func, params: dict, label: str):
    try:
        sig = inspect.signature(func)
    except (TypeError, ValueError):
        sig = None
    if sig is not None:
        accepts_kwargs = any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())
        if not accepts_kwargs:
            unknown = sorted(set(params) - set(sig.parameters))
            if unknown:
                known = ", ".join(sig.parameters) or "none"
                raise InvalidArgumentError("--param", f"{label} has no parameter {unknown[0]!r} (known: {known})")
        for name, value in params.items():
            spec = sig.parameters.get(name)
            if spec is not None and isinstance(value, bool) and _numeric_parameter(spec):
                raise InvalidArgumentError("--param", f"{label}: {name} must be a number, got a boolean ({value})")
    try:
        system = func(**params)
    except InvalidArgumentError:
        raise
    except (TypeError, ValueError) as exc:
        raise InvalidArgumentError("--param", f"{label}: {exc}") from None
    if not isinstance(system, (ContinuousPeriodicSystem, DiscretePeriodicSystem)):
        raise InvalidArgumentError("PLANT", f"{label} returned {type(system).__name__}, not a periodic system")
    return system


def plant_reference(spec: str) -> str:
    """The ``module:function`` text of a ``PLANT`` that has parameters (built-in name or
    ``module:function``), e.g. for a sweep, whose workers resolve it again
    (:func:`plants.loader.resolve`).

    Raises
    ------
    InvalidArgumentError
        A plant file (it has no parameters) or an unknown name.
    """
    from plants.loader import canonical_reference

    if Path(spec).suffix.lower() in (".npz", ".json"):
        raise InvalidArgumentError("PLANT", f"{spec}: a plant file has no parameters to sweep; use a module:function plant")
    return canonical_reference(spec)


def load_plant(spec: str, params: dict | None = None):
    """Resolve a ``PLANT`` argument (see the module docstring) and build the plant."""
    from plants import BUILTIN
    from plants.loader import resolve

    params = dict(params or {})
    path = Path(spec)
    if spec not in BUILTIN and path.suffix.lower() in (".npz", ".json"):
        if params:
            raise InvalidArgumentError("--param", "plant files take no parameters")
        return load_plant_file(path)
    if spec not in BUILTIN and ":" not in spec:
        names = ", ".join(sorted(BUILTIN))
        raise InvalidArgumentError("PLANT", f"unknown plant {spec!r} (built-in: {names}; or a .npz/.json file, or module:function)")
    return _call(resolve(spec), params, spec)

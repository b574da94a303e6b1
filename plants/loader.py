"""Plant references: a built-in name or ``"package.module:function"``, and the function it names.

A plant *reference* is plain text, so it can be written to a manifest and sent to
another process (a local worker or a Dask worker) without pickling a function: the
receiver calls :func:`resolve` to get the plant function back.  This module is the one
place where references are resolved; the command line (``studio``) and the sweeps
(``robustness``) both use it.

* a built-in name is a key of :data:`plants.BUILTIN` (``"rotor-blade"``, ``"mathieu"``, ...);
* ``"package.module:function"`` names any importable callable that returns a periodic
  system for keyword parameters.

Errors name the argument of these functions (``reference``), not a command-line flag.
"""

from __future__ import annotations

import importlib
from typing import Callable

from periodic.errors import InvalidArgumentError

__all__ = ["reference_of", "resolve", "canonical_reference"]


def reference_of(func: Callable) -> str:
    """The ``"package.module:function"`` text that :func:`resolve` turns back into ``func``.

    Raises
    ------
    InvalidArgumentError
        ``func`` is not a module-level function (a lambda, a closure or a bound method has
        no importable name).
    """
    module, name = getattr(func, "__module__", None), getattr(func, "__qualname__", "")
    if not module or not name or "<" in name or "." in name:
        raise InvalidArgumentError("func", f"{func!r} is not a module-level function, so it has no importable name")
    return f"{module}:{name}"


def canonical_reference(reference: str) -> str:
    """``"package.module:function"`` for a built-in name, else ``reference`` unchanged.

    Raises
    ------
    InvalidArgumentError
        ``reference`` is neither a built-in name nor of the form ``module:function``.
    """
    from plants import BUILTIN

    if reference in BUILTIN:
        return reference_of(BUILTIN[reference])
    module_name, sep, name = str(reference).partition(":")
    if not sep or not module_name or not name:
        raise InvalidArgumentError(
            "reference", f"unknown plant {reference!r} (built-in: {', '.join(sorted(BUILTIN))}; or module:function)"
        )
    return str(reference)


def resolve(reference: str) -> Callable:
    """The plant function named by a built-in name or ``"package.module:function"``.

    Parameters
    ----------
    reference : str
        A key of :data:`plants.BUILTIN` or an importable ``module:function``.

    Returns
    -------
    callable
        The function; keyword parameters give the plant (``func(**params)``).

    Raises
    ------
    InvalidArgumentError
        Unknown name, a module that cannot be imported, or a name that is not callable.

    Examples
    --------
    >>> resolve("plants.mathieu:system") is resolve("mathieu")
    True
    """
    module_name, _, name = canonical_reference(reference).partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise InvalidArgumentError("reference", f"cannot import module {module_name!r} ({exc})") from None
    func = getattr(module, name, None)
    if not callable(func):
        raise InvalidArgumentError("reference", f"{module_name!r} has no callable {name!r}")
    return func

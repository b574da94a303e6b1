r"""The Ince--Strutt chart of the Mathieu equation: reference transition curves (McLachlan 1947).

For the undamped Mathieu equation (``plants.mathieu`` with damping c = 0, period
:math:`\pi`)

.. math:: \ddot x + (a - 2q\cos 2t)\,x = 0,

the monodromy has determinant one, so the multipliers are either a complex pair on the
unit circle (bounded solutions: the *marginal* region of a sweep) or a real reciprocal
pair (one growing solution).  The two regions are separated by the *transition curves*
on which a solution of period :math:`\pi` or :math:`2\pi` exists (a double multiplier
+1 or -1): :math:`a = a_r(q)` (even solutions, :math:`ce_r`) and :math:`a = b_r(q)`
(odd solutions, :math:`se_r`), with :math:`a_r(0) = b_r(0) = r^2` (McLachlan 1947,
Ch. II and the chart of Sec. 4.10).  For q > 0 the instability *tongue* of order
r >= 1 is :math:`b_r(q) < a < a_r(q)`, and :math:`a < a_0(q)` is unstable.

Two independent sources of the curves:

* :func:`characteristic_value` -- ``scipy.special.mathieu_a`` / ``mathieu_b`` (to full
  precision), used for the curves drawn on the sweep's stability chart;
* :func:`series_tongue_edges` -- McLachlan's small-q power series, truncated after the
  :math:`q^2` term, with the size of the first omitted term (the accuracy of the series):

  r = 0: :math:`a_0 = -q^2/2` (omitted: :math:`7q^4/128`);
  r = 1: :math:`b_1 = 1 - q - q^2/8`, :math:`a_1 = 1 + q - q^2/8` (omitted: :math:`\mp q^3/64`);
  r = 2: :math:`b_2 = 4 - q^2/12`, :math:`a_2 = 4 + 5q^2/12` (omitted: :math:`5q^4/13824`,
  :math:`-763q^4/13824`).
"""

from __future__ import annotations

import math

import numpy as np

from periodic.errors import InvalidArgumentError

__all__ = ["characteristic_value", "tongue_edges", "series_tongue_edges", "transition_curves", "unstable_by_chart"]


def _order(order) -> int:
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 0:
        raise InvalidArgumentError("order", f"must be a non-negative integer, got {order!r}")
    return int(order)


def characteristic_value(kind: str, order: int, q) -> np.ndarray:
    r"""Mathieu characteristic value :math:`a_r(q)` (``kind="a"``) or :math:`b_r(q)` (``kind="b"``).

    Parameters
    ----------
    kind : {"a", "b"}
        Even (:math:`ce_r`, r >= 0) or odd (:math:`se_r`, r >= 1) solutions.
    order : int
        r.
    q : array_like
        :math:`q \ge 0`.

    Returns
    -------
    ndarray
        The value of ``a`` on the transition curve at each q (``scipy.special``).
    """
    from scipy.special import mathieu_a, mathieu_b

    r = _order(order)
    q = np.asarray(q, dtype=float)
    if np.any(q < 0) or not np.all(np.isfinite(q)):
        raise InvalidArgumentError("q", "must be finite and >= 0 (the chart is symmetric in q)")
    if kind == "a":
        return np.asarray(mathieu_a(r, q), dtype=float)
    if kind == "b":
        if r < 1:
            raise InvalidArgumentError("order", "b_r exists for r >= 1 only")
        return np.asarray(mathieu_b(r, q), dtype=float)
    raise InvalidArgumentError("kind", f"must be 'a' or 'b', got {kind!r}")


def tongue_edges(order: int, q) -> tuple[np.ndarray, np.ndarray]:
    r"""Lower and upper edge of instability tongue ``order`` at q: :math:`(b_r(q), a_r(q))`.

    For ``order = 0`` the unstable region is :math:`a < a_0(q)`: the lower edge is
    :math:`-\infty`.
    """
    r = _order(order)
    upper = characteristic_value("a", r, q)
    lower = np.full_like(upper, -np.inf) if r == 0 else characteristic_value("b", r, q)
    return lower, upper


def series_tongue_edges(order: int, q: float) -> tuple[float, float, float]:
    r"""McLachlan's small-q series of the edges of tongue ``order`` (0, 1 or 2), to :math:`q^2`.

    Returns
    -------
    lower, upper : float
        The truncated series (``-inf`` for the lower edge of order 0).
    omitted : float
        Magnitude of the first omitted term (module docstring table): the accuracy of
        the truncated series for small q.
    """
    r = _order(order)
    q = float(q)
    if r == 0:
        return -math.inf, -q * q / 2, 7 * q**4 / 128
    if r == 1:
        return 1 - q - q * q / 8, 1 + q - q * q / 8, abs(q) ** 3 / 64
    if r == 2:
        return 4 - q * q / 12, 4 + 5 * q * q / 12, 763 * q**4 / 13824
    raise InvalidArgumentError("order", f"the series are tabulated for orders 0, 1, 2, got {r}")


def transition_curves(q, a_max: float) -> dict[str, np.ndarray]:
    r"""Every transition curve :math:`a_r(q)`, :math:`b_r(q)` that starts below ``a_max``.

    Parameters
    ----------
    q : array_like
        Values :math:`q \ge 0` at which to evaluate the curves.
    a_max : float
        Largest ``a`` of interest: curves with :math:`r^2 \le` ``a_max`` + 1 are returned
        (a curve starting above ``a_max`` can bend into the range as q grows).

    Returns
    -------
    dict
        ``"a_0"``, ``"b_1"``, ``"a_1"``, ... -> values of ``a`` at each q.
    """
    q = np.asarray(q, dtype=float)
    curves = {"a_0": characteristic_value("a", 0, q)}
    r = 1
    while r * r <= float(a_max) + 1.0:
        curves[f"b_{r}"] = characteristic_value("b", r, q)
        curves[f"a_{r}"] = characteristic_value("a", r, q)
        r += 1
    return curves


def unstable_by_chart(a, q) -> np.ndarray:
    r"""Where the chart predicts growing solutions: :math:`a < a_0(|q|)` or
    :math:`b_r(|q|) < a < a_r(|q|)` for some r >= 1 (the tongues; the chart is symmetric in q).

    Parameters
    ----------
    a, q : array_like
        Broadcast against each other.

    Returns
    -------
    ndarray of bool
    """
    a, q = np.broadcast_arrays(np.asarray(a, dtype=float), np.abs(np.asarray(q, dtype=float)))
    unstable = a < characteristic_value("a", 0, q)
    r = 1
    while r * r <= float(np.max(a)) + 2.0 * float(np.max(q)) + 1.0:  # a_r, b_r lie within r^2 -+ 2q
        lower, upper = tongue_edges(r, q)
        unstable |= (lower < a) & (a < upper)
        r += 1
    return unstable

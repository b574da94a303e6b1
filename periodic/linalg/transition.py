r"""State-transition matrices of linear time-varying ODEs, as factors over sub-intervals.

For :math:`\dot Z = F(t) Z` the transition matrix over :math:`[t_i, t_{i+1}]` is
computed with the sixth-order Magnus integrator on uniform steps (three
Gauss--Legendre nodes per step; Blanes, Casas & Ros, BIT 40, 2000; Blanes et al. 2009,
eq. (253)):

.. math::

    \alpha_1 = h F_2,\quad \alpha_2 = \tfrac{\sqrt{15}h}{3}(F_3 - F_1),\quad
    \alpha_3 = \tfrac{10h}{3}(F_3 - 2F_2 + F_1),

    C_1 = [\alpha_1, \alpha_2],\quad C_2 = -\tfrac{1}{60}[\alpha_1, 2\alpha_3 + C_1],

    \Omega = \alpha_1 + \tfrac{1}{12}\alpha_3
      + \tfrac{1}{240}[-20\alpha_1 - \alpha_3 + C_1,\ \alpha_2 + C_2],
    \qquad Z(t+h) = e^{\Omega} Z(t).

Every step is an exact matrix exponential, so for constant F the result is exact, and
block-triangular structure of F (Van Loan's integrals) is preserved exactly.  All steps
of all sub-intervals are evaluated at once: one vectorized call of F on every node,
one batched exponential (:mod:`periodic.linalg.expm`), and a batched product inside each
sub-interval.  The factors themselves are never multiplied together here (their product
is the monodromy, whose eigenvalues are computed factor-wise elsewhere).

Accuracy control (:func:`transition_factors`).  Each sub-interval is a *piece* whose step
count is doubled until two successive results agree: for a sixth-order method the error
of the finer result is about 1/63 of their difference once the differences shrink at
(close to) the asymptotic rate, and the difference itself before that; that estimate
must fall below ``rtol`` relative to the piece's norm.  Pieces converge independently
(a converged piece is not recomputed).

Switching and jumps.  The sixth order assumes a smooth F inside every step; a jump of F
inside a step makes the step error first order in h, which step doubling cannot bring
to 1e-12.  Worse, F is only seen at the Gauss nodes: a jump between the last node of a
step and its end (11 % of the step on each side) is invisible, and when it stays
invisible at two successive step counts the two results agree although both are wrong
by up to 0.06 h |jump| -- the estimate is fooled.  (Measured on the Meissner equation
with 40 random switching times and 32 equal sub-intervals: plain step doubling stopped
with a stagnation error in 27 cases and returned monodromies wrong by 4e-5 to 4e-3,
with an estimate below 1e-12, in the other 13.)
Three remedies, used together:

* *declared breakpoints* -- switching times passed as ``breakpoints`` (with the period)
  split the sub-intervals before integration, so no piece straddles a jump;
* *located jumps* -- :func:`locate_jumps` screens the 4K+3 samples of F that the
  balancing needs anyway, and bisects each candidate bracket on F alone (no
  exponentials) down to a few ulps; a confirmed jump becomes a breakpoint;
* *adaptive bisection* -- a piece whose differences shrink more slowly than third order
  (``prev/diff < 8``) once it uses 32 steps, or that would need more than 1024 steps, is
  bisected, recursively, and only that piece.  A jump indicator vetoes the acceptance of
  a piece whose largest difference quotient of F between neighbouring Gauss nodes (and
  between the outermost nodes and points just inside the ends) grows under step doubling
  -- the signature of a jump, for which it grows like 1/h -- while the jump could still
  matter.  Around an undeclared jump the bisection chain closes in on it (each level
  halves the width of the piece holding it), while the smooth siblings converge at once;
  pieces far from the jump are untouched, so smooth problems keep the vectorized cost of
  plain step doubling.  Alone (``find_jumps=False``) it reached 1e-13 on all 40 switching
  times above, at about 0.2 s each instead of 0.02 s with the jump located.

The result still has one factor per sub-interval of the caller's grid (the ordered
product of its pieces), so callers need not know about the refinement; the refined
partition is reported in ``TransitionFactors.refined_grid``.  When a piece cannot be
resolved -- the generator is not finite, the step budget is exhausted, a bisection chain
no longer reduces the difference (a rounding floor: the problem is too stiff or badly
scaled for ``rtol``), or the piece is as narrow as the time resolution allows --
:class:`~periodic.errors.ConvergenceError` names the time window ``[t_a, t_b]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.linalg as sla

from periodic.errors import ConvergenceError, InvalidArgumentError
from periodic.linalg.expm import expm_batched

__all__ = [
    "TransitionFactors",
    "magnus6_omega",
    "magnus_factors",
    "transition_factors",
    "split_points",
    "locate_jumps",
]

_GL = np.array([0.5 - np.sqrt(15.0) / 10.0, 0.5, 0.5 + np.sqrt(15.0) / 10.0])
_EPS = float(np.finfo(float).eps)

#: A piece with a worse observed order than this (prev/diff < 8, i.e. order < 3) is
#: bisected once it uses _BISECT_STEPS steps: it is not smooth inside (a jump), or not yet
#: resolved; refining locally is never more expensive than doubling everywhere.
_POOR_RATE = 8.0
_BISECT_STEPS = 32
#: A piece is bisected instead of doubled beyond this many steps (bounds the work per piece).
_MAX_PIECE_STEPS = 1024
#: A bisection that leaves the difference above this fraction of the best one of its
#: lineage counts as a stall; this many consecutive stalls mean a rounding floor.
_STALL_RATIO = 0.7
_MAX_STALLS = 4
#: Pieces created by bisection must meet rtol / _CHILD_TOL_DIVISOR, so that the sum of
#: the pieces' estimates of one sub-interval stays near rtol.
_CHILD_TOL_DIVISOR = 4.0


@dataclass(frozen=True)
class TransitionFactors:
    r"""Transition matrices :math:`\Phi(t_{i+1}, t_i)` over a grid of sub-intervals.

    Attributes
    ----------
    grid : ndarray, shape (K+1,)
        Sub-interval end points ``t_0 < ... < t_K`` (the caller's grid).
    factors : ndarray, shape (K, m, m)
        ``factors[i]`` = :math:`\Phi(t_{i+1}, t_i)` (the ordered product of its pieces).
    steps : int
        Largest number of Magnus steps used on one piece.
    error_estimate : float
        Estimated relative error (max over factors) of the returned factors; the
        estimate of a refined factor is the sum of its pieces' estimates.
    refined_grid : ndarray, shape (P+1,)
        End points of the pieces actually integrated: the grid, the breakpoints inside
        it, and every bisection point (equal to ``grid`` for a smooth problem).
    interval_errors : ndarray, shape (K,)
        Estimated relative error of each factor.
    jumps : ndarray
        Jumps of the generator found by :func:`locate_jumps` that were not declared as
        breakpoints; they are among the points of ``refined_grid``.
    """

    grid: np.ndarray
    factors: np.ndarray
    steps: int
    error_estimate: float
    refined_grid: np.ndarray | None = None
    interval_errors: np.ndarray | None = None
    jumps: np.ndarray | None = None

    @property
    def pieces(self) -> int:
        """Number of pieces integrated (P >= K)."""
        g = self.grid if self.refined_grid is None else self.refined_grid
        return int(np.size(g) - 1)


def _commutator(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    return X @ Y - Y @ X


def magnus6_omega(a1: np.ndarray, a2: np.ndarray, a3: np.ndarray) -> np.ndarray:
    r"""The sixth-order Magnus exponent of one step from its moments (batched).

    With the Gauss--Legendre values :math:`F_1, F_2, F_3` of the generator on a step of
    length h: :math:`\alpha_1 = hF_2`, :math:`\alpha_2 = \tfrac{\sqrt{15}}{3}h(F_3 - F_1)`,
    :math:`\alpha_3 = \tfrac{10}{3}h(F_3 - 2F_2 + F_1)` and (Blanes et al. 2009)

    .. math::

        C_1 = [\alpha_1, \alpha_2],\quad C_2 = -\tfrac{1}{60}[\alpha_1, 2\alpha_3 + C_1],\quad
        \Omega = \alpha_1 + \tfrac{1}{12}\alpha_3
          + \tfrac{1}{240}[-20\alpha_1 - \alpha_3 + C_1,\ \alpha_2 + C_2],

    so that the step's transition matrix is :math:`e^{\Omega}` to :math:`O(h^7)`.
    """
    C1 = _commutator(a1, a2)
    C2 = -_commutator(a1, 2.0 * a3 + C1) / 60.0
    return a1 + a3 / 12.0 + _commutator(-20.0 * a1 - a3 + C1, a2 + C2) / 240.0


class _NonFinite(Exception):
    """The generator returned NaN/inf on the piece with this index."""

    def __init__(self, index: int):
        self.index = index


def _magnus_windows(F, a: np.ndarray, b: np.ndarray, steps: int, slopes: bool = False):
    """Transition matrices over the windows [a_i, b_i] with ``steps`` uniform steps each.

    With ``slopes``, also the largest difference quotient of the generator (max entry)
    between the outer Gauss nodes of a step and across each step end, the jump indicator
    of ``_refine``, and F at the first and the last node of each window.
    """
    K = a.size
    h = (b - a) / steps  # (K,)
    starts = a[:, None] + h[:, None] * np.arange(steps)[None, :]  # (K, S)
    nodes = starts[..., None] + h[:, None, None] * _GL  # (K, S, 3)
    vals = np.asarray(F(nodes.reshape(-1)), dtype=float)
    m = vals.shape[-1]
    vals = vals.reshape(K, steps, 3, m, m)
    if not np.all(np.isfinite(vals)):
        bad = np.nonzero(~np.all(np.isfinite(vals), axis=(1, 2, 3, 4)))[0]
        raise _NonFinite(int(bad[0]))
    hh = h[:, None, None, None]
    F1, F2, F3 = vals[:, :, 0], vals[:, :, 1], vals[:, :, 2]
    a1 = hh * F2
    a2 = (np.sqrt(15.0) / 3.0) * hh * (F3 - F1)
    a3 = (10.0 / 3.0) * hh * (F3 - 2.0 * F2 + F1)
    E = expm_batched(magnus6_omega(a1, a2, a3)).reshape(K, steps, m, m)
    out = E[:, 0]
    for j in range(1, steps):
        out = E[:, j] @ out
    if not slopes:
        return out
    # difference quotients over each step (F3 - F1: a jump between any two of its nodes)
    # and across each step end (F1 of the next step - F3)
    within = np.max(np.abs(F3 - F1).reshape(K, -1), axis=1) / (_GL[2] - _GL[0])
    if steps > 1:
        across = np.max(np.abs(F1[:, 1:] - F3[:, :-1]).reshape(K, -1), axis=1) / (1.0 - _GL[2] + _GL[0])
        within = np.maximum(within, across)
    return out, within / h, F1[:, 0].reshape(K, m * m), F3[:, -1].reshape(K, m * m)


def magnus_factors(F: Callable[[np.ndarray], np.ndarray], grid: np.ndarray, steps: int) -> np.ndarray:
    """Transition matrices of ``Z' = F(t) Z`` over each interval of ``grid``.

    Parameters
    ----------
    F : callable
        Vectorized: an array of times of shape (M,) -> array (M, m, m).
    grid : ndarray, shape (K+1,)
        Increasing interval end points.
    steps : int
        Uniform Magnus-6 steps per interval.

    Returns
    -------
    ndarray, shape (K, m, m)
        Non-finite where F is not finite.
    """
    grid = np.asarray(grid, dtype=float)
    try:
        return _magnus_windows(F, grid[:-1], grid[1:], int(steps))
    except _NonFinite:
        with np.errstate(all="ignore"):
            vals = np.asarray(F(np.array([0.5 * (grid[0] + grid[-1])])), dtype=float)
        m = vals.shape[-1]
        return np.full((grid.size - 1, m, m), np.nan)


def _replicate(breakpoints, lo: float, hi: float, period: float | None) -> np.ndarray:
    """The breakpoints, repeated with the period over [lo, hi] (a superset: not clipped)."""
    bp = np.asarray(breakpoints if breakpoints is not None else (), dtype=float).reshape(-1)
    if bp.size == 0 or period is None:
        return bp
    T = float(period)
    j0 = int(np.floor(lo / T)) - 1
    j1 = int(np.ceil(hi / T)) + 1
    return (np.mod(bp, T)[None, :] + T * np.arange(j0, j1 + 1)[:, None]).reshape(-1)


def split_points(grid: np.ndarray, breakpoints=(), period: float | None = None) -> np.ndarray:
    r"""The breakpoints that fall strictly inside the intervals of ``grid``.

    Parameters
    ----------
    grid : ndarray, shape (K+1,)
        Increasing interval end points.
    breakpoints : sequence of float
        Switching times.  With ``period`` they are taken modulo the period and repeated
        over every period the grid spans (:math:`t_b + jT`).
    period : float, optional
        The period of the switching pattern.

    Returns
    -------
    ndarray
        Sorted times :math:`t_0 < \tau < t_K` that are not already grid points (a time
        within :math:`64\varepsilon\max(|t|, t_K - t_0)` of a grid point counts as that
        point: the sliver between them holds no measurable part of a jump).
    """
    grid = np.asarray(grid, dtype=float)
    if grid.size < 2:
        return np.zeros(0)
    lo, hi = float(grid[0]), float(grid[-1])
    bp = _replicate(breakpoints, lo, hi, period)
    if bp.size == 0:
        return bp
    span = hi - lo
    snap = 64.0 * _EPS * np.maximum(np.abs(bp), span)
    inside = (bp > lo + snap) & (bp < hi - snap)
    bp = np.unique(bp[inside])
    if bp.size == 0:
        return bp
    j = np.clip(np.searchsorted(grid, bp), 1, grid.size - 1)
    near = np.minimum(np.abs(grid[j] - bp), np.abs(bp - grid[j - 1]))
    return bp[near > 64.0 * _EPS * np.maximum(np.abs(bp), span)]


def locate_jumps(
    F, t: np.ndarray, values: np.ndarray | None = None, *, threshold: float = 1e-10, known=()
) -> np.ndarray:
    r"""Times in ``(t[0], t[-1])`` where the generator F jumps, located to rounding level.

    Screening: on the samples :math:`F(t_i)` an entry whose change over
    :math:`[t_i, t_{i+1}]` exceeds twice its change over both neighbouring intervals (and
    ``threshold`` times :math:`\max|F|`) marks a candidate (the two end intervals, with
    one neighbour each, are not screened: pass one sample beyond each end of the range of
    interest).  Confirmation: the bracket is
    bisected, keeping the half over which that entry changes more; across a jump the
    change stays at the jump's size while the bracket shrinks to a few ulps, whereas for
    a smooth entry it halves with the bracket (such candidates are dropped after three
    halvings in a row, or once the change is below the threshold; a jump that passed the
    screening, larger than the smooth change c of its interval, never halves: its
    bracket change :math:`\Delta + c/2^k` shrinks by at most 5/6 per step).  A candidate that
    still changes by more than the threshold across a bracket of a few ulps is a jump.
    Only F is evaluated (about 50 vectorized calls of a few points), no exponential.

    A wrongly reported jump costs one extra piece and no accuracy; a jump smaller than
    the smooth change of its entry over one screening interval may be missed (the
    adaptive bisection of :func:`transition_factors` then handles it).

    Parameters
    ----------
    F : callable
        Vectorized generator, times (M,) -> (M, m, m).
    t : ndarray, shape (P,)
        Increasing screening times.
    values : ndarray, shape (P, m, m), optional
        ``F(t)`` if already computed.
    threshold : float
        Jumps below ``threshold * max|F|`` are ignored.
    known : sequence of float
        Times already known to be breakpoints: candidate intervals that contain one are
        not examined (their jump is already accounted for).

    Returns
    -------
    ndarray
        Sorted jump times (empty for a smooth generator).
    """
    t = np.asarray(t, dtype=float)
    V = np.asarray(F(t) if values is None else values, dtype=float)
    P = t.size
    if P < 3 or not np.all(np.isfinite(V)):
        return np.zeros(0)
    flat = V.reshape(P, -1)
    thr = threshold * max(float(np.max(np.abs(flat))), np.finfo(float).tiny)
    D = np.abs(np.diff(flat, axis=0))  # (P-1, e)
    inf = np.full((1, D.shape[1]), np.inf)
    neighbour = np.maximum(np.vstack([-inf, D[:-1]]), np.vstack([D[1:], -inf]))
    cand = (D > thr) & (D > 2.0 * neighbour)
    cand[0] = cand[-1] = False  # an end interval has one neighbour only: not screened
    known = np.asarray(known, dtype=float).reshape(-1)
    if known.size:
        j = np.searchsorted(t, known, side="right") - 1  # interval [t_j, t_{j+1}] holding each
        inside = (j >= 0) & (j < P - 1)
        cand[j[inside]] = False
        on_sample = np.isin(known, t)  # a known time on a sample: both adjacent intervals
        jj = np.searchsorted(t, known[on_sample]) - 1
        cand[jj[(jj >= 0) & (jj < P - 1)]] = False
    rows = np.nonzero(np.any(cand, axis=1))[0]
    if rows.size == 0:
        return np.zeros(0)
    entry = np.argmax(np.where(cand[rows], D[rows], -1.0), axis=1)
    lo, hi = t[rows].copy(), t[rows + 1].copy()
    flo, fhi = flat[rows, entry].copy(), flat[rows + 1, entry].copy()
    change = np.abs(fhi - flo)
    halvings = np.zeros(rows.size, dtype=np.int64)
    alive = np.ones(rows.size, dtype=bool)
    span = max(abs(t[-1] - t[0]), np.finfo(float).tiny)
    for _ in range(80):
        width_ok = (hi - lo) > 8.0 * _EPS * np.maximum(np.maximum(np.abs(lo), np.abs(hi)), span)
        active = np.nonzero(alive & width_ok)[0]
        if active.size == 0:
            break
        mid = 0.5 * (lo[active] + hi[active])
        with np.errstate(all="ignore"):
            fm_all = np.asarray(F(mid), dtype=float).reshape(active.size, -1)
        fm = fm_all[np.arange(active.size), entry[active]]
        if not np.all(np.isfinite(fm)):
            alive[active[~np.isfinite(fm)]] = False
            keep = np.isfinite(fm)
            active, mid, fm = active[keep], mid[keep], fm[keep]
        dl = np.abs(fm - flo[active])
        dr = np.abs(fhi[active] - fm)
        left = dl >= dr
        new = np.maximum(dl, dr)
        halvings[active] = np.where(new <= 0.55 * change[active], halvings[active] + 1, 0)
        change[active] = new
        hi[active] = np.where(left, mid, hi[active])
        fhi[active] = np.where(left, fm, fhi[active])
        lo[active] = np.where(left, lo[active], mid)
        flo[active] = np.where(left, flo[active], fm)
        alive[active] &= (new > thr) & (halvings[active] < 3)
    found = alive & (change > thr)
    return np.unique(0.5 * (lo[found] + hi[found]))


def transition_factors(
    F: Callable[[np.ndarray], np.ndarray],
    grid: np.ndarray,
    *,
    rtol: float = 1e-12,
    initial_steps: int = 2,
    max_total_steps: int = 2**17,
    breakpoints=(),
    period: float | None = None,
    max_depth: int = 60,
    find_jumps: bool = True,
) -> TransitionFactors:
    """Transition factors over ``grid`` to a relative accuracy ``rtol`` (step doubling + bisection).

    Parameters
    ----------
    F : callable
        Vectorized generator, times (M,) -> (M, m, m).
    grid : ndarray, shape (K+1,)
        Sub-interval end points (increasing).
    rtol : float
        Target relative accuracy of each factor (Frobenius norm).  Default 1e-12.
    initial_steps : int
        First step count per sub-interval (doubled until converged).  Each step is an
        exact exponential, so large but slowly varying ``F`` needs few steps.
    max_total_steps : int
        Largest number of Magnus steps of one refinement pass over all unconverged
        pieces; beyond it ConvergenceError (naming the worst window).
    breakpoints : sequence of float
        Times where F may jump (switching times).  Sub-intervals that contain one are
        integrated in two pieces split there (see :func:`split_points`); the factor is
        still one per sub-interval of ``grid``.
    period : float, optional
        The period of ``breakpoints`` (they then repeat as :math:`t_b + jT`).
    max_depth : int
        Largest number of nested bisections of one sub-interval (module docstring).
    find_jumps : bool
        Screen the generator for undeclared jumps (:func:`locate_jumps`, on the 4K+3
        balancing samples, one beyond each end) and split the pieces there too.  Default True.

    Returns
    -------
    TransitionFactors
        One factor per interval of ``grid``; ``refined_grid`` lists the pieces.

    Raises
    ------
    InvalidArgumentError
        ``rtol``, ``initial_steps``, ``max_total_steps``, ``max_depth`` or ``grid`` is malformed.
    ConvergenceError
        A window could not be integrated to ``rtol``; the message names it ``[t_a, t_b]``.
    """
    if not (np.isfinite(rtol) and rtol > 0):
        raise InvalidArgumentError("rtol", f"must be a positive number, got {rtol}")
    grid = np.asarray(grid, dtype=float)
    if grid.ndim != 1 or grid.size < 2 or not np.all(np.isfinite(grid)) or not np.all(np.diff(grid) > 0):
        raise InvalidArgumentError("grid", "must be a finite increasing array of at least two times")
    steps = int(initial_steps)
    if steps < 1:
        raise InvalidArgumentError("initial_steps", f"must be a positive integer, got {initial_steps}")
    if int(max_total_steps) < 1:
        raise InvalidArgumentError("max_total_steps", f"must be a positive integer, got {max_total_steps}")
    if int(max_depth) < 0:
        raise InvalidArgumentError("max_depth", f"must be a non-negative integer, got {max_depth}")
    K = grid.size - 1
    # Diagonal balancing D^-1 F D (LAPACK gebal on the mean |F|): badly scaled states
    # (positions vs velocities of stiff mechanical systems) otherwise set a rounding floor.
    # (one extra sample beyond each end, so that the jump screening sees both neighbours
    # of every interval)
    delta = (grid[-1] - grid[0]) / (4 * K)
    probe = np.linspace(grid[0] - delta, grid[-1] + delta, 4 * K + 3)
    with np.errstate(all="ignore"):
        probe_values = np.asarray(F(probe), dtype=float)
        mean_abs = np.mean(np.abs(probe_values[1:-1]), axis=0)
    if np.all(np.isfinite(mean_abs)):
        _, (d, _) = sla.matrix_balance(mean_abs, permute=False, separate=True)
    else:
        d = np.ones(mean_abs.shape[-1])
    if np.all(d == 1.0):
        G = F
    else:

        def G(t):
            return np.asarray(F(t)) * (d[None, :] / d[:, None])

    cuts = split_points(grid, breakpoints, period)
    declared = _replicate(breakpoints, probe[0], probe[-1], period)
    jumps = locate_jumps(F, probe, probe_values, known=declared) if find_jumps else np.zeros(0)
    edge = 64.0 * _EPS * max(abs(grid[0]), abs(grid[-1]), grid[-1] - grid[0])
    jumps = jumps[(jumps > grid[0] + edge) & (jumps < grid[-1] - edge)]  # those at the ends do not matter
    if jumps.size and declared.size:  # report only the undeclared ones
        nearest = np.min(np.abs(jumps[:, None] - declared[None, :]), axis=1)
        jumps = jumps[nearest > 64.0 * _EPS * np.maximum(np.abs(jumps), grid[-1] - grid[0])]
    if jumps.size:
        cuts = np.union1d(cuts, split_points(grid, jumps))
    result = _refine(G, grid, cuts, float(rtol), steps, int(max_total_steps), int(max_depth))
    result = TransitionFactors(
        result.grid, result.factors, result.steps, result.error_estimate, result.refined_grid,
        result.interval_errors, jumps,
    )
    if G is not F:
        result = TransitionFactors(
            result.grid,
            result.factors * (d[:, None] / d[None, :]),
            result.steps,
            result.error_estimate,
            result.refined_grid,
            result.interval_errors,
            result.jumps,
        )
    return result


def _window(a: float, b: float) -> str:
    return f"[t_a, t_b] = [{a:.12g}, {b:.12g}]"


def _grouped(F, a: np.ndarray, b: np.ndarray, steps: np.ndarray):
    """Magnus factors and jump-indicator data of the pieces [a_i, b_i] with steps_i each.

    One batched call per distinct step count.  Returns the factors, the largest difference
    quotient of F between consecutive Gauss nodes inside each piece, and F at the first
    and the last node (flattened).
    """
    out = None
    for s in np.unique(steps):
        idx = np.nonzero(steps == s)[0]
        try:
            parts = _magnus_windows(F, a[idx], b[idx], int(s), slopes=True)
        except _NonFinite as exc:
            k = idx[exc.index]
            raise ConvergenceError(
                f"the generator is not finite (NaN or inf) on the window {_window(a[k], b[k])}: "
                "the transition matrix cannot be integrated there"
            ) from None
        if out is None:
            out = [np.empty((a.size,) + p.shape[1:]) for p in parts]
        for o, p in zip(out, parts):
            o[idx] = p
    return out


def _end_slopes(F, a, b, h, pairs) -> list[np.ndarray]:
    """Difference quotients of F between each end of a piece and its outermost Gauss node.

    F is evaluated just inside the ends (by a few ulps), so that a jump exactly at an end
    (a declared or located breakpoint) is not seen, while one between an end and the
    outermost node is.  ``pairs`` are (step factor, first node values, last node values)
    of the results to check; h is the step length of factor 1.
    """
    inset = np.minimum(64.0 * _EPS * np.maximum(np.maximum(np.abs(a), np.abs(b)), 1.0), 0.01 * h)
    vals = np.asarray(F(np.concatenate([a + inset, b - inset])), dtype=float).reshape(2, a.size, -1)
    if not np.all(np.isfinite(vals)):
        k = int(np.nonzero(~np.all(np.isfinite(vals), axis=(0, 2)))[0][0])
        raise ConvergenceError(
            f"the generator is not finite (NaN or inf) on the window {_window(a[k], b[k])}: "
            "the transition matrix cannot be integrated there"
        )
    out = []
    for factor, first, last in pairs:
        gap = _GL[0] * factor * h - inset
        left = np.max(np.abs(first - vals[0]), axis=1) / gap
        right = np.max(np.abs(vals[1] - last), axis=1) / gap
        out.append(np.maximum(left, right))
    return out


def _refine(F, grid, cuts, rtol, initial_steps, max_total_steps, max_depth) -> TransitionFactors:
    """Step doubling per piece, bisection of unresolved pieces (module docstring)."""
    K = grid.size - 1
    edges = np.union1d(grid, cuts) if cuts.size else grid
    a, b = edges[:-1].copy(), edges[1:].copy()
    owner = np.searchsorted(grid, a, side="right") - 1
    P = a.size
    steps = np.full(P, initial_steps, dtype=np.int64)
    depth = np.zeros(P, dtype=np.int64)
    prev = np.full(P, np.inf)  # difference of the previous comparison (inf: none yet)
    best = np.full(P, np.inf)  # smallest difference seen in the piece's lineage
    stalls = np.zeros(P, dtype=np.int64)
    fresh = np.zeros(P, dtype=bool)  # created by bisection, not compared yet
    coarse, coarse_slope, coarse_first, coarse_last = _grouped(F, a, b, steps)
    done_a, done_b, done_owner, done_f, done_err, done_steps = [], [], [], [], [], []
    while a.size:
        total = int(np.sum(2 * steps))
        if total > max_total_steps:
            known = np.isfinite(prev)
            if np.any(known):
                k = int(np.argmax(np.where(known, prev, -1.0)))
                worst = f"the worst, with a relative difference of {prev[k]:.1e}, is the window {_window(a[k], b[k])}"
            else:
                k = int(np.argmax(b - a))
                worst = f"none compared yet; the widest is the window {_window(a[k], b[k])}"
            raise ConvergenceError(
                f"transition matrices did not reach rtol={rtol:g} within max_total_steps={max_total_steps} "
                f"Magnus steps per refinement pass ({a.size} pieces still unresolved; {worst})"
            )
        fine, fine_slope, fine_first, fine_last = _grouped(F, a, b, 2 * steps)
        scale = np.linalg.norm(fine, axis=(-2, -1))
        with np.errstate(invalid="ignore", divide="ignore"):
            diff = np.linalg.norm(fine - coarse, axis=(-2, -1)) / scale
        bad = ~np.isfinite(diff)
        if np.any(bad):
            k = int(np.nonzero(bad)[0][0])
            raise ConvergenceError(
                f"the transition matrix overflowed on the window {_window(a[k], b[k])} "
                f"({2 * steps[k]} steps): the generator is too large there for the Magnus steps"
            )
        # Trust the sixth-order estimate diff/63 only once the differences shrink at
        # (close to) the asymptotic rate; before that, take the difference itself.
        asymptotic = prev >= 40.0 * diff
        err = np.where(asymptotic, diff / 63.0, diff)
        tol = np.where(depth > 0, rtol / _CHILD_TOL_DIVISOR, rtol)
        # Jump indicator: between two Gauss nodes that straddle a jump the difference
        # quotient of F grows like 1/h, for smooth F it converges.  A growing quotient
        # whose jump could matter (about 0.1 h^2 * quotient, the effect of misplacing the
        # jump by a step fraction) vetoes the acceptance: the two results may agree only
        # because both place the jump at the same step end.
        # (The quotients next to the piece ends need F at the ends: computed only for the
        # pieces that would otherwise be accepted.)
        h_fine = (b - a) / (2 * steps)
        passing = np.nonzero(err <= tol)[0]
        if passing.size:
            fs, cs = _end_slopes(
                F, a[passing], b[passing], h_fine[passing],
                [(1.0, fine_first[passing], fine_last[passing]), (2.0, coarse_first[passing], coarse_last[passing])],
            )
            fine_slope[passing] = np.maximum(fine_slope[passing], fs)
            coarse_slope[passing] = np.maximum(coarse_slope[passing], cs)
        jump_effect = 0.1 * h_fine**2 * fine_slope
        suspicious = (fine_slope > 1.4 * coarse_slope) & (jump_effect > tol)
        ok = (err <= tol) & ~suspicious
        # the size of what is still unresolved: the difference, or the possible jump
        measure = np.where(suspicious, np.maximum(diff, jump_effect), diff)
        # Lineage stalls: a freshly bisected piece whose measure did not fall well below
        # the best of its ancestors.
        stalled = fresh & ~ok & (measure > _STALL_RATIO * best)
        stalls = np.where(fresh, np.where(stalled, stalls + 1, 0), stalls)
        best = np.minimum(best, measure)
        if np.any(ok):
            idx = np.nonzero(ok)[0]
            done_a.append(a[idx])
            done_b.append(b[idx])
            done_owner.append(owner[idx])
            done_f.append(fine[idx])
            done_err.append(err[idx])
            done_steps.append(2 * steps[idx])
        keep = ~ok
        if not np.any(keep):
            break
        if np.any(stalls[keep] >= _MAX_STALLS):
            k = int(np.nonzero(keep & (stalls >= _MAX_STALLS))[0][0])
            raise ConvergenceError(
                f"transition matrices stagnate at a relative accuracy of about {diff[k]:.1e} (> rtol={rtol:g}) "
                f"on the window {_window(a[k], b[k])}: neither more steps nor bisection reduce it, so "
                "rounding sets a floor there -- the problem is too stiff or badly scaled for this "
                "tolerance; use more sub-intervals or a looser rtol"
            )
        rate = np.where(diff > 0, prev / np.where(diff > 0, diff, 1.0), np.inf)
        poor = (rate < _POOR_RATE) | suspicious
        bisect = keep & ((2 * steps >= _MAX_PIECE_STEPS) | (poor & (2 * steps >= _BISECT_STEPS)))
        double = keep & ~bisect
        # pieces that are to be bisected but cannot be
        if np.any(bisect):
            width = b - a
            floor = 1024.0 * _EPS * np.maximum(np.maximum(np.abs(a), np.abs(b)), grid[-1] - grid[0])
            blocked = bisect & ((depth >= max_depth) | (width <= floor))
            if np.any(blocked):
                k = int(np.nonzero(blocked)[0][0])
                what = (
                    f"a possible jump of the generator still affects the factor by about {jump_effect[k]:.1e}"
                    if suspicious[k]
                    else f"the relative difference is still {diff[k]:.1e}"
                )
                raise ConvergenceError(
                    f"transition matrices did not reach rtol={rtol:g} on the window {_window(a[k], b[k])}: "
                    f"after {depth[k]} bisections (width {width[k]:.2e}) {what}; the generator is not "
                    "resolvable there (a singularity, or a jump too large for this tolerance -- declare "
                    "it as a breakpoint)"
                )
        # doubled pieces: the fine result becomes the coarse one
        d_idx = np.nonzero(double)[0]
        b_idx = np.nonzero(bisect)[0]
        mid = 0.5 * (a[b_idx] + b[b_idx])
        child_steps = np.maximum(1, steps[b_idx])  # same step length as the parent's fine result
        new_a = np.concatenate([a[d_idx], a[b_idx], mid])
        new_b = np.concatenate([b[d_idx], mid, b[b_idx]])
        new_owner = np.concatenate([owner[d_idx], owner[b_idx], owner[b_idx]])
        new_steps = np.concatenate([2 * steps[d_idx], child_steps, child_steps])
        new_depth = np.concatenate([depth[d_idx], depth[b_idx] + 1, depth[b_idx] + 1])
        # a child carries half of its parent's local error at the same step length
        new_prev = np.concatenate([diff[d_idx], 0.5 * diff[b_idx], 0.5 * diff[b_idx]])
        new_best = np.concatenate([best[d_idx], best[b_idx], best[b_idx]])
        new_stalls = np.concatenate([stalls[d_idx], stalls[b_idx], stalls[b_idx]])
        new_fresh = np.concatenate([np.zeros(d_idx.size, bool), np.ones(2 * b_idx.size, bool)])
        coarse, coarse_slope = fine[d_idx], fine_slope[d_idx]
        coarse_first, coarse_last = fine_first[d_idx], fine_last[d_idx]
        if b_idx.size:
            child_a = np.concatenate([a[b_idx], mid])
            child_b = np.concatenate([mid, b[b_idx]])
            c_f, c_s, c_first, c_last = _grouped(F, child_a, child_b, np.concatenate([child_steps, child_steps]))
            coarse = np.concatenate([coarse, c_f])
            coarse_slope = np.concatenate([coarse_slope, c_s])
            coarse_first = np.concatenate([coarse_first, c_first])
            coarse_last = np.concatenate([coarse_last, c_last])
        a, b, owner, steps, depth = new_a, new_b, new_owner, new_steps, new_depth
        prev, best, stalls, fresh = new_prev, new_best, new_stalls, new_fresh
    pa = np.concatenate(done_a)
    pb = np.concatenate(done_b)
    po = np.concatenate(done_owner)
    pf = np.concatenate(done_f)
    pe = np.concatenate(done_err)
    ps = np.concatenate(done_steps)
    order = np.lexsort((pa, po))
    pa, pb, po, pf, pe = pa[order], pb[order], po[order], pf[order], pe[order]
    counts = np.bincount(po, minlength=K)
    factors = np.empty((K,) + pf.shape[1:])
    single = counts == 1
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    factors[single] = pf[first[single]]
    for i in np.nonzero(~single)[0]:
        prod = pf[first[i]]
        for j in range(first[i] + 1, first[i] + counts[i]):
            prod = pf[j] @ prod
        factors[i] = prod
    interval_errors = np.bincount(po, weights=pe, minlength=K)
    refined = np.concatenate([pa, pb[-1:]])
    return TransitionFactors(
        grid, factors, int(np.max(ps)), float(np.max(interval_errors)), refined, interval_errors
    )

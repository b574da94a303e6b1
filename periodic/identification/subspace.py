r"""Periodic subspace identification (Verhaegen & Yu 1995; Brillante et al. 2016, eqs 3.1--3.7).

Model (DESIGN.md conventions, k = 0..N-1, indices mod N)::

    x_{t+1} = A_k x_t + B_k u_t,      y_t = C_k x_t + D_k u_t,      k = (phase + t) mod N

The data are one or several records ``(u, y)``, arrays of shape (samples, m) and
(samples, p) whose first sample is at phase k = ``phase`` (0 unless given).

Algorithm (per phase k, with horizon s):

1. **Hankel matrices (3.2)--(3.3).**  Every sample t of every record with
   :math:`(\mathrm{phase} + t) \bmod N = k` and :math:`t + s \le` record length gives one
   row of

   .. math::

       U_{k,s} = \begin{bmatrix} u_t^T & u_{t+1}^T & \cdots & u_{t+s-1}^T \\
                                 u_{t+N}^T & \cdots & & u_{t+N+s-1}^T \\
                                 \vdots & & & \vdots \end{bmatrix}, \qquad
       Y_{k,s} \text{ likewise with } y,

   so that :math:`Y_{k,s} = X_k \mathcal O_k^T + U_{k,s} \mathcal T_k^T` with the states
   :math:`X_k` at phase k, the extended observability matrix
   :math:`\mathcal O_k = [C_k;\ C_{k+1}A_k;\ \dots;\ C_{k+s-1}A_{k+s-2}\cdots A_k]` and the
   block lower-triangular Toeplitz matrix :math:`\mathcal T_k` of Markov parameters.
2. **RQ step (3.4).**  :math:`[U_{k,s}\ Y_{k,s}] = [Q_{1k}\ Q_{2k}]
   \begin{bmatrix}R_{11k} & R_{12k}\\ 0 & R_{22k}\end{bmatrix}`; then
   :math:`Q_{2k}R_{22k}` is the part of :math:`Y_{k,s}` orthogonal to the inputs, equal to
   :math:`\Pi^\perp X_k\mathcal O_k^T` without noise, so the row space of
   :math:`R_{22k}` is the column space of :math:`\mathcal O_k`.
3. **SVD (3.5)--(3.6).**  :math:`R_{22k} = U_k\Sigma_kV_k^T`; :math:`\hat{\mathcal O}_k`
   = the first n columns of :math:`V_k` (orthonormal: the state basis at phase k).  The
   order n is, unless given, the largest gap of :math:`\log(\sigma_i/\sigma_1)` averaged
   over k, values below :math:`10^{-8}\sigma_1` counting as zero.  The default horizon s
   is the one that can reveal the largest order, :math:`\max_s \min((s-1)p,\ M_s - sm - 1)`
   with :math:`M_s` the fewest windows per phase (s p capped near 60).
4. **A_k, C_k with consistent coordinates.**  :math:`C_k` = the first p rows of
   :math:`\hat{\mathcal O}_k`, and :math:`A_k` solves, in least squares,
   :math:`\hat{\mathcal O}_{k+1}^{\uparrow} A_k = \hat{\mathcal O}_k^{\downarrow}`
   (first / last s-1 block rows), with :math:`\hat{\mathcal O}_N = \hat{\mathcal O}_0`
   (periodicity, the paper's :math:`O_{N+1} = O_1`).  Because :math:`A_k` maps the basis
   chosen at k to the basis chosen at k+1, the model is a proper periodic system in one
   coordinate system and can be used directly for design.
5. **B_k, D_k (3.7).**  With A and C fixed, the outputs are linear in
   :math:`\operatorname{vec}B_k`, :math:`\operatorname{vec}D_k` and one initial state per
   record.  :math:`\min \sum_t\|y_t - \hat y_t\|^2` is solved with the rows of the
   regression streamed in chunks (bounded memory) into block normal equations: D is
   eliminated exactly phase by phase, B and the initial states follow from a scaled
   Cholesky factorization, refined by corrected semi-normal equations when the condition
   requires it (:func:`_input_matrices`).  ``feedthrough=False`` forces D = 0 (Brillante et al. 2016,
   eq. 3.1).

Data sampled faster than the model (Brillante et al. 2016: 140 -> 28 samples per revolution) are
decimated first: ``period`` is the number of samples per period *in the data* and
``decimate`` the integer factor, so the model has ``period // decimate`` steps per period.
The anti-alias filter is a zero-phase linear-phase FIR low-pass, the same on u and y: a
Kaiser window design (:func:`scipy.signal.kaiserord`, :func:`scipy.signal.firwin`) with
passband ripple and stopband gain of 1e-4 (80 dB), passband up to 0.6 and stopband from
0.95 of the new Nyquist frequency (145 taps for a factor 5), applied by
:func:`scipy.signal.resample_poly` so that each kept sample is the filter output centred
on it.  The model-rate samples at either end of a record whose filter window runs off the
record (15 for a factor 5) are dropped; the phase of the first kept sample is tracked.
The filter is the identity to 1e-4 on the passband, so it preserves the input--output
relation of the periodic system for signals band-limited to 0.6 of the new Nyquist
frequency (the paper's 6/rev excitation, responses to about 8/rev at 28/rev); beyond the
passband a filter does not commute with a time-varying system, and no decimation is
exact.  The Floquet multipliers do not depend on the sampling rate and are the quantity
to compare with the fast model.

Ordinary MOESP (the scheme above) is consistent for white output noise of equal variance
on all output channels; coloured noise or noise whose variance differs between channels
biases :math:`\hat{\mathcal O}_k` (scale the outputs to equal noise levels first).

References
----------
M. Verhaegen and X. Yu, "A class of subspace model identification algorithms to identify
periodically and arbitrarily time-varying systems", Automatica 31(2):201--216, 1995.
M. Verhaegen and P. Dewilde, "Subspace model identification, Part 1: the output-error
state-space model identification class of algorithms", Int. J. Control 56(5), 1992.
Brillante, Morandini, Mantegazza, The Aeronautical Journal 120 (2016), Sec. 3.1.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, NamedTuple, Sequence, Union

import numpy as np
import scipy.linalg as sla
import scipy.linalg.lapack as lapack
import scipy.signal as sig

from periodic.errors import InvalidArgumentError, NumericalError
from periodic.analysis.floquet import floquet
from periodic.systems import DiscretePeriodicSystem

__all__ = [
    "IdentificationResult",
    "OutputFit",
    "RecordSet",
    "identify",
    "validate",
    "load_records",
    "save_model",
    "plot_singular_values",
]

ArrayOrRecords = Union[np.ndarray, Sequence[np.ndarray]]

# Largest order the default horizon is sized to reveal (it bounds s p).
_MAX_AUTO_ORDER = 60
# Relative size of the smallest R11 diagonal entry below which the input is declared
# not persistently exciting at a phase.
_EXCITATION_TOL = 1e-10
# Singular values below this fraction of the largest count as zero in the order choice.
_ORDER_FLOOR = 1e-8
# Rows of the B/D regression generated per chunk (bounds the memory).
_CHUNK_ROWS = 4096
# Normal equations of the B/D least squares are refined when cond^2 * eps exceeds this,
# with at most this many extra passes over the data.
_NORMAL_EQUATIONS_TOL = 1e-10
_REFINEMENT_PASSES = 3
# FIR anti-alias filter: passband edge, stopband edge (fractions of the new Nyquist
# frequency) and stopband attenuation / passband ripple in dB.
_FIR_PASS = 0.6
_FIR_STOP = 0.95
_FIR_DB = 80.0


@dataclass(frozen=True)
class OutputFit:
    r"""Normalized output error of a model on data.

    Attributes
    ----------
    error : float
        :math:`\|Y - \hat Y\|_F / \|Y\|_F` over all records and channels (0 = perfect).
    per_channel : ndarray, shape (p,)
        The same per output channel: :math:`\|y_c - \hat y_c\|_2 / \|y_c\|_2`.
    initial_states : ndarray, shape (records, n)
        Initial states estimated by least squares (one per record), used for
        :math:`\hat Y`.
    """

    error: float
    per_channel: np.ndarray
    initial_states: np.ndarray


@dataclass(frozen=True)
class IdentificationResult:
    """Result of :func:`identify`.

    Attributes
    ----------
    system : DiscretePeriodicSystem
        The identified model (period N at the model rate), in one consistent state basis.
    order : int
        Its state dimension n (chosen from the singular-value gap unless given).
    singular_values : tuple of ndarray
        ``singular_values[k]`` = singular values of :math:`R_{22k}` (eq. 3.5), decreasing.
    horizon : int
        The Hankel depth s.
    fit : OutputFit
        Normalized output error on the identification data (at the model rate).
    validation : OutputFit or None
        The same on the held-out records, when given.
    decimate : int
        Decimation factor applied to the data (1 = none).
    """

    system: DiscretePeriodicSystem
    order: int
    singular_values: tuple
    horizon: int
    fit: OutputFit
    validation: OutputFit | None
    decimate: int

    def as_dict(self) -> dict:
        """JSON-ready summary: the ``pstudio identify --json`` keys except ``model``.

        ``singular_values`` is a list (per k) of lists; ``fit`` is the normalized output
        error on the data; ``validation_fit`` the same on held-out data (or None);
        ``floquet`` is :meth:`periodic.analysis.floquet.FloquetResult.to_dict` of the model.
        """
        return {
            "order": self.order,
            "period": self.system.period,
            "horizon": self.horizon,
            "decimate": self.decimate,
            "singular_values": [[float(v) for v in s] for s in self.singular_values],
            "fit": self.fit.error,
            "fit_per_channel": [float(v) for v in self.fit.per_channel],
            "validation_fit": None if self.validation is None else self.validation.error,
            "floquet": floquet(self.system).to_dict(),
        }


#: LAPACK's 1-norm condition estimate of a triangular matrix (in SciPy from 1.15 on).
_TRCON = getattr(lapack, "dtrcon", None)


def _triangular_rcond(L: np.ndarray) -> float:
    r"""Reciprocal 1-norm condition number of the lower triangle of ``L``.

    LAPACK ``dtrcon`` where SciPy has it (>= 1.15); on older SciPy the exact value
    :math:`1/(\|L\|_1\|L^{-1}\|_1)` from the triangular inverse (O(n^3), like the
    Cholesky factorization it follows; the estimate is within a small factor of it).
    """
    if _TRCON is not None:
        return float(_TRCON(L, norm="1", uplo="L")[0])
    low = np.tril(L)
    inverse = sla.solve_triangular(low, np.eye(low.shape[0]), lower=True, check_finite=False)
    return float(1.0 / (np.linalg.norm(low, 1) * np.linalg.norm(inverse, 1)))

class RecordSet(NamedTuple):
    """Records read by :func:`load_records`: ``u, y, phase = load_records(path)``."""

    u: list
    y: list
    phase: list


class _Record(NamedTuple):
    u: np.ndarray
    y: np.ndarray
    phase: int


# ---------------------------------------------------------------------------------------
# Argument checking
# ---------------------------------------------------------------------------------------


def _as_int(name: str, value, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InvalidArgumentError(name, f"must be an integer, got {value!r}")
    if value < low:
        raise InvalidArgumentError(name, f"must be at least {low}, got {value}")
    return int(value)


def _as_signal(name: str, value) -> np.ndarray:
    try:
        arr = np.asarray(value)
    except Exception as exc:
        raise InvalidArgumentError(name, f"cannot be read as an array ({exc})") from None
    if arr.dtype == object or not (np.issubdtype(arr.dtype, np.number) or arr.dtype == bool):
        raise InvalidArgumentError(name, "must be a numeric array")
    if np.iscomplexobj(arr):
        raise InvalidArgumentError(name, "must be real")
    arr = arr.astype(float)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.ndim != 2:
        raise InvalidArgumentError(name, f"must have shape (samples, channels), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = int(np.argwhere(~np.isfinite(arr))[0, 0])
        raise InvalidArgumentError(name, f"contains NaN or inf (first at sample {bad})")
    return arr


def _records(u, y, phase, period: int, *, uname: str = "u", yname: str = "y", pname: str = "phase") -> list[_Record]:
    """Validate one record or a list of records; returns them with their phases."""
    single = isinstance(u, np.ndarray) or not isinstance(u, (list, tuple))
    if single != (isinstance(y, np.ndarray) or not isinstance(y, (list, tuple))):
        raise InvalidArgumentError(yname, f"must be a list of records exactly when {uname} is")
    us, ys = ([u], [y]) if single else (list(u), list(y))
    if len(us) == 0:
        raise InvalidArgumentError(uname, "holds no record")
    if len(ys) != len(us):
        raise InvalidArgumentError(yname, f"has {len(ys)} records, {uname} has {len(us)}")
    if phase is None:
        phases = [0] * len(us)
    elif isinstance(phase, (list, tuple, np.ndarray)):
        phases = list(phase)
        if len(phases) != len(us):
            raise InvalidArgumentError(pname, f"gives {len(phases)} phases for {len(us)} records")
    else:
        phases = [phase] * len(us)
    out = []
    for i, (ui, yi, ph) in enumerate(zip(us, ys, phases)):
        tag = "" if single else f" (record {i})"
        ua, ya = _as_signal(uname, ui), _as_signal(yname, yi)
        if ua.shape[0] != ya.shape[0]:
            raise InvalidArgumentError(yname, f"has {ya.shape[0]} samples, {uname} has {ua.shape[0]}{tag}")
        ph = _as_int(pname, ph, 0)
        if ph >= period:
            raise InvalidArgumentError(pname, f"must lie in [0, {period}), got {ph}{tag}")
        if out and ua.shape[1] != out[0].u.shape[1]:
            raise InvalidArgumentError(
                uname, f"record {i} has {ua.shape[1]} channels, record 0 has {out[0].u.shape[1]}"
            )
        if out and ya.shape[1] != out[0].y.shape[1]:
            raise InvalidArgumentError(
                yname, f"record {i} has {ya.shape[1]} channels, record 0 has {out[0].y.shape[1]}"
            )
        out.append(_Record(ua, ya, ph))
    if out[0].u.shape[1] == 0:
        raise InvalidArgumentError(uname, "has no input channel")
    if out[0].y.shape[1] == 0:
        raise InvalidArgumentError(yname, "has no output channel")
    return out


def _antialias_taps(q: int) -> tuple[np.ndarray, int]:
    """Kaiser-window FIR low-pass for decimation by q, and its half length in model samples."""
    numtaps, beta = sig.kaiserord(_FIR_DB, (_FIR_STOP - _FIR_PASS) / q)
    numtaps += 1 - numtaps % 2  # odd: a symmetric filter with an integer delay
    taps = sig.firwin(numtaps, 0.5 * (_FIR_PASS + _FIR_STOP) / q, window=("kaiser", beta))
    return taps, -(-(numtaps // 2) // q)


def _decimated(records: list[_Record], q: int, N: int, antialias: bool, name: str = "u") -> list[_Record]:
    """Records at the model rate: the data samples whose data-rate phase is a multiple of q.

    With ``antialias`` the zero-phase FIR low-pass of the module docstring is applied
    first, and the samples at either end whose filter window leaves the record are
    dropped.
    """
    if q == 1:
        return records
    taps, trim = _antialias_taps(q) if antialias else (None, 0)
    out = []
    for i, r in enumerate(records):
        first = (-r.phase) % q
        if antialias:
            u = sig.resample_poly(r.u[first:], 1, q, axis=0, window=taps)
            y = sig.resample_poly(r.y[first:], 1, q, axis=0, window=taps)
        else:
            u, y = r.u[first::q], r.y[first::q]
        if u.shape[0] <= 2 * trim:
            raise InvalidArgumentError(
                name, f"record {i} ({r.u.shape[0]} samples) is too short to decimate by {q} with anti-alias filtering"
            )
        stop = u.shape[0] - trim
        out.append(_Record(u[trim:stop], y[trim:stop], ((r.phase + first) // q + trim) % N))
    return out


# ---------------------------------------------------------------------------------------
# Subspace step: Hankel matrices, RQ, SVD (eqs 3.2-3.6)
# ---------------------------------------------------------------------------------------


def _window_starts(records: list[_Record], N: int, k: int, s: int) -> list[np.ndarray]:
    """Per record, the sample indices t at phase k whose window t..t+s-1 fits."""
    starts = []
    for r in records:
        first = (k - r.phase) % N
        starts.append(np.arange(first, r.u.shape[0] - s + 1, N))
    return starts


def _window_count(records: list[_Record], N: int, s: int) -> int:
    """Fewest Hankel rows over the phases k for depth s."""
    return min(sum(len(t) for t in _window_starts(records, N, k, s)) for k in range(N))


def _hankel(records: list[_Record], N: int, k: int, s: int) -> tuple[np.ndarray, np.ndarray]:
    """The matrices U_{k,s}, Y_{k,s} of eqs (3.2)-(3.3): one row per window."""
    lags = np.arange(s)
    U, Y = [], []
    for r, t in zip(records, _window_starts(records, N, k, s)):
        idx = t[:, None] + lags[None, :]
        U.append(r.u[idx].reshape(len(t), -1))
        Y.append(r.y[idx].reshape(len(t), -1))
    return np.concatenate(U), np.concatenate(Y)


def _largest_order(rows: int, s: int, m: int, p: int, slack: int) -> int:
    r"""Largest order that depth s and ``rows`` Hankel rows per phase support.

    The shift step needs :math:`(s-1)p \ge n`; the RQ step needs more rows than the
    :math:`sm + n` dimensions of inputs and states, plus ``slack`` (1 when the order is
    to be read from a gap, which needs a singular value after the n-th).
    """
    return min((s - 1) * p, rows - s * m - slack, s * p - slack)


def _default_horizon(records: list[_Record], N: int, m: int, p: int, order: int | None) -> int:
    """Depth s maximizing the largest supported order (s p capped near _MAX_AUTO_ORDER)."""
    slack = 1 if order is None else 0
    target = _MAX_AUTO_ORDER if order is None else max(order, _MAX_AUTO_ORDER)
    best_s, best_n = 2, -1
    for s in range(2, 2 + -(-target // p)):
        n_max = _largest_order(_window_count(records, N, s), s, m, p, slack)
        if n_max > best_n:
            best_s, best_n = s, n_max
    if best_n < (1 if order is None else order):
        total = sum(r.u.shape[0] for r in records)
        raise InvalidArgumentError(
            "u",
            f"{total} samples in {len(records)} record(s) are too few for a period-{N} model"
            + (" of any order" if order is None else f" of order {order}")
            + ": every phase needs more than s*m + n windows of depth s, with (s-1)*p >= n",
        )
    return best_s


def _observability(records: list[_Record], N: int, s: int, m: int) -> tuple[list, list]:
    """Per phase k: right singular vectors V_k and singular values of R_{22k} (3.4-3.5)."""
    V, sv = [], []
    for k in range(N):
        U, Y = _hankel(records, N, k, s)
        R = np.linalg.qr(np.hstack([U, Y]), mode="r")
        d = np.abs(np.diag(R[: s * m, : s * m]))
        if d.size < s * m or d.min() <= _EXCITATION_TOL * max(d.max(), np.finfo(float).tiny):
            raise InvalidArgumentError(
                "u",
                f"is not persistently exciting at phase k={k} (the input windows of depth {s} are "
                "linearly dependent; an input that repeats every period, or is zero, cannot identify a periodic model)",
            )
        _, sigma, Vt = np.linalg.svd(R[s * m :, s * m :], full_matrices=False)
        if sigma[0] <= _EXCITATION_TOL * np.linalg.norm(Y) or not np.any(Y):
            raise InvalidArgumentError("y", f"shows no dynamic response to the inputs at phase k={k}")
        V.append(Vt.T)
        sv.append(sigma)
    return V, sv


def _select_order(sv: list[np.ndarray], n_max: int) -> int:
    r"""Order from the largest gap of the mean over k of :math:`\log(\sigma_i/\sigma_1)`.

    The gap after :math:`\sigma_n` is :math:`\log\sigma_n - \log\max(\sigma_{n+1},
    \epsilon\sigma_1)` with :math:`\epsilon` = ``_ORDER_FLOOR``: values below
    :math:`\epsilon\sigma_1` count as numerically zero, so the fine structure of
    near-exact data far below the signal (rounding, inter-sample effects of decimated
    data) does not compete with the gap that separates the signal from the rest.
    """
    length = min(len(s) for s in sv)
    logs = np.mean(
        [np.log(np.maximum(s[:length] / max(s[0], np.finfo(float).tiny), _ORDER_FLOOR)) for s in sv], axis=0
    )
    gaps = logs[:-1] - logs[1:]
    return int(np.argmax(gaps[:n_max])) + 1


def _state_matrices(V: list[np.ndarray], n: int, p: int) -> tuple[np.ndarray, np.ndarray]:
    r"""A_k, C_k from :math:`\hat{\mathcal O}_{k+1}^{\uparrow}A_k = \hat{\mathcal O}_k^{\downarrow}`,
    with :math:`\hat{\mathcal O}_N = \hat{\mathcal O}_0`."""
    N = len(V)
    O = [v[:, :n] for v in V]
    A = np.stack([np.linalg.lstsq(O[(k + 1) % N][:-p], O[k][p:], rcond=None)[0] for k in range(N)])
    C = np.stack([o[:p] for o in O])
    return A, C


# ---------------------------------------------------------------------------------------
# Output-error least squares for B_k, D_k (eq. 3.7)
# ---------------------------------------------------------------------------------------


def _regression_rows(
    A: np.ndarray, C: np.ndarray, records: list[_Record], consume: Callable[[np.ndarray, _Record, slice], None]
) -> None:
    r"""Stream the B/x0 part of the regression rows, chunk by chunk (bounded memory).

    With :math:`\theta = [\operatorname{vec}B_0, \dots, \operatorname{vec}B_{N-1},
    x_0^{(1)}, x_0^{(2)}, \dots]` (column-major vec, one initial state per record), the
    output at time t of phase k is :math:`y_t = Z_t\theta + D_k u_t` with
    :math:`Z_t = C_k G_t` and the state sensitivity :math:`G_t = \partial x_t/\partial\theta`,

    .. math::

        G_{t+1} = A_k G_t + [\,0 \cdots u_t^T\otimes I_n \cdots 0 \mid 0\,]
        \quad (\text{block of } B_k), \qquad G_0 = [\,0 \mid \cdots I_n \cdots\,].

    ``consume(Z, record, samples)`` receives Z of shape (samples, p, width).
    """
    N, n, _ = A.shape
    p = C.shape[1]
    m = records[0].u.shape[1]
    nb = N * n * m
    width = nb + len(records) * n
    # Entries of u_t^T (x) I_n inside G: rows i, columns k*n*m + j*n + i, values u_t[j].
    g_rows = np.repeat(np.arange(n), m)
    g_cols = np.tile(np.arange(m), n) * n + g_rows
    step = max(1, _CHUNK_ROWS // p)
    for i, r in enumerate(records):
        x0_cols = slice(nb + i * n, nb + (i + 1) * n)
        G = np.hstack([np.zeros((n, nb)), np.eye(n)])
        L = r.u.shape[0]
        for start in range(0, L, step):
            stop = min(L, start + step)
            Z = np.zeros((stop - start, p, width))
            with np.errstate(over="ignore", invalid="ignore"):
                for t in range(start, stop):
                    k = (r.phase + t) % N
                    CG = C[k] @ G
                    Z[t - start, :, :nb] = CG[:, :nb]
                    Z[t - start, :, x0_cols] = CG[:, nb:]
                    G = A[k] @ G
                    G[g_rows, k * n * m + g_cols] += np.tile(r.u[t], n)
            if not np.all(np.isfinite(Z)):
                raise NumericalError(
                    f"the output-error step for B_k, D_k overflowed after {stop} samples of record {i}: the "
                    f"identified A_k (order {n}) are strongly unstable; choose another order or horizon"
                )
            consume(Z, r, slice(start, stop))


def _phases(r: _Record, samples: slice, N: int):
    """(k, mask) for each phase k present in ``samples`` of the record."""
    phases = (r.phase + np.arange(samples.start, samples.stop)) % N
    for k in np.unique(phases):
        yield k, phases == k


class _NormalEquations:
    r"""Normal equations of :math:`\min\sum_t\|y_t - Z_t\theta - D_k u_t\|^2`, kept in blocks.

    :math:`H = \sum Z_t^TZ_t`, :math:`g = \sum Z_t^T y_t`; per phase k and channel c the
    D blocks :math:`H^{DD}_k = \sum_{t\in k} u_tu_t^T` (the same for every channel),
    :math:`H^{D\theta}_{kc} = \sum_{t\in k} u_t Z_{t,c}`, :math:`g^D_{kc} = \sum_{t\in k}
    u_t y_{t,c}`.  D is eliminated exactly (Schur complement
    :math:`H - \sum_{kc} H^{D\theta\,T}_{kc} (H^{DD}_k)^{-1} H^{D\theta}_{kc}`), so the
    Cholesky factorization has the size of :math:`\theta` only.
    """

    def __init__(self, N: int, m: int, p: int, width: int, feedthrough: bool):
        self.N, self.feedthrough = N, feedthrough
        self.H = np.zeros((width, width))
        self.g = np.zeros(width)
        self.HDt = np.zeros((N, p, m, width))
        self.HDD = np.zeros((N, m, m))
        self.gD = np.zeros((N, p, m))
        self.equations = 0

    def add(self, Z: np.ndarray, r: _Record, samples: slice) -> None:
        """Accumulate the products of a chunk of rows (``_regression_rows`` callback)."""
        F = Z.reshape(-1, Z.shape[2])
        y = r.y[samples]
        self.H += F.T @ F
        self.g += F.T @ y.reshape(-1)
        self.equations += F.shape[0]
        if self.feedthrough:
            u = r.u[samples]
            for k, sel in _phases(r, samples, self.N):
                self.HDD[k] += u[sel].T @ u[sel]
                self.HDt[k] += np.einsum("tj,tcw->cjw", u[sel], Z[sel])
                self.gD[k] += y[sel].T @ u[sel]

    def factor(self) -> float:
        """Factor the reduced system; return an estimate of the relative rounding error."""
        tiny = np.finfo(float).tiny
        H = self.H
        if self.feedthrough:
            d = np.linalg.eigvalsh(self.HDD)
            ratio = d[:, 0] / np.maximum(d[:, -1], tiny)
            if np.any(ratio <= _EXCITATION_TOL):
                k = int(np.argmin(ratio))
                raise NumericalError(f"D_{k} is not determined by the data: the inputs at phase {k} are dependent")
            self.Y = np.linalg.solve(self.HDD[:, None], self.HDt)
            rows = self.HDt.shape[0] * self.HDt.shape[1] * self.HDt.shape[2]
            H = H - self.HDt.reshape(rows, -1).T @ self.Y.reshape(rows, -1)
        diag = np.diag(H).copy()
        self.scale = np.sqrt(np.where(diag > 0, diag, 1.0))
        try:
            self.chol = sla.cho_factor(H / np.outer(self.scale, self.scale), lower=True, check_finite=False)
        except np.linalg.LinAlgError:
            raise NumericalError(
                f"B_k and the initial states are not determined by the data (singular normal equations, "
                f"{H.shape[0]} unknowns); excite every phase, or use longer/more records"
            ) from None
        rcond = _triangular_rcond(self.chol[0])
        # Forming the Schur complement cancels digits when D explains most of a column.
        cancellation = np.max(np.diag(self.H) / np.where(diag > 0, diag, np.inf))
        return np.finfo(float).eps * max(cancellation, 1.0) / max(rcond, tiny) ** 2

    def solve(self, g: np.ndarray, gD: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """theta and D (shape (N, p, m); zero without feedthrough) from right-hand sides."""
        if self.feedthrough:
            g = g - np.einsum("kcjw,kcj->w", self.Y, gD)
        theta = sla.cho_solve(self.chol, g / self.scale, check_finite=False) / self.scale
        if not self.feedthrough:
            return theta, np.zeros_like(gD)
        rhs = gD - np.einsum("kcjw,w->kcj", self.HDt, theta)
        return theta, np.linalg.solve(self.HDD[:, None], rhs[..., None])[..., 0]


def _residual_gradients(
    A: np.ndarray, C: np.ndarray, records: list[_Record], normal: _NormalEquations, theta: np.ndarray, D: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    r"""Right-hand sides :math:`\sum Z_t^T e_t` and :math:`\sum_{t\in k} u_t e_{t,c}` of the
    residuals :math:`e_t = y_t - Z_t\theta - D_k u_t` (rows generated again)."""
    g, gD = np.zeros_like(normal.g), np.zeros_like(normal.gD)
    N = normal.N

    def add(Z: np.ndarray, r: _Record, samples: slice) -> None:
        k = (r.phase + np.arange(samples.start, samples.stop)) % N
        e = r.y[samples] - Z @ theta - np.einsum("tcj,tj->tc", D[k], r.u[samples])
        g[...] += Z.reshape(-1, Z.shape[2]).T @ e.reshape(-1)
        if normal.feedthrough:
            u = r.u[samples]
            for phase, sel in _phases(r, samples, N):
                gD[phase] += e[sel].T @ u[sel]

    _regression_rows(A, C, records, add)
    return g, gD


def _input_matrices(
    A: np.ndarray, C: np.ndarray, records: list[_Record], feedthrough: bool
) -> tuple[np.ndarray, np.ndarray]:
    r"""B_k, D_k minimizing :math:`\sum_t\|y_t - \hat y_t\|^2` over B, D and the initial states.

    The rows (:func:`_regression_rows`) are streamed into block normal equations
    (:class:`_NormalEquations`: D eliminated exactly, then a scaled Cholesky factorization
    for B and the initial states): BLAS-3 products, several times faster than a
    Householder QR of the rows and much less slowed down on a shared machine.  Their
    relative error is about :math:`\kappa^2 u`; when the estimate exceeds
    ``_NORMAL_EQUATIONS_TOL`` the solution is refined by corrected semi-normal equations,
    :math:`(\theta, D) \leftarrow (\theta, D) + \text{solve}(\text{residual gradients})`
    with the rows generated again, until the correction stops shrinking (Björck,
    *Numerical Methods for Least Squares Problems*, SIAM 1996, Sec. 6.6.5).
    """
    N, n, _ = A.shape
    p, m = C.shape[1], records[0].u.shape[1]
    nb = N * n * m
    width = nb + len(records) * n
    normal = _NormalEquations(N, m, p, width, feedthrough)
    _regression_rows(A, C, records, normal.add)
    if normal.equations < width:
        raise InvalidArgumentError(
            "u", f"too few samples: {normal.equations} equations for {width} unknowns in B_k and the initial states"
        )
    error = normal.factor()
    theta, D = normal.solve(normal.g, normal.gD)
    if error > _NORMAL_EQUATIONS_TOL:
        previous = np.inf
        for _ in range(_REFINEMENT_PASSES):
            d_theta, d_D = normal.solve(*_residual_gradients(A, C, records, normal, theta, D))
            theta, D = theta + d_theta, D + d_D
            tiny = np.finfo(float).tiny
            size = max(
                np.linalg.norm(d_theta) / max(np.linalg.norm(theta), tiny),
                np.linalg.norm(d_D) / max(np.linalg.norm(D), tiny),
            )
            # Stop when negligible, or when it stops shrinking (the attainable accuracy).
            if size <= 1e-14 or size > 0.5 * previous:
                break
            previous = size
        if size > _NORMAL_EQUATIONS_TOL:
            raise NumericalError(
                f"the least squares for B_k is too ill-conditioned (rounding estimate {error:.1e}, last correction "
                f"{size:.1e}): the input does not excite the system enough at every phase"
            )
    return theta[:nb].reshape(N, m, n).transpose(0, 2, 1), D


# ---------------------------------------------------------------------------------------
# Simulation and fit
# ---------------------------------------------------------------------------------------


def _responses(system: DiscretePeriodicSystem, r: _Record) -> tuple[np.ndarray, np.ndarray]:
    r"""Forced response from x = 0, and the free-response matrix :math:`C_k\Phi(t, 0)`."""
    A, B, C, D = system.A, system.B, system.C, system.D
    N, n = system.period, system.n_states
    L, p = r.y.shape
    forced = np.empty((L, p))
    free = np.empty((L, p, n))
    x = np.zeros(n)
    Phi = np.eye(n)
    for t in range(L):
        k = (r.phase + t) % N
        forced[t] = C[k] @ x + D[k] @ r.u[t]
        free[t] = C[k] @ Phi
        x = A[k] @ x + B[k] @ r.u[t]
        Phi = A[k] @ Phi
    return forced, free.reshape(L * p, n)


def _fit(system: DiscretePeriodicSystem, records: list[_Record]) -> OutputFit:
    err2 = np.zeros(system.n_outputs)
    ref2 = np.zeros(system.n_outputs)
    x0s = []
    for r in records:
        with np.errstate(over="ignore", invalid="ignore"):
            forced, free = _responses(system, r)
        if not (np.all(np.isfinite(forced)) and np.all(np.isfinite(free))):
            raise NumericalError(f"the model response overflows over {r.y.shape[0]} samples: the model is unstable")
        x0 = np.linalg.lstsq(free, (r.y - forced).reshape(-1), rcond=None)[0]
        e = r.y - forced - (free @ x0).reshape(r.y.shape)
        err2 += np.sum(e**2, axis=0)
        ref2 += np.sum(r.y**2, axis=0)
        x0s.append(x0)
    safe = np.where(ref2 > 0, ref2, 1.0)
    total = float(np.sqrt(err2.sum() / ref2.sum())) if ref2.sum() > 0 else float(np.sqrt(err2.sum()))
    return OutputFit(total, np.sqrt(err2 / safe), np.array(x0s))


def validate(model: DiscretePeriodicSystem, u: ArrayOrRecords, y: ArrayOrRecords, *, phase=None) -> OutputFit:
    r"""Normalized output error of a periodic model on (held-out) records.

    The initial state of each record is estimated by least squares, then

    .. math::

        e = \frac{\|Y - \hat Y\|_F}{\|Y\|_F}, \qquad
        \hat y_t = C_k\Phi(t, 0)\hat x_0 + \sum_{\tau<t} C_k\Phi(t, \tau+1)B_{k_\tau}u_\tau + D_k u_t.

    Parameters
    ----------
    model : DiscretePeriodicSystem
    u, y : array_like, shape (samples, m) and (samples, p), or lists of such records
        Data at the model rate.
    phase : int or sequence of int, optional
        Phase k of the first sample of each record (default 0).

    Returns
    -------
    OutputFit
    """
    if not isinstance(model, DiscretePeriodicSystem):
        raise InvalidArgumentError("model", f"must be a DiscretePeriodicSystem, got {type(model).__name__}")
    records = _records(u, y, phase, model.period)
    if records[0].u.shape[1] != model.n_inputs:
        raise InvalidArgumentError("u", f"has {records[0].u.shape[1]} channels, the model has {model.n_inputs} inputs")
    if records[0].y.shape[1] != model.n_outputs:
        raise InvalidArgumentError(
            "y", f"has {records[0].y.shape[1]} channels, the model has {model.n_outputs} outputs"
        )
    return _fit(model, records)


# ---------------------------------------------------------------------------------------
# Public entry point
# ---------------------------------------------------------------------------------------


def identify(
    u: ArrayOrRecords,
    y: ArrayOrRecords,
    period: int,
    order: int | None = None,
    *,
    horizon: int | None = None,
    decimate: int | None = None,
    antialias: bool = True,
    phase=None,
    feedthrough: bool = True,
    validation: tuple | None = None,
) -> IdentificationResult:
    r"""Identify a discrete periodic state-space model from input/output records.

    Periodic ordinary MOESP (Verhaegen & Yu 1995), as in Brillante et al. 2016, Sec. 3.1: per phase k
    the Hankel matrices (3.2)--(3.3) over all periods and records, the RQ factorization
    (3.4), the observability matrix from the SVD of :math:`R_{22k}` (3.5)--(3.6), A_k and
    C_k from the shifted observability matrices with :math:`\mathcal O_N = \mathcal O_0`,
    and B_k, D_k by output-error least squares (3.7).  See the module docstring for the
    equations.

    Parameters
    ----------
    u, y : array_like, shape (samples, m) and (samples, p), or lists of such records
        Inputs and outputs (1-D arrays are one channel; a list or tuple of arrays is
        several records).  Records may have different lengths and need not hold whole
        periods; the inputs must not repeat every period (the input windows at a phase
        must be linearly independent).
    period : int
        Samples per period *in the data* (before decimation).
    order : int, optional
        State dimension n; default: the largest gap of the singular values.
    horizon : int, optional
        Hankel depth s (block rows); default: the s that reveals the largest order, i.e.
        maximizes :math:`\min((s-1)p,\ M - sm - 1)` over the M windows per phase.
    decimate : int, optional
        Keep every ``decimate``-th sample (it must divide ``period``); the model then has
        ``period // decimate`` steps per period.
    antialias : bool
        Low-pass u and y before decimating (zero-phase FIR; module docstring).  Turn it
        off only for inputs that are piecewise constant at the model rate.
    phase : int or sequence of int, optional
        Phase (data-rate sample index in the period) of the first sample of each record;
        default 0.
    feedthrough : bool
        Estimate D_k (default); ``False`` forces D = 0 (Brillante et al. 2016, eq. 3.1).
    validation : tuple, optional
        Held-out data ``(u, y)`` or ``(u, y, phase)``, same layout and rate as ``u, y``;
        its fit goes to :attr:`IdentificationResult.validation`.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    InvalidArgumentError
        NaN/inf, inconsistent channel counts or lengths, a decimation factor that does
        not divide the period, too few samples for the Hankel depth, an input that is
        not persistently exciting; the message names the argument.
    NumericalError
        B_k, D_k not determined by the data.

    Examples
    --------
    >>> import numpy as np
    >>> from periodic import DiscretePeriodicSystem
    >>> rng = np.random.default_rng(0)
    >>> N, n = 4, 2
    >>> A = 0.5 * rng.standard_normal((N, n, n))
    >>> true = DiscretePeriodicSystem(A, rng.standard_normal((N, n, 1)), rng.standard_normal((N, 2, n)))
    >>> u = rng.standard_normal((400, 1))
    >>> x, y = np.zeros(n), np.empty((400, 2))
    >>> for t in range(400):
    ...     y[t] = true.C[t % N] @ x
    ...     x = true.A[t % N] @ x + true.B[t % N] @ u[t]
    >>> res = identify(u, y, N)
    >>> res.order, res.fit.error < 1e-9
    (2, True)
    """
    period = _as_int("period", period, 1)
    q = 1 if decimate is None else _as_int("decimate", decimate, 1)
    if period % q:
        raise InvalidArgumentError("decimate", f"{q} does not divide the period of {period} samples")
    N = period // q
    records = _decimated(_records(u, y, phase, period), q, N, antialias)
    m, p = records[0].u.shape[1], records[0].y.shape[1]
    if order is not None:
        order = _as_int("order", order, 1)
    if horizon is None:
        s = _default_horizon(records, N, m, p, order)
    else:
        s = _as_int("horizon", horizon, 2)
        supported = _largest_order(_window_count(records, N, s), s, m, p, 1 if order is None else 0)
        if supported < (1 if order is None else order):
            raise InvalidArgumentError(
                "horizon",
                f"depth {s} leaves {_window_count(records, N, s)} windows per phase and (s-1)*p = {(s - 1) * p}: "
                + ("no order can be read from them" if order is None else f"too few for order {order}"),
            )
    held_out = None
    if validation is not None:
        if not isinstance(validation, tuple) or len(validation) not in (2, 3):
            raise InvalidArgumentError("validation", "must be a tuple (u, y) or (u, y, phase)")
        vph = validation[2] if len(validation) == 3 else None
        held_out = _records(
            validation[0], validation[1], vph, period, uname="validation", yname="validation", pname="validation"
        )
        held_out = _decimated(held_out, q, N, antialias, "validation")
        if held_out[0].u.shape[1] != m or held_out[0].y.shape[1] != p:
            raise InvalidArgumentError("validation", f"must have {m} input and {p} output channels like u, y")
    n_max = _largest_order(_window_count(records, N, s), s, m, p, 1)
    V, sv = _observability(records, N, s, m)
    n = _select_order(sv, n_max) if order is None else order
    A, C = _state_matrices(V, n, p)
    B, D = _input_matrices(A, C, records, feedthrough)
    system = DiscretePeriodicSystem(A, B, C, D)
    validation_fit = None if held_out is None else _fit(system, held_out)
    return IdentificationResult(system, n, tuple(sv), s, _fit(system, records), validation_fit, q)


# ---------------------------------------------------------------------------------------
# Files and plots
# ---------------------------------------------------------------------------------------


def load_records(path: Union[str, os.PathLike]) -> RecordSet:
    """Read identification records from an ``.npz`` file (``allow_pickle=False``).

    Layouts: ``u`` and ``y`` (one record), or ``u0, y0, u1, y1, ...`` (several records,
    numbered from 0 without gaps); arrays of shape (samples, channels) or (samples,).
    Optional ``phase`` (one record) or ``phase0, phase1, ...``: the phase of the first
    sample (default 0).

    Returns
    -------
    RecordSet
        ``u, y, phase = load_records(path)``, ready for ``identify(u, y, N, phase=phase)``.

    Raises
    ------
    InvalidArgumentError
        (argument ``path``) missing or unreadable file, unknown or unpaired keys, object
        arrays, wrong dimensions.
    """
    p = Path(path)
    if not p.is_file():
        raise InvalidArgumentError("path", f"no such file: {p}")
    try:
        data = np.load(p, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise InvalidArgumentError("path", f"{p} cannot be read as an .npz file ({exc})") from None
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise InvalidArgumentError(
            "path", f"{p} holds a single array; expected an .npz with keys u, y (or u0, y0, ...)"
        )
    with data:
        keys = set(data.files)

        def read(key: str, ndims: tuple) -> np.ndarray:
            try:
                arr = data[key]
            except ValueError as exc:
                raise InvalidArgumentError("path", f"{p}: key {key!r} cannot be read without pickle ({exc})") from None
            if arr.ndim not in ndims or not np.issubdtype(arr.dtype, np.number):
                raise InvalidArgumentError(
                    "path",
                    f"{p}: key {key!r} must be a numeric array with {ndims} dimensions, got {arr.dtype} {arr.shape}",
                )
            return arr

        if keys & {"u", "y"}:
            expected = {"u", "y"} | ({"phase"} & keys)
            count, names = 1, [("u", "y", "phase")]
        else:
            idx = sorted(int(k[1:]) for k in keys if k[:1] in "uy" and k[1:].isdigit())
            count = len(set(idx))
            names = [(f"u{i}", f"y{i}", f"phase{i}") for i in range(count)]
            expected = {a for trio in names for a in trio[:2]} | {trio[2] for trio in names if trio[2] in keys}
        if count == 0 or keys != expected:
            problems = sorted(keys ^ expected) if count else []
            raise InvalidArgumentError(
                "path",
                f"{p}: expected keys u, y (one record) or u0, y0, u1, y1, ... (numbered from 0), "
                "optional phase/phaseK; "
                + (f"missing or unexpected: {problems}" if problems else f"found {sorted(keys)}"),
            )
        us, ys, phases = [], [], []
        for uk, yk, pk in names:
            us.append(read(uk, (1, 2)))
            ys.append(read(yk, (1, 2)))
            value = float(read(pk, (0,))) if pk in keys else 0.0
            if not value.is_integer():
                raise InvalidArgumentError("path", f"{p}: key {pk!r} must be an integer phase, got {value}")
            phases.append(int(value))
    return RecordSet(us, ys, phases)


def save_model(system: DiscretePeriodicSystem, path: Union[str, os.PathLike]) -> Path:
    """Write a discrete periodic model as an ``.npz`` with keys A, B, C, D (shapes (N, rows, cols)).

    The file is written to a temporary name and renamed, so a reader never sees a partial
    file; it is written exactly at ``path`` (no suffix is added).  Returns the path.
    """
    if not isinstance(system, DiscretePeriodicSystem):
        raise InvalidArgumentError("system", f"must be a DiscretePeriodicSystem, got {type(system).__name__}")
    target = Path(path)
    fd, tmp = tempfile.mkstemp(dir=target.parent, suffix=".npz.tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, A=system.A, B=system.B, C=system.C, D=system.D)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def plot_singular_values(
    result: IdentificationResult, path: Union[str, os.PathLike], *, steps: Sequence[int] | None = (0,)
) -> Path:
    r"""Plot the singular values of :math:`R_{22k}` (like Brillante et al. 2016, Fig. 3.2) to a PNG.

    Parameters
    ----------
    result : IdentificationResult
    path : str or path-like
        Output file (PNG).
    steps : sequence of int or None
        Phases k to draw (default k = 0, as in the paper); ``None`` draws every k.

    Uses the Agg canvas directly (no pyplot, no global backend change).  Returns the path.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    N = len(result.singular_values)
    ks = range(N) if steps is None else list(steps)
    for k in ks:
        if not 0 <= k < N:
            raise InvalidArgumentError("steps", f"phase {k} is not in [0, {N})")
    fig = Figure(figsize=(6.0, 4.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for k in ks:
        s = result.singular_values[k]
        ax.semilogy(np.arange(1, s.size + 1), s, "o-", ms=3, lw=1, label=f"k = {k}" if len(ks) <= 8 else None)
    ax.axvline(result.order + 0.5, color="gray", ls="--", label=f"order {result.order}")
    ax.set_xlabel("index i")
    ax.set_ylabel(r"$\sigma_i(R_{22k})$")
    ax.set_title(f"Singular values, horizon s = {result.horizon}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    return Path(path)

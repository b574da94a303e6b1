"""Periodic state-space models: discrete (period N), continuous (period T), mechanical.

Conventions (DESIGN.md), fixed for the whole studio:

* Discrete time, k = 0..N-1, indices mod N (shift ``sigma X_k = X_{k+1 mod N}``)::

      x_{k+1} = A_k x_k + B_k u_k,      y_k = C_k x_k + D_k u_k

  Periodic matrices are arrays of shape ``(N, rows, cols)``.
* Continuous time, period T::

      dx/dt = A(t) x + B(t) u,          y = C(t) x + D(t) u

  Periodic matrices are callables ``t -> (rows, cols)`` that may also be called with
  an array of times (returning ``(len(t), rows, cols)``), or constant arrays.
* Generalized plants are partitioned as in python-control's ``h2syn``: the last
  ``ncon`` inputs are controls u (the others disturbances w), the last ``nmeas``
  outputs are measurements y (the others performance outputs z).  ``nmeas = 0`` with
  ``ncon > 0`` means state feedback.
* A missing B is "no inputs", a missing C is "full-state output", a missing D is zero.

Construction validates shapes, finiteness and periodicity and raises
:class:`~periodic.errors.InvalidArgumentError` naming the argument.  Objects are
immutable: their arrays are read-only copies.
"""

from __future__ import annotations

from typing import Callable, Union

import numpy as np

from periodic.errors import InvalidArgumentError
from periodic.linalg.monodromy import reduce_breakpoints

__all__ = [
    "DiscretePeriodicSystem",
    "ContinuousPeriodicSystem",
    "MechanicalSystem",
    "PeriodicFunction",
]

ArrayFunction = Callable[[Union[float, np.ndarray]], np.ndarray]


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


def _as_real_array(name: str, value) -> np.ndarray:
    try:
        arr = np.asarray(value)
    except Exception as exc:  # ragged nested lists and the like
        raise InvalidArgumentError(name, f"cannot be read as an array ({exc})") from None
    if arr.dtype == object:
        raise InvalidArgumentError(name, "must be a numeric array, not a ragged/object array")
    if np.iscomplexobj(arr):
        if np.any(np.imag(arr) != 0):
            raise InvalidArgumentError(name, "must be real")
        arr = np.real(arr)
    try:
        arr = arr.astype(float)
    except (TypeError, ValueError):
        raise InvalidArgumentError(name, "must be numeric") from None
    if not np.all(np.isfinite(arr)):
        raise InvalidArgumentError(name, "contains NaN or inf")
    return arr


def _check_partition(ncon: int, nmeas: int, m: int, p: int) -> tuple[int, int]:
    for label, value, limit in (("ncon", ncon, m), ("nmeas", nmeas, p)):
        if isinstance(value, bool) or int(value) != value:
            raise InvalidArgumentError(label, f"must be an integer, got {value!r}")
        if not 0 <= int(value) <= limit:
            raise InvalidArgumentError(label, f"must lie in [0, {limit}], got {value}")
    return int(ncon), int(nmeas)


class _PartitionMixin:
    """Accessors for the w/u input and z/y output partition of a generalized plant."""

    ncon: int
    nmeas: int

    @property
    def n_states(self) -> int:
        return self._n

    @property
    def n_inputs(self) -> int:
        return self._m

    @property
    def n_outputs(self) -> int:
        return self._p

    @property
    def n_disturbances(self) -> int:
        """Number of disturbance inputs w (the first inputs)."""
        return self._m - self.ncon

    @property
    def n_performance(self) -> int:
        """Number of performance outputs z (the first outputs)."""
        return self._p - self.nmeas

    @property
    def is_generalized_plant(self) -> bool:
        return self.ncon > 0


class DiscretePeriodicSystem(_PartitionMixin):
    r"""Discrete-time periodic system of period N.

    .. math::

        x_{k+1} = A_k x_k + B_k u_k, \qquad y_k = C_k x_k + D_k u_k,
        \qquad A_{k+N} = A_k .

    Parameters
    ----------
    A : array_like, shape (N, n, n) or (n, n)
        State matrices; a 2-D array is a constant matrix (its period is taken from
        the other arguments, or 1).
    B, C, D : array_like, optional
        Shapes (N, n, m), (N, p, n), (N, p, m), or 2-D constants.  Missing B means no
        inputs, missing C means full-state output (C = I), missing D is zero.
    ncon, nmeas : int, keyword-only
        Partition of a generalized plant (last ``ncon`` inputs are controls u, last
        ``nmeas`` outputs are measurements y).

    Raises
    ------
    InvalidArgumentError
        Wrong shapes, non-square A, NaN/inf, ragged data, bad partition.
    """

    time = "discrete"

    def __init__(self, A, B=None, C=None, D=None, *, ncon: int = 0, nmeas: int = 0):
        arrays = {}
        for name, value in (("A", A), ("B", B), ("C", C), ("D", D)):
            if value is not None:
                arr = _as_real_array(name, value)
                if arr.ndim not in (2, 3):
                    raise InvalidArgumentError(
                        name, f"must have shape (N, rows, cols) or (rows, cols), got {arr.shape}"
                    )
                arrays[name] = arr
        if "A" not in arrays:
            raise InvalidArgumentError("A", "is required")
        periods = {name: a.shape[0] for name, a in arrays.items() if a.ndim == 3}
        if len(set(periods.values())) > 1:
            reference = periods.get("A", next(iter(periods.values())))
            culprit = next(name for name, N_ in periods.items() if N_ != reference)
            raise InvalidArgumentError(
                culprit, f"has period {periods[culprit]}, but the other matrices have period {reference}"
            )
        N = next(iter(periods.values())) if periods else 1
        if N < 1:
            raise InvalidArgumentError("A", "period N must be at least 1")
        for name, arr in list(arrays.items()):
            if arr.ndim == 2:
                arrays[name] = np.broadcast_to(arr, (N,) + arr.shape)
        a = arrays["A"]
        n = a.shape[1]
        if a.shape[1] != a.shape[2]:
            raise InvalidArgumentError("A", f"must be square at every k, got {a.shape[1:]}")
        b = arrays.get("B", np.zeros((N, n, 0)))
        if b.shape[1] != n:
            raise InvalidArgumentError("B", f"must have {n} rows (the state dimension), got {b.shape[1]}")
        m = b.shape[2]
        c = arrays.get("C", np.broadcast_to(np.eye(n), (N, n, n)))
        if c.shape[2] != n:
            raise InvalidArgumentError("C", f"must have {n} columns (the state dimension), got {c.shape[2]}")
        p = c.shape[1]
        d = arrays.get("D", np.zeros((N, p, m)))
        if d.shape[1:] != (p, m):
            raise InvalidArgumentError("D", f"must have shape (N, {p}, {m}), got {d.shape}")
        self.ncon, self.nmeas = _check_partition(ncon, nmeas, m, p)
        self._A, self._B, self._C, self._D = (_frozen(x) for x in (a, b, c, d))
        self._n, self._m, self._p, self._N = n, m, p, N

    # -- data ---------------------------------------------------------------------------
    A = property(lambda self: self._A, doc="State matrices, shape (N, n, n).")
    B = property(lambda self: self._B, doc="Input matrices, shape (N, n, m).")
    C = property(lambda self: self._C, doc="Output matrices, shape (N, p, n).")
    D = property(lambda self: self._D, doc="Feedthrough matrices, shape (N, p, m).")

    @property
    def period(self) -> int:
        """The period N (number of samples)."""
        return self._N

    # Generalized-plant blocks (h2syn partition).
    @property
    def B1(self) -> np.ndarray:
        return self._B[:, :, : self.n_disturbances]

    @property
    def B2(self) -> np.ndarray:
        return self._B[:, :, self.n_disturbances :]

    @property
    def C1(self) -> np.ndarray:
        return self._C[:, : self.n_performance, :]

    @property
    def C2(self) -> np.ndarray:
        return self._C[:, self.n_performance :, :]

    @property
    def D11(self) -> np.ndarray:
        return self._D[:, : self.n_performance, : self.n_disturbances]

    @property
    def D12(self) -> np.ndarray:
        return self._D[:, : self.n_performance, self.n_disturbances :]

    @property
    def D21(self) -> np.ndarray:
        return self._D[:, self.n_performance :, : self.n_disturbances]

    @property
    def D22(self) -> np.ndarray:
        return self._D[:, self.n_performance :, self.n_disturbances :]

    def performance_channel(self) -> "DiscretePeriodicSystem":
        """The w -> z system with u = 0 (the open loop of a generalized plant)."""
        return DiscretePeriodicSystem(self.A, self.B1, self.C1, self.D11)

    def shifted(self, s: int) -> "DiscretePeriodicSystem":
        """The same system with time origin moved to sample s: matrices ``X_{k+s}``."""
        idx = (np.arange(self._N) + int(s)) % self._N
        return DiscretePeriodicSystem(
            self._A[idx], self._B[idx], self._C[idx], self._D[idx], ncon=self.ncon, nmeas=self.nmeas
        )

    def __repr__(self) -> str:
        return (
            f"DiscretePeriodicSystem(N={self._N}, n={self._n}, m={self._m}, p={self._p}, "
            f"ncon={self.ncon}, nmeas={self.nmeas})"
        )


class PeriodicFunction:
    """A T-periodic matrix function ``t -> (rows, cols)`` that always evaluates on arrays.

    Wraps a user callable (vectorized or not) or a constant array.  ``f(t)`` with scalar
    t returns ``(rows, cols)``; with an array of times it returns ``(len(t), rows, cols)``.
    """

    def __init__(self, name: str, value, period: float, shape: tuple[int, int] | None = None):
        self.name = name
        self.period = float(period)
        self._vectorized = True
        if callable(value):
            self._func = value
            self.constant = None
            sample = self._call_scalar(0.0)
            self.shape = sample.shape
        else:
            const = _as_real_array(name, value)
            if const.ndim != 2:
                raise InvalidArgumentError(name, f"a constant matrix must be 2-D, got shape {const.shape}")
            self.constant = _frozen(const)
            self._func = None
            self.shape = const.shape
        if shape is not None and self.shape != tuple(shape):
            raise InvalidArgumentError(name, f"must have shape {tuple(shape)}, got {self.shape}")

    def _call_scalar(self, t: float) -> np.ndarray:
        try:
            out = self._func(float(t))
        except Exception as exc:
            raise InvalidArgumentError(self.name, f"calling it at t={t} failed: {exc}") from None
        return _as_real_array(self.name, out) if np.ndim(out) == 2 else self._bad_shape(out)

    def _bad_shape(self, out):
        raise InvalidArgumentError(self.name, f"must return a 2-D matrix for scalar t, got shape {np.shape(out)}")

    def __call__(self, t):
        t_arr = np.asarray(t, dtype=float)
        if self.constant is not None:
            if t_arr.ndim == 0:
                return self.constant
            return np.broadcast_to(self.constant, t_arr.shape + self.shape)
        if t_arr.ndim == 0:
            return self._call_scalar(float(t_arr))
        flat = t_arr.reshape(-1)
        out = None
        if self._vectorized:
            try:
                out = np.asarray(self._func(flat), dtype=float)
                if out.shape != (flat.size,) + self.shape:
                    out = None
            except Exception:
                out = None
            if out is None:
                self._vectorized = False
        if out is None:
            out = np.stack([self._call_scalar(ti) for ti in flat]) if flat.size else np.zeros((0,) + self.shape)
        if not np.all(np.isfinite(out)):
            raise InvalidArgumentError(self.name, "returned NaN or inf")
        return out.reshape(t_arr.shape + self.shape)

    def check_periodic(self, rtol: float = 1e-8) -> None:
        """Raise if f(t + T) and f(t) differ at probe times (relative to the size of f)."""
        if self.constant is not None:
            return
        probe = np.linspace(0.0, self.period, 7, endpoint=False) + 0.0371 * self.period
        vals, shifted = self(probe), self(probe + self.period)
        scale = max(float(np.max(np.abs(vals))), 1.0)
        gap = float(np.max(np.abs(vals - shifted)))
        if gap > rtol * scale:
            raise InvalidArgumentError(
                self.name, f"is not periodic with period {self.period}: |f(T) - f(0)| = {gap:.3g}"
            )


def _periodic_function(name: str, value, period: float) -> "PeriodicFunction":
    """``value`` as a PeriodicFunction; one with the same period is reused (already validated)."""
    if isinstance(value, PeriodicFunction) and value.period == float(period):
        return value
    return PeriodicFunction(name, value, period)


class ContinuousPeriodicSystem(_PartitionMixin):
    r"""Continuous-time periodic system of period T.

    .. math::

        \dot x = A(t) x + B(t) u, \qquad y = C(t) x + D(t) u, \qquad A(t+T) = A(t).

    Parameters
    ----------
    A : callable or array_like
        ``t -> (n, n)``; vectorized callables (array of times -> ``(len(t), n, n)``) are
        used as such, others are looped.  A 2-D array is a constant matrix.
    B, C, D : callable or array_like, optional
        As for A, shapes (n, m), (p, n), (p, m).  Missing B: no inputs; missing C: C = I;
        missing D: zero.
    period : float, keyword-only
        T > 0.
    ncon, nmeas : int, keyword-only
        Generalized-plant partition (see module docstring).
    breakpoints : sequence of float, keyword-only, optional
        Switching times :math:`\tau_j \in [0, T)` where the coefficients may jump
        (piecewise-defined A, B, C, D; e.g. the Meissner equation).  Validated (finite,
        inside the period) and stored reduced modulo T, sorted and unique
        (:func:`periodic.linalg.monodromy.reduce_breakpoints`).  Every computation that
        integrates the system over the period splits its sub-intervals there
        (:func:`periodic.linalg.monodromy.factor_grid`), so that the sixth-order Magnus
        integration never straddles a jump.  Undeclared jumps are found too (located
        and refined adaptively, :mod:`periodic.linalg.transition`), at some cost.

    Attributes
    ----------
    breakpoints : tuple of float
        The switching times, sorted in [0, T).
    """

    time = "continuous"

    def __init__(
        self,
        A,
        B=None,
        C=None,
        D=None,
        *,
        period: float,
        ncon: int = 0,
        nmeas: int = 0,
        breakpoints=None,
    ):
        try:
            period = float(period)
        except (TypeError, ValueError):
            raise InvalidArgumentError("period", f"must be a positive number, got {period!r}") from None
        if not np.isfinite(period) or period <= 0:
            raise InvalidArgumentError("period", f"must be a positive number, got {period!r}")
        self._T = period
        self._breakpoints = reduce_breakpoints(breakpoints, period, "breakpoints")
        fa = _periodic_function("A", A, period)
        n = fa.shape[0]
        if fa.shape[0] != fa.shape[1]:
            raise InvalidArgumentError("A", f"must be square, got shape {fa.shape}")
        fb = _periodic_function("B", B, period) if B is not None else PeriodicFunction("B", np.zeros((n, 0)), period)
        if fb.shape[0] != n:
            raise InvalidArgumentError("B", f"must have {n} rows (the state dimension), got {fb.shape[0]}")
        m = fb.shape[1]
        fc = _periodic_function("C", C, period) if C is not None else PeriodicFunction("C", np.eye(n), period)
        if fc.shape[1] != n:
            raise InvalidArgumentError("C", f"must have {n} columns (the state dimension), got {fc.shape[1]}")
        p = fc.shape[0]
        fd = _periodic_function("D", D, period) if D is not None else PeriodicFunction("D", np.zeros((p, m)), period)
        if fd.shape != (p, m):
            raise InvalidArgumentError("D", f"must have shape ({p}, {m}), got {fd.shape}")
        for f in (fa, fb, fc, fd):
            f.check_periodic()
            f(np.linspace(0.0, period, 5))  # vectorized evaluation must work and be finite
        self.ncon, self.nmeas = _check_partition(ncon, nmeas, m, p)
        self._fA, self._fB, self._fC, self._fD = fa, fb, fc, fd
        self._n, self._m, self._p = n, m, p

    A = property(lambda self: self._fA, doc="A(t) as a :class:`PeriodicFunction`.")
    B = property(lambda self: self._fB, doc="B(t) as a :class:`PeriodicFunction`.")
    C = property(lambda self: self._fC, doc="C(t) as a :class:`PeriodicFunction`.")
    D = property(lambda self: self._fD, doc="D(t) as a :class:`PeriodicFunction`.")

    @property
    def period(self) -> float:
        """The period T (seconds, or whatever time unit the data use)."""
        return self._T

    @property
    def breakpoints(self) -> tuple[float, ...]:
        """Switching times in [0, T), sorted (empty for smooth coefficients)."""
        return self._breakpoints

    def with_breakpoints(self, times) -> "ContinuousPeriodicSystem":
        """A copy whose breakpoints are the union of these and ``times`` (validated likewise)."""
        extra = reduce_breakpoints(times, self._T, "times")
        return ContinuousPeriodicSystem(
            self._fA, self._fB, self._fC, self._fD, period=self._T, ncon=self.ncon, nmeas=self.nmeas,
            breakpoints=self._breakpoints + extra,
        )

    def blocks(self) -> dict[str, Callable]:
        """Generalized-plant blocks as callables: B1, B2, C1, C2, D11, D12, D21, D22."""
        w, z = self.n_disturbances, self.n_performance
        fb, fc, fd = self._fB, self._fC, self._fD
        return {
            "B1": lambda t: fb(t)[..., :, :w],
            "B2": lambda t: fb(t)[..., :, w:],
            "C1": lambda t: fc(t)[..., :z, :],
            "C2": lambda t: fc(t)[..., z:, :],
            "D11": lambda t: fd(t)[..., :z, :w],
            "D12": lambda t: fd(t)[..., :z, w:],
            "D21": lambda t: fd(t)[..., z:, :w],
            "D22": lambda t: fd(t)[..., z:, w:],
        }

    def performance_channel(self) -> "ContinuousPeriodicSystem":
        """The w -> z system with u = 0."""
        b = self.blocks()
        return ContinuousPeriodicSystem(
            self._fA, b["B1"] if self.n_disturbances else None, b["C1"], b["D11"], period=self._T,
            breakpoints=self._breakpoints,
        )

    def frozen(self, t: float):
        """The frozen-time LTI model at time t, as a ``control.StateSpace``."""
        import control

        return control.ss(self._fA(t), self._fB(t), self._fC(t), self._fD(t))

    def __repr__(self) -> str:
        bp = f", breakpoints={len(self._breakpoints)}" if self._breakpoints else ""
        return (
            f"ContinuousPeriodicSystem(T={self._T:g}, n={self._n}, m={self._m}, p={self._p}, "
            f"ncon={self.ncon}, nmeas={self.nmeas}{bp})"
        )


class MechanicalSystem:
    r"""Second-order periodic mechanical model, kept so that mass and damping scale exactly.

    .. math::

        M(t)\ddot q + D(t)\dot q + S(t) q = Q_w(t) w + Q_u(t) u,

    with the state ``x = [q; q']`` and

    .. math::

        A = \begin{bmatrix} 0 & I \\ -M^{-1}S & -M^{-1}D \end{bmatrix},\quad
        B = \begin{bmatrix} 0 \\ M^{-1}[Q_w\; Q_u] \end{bmatrix}.

    ``to_state_space(alpha, beta)`` forms A(t) with ``M -> alpha M`` and ``D -> beta D``
    (Camino & Santos 2018, Sec. 2.3).  Outputs are given on the state: ``z = C_z x + D_zu u``.

    Parameters
    ----------
    M, D, S : callable or array_like, shape (ndof, ndof)
        Mass, damping and stiffness matrices (T-periodic).
    period : float
    Qw, Qu : callable or array_like, optional
        Force-input matrices of the disturbances and the controls, shape (ndof, mw) and
        (ndof, mu).
    Cz, Dzu : array_like or callable, optional
        Performance output on the state (shape (pz, 2 ndof)) and its control feedthrough.
    breakpoints : sequence of float, optional
        Switching times of piecewise-defined M, D, S, Q (see
        :class:`ContinuousPeriodicSystem`); passed on to ``to_state_space``.
    """

    def __init__(self, M, D, S, *, period: float, Qw=None, Qu=None, Cz=None, Dzu=None, breakpoints=None):
        try:
            self.period = float(period)
        except (TypeError, ValueError):
            raise InvalidArgumentError("period", f"must be a positive number, got {period!r}") from None
        if not (np.isfinite(self.period) and self.period > 0):
            raise InvalidArgumentError("period", f"must be a positive number, got {period!r}")
        self.breakpoints = reduce_breakpoints(breakpoints, self.period, "breakpoints")
        self.M = PeriodicFunction("M", M, period)
        ndof = self.M.shape[0]
        if self.M.shape != (ndof, ndof):
            raise InvalidArgumentError("M", f"must be square, got shape {self.M.shape}")
        self.D = PeriodicFunction("D", D, period, (ndof, ndof))
        self.S = PeriodicFunction("S", S, period, (ndof, ndof))
        self.Qw = PeriodicFunction("Qw", Qw if Qw is not None else np.zeros((ndof, 0)), period)
        self.Qu = PeriodicFunction("Qu", Qu if Qu is not None else np.zeros((ndof, 0)), period)
        for f in (self.Qw, self.Qu):
            if f.shape[0] != ndof:
                raise InvalidArgumentError(f.name, f"must have {ndof} rows, got {f.shape[0]}")
        n = 2 * ndof
        self.Cz = PeriodicFunction("Cz", Cz, period) if Cz is not None else None
        if self.Cz is not None and self.Cz.shape[1] != n:
            raise InvalidArgumentError("Cz", f"must have {n} columns, got {self.Cz.shape[1]}")
        self.Dzu = PeriodicFunction("Dzu", Dzu, period) if Dzu is not None else None
        if self.Dzu is not None:
            if self.Cz is None or self.Dzu.shape != (self.Cz.shape[0], self.Qu.shape[1]):
                raise InvalidArgumentError("Dzu", "needs Cz and shape (pz, mu)")
        self.ndof = ndof
        self._check_mass()

    def _check_mass(self, alpha: float = 1.0, samples: int = 64) -> None:
        t = np.linspace(0.0, self.period, samples, endpoint=False)
        cond = np.linalg.cond(alpha * self.M(t))
        if not np.all(np.isfinite(cond)) or np.max(cond) > 1e12:
            worst = int(np.argmax(np.where(np.isfinite(cond), cond, np.inf)))
            raise InvalidArgumentError(
                "M", f"mass matrix is singular or nearly so at t={t[worst]:.6g} (condition {cond[worst]:.3g})"
            )

    def to_state_space(self, alpha: float = 1.0, beta: float = 1.0) -> ContinuousPeriodicSystem:
        """First-order form with mass scaled by ``alpha`` and damping by ``beta``.

        Inputs are ``[w, u]`` (``ncon`` = number of controls); outputs are ``z`` (or the
        full state when no ``Cz`` was given).  The breakpoints are kept.
        """
        for label, v, lo in (("alpha", alpha, 0.0), ("beta", beta, -np.inf)):
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise InvalidArgumentError(label, f"must be a number, got {v!r}")
            if not np.isfinite(v) or (label == "alpha" and v <= lo):
                raise InvalidArgumentError(label, f"must be a finite{' positive' if label == 'alpha' else ''} number, got {v}")
        self._check_mass(alpha)
        ndof = self.ndof
        mw, mu = self.Qw.shape[1], self.Qu.shape[1]
        Mf, Df, Sf, Qwf, Quf = self.M, self.D, self.S, self.Qw, self.Qu

        def A(t):
            t = np.asarray(t, dtype=float)
            Mi = alpha * Mf(t)
            rhs = np.concatenate([Sf(t), beta * Df(t)], axis=-1)
            sol = np.linalg.solve(Mi, rhs)
            top = np.concatenate([np.zeros(t.shape + (ndof, ndof)), np.broadcast_to(np.eye(ndof), t.shape + (ndof, ndof))], axis=-1)
            return np.concatenate([top, -sol], axis=-2)

        def B(t):
            t = np.asarray(t, dtype=float)
            Q = np.concatenate([Qwf(t), Quf(t)], axis=-1)
            lower = np.linalg.solve(alpha * Mf(t), Q)
            return np.concatenate([np.zeros(lower.shape), lower], axis=-2)

        if self.Cz is not None:
            C = self.Cz
            Dzu = self.Dzu

            def D(t):
                z = np.zeros(np.shape(t) + (self.Cz.shape[0], mw))
                du = Dzu(t) if Dzu is not None else np.zeros(np.shape(t) + (self.Cz.shape[0], mu))
                return np.concatenate([z, du], axis=-1)
        else:
            C, D = None, None
        return ContinuousPeriodicSystem(A, B, C, D, period=self.period, ncon=mu, breakpoints=self.breakpoints)

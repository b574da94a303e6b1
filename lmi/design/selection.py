r"""Which state-feedback LMI to solve: the fastest accurate partition of the period (``form="auto"``).

The Riccati-inequality LMI of :func:`lmi.formulations.state_feedback.state_feedback_riccati_lmi`
can be posed on any partition of the period into S segments (S = N cyclic, S = 1 lifted);
all have the same optimum.  They differ in cost and in accuracy, and
:func:`choose_state_feedback_formulation` picks S from the problem sizes
:math:`(N, n, m, m_w)` and the plant data, by two models.

**Cost of an interior-point iteration.**  Clarabel keeps a dense block of its KKT system
per PSD cone of svec dimension :math:`t = d(d+1)/2` and factors the whole KKT by sparse LDL
(``shared/notes/lmi-structure.md``).  Eliminating a cone that touches v scalar unknowns
costs about :math:`t^3/3 + t^2v + tv^2` flops and leaves a dense v x v block on its unknowns;
per iteration, also about :math:`c_e = 10^3` flop-equivalents of scaling updates per KKT
entry (:math:`\sum t^2`).  The segment blocks (:math:`d = n + Lm`, L the segment length)
touch the two boundary matrices :math:`P_{k_s}, P_{k_{s+1}}` (:math:`v = 2t(n)`, or
:math:`t(n)` when S = 1), the noise blocks of the steps inside (:math:`d = m_w + (L-1-i)m`)
one of them.  The eliminated unknowns form a ring of S blocks of width :math:`b = t(n)`:
:math:`b^3/3` (S = 1), :math:`(2b)^3/3` (S = 2), else :math:`\min((Sb)^3/3,\ 5.3\,Sb^3)`
(block-cyclic factorization).  Memory: :func:`lmi.backends.solvers.estimated_memory_of_blocks`.
At (N, n, m) = (28, 44, 1) this gives 3.6e11 flops for the cyclic form, 6.6e10 for 4
segments, 4.8e10 for 3 and 2.9e10 for the lifted form; measured, the cyclic form ran for
over 900 s and 4 segments for 90-140 s, 3 segments for 106 s against 137 s for 4 in the
same process (``benchmarks/lmi.py --default-path``).  The model ranks the forms; the
constants are calibrated on the benchmark plants (measured per-iteration times on two
loaded cores, n = 20 and 44, are the modelled flops at 5e9..1e10 flop/s).

**Accuracy.**  A segment's data are products of up to L factors :math:`A_k`, and the LMI
:math:`T^TP_{k_{s+1}}T - E^TP_{k_s}E + F^TF \succeq 0` is a difference of terms whose sizes
grow with :math:`\|T\|^2`, :math:`T = [\Phi\ \Psi]`.  The relative error of the LMI value is
estimated, per segment, as

.. math::

    \epsilon_s = \tau\,\max\Big(1, \frac{\|T_s\|_2^2}{\max_k\|[A_k\ B_{2k}]\|_2^2}\Big)
               + L_s\,u\,\frac{\prod_{k\in s}\|A_k\|_2}{\|\Phi_s\|_2},

the solver tolerance :math:`\tau` amplified by the growth of the data over one step, plus
the forward rounding error of the product (u the unit roundoff; the ratio of the product of
the norms to the norm of the product measures the cancellation -- DESIGN.md: "never form a
long product when digits are lost").  :math:`\tau` is 1e-2 and the target 1e-1 times the
solver's accuracy :data:`lmi.backends.solvers.OBJECTIVE_RTOL` (Clarabel:
:math:`\tau = 10^{-8}`, target :math:`10^{-7}`); the cyclic form always
qualifies (:math:`\epsilon = \tau`), and the whole period is refused when its products lose
digits: on the (28, 44, 1) benchmark plant :math:`\epsilon` = 9e-7 (S = 1), 3e-7 (S = 2),
4e-8 (S = 3), 6e-8 (S = 4), while the solves there reached 2e-10, 4e-10, 9e-10 and 8e-9:
the estimate is a pessimistic bound that keeps the products short (on the open-loop
unstable N = 12 plant of ``notebooks/riccati_vs_lmi.ipynb`` the lifted form is only
"almost solved"; its estimate is 2e-6).

**Choice.**  Among the partitions whose error estimate meets the target and whose memory
estimate fits in 80 % of the available memory, the one of least estimated cost; candidates
are the partitions into segments of at most L steps, L = 1..N.  The (X, Y, W) form
(``form="dual"``) has larger blocks (2n and :math:`\min(p_z, n+m) + n` per step) and is
never chosen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from periodic.systems import DiscretePeriodicSystem

from lmi.backends.solvers import OBJECTIVE_RTOL, available_memory, check_solver, estimated_memory_of_blocks
from lmi.formulations.state_feedback import check_synthesis_plant, segment_boundaries

__all__ = [
    "FormulationCandidate",
    "FormulationChoice",
    "riccati_lmi_cost",
    "segment_error",
    "choose_state_feedback_formulation",
    "formulation_label",
]

#: Flop-equivalents per KKT entry (sum of t^2) and interior-point iteration: scaling updates.
ENTRY_COST = 1e3
#: Flops of a block-cyclic (ring) factorization per block of width b, in units of b^3.
RING_COST = 5.3
#: Memory fraction a solve may use (the same margin as the memory guard).
MEMORY_FRACTION = 0.8


def _t(d: float) -> float:
    return d * (d + 1) / 2


@dataclass(frozen=True)
class FormulationCandidate:
    """One partition of the period, with its modelled cost and accuracy.

    Attributes
    ----------
    segments : int
        S.
    longest : int
        Steps in the longest segment.
    flops : float
        Modelled cost of one interior-point iteration.
    memory_bytes : float
        Estimated peak memory of the solve.
    error : float
        Estimated relative error of the LMI value (module docstring).
    accurate, fits : bool
        ``error`` meets the target; the memory fits.
    """

    segments: int
    longest: int
    flops: float
    memory_bytes: float
    error: float
    accurate: bool
    fits: bool

    def to_dict(self) -> dict:
        return {
            "segments": self.segments,
            "longest_segment": self.longest,
            "flops_per_iteration": self.flops,
            "memory_bytes": self.memory_bytes,
            "estimated_error": self.error,
            "accurate": self.accurate,
            "fits": self.fits,
        }


@dataclass(frozen=True)
class FormulationChoice:
    """The formulation ``form="auto"`` picked, and why.

    Attributes
    ----------
    form : str
        ``"riccati"`` (the Riccati-inequality family).
    segments : int
        The chosen S.
    label : str
        E.g. ``"lifted, 4 segments of 7 steps"``, ``"cyclic"``.
    reason : str
        One sentence: sizes, the chosen estimates, the cyclic form's cost, and why fewer
        segments were refused.
    target : float
        The accuracy target of the estimates.
    candidates : tuple of FormulationCandidate
        Every partition considered, fewest segments first.
    """

    form: str
    segments: int
    label: str
    reason: str
    target: float
    candidates: tuple[FormulationCandidate, ...]

    @property
    def description(self) -> str:
        """``"<label> (auto: <reason>)"`` -- the ``solver["formulation"]`` entry of the result."""
        return f"{self.label} (auto: {self.reason})"

    def to_dict(self) -> dict:
        return {
            "form": self.form,
            "segments": self.segments,
            "label": self.label,
            "reason": self.reason,
            "target": self.target,
            "candidates": [c.to_dict() for c in self.candidates],
        }


def formulation_label(N: int, segments: int) -> str:
    """``"cyclic"``, ``"lifted, whole period"`` or ``"lifted, S segments of L steps"``."""
    if segments == N:
        return "cyclic"
    if segments == 1:
        return f"lifted, whole period ({N} steps)"
    b = segment_boundaries(N, segments)
    lengths = sorted({b[i + 1] - b[i] for i in range(segments)})
    steps = str(lengths[0]) if len(lengths) == 1 else f"{lengths[0]}-{lengths[-1]}"
    return f"lifted, {segments} segments of {steps} steps"


def riccati_lmi_cost(N: int, n: int, m: int, mw: int, segments: int) -> tuple[float, list[int]]:
    """Modelled flops of one interior-point iteration, and the PSD block sizes (module docstring)."""
    bounds = segment_boundaries(N, segments)
    S = len(bounds) - 1
    b = _t(n)
    flops, sizes = 0.0, []
    for s in range(S):
        L = bounds[s + 1] - bounds[s]
        blocks = [(n + L * m, b if S == 1 else 2 * b)]
        blocks += [(mw + (L - 1 - i) * m, b + _t(mw)) for i in range(L)] if mw else []
        for d, v in blocks:
            t = _t(d)
            flops += t**3 / 3 + t * t * v + t * v * v + ENTRY_COST * t * t
            sizes.append(int(d))
    if S == 1:
        flops += b**3 / 3
    elif S == 2:
        flops += (2 * b) ** 3 / 3
    else:
        flops += min((S * b) ** 3 / 3, RING_COST * S * b**3)
    return flops, sizes


def segment_error(plant: DiscretePeriodicSystem, segments: int, tolerance: float) -> float:
    r"""Estimated relative error of the segmented Riccati LMI's value (module docstring), worst segment."""
    A, B = plant.A, plant.B2
    N, n = plant.period, plant.n_states
    one = max(float(np.linalg.norm(np.hstack([A[k], B[k]]), 2)) for k in range(N))
    normA = np.array([float(np.linalg.norm(A[k], 2)) for k in range(N)])
    u = np.finfo(float).eps / 2
    bounds = segment_boundaries(N, segments)
    worst = 0.0
    for s in range(len(bounds) - 1):
        a, b = bounds[s], bounds[s + 1]
        Phi, Psi = np.eye(n), np.zeros((n, 0))
        for k in range(a, b):
            Psi = np.hstack([A[k] @ Psi, B[k]])
            Phi = A[k] @ Phi
        growth = float(np.linalg.norm(np.hstack([Phi, Psi]), 2)) ** 2 / one**2 if one > 0 else 1.0
        nPhi = float(np.linalg.norm(Phi, 2))
        log_ratio = float(np.sum(np.log(np.maximum(normA[a:b], 1e-300)))) - math.log(max(nPhi, 1e-300))
        rounding = (b - a) * u * math.exp(min(log_ratio, 700.0))
        worst = max(worst, tolerance * max(1.0, growth) + rounding)
    return worst


def choose_state_feedback_formulation(
    plant, *, solver: str = "clarabel", available_bytes: float | None = None
) -> FormulationChoice:
    """The partition of the period for the Riccati-inequality LMI (module docstring).

    Parameters
    ----------
    plant : DiscretePeriodicSystem
        The generalized plant as it will be solved (the design driver passes it in its
        balanced state coordinates).
    solver : str
        Sets the accuracy target (:data:`lmi.backends.solvers.OBJECTIVE_RTOL`).
    available_bytes : float, optional
        Memory available to the solve (default: what the machine has free now).

    Returns
    -------
    FormulationChoice
    """
    p = check_synthesis_plant(plant)
    check_solver(solver)
    N, n, m, mw = p.period, p.n_states, p.ncon, p.n_disturbances
    target = 0.1 * OBJECTIVE_RTOL[solver]
    tolerance = 0.01 * OBJECTIVE_RTOL[solver]
    budget = MEMORY_FRACTION * (available_memory() if available_bytes is None else float(available_bytes))
    counts = sorted({math.ceil(N / L) for L in range(1, N + 1)})
    candidates = []
    for S in counts:
        flops, sizes = riccati_lmi_cost(N, n, m, mw, S)
        memory = estimated_memory_of_blocks(sizes)
        error = segment_error(p, S, tolerance)
        bounds = segment_boundaries(N, S)
        longest = max(bounds[i + 1] - bounds[i] for i in range(S))
        candidates.append(
            FormulationCandidate(S, longest, float(flops), float(memory), float(error), bool(error <= target), bool(memory <= budget))
        )
    good = [c for c in candidates if c.accurate and c.fits]
    if good:
        best = min(good, key=lambda c: (c.flops, -c.segments))
    else:  # nothing fits: the smallest blocks (the memory guard will say so)
        best = min((c for c in candidates if c.accurate), key=lambda c: (c.memory_bytes, c.flops))
    return FormulationChoice(
        "riccati", best.segments, formulation_label(N, best.segments), _reason(N, n, m, mw, best, candidates, target),
        target, tuple(candidates),
    )


def _reason(N, n, m, mw, best: FormulationCandidate, candidates, target: float) -> str:
    cyclic = next(c for c in candidates if c.segments == N)
    text = (
        f"(N, n, m, m_w) = ({N}, {n}, {m}, {mw}); least modelled cost among the forms accurate to {target:.0e}: "
        f"{best.flops:.1e} flop/iteration, {best.memory_bytes / 2**30:.2f} GiB, estimated error {best.error:.0e}"
    )
    if best.segments != N:
        text += f"; cyclic {cyclic.flops:.1e} flop/iteration"
    refused = [c for c in candidates if c.segments < best.segments and not c.accurate]
    if refused:
        c = max(refused, key=lambda c: c.segments)
        text += f"; {c.segments} segment{'s' if c.segments > 1 else ''} refused (products of {c.longest} steps: estimated error {c.error:.0e})"
    if not best.fits:
        text += "; no partition fits in memory"
    return text

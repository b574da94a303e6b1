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

**The structured path** (``solver="structured"``, :mod:`lmi.backends.structured`) forms the
normal matrix block by block from the LMI terms and factors its block graph; per
iteration it costs the formation (:data:`lmi.backends.structured.GATHER_COST` flop-
equivalents per gathered entry, :math:`4\cdot 3\,t(n)^2` per segment block; a noise block
of size d on :math:`v = t(n) + t(m_w)` unknowns the cheaper of that and the dense
:math:`4vd^3 + t(d)v^2`) plus the same ring factorization.  :func:`choose_solver` compares,
for any SDP, the Clarabel model above (cone eliminations, scaling updates and the
factorization of the reduced variable graph of
:func:`lmi.backends.structured.plan_sdp`) with the structured model, iterations weighted by
:data:`ITERATIONS` (measured on the robust rotor LMI: Clarabel 13, CVXOPT 15); Clarabel
stays the path wherever its model is the cheaper one, or CVXOPT is missing.
:func:`choose_state_feedback_path` makes the choice of partition for both paths and keeps
the cheaper pair.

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

from lmi.backends import structured
from lmi.backends.solvers import MEMORY_FRACTION, OBJECTIVE_RTOL, available_memory, check_solver, estimated_memory, estimated_memory_of_blocks
from lmi.formulations.state_feedback import check_synthesis_plant, segment_boundaries
from lmi.problem import SDP

__all__ = [
    "FormulationCandidate",
    "FormulationChoice",
    "riccati_lmi_cost",
    "segment_error",
    "choose_state_feedback_formulation",
    "formulation_label",
    "SolverChoice",
    "clarabel_iteration_cost",
    "choose_solver",
    "choose_state_feedback_path",
]

#: Flop-equivalents per KKT entry (sum of t^2) and interior-point iteration: scaling updates.
ENTRY_COST = 1e3
#: Flops of a block-cyclic (ring) factorization per block of width b, in units of b^3.
RING_COST = 5.3
#: Interior-point iterations per solve, per path (robust rotor LMI: Clarabel 13, CVXOPT 15).
ITERATIONS = {"clarabel": 13.0, "structured": 15.0}
#: Fixed per-iteration cost of the structured path (Python work per block), flop-equivalents per block.
BLOCK_OVERHEAD = 2e5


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


def riccati_lmi_cost(N: int, n: int, m: int, mw: int, segments: int, solver: str = "clarabel") -> tuple[float, list[int]]:
    """Modelled flops of one interior-point iteration, and the PSD block sizes (module docstring).

    ``solver`` is ``"clarabel"`` (its KKT model) or ``"structured"``.
    """
    bounds = segment_boundaries(N, segments)
    S = len(bounds) - 1
    b = _t(n)
    flops, sizes = 0.0, []
    for s in range(S):
        L = bounds[s + 1] - bounds[s]
        blocks = [(n + L * m, b if S == 1 else 2 * b)]
        blocks += [(mw + (L - 1 - i) * m, b + _t(mw)) for i in range(L)] if mw else []
        for i, (d, v) in enumerate(blocks):
            t = _t(d)
            if solver == "structured":
                pairs = (3 if i == 0 else 1) * 4 * structured.GATHER_COST * b * b
                flops += min(pairs, 4 * v * d**3 + t * v * v) + BLOCK_OVERHEAD * 3
            else:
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
        Sets the accuracy target (:data:`lmi.backends.solvers.OBJECTIVE_RTOL`) and the cost
        model (``"structured"``: the structured path's, else Clarabel's).
    available_bytes : float, optional
        Memory available to the solve (default: what the machine has free now).

    Returns
    -------
    FormulationChoice
    """
    p = check_synthesis_plant(plant)
    check_solver(solver)
    path = "structured" if solver == "structured" else "clarabel"
    N, n, m, mw = p.period, p.n_states, p.ncon, p.n_disturbances
    target = 0.1 * OBJECTIVE_RTOL[solver]
    tolerance = 0.01 * OBJECTIVE_RTOL[solver]
    budget = MEMORY_FRACTION * (available_memory() if available_bytes is None else float(available_bytes))
    counts = sorted({math.ceil(N / L) for L in range(1, N + 1)})
    candidates = []
    for S in counts:
        flops, sizes = riccati_lmi_cost(N, n, m, mw, S, path)
        if path == "structured":  # the block factor: a ring of S blocks of t(n), plus the data
            memory = 3e8 + 8.0 * (3 * min(S, 3) * _t(n) ** 2 + 6 * sum(d * d for d in sizes))
        else:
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


@dataclass(frozen=True)
class SolverChoice:
    """The interior-point path chosen for an SDP, and why.

    Attributes
    ----------
    solver : str
        ``"clarabel"`` or ``"structured"``.
    reason : str
        One sentence with both modelled costs.
    clarabel_flops, structured_flops : float
        Modelled flop-equivalents of one iteration (NaN: not modelled).
    clarabel_bytes, structured_bytes : float
        Estimated peak memory.
    """

    solver: str
    reason: str
    clarabel_flops: float
    structured_flops: float
    clarabel_bytes: float
    structured_bytes: float

    def to_dict(self) -> dict:
        return {
            "solver": self.solver,
            "reason": self.reason,
            "clarabel_flops_per_iteration": self.clarabel_flops,
            "structured_flops_per_iteration": self.structured_flops,
            "clarabel_memory_bytes": self.clarabel_bytes,
            "structured_memory_bytes": self.structured_bytes,
        }


def clarabel_iteration_cost(sdp: SDP, plan: structured.StructuredPlan) -> float:
    r"""Modelled flops of one Clarabel iteration on ``sdp`` (module docstring).

    Per PSD cone of svec size t on v scalar unknowns :math:`t^3/3 + t^2v + tv^2 + c_et^2`,
    plus the factorization of the reduced variable graph (``plan.factor_flops``, with the
    slacks the structured path eliminates in closed form factored as nodes,
    ``plan.slack_flops``).
    """
    flops = plan.factor_flops + plan.slack_flops
    for l in sdp.lmis:
        if l.size > 1:
            t, v = _t(l.size), float(sum(x.size for x in l.variables))
            flops += t**3 / 3 + t * t * v + t * v * v + ENTRY_COST * t * t
    return float(flops)


def _structured_iteration_cost(plan: structured.StructuredPlan) -> float:
    blocks = sum(1 + len(later) + len(later) * (len(later) + 1) // 2 for later in plan.ordering.later)
    return plan.flops_per_iteration + BLOCK_OVERHEAD * blocks


def choose_solver(sdp: SDP, *, available_bytes: float | None = None) -> SolverChoice:
    """Clarabel or the structured path for ``sdp``: the smaller modelled time (module docstring).

    The structured path is taken only when CVXOPT is installed, and only when it is
    modelled faster or Clarabel's memory estimate does not fit (80 % of the available
    memory) while the structured one does.
    """
    budget = MEMORY_FRACTION * (available_memory() if available_bytes is None else float(available_bytes))
    plan = structured.plan_sdp(sdp)
    c_flops, s_flops = clarabel_iteration_cost(sdp, plan), _structured_iteration_cost(plan)
    c_bytes, s_bytes = estimated_memory(sdp), plan.memory_bytes
    c_time, s_time = c_flops * ITERATIONS["clarabel"], s_flops * ITERATIONS["structured"]
    sizes = (
        f"modelled Clarabel {c_flops:.1e} flop/iteration, {c_bytes / 2**30:.2f} GiB; "
        f"structured {s_flops:.1e}, {s_bytes / 2**30:.2f} GiB"
    )
    if not structured.available():
        return SolverChoice("clarabel", f"{sizes}; CVXOPT is not installed", c_flops, s_flops, c_bytes, s_bytes)
    fits_c, fits_s = c_bytes <= budget, s_bytes <= budget
    if fits_s and (s_time < c_time or not fits_c):
        why = "structured modelled faster" if s_time < c_time else "only the structured path fits in memory"
        return SolverChoice("structured", f"{sizes}; {why} ({c_time / s_time:.1f}x)", c_flops, s_flops, c_bytes, s_bytes)
    return SolverChoice("clarabel", f"{sizes}; Clarabel modelled faster ({s_time / c_time:.1f}x)", c_flops, s_flops, c_bytes, s_bytes)


def choose_state_feedback_path(plant, *, available_bytes: float | None = None) -> tuple[FormulationChoice, SolverChoice]:
    """The partition of the period and the path for the Riccati-inequality LMI.

    The partition is chosen for each path (:func:`choose_state_feedback_formulation`
    with its cost model) and the pair of smaller modelled time is kept; Clarabel when
    CVXOPT is not installed.
    """
    ref = choose_state_feedback_formulation(plant, solver="clarabel", available_bytes=available_bytes)
    c = next(x for x in ref.candidates if x.segments == ref.segments)
    if not structured.available():
        return ref, SolverChoice("clarabel", "CVXOPT is not installed", c.flops, math.nan, c.memory_bytes, math.nan)
    alt = choose_state_feedback_formulation(plant, solver="structured", available_bytes=available_bytes)
    s = next(x for x in alt.candidates if x.segments == alt.segments)
    c_time, s_time = c.flops * ITERATIONS["clarabel"], s.flops * ITERATIONS["structured"]
    text = (
        f"Clarabel on {ref.label}: {c.flops:.1e} flop/iteration; structured on {alt.label}: {s.flops:.1e}"
    )
    if s_time < c_time and s.fits:
        return alt, SolverChoice("structured", f"{text}; structured modelled faster ({c_time / s_time:.1f}x)",
                                 c.flops, s.flops, c.memory_bytes, s.memory_bytes)
    return ref, SolverChoice("clarabel", f"{text}; Clarabel modelled faster ({s_time / c_time:.1f}x)",
                             c.flops, s.flops, c.memory_bytes, s.memory_bytes)


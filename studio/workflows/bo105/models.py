r"""Bo105 individual-blade control, modelling steps: identification, sensor band-pass, generalized plant.

Brillante, Morandini & Mantegazza (Aeronautical Journal 2016), Sec. 3.1 and eq. 3.8 /
Fig. 3.3, and Brillante et al. (IFASD 2015).  The end-to-end workflow that uses these pieces is
:mod:`studio.workflows.bo105.workflow`; the closed-loop simulation is :mod:`studio.workflows.bo105.closed_loop`.

Rates and indices
-----------------
The rotor is simulated at 140 samples per revolution (``SIM_STEPS``); the controller runs at
28 samples per revolution (``CONTROL_STEPS``, the period N of every model here), i.e. every
``DECIMATION`` = 5 simulation samples.  The controller's output is held over its 5 simulation
samples (sample-and-hold, the "rate transition" of Brillante et al. 2016, Sec. 4.1) and its input is the
simulation output at the first of them.  Because the identification input is generated at
28/rev and held in exactly the same way, the 28/rev model identified from the sampled outputs
is the exact sampled-data model of what the controller sees -- no anti-alias filter is used
(``identify(..., antialias=False)`` would be the equivalent call at 140/rev).  Blade b is blade
0 a quarter revolution later: 35 simulation samples, 7 controller samples (``BLADE_SHIFT``).

Identification (Brillante et al. 2016, Sec. 3.1, eqs 3.1-3.7)
----------------------------------------------
Excitation: Gaussian noise low-passed at 6/rev (``periodic.identification.excitation.filtered_noise``), 40 V
peak, one independent record per blade (the design-model blades do not interact, Brillante et al. 2016
Sec. 3.1, so one simulation gives four records; blade b's record starts at phase 7b).  The
trimmed periodic response (baseline) is subtracted from the measured outputs
:math:`[F_z, a_1, \dots, a_5]`; the workflow's records
(:func:`studio.workflows.bo105.steps.identification_step`) are the odd part of two runs with
+V and -V, which also cancels the even-order nonlinear response.  Outputs are scaled to unit RMS for the subspace step (MOESP
weighs channels equally) and the model is returned in physical units (N, m/s^2, input V).

The paper band-passes the outputs to 3/rev and 4/rev *before* identifying, to shrink the
model of a many-mode MBDyn response.  Here it works the other way: the blade's perturbation
response is of order 6-8 with the default blade (two flap modes, torsion, a nearly invisible
lag mode; 14 with the six-per-rev blade of :meth:`plants.bo105.Bo105Rotor.six_per_rev`), while the
only band-pass that rejects the large 0, 1 and 2/rev baseline harmonics exactly is a
one-revolution FIR (below), whose delay line adds up to 28 states.  In our trials,
identifying the band-passed data gave no singular-value gap, order-18 models that fit
held-out data to only 3-4 %, and models that were wrong outside the excited band (an H2
design exploited that).  We therefore identify the raw perturbation response (order from
the singular values and the held-out record, :func:`identify_blade`: 6 with the default blade,
14 with the six-per-rev blade) and apply the band-pass to the model, exactly
(:func:`bandpassed_model`, 14 + 28 = 42 states with the six-per-rev blade, 6 + 28 = 34 with
Table 1's).  With Table 1's blade, balanced truncation
(:func:`periodic.analysis.balancing.balanced_truncation`) can reduce the 34-state model
(14 states, the paper's order, keep a 4 % output error), but H2 compensators designed on
the truncated models destabilized the exact linearization in our trials, so the designs use
the exact band-passed model.

Sensor band-pass
----------------
The measurements are band-passed to 3/rev and 4/rev by the causal one-revolution harmonic
projection :class:`periodic.identification.excitation.HarmonicBandpass` (28 + 1 taps at 28/rev): gain 1 and
phase 0 at 3/rev and 4/rev, exactly 0 at every other integer harmonic -- so the 1/rev and
2/rev baseline loads (~900 N of root shear, 20 times the 3/rev content) never reach the
controller, on the design and on the validation model alike.  The filter is part of the
controller implementation and of the design model.

Generalized plant (Brillante et al. 2016, eq. 3.8, Fig. 3.3)
----------------------------------------------
States ``[x_G, x_d, x_p]``; inputs ``[w_d (28 mixed, the default; 24 per-measurement; 4 coherent), w_n (6), u]``; outputs ``[z_p (4), z_u, y (6)]``:

* ``G`` -- the band-passed blade model, voltage -> the six band-passed measurements;
* ``W_dist`` -- the baseline 3/rev and 4/rev content of every measurement as an output
  disturbance.  Default (``disturbance="mixed"``): per harmonic h one random complex amplitude
  :math:`a_h` shared by the six measurements plus, per measurement i, an independent one
  :math:`b_{h,i}` (each two states, the cosine and sine coefficients, first-order
  Gauss-Markov with pole ``r_dist``, unit stationary variance), and
  :math:`d_{i,k} = \operatorname{Re}(c_{h,i}(\sqrt{\rho}\,a_h + \sqrt{1-\rho}\,b_{h,i})
  e^{2\pi i h k/N})` with :math:`c_{h,i}` the baseline harmonic of measurement i of the
  model the plant is built for (its own baseline: design or validation).  The mean square of
  :math:`d_i` at harmonic h is :math:`|c_{h,i}|^2` (twice the baseline sinusoid's
  :math:`|c_{h,i}|^2/2`) at every phase k, and two sensors' complex harmonic amplitudes have
  correlation ``coherence`` :math:`= \rho` (their signals :math:`\rho\cos` of the baseline's
  phase difference): the baseline pattern, known only up to an independent part.
  The per-measurement part is Brillante et al.'s (2016, Fig. 3.4) shaping filter per
  measurement (each measurement's baseline shaped by its own filter, peaks at 3/rev and
  4/rev); ``disturbance="per-measurement"`` keeps only it (:math:`\rho = 0`, 24 states),
  ``disturbance="coherent"`` only the shared part (:math:`\rho = 1`, 4 states; the model
  used before issue 12, which locks the estimator and the gains to the design baseline's
  sensor-to-sensor phase pattern).  The 28 (24) filter states have distinct poles
  (``r_dist`` lowered by ``CHANNEL_SPLIT`` per filter and by ``POLE_SPLIT`` between cosine
  and sine), so every multiplier of W_dist is simple (the coherent model keeps its old,
  double poles).  Why both parts: a constant
  static gain can only combine the sensors, so it needs their correlation, but it must not
  be locked to the design pattern.  On the six-per-rev blade (exact linearizations,
  R = 1e-4, r_dist 0.98) the POF gain designed with the independent filters alone reaches
  35/18/19 % (F_Z/M_X/M_Y, design model), with the coherent model 65/43/45 % but it raises
  the validation model's F_Z by 29 %; with :math:`\rho` = 0.5 / 0.8 / 0.95 it reaches
  43/33/34, 42/36/36 and 42/37/38 % on the design and 34/40/41, 39/43/44 and 38/42/43 % on
  the validation model.  The H2 compensator (R = 1e-3) gains too: 53/54/55 % and 31/51/49 %
  with the independent filters, 61/55/56 % and 41/56/55 % with :math:`\rho` = 0.8;
* sensor noise -- white, 0.1 (N or m/s^2) on every measurement (Brillante et al. 2016, Sec. 3.1);
* ``W_perf`` -- the 3/rev and 4/rev harmonics of the root shear :math:`F_z` (model response +
  disturbance, i.e. what the blade really feels): its cosine and sine coefficients,
  demodulated and averaged with forgetting factor ``r_perf``
  (:math:`\xi_{k+1} = r\xi_k + 2(1-r)[\cos, -\sin](h\psi_k) F_{z,k}`), weighted by
  ``perf_weights`` -- the resonant weight of Brillante et al. 2016, Figs 3.5/3.6 written in
  harmonic coordinates.  With ``normalized=True`` (default) the weight of harmonic h is
  ``perf_weights[h] / |c_{h,F_z}|``, the coefficient divided by its own baseline amplitude
  (dimensionless: 1 = the uncontrolled blade), so equal weights weigh the 4/rev root shear --
  which builds the 4/rev hub force -- as much as the 3/rev one, twenty times larger in
  newtons, which builds the 4/rev hub moments; with ``normalized=False`` the weights are in
  N^-1 on the coefficients in newtons (the model used before);
* ``z_u = sqrt(R) u`` -- the control weight (Brillante et al. 2016, eq. 3.12; R in V^-2).

The harmonic (demodulated) coordinates are an exact periodic change of variables of the
rotating resonators; they make every multiplier of the weights simple, which the periodic
Schur decomposition of :mod:`periodic.linalg.periodic_schur` needs (the rotating resonator's monodromy
is :math:`r^N I`, a double multiplier -- the cosine and sine poles therefore also differ
slightly, ``POLE_SPLIT``).

Internally the measurements are scaled by their baseline RMS and the voltage by
``VOLT_SCALE`` (a change of units: it improves the conditioning of the periodic Lyapunov and
Riccati equations and does not change the optimal controllers); controllers are returned in
physical units (V from N and m/s^2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from periodic import DiscretePeriodicSystem
from periodic.errors import InvalidArgumentError, NumericalError
from periodic.validation import real_number
from periodic.identification.excitation import HarmonicBandpass, filtered_noise, harmonic_coefficients
from periodic.identification.subspace import IdentificationResult, identify

__all__ = [
    "SIM_STEPS",
    "CONTROL_STEPS",
    "DECIMATION",
    "BLADE_SHIFT",
    "MEASUREMENTS",
    "HARMONICS",
    "sensor_filter",
    "disturbance_poles",
    "excitation",
    "perturbation_records",
    "mean_singular_values",
    "choose_order",
    "gap_orders",
    "BladeIdentification",
    "identify_blade",
    "bandpassed_model",
    "PlantWeights",
    "GeneralizedPlant",
    "baseline_harmonics",
    "generalized_plant",
]

SIM_STEPS = 140
CONTROL_STEPS = 28
DECIMATION = SIM_STEPS // CONTROL_STEPS
BLADE_SHIFT = CONTROL_STEPS // 4
MEASUREMENTS = ("F_z", "a_1", "a_2", "a_3", "a_4", "a_5")
HARMONICS = (3, 4)
VOLT_SCALE = 10.0
POLE_SPLIT = 0.004
CHANNEL_SPLIT = 0.0003  # pole step between the 14 disturbance filters (13 x 0.0003 < POLE_SPLIT)
DISTURBANCE_MODELS = ("per-measurement", "coherent", "mixed")
#: How far below ``r_dist`` the lowest disturbance pole lies (the mixed model's 14 filters).
POLE_SPREAD = (len(HARMONICS) * (1 + len(MEASUREMENTS)) - 1) * CHANNEL_SPLIT + POLE_SPLIT


def sensor_filter(period: int = CONTROL_STEPS) -> HarmonicBandpass:
    """The measurement band-pass: causal one-revolution projection on 3/rev and 4/rev."""
    return HarmonicBandpass(period, HARMONICS, periods=1, causal=True)


def excitation(revolutions: int, rng, *, amplitude: float = 40.0, cutoff: float = 6.0, blades: int = 4):
    """Identification voltages: filtered noise generated at 28/rev, held over 5 simulation samples.

    Returns ``(V_sim, V_ctrl)`` of shapes (revs*140, blades) and (revs*28, blades).
    """
    v = filtered_noise(revolutions * CONTROL_STEPS, CONTROL_STEPS, amplitude, cutoff, channels=blades, rng=rng)
    return np.repeat(v, DECIMATION, axis=0), v


def perturbation_records(trim_result, simulation, voltages_ctrl):
    r"""Per-blade identification records at the controller rate.

    Blade b's baseline is blade 0's trimmed orbit a quarter revolution ahead
    (:math:`y^0_b[t] = y^0[(t + 35b) \bmod 140]`); the record of blade b is
    ``(V_b, y_b - y^0_b)`` sampled every 5th simulation sample, and its first sample is at
    controller phase 7b.  Returns lists ``u, y, phase``.
    """
    base = np.asarray(trim_result.blade_outputs)[:, : len(MEASUREMENTS)]
    out = np.asarray(simulation.blade_outputs)[:, :, : len(MEASUREMENTS)]
    n, blades = out.shape[0], out.shape[1]
    shift = SIM_STEPS // blades
    us, ys, phases = [], [], []
    for b in range(blades):
        idx = (np.arange(n) + shift * b) % SIM_STEPS
        us.append(np.asarray(voltages_ctrl)[:, b : b + 1])
        ys.append((out[:, b] - base[idx])[::DECIMATION])
        phases.append((BLADE_SHIFT * b) % CONTROL_STEPS)
    return us, ys, phases


def mean_singular_values(singular_values) -> np.ndarray:
    r""":math:`\bar\sigma_i = \exp(\tfrac1N\sum_k\log(\sigma_{k,i}/\sigma_{k,1}))` over the common length."""
    m = min(len(s) for s in singular_values)
    sv = np.array([np.asarray(s[:m]) / s[0] for s in singular_values])
    return np.exp(np.mean(np.log(np.maximum(sv, 1e-300)), axis=0))


def choose_order(singular_values, max_order: int, floor: float = 1e-7) -> int:
    r"""Order at the largest gap of the singular values (log-averaged over the phases k).

    :math:`\bar\sigma_i = \exp(\tfrac1N\sum_k\log(\sigma_{k,i}/\sigma_{k,1}))`; the order is the
    i <= ``max_order`` maximizing :math:`\bar\sigma_i/\bar\sigma_{i+1}`, among values above
    ``floor`` (the numerical noise level of noise-free data).
    """
    return int(np.argmax(_gap_ratios(singular_values, max_order, floor))) + 1


def _gap_ratios(singular_values, max_order: int, floor: float) -> list[float]:
    r""":math:`\bar\sigma_i/\bar\sigma_{i+1}` for i = 1 .. min(max_order, count - 1); 0 where :math:`\bar\sigma_i` <= floor."""
    mean = mean_singular_values(singular_values)
    top = min(max_order, mean.size - 1)
    return [mean[i - 1] / max(mean[i], 1e-300) if mean[i - 1] > floor else 0.0 for i in range(1, top + 1)]


def gap_orders(singular_values, max_order: int, ratio: float = 3.0, floor: float = 1e-7) -> list[int]:
    r"""Every order i <= ``max_order`` at a clear gap, :math:`\bar\sigma_i/\bar\sigma_{i+1} \ge` ``ratio``.

    :math:`\bar\sigma` as in :func:`choose_order`; ascending; values below ``floor`` are not
    gaps.  Empty when there is no clear gap.
    """
    return [i for i, r in enumerate(_gap_ratios(singular_values, max_order, floor), start=1) if r >= ratio]


@dataclass(frozen=True)
class BladeIdentification:
    """Identified blade model in physical units and what it was chosen from."""

    model: DiscretePeriodicSystem
    result: IdentificationResult
    scale: np.ndarray
    mean_singular_values: np.ndarray


def identify_blade(u, y, phase, *, order: int | None = None, horizon: int = 8, max_order: int = 16,
                   validation=None, target_error: float = 0.01, score=None) -> BladeIdentification:
    """Periodic MOESP (Brillante et al. 2016, eqs 3.1-3.7) of voltage -> measurements at 28/rev, D = 0.

    Outputs are scaled to unit RMS for the subspace step.  The order, unless given: without
    held-out records, :func:`choose_order` (the largest gap) of the singular values of
    :math:`R_{22k}`; with them, the smallest of the clear gaps (:func:`gap_orders`) whose model
    fits the held-out records to ``target_error``, else the smallest order up to ``max_order``
    that does, else the order with the smallest error (cross-validation); an order whose input
    matrices the data do not determine (:class:`periodic.errors.NumericalError`) is skipped.  The
    error is ``score(model)`` for the model in physical units when ``score`` is given (the
    workflow scores the band-passed model on the band-passed held-out record, the band the
    designs act in), else the normalized output error on the held-out records.  (The blade with
    modes up to 6/rev has its largest gap at 6, ratio 5, and another at its true order 14,
    ratio 3.3, and one at 9; the order-6 model misses by 9 %.)  ``validation`` = ``(u, y, phase)``
    held-out records (same layout); the held-out error is then also the selection criterion.
    The returned model is in N, m/s^2 and V.
    """
    scale = np.sqrt(np.mean(np.concatenate(y, axis=0) ** 2, axis=0))
    scale = np.where(scale > 0, scale, 1.0)
    ys = [yi / scale for yi in y]
    val = None
    if validation is not None:
        val = (validation[0], [yi / scale for yi in validation[1]], validation[2])
    def fit(n: int) -> tuple[BladeIdentification, float]:
        res = identify(u, ys, CONTROL_STEPS, n, horizon=horizon, phase=phase, feedthrough=False, validation=val)
        s = res.system
        model = DiscretePeriodicSystem(s.A, s.B, s.C * scale[None, :, None], s.D * scale[None, :, None])
        ident = BladeIdentification(model, res, scale, mean_singular_values(res.singular_values))
        if val is None:
            return ident, 0.0
        return ident, float(score(model) if score is not None else res.validation.error)

    if order is not None:
        return fit(order)[0]
    probe = identify(u, ys, CONTROL_STEPS, 1, horizon=horizon, phase=phase, feedthrough=False)
    if val is None:
        return fit(choose_order(probe.singular_values, max_order))[0]
    gaps = gap_orders(probe.singular_values, max_order)
    top = min(max_order, mean_singular_values(probe.singular_values).size - 1)
    best, failure = None, None
    for n in gaps + [n for n in range(1, top + 1) if n not in gaps]:
        try:
            ident, error = fit(n)
        except NumericalError as exc:  # this order is not determined by the data: try the next
            failure = exc
            continue
        error = error if np.isfinite(error) else np.inf
        if best is None or error < best[1]:
            best = (ident, error)
        if error <= target_error:
            return ident
    if best is None:
        raise failure
    return best[0]


def bandpassed_model(G: DiscretePeriodicSystem, taps) -> DiscretePeriodicSystem:
    r"""Exact realization of ``G`` followed by the FIR ``taps`` on every output.

    With M = len(taps) - 1 and the state :math:`s_t = (x_{t-M}, u_{t-M}, \dots, u_{t-1})`
    (order n + M m, independent of the number of outputs),

    .. math::

        y^f_t = \sum_{\tau=0}^{M} g_\tau C_{t-\tau}x_{t-\tau},\qquad
        x_{t-\tau} = \Phi(t-\tau, t-M)x_{t-M} + \sum_{j=t-M}^{t-\tau-1}\Phi(t-\tau, j+1)B_ju_j,

    and :math:`s_{t+1}` shifts the input line and advances :math:`x_{t-M}` by one step.
    ``G`` must have D = 0 (it does: Brillante et al. 2016, eq. 3.1).
    """
    g = np.asarray(taps, dtype=float)
    N, n, m, p = G.period, G.n_states, G.n_inputs, G.n_outputs
    M = g.size - 1
    ns = n + M * m
    A = np.zeros((N, ns, ns))
    B = np.zeros((N, ns, m))
    C = np.zeros((N, p, ns))
    for k in range(N):
        # state update
        j0 = (k - M) % N  # phase of x_{t-M}
        A[k, :n, :n] = G.A[j0]
        if M > 0:
            A[k, :n, n : n + m] = G.B[j0]
            A[k, n : n + (M - 1) * m, n + m :] = np.eye((M - 1) * m)
            B[k, n + (M - 1) * m :, :] = np.eye(m)
        else:
            B[k, :n] = G.B[k]
        # output: march x from t-M to t, accumulating the FIR
        X = np.zeros((n, ns))
        X[:, :n] = np.eye(n)
        for step in range(M + 1):  # time t - M + step, tau = M - step
            j = (k - M + step) % N
            tau = M - step
            C[k] += g[tau] * (G.C[j] @ X)
            if step < M:
                X = G.A[j] @ X
                X[:, n + step * m : n + (step + 1) * m] += G.B[j]
    return DiscretePeriodicSystem(A, B, C)


@dataclass(frozen=True)
class PlantWeights:
    """Design weights of the generalized plant (module docstring); units N, m/s^2, V.

    Attributes
    ----------
    control_weight : float
        R, V^-2 (``z_u = sqrt(R) V``).
    perf_weights : tuple of float
        Weights of the 3/rev and 4/rev F_z coefficients: relative weights on the normalized
        coefficients (``normalized=True``) or N^-1 (``normalized=False``).
    r_dist, r_perf : float
        Largest pole of the disturbance filters (the others are at most ``POLE_SPREAD`` = 0.0079 lower; their
        bandwidth around 3/rev and 4/rev: the closer to 1, the more nearly periodic the
        modelled baseline), and forgetting factor of the performance weight.
    noise : float
        Sensor noise (N or m/s^2) on every measurement.
    disturbance : {"mixed", "per-measurement", "coherent"}
        The sum of a shared and a per-measurement part (default; module docstring), one
        shaping filter per measurement only, or one amplitude per harmonic shared by all
        measurements only (the model before issue 12).
    normalized : bool
        Divide each performance coefficient by its baseline amplitude.
    coherence : float
        With ``disturbance="mixed"``: the correlation :math:`\rho`, 0 < rho < 1, between the
        measurements' complex disturbance amplitudes (the share of the mean square in the
        shared part); not used by the other models.

    Raises
    ------
    periodic.errors.InvalidArgumentError
        If ``disturbance`` is not one of the models, ``coherence`` is not in (0, 1) (mixed
        model), or a pole (``r_dist`` minus the filters' spread, ``r_perf``) is not in (0, 1).
    """

    control_weight: float = 1e-3  # R, V^-2
    perf_weights: tuple = (1.0, 1.0)
    r_dist: float = 0.99
    r_perf: float = 0.95
    noise: float = 0.1
    disturbance: str = "mixed"
    normalized: bool = True
    coherence: float = 0.8

    def __post_init__(self):
        if self.disturbance not in DISTURBANCE_MODELS:
            raise InvalidArgumentError("disturbance", f"must be one of {', '.join(DISTURBANCE_MODELS)}, "
                                                      f"got {self.disturbance!r}")
        if self.disturbance == "mixed" and not 0.0 < real_number("coherence", self.coherence) < 1.0:
            raise InvalidArgumentError("coherence", f"must be strictly between 0 and 1, got {self.coherence!r}")
        if not (POLE_SPREAD < real_number("r_dist", self.r_dist) < 1.0):
            raise InvalidArgumentError("r_dist", f"must be in ({POLE_SPREAD:g}, 1) (its filters reach r_dist - "
                                                 f"{POLE_SPREAD:g}), got {self.r_dist!r}")
        if not (POLE_SPLIT < real_number("r_perf", self.r_perf) < 1.0):
            raise InvalidArgumentError("r_perf", f"must be in ({POLE_SPLIT:g}, 1), got {self.r_perf!r}")


@dataclass(frozen=True)
class GeneralizedPlant:
    """The generalized plant in scaled units and how to read it.

    ``system`` has inputs ``[w_d (4), w_n (6), u]`` and outputs ``[z_p (4), z_u, y (6)]``;
    ``y_scale`` (per measurement) and ``u_scale`` convert: physical y = y_scale * y,
    physical V = u_scale * u.  A static gain F (scaled) is ``u_scale * F / y_scale`` in V per
    physical unit.
    """

    system: DiscretePeriodicSystem
    y_scale: np.ndarray
    u_scale: float
    weights: PlantWeights
    n_model: int

    def physical_static_gain(self, F: np.ndarray) -> np.ndarray:
        return self.u_scale * np.asarray(F) / self.y_scale[None, :]

    def physical_dynamic(self, Ac, Bc, Cc, Dc):
        """Controller (Ac, Bc, Cc, Dc) from scaled to physical units (input y, output V)."""
        iy = 1.0 / self.y_scale
        return Ac, Bc * iy[None, None, :], self.u_scale * Cc, self.u_scale * Dc * iy[None, None, :]


def baseline_harmonics(trim_result) -> np.ndarray:
    """Complex 3/rev and 4/rev coefficients of the trimmed measurements at 28/rev, shape (2, 6)."""
    base = np.asarray(trim_result.blade_outputs)[::DECIMATION, : len(MEASUREMENTS)]
    return harmonic_coefficients(base, CONTROL_STEPS, HARMONICS)


def disturbance_poles(weights: PlantWeights) -> np.ndarray:
    """The poles of W_dist with ``weights`` (one per state; module docstring), shape (nd,)."""
    return _disturbance_filters(np.ones((len(HARMONICS), len(MEASUREMENTS))), weights, CONTROL_STEPS)[0]


def _disturbance_filters(cs: np.ndarray, weights: PlantWeights, N: int):
    """Poles (nd,) and output map Cd (N, 6, nd) of W_dist in scaled units (module docstring).

    Blocks ``(harmonic index, harmonic, measurement or None for the shared one, scale)``,
    CHANNEL_SPLIT apart so that every pole is distinct (13 x 0.0003 < POLE_SPLIT); the
    coherent model keeps the poles of the model before issue 12 (both harmonics at r_dist).
    """
    p = cs.shape[1]
    k = np.arange(N)
    rho = {"coherent": 1.0, "per-measurement": 0.0, "mixed": weights.coherence}[weights.disturbance]
    shared = [(j, h, None, np.sqrt(rho)) for j, h in enumerate(HARMONICS)] if rho > 0.0 else []
    own = [(j, h, i, np.sqrt(1.0 - rho)) for j, h in enumerate(HARMONICS) for i in range(p)] if rho < 1.0 else []
    nd = 2 * (len(shared) + len(own))
    rd = np.empty(nd)
    Cd = np.zeros((N, p, nd))
    for q, (j, h, i, scale) in enumerate(shared + own):
        split = 0.0 if weights.disturbance == "coherent" else CHANNEL_SPLIT * q
        rd[2 * q], rd[2 * q + 1] = weights.r_dist - split, weights.r_dist - split - POLE_SPLIT
        pattern = cs[j] if i is None else np.where(np.arange(p) == i, cs[j], 0.0)
        e = scale * np.exp(2j * np.pi * h * k / N)[:, None] * pattern[None, :]
        Cd[:, :, 2 * q], Cd[:, :, 2 * q + 1] = e.real, -e.imag
    return rd, Cd


def generalized_plant(G: DiscretePeriodicSystem, coefficients, weights: PlantWeights = PlantWeights()) -> GeneralizedPlant:
    """Assemble Brillante et al. 2016, eq. 3.8 around the band-passed blade model ``G`` (module docstring).

    Parameters
    ----------
    G : DiscretePeriodicSystem
        The band-passed blade model (voltage -> six band-passed measurements, N = 28).
    coefficients : array_like, complex, shape (2, 6)
        3/rev and 4/rev baseline coefficients of the six measurements
        (:func:`baseline_harmonics` of the trim the plant is built for: they shape the
        disturbance filters and normalize the performance weights).
    weights : PlantWeights

    Returns
    -------
    GeneralizedPlant
        Inputs ``[w_d (28, 24 or 4), w_n (6), u]``, outputs ``[z_p (4), z_u, y (6)]``.
    """
    coef = np.asarray(coefficients)
    N, n = G.period, G.n_states
    p = len(MEASUREMENTS)
    k = np.arange(N)
    y_scale = np.sqrt(0.5 * np.sum(np.abs(coef) ** 2, axis=0))
    u_scale = VOLT_SCALE
    cs = coef / y_scale[None, :]
    GA, GB, GC = G.A, G.B * u_scale, G.C / y_scale[None, :, None]
    fz_scale = y_scale[0]
    rd, Cd = _disturbance_filters(cs, weights, N)
    nd = rd.size
    npf = 2 * len(HARMONICS)
    rp = np.repeat([weights.r_perf], npf) - POLE_SPLIT * np.tile([0.0, 1.0], len(HARMONICS))
    Ad, Bd = np.diag(rd), np.diag(np.sqrt(1.0 - rd**2))
    Bp = np.zeros((N, npf))
    for j, h in enumerate(HARMONICS):
        Bp[:, 2 * j] = 2.0 * (1.0 - rp[2 * j]) * np.cos(2 * np.pi * h * k / N)
        Bp[:, 2 * j + 1] = -2.0 * (1.0 - rp[2 * j + 1]) * np.sin(2 * np.pi * h * k / N)
    Ap = np.diag(rp)
    # the perf states hold F_z coefficients in N: F_z (scaled) * fz_scale
    w = np.asarray(weights.perf_weights, dtype=float)
    if weights.normalized:
        w = w / np.abs(coef[:, 0])
    Cz = np.diag(np.repeat(w, 2))
    nw = nd + p
    nx = n + nd + npf
    nz = npf + 1
    A = np.zeros((N, nx, nx))
    B = np.zeros((N, nx, nw + 1))
    C = np.zeros((N, nz + p, nx))
    D = np.zeros((N, nz + p, nw + 1))
    A[:, :n, :n] = GA
    A[:, n : n + nd, n : n + nd] = Ad
    A[:, n + nd :, n + nd :] = Ap
    A[:, n + nd :, :n] = fz_scale * Bp[:, :, None] * GC[:, 0:1, :]
    A[:, n + nd :, n : n + nd] = fz_scale * Bp[:, :, None] * Cd[:, 0:1, :]
    B[:, n : n + nd, :nd] = Bd
    B[:, :n, nw] = GB[:, :, 0]
    C[:, :npf, n + nd :] = Cz
    D[:, npf, nw] = np.sqrt(weights.control_weight) * u_scale
    C[:, nz:, :n] = GC
    C[:, nz:, n : n + nd] = Cd
    D[:, nz:, nd : nd + p] = np.diag(weights.noise / y_scale)
    system = DiscretePeriodicSystem(A, B, C, D, ncon=1, nmeas=p)
    return GeneralizedPlant(system, y_scale, u_scale, weights, n)

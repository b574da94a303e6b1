r"""Closed-loop simulation of the four-blade Bo105 rotor with periodic individual-blade controllers.

Brillante et al. 2016, Sec. 4 (MBDyn + Simulink co-simulation with rate-transition blocks); here the nonlinear
rotor of :mod:`plants.bo105` is marched at 140 samples per revolution and the controller runs
every 5 samples (28 per revolution):

1. at controller step j (simulation sample 5j, blade-0 azimuth :math:`\psi = 2\pi j/28`) the
   six sensors of every blade ``[F_z, a_1..a_5]`` are sampled;
2. each blade's samples go through the sensor band-pass
   (:func:`studio.workflows.bo105.models.sensor_filter`, 29-tap FIR on 3/rev and 4/rev), whose window
   is initialised with the trimmed (baseline) orbit -- the rotor has been flying trimmed before
   the controller is switched on at :math:`\psi = 0`;
3. the controller of blade b computes its voltage from its own band-passed measurements with
   the controller matrices at phase :math:`k = (j + 7b) \bmod 28`
   (:func:`blade_phase`): blade b is blade 0 a quarter revolution (7 controller samples)
   later, so its controller is blade 0's shifted by N/4 (Brillante et al. 2016, Sec. 3.2, Brillante et al. 2015);
4. the voltage is held over the next 5 simulation samples (sample-and-hold).

There is no computational delay: the voltage of step j acts from sample 5j, as in the
sampled-data model (the measured outputs at 5j do not depend on it, D = 0).

The rotor is integrated with the same right-hand side and RK4 step as
:func:`plants.bo105.simulate`; the loop needs the state carried between controller steps,
which the public ``simulate`` (always starting at :math:`\psi = 0` from the trim) does not
offer, so this module drives :mod:`plants.bo105`'s integrator (``_Dynamics``, ``_sample``)
directly.  A public hook (``simulate(..., controller=callback)``) in :mod:`plants.bo105`
would remove that dependency.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from plants import bo105 as _bo105

from studio.workflows.bo105.models import CONTROL_STEPS, DECIMATION, MEASUREMENTS, SIM_STEPS, sensor_filter

__all__ = [
    "blade_phase",
    "StaticGainController",
    "DynamicController",
    "ClosedLoopResult",
    "initial_filter_window",
    "simulate_closed_loop",
    "simulate_closed_loops",
    "hub_harmonics",
]


def blade_phase(step, blade, period: int = CONTROL_STEPS):
    """Controller phase of blade ``blade`` at controller step ``step``: (step + blade N/4) mod N."""
    return (np.asarray(step) + (period // 4) * np.asarray(blade)) % period


class StaticGainController:
    """``V_b = F_k y_b`` with ``k = blade_phase(j, b)`` (``F`` of shape (N, 1, 6) or (1, 6), V per N, m/s^2)."""

    def __init__(self, F, blades: int = 4):
        F = np.asarray(F, dtype=float)
        self.F = np.broadcast_to(F, (CONTROL_STEPS,) + F.shape[-2:]) if F.ndim == 2 else F
        self.blades = blades

    def reset(self):
        pass

    def step(self, j: int, y: np.ndarray) -> np.ndarray:
        k = blade_phase(j, np.arange(self.blades))
        return np.einsum("bij,bj->bi", self.F[k], y)[:, 0]


class DynamicController:
    r"""Periodic dynamic controller per blade: :math:`\xi^b_{j+1} = A^c_k\xi^b_j + B^c_ky_b`,
    :math:`V_b = C^c_k\xi^b_j + D^c_ky_b`, ``k = blade_phase(j, b)``; matrices in physical units."""

    def __init__(self, Ac, Bc, Cc, Dc, blades: int = 4):
        self.Ac, self.Bc, self.Cc, self.Dc = (np.asarray(M, dtype=float) for M in (Ac, Bc, Cc, Dc))
        self.blades = blades
        self.reset()

    def reset(self):
        self.xi = np.zeros((self.blades, self.Ac.shape[1]))

    def step(self, j: int, y: np.ndarray) -> np.ndarray:
        k = blade_phase(j, np.arange(self.blades))
        u = np.einsum("bij,bj->bi", self.Cc[k], self.xi) + np.einsum("bij,bj->bi", self.Dc[k], y)
        self.xi = np.einsum("bij,bj->bi", self.Ac[k], self.xi) + np.einsum("bij,bj->bi", self.Bc[k], y)
        return u[:, 0]


@dataclass(frozen=True)
class ClosedLoopResult:
    """Closed-loop time histories at 140/rev (controller off: ``voltages`` all zero).

    ``hub`` (samples, 3) = [F_Z, M_X, M_Y]; ``blade_outputs`` (samples, 4, 7);
    ``voltages`` (samples, 4) as applied (held); ``measurements`` (steps, 4, 6) the band-passed
    controller inputs at 28/rev; ``diverged_at`` the controller step at which an unstable run
    was stopped (None if it was not).
    """

    psi: np.ndarray
    hub: np.ndarray
    blade_outputs: np.ndarray
    voltages: np.ndarray
    measurements: np.ndarray
    aero: str
    diverged_at: int | None = None

    @property
    def stable(self) -> bool:
        """False when the run was stopped because it diverged (voltage above the limit or NaN)."""
        return self.diverged_at is None


def initial_filter_window(trim_result, length: int) -> np.ndarray:
    r"""The filter window before controller step 0: the trimmed orbit the rotor flew before psi = 0.

    Returns ``hist`` of shape (``length``, blades, 6) with ``hist[lag]`` blade b's six sensors
    of the trimmed orbit at controller step :math:`-(\text{lag} + 1)`, i.e. simulation sample
    :math:`-5(\text{lag} + 1) + 35b \pmod{140}` (blade b is blade 0 a quarter revolution
    later).  :func:`simulate_closed_loop` shifts the window before it stores the sample of
    step 0, so the band-passed signal of the first revolution is exactly the steady
    band-passed baseline (the rotor has been flying trimmed before the loop is closed).
    """
    rotor = trim_result.rotor
    nb = rotor.n_blades
    base = np.asarray(trim_result.blade_outputs)[:, : len(MEASUREMENTS)]
    hist = np.zeros((int(length), nb, len(MEASUREMENTS)))  # hist[0] = newest
    for lag in range(int(length)):
        for b in range(nb):
            s = (-((lag + 1) * DECIMATION) + (SIM_STEPS // nb) * b) % SIM_STEPS
            hist[lag, b] = base[s]
    return hist


def simulate_closed_loop(
    trim_result, controller=None, revolutions: int = 30, *, aero: str | None = None, max_voltage: float = 5000.0
) -> ClosedLoopResult:
    """March the nonlinear rotor from its trim with ``controller`` (None = open loop); module docstring.

    The run stops (``diverged_at`` = controller step) when a voltage exceeds ``max_voltage``
    or the state stops being finite: a closed loop that is unstable on this model.  One
    controller of :func:`simulate_closed_loops`.
    """
    return simulate_closed_loops(trim_result, [controller], revolutions, aero=aero, max_voltage=max_voltage)[0]


def simulate_closed_loops(
    trim_result, controllers, revolutions: int = 30, *, aero: str | None = None, max_voltage: float = 5000.0
) -> list:
    """:func:`simulate_closed_loop` of several controllers at once (one rotor copy each).

    The rotors are marched together as one batch of ``plants.bo105``'s right-hand side (its
    leading axes are batch axes), which costs little more than one run; the copies do not
    interact.  A copy whose voltage exceeds ``max_voltage`` (or whose state stops being finite)
    is stopped there (``diverged_at``) and the others go on.

    Parameters
    ----------
    trim_result : plants.bo105.TrimResult
        Trim at 140 samples per revolution.
    controllers : sequence
        ``StaticGainController``, ``DynamicController`` (or anything with ``reset()`` and
        ``step(j, y) -> (blades,)`` volts), or None for the open loop.
    revolutions : int
    aero : str, optional
        Aerodynamic model of the run (default: that of the trim); ``"wake"`` needs a wake trim
        (its frozen wake inflow).
    max_voltage : float

    Returns
    -------
    list of ClosedLoopResult
        One per controller, in order.

    Raises
    ------
    periodic.errors.InvalidArgumentError
        If ``aero`` is ``"wake"`` and the trim is not a wake trim.
    """
    tr = trim_result
    rotor = tr.rotor
    aero = tr.aero if aero is None else aero
    if tr.steps_per_rev != SIM_STEPS:
        raise ValueError(f"the trim must use {SIM_STEPS} steps per revolution, got {tr.steps_per_rev}")
    controllers = list(controllers)
    m = len(controllers)
    if m == 0:
        return []
    nb = rotor.n_blades
    p = len(MEASUREMENTS)
    x0 = _bo105._start_state(tr, aero)
    dyn = _bo105._Dynamics(_bo105._model(rotor), tr.operating_point, aero, nb)
    x = np.tile(x0, (m, 1))
    dt = 2.0 * np.pi / (rotor.omega * SIM_STEPS)
    taps = sensor_filter().taps
    L = taps.size
    # filter window (hist[:, 0] = newest): the trimmed orbit before psi = 0, see initial_filter_window
    hist = np.tile(initial_filter_window(tr, L)[None], (m, 1, 1, 1))
    for c in controllers:
        if c is not None:
            c.reset()
    steps = int(revolutions) * CONTROL_STEPS
    n_out = len(_bo105.OUTPUTS)
    ys = np.zeros((steps * DECIMATION, m, nb, n_out))
    Vs = np.zeros((steps * DECIMATION, m, nb))
    meas = np.zeros((steps, m, nb, p))
    volt = np.zeros((m, nb))
    diverged = [None] * m
    length = [steps] * m  # controller steps recorded per copy
    active = np.ones(m, dtype=bool)
    for j in range(steps):
        t0 = j * DECIMATION * dt
        # sensors at the start of the hold interval (outputs do not depend on the voltage, D = 0)
        _, y0 = dyn(t0, x, volt, tr.controls)
        hist = np.roll(hist, 1, axis=1)
        hist[:, 0] = y0[..., :p]
        yf = np.tensordot(taps, hist, axes=(0, 1))  # (m, blades, 6)
        meas[j] = yf
        for i, c in enumerate(controllers):
            if not active[i]:
                continue
            v = np.zeros(nb) if c is None else np.asarray(c.step(j, yf[i]), dtype=float).reshape(nb)
            if not (np.all(np.isfinite(v)) and np.max(np.abs(v)) <= max_voltage):
                diverged[i], length[i], active[i] = j, j, False
                v = np.zeros(nb)
                x[i] = x0  # parked on the trim: no overflow in the batch
            volt[i] = v
        if not active.any():
            break
        with np.errstate(all="ignore"):
            for i in range(DECIMATION):
                x, y = _bo105._sample(dyn, t0 + i * dt, x, volt, tr.controls, dt, tr.substeps)
                ys[j * DECIMATION + i] = y
                Vs[j * DECIMATION + i] = volt
        bad = active & ~np.all(np.isfinite(x), axis=1)
        for i in np.flatnonzero(bad):
            diverged[i], length[i], active[i] = j, j + 1, False
            x[i], volt[i] = x0, 0.0
    out = []
    for i in range(m):
        n = length[i] * DECIMATION
        y, V = ys[:n, i], Vs[:n, i]
        psi = 2.0 * np.pi * np.arange(n) / SIM_STEPS
        hub = _bo105.hub_loads(y[..., 0], y[..., 6], psi, root_offset=rotor.root_offset)
        n_meas = steps if diverged[i] is None else diverged[i] + 1  # the stopping step was measured
        out.append(ClosedLoopResult(psi, hub, y, V, meas[:n_meas, i], aero, diverged[i]))
    return out


def hub_harmonics(result: ClosedLoopResult, orders=(4, 8, 12), last_revolutions: int = 10) -> np.ndarray:
    """Amplitudes (len(orders), 3) of the hub-load harmonics over the last whole revolutions."""
    tail = result.hub[-last_revolutions * SIM_STEPS :]
    return _bo105.harmonics(tail, SIM_STEPS, list(orders))

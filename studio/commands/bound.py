"""``pstudio bound``: the trajectory bound of Camino & Santos 2018, Lemma 7 (Fig. 4).

:func:`run` closes the continuous plant with the fixed controller (a design file, or the
H2 design at the nominal plant), computes the bound :math:`\\bar\\rho(t)` and sampled
trajectories (:func:`robustness.bound.trajectory_bound`), its decrease condition, and
optionally the white-noise responses of Figs 2--3
(:func:`robustness.bound.white_noise_responses`); it returns the JSON document of
DESIGN.md (``rho_bar``, ``max_ratio``, ...).  :func:`print_result` prints the summary.
"""

from __future__ import annotations

from pathlib import Path

from periodic import ContinuousPeriodicSystem, InvalidArgumentError
from periodic.validation import integer, positive_integer, positive_number

__all__ = ["NOISE_OUTPUTS", "run", "print_result"]

#: Named states for the white-noise figures (Camino & Santos 2018, Figs 2--3).
NOISE_OUTPUTS = {
    "plants.rotor_blade:system": {"hub x-position [m]": 0, "blade 1 tip deflection [m]": 2},
}


def run(
    plant: str,
    params: dict | None = None,
    *,
    design=None,
    periods: int = 10,
    samples: int = 100,
    rho0: float = 1.0,
    steps_per_period: int = 200,
    seed: int = 0,
    noise: bool = False,
    noise_periods: int = 50,
    noise_intensity: float = 100.0,
    out="out/bound",
) -> dict:
    """``pstudio bound PLANT``: the Lemma 7 bound of the closed loop, and optionally noise responses.

    Parameters
    ----------
    plant : str
        Built-in name or ``module:function`` of a continuous-time generalized plant.
    params : dict, optional
        Plant parameters.
    design : path, optional
        The controller file (default: the H2 design at the nominal plant).
    periods, samples, rho0, steps_per_period
        Horizon in periods (>= 2), number of initial conditions on the sphere of radius
        ``rho0``, grid points per period (:func:`robustness.bound.trajectory_bound`).
    seed : int
        Number of the reproducible random draw (initial conditions and noise).
    noise : bool
        Also the white-noise responses (open vs closed loop).
    noise_periods, noise_intensity
        Record length (>= 2 periods) and intensity W = value * I of the noise.
    out : path
        Folder of the figures.
    """
    from periodic.analysis.floquet import floquet
    from robustness.bound import trajectory_bound, white_noise_responses
    from robustness.plots import plot_noise_response, plot_trajectory_bound
    from studio.commands import _fixed_gain
    from studio.plant_loader import load_plant, plant_reference

    # cheap checks first: no plant is built and no design is run before they pass
    integer("periods", periods, minimum=2)
    positive_integer("samples", samples)
    positive_number("rho0", rho0)
    positive_integer("steps_per_period", steps_per_period)
    if noise:
        integer("noise_periods", noise_periods, minimum=2)
        positive_number("noise_intensity", noise_intensity)
    params = dict(params or {})
    nominal = load_plant(plant, params)
    if not isinstance(nominal, ContinuousPeriodicSystem):
        raise InvalidArgumentError("PLANT", "the trajectory bound of Lemma 7 is for continuous-time plants")
    gain = _fixed_gain._controller(plant, nominal, params, design)
    closed = gain.closed_loop(nominal)
    bound = trajectory_bound(
        closed, periods=periods, samples=samples, rho0=rho0, steps_per_period=steps_per_period, seed=seed,
    )
    out = Path(out)
    files = [plot_trajectory_bound(bound, out / "trajectory_bound.png")]
    doc = {
        "plant": plant,
        "controller": gain.source,
        "periods": periods,
        "samples": samples,
        "rho0": rho0,
        "rho_bar": {"t": bound.t.tolist(), "value": bound.rho_bar.tolist()},
        "max_ratio": bound.max_ratio,
        "decrease_condition": bound.decrease.to_dict(),
        "closed_loop": {"spectral_radius": floquet(closed).spectral_radius},
    }
    if noise:
        outputs = NOISE_OUTPUTS.get(plant_reference(plant), {"x[0]": 0})
        resp = white_noise_responses(
            nominal, gain, outputs, periods=noise_periods, intensity=noise_intensity, seed=seed
        )
        doc["noise"] = resp.to_dict()
        files += [plot_noise_response(resp, i, out / f"noise_{i}.png") for i in range(len(outputs))]
    doc["files"] = [str(f) for f in files]
    return doc


def print_result(r: dict) -> None:
    """Human summary of a ``bound`` document."""
    dec = r["decrease_condition"]
    print(f"Lemma 7 bound for {r['plant']} over {r['periods']} periods, {r['samples']} trajectories with |x0| = {r['rho0']}")
    print(f"  max |x(t)| / rho_bar(t) = {r['max_ratio']:.15f} (<= 1 by the lemma)")
    print(f"  rho_bar: max {max(r['rho_bar']['value']):.6g}, at the end {r['rho_bar']['value'][-1]:.6g}; "
          f"closed-loop spectral radius {r['closed_loop']['spectral_radius']:.10g}")
    held = "holds for every" if dec["holds_for_all_t1"] else f"holds for {100 * dec['fraction_holds']:.1f} % of the"
    print(f"  decrease condition rho_bar(t1 + T) < rho_bar(t1): {held} t1 in {dec['t1_range']} "
          f"(ratio {dec['min_ratio']:.4g} .. {dec['max_ratio']:.4g})")
    if "noise" in r:
        nz = r["noise"]
        for lab, a, b in zip(nz["outputs"], nz["rms_open_loop"], nz["rms_closed_loop"]):
            print(f"  white noise {lab}: RMS open loop {a:.4g}, closed loop {b:.4g}")
    for f in r["files"]:
        print(f"  {f}")

"""Robustness of periodic feedback loops: parameter sweeps, stability regions, bounds.

After Camino & Santos, ISMA 2018, Sec. 2.3 and Figs 2--7: a controller
designed at the nominal plant is connected to perturbed plants.

* :mod:`robustness.grid` -- parameter axes and tensor grids (``NAME=LO:HI:COUNT``);
* :mod:`robustness.controller` -- the fixed state-feedback gain and its closed loops;
* :mod:`robustness.mechanical` -- batched closed-loop multipliers under exact mass and
  damping scaling (``M -> alpha M``, ``D -> beta D``);
* :mod:`robustness.sweep` -- sweeps over any plant parameters, as labelled datasets;
* :mod:`robustness.executors` -- in process, local processes, or Dask;
* :mod:`robustness.store` -- chunk files, manifest and dataset on disk (atomic, resumable);
* :mod:`robustness.montecarlo` -- random perturbations: stable fraction, H2 quantiles;
* :mod:`robustness.bound` -- the trajectory bound of Lemma 7 and white-noise responses;
* :mod:`robustness.plots` -- the figures (gamma surface, stability region, bound, noise).
"""

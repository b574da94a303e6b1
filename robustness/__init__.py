"""Robustness of periodic feedback loops: parameter sweeps, stability regions, bounds.

After Camino & Santos, ISMA 2018, Sec. 2.3 and Figs 2--7: a controller
designed at the nominal plant is connected to perturbed plants -- or, in an open-loop
sweep, the plant's own multipliers are mapped (the Ince--Strutt chart of the Mathieu
equation, McLachlan 1947).  Plants are named by text references (``"module:function"``,
resolved by :func:`plants.loader.resolve`), so that sweeps run on other processes.

* :mod:`robustness.grid` -- parameter axes and tensor grids (``NAME=LO:HI:COUNT``);
* :mod:`robustness.controller` -- the fixed state-feedback gain and its closed loops;
* :mod:`robustness.mechanical` -- batched closed-loop multipliers under exact mass and
  damping scaling (``M -> alpha M``, ``D -> beta D``);
* :mod:`robustness.sweep` -- sweeps over any plant parameters, closed or open loop, as
  labelled datasets with a stability class per point (asymptotic, marginal, unstable);
* :mod:`robustness.executors` -- in process, local processes, or Dask;
* :mod:`robustness.store` -- chunk files, manifest and dataset on disk (atomic, resumable);
* :mod:`robustness.montecarlo` -- random perturbations: stable fraction, H2 quantiles;
* :mod:`robustness.bound` -- the trajectory bound of Lemma 7 and white-noise responses;
* :mod:`robustness.plots` -- the figures (gamma surface, stability region, bound, noise);
* :mod:`robustness.ince_strutt` -- the transition curves of the Mathieu equation, drawn on
  its stability chart as a check.

Errors name the arguments of these functions (``axes``, ``workers``, ``rtol``, ...); the
command line translates them into its flags.
"""

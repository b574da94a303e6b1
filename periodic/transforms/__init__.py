"""Transformations of periodic systems into other systems.

* :mod:`periodic.transforms.lifting` -- time lifting, cyclic reformulation, python-control;
* :mod:`periodic.transforms.closed_loop` -- state, static and dynamic output-feedback loops;
* :mod:`periodic.transforms.discretize` -- exact sampled-data (zero-order hold) plants.
"""

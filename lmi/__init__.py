"""LMI formulations, synthesis, certificates and solver back ends for periodic systems.

Layers (each a module, each importable on its own):

* :mod:`lmi.problem` -- LMI problems as data (variables, affine matrix expressions, SDPs);
* :mod:`lmi.formulations` -- periodic Lyapunov / H2 analysis / state-feedback LMIs
  (cyclic, lifted, segmented); :mod:`lmi.robust`, :mod:`lmi.output_feedback`,
  :mod:`lmi.static_output_feedback` -- robust, dynamic and static output feedback;
  :mod:`lmi.box_check` -- a robust gain checked on a grid of its parameter box;
  :mod:`lmi.constrained` -- H2 state feedback with a control-variance bound;
* :mod:`lmi.sparse_clarabel`, :mod:`lmi.cvxpy_model`, :mod:`lmi.solvers` -- the solver
  layer (direct sparse Clarabel by default; Clarabel, CVXOPT and SCS through cvxpy);
* :mod:`lmi.state_feedback`, :mod:`lmi.sampled_data`, :mod:`lmi.scaling`,
  :mod:`lmi.designs` -- certified designs and the command-line entry point
  :func:`lmi.designs.run_lmi_design`.

Conventions are DESIGN.md's: ``u = K x``, discrete H2 norms summed over the period.
"""

from .box_check import BoxCheck, check_box
from .constrained import control_variance_state_feedback
from .designs import run_lmi_design
from .errors import InaccurateSolveError, InfeasibleLMIError, ProblemTooLargeError
from .output_feedback import lmi_output_feedback
from .robust import robust_state_feedback
from .sampled_data import sampled_data_plant
from .solvers import SOLVERS, solve_sdp
from .state_feedback import lmi_state_feedback
from .static_output_feedback import lmi_static_output_feedback

__all__ = [
    "run_lmi_design",
    "lmi_state_feedback",
    "lmi_output_feedback",
    "lmi_static_output_feedback",
    "robust_state_feedback",
    "control_variance_state_feedback",
    "check_box",
    "BoxCheck",
    "sampled_data_plant",
    "solve_sdp",
    "SOLVERS",
    "InfeasibleLMIError",
    "InaccurateSolveError",
    "ProblemTooLargeError",
]

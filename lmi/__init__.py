"""LMI formulations, synthesis, certificates and solver back ends for periodic systems.

Layers, lowest first (see ARCHITECTURE.md):

* :mod:`lmi.errors`, :mod:`lmi.problem` -- typed errors; LMI problems as data (variables,
  affine matrix expressions, SDPs);
* :mod:`lmi.formulations` -- the LMIs as written in the papers: periodic Lyapunov, H2
  analysis and state feedback (cyclic, lifted, segmented), robust polytopic, dynamic and
  static output feedback, control-variance bounds;
* :mod:`lmi.backends` -- direct sparse Clarabel (default), and Clarabel, CVXOPT and SCS
  through cvxpy, with a memory guard before every interior-point solve;
* :mod:`lmi.design` -- certified designs: build, solve, then certify independently
  (closed-loop Floquet multipliers, H2 from a periodic Lyapunov equation).

Conventions are DESIGN.md's: ``u = K x``, discrete H2 norms summed over the period.
"""

from lmi.design.box_check import BoxCheck, check_box
from lmi.design.constrained import control_variance_state_feedback
from lmi.errors import InaccurateSolveError, InfeasibleLMIError, ProblemTooLargeError
from lmi.design.output_feedback import lmi_output_feedback
from lmi.design.robust import robust_state_feedback
from lmi.design.sampled_data import sampled_data_plant
from lmi.backends.solvers import SOLVERS, solve_sdp
from lmi.design.state_feedback import lmi_state_feedback
from lmi.design.static_output_feedback import lmi_static_output_feedback

__all__ = [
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

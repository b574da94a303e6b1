"""The fixed controller of ``pstudio sweep`` and ``pstudio bound`` (shared by both commands).

A robustness study keeps the controller fixed and varies the plant (Camino & Santos
2018, Sec. 2.3): the gain of a design file (``--design FILE``, from ``pstudio design
--save``) or the H2 state feedback designed at the nominal plant (periodic Riccati
equation).  Both commands call :func:`_controller` through this module, so a test can
replace it to prove that cheap option checks come before any design.
"""

from __future__ import annotations

import sys

__all__: list[str] = []


def _controller(label: str, plant, params: dict, design=None):
    """The fixed gain: the design file ``design``, or the Riccati H2 design of ``plant``.

    Parameters
    ----------
    label : str
        How the user named the plant (for the records).
    plant : periodic system
        The nominal plant.
    params : dict
        Its parameters (for the records).
    design : path, optional
        A file written by ``pstudio design --save``.

    Returns
    -------
    robustness.controller.StateFeedbackGain
        Checked against ``plant`` (time kind, period, dimensions).
    """
    from periodic.design.h2_feedback import h2_state_feedback
    from robustness.controller import StateFeedbackGain
    from studio.commands.design import load_design

    if design:
        gain = StateFeedbackGain.from_design(load_design(design), source=str(design))
    else:
        print(f"designing the H2 state feedback at the nominal plant {label} {params or ''}...", file=sys.stderr)
        result = h2_state_feedback(plant)
        gain = StateFeedbackGain(
            result.controller["K"], float(plant.period), plant.time,
            source=f"riccati H2 state feedback at nominal {label} {sorted(params.items())}",
        )
    gain.check_plant(plant)
    return gain

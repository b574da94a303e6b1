"""Shared helpers of the robustness tests (no tests here).

* :func:`nominal_design` -- the rotor-blade H2 (Riccati) design, computed once per test
  session and saved as ``pstudio design --save`` would;
* :func:`pstudio` -- ``studio.cli.main`` with the ``sweep``/``bound`` commands of
  :mod:`studio.commands.robustness` registered (until the lead wires them into the
  parser, this adds them; afterwards it is plain ``main``).
"""

from __future__ import annotations

import functools
import sys
import tempfile
from pathlib import Path

import numpy as np

TESTS_DIR = Path(__file__).resolve().parent


@functools.lru_cache(maxsize=None)
def nominal_design() -> Path:
    """Path of the saved nominal rotor-blade design (one Riccati solve per session)."""
    from periodic.design.h2_feedback import h2_state_feedback
    from plants import rotor_blade
    from studio.commands.design import save_design

    result = h2_state_feedback(rotor_blade.system())
    folder = Path(tempfile.mkdtemp(prefix="pstudio-robustness-"))
    return save_design(result, folder / "rotor_design.npz", "rotor-blade", {})


def nominal_gain():
    from robustness.controller import StateFeedbackGain
    from studio.commands.design import load_design

    return StateFeedbackGain.from_design(load_design(nominal_design()), source="nominal")


def pstudio(argv: list[str]) -> int:
    """``studio.cli.main`` with the robustness commands registered."""
    import studio.cli as cli
    from studio.commands import sweep as robustness_commands  # the branch below is dead: sweep and bound are in the parser

    original = cli._build_parser

    def build():
        parser = original()
        sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
        if "sweep" not in sub.choices:
            robustness_commands.register(sub, cli._emit)
        return parser

    cli._build_parser = build
    try:
        return cli.main(list(argv))
    finally:
        cli._build_parser = original


def subprocess_command(*argv: str) -> list[str]:
    """The command line running :func:`pstudio` with ``argv`` in a fresh interpreter."""
    code = (
        f"import sys; sys.path.insert(0, {str(TESTS_DIR)!r}); "
        "from test_robustness_support import pstudio; sys.exit(pstudio(sys.argv[1:]))"
    )
    return [sys.executable, "-c", code, *argv]


def closed_loop_monodromy_dop853(alpha: float, beta: float, gain, rtol: float = 1e-12) -> np.ndarray:
    """Independent reference: DOP853 on dPhi/dt = A_cl(t) Phi over one period.

    A_cl is built the way a user would: the plant from ``rotor_blade.system(alpha, beta)``
    (its own state-space construction) closed with K(t) by
    :func:`periodic.transforms.closed_loop.state_feedback_loop`.
    """
    from scipy.integrate import solve_ivp

    from plants import rotor_blade

    closed = gain.closed_loop(rotor_blade.system(alpha, beta))
    n = closed.n_states

    def rhs(t, y):
        return (closed.A(t) @ y.reshape(n, n)).ravel()

    with single_threaded_blas():
        sol = solve_ivp(rhs, (0.0, closed.period), np.eye(n).ravel(), method="DOP853", rtol=rtol, atol=rtol)
    return sol.y[:, -1].reshape(n, n)


def single_threaded_blas():
    """One BLAS thread: K(t) is a small complex GEMM per call, which a threaded OpenBLAS
    on a busy machine slows down by more than an order of magnitude."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")

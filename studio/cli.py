"""``pstudio``: the Periodic Studio command line (contract in DESIGN.md).

This module holds the parser, the dispatch to the sub-commands (:mod:`studio.commands`:
each has a ``run`` returning the JSON document and a ``print_result`` for the human
summary) and the error contract: a single line on stderr starting with ``error:``, exit
status 2 for bad input (:class:`periodic.InvalidArgumentError`, bad options), 1 for a
numerical failure (:class:`periodic.NumericalError`), and no traceback unless
``--debug``.  With ``--json`` exactly one JSON object is written to stdout.

Libraries name their own arguments in their errors (``rtol``, ``workers``, ``axes``);
:data:`FLAGS` maps those names to the flag that carries them in each sub-command, and
the ``error:`` line shows the flag.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import traceback

from periodic import InvalidArgumentError, NumericalError

__all__ = ["FLAGS", "main"]

#: Per sub-command: the argument name a library error carries -> the flag (or positional)
#: that sets it.  Names not listed are shown as they are (plant parameters, matrices).
FLAGS: dict[str, dict[str, str]] = {
    "analyze": {
        "reference": "PLANT", "rtol": "--rtol", "intervals": "--intervals",
        "breakpoints": "--breakpoints", "times": "--breakpoints",
    },
    "design": {"reference": "PLANT", "points": "--box-points"},
    "identify": {"path": "DATA.npz", "period": "--period", "order": "--order", "decimate": "--decimate"},
    "sweep": {
        "reference": "PLANT", "plant": "PLANT", "axes": "--grid", "names": "--grid", "points": "--grid",
        "fixed": "--param", "gain": "--design", "design": "--design", "rtol": "--rtol", "atol": "--atol",
        "workers": "--workers", "chunk_size": "--chunk-size", "address": "--dask", "dask": "--dask",
        "directory": "--out", "store": "--out", "resume": "--resume",
    },
    "bound": {
        "reference": "PLANT", "plant": "PLANT", "gain": "--design", "design": "--design", "periods": "--periods",
        "samples": "--samples", "rho0": "--rho0", "steps_per_period": "--steps-per-period",
        "noise_periods": "--noise-periods", "noise_intensity": "--noise-intensity", "intensity": "--noise-intensity",
    },
    "bo105": {"out": "--out", "quick": "--quick", "validation_aero": "--validation-aero", "blade": "--blade"},
    "demo": {"out": "--out"},
}



class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors become one ``error:`` line (exit 2)."""

    def error(self, message):  # noqa: D102 - argparse hook
        raise _UsageError(message)


def _json_default(obj):
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serializable: {type(obj).__name__}")


def _clean(obj):
    """Replace non-finite floats by None so that the output is strict JSON."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    return obj


def _emit(result: dict, as_json: bool, human) -> None:
    if as_json:
        sys.stdout.write(json.dumps(_clean(result), default=_json_default) + "\n")
    else:
        human(result)


def _params(args) -> dict:
    from studio.plant_loader import parse_params

    return parse_params(args.param)


def _breakpoints(text: str | None):
    """``--breakpoints t1,t2,...`` as floats (None when not given)."""
    if text is None:
        return None
    times = []
    for item in text.split(","):
        try:
            times.append(float(item))
        except ValueError:
            raise InvalidArgumentError("--breakpoints", f"expected numbers t1,t2,..., got {item.strip()!r}") from None
    return times


# -- dispatch: parsed arguments -> commands.<name>.run(...), then the printer ------------------

def _cmd_analyze(args) -> int:
    from studio.commands import analyze

    doc = analyze.run(
        args.plant, _params(args), rtol=args.rtol, intervals=args.intervals, breakpoints=_breakpoints(args.breakpoints),
        hinf=args.hinf,
    )
    _emit(doc, args.json, analyze.print_result)
    return 0


def _cmd_design(args) -> int:
    from studio.commands import design

    doc = design.run(args.plant, args.method, _params(args), box_points=args.box_points, save=args.save)
    _emit(doc, args.json, design.print_result)
    return 0


def _cmd_identify(args) -> int:
    from studio.commands import identify

    doc = identify.run(args.data, args.period, args.order, decimate=args.decimate, out=args.out)
    _emit(doc, args.json, identify.print_result)
    return 0


def _cmd_sweep(args) -> int:
    from studio.commands import sweep

    doc = sweep.run(
        args.plant, args.grid, _params(args), open_loop=args.open_loop, design=args.design, out=args.out,
        workers=args.workers, dask=args.dask, resume=args.resume, h2=args.h2, chunk_size=args.chunk_size,
        rtol=args.rtol, atol=args.atol, progress=not args.no_progress,
    )
    _emit(doc, args.json, sweep.print_result)
    return 0


def _cmd_bound(args) -> int:
    from studio.commands import bound

    doc = bound.run(
        args.plant, _params(args), design=args.design, periods=args.periods, samples=args.samples, rho0=args.rho0,
        steps_per_period=args.steps_per_period, seed=args.random_state, noise=args.noise,
        noise_periods=args.noise_periods, noise_intensity=args.noise_intensity, out=args.out,
    )
    _emit(doc, args.json, bound.print_result)
    return 0


def _cmd_bo105(args) -> int:
    from studio.commands import bo105

    _emit(bo105.run(quick=args.quick, out=args.out, validation_aero=args.validation_aero, blade=args.blade), args.json,
          bo105.print_result)
    return 0


def _cmd_demo(args) -> int:
    from studio.commands import demo

    demo.print_result(demo.run(args.out))
    return 0


# -- the parser ------------------------------------------------------------------------

def _method_help() -> str:
    from studio.commands.design import METHODS

    lines = ["design methods:"]
    lines += [f"  {m.name:<11} {m.summary}" for m in METHODS.values()]
    lines += ["", "design options (--param NAME=VALUE; the other parameters go to the plant):"]
    lines += [f"  {m.name:<11} {', '.join(sorted(m.options)) or '(none)'}" for m in METHODS.values()]
    return "\n".join(lines)


def _build_parser() -> _Parser:
    from plants import BUILTIN
    from studio.commands.design import METHODS
    from studio.workflows.bo105.config import BLADES, VALIDATION_AERO, WorkflowConfig

    plant_help = f"built-in name ({', '.join(BUILTIN)}), plant file (.npz/.json), or module:function"
    parser = _Parser(prog="pstudio", description="Periodic Studio: analysis and design of periodic linear systems.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    sub.required = True

    def command(name, func, **kwargs):  # every sub-command also accepts --debug and --help
        p = sub.add_parser(name, **kwargs)
        p.add_argument("--debug", action="store_true", help="show tracebacks")
        p.set_defaults(func=func)
        return p

    def plant_params(p, what="plant parameter (repeatable)"):
        p.add_argument("--param", action="append", metavar="NAME=VALUE", help=what)

    def as_json(p):
        p.add_argument("--json", action="store_true", help="one JSON object on stdout")

    p = command("analyze", _cmd_analyze, help="Floquet multipliers/exponents, stability and H2 norm of a plant")
    p.add_argument("plant", metavar="PLANT", help=plant_help)
    plant_params(p)
    p.add_argument("--rtol", type=float, metavar="R",
                   help="continuous time: relative accuracy of the transition matrices (default 1e-12)")
    p.add_argument("--intervals", type=int, metavar="K",
                   help="continuous time: number of sub-intervals of the period (default from the stiffness)")
    p.add_argument("--breakpoints", metavar="t1,t2,...",
                   help="continuous time: times in [0, T) where the plant's matrices jump or kink")
    p.add_argument("--hinf", action="store_true",
                   help="also the H-infinity (worst-case l2/L2) gain with a proved bracket [lower, upper]")
    as_json(p)

    p = command(
        "design", _cmd_design, help="design a periodic controller and certify it",
        epilog=_method_help(), formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("plant", metavar="PLANT", help=plant_help + "; a generalized plant")
    p.add_argument("--method", required=True, choices=list(METHODS), metavar="METHOD",
                   help=f"design method: {', '.join(METHODS)} (see below)")
    plant_params(p, "plant parameter (a range LO:HI for robust-lmi and pof-lmi) or design option (repeatable)")
    p.add_argument("--save", metavar="FILE", help="write the controller to FILE (.npz)")
    p.add_argument("--box-points", type=int, metavar="P",
                   help="robust-lmi: check the gain on a P-point grid per box axis instead of the default cell "
                        "certificate over the whole box (the default for mass/damping boxes of a mechanical plant; "
                        "otherwise a 4-point grid); 0 = corners only")
    as_json(p)

    p = command(
        "sweep", _cmd_sweep, help="Floquet multipliers over a grid of plant parameters (closed or open loop)",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="example, the Ince-Strutt stability chart of the Mathieu equation:\n"
        "  pstudio sweep mathieu --param damping=0 --grid q=0:1:41 --grid a=-0.5:3:71 --open-loop --out DIR",
    )
    p.add_argument("plant", metavar="PLANT", help="built-in name or module:function")
    p.add_argument("--grid", action="append", required=True, metavar="NAME=LO:HI:COUNT",
                   help="parameter axis (repeatable; NAME=log:LO:HI:COUNT for geometric spacing)")
    plant_params(p, "fixed plant parameter (repeatable)")
    loop = p.add_mutually_exclusive_group()
    loop.add_argument("--open-loop", action="store_true",
                      help="the plant's own multipliers, no controller (e.g. the Ince-Strutt chart of mathieu)")
    loop.add_argument("--design", metavar="FILE",
                      help="controller from pstudio design --save (default: H2 design at the nominal plant)")
    p.add_argument("--out", default="out/sweep", metavar="DIR", help="output folder (default: out/sweep)")
    p.add_argument("--workers", type=int, metavar="N", help="local worker processes (default: CPUs; 1 = in process)")
    p.add_argument("--dask", metavar="ADDRESS|local", help="run the chunks on a Dask cluster")
    p.add_argument("--resume", action="store_true", help="continue an interrupted sweep in --out")
    p.add_argument("--h2", action="store_true", help="also the H2 norm at every point (slow)")
    p.add_argument("--chunk-size", type=int, default=16, metavar="N", help="points per chunk (default 16)")
    p.add_argument("--rtol", type=float, default=1e-10, metavar="R", help="relative accuracy of gamma (default 1e-10)")
    p.add_argument("--atol", type=float, default=0.0, metavar="A",
                   help="absolute accuracy of gamma, alpha/beta path (default 0; e.g. 1e-14 is faster deep in the stable region)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    as_json(p)

    p = command("bound", _cmd_bound, help="trajectory bound of Lemma 7 for the closed loop (Camino & Santos 2018)")
    p.add_argument("plant", metavar="PLANT", help="built-in name or module:function (continuous time)")
    plant_params(p)
    p.add_argument("--design", metavar="FILE", help="controller from pstudio design --save (default: H2 design)")
    p.add_argument("--periods", type=int, default=10, metavar="P", help="horizon in periods (default 10)")
    p.add_argument("--samples", type=int, default=100, metavar="S", help="random initial conditions (default 100)")
    p.add_argument("--rho0", type=float, default=1.0, metavar="R", help="radius of the initial-condition ball (default 1)")
    p.add_argument("--steps-per-period", type=int, default=200, metavar="N", help="time grid (default 200)")
    p.add_argument("--random-state", type=int, default=0, metavar="N",
                   help="which reproducible random draw of initial conditions and noise (default 0)")
    p.add_argument("--seed", type=int, dest="random_state", default=argparse.SUPPRESS, help=argparse.SUPPRESS)  # former name
    p.add_argument("--noise", action="store_true", help="also the white-noise responses (Figs 2-3)")
    p.add_argument("--noise-periods", type=int, default=50, metavar="P", help="noise record length (default 50)")
    p.add_argument("--noise-intensity", type=float, default=100.0, metavar="W", help="W = value * I (default 100)")
    p.add_argument("--out", default="out/bound", metavar="DIR", help="output folder (default: out/bound)")
    as_json(p)

    p = command("identify", _cmd_identify, help="periodic subspace identification from u/y records (.npz)")
    p.add_argument("data", metavar="DATA.npz", help="records: u, y (samples, channels) or u0, y0, u1, y1, ...")
    p.add_argument("--period", type=int, required=True, metavar="N", help="samples per period in the data")
    p.add_argument("--order", type=int, metavar="n", help="model order (default: from the singular-value gap)")
    p.add_argument("--decimate", type=int, metavar="q", help="keep every q-th sample (anti-alias filtered)")
    p.add_argument("--out", default=".", metavar="DIR", help="where the model and the plot are written")
    as_json(p)

    p = command("bo105", _cmd_bo105, help="the Bo105 individual-blade-control workflow (Brillante et al. 2016)")
    p.add_argument("--quick", action="store_true", help="short records (a quick run; the numbers are indicative only)")
    p.add_argument("--out", default="bo105", metavar="DIR", help="report section, figures and results.json (default: bo105)")
    p.add_argument("--validation-aero", choices=VALIDATION_AERO, default=WorkflowConfig.validation_aero,
                   help="validation aerodynamics: Pitt-Peters dynamic inflow (default) or with the prescribed tip-vortex wake")
    p.add_argument("--blade", choices=BLADES, default=WorkflowConfig.blade,
                   help="blade: the modes up to 6/rev with a pitch link (default) or Table 1's 2 flap/1 lag/1 torsion modes")
    as_json(p)

    p = command("demo", _cmd_demo, help="run the studio's main job and write a report (Markdown + PNG)")
    p.add_argument("--out", default="report", metavar="DIR", help="report folder (default: report)")
    return parser


def _error_line(exc: InvalidArgumentError, command: str | None) -> str:
    flag = FLAGS.get(command or "", {}).get(exc.argument, exc.argument)
    return f"error: {flag}: {exc.message}"


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``pstudio`` console script; returns the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
    parser = _build_parser()
    command = None
    try:
        args = parser.parse_args(argv)
        command = args.command
        return int(args.func(args) or 0)
    except _UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except InvalidArgumentError as exc:
        if debug:
            traceback.print_exc()
        print(_error_line(exc, command), file=sys.stderr)
        return 2
    except NumericalError as exc:
        if debug:
            traceback.print_exc()
        print(f"error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # a bug: still one line, unless --debug
        if debug:
            traceback.print_exc()
        print(f"error: internal error ({type(exc).__name__}: {exc}); rerun with --debug", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

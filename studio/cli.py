"""``pstudio``: the Periodic Studio command line (contract in DESIGN.md).

Errors follow one contract: a single line on stderr starting with ``error:``, exit
status 2 for bad input (:class:`periodic.InvalidArgumentError`, bad options), 1 for a
numerical failure (:class:`periodic.NumericalError`), and no traceback unless ``--debug``.
With ``--json`` exactly one JSON object is written to stdout.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import traceback

from periodic import InvalidArgumentError, NumericalError

__all__ = ["main"]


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


def _print_analysis(r: dict) -> None:
    unit = "s" if r["time"] == "continuous" else "samples"
    fl = r["floquet"]
    print(f"{r['time']} periodic system, period {r['period']} {unit}, {r['n_states']} states")
    print(f"spectral radius {fl['spectral_radius']:.12g} -> {'stable' if fl['stable'] else 'UNSTABLE'}")
    label = "exponent log(mu)/T" if r["time"] == "continuous" else "exponent mu^(1/N)"
    print(f"{'multiplier':>36}   {label}")
    for (mr, mi), (er, ei) in zip(fl["multipliers"], fl["exponents"]):
        print(f"{mr:>17.10g} {mi:+.10g}j   {er:.10g} {ei:+.10g}j")
    h2 = r["h2_norm"]
    print("H2 norm: " + ("undefined (unstable or feedthrough)" if h2 is None else f"{h2:.12g}"))
    print(f"Liouville check: relative error {fl['liouville_error']:.2e}")


def _cmd_analyze(args) -> int:
    from studio.commands.analyze import analyze
    from studio.plant_loader import load_plant, parse_params

    system = load_plant(args.plant, parse_params(args.param))
    result = analyze(system)
    result["plant"] = args.plant
    _emit(result, args.json, _print_analysis)
    return 0


def _print_design(r: dict) -> None:
    cl = r["closed_loop"]
    print(f"method {r['method']} ({r['solver']['name']}), {r['solver']['time_s']:.3f} s, status {r['solver']['status']}")
    ol = r["h2_open_loop"]
    print(f"H2 open loop   {'unstable' if ol is None else format(ol, '.10g')}")
    print(f"H2 closed loop {r['h2_closed_loop']:.10g}  (certified; design objective {r['objective']})")
    print(f"closed-loop spectral radius {cl['spectral_radius']:.10g} -> {'stable' if cl['stable'] else 'UNSTABLE'}")
    for row in r["details"].get("vertices", []):
        print(
            f"vertex {row['vertex']}: certified H2 {row['h2_certified']:.8g} <= guaranteed {row['h2_guaranteed']:.8g}, "
            f"spectral radius {row['spectral_radius']:.6g}"
        )
    cv = r["details"].get("control_variance")
    if cv:
        kind = "max over steps" if cv["per_step"] else "mean over the period"
        value = max(cv["certified_per_step"]) if cv["per_step"] else cv["certified_mean"]
        print(f"control variance ({kind}) {value:.8g} <= bound {cv['bound']:.8g}{' (active)' if cv['active'] else ''}")
    sd = r["details"].get("sampled_data")
    if sd:
        line = f"sampled-data design, N = {sd['steps']} samples per period"
        if sd.get("excess_over_continuous") is not None:
            line += f"; continuous optimum (PRDE) {sd['continuous_optimum']:.10g}, excess {100 * sd['excess_over_continuous']:+.3f} %"
        print(line)
    box = r["details"].get("box_check")
    if box:
        w = box["worst"]
        print(
            f"box grid ({box['points']} points): {'all stable' if box['stable'] else 'UNSTABLE somewhere'}, "
            f"max spectral radius {box['max_spectral_radius']:.6g}, worst H2 {w['h2']:.8g} at {w['point']}"
        )


def _cmd_design(args) -> int:
    from studio.commands.design import robust_box, run_design, save_design, split_params
    from studio.plant_loader import load_plant, parse_params

    options, plant_params = split_params(parse_params(args.param))
    box = None
    if args.box_points is not None and args.method != "robust-lmi":
        raise InvalidArgumentError("--box-points", "applies to --method robust-lmi only")
    points = 4 if args.box_points is None else args.box_points
    if points != 0 and points < 2:
        raise InvalidArgumentError("--box-points", f"must be 0 or at least 2, got {points}")
    ranged = any(isinstance(v, str) and ":" in v for v in plant_params.values())
    if ranged and args.method not in ("robust-lmi", "pof-lmi"):
        name = next(k for k, v in plant_params.items() if isinstance(v, str) and ":" in v)
        raise InvalidArgumentError("--param", f"{name}={plant_params[name]}: ranges LO:HI apply to robust-lmi and pof-lmi only")
    if args.method == "robust-lmi" or (args.method == "pof-lmi" and ranged):
        centre, corners, ranges, fixed = robust_box(plant_params)
        system = load_plant(args.plant, centre)
        options["vertices"] = [load_plant(args.plant, corner) for corner in corners]
        box = ranges if args.method == "robust-lmi" else None
    else:
        system = load_plant(args.plant, plant_params)
    result = run_design(system, args.method, options)
    if box is not None and points:
        from lmi.design.box_check import check_box

        check = check_box(
            lambda **p: load_plant(args.plant, p), box, result.controller["K"], points=points, fixed=fixed
        )
        result.details["box_check"] = check.to_dict()
    doc = result.to_dict()
    doc["plant"] = args.plant
    if args.save:
        doc["saved"] = str(save_design(result, args.save, args.plant, plant_params))
    _emit(doc, args.json, _print_design)
    return 0


def _print_identify(r: dict) -> None:
    print(f"identified order {r['order']} (period {r['period']}), normalized output error {r['fit']:.3e}")
    fl = r["floquet"]
    print(f"model spectral radius {fl['spectral_radius']:.8g} -> {'stable' if fl['stable'] else 'UNSTABLE'}")
    print(f"model written to {r['model']}; singular values plotted in {r['plot']}")


def _cmd_identify(args) -> int:
    from pathlib import Path

    from periodic.identification.subspace import identify, load_records, plot_singular_values, save_model

    records = load_records(args.data)
    result = identify(records.u, records.y, args.period, args.order, decimate=args.decimate, phase=records.phase)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = Path(args.data).stem
    doc = result.as_dict()
    doc["model"] = str(save_model(result.system, out / f"{stem}_model.npz"))
    doc["plot"] = str(plot_singular_values(result, out / f"{stem}_singular_values.png"))
    _emit(doc, args.json, _print_identify)
    return 0


def _cmd_demo(args) -> int:
    from studio.workflows.demo import run_demo

    out = run_demo(args.out, progress=sys.stderr)
    print(f"report written to {out}", file=sys.stderr)
    return 0


def _build_parser() -> _Parser:
    parser = _Parser(prog="pstudio", description="Periodic Studio: analysis and design of periodic linear systems.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)
    _add = sub.add_parser

    def add_parser(name, **kwargs):  # every sub-command also accepts --debug
        p = _add(name, **kwargs)
        p.add_argument("--debug", action="store_true", help="show tracebacks")
        return p

    sub.add_parser = add_parser
    sub.required = True

    p = sub.add_parser("analyze", help="Floquet multipliers/exponents and H2 norm of a plant")
    p.add_argument("plant", metavar="PLANT", help="built-in name, .npz/.json file, or module:function")
    p.add_argument("--param", action="append", metavar="NAME=VALUE", help="plant parameter (repeatable)")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.set_defaults(func=_cmd_analyze)

    from studio.commands.design import METHODS

    p = sub.add_parser("design", help="design a periodic controller and certify it")
    p.add_argument("plant", metavar="PLANT", help="built-in name, .npz/.json generalized plant, or module:function")
    p.add_argument("--method", required=True, choices=sorted(METHODS), help="design method")
    p.add_argument("--param", action="append", metavar="NAME=VALUE", help="plant parameter or design option")
    p.add_argument("--save", metavar="FILE", help="write the controller to FILE (.npz)")
    p.add_argument(
        "--box-points", type=int, metavar="P",
        help="robust-lmi: check the gain on a P-point grid per box axis (default 4; 0 = corners only)",
    )
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.set_defaults(func=_cmd_design)

    p = sub.add_parser("identify", help="periodic subspace identification from u/y records (.npz)")
    p.add_argument("data", metavar="DATA.npz", help="records: u, y (samples, channels) or u0, y0, u1, y1, ...")
    p.add_argument("--period", type=int, required=True, metavar="N", help="samples per period in the data")
    p.add_argument("--order", type=int, metavar="n", help="model order (default: from the singular-value gap)")
    p.add_argument("--decimate", type=int, metavar="q", help="keep every q-th sample (anti-alias filtered)")
    p.add_argument("--out", default=".", metavar="DIR", help="where the model and the plot are written")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.set_defaults(func=_cmd_identify)

    p = sub.add_parser("demo", help="run the studio's main job and write a report (Markdown + PNG)")
    p.add_argument("--out", default="report", metavar="DIR", help="report folder (default: report)")
    p.set_defaults(func=_cmd_demo)

    from studio.commands import robustness as robustness_commands

    robustness_commands.register(sub, _emit)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``pstudio`` console script; returns the exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
    parser = _build_parser()
    try:
        args = parser.parse_args(argv)
        return int(args.func(args) or 0)
    except _UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except InvalidArgumentError as exc:
        if debug:
            traceback.print_exc()
        print(f"error: {exc}", file=sys.stderr)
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

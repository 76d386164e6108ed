"""The ``trackcore`` command line (also ``python -m trackcore``).

Thin: it parses arguments and calls :mod:`trackcore.registry` and
:mod:`trackcore.studies`; there is no physics here.

    trackcore models
    trackcore parameters
    trackcore receptance MODEL [--f-min 10] [--f-max 2000] [--points 400]
                         [--load-position sleeper|midspan] [--load CASE]
                         [--param NAME=VALUE ...] [--option NAME=VALUE ...]
                         [--csv FILE] [--plot FILE.png]
    trackcore study NAME|all --out DIR

Misuse (unknown model, parameter, option, study or load case; a bad value) prints one
line ``trackcore: error: ...`` on stderr and exits with status 2.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import registry
from .parameters import ParameterError, TrackParameters, parameter_info
from .reduction import progress_text
from .system import log_frequencies

__all__ = ["main"]

EXIT_USAGE = 2


class UsageError(Exception):
    """Command-line misuse: reported in one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage block) raised as :class:`UsageError`."""

    def error(self, message):
        raise UsageError(message)


def _pairs(items, what: str) -> dict[str, str]:
    out = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise UsageError(f"{what} expects NAME=VALUE, got {item!r}")
        if name in out:
            raise UsageError(f"{what} {name} given twice")
        out[name] = value
    return out


def _parser() -> _Parser:
    p = _Parser(prog="trackcore", description="Railway ballasted-track dynamic models (Shih et al., ICSV24 2017).")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)

    sub.add_parser("models", help="list the registered models and their options")
    sub.add_parser("parameters", help="list the track parameters (--param NAME), defaults and units")

    r = sub.add_parser("receptance", help="point receptance of a model [m/N] as CSV",
                       description="Driving-point receptance (rail displacement / force, both downward, m/N) "
                                   "on log-spaced frequencies.")
    r.add_argument("model", metavar="MODEL", help="registry model name (see `trackcore models`)")
    r.add_argument("--f-min", type=float, default=10.0, help="lowest frequency [Hz] (default 10)")
    r.add_argument("--f-max", type=float, default=2000.0, help="highest frequency [Hz] (default 2000)")
    r.add_argument("--points", type=int, default=400, help="number of log-spaced frequencies (default 400)")
    r.add_argument("--load-position", choices=("sleeper", "midspan"),
                   help="load above a sleeper or at mid-span (models with a load_position option)")
    r.add_argument("--load", metavar="CASE", help="load case of the model (default: its first)")
    r.add_argument("--param", action="extend", nargs="+", metavar="NAME=VALUE", default=[],
                   help="track parameter in SI units (see `trackcore parameters`)")
    r.add_argument("--option", action="extend", nargs="+", metavar="NAME=VALUE", default=[],
                   help="model option (see `trackcore models`)")
    r.add_argument("--csv", metavar="FILE", help="write the CSV here (default: stdout)")
    r.add_argument("--plot", metavar="FILE.png", help="also write a magnitude/phase plot")

    s = sub.add_parser("study", help="reproduce a study of the paper (CSV, PNG, Markdown)")
    s.add_argument("name", metavar="NAME", help="a study (table3, table4, figure5, ...; a wrong name lists them) "
                                                "or 'all'")
    s.add_argument("--out", metavar="DIR", required=True, help="output folder (created if missing)")
    return p


def _progress(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _reduction_progress(state: dict) -> None:
    _progress(progress_text(state))


def _cmd_models(args) -> int:
    for name in registry.model_names():
        spec = registry.get_model(name)
        kind = "system" if spec.is_system else "analytical"
        print(f"{name}  [{kind}]  {spec.title}")
        for opt, option in spec.options.items():
            print(f"    --option {opt}={option.default}  {option.description}")
        if len(spec.load_cases) > 1:
            print(f"    --load {'|'.join(spec.load_cases)}  (default {next(iter(spec.load_cases))})")
    return 0


def _cmd_parameters(args) -> int:
    for name, (default, unit, text) in parameter_info().items():
        print(f"{name}={default:g}  [{unit}]  {text}")
    return 0


def _cmd_receptance(args) -> int:
    spec = registry.get_model(args.model)
    options = _pairs(args.option, "--option")
    if args.load_position is not None:
        if "load_position" not in spec.options:
            raise UsageError(f"model {spec.name} has no load position option (--load-position {args.load_position})")
        if "load_position" in options:
            raise UsageError("give either --load-position or --option load_position, not both")
        options["load_position"] = args.load_position
    params = TrackParameters().replace(**_pairs(args.param, "--param"))
    try:
        f = log_frequencies(args.f_min, args.f_max, args.points)
    except ValueError as exc:
        raise UsageError(f"frequencies: {exc}") from None
    try:
        h = registry.receptance(spec.name, params, f, load_case=args.load, progress=_reduction_progress, **options)
    except ParameterError:
        raise
    except ValueError as exc:          # an analytical model rejecting an option value
        raise UsageError(f"model {spec.name}: {exc}") from None

    from .studies.common import RECEPTANCE_COLUMNS, format_csv, plot_receptances, receptance_columns

    text = format_csv(RECEPTANCE_COLUMNS, receptance_columns(f, h))
    if args.csv:
        Path(args.csv).write_text(text)
    else:
        sys.stdout.write(text)
    if args.plot:
        plot_receptances(args.plot, f, {spec.name: h}, spec.title)
    return 0


def _cmd_study(args) -> int:
    from .studies import get_study, run_study, study_names

    names = study_names() if args.name == "all" else [get_study(args.name).name]
    for name in names:
        _progress(f"study {name} -> {args.out}")
        out = run_study(name, Path(args.out), progress=_progress)
        for path in out.files:
            _progress(f"  wrote {path}")
    return 0


_COMMANDS = {"models": _cmd_models, "parameters": _cmd_parameters, "receptance": _cmd_receptance,
             "study": _cmd_study}


def main(argv: list[str] | None = None) -> int:
    """Run the command line with ``argv`` (default: sys.argv[1:]); return the exit
    status (0 success, 2 misuse or bad value)."""
    try:
        args = _parser().parse_args(argv)
        return _COMMANDS[args.command](args)
    except SystemExit as exc:          # --help
        return int(exc.code or 0)
    except (UsageError, ParameterError, OSError) as exc:   # OSError: unwritable --csv / --plot / --out
        print(f"trackcore: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())

"""The ``trackcore`` command line (also ``python -m trackcore``).

Thin: it parses arguments and calls :mod:`trackcore.registry`, :mod:`trackcore.studies`
and :func:`trackcore.export.export_model`; there is no physics here.

    trackcore models
    trackcore parameters
    trackcore receptance MODEL [--f-min 10] [--f-max 2000] [--points 400]
                         [--load-position sleeper|midspan] [--load CASE]
                         [--param NAME=VALUE ...] [--option NAME=VALUE ...]
                         [--csv FILE] [--plot FILE.png]
    trackcore study NAME|all --out DIR
    trackcore fit-ends MODEL [--param NAME=VALUE ...] [--option NAME=VALUE ...]
    trackcore impact MODEL --speed V [--irregularity KIND --irr NAME=VALUE ...]
                     [--param NAME=VALUE ...] [--option NAME=VALUE ...]
                     [--load-position sleeper|midspan] [--duration T] [--time-step H]
                     [--f-max HZ] [--method reduced|full] --out DIR
    trackcore export MODEL [--param NAME=VALUE ...] [--option NAME=VALUE ...] [--fmi 2|3]
                     [--platform linux64|win64|darwin64 ...] [--f-max 2000] [--tolerance 0.01]
                     [--wheel-on-track [--irregularity KIND --irr NAME=VALUE ...]]
                     --out X.fmu

``export`` writes a native (compiled C) co-simulation FMU of a system model with every
parameter and option fixed at the values given; progress and the timings go to stderr.
With ``--wheel-on-track`` the FMU holds the wheel, its Hertz contact and a built-in
irregularity as well (inputs vehicle_force [N] and irregularity [m]); ``--param`` then
also takes the wheel-on-track FMU's wheel, contact, speed and time_step parameters.

``fit-ends`` finds or fits the passive end networks of a model with
``ends=semi_infinite_network`` (Models 2-4) for the parameters and mesh given, writes a
new fit to the cache folder ($TRACKCORE_CACHE or ~/.cache/trackcore, where builds and the
pythonfmu FMUs look for it; a fit takes tens of minutes) and
reports the network, the least decaying mode of the model with it and its receptance
error against the exact semi-infinite ends.

A fit of end networks, by any command, prints its stages on stderr.

Misuse (unknown model, parameter, option, study, load case or platform; a value outside
its range; a problem too large for the machine; an unwritable or unsupported output
file; no compiler for a platform) and a numerical failure (a result that is not finite
or not passive) print one line ``trackcore: error: ...`` on stderr and exit with
status 2.
"""
from __future__ import annotations

import argparse
import math
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from . import end_networks, registry
from ._version import __version__
from .interaction import DEFAULT_F_MAX, DEFAULT_TIME_STEP, KINDS, METHODS
from .parameters import (MAX_FREQUENCY_POINTS, PARAMETERS, NumericalError, ParameterError, TrackParameters,
                         changed_from_table1, parameter_info)
from .reduction import progress_text
from .system import log_frequencies
from .user_cache import cache_directory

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

    i = sub.add_parser("impact", help="time-domain impact of a wheel on a track (CSV, JSON summary, PNG)",
                       description="A wheel (a wheelset on the two-rail models) on a Hertz contact, rolling "
                                   "at --speed over an irregularity, integrated with the track from static "
                                   "equilibrium; writes DIR/impact.csv, DIR/summary.json, DIR/impact.png.")
    i.add_argument("model", metavar="MODEL", help="registry system model (see `trackcore models`)")
    i.add_argument("--speed", type=float, required=True, help="wheel speed [m/s], in (0, 150]")
    i.add_argument("--irregularity", metavar="KIND", help=f"one of {', '.join(KINDS)} (default: none)")
    i.add_argument("--irr", action="extend", nargs="+", metavar="NAME=VALUE", default=[],
                   help="the irregularity's values in SI units: flat length; rounded_flat length, depth; "
                        "joint angle [rad], length; sine wavelength, amplitude; csv file")
    i.add_argument("--param", action="extend", nargs="+", metavar="NAME=VALUE", default=[],
                   help="track, wheel or contact parameter in SI units (e.g. wheel_mass, static_wheel_load)")
    i.add_argument("--option", action="extend", nargs="+", metavar="NAME=VALUE", default=[],
                   help="model option (see `trackcore models`)")
    i.add_argument("--load-position", choices=("sleeper", "midspan"),
                   help="wheel above a sleeper or at mid-span (models with a load_position option)")
    i.add_argument("--duration", type=float, help="run length [s] (default: until the irregularity has "
                                                  "passed plus 0.03 s, or 0.1 s)")
    i.add_argument("--time-step", type=float, default=DEFAULT_TIME_STEP,
                   help=f"internal time step [s] (default {DEFAULT_TIME_STEP:g})")
    i.add_argument("--f-max", type=float, default=DEFAULT_F_MAX,
                   help=f"reduction band of the track [Hz] (default {DEFAULT_F_MAX:g})")
    i.add_argument("--method", choices=METHODS, default="reduced",
                   help="reduced state space (default) or the full FE model with Newmark (reference)")
    i.add_argument("--out", metavar="DIR", required=True, help="output folder (created if missing)")

    s = sub.add_parser("study", help="reproduce a study of the paper (CSV, PNG, Markdown)")
    s.add_argument("name", metavar="NAME", help="a study (table3, table4, figure5, ...; a wrong name lists them) "
                                                "or 'all'")
    s.add_argument("--out", metavar="DIR", required=True, help="output folder (created if missing)")

    n = sub.add_parser("fit-ends", help="fit (or find) the passive end networks of a model (ends=semi_infinite_network)",
                       description="Find the end networks of a short model with ends=semi_infinite_network "
                                   "(Models 2-4) for these parameters and mesh, or fit them (tens of minutes) "
                                   "into the cache folder, where builds and FMUs find them; report their fit, "
                                   "the least decaying mode and the receptance error against the exact ends.")
    n.add_argument("model", metavar="MODEL", help="fe2d, fe3d_rigid_sleeper or fe3d_flexible_sleeper")
    n.add_argument("--param", action="extend", nargs="+", metavar="NAME=VALUE", default=[],
                   help="track parameter in SI units (see `trackcore parameters`)")
    n.add_argument("--option", action="extend", nargs="+", metavar="NAME=VALUE", default=[],
                   help="model option, e.g. n_sleepers=9 (ends is semi_infinite_network)")

    e = sub.add_parser("export", help="write a native (compiled C) FMI co-simulation FMU of a model",
                       description="Build and reduce a system model with fixed parameters and write a "
                                   "co-simulation FMU whose binary is compiled C (no Python in the host).")
    e.add_argument("model", metavar="MODEL", help="system model name (see `trackcore models`)")
    e.add_argument("--param", action="extend", nargs="+", metavar="NAME=VALUE", default=[],
                   help="track parameter in SI units, fixed in the FMU (see `trackcore parameters`)")
    e.add_argument("--option", action="extend", nargs="+", metavar="NAME=VALUE", default=[],
                   help="model option, fixed in the FMU (see `trackcore models`)")
    e.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version (default 2)")
    e.add_argument("--platform", action="extend", nargs="+", metavar="P", default=[],
                   help="binary platform(s): linux64 (default), win64, darwin64 (cross-built with ziglang); "
                        "FMI 3 also x86_64-linux, x86_64-windows, x86_64-darwin, aarch64-darwin")
    e.add_argument("--f-max", type=float,
                   help="upper frequency [Hz] the reduced model must reproduce (default 2000; wheel on track: "
                        "5000, Model 5 2000)")
    e.add_argument("--tolerance", type=float,
                   help="relative receptance error allowed up to --f-max (default 0.01)")
    e.add_argument("--wheel-on-track", action="store_true",
                   help="wheel (a wheelset on Models 3, 4), Hertz contact and built-in irregularity inside: inputs "
                        "vehicle_force [N] and irregularity [m], as the pythonfmu wheel-on-track FMU")
    e.add_argument("--irregularity", metavar="KIND",
                   help="with --wheel-on-track: built-in irregularity none, flat (default), rounded_flat, joint")
    e.add_argument("--irr", action="extend", nargs="+", metavar="NAME=VALUE", default=[],
                   help="with --wheel-on-track: the irregularity's values in SI units (length, depth, angle, "
                        "position, input=trajectory|profile; wheelsets side=both|left|right)")
    e.add_argument("--out", metavar="X.fmu", required=True, help="the FMU to write")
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


#: What `trackcore parameters` adds to a parameter's line.
_NOTES = {
    "railpad_loss_factor": "; setting it alone replaces the default railpad dashpot (railpad_damping becomes 0)",
    "ballast_loss_factor": "; setting it alone replaces the default ballast dashpot (ballast_damping becomes 0)",
    "railpad_damping": "; 0 when railpad_loss_factor is given instead (giving both is an error)",
    "ballast_damping": "; 0 when ballast_loss_factor is given instead (giving both is an error)",
}


def _cmd_parameters(args) -> int:
    for name, (default, unit, text) in parameter_info().items():
        spec = PARAMETERS[name]
        upper = ")" if spec.kind == "poisson" else "]"
        print(f"{name}={default:g}  [{unit}]  {text}{_NOTES.get(name, '')}; range "
              f"[{spec.lower:g}, {spec.upper:g}{upper}: {spec.reason}")
    return 0


def _options(spec, args) -> dict[str, str]:
    """``--option`` pairs with ``--load-position`` folded in."""
    options = _pairs(args.option, "--option")
    if args.load_position is not None:
        if "load_position" not in spec.options:
            raise UsageError(f"model {spec.name} has no load position option (--load-position {args.load_position})")
        if "load_position" in options:
            raise UsageError("give either --load-position or --option load_position, not both")
        options["load_position"] = args.load_position
    return options


def _cmd_receptance(args) -> int:
    spec = registry.get_model(args.model)
    options = _options(spec, args)
    params = TrackParameters().replace(**_pairs(args.param, "--param"))
    if not 2 <= args.points <= MAX_FREQUENCY_POINTS:
        raise UsageError(f"--points {args.points}: give 2 to {MAX_FREQUENCY_POINTS} frequencies "
                         f"(a curve needs a few hundred)")
    if args.plot:
        _check_plot_file(args.plot)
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

    described = _description(spec, params, options, args.load)
    text = "".join(f"# {line}\n" for line in described) + format_csv(RECEPTANCE_COLUMNS, receptance_columns(f, h))
    if args.csv:
        Path(args.csv).write_text(text)
    else:
        sys.stdout.write(text)
    if args.plot:
        plot_receptances(args.plot, f, {spec.name: h}, "\n".join([spec.title] + described[1:]))
    return 0


def _description(spec, params: TrackParameters, options: dict, load_case) -> list[str]:
    """What a receptance was computed with: the model, the parameters that differ from
    Table 1 (all others at their defaults) and every option's value."""
    changed = [f"{k}={v:g}" for k, v in changed_from_table1(params.resolved()).items()]
    opts = registry.parse_options(spec.name, options)
    lines = [f"trackcore {__version__} receptance {spec.name} ({spec.title}), m/N",
             "parameters: " + (", ".join(changed) + "; others " if changed else "") + "Table 1 defaults"]
    if opts or load_case:
        lines.append("options: " + ", ".join([f"{k}={v}" for k, v in opts.items()]
                                             + ([f"load case {load_case}"] if load_case else [])))
    return lines


def _check_plot_file(path: str) -> None:
    """UsageError unless matplotlib can write ``path``'s format (by its suffix)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    formats = Figure().canvas.get_supported_filetypes()
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in formats:
        raise UsageError(f"--plot {path}: unsupported file type {suffix or '(none)'!r}; use one of "
                         f"{', '.join(sorted(formats))}")


def _cmd_impact(args) -> int:
    from .interaction import make_irregularity, simulate_impact, split_parameters

    spec = registry.get_model(args.model)
    if not spec.is_system:
        raise UsageError(f"model {spec.name} is analytical (frequency domain only); impact needs a system model: "
                         f"{', '.join(n for n in registry.model_names() if registry.get_model(n).is_system)}")
    options = _options(spec, args)
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise UsageError(f"--duration {args.duration:g}: give a positive run length [s]")
    params, vehicle, contact = split_parameters(_pairs(args.param, "--param"))
    irr_values = _pairs(args.irr, "--irr")
    if args.irregularity is None:
        if irr_values:
            raise UsageError("--irr needs --irregularity KIND")
        irregularity = None
    else:
        irregularity = make_irregularity(args.irregularity, irr_values, wheel_radius=vehicle.wheel_radius)
    out = Path(args.out)
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    names = ("impact.csv", "summary.json", "impact.png")
    t0 = time.perf_counter()
    try:
        with tempfile.TemporaryDirectory(dir=out, prefix=".impact-") as tmp:   # an unwritable DIR fails here
            try:
                result = simulate_impact(spec.name, params, options, vehicle=vehicle, contact=contact,
                                         irregularity=irregularity, speed=args.speed, duration=args.duration,
                                         time_step=args.time_step, f_max=args.f_max, method=args.method,
                                         progress=lambda m: _progress(f"[{time.perf_counter() - t0:6.1f} s] {m}"))
            except ArithmeticError as exc:       # a non-finite or overflowing history
                raise NumericalError(f"impact on {spec.name}: {exc}") from None
            summary = result.summary()
            tmp = Path(tmp)
            (tmp / "summary.json").write_text(result.summary_json())
            result.write_csv(tmp / "impact.csv")
            result.plot(tmp / "impact.png")
            for name in names:                   # all three written: move them in together
                (tmp / name).replace(out / name)
    except BaseException:
        if created:
            shutil.rmtree(out, ignore_errors=True)
        raise
    _progress(f"[{time.perf_counter() - t0:6.1f} s] peak contact force {summary['peak_contact_force_n'] / 1e3:.4g} kN "
              f"at {summary['time_of_peak_s']:.4g} s; wrote {', '.join(str(out / n) for n in names)}")
    return 0


def _cmd_study(args) -> int:
    from .studies import get_study, run_study, study_names

    names = study_names() if args.name == "all" else [get_study(args.name).name]
    t0 = time.perf_counter()
    for i, name in enumerate(names, 1):
        t1 = time.perf_counter()
        _progress(f"[{time.perf_counter() - t0:6.1f} s] study {i}/{len(names)} {name} -> {args.out}")
        out = run_study(name, Path(args.out), progress=lambda m: _progress(
            f"[{time.perf_counter() - t0:6.1f} s]   {name}: {m}"))
        for path in out.files:
            _progress(f"[{time.perf_counter() - t0:6.1f} s]   wrote {path}")
        _progress(f"[{time.perf_counter() - t0:6.1f} s] study {name} done in {time.perf_counter() - t1:.1f} s")
    return 0


def _cmd_export(args) -> int:
    from .export import BuildError, CompilerNotFoundError, ExportError, export_model
    from .parameters import REDUCTION_F_MAX_RANGE, REDUCTION_TOLERANCE_RANGE

    spec = registry.get_model(args.model)
    options = _pairs(args.option, "--option")
    given = _pairs(args.param, "--param")
    wheel = None
    if args.wheel_on_track:
        wheel = {k: v for k, v in given.items() if k not in TrackParameters.names()}
        given = {k: v for k, v in given.items() if k in TrackParameters.names()}
        if args.irregularity is not None:
            wheel["irregularity_kind"] = args.irregularity
        for name, value in _pairs(args.irr, "--irr").items():
            wheel[f"irregularity_{name}"] = value
    elif args.irregularity is not None or args.irr:
        raise UsageError("--irregularity and --irr need --wheel-on-track")
    params = TrackParameters().replace(**given)
    for flag, value, (lo, hi) in (("--f-max", args.f_max, REDUCTION_F_MAX_RANGE),
                                  ("--tolerance", args.tolerance, REDUCTION_TOLERANCE_RANGE)):
        if value is not None and not lo <= value <= hi:
            raise UsageError(f"{flag} {value:g} lies outside [{lo:g}, {hi:g}]")
    t0 = time.perf_counter()
    try:
        path, timing = export_model(spec.name, params, options, out=args.out, fmi_version=args.fmi,
                                    platforms=tuple(args.platform) or ("linux64",), f_max=args.f_max,
                                    tolerance=args.tolerance,
                                    progress=_progress if args.wheel_on_track else _reduction_progress,
                                    interface="wheel_on_track" if args.wheel_on_track else "force_in",
                                    wheel=wheel)
    except (ExportError, CompilerNotFoundError, BuildError) as exc:
        raise UsageError(str(exc)) from None
    except ArithmeticError as exc:     # a model that cannot be stepped in modal form
        raise NumericalError(f"model {spec.name}: {exc}") from None
    _progress(f"[{time.perf_counter() - t0:6.1f} s] wrote {path} ({path.stat().st_size / 1024:.0f} kB, {spec.name}, "
              f"FMI {args.fmi}.0, {', '.join(tuple(args.platform) or ('linux64',))}): model and "
              f"reduction {timing['state_space_s']:.2f} s, modal form + C + compile + zip {timing['export_s']:.2f} s, "
              f"total {time.perf_counter() - t0:.2f} s")
    return 0


def _cmd_fit_ends(args) -> int:
    from .analytical import pinned_pinned_frequency
    from .studies.common import PINNED_PINNED_BAND_HZ

    spec = registry.get_model(args.model)
    options = _pairs(args.option, "--option")
    if options.setdefault("ends", "semi_infinite_network") != "semi_infinite_network":
        raise UsageError(f"fit-ends fits ends=semi_infinite_network, got --option ends={options['ends']}")
    if "ends" not in spec.options:
        raise UsageError(f"model {spec.name} has no track ends to fit (Models 2-4 have: fe2d, "
                         "fe3d_rigid_sleeper, fe3d_flexible_sleeper)")
    params = TrackParameters().replace(**_pairs(args.param, "--param"))
    system = registry.build_system(spec.name, params, **options)
    networks = end_networks.system_networks(system.info)
    folder = cache_directory()
    origins = {"shipped": "shipped with trackcore", "hit": f"read from the cache folder {folder}",
               "miss": f"fitted now and written to the cache folder {folder}"}
    for name, facts in networks.items():
        print(f"{spec.name} {name + ' ' if name else ''}end network: {facts['n_internal']} internal dofs, "
              f"{origins.get(facts.get('cache'), facts.get('cache'))}; largest error on its fit grid "
              f"{100 * facts['largest_fit_error']:.2f} %, passivity margin {facts['passivity_margin']:.2g}")
    hz, decay = system.info.get("slowest_band_mode") or end_networks.slowest_band_mode(system)
    print(f"least decaying mode {end_networks.FIT_BAND[0]:g} Hz - {end_networks.FIT_BAND[1]:g} Hz: {hz:.1f} Hz, "
          f"decay rate {decay:.3g} 1/s" + ("  (nearly undamped: unfit for the time domain)"
                                           if decay < end_networks.UNDAMPED_DECAY else ""))
    f = log_frequencies()
    scale = end_networks.pinned_pinned_scale(pinned_pinned_frequency(params))
    lo, hi = (scale * b for b in PINNED_PINNED_BAND_HZ)
    inside = (f >= lo) & (f <= hi)
    print(f"|H| error against the exact semi-infinite ends (ends=semi_infinite), {f.size} frequencies "
          f"{f[0]:g} Hz - {f[-1]:g} Hz, outside / inside {lo:.0f} - {hi:.0f} Hz:")
    for case in spec.load_cases:
        for position in ("sleeper", "midspan"):
            run = dict(options, load_position=position)
            h = registry.receptance(spec.name, params, f, load_case=case, **run)
            ref = registry.receptance(spec.name, params, f, load_case=case, **dict(run, ends="semi_infinite"))
            e = 100 * np.abs(np.abs(h) - np.abs(ref)) / np.abs(ref)
            where = "above a sleeper" if position == "sleeper" else "at mid-span"
            print(f"  {'load case ' + case + ', ' if len(spec.load_cases) > 1 else ''}load {where}: "
                  f"{e[~inside].max():.2f} % / {e[inside].max():.2f} %")
    return 0


_COMMANDS = {"models": _cmd_models, "parameters": _cmd_parameters, "receptance": _cmd_receptance,
             "study": _cmd_study, "impact": _cmd_impact, "export": _cmd_export, "fit-ends": _cmd_fit_ends}


def main(argv: list[str] | None = None) -> int:
    """Run the command line with ``argv`` (default: sys.argv[1:]); return the exit
    status (0 success, 2 misuse or bad value)."""
    try:
        args = _parser().parse_args(argv)
        with end_networks.fit_progress(_progress):      # any command can fit end networks (minutes)
            return _COMMANDS[args.command](args)
    except SystemExit as exc:          # --help
        return int(exc.code or 0)
    except (UsageError, ParameterError, NumericalError, OSError, MemoryError) as exc:   # OSError: unwritable files
        text = " ".join(str(exc).split()) or type(exc).__name__
        print(f"trackcore: error: {text}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())

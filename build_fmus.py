"""Build every trackcore FMU into fmus/ and write the validation report.

    python build_fmus.py                       # build fmus/*.fmu, check, report to out/validation
    python build_fmus.py --report DIR          # report elsewhere
    python build_fmus.py --no-report --only FE2DTrack
    python build_fmus.py --no-native           # the pythonfmu FMUs only

Each script ``fmus/<name>.py`` defines one pythonfmu slave (a ``trackcore.fmi.TrackSlave``
subclass).  The FMU's resources receive a copy of the trackcore package under the
content-hashed name ``trackcore_<hash>`` (FMUs built from the same code share one copy in
a host process, FMUs built from different code never mix; see ``trackcore/fmi/slave.py``)
with a ``VERSION`` file (the installed package's version), the
script itself with that name written into its ``_BUNDLE`` line and saved under a module
name unique to the build (``<stem>_<hash>``), and ``requirements.txt`` (numpy, scipy: the
host needs a Python with them, as pythonfmu runs the slave in the host's interpreter).
FMU state support is declared (``canGetAndSetFMUstate``, ``canSerializeFMUstate``).

Beside each pythonfmu FMU (force-in or wheel-on-track), the native (compiled C,
Python-free) FMUs of the same model and interface with its default parameters are exported into ``fmus/native/`` (``trackcore.export``):
``<Class>.fmu`` (FMI 2.0, linux64) and ``<Class>_fmi3.fmu`` (FMI 3.0, x86_64-linux),
model identifier = the slave class name.  Model 5's reduced model comes from the disk
cache (the one the pythonfmu build stages).

After building, every FMU is checked with ``fmpy.validation.validate_fmu`` and
``fmutool -input X.fmu -check`` (fmu-manipulation-toolbox), and the validation report is
written (:mod:`trackcore.fmu_validation`); it identifies the pythonfmu and the FMI 2
native FMUs with the same criteria.
"""
from __future__ import annotations

import argparse
import hashlib
import html
import shutil
import sys
import tempfile
import time
from pathlib import Path

from trackcore import __version__, registry
from trackcore.fmi.variables import REDUCTION_DEFAULTS
from trackcore.fmu_validation import BuiltFmu, check, report
from trackcore.parameters import TrackParameters
from trackcore.reduction import progress_text

ROOT = Path(__file__).resolve().parent
PACKAGE = ROOT / "trackcore"
SCRIPTS = ROOT / "fmus"
REQUIREMENTS = "numpy>=1.24\nscipy>=1.10\n"
#: The package data of pyproject.toml ([tool.setuptools.package-data]), relative to the
#: package: the FMUs carry it with the sources (the shipped end networks above all).
PACKAGE_DATA = ("end_network_fits/*.npz", "export/c/*.c", "export/c/*.h", "export/c/fmi/*.h", "export/c/fmi/*.txt")
#: How to use the FMUs; written into every FMU as documentation/index.html.
USAGE = """\
trackcore FMUs -- FMI 2.0 co-simulation (pythonfmu), linux64 and win64 binaries.

Variables: input wheel_force [N, positive pressing the rail down] (3D models:
wheel_force_left/right); outputs rail_displacement [m, positive down] and rail_velocity
[m/s] at the load point (default: above the middle sleeper).  Every Table 1 parameter
(trackcore's names, SI units, min/max) and the model options are fixed parameters: set
them before initialisation.  The model is built (and reduced) in
fmi2ExitInitializationMode, which logs the time taken; n_states gives its size.  No
direct feedthrough (D = 0): an explicit wheel-rail contact coupling has no algebraic
loop.  Supported: get/set/serialize FMU state (rollback), fmi2Reset, variable
communication step size.  A wheel force that is not finite or beyond +-1e7 N, and a
step size that is not positive and finite, are refused with fmi2Discard (state
unchanged; fmpy.simulate_fmu stops there and returns the rows so far).  An invalid
parameter fails initialisation with fmi2Fatal (the only failure status pythonfmu gives
that call) and a log message naming it; the instance can still be freed.  Misused
getters and setters (unknown value reference, wrong type, fixed parameter after
initialisation) log an error and return fmi2OK, the value ignored.  Default experiment step 5e-5 s: the master's zero-order hold of the
force costs sinc(f h) (-1.6 %) and a half-step delay (18 deg) at 2 kHz; use 1e-5 s where
the phase at high frequency matters.

Wheel-on-track FMUs (WheelOn*Track.fmu): the wheel (wheelset on the 3D models), its
Hertz contact and an irregularity integrated with the track inside the FMU (internal
step time_step, 1e-5 s); input vehicle_force [N, positive down, the static load
included, held over the step] and irregularity [m, its value at the end of the step];
outputs contact_force (and its maximum and minimum over the last step), wheel and rail
displacement [m, positive down] and velocity [m/s]; default communication step 1e-3 s.
The vehicle's primary suspension stays with the master.

The binary contains no Python interpreter: pythonfmu runs the model in the Python of
the process that loads the FMU.  The host needs CPython >= 3.10 with numpy and scipy
(resources/requirements.txt; `pythonfmu deploy -f X.fmu` pip-installs them); the
trackcore code travels inside the FMU (resources/trackcore_<hash>/).  Python hosts
(fmpy, libcosimpy / OSP libcosim, tools embedding CPython) simply load the FMU.  A
non-Python host must provide the interpreter.  Linux: start the host with
  LD_PRELOAD=<LIBDIR>/libpython3.X.so.1.0   (sysconfig.get_config_var('LIBDIR'))
  PYTHONHOME=<sys.base_prefix of that Python>
  PYTHONPATH=<site-packages holding numpy and scipy, e.g. a venv's>
Windows (not tested here): that Python's folder (python3.dll, python3X.dll) on PATH and
PYTHONHOME / PYTHONPATH as above.  Several trackcore FMUs can run in one process.
"""

def package_files(package: Path = PACKAGE) -> list[Path]:
    """The files an installed trackcore holds: its Python sources and the package data
    pyproject.toml declares (the shipped end networks, the C sources of the export)."""
    files = set(package.rglob("*.py"))
    for pattern in PACKAGE_DATA:
        files.update(f for f in package.glob(pattern) if f.is_file())
    return sorted(files)


def bundle_name(package: Path = PACKAGE) -> str:
    """``trackcore_<hash>``: the package name under which the FMUs carry trackcore, a
    hash of the package's files (:func:`package_files`: paths and contents)."""
    digest = hashlib.sha256()
    for f in package_files(package):
        digest.update(f.relative_to(package).as_posix().encode())
        digest.update(b"\0")
        digest.update(f.read_bytes())
        digest.update(b"\0")
    return f"trackcore_{digest.hexdigest()[:12]}"


BUNDLE_MARKER = '_BUNDLE = "trackcore"'


def stage_bundle(staging: Path, package: Path = PACKAGE) -> list[Path]:
    """Write the resources every FMU carries into ``staging``; return their paths: the
    renamed package copy (:func:`package_files`) and requirements.txt (and write documentation/index.html,
    the FMUs' documentation folder, from :data:`USAGE`)."""
    name = bundle_name(package)
    dest = staging / name
    for f in package_files(package):
        target = dest / f.relative_to(package)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(f, target)
    (dest / "VERSION").write_text(__version__ + "\n")
    (staging / "requirements.txt").write_text(REQUIREMENTS)
    docs = staging / "documentation"
    docs.mkdir(exist_ok=True)
    (docs / "index.html").write_text("<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>trackcore FMU</title>"
                                     "</head><body><pre>\n" + html.escape(USAGE) + "</pre></body></html>\n")
    return [dest, staging / "requirements.txt"]


def stage_script(script: Path, staging: Path, bundle: str) -> Path:
    """Copy of an FMU script that imports the bundled package ``bundle``, under a module
    name unique to this script and bundle (``<stem>_<hash>``): pythonfmu loads every
    FMU's script module into one ``sys.modules``, so two builds of one FMU must differ."""
    text = script.read_text()
    if text.count(BUNDLE_MARKER) != 1:
        raise ValueError(f"{script} must contain the line {BUNDLE_MARKER!r} exactly once")
    text = text.replace(BUNDLE_MARKER, f'_BUNDLE = "{bundle}"')
    digest = hashlib.sha256((bundle + "\0" + text).encode()).hexdigest()[:12]
    staged = staging / f"{script.stem}_{digest}.py"
    staged.write_text(text)
    return staged


def stage_reduced_model(cls, staging: Path) -> Path:
    """The folder ``reduced_models`` the FMU of a model with a cached reduction carries in
    its resources: the reduced model of the default parameters and reduction settings,
    the same cache entry its initialisation looks up (computed once per parameter set
    and trackcore version).  Returns the folder (staging/<class>/reduced_models)."""
    folder = staging / cls.__name__ / "reduced_models"
    folder.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    red = registry.reduced_model(cls.model, TrackParameters(), f_max=REDUCTION_DEFAULTS["reduction_f_max"],
                                 tolerance=REDUCTION_DEFAULTS["reduction_tolerance"], progress=_progress)
    source = red.info.get("cache_path")
    if not source or not Path(source).is_file():
        raise RuntimeError(f"{cls.__name__}: the reduced model of the default parameters was not written to the "
                           f"reduced-model cache (is $TRACKCORE_CACHE or ~/.cache writable?)")
    shutil.copy2(source, folder / Path(source).name)
    print(f"{cls.__name__}: ships {Path(source).name} ({2 * red.order} states, "
          f"{'read from the cache' if red.info.get('cache') == 'hit' else 'reduced'} in "
          f"{time.perf_counter() - t0:.1f} s)", file=sys.stderr, flush=True)
    return folder


def _progress(state: dict) -> None:
    print(progress_text(state), file=sys.stderr, flush=True)


def fmu_scripts(only=None) -> list[Path]:
    """The FMU scripts in fmus/ (optionally only those whose slave class is in ``only``)."""
    scripts = sorted(p for p in SCRIPTS.glob("*.py") if not p.name.startswith("_"))
    if only:
        scripts = [p for p in scripts if _slave_class(p).__name__ in set(only)]
    return scripts


def _slave_class(script: Path):
    from pythonfmu.builder import get_model_class

    if str(script.parent) not in sys.path:
        sys.path.insert(0, str(script.parent))
    return get_model_class(script)


def build(dest: Path = SCRIPTS, only=None, package: Path = PACKAGE, progress=None) -> list[BuiltFmu]:
    """Build the FMUs into ``dest`` (trackcore from ``package``); returns what was built,
    with build times.  ``progress(message)``: told which FMU is built, and the elapsed time."""
    from pythonfmu.builder import FmuBuilder

    say = progress or (lambda message: None)
    t_start = time.perf_counter()
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    built = []
    with tempfile.TemporaryDirectory(prefix="trackcore_bundle_") as tmp:
        staging = Path(tmp)
        files = stage_bundle(staging, package)
        bundle = files[0].name
        # a pythonfmu FMU run in this process (fmpy loads it in-process) imports the bundle
        # from its own unzipped folder, maybe deleted since: build from the staged copy
        for mod in [m for m in sys.modules if m.split(".")[0] == bundle]:
            del sys.modules[mod]
        try:
            for script in fmu_scripts(only):
                t0 = time.perf_counter()
                say(f"[{t0 - t_start:6.1f} s] building {script.stem} ...")
                staged = stage_script(script, staging, bundle)
                cls = _slave_class(staged)
                how = registry.get_model(cls.model).reduction
                extra = [stage_reduced_model(cls, staging)] if how is not None and how.cached else []
                path = FmuBuilder.build_FMU(staged, dest=dest, project_files=files + extra,
                                            documentation_folder=staging / "documentation",
                                            canGetAndSetFMUstate=True, canSerializeFMUstate=True)
                built.append(BuiltFmu(cls.__name__, Path(path), cls.model, script, time.perf_counter() - t0))
                say(f"[{time.perf_counter() - t_start:6.1f} s] built {cls.__name__} in {time.perf_counter() - t0:.1f} s")
        finally:
            # the bundle and the staged scripts were imported from the staging folder: forget them
            for mod in [m for m in sys.modules if m.split(".")[0] == bundle
                        or getattr(sys.modules[m], "__file__", None) and str(staging) in sys.modules[m].__file__]:
                del sys.modules[mod]
            while str(staging) in sys.path:
                sys.path.remove(str(staging))
    return built


NATIVE = "native"


def native_models(only=None) -> list[tuple[str, str, Path]]:
    """(slave class name, registry model, script) of every force-in FMU script (or those in
    ``only``): the native export holds the force-in interface of a model."""
    from trackcore.fmi.wheel import WheelOnTrackSlave

    out = []
    for script in fmu_scripts(only):
        cls = _slave_class(script)
        if not issubclass(cls, WheelOnTrackSlave):
            out.append((cls.__name__, cls.model, script))
    return out


def native_wheel_models(only=None) -> list[tuple[str, str, Path]]:
    """(slave class name, registry model, script) of every wheel-on-track FMU script (or
    those in ``only``), exported with the wheel-on-track interface."""
    from trackcore.fmi.wheel import WheelOnTrackSlave

    out = []
    for script in fmu_scripts(only):
        cls = _slave_class(script)
        if issubclass(cls, WheelOnTrackSlave):
            out.append((cls.__name__, cls.model, script))
    return out


def build_native(dest: Path = SCRIPTS / NATIVE, only=None, fmi_versions=(2, 3), progress=None) -> list[BuiltFmu]:
    """Export the native FMUs of the default parameter sets into ``dest`` (see the module
    docstring); returns what was built, with export times [s] (model build + reduction
    + modal form + compile + zip)."""
    from trackcore.export import export_model_versions

    say = progress or (lambda message: None)
    t_start = time.perf_counter()
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    built = []
    jobs = [(name, model, script, "force_in") for name, model, script in native_models(only)]
    jobs += [(name, model, script, "wheel_on_track") for name, model, script in native_wheel_models(only)]
    for name, model, script, interface in jobs:
        t0 = time.perf_counter()
        say(f"[{t0 - t_start:6.1f} s] exporting {name} native FMI {', '.join(map(str, fmi_versions))} ...")
        outs = {v: dest / f"{name}{'' if v == 2 else f'_fmi{v}'}.fmu" for v in fmi_versions}
        if interface == "force_in":
            band = dict(f_max=REDUCTION_DEFAULTS["reduction_f_max"], tolerance=REDUCTION_DEFAULTS["reduction_tolerance"])
        else:                                  # the wheel-on-track FMU's own reduction defaults
            band = dict(progress=lambda message: say(f"    {message}"))
        paths, timing = export_model_versions(model, TrackParameters(), outs=outs, model_identifier=name,
                                              interface=interface, **({"progress": _progress} | band))
        seconds = time.perf_counter() - t0
        for version, path in paths.items():
            # export time: the model and its reduction (shared) + this version's share of the rest
            built.append(BuiltFmu(f"{name} native FMI {version}", Path(path), model, script,
                                  timing["state_space_s"] + timing["export_s"] / len(paths), native=True,
                                  fmi_version=version, twin=name))
        say(f"[{time.perf_counter() - t_start:6.1f} s] exported {name} native in {seconds:.1f} s (model and "
            f"reduction {timing['state_space_s']:.1f} s)")
    return built


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dest", default=str(SCRIPTS), help="where to write the FMUs (default fmus/)")
    parser.add_argument("--report", default=str(ROOT / "out" / "validation"),
                        help="validation report folder (default out/validation)")
    parser.add_argument("--no-report", action="store_true", help="build and check only")
    parser.add_argument("--only", nargs="*", help="slave class names to build (default: all)")
    parser.add_argument("--no-native", action="store_true",
                        help="skip the native FMUs (fmus/native/, trackcore.export)")
    args = parser.parse_args(argv)

    t_start = time.perf_counter()
    built = build(Path(args.dest), args.only, progress=_say)
    if not args.no_native:
        built += build_native(Path(args.dest) / NATIVE, args.only, progress=_say)
    ok = True
    wn = max([len(b.name) for b in built] + [3])
    wm = max([len(b.model) for b in built] + [5])
    print(f"{'FMU':<{wn}}  {'model':<{wm}}  {'build [s]':>9}  {'size [kB]':>9}  fmpy validate  fmutool -check")
    for fmu in built:
        _say(f"[{time.perf_counter() - t_start:6.1f} s] checking {fmu.name} (fmpy validate, fmutool -check) ...")
        check(fmu)
        ok &= not fmu.validation and fmu.fmutool_ok is not False
        tool = {True: "ok", False: "FAILED", None: fmu.fmutool}[fmu.fmutool_ok]
        print(f"{fmu.name:<{wn}}  {fmu.model:<{wm}}  {fmu.build_s:9.2f}  {fmu.path.stat().st_size / 1024:9.0f}  "
              f"{len(fmu.validation):2d} messages    {tool}")
        for message in fmu.validation:
            print(f"    validate: {message}")
        if fmu.fmutool_ok is False:
            print("    " + fmu.fmutool.replace("\n", "\n    "))
    print(f"FMUs in {Path(args.dest).resolve()}" + ("" if args.no_native else
                                                     f", native FMUs in {(Path(args.dest) / NATIVE).resolve()}"))
    if not args.no_report:
        path = report(built, Path(args.report), progress=_say)
        print(f"validation report: {path}")
    _say(f"[{time.perf_counter() - t_start:6.1f} s] done")
    return 0 if ok else 1


def _say(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


if __name__ == "__main__":
    sys.exit(main())

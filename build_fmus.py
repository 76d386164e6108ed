"""Build every trackcore FMU into fmus/ and write the validation report.

    python build_fmus.py                       # build fmus/*.fmu, check, report to out/validation
    python build_fmus.py --report DIR          # report elsewhere
    python build_fmus.py --no-report --only FE2DTrack

Each script ``fmus/<name>.py`` defines one pythonfmu slave (a ``trackcore.fmi.TrackSlave``
subclass).  The FMU's resources receive a copy of the trackcore package under the
content-hashed name ``trackcore_<hash>`` (FMUs built from the same code share one copy in
a host process, FMUs built from different code never mix; see ``trackcore/fmi.py``), the
script itself with that name written into its ``_BUNDLE`` line and saved under a module
name unique to the build (``<stem>_<hash>``), and ``requirements.txt`` (numpy, scipy: the
host needs a Python with them, as pythonfmu runs the slave in the host's interpreter).
FMU state support is declared (``canGetAndSetFMUstate``, ``canSerializeFMUstate``).

After building, every FMU is checked with ``fmpy.validation.validate_fmu`` and
``fmutool -input X.fmu -check`` (fmu-manipulation-toolbox), and the report is written:
for each FMU, the receptance identified from a time-domain fmpy run (periodic multisine,
exact at its lines, zero-order-hold corrected; :mod:`trackcore.identification`) against
the frequency-domain receptance of the full model and the analytical discrete-support
solution, as PNG plots and ``README.md`` with the errors.
"""
from __future__ import annotations

import argparse
import hashlib
import html
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent
PACKAGE = ROOT / "trackcore"
SCRIPTS = ROOT / "fmus"
REQUIREMENTS = "numpy>=1.24\nscipy>=1.10\n"
PINNED_PINNED_BAND = (890.0, 1030.0)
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
communication step size.  A non-finite wheel force or step size is refused with
fmi2Discard (state unchanged); an invalid parameter fails initialisation with a log
message naming it.  Default experiment step 5e-5 s: the master's zero-order hold of the
force costs sinc(f h) (-1.6 %) and a half-step delay (18 deg) at 2 kHz; use 1e-5 s where
the phase at high frequency matters.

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

#: Extra parameter sets shown in the validation report, per FMU (the defaults always).
REPORT_CASES = {
    "FE2DTrack": [{"ends": "absorbing", "elements_per_span": 12}],
}


@dataclass
class BuiltFmu:
    """One built FMU: path, slave class name, registry model, build time [s], checks."""

    name: str
    path: Path
    model: str
    script: Path
    build_s: float
    validation: list = field(default_factory=list)
    fmutool: str | None = None
    fmutool_ok: bool | None = None


def bundle_name(package: Path = PACKAGE) -> str:
    """``trackcore_<hash>``: the package name under which the FMUs carry trackcore, a
    hash of the package's Python sources (paths and contents)."""
    digest = hashlib.sha256()
    for f in sorted(package.rglob("*.py")):
        digest.update(f.relative_to(package).as_posix().encode())
        digest.update(b"\0")
        digest.update(f.read_bytes())
        digest.update(b"\0")
    return f"trackcore_{digest.hexdigest()[:12]}"


BUNDLE_MARKER = '_BUNDLE = "trackcore"'


def stage_bundle(staging: Path, package: Path = PACKAGE) -> list[Path]:
    """Write the resources every FMU carries into ``staging``; return their paths: the
    renamed package copy and requirements.txt (and write documentation/index.html,
    the FMUs' documentation folder, from :data:`USAGE`)."""
    name = bundle_name(package)
    dest = staging / name
    for f in sorted(package.rglob("*.py")):
        target = dest / f.relative_to(package)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(f, target)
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
    """The folder ``reduced_models`` an FMU class with ``ships_reduced_model`` carries in
    its resources: the reduced model of its default parameters, made exactly as its
    initialisation would (an instance of the class builds it; the file comes from the
    reduced-model cache, so it is computed once per parameter set and trackcore version).
    Returns the folder (staging/<class>/reduced_models)."""
    folder = staging / cls.__name__ / "reduced_models"
    folder.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    _, info = cls(instance_name=f"{cls.__name__}-build")._build()
    source = info.get("reduced_model_file")
    if not source or not Path(source).is_file():
        raise RuntimeError(f"{cls.__name__}: the reduced model of the default parameters was not written to the "
                           f"reduced-model cache (is $TRACKCORE_CACHE or ~/.cache writable?)")
    shutil.copy2(source, folder / Path(source).name)
    print(f"{cls.__name__}: ships {Path(source).name} ({info['n_states']} states, "
          f"{'read from the cache' if info.get('reduced_model_cache') == 'hit' else 'reduced'} in "
          f"{time.perf_counter() - t0:.1f} s)", file=sys.stderr, flush=True)
    return folder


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


def build(dest: Path = SCRIPTS, only=None, package: Path = PACKAGE) -> list[BuiltFmu]:
    """Build the FMUs into ``dest`` (trackcore from ``package``); returns what was built,
    with build times."""
    from pythonfmu.builder import FmuBuilder

    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    built = []
    with tempfile.TemporaryDirectory(prefix="trackcore_bundle_") as tmp:
        staging = Path(tmp)
        files = stage_bundle(staging, package)
        bundle = files[0].name
        try:
            for script in fmu_scripts(only):
                t0 = time.perf_counter()
                staged = stage_script(script, staging, bundle)
                cls = _slave_class(staged)
                extra = [stage_reduced_model(cls, staging)] if getattr(cls, "ships_reduced_model", False) else []
                path = FmuBuilder.build_FMU(staged, dest=dest, project_files=files + extra,
                                            documentation_folder=staging / "documentation",
                                            canGetAndSetFMUstate=True, canSerializeFMUstate=True)
                built.append(BuiltFmu(cls.__name__, Path(path), cls.model, script, time.perf_counter() - t0))
        finally:
            # the bundle and the staged scripts were imported from the staging folder: forget them
            for mod in [m for m in sys.modules if m.split(".")[0] == bundle
                        or getattr(sys.modules[m], "__file__", None) and str(staging) in sys.modules[m].__file__]:
                del sys.modules[mod]
            while str(staging) in sys.path:
                sys.path.remove(str(staging))
    return built


def fmutool_executable() -> str | None:
    """Path of fmu-manipulation-toolbox's ``fmutool`` (beside this Python, or on PATH)."""
    beside = Path(sys.executable).parent / "fmutool"
    return str(beside) if beside.exists() else shutil.which("fmutool")


def check(fmu: BuiltFmu) -> None:
    """fmpy validation messages and the fmutool check of one FMU (stored on ``fmu``)."""
    from fmpy.validation import validate_fmu

    fmu.validation = list(validate_fmu(str(fmu.path)))
    tool = fmutool_executable()
    if tool is None:
        fmu.fmutool, fmu.fmutool_ok = "fmutool not found", None
        return
    run = subprocess.run([tool, "-input", str(fmu.path), "-check"], capture_output=True, text=True)
    text = (run.stdout + run.stderr).strip()
    fmu.fmutool = text
    bad = [line for line in text.splitlines() if re.match(r"\s*(ERROR|WARNING|CRITICAL|FATAL)\b", line)]
    fmu.fmutool_ok = run.returncode == 0 and not bad


# ---------------------------------------------------------------------- validation report
def _references(model: str, options: dict, frequencies):
    """(label, receptance) references: the full model in the frequency domain and the
    analytical discrete-support solution at the same load position."""
    from trackcore import registry
    from trackcore.parameters import TrackParameters

    params = TrackParameters()
    spec = registry.get_model(model)
    opts = {k: v for k, v in options.items() if k in spec.options}
    refs = [(f"{model} full model, frequency domain", registry.receptance(model, params, frequencies, **opts))]
    position = opts.get("load_position", "sleeper")
    refs.append((f"analytical discrete supports ({position})",
                 registry.receptance("analytical_discrete", params, frequencies, load_position=position)))
    return refs


def identify(fmu_path: Path, *, model: str | None = None, step_size: float = 2e-5, f_min: float = 20.0,
             f_max: float = 2000.0, frequency_resolution: float = 5.0, transient_periods: int = 4,
             start_values: dict | None = None, logger=None) -> dict:
    """Identify an FMU's driving-point receptance through fmpy with a periodic multisine
    (see :mod:`trackcore.identification`): the multisine drives the FMU's inputs with
    the weights of the registry model's default load case (one input: weight 1) and
    the first output (the displacement under the first load) is analysed.  Returns
    frequencies [Hz], receptance [m/N], periodicity error, run time [s], steps."""
    import numpy as np
    from fmpy import read_model_description

    from trackcore import identification as ident
    from trackcore import registry

    md = read_model_description(str(fmu_path))
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    output = next(v.name for v in md.modelVariables if v.causality == "output")
    weights = (1.0,) * len(inputs)
    if model is not None:
        weights = next(iter(registry.get_model(model).load_cases.values()))
    ms = ident.design_multisine(f_min, f_max, step_size, frequency_resolution=frequency_resolution)
    signal = ms.signal(transient_periods + 2)
    force = np.outer(signal, weights)
    t0 = time.perf_counter()
    out = ident.simulate_fmu_held_input(fmu_path, force, step_size, start_values=start_values, input_name=inputs,
                                        outputs=(output,), logger=logger)
    seconds = time.perf_counter() - t0
    f, h = ident.receptance_from_multisine(ms, signal, out[:, 0], n_periods=1, timing="end")
    return dict(frequencies=f, receptance=h, periodicity_error=ident.periodicity_error(ms, out[:, 0]),
                run_s=seconds, steps=signal.size, multisine=ms, inputs=inputs, weights=weights, output=output)


def _band_errors(f, err) -> dict:
    lo, hi = PINNED_PINNED_BAND
    inside = (f >= lo) & (f <= hi)
    out = {"20-2000 Hz outside 890-1030 Hz": float(err[~inside].max()),
           "890-1030 Hz": float(err[inside].max()) if inside.any() else float("nan")}
    for a, b in ((20, 80), (80, 200), (200, 500), (500, 890), (1030, 2000)):
        sel = (f >= a) & (f <= b)
        out[f"{a}-{b} Hz"] = float(err[sel].max())
    return out


def _report_case(fmu: BuiltFmu, options: dict, directory: Path, plt, np) -> list[str]:
    """Identify one FMU with one parameter set; write its PNG; return Markdown lines."""
    logs = []
    t0 = time.perf_counter()
    result = identify(fmu.path, model=fmu.model, start_values=options, logger=lambda status, msg: logs.append(msg))
    f, h = result["frequencies"], result["receptance"]
    refs = _references(fmu.model, options, f)
    label = ", ".join(f"{k}={v}" for k, v in options.items()) or "defaults"
    tag = "_".join(f"{k}-{v}" for k, v in options.items())
    fig, axes = plt.subplots(3, 1, figsize=(8, 10), sharex=True)
    axes[0].loglog(f, abs(h), "k.", ms=3, label=f"{fmu.name} (fmpy, multisine)")
    for (ref_label, ref), style in zip(refs, ("C0-", "C1--")):
        axes[0].loglog(f, abs(ref), style, label=ref_label)
        axes[1].semilogx(f, np.degrees(np.angle(ref)), style)
        axes[2].loglog(f, abs(h - ref) / abs(ref), style, label=f"vs {ref_label}")
    axes[1].semilogx(f, np.degrees(np.angle(h)), "k.", ms=3)
    for ax in axes:
        ax.axvspan(*PINNED_PINNED_BAND, color="0.9")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("|receptance| [m/N]")
    axes[1].set_ylabel("phase [deg]")
    axes[2].set_ylabel("relative error [-]")
    axes[2].axhline(0.03, color="r", lw=0.8)
    axes[2].axhline(0.01, color="r", lw=0.8, ls=":")
    axes[2].set_xlabel("frequency [Hz]")
    axes[0].legend(fontsize=8)
    axes[2].legend(fontsize=8)
    axes[0].set_title(f"{fmu.name} ({label}): identified vs reference (grey: pinned-pinned band)", fontsize=10)
    fig.tight_layout()
    png = directory / (f"{fmu.name}_receptance{'_' + tag if tag else ''}.png")
    fig.savefig(png, dpi=120)
    plt.close(fig)
    lines = [f"## {fmu.name} (`{fmu.model}`), {label}", "", f"![{fmu.name}]({png.name})", "",
             f"Run: {result['steps']} steps in {result['run_s']:.2f} s "
             f"({1e6 * result['run_s'] / result['steps']:.1f} µs/step including initialisation); "
             f"periodic steady state reached to {result['periodicity_error']:.1e} (relative change of the "
             f"last period's spectrum).  Driven: "
             + ", ".join(f"{w:g} x {n}" for n, w in zip(result["inputs"], result["weights"]))
             + f"; analysed: {result['output']}.", ""]
    init = [m for m in logs if "built model" in m or "cache" in m]
    if init:
        lines += [f"Initialisation log: `{init[0]}`", ""]
    bands = _band_errors(f, abs(h - refs[0][1]) / abs(refs[0][1]))
    header = "| reference | " + " | ".join(bands) + " |"
    lines += [header, "|" + "---|" * (len(bands) + 1)]
    for ref_label, ref in refs:
        errs = _band_errors(f, abs(h - ref) / abs(ref))
        lines.append(f"| {ref_label} | " + " | ".join(f"{100 * e:.2f} %" for e in errs.values()) + " |")
    for ref_label, ref in refs[1:]:
        errs = _band_errors(f, abs(abs(h) / abs(ref) - 1))
        lines.append(f"| {ref_label}, magnitude only | " + " | ".join(f"{100 * e:.2f} %" for e in errs.values()) + " |")
    lines += ["", f"(section computed in {time.perf_counter() - t0:.1f} s)", ""]
    return lines


def report(built: list[BuiltFmu], directory: Path) -> Path:
    """Write the validation report (PNG per FMU + README.md) into ``directory``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    lines = ["# trackcore FMU validation report", "",
             "Receptance identified from a time-domain co-simulation (fmpy `FMU2Slave` loop, wheel force held "
             "over each communication step) with a periodic Schroeder multisine, 20-2000 Hz, lines every 5 Hz, "
             "h = 2e-5 s, 4 periods of transient discarded, last period analysed; the zero-order hold "
             "(sinc(fh) and half-step delay) is divided out, aliases (< 0.05 % at h = 2e-5 s) are not. "
             "Errors are complex relative errors |H_FMU - H_ref| / |H_ref|.", "",
             "| FMU | model | build [s] | fmpy validate | fmutool -check |", "|---|---|---|---|---|"]
    for fmu in built:
        tool = {True: "ok", False: "FAILED", None: fmu.fmutool or "not run"}[fmu.fmutool_ok]
        lines.append(f"| {fmu.name} | `{fmu.model}` | {fmu.build_s:.2f} | {len(fmu.validation)} messages | {tool} |")
    lines.append("")
    for fmu in built:
        if fmu.validation:
            lines += [f"## {fmu.name}", "", f"fmpy validation failed: {fmu.validation}", ""]
            continue
        for options in [{}] + REPORT_CASES.get(fmu.name, []):
            lines += _report_case(fmu, options, directory, plt, np)
    path = directory / "README.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dest", default=str(SCRIPTS), help="where to write the FMUs (default fmus/)")
    parser.add_argument("--report", default=str(ROOT / "out" / "validation"),
                        help="validation report folder (default out/validation)")
    parser.add_argument("--no-report", action="store_true", help="build and check only")
    parser.add_argument("--only", nargs="*", help="slave class names to build (default: all)")
    args = parser.parse_args(argv)

    built = build(Path(args.dest), args.only)
    ok = True
    wn = max([len(b.name) for b in built] + [3])
    wm = max([len(b.model) for b in built] + [5])
    print(f"{'FMU':<{wn}}  {'model':<{wm}}  {'build [s]':>9}  {'size [kB]':>9}  fmpy validate  fmutool -check")
    for fmu in built:
        check(fmu)
        ok &= not fmu.validation and fmu.fmutool_ok is not False
        tool = {True: "ok", False: "FAILED", None: fmu.fmutool}[fmu.fmutool_ok]
        print(f"{fmu.name:<{wn}}  {fmu.model:<{wm}}  {fmu.build_s:9.2f}  {fmu.path.stat().st_size / 1024:9.0f}  "
              f"{len(fmu.validation):2d} messages    {tool}")
        for message in fmu.validation:
            print(f"    validate: {message}")
        if fmu.fmutool_ok is False:
            print("    " + fmu.fmutool.replace("\n", "\n    "))
    print(f"FMUs in {Path(args.dest).resolve()}")
    if not args.no_report:
        path = report(built, Path(args.report))
        print(f"validation report: {path}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

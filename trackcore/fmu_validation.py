"""The validation of built FMUs: fmpy's validation and fmutool's check of each FMU, and
the report that identifies each FMU's receptance from a time-domain fmpy run (periodic
multisine, exact at its lines, zero-order-hold corrected; :mod:`trackcore.identification`)
against the frequency-domain receptance of the full model and the analytical
discrete-support solution, as PNG plots and ``README.md`` with the errors.  A
wheel-on-track FMU (input ``vehicle_force``) is instead run against the library's
monolithic impact simulation with the same parameters (:func:`wheel_on_track_check`).

    check(fmu)                     # fmu: a BuiltFmu; fills fmu.validation, fmu.fmutool_ok
    report(built, Path("out/validation"))

Needs fmpy and fmu-manipulation-toolbox (the ``test`` extra).
"""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from . import identification as ident
from . import registry
from .fmu_host import simulate_fmu_held_input
from .parameters import ParameterError, TrackParameters
from .studies.common import PINNED_PINNED_BAND_HZ, new_figure, save_figure

__all__ = ["BuiltFmu", "check", "identify", "report", "fmutool_executable", "is_wheel_on_track",
           "wheel_on_track_check"]


@dataclass
class BuiltFmu:
    """One built FMU: name, path, registry model, FMU script, build time [s], whether
    it is a native (compiled C) FMU and its FMI version, the checks."""

    name: str
    path: Path
    model: str
    script: Path
    build_s: float
    native: bool = False
    fmi_version: int = 2
    twin: str | None = None       # a native FMU: the name of its pythonfmu twin
    validation: list = field(default_factory=list)
    fmutool: str | None = None
    fmutool_ok: bool | None = None


def fmutool_executable() -> str | None:
    """Path of fmu-manipulation-toolbox's ``fmutool`` (beside this Python, or on PATH)."""
    beside = Path(sys.executable).parent / "fmutool"
    return str(beside) if beside.exists() else shutil.which("fmutool")


def check(fmu: BuiltFmu) -> None:
    """fmpy validation messages and the fmutool check of one FMU (stored on ``fmu``)."""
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
_REFERENCES: dict = {}


def _references(model: str, options: dict, frequencies):
    """(label, receptance) references: the full model in the frequency domain and the
    analytical discrete-support solution at the same load position (computed once per
    model, options and frequencies: a pythonfmu FMU and its native twin share them)."""
    key = (model, tuple(sorted(options.items())), np.asarray(frequencies).tobytes())
    if key not in _REFERENCES:
        _REFERENCES[key] = _compute_references(model, options, frequencies)
    return _REFERENCES[key]


def _compute_references(model: str, options: dict, frequencies):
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
             start_values: dict | None = None, logger=None, load_case: str | None = None) -> dict:
    """Identify an FMU's driving-point receptance through fmpy with a periodic multisine
    (see :mod:`trackcore.identification`): the multisine drives the FMU's inputs with
    the weights of the registry model's ``load_case`` (default: its first; one input:
    weight 1) and the first output (the displacement under the first load) is analysed.
    Returns frequencies [Hz], receptance [m/N], periodicity error, run time [s], steps."""
    weights = None
    if model is not None:
        cases = registry.get_model(model).load_cases
        if load_case is not None and load_case not in cases:
            raise ParameterError(f"unknown load case {load_case!r} for model {model}; known: {', '.join(cases)}")
        weights = cases[load_case] if load_case is not None else next(iter(cases.values()))
    elif load_case is not None:
        raise ParameterError("load_case needs the registry model (model=...)")
    md = read_model_description(str(fmu_path))
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    output = next(v.name for v in md.modelVariables if v.causality == "output")
    if weights is None:
        weights = (1.0,) * len(inputs)
    ms = ident.design_multisine(f_min, f_max, step_size, frequency_resolution=frequency_resolution)
    signal = ms.signal(transient_periods + 2)
    force = np.outer(signal, weights)
    t0 = time.perf_counter()
    out = simulate_fmu_held_input(fmu_path, force, step_size, start_values=start_values, input_name=inputs,
                                  outputs=(output,), logger=logger)
    seconds = time.perf_counter() - t0
    f, h = ident.receptance_from_multisine(ms, signal, out[:, 0], n_periods=1, timing="end")
    return dict(frequencies=f, receptance=h, periodicity_error=ident.periodicity_error(ms, out[:, 0]),
                run_s=seconds, steps=signal.size, multisine=ms, inputs=inputs, weights=weights, output=output)


#: Pass criterion of every FMU against its own full model in the frequency domain: the
#: maximum complex relative error over 20-2000 Hz.  The FMU steps the model's (reduced)
#: state space, within 1 % of the full model by the reduction's tolerance (Model 1 exact,
#: Model 5 0.1 %); the identification adds its own error (aliasing of the zero-order
#: hold < 0.05 %, the periodic-steady-state residual): 2 % leaves room for that only.
CRITERION_FULL_MODEL = 0.02


def _band_errors(f, err) -> dict:
    lo, hi = PINNED_PINNED_BAND_HZ
    inside = (f >= lo) & (f <= hi)
    out = {"20-2000 Hz outside 890-1030 Hz": float(err[~inside].max()),
           "890-1030 Hz": float(err[inside].max()) if inside.any() else float("nan")}
    for a, b in ((20, 80), (80, 200), (200, 500), (500, 890), (1030, 2000)):
        sel = (f >= a) & (f <= b)
        out[f"{a}-{b} Hz"] = float(err[sel].max())
    return out


def _report_case(fmu: BuiltFmu, options: dict, directory: Path) -> tuple[list[str], str]:
    """Identify one FMU with one parameter set; write its PNG; return Markdown lines and
    the verdict.  A pythonfmu FMU gets the options as start values; a native FMU has
    them fixed, so it is exported again with them (into a temporary folder)."""
    logs = []
    t0 = time.perf_counter()
    if fmu.native and options:
        from .export import export_model

        with tempfile.TemporaryDirectory(prefix="trackcore-report-") as tmp:
            path, _ = export_model(fmu.model, TrackParameters(), options, out=Path(tmp) / fmu.path.name,
                                   fmi_version=fmu.fmi_version, model_identifier=fmu.twin or "trackcore_track")
            result = identify(path, model=fmu.model, logger=lambda status, msg: logs.append(msg))
    else:
        result = identify(fmu.path, model=fmu.model, start_values=None if fmu.native else options,
                          logger=lambda status, msg: logs.append(msg))
    f, h = result["frequencies"], result["receptance"]
    refs = _references(fmu.model, options, f)
    label = ", ".join(f"{k}={v}" for k, v in options.items()) or "defaults"
    tag = "_".join(f"{k}-{v}" for k, v in options.items())
    stem = fmu.name.replace(" ", "_")
    fig, ax = new_figure(3, 1, size=(8, 10))
    axes = ax[:, 0]
    axes[0].loglog(f, abs(h), "k.", ms=3, label=f"{fmu.name} (fmpy, multisine)")
    axes[1].semilogx(f, np.degrees(np.angle(h)), "k.", ms=3, label=f"{fmu.name} (fmpy, multisine)")
    for (ref_label, ref), style in zip(refs, ("C0-", "C1--")):
        axes[0].loglog(f, abs(ref), style, label=ref_label)
        axes[1].semilogx(f, np.degrees(np.angle(ref)), style, label=ref_label)
        axes[2].loglog(f, abs(h - ref) / abs(ref), style, label=f"vs {ref_label}")
    for a in axes:
        a.axvspan(*PINNED_PINNED_BAND_HZ, color="0.9", label="pinned-pinned band (890-1030 Hz)")
        a.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("|receptance| [m/N]")
    axes[1].set_ylabel("phase [deg]")
    axes[2].set_ylabel("complex relative error [-]")
    axes[2].axhline(CRITERION_FULL_MODEL, color="r", lw=0.8,
                    label=f"criterion vs the full model: max {100 * CRITERION_FULL_MODEL:g} %")
    axes[2].axhline(0.01, color="r", lw=0.8, ls=":", label="reduction tolerance 1 %")
    axes[2].set_xlabel("frequency [Hz]")
    for a in axes:
        a.legend(fontsize=7)
    axes[0].set_title(f"{fmu.name} ({label}): identified vs reference", fontsize=10)
    png = save_figure(fig, directory / (f"{stem}_receptance{'_' + tag if tag else ''}.png"))
    lines = [f"## {fmu.name} (`{fmu.model}`), {label}", "", f"![{fmu.name}]({png.name})", ""]
    if fmu.native and options:
        lines += [f"(native FMU exported again with {label}: its parameters are fixed at export)", ""]
    lines += [
             f"Run: {result['steps']} steps in {result['run_s']:.2f} s "
             f"({1e6 * result['run_s'] / result['steps']:.1f} µs/step including initialisation); "
             f"periodic steady state reached to {result['periodicity_error']:.1e} (relative change of the "
             f"last period's spectrum).  Driven: "
             + ", ".join(f"{w:g} x {n}" for n, w in zip(result["inputs"], result["weights"]))
             + f"; analysed: {result['output']}.", ""]
    init = [m for m in logs if "built model" in m or "cache" in m]
    if init:
        lines += [f"Initialisation log: `{init[0]}`", ""]
    err_full = abs(h - refs[0][1]) / abs(refs[0][1])
    worst = float(err_full.max())
    verdict = "PASS" if worst <= CRITERION_FULL_MODEL else "FAIL"
    lines += [f"**Verdict: {verdict}** -- criterion: the maximum complex relative error against the FMU's own "
              f"full model (`{fmu.model}`, frequency domain) over 20-2000 Hz is at most "
              f"{100 * CRITERION_FULL_MODEL:g} %; measured {100 * worst:.2f} % (at {f[int(err_full.argmax())]:.0f} Hz).",
              "", "The analytical discrete-support solution is shown for information, without a criterion: the "
              "models differ from it by design (Model 1 has no rail bending between supports, the FE models a "
              "finite rail with reflecting or absorbing ends, Model 5 a continuum ballast; the paper's Table 4 and "
              "docs/results.md give the expected differences).", "",
              "Every figure below is the **maximum** over the band of the complex relative error "
              "|H_FMU - H_ref| / |H_ref| (\"magnitude only\": the maximum of ||H_FMU| / |H_ref| - 1|).", ""]
    bands = _band_errors(f, err_full)
    header = "| reference (maximum error in each band) | " + " | ".join(bands) + " |"
    lines += [header, "|" + "---|" * (len(bands) + 1)]
    for ref_label, ref in refs:
        errs = _band_errors(f, abs(h - ref) / abs(ref))
        lines.append(f"| {ref_label} | " + " | ".join(f"{100 * e:.2f} %" for e in errs.values()) + " |")
    for ref_label, ref in refs[1:]:
        errs = _band_errors(f, abs(abs(h) / abs(ref) - 1))
        lines.append(f"| {ref_label}, magnitude only | " + " | ".join(f"{100 * e:.2f} %" for e in errs.values()) + " |")
    lines += ["", f"(section computed in {time.perf_counter() - t0:.1f} s)", ""]
    return lines, verdict


#: Pass criterion of a wheel-on-track FMU against the library's monolithic impact
#: simulation with the same parameters: the largest difference of the contact force at
#: the communication points and of the peak, relative to the peak.  The FMU steps the
#: same wheel, contact and track with the same internal step, so only round-off (the
#: sub-step h/n against the library's step) separates them.
CRITERION_WHEEL_ON_TRACK = 1e-6


def is_wheel_on_track(fmu_path) -> bool:
    """Whether an FMU is a wheel-on-track FMU (input ``vehicle_force``, not a force-in FMU)."""
    md = read_model_description(str(fmu_path))
    return any(v.name.startswith("vehicle_force") and v.causality == "input" for v in md.modelVariables)


def wheel_on_track_check(fmu: BuiltFmu, *, step_size: float = 1e-3, duration: float = 0.06, logger=None) -> dict:
    """Run a wheel-on-track FMU with fmpy from static equilibrium with its defaults (the
    vehicle force held at the static load, the built-in flat) and the library's
    ``simulate_impact`` with the same wheel, contact, flat, speed, band and internal
    step.  Returns times [s], the FMU's contact force and per-step maximum, the library's
    contact force at the same times [N] (n_steps, n_contacts), both peaks [N], the
    largest differences relative to the peak, run time [s] and steps."""
    from .interaction import Vehicle, WheelFlat, simulate_impact

    md = read_model_description(str(fmu.path))
    var = {v.name: v for v in md.modelVariables}
    inputs = [n for n, v in var.items() if n.startswith("vehicle_force") and v.causality == "input"]
    sides = [n[len("vehicle_force"):] for n in inputs]
    start = {n: float(var[n].start) for n in ("static_wheel_load", "speed", "irregularity_length",
                                              "irregularity_position", "time_step", "reduction_f_max") if n in var}
    n = round(duration / step_size)
    t0 = time.perf_counter()
    out = simulate_fmu_held_input(fmu.path, np.full((n, len(inputs)), start["static_wheel_load"]), step_size,
                                  input_name=inputs, outputs=[f"contact_force{s}" for s in sides]
                                  + [f"contact_force_max{s}" for s in sides], logger=logger)
    seconds = time.perf_counter() - t0
    ref = simulate_impact(fmu.model, vehicle=Vehicle(static_wheel_load=start["static_wheel_load"]),
                          irregularity=WheelFlat(start["irregularity_length"], position=start["irregularity_position"]),
                          speed=start["speed"], duration=n * step_size, time_step=start["time_step"],
                          **({"f_max": start["reduction_f_max"]} if "reduction_f_max" in start else {}))
    every = round(step_size / start["time_step"])
    f_ref = ref.contact_force[every::every][:n]
    peak = ref.peak_force()
    nc = len(inputs)
    force, force_max = out[:, :nc], out[:, nc:]
    return dict(time=step_size * np.arange(1, n + 1), force=force, force_max=force_max, force_ref=f_ref,
                ref_time=ref.time, ref_force=ref.contact_force, peak=float(force_max.max()), peak_ref=peak,
                history_error=float(np.abs(force - f_ref).max() / peak),
                peak_error=float(abs(force_max.max() - peak) / peak), run_s=seconds, steps=n, sides=sides,
                step=step_size)


def _report_wheel_case(fmu: BuiltFmu, directory: Path) -> tuple[list[str], str]:
    """Time-domain check of a wheel-on-track FMU against the library (PNG, Markdown lines, verdict)."""
    logs = []
    r = wheel_on_track_check(fmu, logger=lambda status, msg: logs.append(msg))
    fig, ax = new_figure(1, 1, size=(8, 4.5))
    a = ax[0, 0]
    for i, side in enumerate(r["sides"]):
        a.plot(1e3 * r["ref_time"], r["ref_force"][:, i] / 1e3, "C0-", lw=0.8,
               label=f"library simulate_impact{side} (every internal step)")
        a.plot(1e3 * r["time"], r["force"][:, i] / 1e3, "k.", ms=4, label=f"{fmu.name} contact_force{side} (fmpy)")
        a.hlines(r["force_max"][:, i] / 1e3, 1e3 * (r["time"] - r["step"]), 1e3 * r["time"], colors="r", lw=1.2,
                 label=f"contact_force_max{side} (over each step)")
    a.set_xlabel("time [ms]")
    a.set_ylabel("contact force [kN]")
    a.grid(True, alpha=0.3)
    a.legend(fontsize=7)
    a.set_title(f"{fmu.name}: 50 mm flat at 100 km/h, vehicle force held at the static load, h = 1 ms", fontsize=9)
    png = save_figure(fig, directory / f"{fmu.name}_impact.png")
    worst = max(r["history_error"], r["peak_error"])
    verdict = "PASS" if worst <= CRITERION_WHEEL_ON_TRACK else "FAIL"
    lines = [f"## {fmu.name} (`{fmu.model}`), defaults", "", f"![{fmu.name}]({png.name})", "",
             f"Run: {r['steps']} communication steps of 1 ms in {r['run_s']:.2f} s (fmpy, including "
             f"initialisation); vehicle force held at the static load on "
             + ", ".join(f"vehicle_force{s}" for s in r["sides"]) + ".", ""]
    init = [m for m in logs if "built model" in m or "cache" in m]
    if init:
        lines += [f"Initialisation log: `{init[0]}`", ""]
    lines += [f"**Verdict: {verdict}** -- criterion: the contact force at the communication points and the peak "
              f"(`contact_force_max`) within {CRITERION_WHEEL_ON_TRACK:g} of the peak of the library's monolithic "
              f"`simulate_impact` with the same parameters; measured {r['history_error']:.2e} (history) and "
              f"{r['peak_error']:.2e} (peak {r['peak'] / 1e3:.2f} kN against {r['peak_ref'] / 1e3:.2f} kN).", "",
              "A receptance identification does not apply to a force-to-contact FMU; the coupling accuracy with a "
              "vehicle outside (quarter car at 1 ms) is tested in `tests/fmu/test_wheel_on_track_fmu.py` and "
              "given in README.", ""]
    return lines, verdict


#: Extra parameter sets shown in the validation report, per FMU (the defaults always).
REPORT_CASES = {
    "FE2DTrack": [{"ends": "absorbing", "elements_per_span": 12}],
}


def report(built: list[BuiltFmu], directory: Path, progress=None) -> Path:
    """Write the validation report (PNG per FMU + README.md) into ``directory``;
    ``progress(message)`` is told which FMU is being identified and the elapsed time."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    say = progress or (lambda message: None)
    lines = ["# trackcore FMU validation report", "",
             "Receptance identified from a time-domain co-simulation (fmpy `FMU2Slave` loop, wheel force held "
             "over each communication step) with a periodic Schroeder multisine, 20-2000 Hz, lines every 5 Hz, "
             "h = 2e-5 s, 4 periods of transient discarded, last period analysed; the zero-order hold "
             "(sinc(fh) and half-step delay) is divided out, aliases (< 0.05 % at h = 2e-5 s) are not. "
             "Errors are complex relative errors |H_FMU - H_ref| / |H_ref|.", "",
             "Native FMUs (compiled C, `trackcore export`, default parameters fixed at export) are identified the "
             "same way and judged by the same criterion as their pythonfmu twins; the FMI 3.0 native FMUs are "
             "checked only (the same C core and model data as the FMI 2.0 ones, whose outputs they equal bit for "
             "bit: tests/export).", "",
             "| FMU | kind | model | build [s] | fmpy validate | fmutool -check |", "|---|---|---|---|---|---|"]
    for fmu in built:
        tool = {True: "ok", False: "FAILED", None: fmu.fmutool or "not run"}[fmu.fmutool_ok]
        kind = f"native FMI {fmu.fmi_version}.0" if fmu.native else "pythonfmu FMI 2.0"
        lines.append(f"| {fmu.name} | {kind} | `{fmu.model}` | {fmu.build_s:.2f} | {len(fmu.validation)} messages "
                     f"| {tool} |")
    lines.append("")
    verdicts = []
    sections = []
    for fmu in built:
        if fmu.validation:
            sections += [f"## {fmu.name}", "", f"fmpy validation failed: {fmu.validation}", ""]
            verdicts.append((fmu.name, "defaults", "FAIL (fmpy validation)"))
            continue
        if fmu.native and fmu.fmi_version != 2:
            verdicts.append((fmu.name, "defaults", "checked only (FMI 3.0: fmpy validate, fmutool -check)"))
            continue
        if is_wheel_on_track(fmu.path):
            say(f"[{time.perf_counter() - t_start:6.1f} s] validation report: running {fmu.name} against the "
                f"library ...")
            case_lines, verdict = _report_wheel_case(fmu, directory)
            sections += case_lines
            verdicts.append((fmu.name, "defaults", verdict))
            say(f"[{time.perf_counter() - t_start:6.1f} s] validation report: {fmu.name} {verdict}")
            continue
        for options in [{}] + REPORT_CASES.get(fmu.twin or fmu.name, []):
            label = ", ".join(f"{k}={v}" for k, v in options.items()) or "defaults"
            say(f"[{time.perf_counter() - t_start:6.1f} s] validation report: identifying {fmu.name} ({label}) ...")
            case_lines, verdict = _report_case(fmu, options, directory)
            sections += case_lines
            verdicts.append((fmu.name, label, verdict))
            say(f"[{time.perf_counter() - t_start:6.1f} s] validation report: {fmu.name} ({label}) {verdict}")
    lines += ["| FMU | parameters | verdict (force-in: max error vs its full model <= "
              f"{100 * CRITERION_FULL_MODEL:g} %; wheel on track: vs the library's impact simulation <= "
              f"{CRITERION_WHEEL_ON_TRACK:g} of the peak) |", "|---|---|---|"]
    lines += [f"| {name} | {label} | {verdict} |" for name, label, verdict in verdicts] + [""]
    lines += sections
    path = directory / "README.md"
    path.write_text("\n".join(lines) + "\n")
    return path

"""Write a native (compiled C, Python-free) FMI 2.0 or 3.0 co-simulation FMU of a
state-space model: :func:`export_fmu`.

The FMU holds
  modelDescription.xml   variables (value reference = position in the list given),
                         units, default experiment, ModelStructure (no direct
                         feedthrough), provenance in ``description`` and as JSON
                         (FMI 2: VendorAnnotations/Tool "trackcore"; FMI 3: Annotation
                         type "org.trackcore.provenance")
  binaries/<platform>/   the shared library per platform
  sources/               the C sources (core, FMI wrapper, generated model data, FMI
                         headers with their licence; FMI 3: buildDescription.xml)
  resources/provenance.json
The model data are compiled in: the binary reads no file at run time.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import re
import shutil
import tempfile
import uuid
import zipfile
from dataclasses import replace
from importlib import resources as importlib_resources
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .._version import __version__
from ..fmi.variables import UNITS, WHEEL_OUTPUTS, Variable
from ..linalg import single_blas_thread
from ..parameters import WHEEL_FORCE_LIMIT
from . import build as _build
from .codegen import model_source
from .description import as_variables, build_description, model_description
from .modal import RealModalForm, real_modal_form

__all__ = ["export_fmu", "check_target", "ExportError", "DEFAULT_EXPERIMENT", "DEFAULT_INPUT_LIMIT", "C_SOURCES", "c_source_dir",
           "trackcore_version"]

#: Default experiment of the trackcore FMUs (5e-5 s: see trackcore.statespace on the hold).
DEFAULT_EXPERIMENT = {"start_time": 0.0, "stop_time": 1.0, "step_size": 5e-5}
#: Default physical bound of the inputs [N]: the pythonfmu FMUs' bound on a wheel force
#: (a wheel load is ~1e5 N).
DEFAULT_INPUT_LIMIT = WHEEL_FORCE_LIMIT
#: C sources of every native FMU (plus trackcore_fmi2.c or trackcore_fmi3.c).
C_SOURCES = ("trackcore_core.h", "trackcore_core.c")
_FMI_HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
                3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
#: Outputs of a wheel-on-track FMU in the C core's order (TC_W_OUT_*), each per contact.
WHEEL_OUTPUT_ORDER = tuple(WHEEL_OUTPUTS)
_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


_BUILD_README = """\
Sources of the native FMU {identifier} (FMI {version}.0 co-simulation), portable C99.

Rebuild the shared library for a platform not shipped in binaries/ with any C99
compiler, e.g.
  cc -std=c99 -O2 -ffp-contract=off -fPIC -shared -fvisibility=hidden \\
     -o {identifier}.so {files} -lm          (Linux; .dylib on macOS)
  cl /O2 /fp:precise /LD /Fe{identifier}.dll {files}        (Windows, MSVC)
and put it into binaries/<platform>/.  -ffp-contract=off keeps the arithmetic of the
reference build (no fused multiply-add).  The model data are compiled in
(trackcore_model.c, generated); the library reads no file and needs only the C library
and libm.  The FMI headers are the standard's (LICENSE-FMI-headers.txt).
"""


class ExportError(ValueError):
    """Bad export input: the message names the culprit (variable, parameter, path ...)."""


def c_source_dir() -> Path:
    """Folder of the C sources shipped with trackcore (``trackcore/export/c``)."""
    return Path(str(importlib_resources.files(__package__) / "c"))


def trackcore_version() -> str:
    """The trackcore version (:data:`trackcore._version.__version__`)."""
    return __version__


def _summary(provenance: Mapping[str, Any], n_states: int, version: str, wheel=None) -> str:
    """One paragraph for the model description's ``description`` attribute."""
    parts = [f"Native FMU (compiled C, no Python needed) exported by trackcore {version}"]
    model = provenance.get("model")
    if model:
        parts.append(f"model {model!r}" + (f" ({provenance['title']})" if provenance.get("title") else ""))
    if wheel is None:
        parts.append(f"{n_states} states, exact zero-order-hold stepping in real modal form")
    else:
        what = "a wheel" if wheel.n_contacts == 1 else "a rigid wheelset (two wheels)"
        parts.append(f"wheel on track: {what} of {wheel.wheel_mass:g} kg per wheel on a Hertz contact "
                     f"(C_H = {wheel.hertz_constant:.6g} N/m^1.5) on the {n_states}-state track, stepped inside at "
                     f"internal steps of at most {wheel.max_step:g} s (first-order hold of the contact force, exact "
                     f"modal track, Newton on the contact compression, exact loss of contact); speed "
                     f"{wheel.speed:g} m/s; built-in irregularity "
                     + ", ".join(f"{side}none" if t is None else
                                 f"{side}tabulated at {t.values.size} points {t.step:.4g} m apart from {t.start:g} m, "
                                 f"linearly interpolated (max. interpolation error {t.max_error:.2g} m)"
                                 for side, t in zip(("", "right: ") if wheel.n_contacts == 1 else
                                                    ("left: ", "right: "), wheel.tables)))
    red = provenance.get("reduction") or {}
    if red.get("reduced"):
        text = f"reduced from {red.get('n_dofs_full', '?')} dofs for {red.get('f_min', 10.0):g}-{red.get('f_max'):g} Hz"
        if red.get("tolerance") is not None:
            text += f" to tolerance {100 * red['tolerance']:g} %"
        if red.get("max_error_estimate") is not None:
            text += f" (estimated error {100 * red['max_error_estimate']:.3g} %)"
        parts.append(text)
    elif red:
        parts.append("exact state space (no reduction)")
    parts.append("every parameter and option is fixed at export: their start values are the exported values; "
                 "full provenance in resources/provenance.json")
    return "; ".join(parts) + "."


def _json_default(value):
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return float(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    return repr(value)


def _starts_and_table(variables: list[Variable], ss_inputs, ss_outputs, n_states: int,
                      parameter_values: Mapping[str, Any], fmi_version: int) -> tuple[dict, list[dict]]:
    """Start values and the C variable table; ``ss_inputs`` / ``ss_outputs``: the model's
    input and output names in the core's order."""
    inputs = [v.name for v in variables if v.causality == "input"]
    outputs = [v.name for v in variables if v.causality == "output"]
    ss_inputs, ss_outputs = tuple(ss_inputs), tuple(ss_outputs)
    if tuple(inputs) != ss_inputs or sorted(outputs) != sorted(ss_outputs):
        raise ExportError(f"the variables' inputs {inputs} and outputs {outputs} do not match the state space's "
                          f"{list(ss_inputs)} and {list(ss_outputs)}")
    names = {v.name for v in variables}
    unknown = sorted(set(parameter_values) - names)
    if unknown:
        raise ExportError(f"parameter_values name unknown variables: {', '.join(unknown)}")
    starts: dict[str, Any] = {}
    table: list[dict] = []
    for v in variables:
        row = {"name": v.name, "type": v.type, "kind": v.causality, "index": -1, "real": 0.0, "int": 0,
               "string": None}
        if v.causality == "input":
            start = 0.0 if v.start is None else float(v.start)
            starts[v.name] = start
            row.update(index=ss_inputs.index(v.name), real=start)
        elif v.causality == "output":
            row["index"] = ss_outputs.index(v.name)
        elif v.causality == "calculatedParameter":
            if v.name != "n_states" or v.type != "Integer":
                raise ExportError(f"calculated parameter {v.name!r}: a native FMU can only compute the Integer "
                                  "'n_states'")
            row["int"] = n_states
        else:
            if v.variability not in ("fixed", "constant"):
                raise ExportError(f"parameter {v.name!r} has variability {v.variability!r}: every parameter of a "
                                  "native FMU is fixed at export")
            value = parameter_values.get(v.name, v.start)
            if value is None:
                raise ExportError(f"parameter {v.name!r} has no value: give it in parameter_values")
            try:
                if v.type == "Real":
                    value = float(value)
                    if not math.isfinite(value):
                        raise ValueError
                    row["real"] = value
                elif v.type == "Integer":
                    if isinstance(value, float) and not value.is_integer():
                        raise ValueError
                    value = int(value)
                    if not -2**31 <= value < 2**31:
                        raise ValueError
                    row["int"] = value
                elif v.type == "Boolean":
                    value = bool(value)
                    row["int"] = int(value)
                else:
                    value = str(value)
                    row["string"] = value
            except (TypeError, ValueError):
                raise ExportError(f"parameter {v.name!r}: {value!r} is not a valid {v.type} value") from None
            if v.type in ("Real", "Integer"):
                if (v.min is not None and value < v.min) or (v.max is not None and value > v.max):
                    raise ExportError(f"parameter {v.name!r}={value!r} lies outside [{v.min}, {v.max}]")
            starts[v.name] = value
        table.append(row)
    if fmi_version == 3:
        table.append({"name": "time", "type": "Real", "kind": "independent", "index": -1, "real": 0.0, "int": 0,
                      "string": None})
    return starts, table


def _digest(*parts) -> bytes:
    h = hashlib.sha256()
    for part in parts:
        data = part if isinstance(part, bytes) else json.dumps(part, sort_keys=True, default=_json_default).encode()
        h.update(len(data).to_bytes(8, "little"))
        h.update(data)
    return h.digest()


def check_target(out, *, fmi_version: int = 2, platforms=("linux64",), model_identifier: str = "trackcore",
                 input_limit: float = DEFAULT_INPUT_LIMIT, compiler: str = "auto"):
    """Check what an export writes before any work: FMI version, C identifier, the
    output path (ends in .fmu, folder exists, writable), the input bound [N], the
    platforms and that a compiler for each is at hand.  Returns (out as Path, targets).
    Raises ExportError or CompilerNotFoundError naming the culprit."""
    if fmi_version not in (2, 3):
        raise ExportError(f"fmi_version must be 2 or 3, got {fmi_version!r}")
    if not isinstance(model_identifier, str) or not _IDENTIFIER.match(model_identifier):
        raise ExportError(f"model_identifier {model_identifier!r} must be a C identifier")
    out = Path(out)
    if out.suffix.lower() != ".fmu":
        raise ExportError(f"output {str(out)!r} must end in .fmu")
    if not out.parent.is_dir():
        raise ExportError(f"cannot write {str(out)!r}: folder {str(out.parent)!r} does not exist")
    if not os.access(out.parent, os.W_OK) or (out.exists() and (out.is_dir() or not os.access(out, os.W_OK))):
        raise ExportError(f"cannot write {str(out)!r}: not writable")
    if not (isinstance(input_limit, (int, float)) and math.isfinite(input_limit) and input_limit > 0):
        raise ExportError(f"input_limit must be positive and finite, got {input_limit!r}")
    try:
        targets = _build.resolve_platforms(platforms, fmi_version)
        for target in targets:
            _build.compiler_for(target, compiler)
    except ValueError as exc:
        raise ExportError(str(exc)) from None
    return out, targets


def export_fmu(state_space, variables: Sequence, *, model_identifier: str, description: str,
               provenance: Mapping[str, Any], out, fmi_version: int = 2, platforms=("linux64",),
               default_experiment: Mapping[str, float] | None = None,
               parameter_values: Mapping[str, Any] | None = None,
               units: Mapping[str, Mapping[str, int]] | None = None, input_limit: float = DEFAULT_INPUT_LIMIT,
               model_name: str | None = None, author: str = "trackcore", version: str | None = None,
               license: str = "MIT", compiler: str = "auto", wheel=None) -> Path:
    """Write the native co-simulation FMU of ``state_space`` to ``out``; return its path.

    state_space: a :class:`~trackcore.statespace.StateSpace` (dense A, B, C, D = 0;
      ``input_names`` / ``output_names`` name its inputs and outputs), stable and
      diagonalisable (see :func:`~trackcore.export.modal.real_modal_form`).
    variables: the FMU variables in value-reference order (records, see
      :mod:`trackcore.export.description`): its inputs must be the state space's inputs in
      order, its outputs the state space's outputs (any order); every parameter is fixed at
      export; the only calculated parameter allowed is the Integer ``n_states``.
    parameter_values: exported value of parameters by name (the start value written into
      the model description and compiled in); parameters not named keep their record's
      ``start``.  Values outside a record's min/max are refused.
    provenance: JSON-compatible facts about the model (model, title, parameters, options,
      reduction {reduced, n_dofs_full, f_min, f_max, tolerance, max_error_estimate,
      method}, ...), summarised in ``description`` and stored whole; export facts
      (FMI version, platforms, compilers, input bound, modal sizes) are added under
      ``"export"``.
    fmi_version: 2 or 3.  platforms: see :func:`trackcore.export.build.resolve_platforms`.
    default_experiment: start_time, stop_time, step_size [s] (default
      :data:`DEFAULT_EXPERIMENT`).  units: unit name -> SI base-unit exponents (default:
      :data:`trackcore.fmi.variables.UNITS`).  input_limit: a step with |input| > input_limit
      is discarded (fmi2Discard / fmi3Discard); also written as the inputs' min/max.
    compiler: 'auto', 'system' or 'zig' (see :mod:`trackcore.export.build`).
    wheel: a :class:`~trackcore.export.wheel.WheelData`: a wheel-on-track FMU
      (``state_space`` unused; inputs vehicle_force [N], irregularity [m] with their own
      bounds; the outputs of :data:`trackcore.fmi.variables.WHEEL_OUTPUTS`).

    Raises ExportError (bad input), ArithmeticError (model cannot be stepped modally),
    CompilerNotFoundError, BuildError.  The FMU is written to a temporary file beside
    ``out`` and renamed, so ``out`` is never left half-written."""
    out, targets = check_target(out, fmi_version=fmi_version, platforms=platforms, model_identifier=model_identifier,
                                input_limit=input_limit, compiler=compiler)
    experiment = dict(DEFAULT_EXPERIMENT if default_experiment is None else default_experiment)
    if not (experiment.get("step_size") or 0) > 0:
        raise ExportError(f"default_experiment needs a positive step_size, got {experiment!r}")
    units = UNITS if units is None else units
    version = version or trackcore_version()

    records = as_variables(variables)
    if wheel is None:
        limited = [replace(v, min=-float(input_limit), max=float(input_limit)) if v.causality == "input" else v
                   for v in records]
        modal = single_blas_thread(real_modal_form)(state_space)
        if len(state_space.input_names) != modal.n_inputs or len(state_space.output_names) != modal.n_outputs:
            raise ExportError("the state space's signal names do not match its B and C matrices")
        starts, table = _starts_and_table(limited, state_space.input_names, state_space.output_names,
                                          modal.n_states, dict(parameter_values or {}), fmi_version)
        n_states = modal.n_states
    else:
        limited = list(records)
        inputs = [v.name for v in records if v.causality == "input"]
        sides = [n[len("vehicle_force"):] for n in inputs if n.startswith("vehicle_force")]
        if len(sides) != wheel.n_contacts:
            raise ExportError(f"the variables' inputs {inputs} do not give one vehicle_force per contact "
                              f"({wheel.n_contacts})")
        core_inputs = [f"vehicle_force{s}" for s in sides] + [f"irregularity{s}" for s in sides]
        core_outputs = [f"{o}{s}" for o in WHEEL_OUTPUT_ORDER for s in sides]
        modal = RealModalForm(np.zeros((0, 2)), np.zeros((0, 2, 2)), np.zeros((0, 7, 2)), np.zeros(0),
                              np.zeros((0, len(core_inputs))), np.zeros((0, len(core_outputs))), 1.0)
        starts, table = _starts_and_table(limited, core_inputs, core_outputs, wheel.n_track_states,
                                          dict(parameter_values or {}), fmi_version)
        n_states = wheel.n_track_states

    modal_arrays = [modal.pair_lambda.tobytes(), modal.pair_b.tobytes(), modal.pair_c.tobytes(),
                    modal.real_lambda.tobytes(), modal.real_b.tobytes(), modal.real_c.tobytes()]
    if wheel is not None:
        modal_arrays += [wheel.lam.tobytes(), wheel.bm.tobytes(), wheel.cd.tobytes(), wheel.cv.tobytes(),
                         np.asarray(wheel.minv, dtype=float).tobytes(),
                         np.array([wheel.wheel_mass, wheel.hertz_constant, wheel.static_load, wheel.static_compression,
                                   wheel.max_step, wheel.speed, wheel.force_limit, wheel.irregularity_limit]).tobytes()]
        modal_arrays += [b"" if t is None else np.concatenate([[t.start, t.step], t.values]).tobytes()
                         for t in wheel.tables]
    fingerprint = int.from_bytes(_digest(*modal_arrays, table, float(input_limit))[:8], "little")
    token_digest = _digest(*modal_arrays, table, float(input_limit), model_identifier, fmi_version,
                           dict(provenance), experiment, [t.folder for t in targets])
    token = "{" + str(uuid.UUID(bytes=token_digest[:16], version=4)) + "}"

    wrapper = f"trackcore_fmi{fmi_version}.c"
    source_files = ["trackcore_core.c", wrapper, "trackcore_model.c"]
    info = dict(provenance)
    info["trackcore_version"] = info.get("trackcore_version", version)
    export_info = {
        "fmi_version": f"{fmi_version}.0", "model_identifier": model_identifier, "token": token,
        "n_states": modal.n_states, "n_oscillating_pairs": modal.n_pairs, "n_real_modes": modal.n_real,
        "eigenvector_condition": modal.condition, "input_limit": float(input_limit),
        "input_limit_unit": "N", "stepper": "exact zero-order hold, real block-diagonal modal form, "
        "Phi and Gamma recomputed in C when the step size changes", "binaries": {},
    }
    if wheel is not None:
        export_info.update(
            n_states=n_states, n_modal_coordinates=wheel.n_modes, n_oscillating_pairs=None, n_real_modes=None,
            eigenvector_condition=None, input_limit={"vehicle_force": wheel.force_limit,
                                                     "irregularity": wheel.irregularity_limit},
            input_limit_unit={"vehicle_force": "N", "irregularity": "m"},
            stepper="wheel on track: the interaction library's InteractionStepper in C (a wheel or a rigid "
                    "wheelset, no suspension; a wheelset's two contacts by Gauss-Seidel sweeps): internal steps h/ceil(h/max_step), exact modal track with a first-order hold of "
                    "the contact force, exact free wheel mass, Newton on the Hertz compression, exact loss of "
                    "contact; vehicle force held, irregularity input ramped over the step",
            wheel={"n_contacts": wheel.n_contacts, "wheel_mass": wheel.wheel_mass,
                   "inverse_mass_matrix": np.asarray(wheel.minv).tolist() if wheel.n_contacts == 2 else None,
                   "hertz_constant": wheel.hertz_constant, "static_load": wheel.static_load,
                   "static_compression": wheel.static_compression, "max_step": wheel.max_step, "speed": wheel.speed},
            irregularity_tables=[None if t is None else {
                "start_m": t.start, "step_m": t.step, "points": int(t.values.size),
                "max_interpolation_error_m": t.max_error} for t in wheel.tables],
            irregularity_table=None if wheel.table is None else {
                "start_m": wheel.table.start, "step_m": wheel.table.step, "points": int(wheel.table.values.size),
                "interpolation": "linear in distance, zero outside",
                "max_interpolation_error_m": wheel.table.max_error})

    with tempfile.TemporaryDirectory(prefix="trackcore-export-") as tmp:
        tmp = Path(tmp)
        src = tmp / "fmu" / "sources"
        src.mkdir(parents=True)
        c_dir = c_source_dir()
        for name in C_SOURCES + (wrapper,):
            shutil.copy2(c_dir / name, src / name)
        for name in _FMI_HEADERS[fmi_version]:
            shutil.copy2(c_dir / "fmi" / name, src / name)
        shutil.copy2(c_dir / "fmi" / "LICENSE.txt", src / "LICENSE-FMI-headers.txt")
        (src / "README.txt").write_text(_BUILD_README.format(
            identifier=model_identifier, files=" ".join(source_files), version=fmi_version), encoding="utf-8")
        shape = (f"{modal.n_states} states: {modal.n_pairs} oscillating mode pairs, {modal.n_real} real modes"
                 if wheel is None else f"wheel on track: {wheel.n_modes} complex modal coordinates of a "
                 f"{n_states}-state track")
        comment = (f"Model data of the native FMU {model_identifier} (FMI {fmi_version}.0), generated by trackcore "
                   f"{version}.\n{shape}; {modal.n_inputs} input(s), {modal.n_outputs} output(s).\nGenerated file: "
                   "export the FMU again rather than editing it.").replace("*/", "* /")
        (src / "trackcore_model.c").write_text(model_source(
            modal, table, model_identifier=model_identifier, token=token, fingerprint=fingerprint,
            input_limit=float(input_limit), input_unit="N", header_comment=comment, wheel=wheel),
            encoding="utf-8")

        for target in targets:
            work = tmp / "build" / target.folder
            binary = work / f"{model_identifier}{target.suffix}"
            result = _build.compile_shared_library([src / f for f in source_files], [src], target, binary,
                                                   compiler=compiler)
            dest = tmp / "fmu" / "binaries" / target.folder / binary.name
            dest.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(binary, dest)
            export_info["binaries"][target.folder] = {"file": f"binaries/{target.folder}/{binary.name}",
                                                      "compiler": result["compiler"],
                                                      "sha256": hashlib.sha256(dest.read_bytes()).hexdigest()}
        info["export"] = export_info
        provenance_json = json.dumps(info, indent=1, sort_keys=True, default=_json_default)
        if fmi_version == 3:
            (src / "buildDescription.xml").write_bytes(build_description(model_identifier, source_files))
        resources = tmp / "fmu" / "resources"
        resources.mkdir()
        (resources / "provenance.json").write_text(provenance_json + "\n", encoding="utf-8")
        text = description.strip()
        text = (text + " " if text else "") + _summary(info, n_states, version, wheel)
        xml = model_description(
            limited, starts, fmi_version=fmi_version, model_identifier=model_identifier,
            model_name=model_name or model_identifier, description=text, token=token, units=units,
            default_experiment=experiment, provenance_json=json.dumps(info, sort_keys=True, default=_json_default),
            source_files=source_files, generation_tool=f"trackcore {version} (native export)", author=author,
            version=version, license=license)
        (tmp / "fmu" / "modelDescription.xml").write_bytes(xml)

        partial = out.parent / f".{out.name}.{os.getpid()}.partial"
        try:
            with zipfile.ZipFile(partial, "w", compression=zipfile.ZIP_DEFLATED) as z:
                root = tmp / "fmu"
                for path in sorted(root.rglob("*")):
                    if path.is_file():
                        z.write(path, path.relative_to(root).as_posix())
            os.replace(partial, out)
        except OSError as exc:
            partial.unlink(missing_ok=True)
            raise ExportError(f"cannot write {str(out)!r}: {exc}") from None
    return out

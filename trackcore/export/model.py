"""From a registry model and a parameter set to a native FMU: :func:`export_model`.

This module is the one place where the export builds a model and its state space
(:func:`reduced_state_space`), and where the provenance is assembled
(:func:`provenance`), so that the command line and ``build_fmus.py`` stay thin.
"""
from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

from .. import registry
from ..parameters import TrackParameters
from ..fmi.variables import model_variables, wheel_on_track_variables
from ..linalg import single_blas_thread
from .fmu import DEFAULT_INPUT_LIMIT, ExportError, check_target, export_fmu, trackcore_version
from .wheel import WHEEL_EXPERIMENT, irregularity_table, wheel_data, wheel_stepper, wheel_values

__all__ = ["reduced_state_space", "provenance", "parameter_values", "export_model", "export_model_versions",
           "INTERFACES"]

#: What a native FMU holds: 'force_in' (the track, wheel forces in, rail displacements
#: and velocities out) or 'wheel_on_track' (wheel, Hertz contact, built-in irregularity
#: and track inside; vehicle force and extra irregularity in).
INTERFACES = ("force_in", "wheel_on_track")


def reduced_state_space(model: str, parameters: TrackParameters | None = None, options: Mapping | None = None, *,
                        f_max: float = 2000.0, tolerance: float = 0.01, progress=None):
    """The state space of registry ``model`` with ``parameters`` and ``options`` that the
    pythonfmu FMU of the model steps (:func:`trackcore.registry.state_space`: reduced by
    the model's own strategy for the band up to ``f_max`` [Hz] to relative receptance
    ``tolerance``, read from the disk cache where the model's reductions are cached;
    small models exact).  ``progress(dict)`` receives the reduction's reports."""
    return registry.state_space(model, parameters or TrackParameters(), f_max=f_max, tolerance=tolerance,
                                progress=progress, **dict(options or {}))


def _plain(value):
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "item") and callable(value.item):
        try:
            return value.item()
        except (TypeError, ValueError):
            pass
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return repr(value)


def provenance(model: str, parameters: TrackParameters, options: Mapping, state_space, *, f_max: float,
               tolerance: float) -> dict:
    """JSON-compatible provenance of an exported model: model name and title, every
    TrackParameters field and every option (defaults included), the reduction (band,
    tolerance, error estimate, method, full size), the trackcore version."""
    spec = registry.get_model(model)
    info = dict(state_space.info)
    reduced = not str(info.get("method", "direct")).startswith("direct")
    return {
        "model": model,
        "title": spec.title,
        "parameters": _plain(parameters),
        "options": _plain(registry.parse_options(model, dict(options or {}))),
        "reduction": {
            "reduced": bool(reduced),
            "method": info.get("method"),
            "n_dofs_full": info.get("n_dofs_full"),
            "n_states": state_space.n_states,
            "f_min": info.get("f_min", 10.0) if reduced else None,
            "f_max": float(f_max),
            "tolerance": float(tolerance),
            "max_error_estimate": info.get("max_error_estimate"),
            "max_pole_real_part": info.get("max_pole_real_part"),
        },
        "signals": {"inputs": list(state_space.input_names), "outputs": list(state_space.output_names)},
        "trackcore_version": trackcore_version(),
    }


def parameter_values(variables: Sequence, parameters: TrackParameters, options: Mapping, *, f_max: float,
                     tolerance: float) -> dict[str, Any]:
    """Exported value of every parameter variable: TrackParameters fields (the viscous
    damping of a layer left None resolved to the layer's value), model options,
    ``reduction_f_max`` [Hz] and ``reduction_tolerance``."""
    resolved = parameters.resolved()
    values: dict[str, Any] = {}
    for v in variables:
        name = v["name"] if isinstance(v, Mapping) else v.name
        causality = v["causality"] if isinstance(v, Mapping) else v.causality
        if causality != "parameter":
            continue
        if name in resolved:
            values[name] = resolved[name]
        elif name in options:
            values[name] = options[name]
        elif name == "reduction_f_max":
            values[name] = float(f_max)
        elif name == "reduction_tolerance":
            values[name] = float(tolerance)
    return values


def export_model(model: str, parameters: TrackParameters | None = None, options: Mapping | None = None, *, out,
                 fmi_version: int = 2, platforms=("linux64",), f_max: float | None = None,
                 tolerance: float | None = None, interface: str = "force_in", wheel: Mapping | None = None,
                 variables: Sequence | None = None, units: Mapping | None = None, model_identifier: str | None = None,
                 description: str | None = None, default_experiment: Mapping | None = None,
                 input_limit: float = DEFAULT_INPUT_LIMIT, compiler: str = "auto",
                 progress=None) -> tuple[Path, dict]:
    """Build registry ``model`` with ``parameters`` / ``options``, reduce it (band up to
    ``f_max`` [Hz], relative ``tolerance``) and export its native FMU to ``out``.
    Returns (path, timings [s]: ``state_space_s`` model build + reduction,
    ``export_s`` modal form + code + compile + zip).  ``f_max`` / ``tolerance`` default
    to 2000 Hz / 0.01 (force-in) or the wheel-on-track FMU's reduction defaults.

    ``interface``: 'force_in' (default) or 'wheel_on_track': the wheel, its Hertz
    contact and the built-in irregularity inside, as the pythonfmu wheel-on-track FMU of
    the model (same variables); ``wheel`` gives its parameters by FMU name (speed,
    time_step, wheel_mass, static_wheel_load, irregularity_kind, irregularity_length,
    ...; the others keep their start values), all fixed at export (a wheelset on
    the two-rail models); ``progress(str)`` then hears about the track's reduction.

    The model, options, output path, platforms and compiler are checked before the
    model is built (:func:`~trackcore.export.fmu.check_target`); parameters are checked
    by the model build.  variables: the FMU variable records (default: the model's
    :func:`trackcore.fmi.variables.model_variables`, as its pythonfmu FMU).
    ``progress(dict)``: the reduction's reports.  Other arguments: see
    :func:`~trackcore.export.fmu.export_fmu`."""
    paths, timings = export_model_versions(
        model, parameters, options, outs={fmi_version: out}, platforms=platforms, f_max=f_max, tolerance=tolerance,
        variables=variables, units=units, model_identifier=model_identifier, description=description,
        default_experiment=default_experiment, input_limit=input_limit, compiler=compiler, progress=progress,
        interface=interface, wheel=wheel)
    return paths[fmi_version], timings


def export_model_versions(model: str, parameters: TrackParameters | None = None, options: Mapping | None = None, *,
                          outs: Mapping[int, Any], platforms=("linux64",), f_max: float | None = None,
                          tolerance: float | None = None, variables: Sequence | None = None,
                          units: Mapping | None = None, model_identifier: str | None = None,
                          description: str | None = None, default_experiment: Mapping | None = None,
                          input_limit: float = DEFAULT_INPUT_LIMIT, compiler: str = "auto", progress=None,
                          interface: str = "force_in", wheel: Mapping | None = None) -> tuple[dict[int, Path], dict]:
    """:func:`export_model` for several FMI versions from one model build and reduction:
    ``outs`` maps FMI version (2, 3) -> output path.  Returns ({version: path}, timings
    [s]: ``state_space_s``, ``export_s`` of all versions together)."""
    parameters = parameters or TrackParameters()
    options = registry.parse_options(model, dict(options or {}))
    spec = registry.get_model(model)
    if not spec.is_system:
        raise ExportError(f"model {model!r} is analytical (a closed-form receptance, no state space): export one "
                          "of the system models")
    if not outs:
        raise ExportError("no output given")
    if interface not in INTERFACES:
        raise ExportError(f"interface must be one of {', '.join(INTERFACES)}, got {interface!r}")
    if interface == "wheel_on_track":
        return _export_wheel_on_track(model, parameters, options, outs=outs, platforms=platforms, f_max=f_max,
                                      tolerance=tolerance, variables=variables, units=units,
                                      model_identifier=model_identifier, description=description,
                                      default_experiment=default_experiment, compiler=compiler, progress=progress,
                                      wheel=wheel)
    if wheel is not None:
        raise ExportError("wheel parameters are for interface='wheel_on_track'")
    f_max = 2000.0 if f_max is None else f_max
    tolerance = 0.01 if tolerance is None else tolerance
    identifier = model_identifier or f"trackcore_{model}"
    for version, out in outs.items():
        check_target(out, fmi_version=version, platforms=platforms, model_identifier=identifier,
                     input_limit=input_limit, compiler=compiler)
    t0 = time.perf_counter()
    ss = reduced_state_space(model, parameters, options, f_max=f_max, tolerance=tolerance, progress=progress)
    t1 = time.perf_counter()
    variables = list(model_variables(model) if variables is None else variables)
    facts = provenance(model, parameters, options, ss, f_max=f_max, tolerance=tolerance)
    values = parameter_values(variables, parameters, options, f_max=f_max, tolerance=tolerance)
    paths = {version: export_fmu(
        ss, variables, model_identifier=identifier, description=description if description is not None else spec.title,
        provenance=facts, out=out, fmi_version=version, platforms=platforms, default_experiment=default_experiment,
        parameter_values=values, units=units, input_limit=input_limit, compiler=compiler)
        for version, out in outs.items()}
    return paths, {"state_space_s": t1 - t0, "export_s": time.perf_counter() - t1}


def _export_wheel_on_track(model, parameters, options, *, outs, platforms, f_max, tolerance, variables, units,
                           model_identifier, description, default_experiment, compiler, progress, wheel):
    """:func:`export_model_versions` for interface='wheel_on_track'."""
    spec = registry.get_model(model)
    variables = list(wheel_on_track_variables(spec) if variables is None else variables)
    starts = {v.name: v.start for v in variables}
    if spec.reduction is not None:
        f_max = starts["reduction_f_max"] if f_max is None else f_max
        tolerance = starts["reduction_tolerance"] if tolerance is None else tolerance
        band = dict(f_max=float(f_max), tolerance=float(tolerance))
    else:
        if f_max is not None or tolerance is not None:
            raise ExportError(f"model {model!r} is exact (no reduction): f_max and tolerance do not apply")
        band = {}
    identifier = model_identifier or f"trackcore_wheel_on_{model}"
    for version, out in outs.items():
        check_target(out, fmi_version=version, platforms=platforms, model_identifier=identifier, compiler=compiler)
    values = wheel_values(model, wheel)
    t0 = time.perf_counter()
    stepper, track, irregularities = single_blas_thread(wheel_stepper)(model, parameters, options, values,
                                                                       progress=progress, **band)
    t1 = time.perf_counter()
    tables = {}
    for irregularity in irregularities:           # one table per distinct irregularity
        if id(irregularity) not in tables:
            tables[id(irregularity)] = irregularity_table(irregularity)
    data = wheel_data(stepper, track, [tables[id(r)] for r in irregularities])
    irregularity = next((r for r in irregularities if r is not None), None)
    facts = provenance(model, parameters, options, track.state_space, f_max=track.f_max, tolerance=track.tolerance)
    if not band:
        facts["reduction"].update(f_max=None, tolerance=None)
    facts["wheel_on_track"] = {
        "parameters": dict(values),
        "irregularity": None if irregularity is None else _plain(irregularity.describe()),
        "hertz_constant": data.hertz_constant, "static_compression": data.static_compression,
        "internal_step": data.max_step,
    }
    track_values = parameter_values(variables, parameters, options, f_max=track.f_max, tolerance=track.tolerance)
    track_values = {k: v for k, v in track_values.items() if k not in values}
    experiment = WHEEL_EXPERIMENT if default_experiment is None else default_experiment
    text = description if description is not None else f"Wheel, Hertz contact and irregularity on {spec.title}."
    paths = {version: export_fmu(
        None, variables, model_identifier=identifier, description=text, provenance=facts, out=out,
        fmi_version=version, platforms=platforms, default_experiment=experiment,
        parameter_values={**track_values, **values}, units=units, compiler=compiler, wheel=data)
        for version, out in outs.items()}
    return paths, {"state_space_s": t1 - t0, "export_s": time.perf_counter() - t1}

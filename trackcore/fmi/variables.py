"""The FMI variables of a track model's FMU, declared once from the registry: names,
causality, variability, units, bounds, start values, and the model-description parts
pythonfmu does not write (``UnitDefinitions``, ``ModelStructure``).  Plain data and
ElementTree, no FMU library: the pythonfmu slaves (:mod:`trackcore.fmi.slave`) and the
exported C FMUs use the same list.

    variables = model_variables("fe2d")      # value reference = index in the list
    unit_definitions(variables), model_structure(variables)   # XML elements

Order (so value references are stable): the model's inputs (wheel forces [N], positive
pressing the rail down), outputs (rail displacements [m], positive down, then rail
velocities [m/s], under each load), the track parameters (fixed; units, min/max from the
parameter validation, Table 1 start values), the model options (fixed), for a reduced
model ``reduction_f_max`` [Hz] and ``reduction_tolerance``, and the calculated parameter
``n_states``.
"""
from __future__ import annotations

from dataclasses import dataclass
from xml.etree.ElementTree import Element, SubElement

from ..parameters import (PARAMETERS, REDUCTION_F_MAX_RANGE, REDUCTION_TOLERANCE_RANGE, WHEEL_FORCE_LIMIT,
                          TrackParameters)
from ..registry import ModelSpec, get_model

__all__ = ["Variable", "UNITS", "REDUCTION_DEFAULTS", "model_variables", "output_names", "unit_definitions",
           "model_structure", "default_parameter_value"]

#: Units used by the FMUs: name -> exponents of the SI base units (kg, m, s).
UNITS: dict[str, dict[str, int]] = {
    "N": dict(kg=1, m=1, s=-2),
    "m": dict(m=1),
    "m/s": dict(m=1, s=-1),
    "kg": dict(kg=1),
    "kg/m^3": dict(kg=1, m=-3),
    "Pa": dict(kg=1, m=-1, s=-2),
    "m^2": dict(m=2),
    "m^4": dict(m=4),
    "N/m": dict(kg=1, s=-2),
    "N.s/m": dict(kg=1, s=-1),
    "N.s/m^2": dict(kg=1, m=-1, s=-1),
    "Hz": dict(s=-1),
    "s": dict(s=1),
}

#: Start values of the reduction parameters of a reduced model's FMU: band [Hz], tolerance [-].
REDUCTION_DEFAULTS = {"reduction_f_max": 2000.0, "reduction_tolerance": 0.01}


@dataclass(frozen=True)
class Variable:
    """One FMI scalar variable.  type: 'Real', 'Integer', 'Boolean' or 'String';
    causality: 'input', 'output', 'parameter' or 'calculatedParameter'; variability:
    'continuous' or 'fixed'; initial: 'exact', 'calculated' or None; start: the start
    value (None where FMI forbids one); unit: a :data:`UNITS` name or None; min, max:
    bounds [unit] or None."""

    name: str
    type: str
    causality: str
    variability: str
    initial: str | None
    start: object
    description: str
    unit: str | None = None
    min: float | None = None
    max: float | None = None


def _unit(text: str | None) -> str | None:
    """A parameter unit as an FMI unit name ('N s/m^2' -> 'N.s/m^2'); None if dimensionless."""
    if text in ("1", "", None):
        return None
    u = text.strip().replace(" ", ".")
    return u if u in UNITS else None


def _signal(name: str) -> tuple[str, str]:
    """(unit, description) of a model input/output from its name."""
    side = ""
    for suffix in ("_left", "_right"):
        if name.endswith(suffix):
            side = f" ({suffix[1:]} rail)"
    if name.startswith("wheel_force"):
        return "N", f"wheel-rail contact force on the rail at the load point{side} [N], positive pressing the rail down"
    if name.startswith("rail_displacement"):
        return "m", f"vertical rail displacement at the load point{side} [m], positive down"
    if name.startswith("rail_velocity"):
        return "m/s", f"vertical rail velocity at the load point{side} [m/s], positive down"
    return None, name.replace("_", " ")


def default_parameter_value(name: str) -> float:
    """Start value of a track parameter: its default, with the damping defaults resolved."""
    return float(TrackParameters().resolved()[name])


def output_names(spec: ModelSpec) -> tuple[str, ...]:
    """The FMU outputs of a model: its displacement outputs, then their velocity twins."""
    return tuple(spec.outputs) + tuple(o.replace("displacement", "velocity") for o in spec.outputs)


def _type_of(value) -> str:
    return {bool: "Boolean", int: "Integer", float: "Real", str: "String"}[type(value)]


def _parameter(name, value, description, unit=None, lo=None, hi=None) -> Variable:
    return Variable(name, _type_of(value), "parameter", "fixed", "exact", value, description, unit, lo, hi)


def model_variables(model: str | ModelSpec) -> list[Variable]:
    """The FMU variables of system model ``model`` (a registry name or spec), in value
    reference order (see the module docstring)."""
    spec = model if isinstance(model, ModelSpec) else get_model(model)
    out = []
    for name in spec.inputs:
        unit, text = _signal(name)
        out.append(Variable(name, "Real", "input", "continuous", None, 0.0,
                            text + f"; |force| <= {WHEEL_FORCE_LIMIT:g} N (a larger force is refused like NaN)",
                            unit, -WHEEL_FORCE_LIMIT, WHEEL_FORCE_LIMIT))
    for name in output_names(spec):
        unit, text = _signal(name)
        out.append(Variable(name, "Real", "output", "continuous", "calculated", None, text, unit))
    for name in spec.parameters:
        meta = PARAMETERS[name]
        lo, hi = meta.bounds
        out.append(_parameter(name, default_parameter_value(name), f"{meta.description} [{meta.unit}]",
                              _unit(meta.unit), lo, hi))
    for name, option in spec.options.items():
        numeric = isinstance(option.default, (int, float)) and not isinstance(option.default, bool)
        out.append(_parameter(name, option.default, option.description,
                              option.unit if isinstance(option.default, float) else None,
                              option.lower if numeric else None, option.upper if numeric else None))
    if spec.reduction is not None:
        out.append(_parameter("reduction_f_max", REDUCTION_DEFAULTS["reduction_f_max"],
                              "upper frequency of the band the reduced model must reproduce [Hz]", "Hz",
                              *REDUCTION_F_MAX_RANGE))
        out.append(_parameter("reduction_tolerance", REDUCTION_DEFAULTS["reduction_tolerance"],
                              "relative receptance error allowed in that band [1]", None, *REDUCTION_TOLERANCE_RANGE))
    out.append(Variable("n_states", "Integer", "calculatedParameter", "fixed", "calculated", None,
                        "number of states of the (reduced) state-space model, set at initialisation", min=0))
    return out


def unit_definitions(variables) -> Element:
    """``UnitDefinitions`` of the units the variables use (SI base-unit exponents)."""
    units = Element("UnitDefinitions")
    for name in sorted({v.unit for v in variables if v.unit}):
        unit = SubElement(units, "Unit", name=name)
        SubElement(unit, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
    return units


def model_structure(variables) -> Element:
    """FMI 2.0 ``ModelStructure``: every output with no direct feedthrough
    (``dependencies=""``: a force does not move the rail instantly, D = 0) and the
    ``InitialUnknowns`` (outputs: the model starts at rest; calculated parameters:
    depend on all parameters).  Indices are 1-based positions in ``variables``."""
    structure = Element("ModelStructure")
    index = {v.name: i + 1 for i, v in enumerate(variables)}
    outputs = [v for v in variables if v.causality == "output"]
    if outputs:
        node = SubElement(structure, "Outputs")
        for v in outputs:
            SubElement(node, "Unknown", index=str(index[v.name]), dependencies="")
    initial = [v for v in variables if (v.causality == "output" and v.initial in ("calculated", "approx"))
               or v.causality == "calculatedParameter"]
    if initial:
        node = SubElement(structure, "InitialUnknowns")
        for v in initial:
            attrib = dict(index=str(index[v.name]))
            if v.causality == "output":
                attrib["dependencies"] = ""
            SubElement(node, "Unknown", attrib)
    return structure

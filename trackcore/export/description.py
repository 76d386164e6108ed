"""Model descriptions (FMI 2.0 and FMI 3.0) and the FMI 3 build description of the
native FMUs.

Variables are :class:`trackcore.fmi.variables.Variable` records (the declarations the
pythonfmu FMUs use), or mappings with the same keys (missing ones count as None).  The value reference of a
variable is its index in the list.  FMI 3 needs an independent variable: ``time`` is
appended after the list (value reference = len(list)).
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping, Sequence
from xml.etree.ElementTree import Element, SubElement, tostring

from ..fmi.variables import Variable

__all__ = ["as_variables", "model_description", "build_description", "LOG_CATEGORIES",
           "format_start"]

#: The log categories of the native FMUs (trackcore_core.c uses the same names).
LOG_CATEGORIES = (
    ("logStatusError", "errors: refused calls, with the reason"),
    ("logStatusDiscard", "discarded steps: non-finite or out-of-bound input, bad step size"),
    ("logStatusWarning", "warnings"),
    ("logAll", "information: instantiation"),
)

_TYPES = ("Real", "Integer", "Boolean", "String")
_CAUSALITIES = ("input", "output", "parameter", "calculatedParameter")


def _field(record, key):
    if isinstance(record, Mapping):
        return record.get(key)
    return getattr(record, key, None)


def as_variables(records: Sequence) -> list[Variable]:
    """The records as :class:`Variable` objects, checked: unique names, known types and
    causalities, Real-only units, continuous variability only for Real inputs/outputs."""
    out: list[Variable] = []
    seen = set()
    for k, r in enumerate(records):
        v = r if isinstance(r, Variable) else Variable(**{f.name: _field(r, f.name)
                                                            for f in dataclasses.fields(Variable)})
        if not isinstance(v.name, str) or not v.name:
            raise ValueError(f"variable {k} has no name")
        if v.name in seen:
            raise ValueError(f"variable name {v.name!r} appears twice")
        seen.add(v.name)
        if v.type not in _TYPES:
            raise ValueError(f"variable {v.name!r}: type {v.type!r} is not one of {', '.join(_TYPES)}")
        if v.causality not in _CAUSALITIES:
            raise ValueError(f"variable {v.name!r}: causality {v.causality!r} is not one of {', '.join(_CAUSALITIES)}")
        if v.causality in ("input", "output") and v.type != "Real":
            raise ValueError(f"variable {v.name!r}: inputs and outputs of a track FMU are Real")
        if v.unit is not None and v.type != "Real":
            raise ValueError(f"variable {v.name!r}: only Real variables have a unit")
        out.append(v)
    if "time" in seen:
        raise ValueError("a variable may not be called 'time' (the FMI 3 independent variable)")
    return out


def format_start(type_: str, value) -> str:
    """Start value as the model description writes it."""
    if type_ == "Real":
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"start value {value!r} is not finite")
        return repr(value)
    if type_ == "Integer":
        return str(int(value))
    if type_ == "Boolean":
        return "true" if value else "false"
    return str(value)


def _float(value) -> str:
    return repr(float(value))


def _bounds(node: Element, v: Variable, type_: str) -> None:
    for key in ("min", "max"):
        value = getattr(v, key)
        if value is not None and type_ in ("Real", "Integer"):
            node.set(key, _float(value) if type_ == "Real" else str(int(value)))


def model_description(variables: list[Variable], starts: dict[str, Any], *, fmi_version: int, model_identifier: str,
                      model_name: str, description: str, token: str, units: Mapping[str, Mapping[str, int]],
                      default_experiment: Mapping[str, float], provenance_json: str, source_files: Sequence[str],
                      generation_tool: str, author: str = "", version: str = "", license: str = "",
                      copyright: str = "") -> bytes:
    """modelDescription.xml (UTF-8 bytes).  ``starts``: start value of every variable
    that has one (parameters: the exported values; inputs: their start)."""
    root = Element("fmiModelDescription")
    root.set("fmiVersion", "2.0" if fmi_version == 2 else "3.0")
    root.set("modelName", model_name)
    root.set("guid" if fmi_version == 2 else "instantiationToken", token)
    root.set("description", description)
    for key, value in (("author", author), ("version", version), ("copyright", copyright), ("license", license)):
        if value:
            root.set(key, value)
    root.set("generationTool", generation_tool)
    root.set("variableNamingConvention", "structured")
    if fmi_version == 2:
        root.set("numberOfEventIndicators", "0")

    cs = SubElement(root, "CoSimulation")
    cs.set("modelIdentifier", model_identifier)
    common = dict(needsExecutionTool="false", canBeInstantiatedOnlyOncePerProcess="false",
                  canHandleVariableCommunicationStepSize="true")
    if fmi_version == 2:
        common.update(canInterpolateInputs="false", maxOutputDerivativeOrder="0", canRunAsynchronuously="false",
                      canNotUseMemoryManagementFunctions="false", canGetAndSetFMUstate="true",
                      canSerializeFMUstate="true", providesDirectionalDerivative="false")
    else:
        common.update(canGetAndSetFMUState="true", canSerializeFMUState="true", providesDirectionalDerivatives="false",
                      providesAdjointDerivatives="false", providesPerElementDependencies="false",
                      maxOutputDerivativeOrder="0", providesIntermediateUpdate="false",
                      mightReturnEarlyFromDoStep="false", canReturnEarlyAfterIntermediateUpdate="false",
                      hasEventMode="false", providesEvaluateDiscreteStates="false")
    for key, value in common.items():
        cs.set(key, value)
    if fmi_version == 2:
        files = SubElement(cs, "SourceFiles")
        for name in source_files:
            SubElement(files, "File", name=name)

    time_unit = "s" if "s" in units else None
    used = sorted({v.unit for v in variables if v.unit} | ({time_unit} if fmi_version == 3 and time_unit else set()))
    missing = [u for u in used if u not in units]
    if missing:
        raise ValueError(f"no unit definition (SI base-unit exponents) for {', '.join(missing)}")
    if used:
        unit_defs = SubElement(root, "UnitDefinitions")
        for name in used:
            unit = SubElement(unit_defs, "Unit", name=name)
            SubElement(unit, "BaseUnit", {k: str(int(e)) for k, e in units[name].items()})

    categories = SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES:
        SubElement(categories, "Category", name=name, description=text)

    experiment = SubElement(root, "DefaultExperiment")
    for key, attr in (("start_time", "startTime"), ("stop_time", "stopTime"), ("step_size", "stepSize"),
                      ("tolerance", "tolerance")):
        if default_experiment.get(key) is not None:
            experiment.set(attr, _float(default_experiment[key]))

    if fmi_version == 2:
        tool = SubElement(SubElement(root, "VendorAnnotations"), "Tool", name="trackcore")
        SubElement(tool, "Provenance", format="application/json").text = provenance_json

    model_variables = SubElement(root, "ModelVariables")
    for vr, v in enumerate(variables):
        initial = None if v.causality == "input" else v.initial
        if fmi_version == 2:
            node = SubElement(model_variables, "ScalarVariable", name=v.name, valueReference=str(vr))
            if v.description:
                node.set("description", v.description)
            node.set("causality", v.causality)
            node.set("variability", v.variability)
            if initial:
                node.set("initial", initial)
            typed = SubElement(node, v.type)
            if v.name in starts:
                typed.set("start", format_start(v.type, starts[v.name]))
            if v.unit:
                typed.set("unit", v.unit)
            _bounds(typed, v, v.type)
        else:
            tag = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}[v.type]
            node = SubElement(model_variables, tag, name=v.name, valueReference=str(vr))
            if v.description:
                node.set("description", v.description)
            node.set("causality", v.causality)
            node.set("variability", v.variability)
            if initial:
                node.set("initial", initial)
            if v.name in starts:
                if v.type == "String":
                    SubElement(node, "Start", value=format_start(v.type, starts[v.name]))
                else:
                    node.set("start", format_start(v.type, starts[v.name]))
            if v.unit:
                node.set("unit", v.unit)
            _bounds(node, v, v.type)
    if fmi_version == 3:
        node = SubElement(model_variables, "Float64", name="time", valueReference=str(len(variables)),
                          description="simulation time [s]", causality="independent", variability="continuous")
        if time_unit:
            node.set("unit", time_unit)

    structure = SubElement(root, "ModelStructure")
    outputs = [vr for vr, v in enumerate(variables) if v.causality == "output"]
    initial_unknowns = [vr for vr, v in enumerate(variables)
                        if (v.causality == "output" and v.initial in ("calculated", "approx"))
                        or v.causality == "calculatedParameter"]
    if fmi_version == 2:
        if outputs:
            node = SubElement(structure, "Outputs")
            for vr in outputs:  # no direct feedthrough (D = 0): no output depends on an input
                SubElement(node, "Unknown", index=str(vr + 1), dependencies="")
        if initial_unknowns:
            node = SubElement(structure, "InitialUnknowns")
            for vr in initial_unknowns:
                attrib = {"index": str(vr + 1)}
                if variables[vr].causality == "output":
                    attrib["dependencies"] = ""  # the model starts at rest
                SubElement(node, "Unknown", attrib)
    else:
        for vr in outputs:
            SubElement(structure, "Output", valueReference=str(vr), dependencies="")
        for vr in initial_unknowns:
            attrib = {"valueReference": str(vr)}
            if variables[vr].causality == "output":
                attrib["dependencies"] = ""
            SubElement(structure, "InitialUnknown", attrib)
        annotation = SubElement(SubElement(root, "Annotations"), "Annotation", type="org.trackcore.provenance")
        annotation.text = provenance_json
    _indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root, encoding="utf-8") + b"\n"


def build_description(model_identifier: str, source_files: Sequence[str]) -> bytes:
    """sources/buildDescription.xml of an FMI 3 FMU (all sources in sources/, C99)."""
    root = Element("fmiBuildDescription", fmiVersion="3.0")
    config = SubElement(root, "BuildConfiguration", modelIdentifier=model_identifier,
                        description="shared library: compile every source file with -std=c99 "
                                    "-ffp-contract=off and link libm")
    files = SubElement(config, "SourceFileSet", language="C99", compilerOptions="-ffp-contract=off")
    for name in source_files:
        SubElement(files, "SourceFile", name=name)
    SubElement(config, "Library", name="m", external="true", description="the C maths library (exp, expm1, cos, sin)")
    _indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root, encoding="utf-8") + b"\n"


def _indent(node: Element, level: int = 0) -> None:
    pad = "\n" + "  " * level
    children = list(node)
    if children:
        if not (node.text or "").strip():
            node.text = pad + "  "
        for child in children:
            _indent(child, level + 1)
            if not (child.tail or "").strip():
                child.tail = pad + "  "
        children[-1].tail = pad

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

A wheel-on-track FMU (:func:`wheel_on_track_variables`) has the inputs ``vehicle_force``
[N] and ``irregularity`` [m], the outputs :data:`WHEEL_OUTPUTS` (per contact), the
interaction parameters (speed, internal step, the built-in irregularity, wheel and
contact) and then the track's parameters as above.
"""
from __future__ import annotations

from dataclasses import dataclass
from xml.etree.ElementTree import Element, SubElement

from ..parameters import (PARAMETERS, REDUCTION_F_MAX_RANGE, REDUCTION_TOLERANCE_RANGE, WHEEL_FORCE_LIMIT,
                          TrackParameters)
from ..registry import ModelSpec, get_model

__all__ = ["Variable", "UNITS", "REDUCTION_DEFAULTS", "model_variables", "output_names", "unit_definitions",
           "model_structure", "default_parameter_value", "wheel_on_track_variables", "wheel_output_names",
           "contact_suffixes", "IRREGULARITY_INPUT_LIMIT", "IRREGULARITY_PARAMETERS", "WHEEL_OUTPUTS",
           "WHEEL_DEFAULTS", "WHEEL_IRREGULARITY_KINDS", "IRREGULARITY_INPUTS", "IRREGULARITY_SIDES",
           "COMPUTED_WHEN_ZERO"]

#: Units used by the FMUs: name -> exponents of the SI base units (kg, m, s).
UNITS: dict[str, dict[str, int]] = {
    "N": dict(kg=1, m=1, s=-2),
    "m": dict(m=1),
    "m/s": dict(m=1, s=-1),
    "kg": dict(kg=1),
    "kg.m^2": dict(kg=1, m=2),
    "rad": dict(rad=1),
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


# ---------------------------------------------------------------------- wheel on track
#: Bound [m] of the extra irregularity input of a wheel-on-track FMU: 20 mm, far beyond
#: any wheel flat (0.68 mm for 50 mm), dipped joint or corrugation (<= 10 mm accepted by
#: the library); a larger value is refused like NaN.
IRREGULARITY_INPUT_LIMIT = 0.02

#: Outputs of a wheel-on-track FMU, per contact: name -> (unit, description).
WHEEL_OUTPUTS = {
    "contact_force": ("N", "wheel-rail contact force (Hertz), >= 0, pressing wheel and rail together"),
    "contact_force_max": ("N", "largest contact force over the last communication step (at the internal steps)"),
    "contact_force_min": ("N", "smallest contact force over the last communication step (0: contact lost)"),
    "wheel_displacement": ("m", "vertical wheel displacement at the contact, positive down"),
    "wheel_velocity": ("m/s", "vertical wheel velocity, positive down"),
    "rail_displacement": ("m", "vertical rail displacement at the contact, positive down"),
    "rail_velocity": ("m/s", "vertical rail velocity at the contact, positive down"),
}

#: The built-in irregularity's parameters: FMU name -> (library name, start, unit, min, max).
#: ``irregularity_kind`` chooses the kind; each kind reads the values of its library
#: parameters (:data:`trackcore.interaction.irregularity.KINDS`), the others are ignored.
IRREGULARITY_PARAMETERS = {
    "irregularity_length": ("length", 0.05, "m", 0.0, 4.0),
    "irregularity_depth": ("depth", 5e-4, "m", 0.0, 0.02),
    "irregularity_angle": ("angle", 0.01, None, 0.0, 0.1),
    "irregularity_wavelength": ("wavelength", 0.05, "m", 1e-3, 100.0),
    "irregularity_amplitude": ("amplitude", 1e-5, "m", 0.0, 0.01),
    "irregularity_position": ("position", 0.05, "m", 0.0, 1e4),
    "irregularity_start": ("start", 0.0, "m", 0.0, 1e4),
}
#: Built-in irregularity kinds of a wheel-on-track FMU ('none': only the input).
WHEEL_IRREGULARITY_KINDS = ("none", "flat", "rounded_flat", "joint", "sine")
#: Values of ``irregularity_input``: 'default' is the kind's own default (flats:
#: 'trajectory', joint: 'profile').
IRREGULARITY_INPUTS = ("default", "trajectory", "profile")

#: Values of ``irregularity_side`` (wheelsets): the wheels the built-in irregularity is on.
IRREGULARITY_SIDES = ("both", "left", "right")

#: Start values of a wheel-on-track FMU's interaction parameters.
WHEEL_DEFAULTS = {"speed": 100 / 3.6, "time_step": 1.0e-5, "reduction_f_max": 5000.0, "reduction_tolerance": 0.01}
#: Vehicle and contact parameters whose library default is "None" (computed): 0 stands for it.
COMPUTED_WHEN_ZERO = {
    "hertz_constant": "0: computed by Hertz theory from the wheel and rail-head radii and the elastic constants",
    "wheel_transverse_radius": "0: a conical tread (infinite transverse radius)",
    "wheelset_roll_inertia": "0: 2 m_w (g/2)^2, for which the two wheels move independently",
}


def contact_suffixes(spec: ModelSpec) -> tuple[str, ...]:
    """'' for a model with one contact, ('_left', '_right') for a wheelset."""
    return tuple(name[len("wheel_force"):] for name in spec.inputs)


def wheel_output_names(spec: ModelSpec) -> tuple[str, ...]:
    """The outputs of a wheel-on-track FMU, each :data:`WHEEL_OUTPUTS` name per contact."""
    return tuple(name + side for name in WHEEL_OUTPUTS for side in contact_suffixes(spec))


def wheel_on_track_variables(model: str | ModelSpec) -> list[Variable]:
    """The variables of the wheel-on-track FMU of system model ``model``, in value
    reference order: inputs ``vehicle_force`` [N] and ``irregularity`` [m] per contact,
    the outputs (:func:`wheel_output_names`), ``speed``, ``time_step``, the built-in
    irregularity, the wheel and contact parameters (library names and bounds), the track
    parameters and options, the reduction band and tolerance, ``n_states``."""
    from ..interaction import contact as _contact
    from ..interaction import vehicle as _vehicle
    from ..interaction.solver import _MAX_SPEED

    spec = model if isinstance(model, ModelSpec) else get_model(model)
    sides = contact_suffixes(spec)
    where = {"": "", "_left": " (left rail)", "_right": " (right rail)"}
    out = []
    for side in sides:
        out.append(Variable("vehicle_force" + side, "Real", "input", "continuous", None, 1.0e5,
                            f"force of the vehicle (primary suspension) on the wheel{where[side]} [N], positive down; "
                            f"the static wheel load goes through it; held over the communication step; |force| <= "
                            f"{WHEEL_FORCE_LIMIT:g} N", "N", -WHEEL_FORCE_LIMIT, WHEEL_FORCE_LIMIT))
    for side in sides:
        out.append(Variable("irregularity" + side, "Real", "input", "continuous", None, 0.0,
                            f"extra irregularity{where[side]} [m], positive where material is added, added to the "
                            f"built-in one; the value set before doStep(t, h) is the value at t + h, reached linearly "
                            f"from the previous one; |value| <= {IRREGULARITY_INPUT_LIMIT:g} m", "m",
                            -IRREGULARITY_INPUT_LIMIT, IRREGULARITY_INPUT_LIMIT))
    for name, (unit, text) in WHEEL_OUTPUTS.items():
        for side in sides:
            out.append(Variable(name + side, "Real", "output", "continuous", "calculated", None,
                                f"{text}{where[side]} [{unit}]", unit))
    out.append(_parameter("speed", WHEEL_DEFAULTS["speed"], "vehicle speed [m/s] (the irregularity moves under the "
                          "wheel; the load stays at one point of the track)", "m/s", 0.0, _MAX_SPEED))
    out.append(_parameter("time_step", WHEEL_DEFAULTS["time_step"], "internal time step of the wheel-contact-track "
                          "integration [s], at most the Hertz period / 50 (each communication step is cut into "
                          "equal sub-steps of at most this)", "s", 0.0, 1e-3))
    out.append(_parameter("irregularity_kind", "flat", "built-in irregularity: " + ", ".join(WHEEL_IRREGULARITY_KINDS)))
    for name, (lib, start, unit, lo, hi) in IRREGULARITY_PARAMETERS.items():
        out.append(_parameter(name, start, f"irregularity {lib} (the library's '{lib}') [{unit or 'rad'}]",
                              unit or "rad", lo, hi))
    out.append(_parameter("irregularity_input", "default", "how a flat or joint enters the contact: "
                          + ", ".join(IRREGULARITY_INPUTS) + " (default: flats 'trajectory', joint 'profile')"))
    if len(sides) == 2:
        out.append(_parameter("irregularity_side", "both", "the wheel(s) carrying the built-in irregularity: "
                              + ", ".join(IRREGULARITY_SIDES)))
    vehicle_names = [n for n in _vehicle.BOUNDS if not n.startswith(("primary_", "sprung_"))]
    if len(sides) == 1:
        vehicle_names.remove("wheelset_roll_inertia")
    defaults = {**{f.name: f.default for f in _dataclass_fields(_vehicle.Vehicle)},
                **{f.name: f.default for f in _dataclass_fields(_contact.HertzContact)}}
    bounds = {**_vehicle.BOUNDS, **_contact.BOUNDS}
    for name in vehicle_names + list(_contact.BOUNDS):
        unit, lo, hi = bounds[name]
        start = defaults[name]
        text = f"{name.replace('_', ' ')} [{unit}]"
        if start is None:
            start, lo = 0.0, 0.0
            text += f"; {COMPUTED_WHEN_ZERO[name]}"
        out.append(_parameter(name, float(start), text, _unit(unit), lo, hi))      # N/m^1.5: not an FMI unit
    tail = model_variables(spec)
    out.extend(v for v in tail if v.causality in ("parameter", "calculatedParameter")
               and v.name not in ("reduction_f_max", "reduction_tolerance", "n_states"))
    if spec.reduction is not None:
        # a model with a cached reduction ships the force-in FMU's band (build_fmus.py)
        defaults = REDUCTION_DEFAULTS if spec.reduction.cached else WHEEL_DEFAULTS
        out.append(_parameter("reduction_f_max", defaults["reduction_f_max"],
                              "upper frequency of the band the reduced track must reproduce [Hz]", "Hz",
                              *REDUCTION_F_MAX_RANGE))
        out.append(_parameter("reduction_tolerance", defaults["reduction_tolerance"],
                              "relative receptance error allowed in that band [1]", None, *REDUCTION_TOLERANCE_RANGE))
    out.append(next(v for v in tail if v.name == "n_states"))
    return out


def _dataclass_fields(cls):
    from dataclasses import fields

    return fields(cls)

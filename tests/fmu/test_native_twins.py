"""The native FMU (compiled C, ``trackcore export``) of each model declares what the
pythonfmu FMU of that model declares.  Reference: the pythonfmu FMU's model description
(built by ``build_fmus.build``), compared field by field: every variable (name, value
reference, type, causality, variability, initial, description, unit, start, min, max),
the unit definitions, the default experiment, the outputs and their dependencies and
the initial unknowns.  The native FMU is exported with the default parameters, which are
the pythonfmu FMU's start values."""
from __future__ import annotations

import pytest
from fmpy import read_model_description

SMALL = ["TwoDofTrack", "FE2DTrack"]
LARGE = ["FE3DRigidSleeperTrack", "FE3DFlexibleSleeperTrack", "FE3DBallastTrack"]


def _number(text):
    """A start/min/max attribute as a number where it is one (pythonfmu writes '7850',
    the export '7850.0'); other values as they are."""
    if text is None:
        return None
    try:
        return float(text)
    except (TypeError, ValueError):
        return text


def _variables(md):
    return [dict(name=v.name, vr=v.valueReference, type=v.type, causality=v.causality, variability=v.variability,
                 initial=v.initial, description=v.description, unit=v.unit, start=_number(v.start),
                 min=_number(v.min), max=_number(v.max)) for v in md.modelVariables]


def _compare(python_path, native_path):
    py, nat = read_model_description(python_path), read_model_description(native_path)
    assert (py.fmiVersion, nat.fmiVersion) == ("2.0", "2.0")
    assert _variables(nat) == _variables(py)
    units = lambda md: [(u.name, u.baseUnit.kg, u.baseUnit.m, u.baseUnit.s) for u in md.unitDefinitions]  # noqa: E731
    assert units(nat) == units(py) and units(py)
    experiment = lambda md: tuple(_number(getattr(md.defaultExperiment, k))  # noqa: E731
                                  for k in ("startTime", "stopTime", "stepSize", "tolerance"))
    assert experiment(nat) == experiment(py)
    structure = lambda unknowns: [(u.variable.name, None if u.dependencies is None  # noqa: E731
                                   else [d.name for d in u.dependencies]) for u in unknowns]
    assert structure(nat.outputs) == structure(py.outputs) and structure(py.outputs)
    assert structure(nat.initialUnknowns) == structure(py.initialUnknowns)
    assert nat.coSimulation.modelIdentifier == py.coSimulation.modelIdentifier
    assert nat.coSimulation.canHandleVariableCommunicationStepSize


@pytest.mark.parametrize("name", SMALL)
def test_native_model_description_equals_the_pythonfmu_one(fmus, native_twins, name):
    _compare(fmus[name], native_twins.get(name))


@pytest.mark.slow
@pytest.mark.parametrize("name", LARGE)
def test_native_model_description_equals_the_pythonfmu_one_3d(fmus, native_twins, name):
    _compare(fmus[name], native_twins.get(name))


@pytest.mark.slow
def test_build_fmus_exports_checks_and_reports_the_native_twins(fmus, tmp_path):
    """``build_fmus.build_native`` (as ``python build_fmus.py`` runs it) writes the FMI 2
    and FMI 3 native FMUs of TwoDofTrack with the class name as model identifier; both
    pass fmpy validation and fmutool; the validation report judges the FMI 2 one by the
    pythonfmu FMU's criterion (reference: the closed-form full model and the analytical
    solution, as for the pythonfmu FMU) and lists the FMI 3 one as checked."""
    from pathlib import Path

    from fmu_helpers import load_build_fmus

    from trackcore.fmu_validation import BuiltFmu, check, report

    build_fmus = load_build_fmus()
    natives = build_fmus.build_native(tmp_path / "native", ["TwoDofTrack"])
    assert [(b.name, b.fmi_version, b.path.name) for b in natives] == [
        ("TwoDofTrack native FMI 2", 2, "TwoDofTrack.fmu"), ("TwoDofTrack native FMI 3", 3, "TwoDofTrack_fmi3.fmu")]
    for b in natives:
        check(b)
        assert b.validation == [] and b.fmutool_ok is True, (b.validation, b.fmutool)
        assert read_model_description(str(b.path)).coSimulation.modelIdentifier == "TwoDofTrack"
    python = BuiltFmu("TwoDofTrack", Path(fmus["TwoDofTrack"]), "two_dof", Path("fmus/two_dof_track.py"), 0.0)
    check(python)
    text = report([python] + natives, tmp_path / "report").read_text()
    assert "| TwoDofTrack | defaults | PASS |" in text
    assert "| TwoDofTrack native FMI 2 | defaults | PASS |" in text
    assert "| TwoDofTrack native FMI 3 | defaults | checked only" in text
    assert (tmp_path / "report" / "TwoDofTrack_native_FMI_2_receptance.png").is_file()

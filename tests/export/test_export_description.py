"""What a native FMU declares: fmpy validation and fmutool check with no message, the
same variables as the pythonfmu FMU of the model (references: the pythonfmu slave's
declarations), start values = the exported values, provenance, sources, and the
refusals of bad export input."""
from __future__ import annotations

import json
import subprocess
import zipfile

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from trackcore.parameters import WHEEL_FORCE_LIMIT
from export_helpers import fmutool_executable, model_variables, units

ALL = [(m, v) for m in ("two_dof", "fe2d", "synthetic") for v in (2, 3)]


@pytest.mark.parametrize("model,version", ALL)
def test_fmpy_validation_has_no_message(native_fmus, model, version):
    assert validate_fmu(str(native_fmus[model, version].path)) == []


@pytest.mark.parametrize("model,version", ALL)
def test_fmutool_check_passes(native_fmus, model, version):
    tool = fmutool_executable()
    if tool is None:
        pytest.skip("fmutool (fmu-manipulation-toolbox) is not installed")
    run = subprocess.run([tool, "-input", str(native_fmus[model, version].path), "-check"], capture_output=True,
                         text=True, timeout=120)
    text = run.stdout + run.stderr
    assert run.returncode == 0, text
    assert f"compliant with FMI-{version}.0" in text and "No semantic error" in text, text
    assert not [line for line in text.splitlines() if line.lstrip().startswith(("ERROR", "WARNING"))], text


@pytest.mark.parametrize("model,version", [(m, v) for m in ("two_dof", "fe2d") for v in (2, 3)])
def test_variables_are_those_of_the_pythonfmu_fmu(native_fmus, model, version):
    """Names, value references, causality, variability, initial, units, min/max and the
    order equal the pythonfmu slave's declarations; parameter start values equal the
    slave's defaults (the FMU was exported with default parameters); the input carries
    the pythonfmu FMU's physical bound as min/max; FMI 3 adds the independent variable 'time' last."""
    md = read_model_description(str(native_fmus[model, version].path))
    declared = model_variables(model)
    variables = md.modelVariables
    if version == 3:
        assert variables[-1].name == "time" and variables[-1].causality == "independent"
        assert variables[-1].valueReference == len(declared)
        variables = variables[:-1]
    assert [v.name for v in variables] == [d.name for d in declared]
    type3 = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
    for vr, (v, d) in enumerate(zip(variables, declared)):
        assert v.valueReference == vr
        assert v.type == (d.type if version == 2 else type3[d.type])
        assert (v.causality, v.variability) == (d.causality, d.variability), d.name
        if d.causality != "input":
            assert v.initial == d.initial, d.name
        assert v.unit == d.unit, d.name
        if d.causality == "input":
            assert float(v.start) == 0.0
        for key in ("min", "max"):
            expected = getattr(d, key)
            got = getattr(v, key)
            assert (got is None) == (expected is None), (d.name, key)
            if expected is not None:
                assert float(got) == float(expected), (d.name, key)
        if d.causality == "parameter":
            got = v.start
            if d.type == "Real":
                assert float(got) == d.start, d.name
            elif d.type == "Integer":
                assert int(got) == d.start, d.name
            else:
                assert got == d.start, d.name
    outputs = [u.variable.name for u in md.outputs]
    assert outputs == [d.name for d in declared if d.causality == "output"]
    assert all(u.dependencies == [] for u in md.outputs)  # no direct feedthrough


@pytest.mark.parametrize("version", [2, 3])
def test_exported_values_are_the_start_values_and_provenance(tmp_path, version):
    """A non-default parameter set: its values are the parameters' start values, and the
    provenance (model description description + annotation, resources JSON) names the
    model, every parameter and option, the reduction and the trackcore version."""
    from trackcore.export import export_model
    from trackcore.parameters import TrackParameters

    params = TrackParameters(railpad_stiffness=585e6, sleeper_mass=280.0)
    path, _ = export_model("two_dof", params, out=tmp_path / "t.fmu", fmi_version=version,
                           variables=model_variables("two_dof"), units=units(), model_identifier="Track2")
    md = read_model_description(str(path))
    start = {v.name: v.start for v in md.modelVariables}
    assert float(start["railpad_stiffness"]) == 585e6 and float(start["sleeper_mass"]) == 280.0
    assert float(start["ballast_damping"]) == params.ballast.damping
    assert "trackcore" in md.description and "two_dof" in md.description and "fixed at export" in md.description
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
        info = json.loads(z.read("resources/provenance.json"))
        xml = z.read("modelDescription.xml").decode()
    assert info["model"] == "two_dof" and info["parameters"]["railpad_stiffness"] == 585e6
    assert set(info["parameters"]) >= {"rail_density", "railpad_loss_factor", "ballast_stiffness"}
    assert info["reduction"]["reduced"] is False and info["reduction"]["n_states"] == 4
    assert info["export"]["fmi_version"] == f"{version}.0" and info["export"]["input_limit"] == WHEEL_FORCE_LIMIT
    assert info["trackcore_version"]
    assert ("org.trackcore.provenance" if version == 3 else '<Tool name="trackcore">') in xml
    expected_sources = {"sources/trackcore_core.c", "sources/trackcore_core.h", "sources/trackcore_model.c",
                        f"sources/trackcore_fmi{version}.c", "sources/LICENSE-FMI-headers.txt",
                        f"sources/fmi{version}Functions.h"}
    assert expected_sources <= set(names)
    assert ("sources/buildDescription.xml" in names) == (version == 3)
    assert f"binaries/{'linux64' if version == 2 else 'x86_64-linux'}/Track2.so" in names
    assert validate_fmu(str(path)) == []


def test_fe2d_provenance_names_the_reduction(native_fmus):
    with zipfile.ZipFile(native_fmus["fe2d", 2].path) as z:
        info = json.loads(z.read("resources/provenance.json"))
    red = info["reduction"]
    assert red["reduced"] is True and red["f_max"] == 2000.0 and red["tolerance"] == 0.01
    assert 0 < red["max_error_estimate"] < 0.01 and red["n_dofs_full"] > red["n_states"]
    assert info["options"] == {"n_sleepers": 67, "elements_per_span": 8, "load_position": "sleeper",
                               "ends": "free", "absorbing_length": info["options"]["absorbing_length"],
                               "absorbing_damping": info["options"]["absorbing_damping"],
                               "absorbing_exponent": info["options"]["absorbing_exponent"],
                               "rail_element": "p2"}
    md = read_model_description(str(native_fmus["fe2d", 2].path))
    assert "estimated error" in md.description and "2000 Hz" in md.description


def test_bad_export_input_is_refused_naming_the_culprit(exported_models, tmp_path):
    from trackcore.export import ExportError, export_fmu

    m = exported_models["two_dof"]
    common = dict(description="", provenance={}, units=units())

    def export(**kw):
        args = dict(common, model_identifier="T", out=tmp_path / "t.fmu", parameter_values=m.parameter_values)
        args.update(kw)
        return export_fmu(m.state_space, m.variables, **args)

    with pytest.raises(ExportError, match="C identifier"):
        export(model_identifier="2bad-name")
    with pytest.raises(ExportError, match="does not exist"):
        export(out=tmp_path / "missing" / "t.fmu")
    with pytest.raises(ExportError, match="must end in .fmu"):
        export(out=tmp_path / "t.zip")
    with pytest.raises(ExportError, match="unknown variables: no_such"):
        export(parameter_values={"no_such": 1.0})
    with pytest.raises(ExportError, match="rail_density.*outside"):
        export(parameter_values=dict(m.parameter_values, rail_density=-1.0))
    with pytest.raises(ExportError, match="unknown platform 'amiga'"):
        export(platforms=("amiga",))
    with pytest.raises(ExportError, match="fmi_version"):
        export(fmi_version=1)
    with pytest.raises(ExportError, match="do not match"):
        export_fmu(m.state_space, [v for v in m.variables if v.name != "rail_velocity"],
                   **dict(common, model_identifier="T", out=tmp_path / "t.fmu"))
    assert not list(tmp_path.iterdir())  # nothing written, not even partially

"""The FMUs' model descriptions and archives: fmpy validation, the fmu-manipulation-toolbox
check, variables (names, units, limits, causality), model structure, capabilities and
the bundled resources.  References: the FMI 2.0 standard (as checked by fmpy and
fmutool) and the library's own parameter table (trackcore.parameters)."""
from __future__ import annotations

import zipfile

import pytest
from fmu_helpers import assert_fmutool_check_passes, assert_parameter_as_in_library
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from trackcore import registry
from trackcore.parameters import PARAMETERS, TABLE1_PARAMETERS

NAMES = ["TwoDofTrack", "FE2DTrack"]


@pytest.mark.parametrize("name", NAMES)
def test_fmpy_validate_reports_nothing(fmus, name):
    """fmpy.validation.validate_fmu (schema, names, causality/variability/initial,
    start values, units, ModelStructure incl. InitialUnknowns): zero messages."""
    assert validate_fmu(fmus[name]) == []


@pytest.mark.parametrize("name", NAMES)
def test_fmutool_check_passes(fmus, name):
    """fmu-manipulation-toolbox: ``fmutool -input X.fmu -check`` finds no error or warning."""
    assert_fmutool_check_passes(fmus[name])


@pytest.mark.parametrize("name,model", [("TwoDofTrack", "two_dof"), ("FE2DTrack", "fe2d")])
def test_variables_units_limits_and_causality(fmus, name, model):
    """Input wheel_force [N]; outputs rail_displacement [m] and rail_velocity [m/s]
    (calculated, continuous); every exposed Table 1 parameter a fixed parameter with
    the library's unit, its Table 1 start value, min 0 (or the Poisson range); the
    model's registry options as fixed parameters of the right type."""
    md = read_model_description(fmus[name])
    v = {x.name: x for x in md.modelVariables}
    assert (v["wheel_force"].causality, v["wheel_force"].variability, v["wheel_force"].unit) == ("input", "continuous", "N")
    assert float(v["wheel_force"].start) == 0.0
    for out, unit in (("rail_displacement", "m"), ("rail_velocity", "m/s")):
        assert (v[out].causality, v[out].variability, v[out].initial, v[out].unit) == \
            ("output", "continuous", "calculated", unit)
        assert "positive down" in v[out].description
    exposed = [n for n in TABLE1_PARAMETERS if n in v]
    expected = set(TABLE1_PARAMETERS) - ({"rail_shear_coefficient", "rail_poisson_ratio"} if model == "two_dof" else set())
    assert set(exposed) == expected
    assert not {"railpad_loss_factor", "ballast_loss_factor", "rail_loss_factor"} & set(v)
    for p in exposed:
        x = v[p]
        assert (x.causality, x.variability, x.initial, x.type) == ("parameter", "fixed", "exact", "Real")
        assert_parameter_as_in_library(x, p)
        assert (float(x.min), float(x.max)) == PARAMETERS[p].bounds, p      # the library's physical range
    for option, (default, *_) in registry.get_model(model).options.items():
        x = v[option]
        assert (x.causality, x.variability) == ("parameter", "fixed")
        assert x.type == {int: "Integer", float: "Real", str: "String", bool: "Boolean"}[type(default)]
        assert type(default)(x.start) == default
    if model == "fe2d":
        assert v["absorbing_length"].unit == "m" and v["absorbing_damping"].unit == "N.s/m^2"
        assert v["reduction_f_max"].unit == "Hz" and float(v["reduction_f_max"].start) == 2000.0
        assert float(v["reduction_tolerance"].start) == 0.01
    assert (v["n_states"].causality, v["n_states"].initial) == ("calculatedParameter", "calculated")


@pytest.mark.parametrize("name", NAMES)
def test_model_structure_capabilities_and_units(fmus, name):
    """Outputs without direct feedthrough (dependencies=""), InitialUnknowns = the
    calculated outputs and n_states, every used unit defined with SI base units; state
    get/set/serialize, variable step size and no input interpolation declared; a default
    experiment with the step size chosen for the hold (5e-5 s)."""
    md = read_model_description(fmus[name])
    outputs = {u.variable.name: u.dependencies for u in md.outputs}
    assert outputs == {"rail_displacement": [], "rail_velocity": []}
    assert {u.variable.name for u in md.initialUnknowns} == {"rail_displacement", "rail_velocity", "n_states"}
    units = {u.name: u.baseUnit for u in md.unitDefinitions}
    assert units["N"].kg == 1 and units["N"].m == 1 and units["N"].s == -2
    assert units["m/s"].m == 1 and units["m/s"].s == -1
    assert units["N.s/m"].kg == 1 and units["N.s/m"].s == -1
    cs = md.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert cs.canHandleVariableCommunicationStepSize and not cs.canInterpolateInputs
    assert not cs.canBeInstantiatedOnlyOncePerProcess
    assert float(md.defaultExperiment.stepSize) == 5e-5


@pytest.mark.parametrize("name", NAMES)
def test_archive_carries_trackcore_and_requirements(fmus, name):
    """resources/ holds the bundled trackcore (content-hashed package name), the script
    under a build-unique module name importing that bundle, requirements.txt naming
    numpy and scipy, and pythonfmu; binaries for linux64 and win64."""
    with zipfile.ZipFile(fmus[name]) as z:
        files = z.namelist()
        module = z.read("resources/slavemodule.txt").decode().strip()
        script = z.read(f"resources/{module}.py").decode()
        requirements = z.read("resources/requirements.txt").decode()
    bundles = {f.split("/")[1] for f in files if f.startswith("resources/trackcore_")}
    assert len(bundles) == 1
    bundle = bundles.pop()
    assert f"resources/{bundle}/fmi/slave.py" in files and f"resources/{bundle}/models/fe2d.py" in files
    assert f'_BUNDLE = "{bundle}"' in script
    assert module != "two_dof_track" and module.startswith(("two_dof_track_", "fe2d_track_"))
    assert "numpy" in requirements and "scipy" in requirements
    assert "resources/pythonfmu/fmi2slave.py" in files
    assert any(f.startswith("binaries/linux64/") for f in files) and any(f.startswith("binaries/win64/") for f in files)

"""FE3DBallastTrack.fmu (Model 5) through fmpy: model description, the reduced
model it ships for its default parameters, identification of its receptance, statics
and errors.

References (independent of the time-domain path): direct sparse solves of the full,
unreduced FE model (``SecondOrderSystem.receptance``: one LU per frequency) and
its static compliance (sparse LU of K).  Identification as in test_identification.py:
periodic Schroeder multisine held per step, zero-order hold divided out.
"""
from __future__ import annotations

import zipfile

import numpy as np
import pytest
from fmu_children import bad_start_value, initialise_and_report
from fmu_helpers import assert_fmutool_check_passes, assert_parameter_as_in_library, run_in_child
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from trackcore import fmu_host
from trackcore import identification as ident
from trackcore import registry
from trackcore.parameters import TABLE1_PARAMETERS
from trackcore.models import ballast
from trackcore.parameters import TrackParameters

#: Every test here runs FMUs in child processes (seconds to minutes each): not in the quick run.
pytestmark = pytest.mark.slow

NAME = "FE3DBallastTrack"
P0 = TrackParameters()
BALLAST_PARAMETERS = ("rail_gauge_spacing", "sleeper_length", "sleeper_width", "sleeper_height",
                      "sleeper_youngs_modulus", "sleeper_poisson_ratio", "sleeper_shear_coefficient",
                      "ballast_correction_factor", "ballast_density", "ballast_poisson_ratio",
                      "ballast_top_half_width", "ballast_bottom_half_width", "ballast_height")
#: A coarse mesh (~1.5k dofs) for the tests that need a model other than the shipped one.
SMALL = dict(n_sleepers=11, elements_per_span=4, footprint_elements=1, gap_elements=2, ballast_layers=2,
             sleeper_element_length=0.4)
FMI_ERROR, FMI_FATAL = 3, 4


def test_fmpy_validate_and_fmutool_report_nothing(fmus):
    """fmpy.validation.validate_fmu: zero messages; fmutool -check: compliant, no error
    or warning."""
    assert validate_fmu(fmus[NAME]) == []
    assert_fmutool_check_passes(fmus[NAME])


def test_variables_and_model_structure(fmus):
    """Input wheel_force [N]; outputs rail_displacement [m] and rail_velocity [m/s],
    calculated, no direct feedthrough; the Table 1 parameters plus the sleeper and
    ballast ones as fixed parameters with the library's units and defaults; the
    registry options."""
    md = read_model_description(fmus[NAME])
    v = {x.name: x for x in md.modelVariables}
    assert (v["wheel_force"].causality, v["wheel_force"].unit, float(v["wheel_force"].start)) == ("input", "N", 0.0)
    outputs = {"rail_displacement": "m", "rail_velocity": "m/s"}
    for o, unit in outputs.items():
        assert (v[o].causality, v[o].initial, v[o].unit) == ("output", "calculated", unit)
    assert {u.variable.name: u.dependencies for u in md.outputs} == {o: [] for o in outputs}
    for p in TABLE1_PARAMETERS + BALLAST_PARAMETERS:
        x = v[p]
        assert (x.causality, x.variability, x.initial) == ("parameter", "fixed", "exact")
        assert_parameter_as_in_library(x, p)
    for option, (default, *_) in registry.get_model("fe3d_ballast").options.items():
        assert type(default)(v[option].start) == default


def test_ships_the_default_reduced_model_and_initialises_from_it(fmus, tmp_path, monkeypatch):
    """The FMU carries resources/reduced_models/fe3d_ballast-<key>.npz, and with an
    empty reduced-model cache an initialisation with the default parameters reads it
    (log names the file; n_states = 2 x its order) instead of reducing again."""
    with zipfile.ZipFile(fmus[NAME]) as z:
        shipped = [n for n in z.namelist() if n.startswith("resources/reduced_models/")]
        assert len(shipped) == 1 and shipped[0].endswith(".npz")
        with z.open(shipped[0]) as f:
            order = np.load(f)["mass"].shape[0]
    monkeypatch.setenv("TRACKCORE_CACHE", str(tmp_path / "empty-cache"))
    r = run_in_child(initialise_and_report, fmus[NAME], timeout=300)
    text = "\n".join(m for _, m in r["messages"])
    assert "reduced model read from" in text and "reduced_models" in text, text
    assert r["n_states"] == 2 * order
    assert not any((tmp_path / "empty-cache").glob("*.npz"))     # nothing reduced, nothing written


@pytest.fixture(scope="module")
def identified(fmus):
    """Receptance of the FMU with its default parameters (converged mesh, shipped reduced
    model), h = 2e-5 s, lines every 5 Hz, 20 Hz - 2 kHz, 2 transient periods (0.4 s;
    the slowest reduced poles decay at > 20 1/s)."""
    step = 2e-5
    ms = ident.design_multisine(20.0, 2000.0, step, frequency_resolution=5.0)
    force = ms.signal(4)
    y = fmu_host.simulate_fmu_held_input(fmus[NAME], force, step, outputs=("rail_displacement",))[:, 0]
    f, h = ident.receptance_from_multisine(ms, force, y)
    return f, h, ident.periodicity_error(ms, y)


@pytest.mark.slow
def test_identified_receptance_matches_direct_solves_of_the_full_model(identified):
    """At 12 lines spread over 20 Hz - 2 kHz (log spaced, including 400-600 Hz where the
    reduction error is largest), the identified receptance is within 0.5 % of direct
    sparse solves of the full 65,085-dof model (reduction tolerance 0.1 %, hold and
    aliasing < 0.05 % at h = 2e-5 s)."""
    f, h, periodic = identified
    assert periodic < 1e-6
    idx = np.unique(np.searchsorted(f, np.geomspace(20.0, 2000.0, 12)).clip(0, f.size - 1))
    full = ballast.build(P0)
    direct = full.receptance(f[idx])[:, 0, 0]
    err = np.abs(h[idx] - direct) / np.abs(direct)
    assert err.max() < 5e-3, dict(zip(np.round(f[idx]), err))


def settle(fmu_path: str, start_values: dict, force: float) -> dict:
    """Child: a force ramped up smoothly (raised cosine over 20 ms) then held for
    0.23 s; the outputs at the end."""
    import fmpy

    t = np.linspace(0.0, 0.25, 2501)
    u = np.where(t < 0.02, 0.5 * force * (1 - np.cos(np.pi * t / 0.02)), force)
    signal = np.array(list(zip(t, u)), dtype=[("time", float), ("wheel_force", float)])
    res = fmpy.simulate_fmu(fmu_path, start_values=start_values, input=signal, stop_time=0.25,
                            output_interval=1e-4, output=["rail_displacement", "rail_velocity"])
    return dict(displacement=float(res["rail_displacement"][-1]), velocity=float(res["rail_velocity"][-1]))


def test_settles_to_the_static_deflection_of_a_changed_mesh(fmus, tmp_path, monkeypatch):
    """With a coarse mesh set through its parameters (not the shipped model: reduced at
    initialisation), the rail displacement under a held force equals F times the full
    model's static compliance (sparse LU of K: independent of the reduction and of the
    stepping) to 1e-3; the velocity has died out (first resonance ~60 Hz, ~50 %
    damping)."""
    monkeypatch.setenv("TRACKCORE_CACHE", str(tmp_path / "cache"))
    force = 1e5
    r = run_in_child(settle, fmus[NAME], SMALL, force, timeout=300)
    static = ballast.build(P0, **SMALL).static_compliance()[0, 0]
    assert r["displacement"] == pytest.approx(force * static, rel=1e-3)
    assert abs(r["velocity"]) < 1e-3 * force * static / 0.02
    assert len(list((tmp_path / "cache").glob("fe3d_ballast-*.npz"))) == 1     # reduced once, cached


BAD_PARAMETERS = [
    ("ballast_density", 0.0, "0.0"),
    ("ballast_poisson_ratio", 0.5, "0.5"),
    ("ballast_correction_factor", -0.4, "-0.4"),
    ("ballast_layers", 0, "0"),
]


@pytest.mark.parametrize("name,value,shown", BAD_PARAMETERS, ids=[c[0] for c in BAD_PARAMETERS])
def test_invalid_parameter_fails_initialisation_with_message(fmus, name, value, shown):
    """Initialisation fails (non-OK status), a log message names the parameter and the
    value, and the instance can be freed (the child exits normally)."""
    r = run_in_child(bad_start_value, fmus[NAME], name, value)
    assert r["failed"] == "fmi2ExitInitializationMode"
    assert r["status"] in (FMI_ERROR, FMI_FATAL)
    assert any(name in m and shown in m for s, m in r["messages"] if s >= FMI_ERROR), r["messages"]

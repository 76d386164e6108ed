"""Physical ranges of parameters and options, the size estimate that refuses problems too
large for the machine, and the checks that no result leaves the library non-finite or
non-passive.

The reference for "physical" is passivity and finiteness themselves: a driving-point
receptance of a passive track has Im(H) <= 0 (README, conventions) and is finite."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import scipy.sparse as sp

from trackcore import registry
from trackcore.fmi.variables import model_variables
from trackcore.linalg import sparse_lu
from trackcore.models import two_dof
from trackcore.parameters import (PARAMETERS, WHEEL_FORCE_LIMIT, NumericalError, ParameterError, ResourceError,
                                  TrackParameters)
from trackcore.reduction.basis import check_band

F = np.geomspace(10, 2000, 60)
CHEAP_MODELS = {"analytical_continuous": {}, "analytical_discrete": {}, "two_dof": {},
                "fe2d": dict(n_sleepers=21, elements_per_span=4)}


def _at_bound(name: str, value: float) -> TrackParameters:
    """Table 1 with ``name`` at ``value`` (and the partner of a cross-checked pair moved
    so that the pair stays consistent)."""
    spec = PARAMETERS[name]
    if spec.kind == "poisson" and value == spec.upper:
        value = np.nextafter(value, 0.0)                 # the upper bound 0.5 is excluded
    changes = {name: value}
    if name == "sleeper_length":
        changes["rail_gauge_spacing"] = min(1.5, 0.9 * value)
    if name == "rail_gauge_spacing" and value >= 2.6:
        changes["sleeper_length"] = 1.1 * value
    if name == "ballast_bottom_half_width" and value < 1.3:
        changes["ballast_top_half_width"] = value
    if name == "ballast_top_half_width" and value > 1.6:
        changes["ballast_bottom_half_width"] = value
    return TrackParameters(**changes)


@pytest.mark.parametrize("name", list(PARAMETERS))
def test_every_parameter_at_its_bounds_gives_finite_passive_receptances(name):
    """At each end of each range (others at Table 1) every cheap model's receptance is
    finite with Im(H) <= 1e-9 |H| on 10 Hz - 2 kHz: the ranges contain no value that the
    models cannot resolve."""
    spec = PARAMETERS[name]
    for value in spec.bounds:
        p = _at_bound(name, value)
        for model, options in CHEAP_MODELS.items():
            h = registry.receptance(model, p, F, **options)
            assert np.all(np.isfinite(h)), (model, name, value)
            assert np.all(h.imag <= 1e-9 * np.abs(h)), (model, name, value)


@pytest.mark.parametrize("name", list(PARAMETERS))
def test_every_parameter_outside_its_range_is_refused_naming_it(name):
    """Just outside each end (x 1.5 / / 1.5, or -0.1 for a zero bound) and 1e300: a
    ParameterError naming the parameter, the value and the range."""
    spec = PARAMETERS[name]
    outside = [spec.upper * 1.5, 1e300, -0.1 if spec.lower == 0 else spec.lower / 1.5]
    for value in outside:
        with pytest.raises(ParameterError) as err:
            TrackParameters(**{name: value})
        message = str(err.value)
        assert name in message and repr(float(value)) in message, message


@pytest.mark.parametrize("model,changes", [
    ("analytical_continuous", dict(sleeper_mass=1e300)),
    ("analytical_continuous", dict(railpad_stiffness=1e300)),
    ("two_dof", dict(railpad_stiffness=1e300)),
    ("fe2d", dict(railpad_damping=1e300)),
])
def test_the_reported_impossible_results_are_refused_up_front(model, changes):
    """The values that gave NaN rows or phase +90 deg with exit 0 are now out of range."""
    with pytest.raises(ParameterError, match=list(changes)[0]):
        registry.receptance(model, TrackParameters(**changes), F)


def test_check_receptance_catches_non_passive_and_non_finite_results():
    """What the ranges now prevent, the result check still catches: Model 1 with
    k_p = 1e300 (forced past validation) has Im(H) > 0 at every frequency (phase +90 deg):
    a NumericalError naming the model, the frequency and the changed parameter; a NaN
    value likewise."""
    p = TrackParameters()
    object.__setattr__(p, "railpad_stiffness", 1e300)
    with np.errstate(all="ignore"):
        h = two_dof.build(p).receptance(F)[:, 0, 0]       # the path `trackcore receptance two_dof` takes
    assert np.all(np.isfinite(h)) and np.all(h.imag > 0)
    with pytest.raises(NumericalError, match=r"two_dof.*Im\(H\) > 0.*railpad_stiffness=1e\+300"):
        registry.check_receptance("two_dof", h, F, p)
    bad = registry.receptance("two_dof", None, F).copy()
    bad[7] = np.nan
    with pytest.raises(NumericalError, match="not finite at"):
        registry.check_receptance("two_dof", bad, F)


def test_singular_factorisation_names_the_cause():
    """SuperLU's "Factor is exactly singular" becomes a NumericalError saying what it means."""
    with pytest.raises(NumericalError, match="singular in double precision"):
        sparse_lu(sp.csc_matrix(np.array([[1.0, 1.0], [1.0, 1.0]])))


@pytest.mark.parametrize("option,value", [("n_sleepers", 100001), ("elements_per_span", 100000),
                                          ("absorbing_damping", 1e300), ("absorbing_exponent", 0.0)])
def test_mesh_options_outside_their_range_are_refused(option, value):
    with pytest.raises(ParameterError) as err:
        registry.build_system("fe2d", None, **{option: value})
    assert option in str(err.value) and repr(value) in str(err.value)


@pytest.mark.parametrize("model,options", [
    ("fe2d", {}), ("fe2d", dict(n_sleepers=21, elements_per_span=3)), ("fe3d_rigid_sleeper", {}),
    ("fe3d_flexible_sleeper", dict(sleeper_element_length=0.1)), ("fe3d_ballast", dict(n_sleepers=5))])
def test_size_estimate_counts_the_dofs_without_building(model, options):
    """The dof count of the estimate against the built model: exact for Models 2-4, an
    upper estimate within 20 % for Model 5 (its fixed and tied ballast dofs not taken off)."""
    est = registry.estimate_resources(model, None, **options)
    n = registry.build_system(model, None, **options).n_dofs
    if model == "fe3d_ballast":
        assert n <= est["n_dofs"] <= 1.2 * n
    else:
        assert est["n_dofs"] == n


def test_problems_too_large_are_refused_with_the_estimate(monkeypatch):
    """A mesh within the option ranges that does not fit: ResourceError before anything is
    built, naming the options, the dofs and the memory; the limit is 3/4 of the machine's
    memory unless $TRACKCORE_MEMORY_LIMIT says otherwise."""
    with pytest.raises(ResourceError, match=r"n_sleepers=1001, footprint_elements=32: about [\d,]+ dofs and ~[\d.]+ GB"):
        registry.receptance("fe3d_ballast", None, F, n_sleepers=1001, footprint_elements=32)
    monkeypatch.setenv("TRACKCORE_MEMORY_LIMIT", "1e6")
    with pytest.raises(ResourceError, match=r"model fe2d with defaults: about 2,709 dofs and ~[\d.]+ MB for a frequency"):
        registry.build_system("fe2d")
    with pytest.raises(ResourceError, match="for its reduction"):
        registry.state_space("fe2d")


@pytest.mark.parametrize("f_max,tolerance,needle", [(1e9, 0.01, "f_max"), (2000.0, 0.9, "tolerance"),
                                                    (2000.0, 1e-9, "tolerance")])
def test_reduction_band_and_tolerance_ranges(f_max, tolerance, needle):
    with pytest.raises(ParameterError, match=needle):
        check_band(10.0, f_max, tolerance)


def test_frequencies_are_checked_before_computing():
    with pytest.raises(ParameterError, match="1e\\+300 Hz"):
        registry.receptance("two_dof", None, [10.0, 1e300])
    with pytest.raises(ResourceError, match="at most 100000"):
        registry.receptance("two_dof", None, np.linspace(1, 2000, 100_001))


@pytest.mark.parametrize("model", ["two_dof", "fe2d", "fe3d_flexible_sleeper", "fe3d_ballast"])
def test_fmu_min_max_are_the_library_ranges(model):
    """Every FMU parameter's min/max is its library range; options and the reduction
    settings carry theirs; the wheel forces +-WHEEL_FORCE_LIMIT."""
    spec = registry.get_model(model)
    for v in model_variables(model):
        if v.name in PARAMETERS:
            assert (v.min, v.max) == PARAMETERS[v.name].bounds, v.name
        elif v.name in spec.options and isinstance(spec.options[v.name].default, (int, float)):
            assert (v.min, v.max) == (spec.options[v.name].lower, spec.options[v.name].upper), v.name
        elif v.causality == "input":
            assert (v.min, v.max) == (-WHEEL_FORCE_LIMIT, WHEEL_FORCE_LIMIT)
        elif v.name == "reduction_f_max":
            assert (v.min, v.max) == (20.0, 1e4)
        if v.min is not None and v.start is not None and not isinstance(v.start, str):
            assert v.min <= v.start <= v.max, v.name


def test_parameter_ranges_have_reasons():
    for name, spec in PARAMETERS.items():
        assert spec.lower < spec.default <= spec.upper or (spec.lower == spec.default == 0), name
        assert len(spec.reason) > 20, name
    assert dataclasses.is_dataclass(TrackParameters)

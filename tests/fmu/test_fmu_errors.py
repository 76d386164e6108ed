"""Bad input through fmpy, logging on, each case in its own child process (a crash of the
FMU or its interpreter shows as a crash).

Contract: an invalid parameter fails initialisation with a non-OK status and a
log message naming the parameter and the value, and the host can still free the
instance; a NaN or infinite wheel force fails that step with fmi2Discard (doStep
returning False, no exception) and a log message, leaving the state as it was."""
from __future__ import annotations

import math

import numpy as np
import pytest
from fmu_helpers import run_in_child
from fmu_children import bad_start_value, bad_step_size, change_fixed_parameter, non_finite_force, simulate_with_nan

FMI_DISCARD, FMI_ERROR, FMI_FATAL = 2, 3, 4

BAD_PARAMETERS = [
    ("TwoDofTrack", "railpad_stiffness", -1.0e6, "-1000000.0"),
    ("TwoDofTrack", "sleeper_mass", float("nan"), "nan"),
    ("FE2DTrack", "rail_youngs_modulus", 0.0, "0.0"),
    ("FE2DTrack", "rail_poisson_ratio", 0.7, "0.7"),
    ("FE2DTrack", "n_sleepers", 4, "4"),
    ("FE2DTrack", "ends", "bogus", "bogus"),
    ("FE2DTrack", "reduction_tolerance", 2.0, "2.0"),
    ("FE2DTrack", "reduction_f_max", 1e9, "1000000000.0"),
    ("FE2DTrack", "sleeper_spacing", 1e300, "1e+300"),
    ("FE2DTrack", "n_sleepers", 100001, "100001"),
    ("TwoDofTrack", "railpad_stiffness", 1e300, "1e+300"),
]


@pytest.mark.parametrize("fmu_name,name,value,shown", BAD_PARAMETERS, ids=[f"{c[0]}-{c[1]}" for c in BAD_PARAMETERS])
def test_invalid_parameter_fails_initialisation_with_message(fmus, fmu_name, name, value, shown):
    """Initialisation returns a non-OK status (pythonfmu: fmi2Fatal from the
    ParameterError), a log message names the parameter and the offending value, and
    freeing the instance afterwards works (the child exits normally)."""
    r = run_in_child(bad_start_value, fmus[fmu_name], name, value)
    assert r["failed"] == "fmi2ExitInitializationMode"
    assert r["status"] in (FMI_ERROR, FMI_FATAL)
    text = [m for s, m in r["messages"] if s >= FMI_ERROR]
    assert any(name in m and shown in m for m in text), r["messages"]
    assert r["freed"]


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("fmu_name", ["TwoDofTrack", "FE2DTrack"])
@pytest.mark.slow
def test_non_finite_force_discards_the_step_and_keeps_the_state(fmus, fmu_name, bad):
    """doStep with a non-finite wheel_force returns fmi2Discard with a log message; the
    outputs are those before the step, and continuing with valid forces gives exactly
    the trajectory of a run that never saw the bad value (the state was untouched)."""
    r = run_in_child(non_finite_force, fmus[fmu_name], bad)
    assert r["status"] == FMI_DISCARD
    assert any("wheel_force" in m and "not finite" in m and str(bad) in m for s, m in r["messages"]), r["messages"]
    assert r["after"] == r["before"]
    np.testing.assert_array_equal(np.array(r["y"]), np.array(r["y_ref"]))


@pytest.mark.parametrize("h", [0.0, -1e-4, float("nan")], ids=["zero", "negative", "nan"])
def test_invalid_step_size_is_discarded(fmus, h):
    """A communication step that is not positive and finite is refused (fmi2Discard,
    message naming the step size), outputs unchanged."""
    r = run_in_child(bad_step_size, fmus["TwoDofTrack"], h)
    assert r["status"] == FMI_DISCARD
    assert any("step size" in m for s, m in r["messages"]), r["messages"]
    assert r["after"] == r["before"]


def test_changing_a_fixed_parameter_after_initialisation_is_refused(fmus):
    """Fixed parameters (all of them: they define the model) cannot change after
    initialisation: the value is ignored (it reads back unchanged), an error-level message
    names parameter and value, and the FMU goes on stepping.  pythonfmu lets a setter
    return fmi2OK or, through an exception, fmi2Fatal only, and a fatal status ends the
    instance (and used to crash the host at a second one): so the call returns fmi2OK."""
    r = run_in_child(change_fixed_parameter, fmus["TwoDofTrack"], "railpad_stiffness", 3e8)
    assert r["status"] is None
    assert r["value_after"] == 195e6
    assert r["step_status"] is None
    assert any(s == FMI_ERROR and "railpad_stiffness" in m and "300000000.0" in m and "ignored" in m
               for s, m in r["messages"]), r["messages"]


def test_nan_is_formatted_like_the_check_expects():
    """Guard for the message checks above: Python prints these values this way."""
    assert str(float("nan")) == "nan" and str(math.inf) == "inf"


def test_fmpy_simulate_fmu_stops_at_a_discard_without_raising(fmus):
    """What README tells hosts: fmpy.simulate_fmu meets the discard of a NaN force (row 251
    of 501, t = 25 ms) and returns the 252 rows up to that time, without an exception."""
    r = run_in_child(simulate_with_nan, fmus["TwoDofTrack"], 501, 250, 1e-4)
    assert r["raised"] is None
    assert r["rows"] == 252 and r["last_time"] == pytest.approx(0.025)

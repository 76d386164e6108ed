"""Hostile call sequences that crashed the host before (segfault at the second failing
call or at interpreter exit, 10 of 10 runs), each run in its own child process with
logging on.  Survival is the child exiting normally after a second instance of the same
FMU, created in the same process after the misuse, simulated normally.

Contract (README, FMUs): no callback lets an exception reach pythonfmu except a failed
initialisation (fmi2Fatal, the only non-OK status pythonfmu gives it); getters and
setters log misuse as an error and return fmi2OK (pythonfmu allows no other), doStep
refuses with fmi2Discard and leaves the state as it was."""
from __future__ import annotations

import numpy as np
import pytest
from fmu_children import hostile_sequence
from fmu_helpers import run_in_child

#: Every test here runs FMUs in child processes (seconds to minutes each): not in the quick run.
pytestmark = pytest.mark.slow

FMI_OK, FMI_DISCARD, FMI_ERROR, FMI_FATAL = 0, 2, 3, 4


def _run(fmus, name, sequence):
    r = run_in_child(hostile_sequence, fmus[name], sequence)
    normal = run_in_child(hostile_sequence, fmus[name], "normal")
    # the second instance, after the misuse, gives exactly the trajectory of a clean process
    assert r["second_instance"] == normal["second_instance"]
    assert np.all(np.isfinite(r["second_instance"])) and r["second_instance"][-1] > 0
    return r


def _errors(r):
    return [m for s, m in r["messages"] if s == FMI_ERROR]


def test_fixed_parameter_set_twice_after_initialisation(fmus):
    """Setting a fixed parameter after initialisation, twice (and an Integer option once):
    each call returns fmi2OK with an error message, the value stays, the FMU steps on."""
    r = _run(fmus, "FE2DTrack", "fixed_parameter_twice")
    assert all(status == FMI_OK for _, status in r["calls"]), r["calls"]
    assert r["value_after"] == 195e6
    assert sum("railpad_stiffness=300000000.0" in m and "ignored" in m for m in _errors(r)) == 2
    assert any("n_sleepers=5" in m for m in _errors(r))


@pytest.mark.parametrize("sequence", ["unknown_get_twice", "unknown_get_then_set", "wrong_types"])
def test_unknown_references_and_wrong_types_are_logged_and_survived(fmus, sequence):
    """Unknown value references and variables of another type: every call returns
    fmi2OK with an error message naming the reference (a getter returns NaN, 0, False or
    ''), the instance goes on stepping."""
    r = _run(fmus, "FE2DTrack", sequence)
    assert all(status == FMI_OK for _, status in r["calls"]), r["calls"]
    errors = _errors(r)
    assert len(errors) == len(r["calls"]) - 2, r["messages"]          # all but doStep and terminate
    if sequence == "unknown_get_twice":
        assert all(isinstance(g, list) and len(g) == 1 and np.isnan(g[0]) for g in r["got"])
        assert all("unknown value reference 987654" in m for m in errors)
    if sequence == "wrong_types":
        assert any("is a Real, not a Integer" in m for m in errors) and any("cannot be set" in m for m in errors)


def test_printf_directives_in_a_value_reach_the_log_as_written(fmus):
    """A string value full of printf directives ('%s', '%n') set on a Real: the FMI 2
    logger takes a printf format and fmpy's logger formats it, so the error message
    quoting the value must arrive with every '%' as written (the FMU doubles them)
    instead of making the host read or write through garbage arguments."""
    r = _run(fmus, "FE2DTrack", "printf_directives")
    assert all(status == FMI_OK for _, status in r["calls"]), r["calls"]
    assert any("(value '%s%s%s%s%n%n%n')" in m for m in _errors(r)), _errors(r)
    assert any("unknown value reference 987654" in m for m in _errors(r))
    # the build message's per-cent figure arrives with one '%'
    assert any("%)" in m and "%%" not in m for s, m in r["messages"] if "built model" in m)


def test_garbage_fmu_states_are_refused_and_survived(fmus):
    """Five byte strings that are no serialised state: deserialising returns fmi2OK (a
    marker), setFMUstate logs an error naming the cause and leaves the instance as it
    was, and doStep is refused (fmi2Discard) until a valid state is set: the host cannot
    go on from a state it did not get."""
    r = _run(fmus, "TwoDofTrack", "garbage_states")
    calls = dict((c[0], c[1]) for c in r["calls"])
    assert all(calls[f"deSerializeFMUstate #{k}"] == FMI_OK for k in range(1, 6))
    assert calls["doStep"] == FMI_DISCARD
    assert sum("FMU state not restored" in m for m in _errors(r)) == 5


@pytest.mark.parametrize("name", ["TwoDofTrack", "FE3DRigidSleeperTrack"])
@pytest.mark.parametrize("sequence", ["overflow_force", "huge_force"])
def test_force_beyond_the_physical_bound_is_a_discard(fmus, name, sequence):
    """1.7e308 N on every input (both rails of a 3D FMU: an OverflowError, fmi2Fatal,
    before) and 1e30 N (accepted before, outputs up to 1e302 afterwards) are refused like
    NaN: fmi2Discard naming the bound, outputs unchanged, the next step normal."""
    r = _run(fmus, name, sequence)
    calls = [tuple(c) for c in r["calls"]]
    assert calls[0][1] == FMI_DISCARD and calls[1] == ("doStep with 0 N", FMI_OK)
    assert r["after"] == r["before"]
    assert any("beyond the physical bound +-1e+07 N" in m for s, m in r["messages"] if s == FMI_DISCARD)


@pytest.mark.parametrize("sequence", ["invalid_parameter_then_second_instance", "invalid_parameter_then_more_calls"])
def test_failed_initialisation_then_more_calls_and_a_second_instance(fmus, sequence):
    """An invalid parameter ends initialisation with fmi2Fatal (pythonfmu gives that call
    no other non-OK status) and an error naming parameter and value; then further calls on
    the failed instance (doStep: discard; get: OK; fixing the parameter and initialising
    again: OK), freeing it and a second instance in the same process all work."""
    r = _run(fmus, "FE2DTrack", sequence)
    calls = dict((c[0], c[1]) for c in r["calls"])
    assert calls["exitInitializationMode"] == FMI_FATAL
    assert any("railpad_stiffness" in m and "-1.0" in m for m in _errors(r)), r["messages"]
    if sequence == "invalid_parameter_then_more_calls":
        assert calls["doStep"] == FMI_DISCARD and calls["getReal outputs"] == FMI_OK
        assert calls["exitInitializationMode again"] == FMI_OK

"""Failure paths of the native FMUs, each in a spawned child process (a crash of the
host would show as a crashed child): refused inputs and step sizes leave the state
unchanged, fixed parameters cannot change, garbage FMU states are refused, wrong calls
in a row do not hurt the next instance, state round trips and reset are exact, and
several instances in one process do not interact.  References: runs of the same FMU
without the faulty calls; "exact" comparisons are bitwise (same code, same data)."""
from __future__ import annotations

import math

import numpy as np
import pytest

import native_children as children
from fmu_helpers import run_in_child

DISCARD, ERROR = 2, 3
VERSIONS = [2, 3]


def _path(native_fmus, version, model="two_dof"):
    return str(native_fmus[model, version].path)


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 1.5e7, -2e8])
def test_refused_input_discards_the_step_and_keeps_the_state(native_fmus, version, bad):
    r = run_in_child(children.bad_input, _path(native_fmus, version), bad)
    assert r["status"] == DISCARD
    assert r["after"] == r["before"]
    assert np.array_equal(r["y"], r["y_ref"])  # the refused step changed nothing
    text = [m for s, m in r["messages"] if s == DISCARD]
    assert len(text) == 1 and "wheel_force" in text[0] and "state unchanged" in text[0]
    if math.isfinite(bad):
        assert "exceeds the physical bound" in text[0] and "1e+07 N" in text[0]
    else:
        assert "not finite" in text[0]


@pytest.mark.parametrize("version", VERSIONS)
def test_bad_step_sizes_are_discarded(native_fmus, version):
    r = run_in_child(children.bad_step_sizes, _path(native_fmus, version))
    assert set(r["statuses"].values()) == {DISCARD}
    assert r["after"] == r["before"] and r["ok"] == 0
    assert sum("not positive and finite" in m for s, m in r["messages"]) == 4


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name,other,same", [("rail_density", 7000.0, 7850.0),
                                             ("n_sleepers", 33, 67), ("ends", "absorbing", "free")])
def test_fixed_parameter_is_refused_and_instance_stays_usable(native_fmus, version, name, other, same):
    r = run_in_child(children.structural_parameter, _path(native_fmus, version, "fe2d"), name, other, same)
    assert r["before_init"] == ERROR and r["after_init"] == ERROR and r["same"] == 0
    assert r["value"] == same
    refusals = [m for s, m in r["messages"] if s == ERROR]
    assert len(refusals) == 2 and all(name in m and "fixed at export" in m for m in refusals)
    assert np.array_equal(r["y"], r["y_ref"])


@pytest.mark.parametrize("version", VERSIONS)
def test_garbage_fmu_state_is_refused_state_unchanged(native_fmus, version):
    r = run_in_child(children.garbage_state, _path(native_fmus, version))
    assert r["statuses"] == [ERROR] * 5
    assert r["after"] == r["before"]
    assert np.array_equal(r["y"], r["y_ref"])
    text = " ".join(m for s, m in r["messages"] if s == ERROR)
    assert "is not a serialized FMU state of this FMU" in text and "checksum mismatch" in text


@pytest.mark.parametrize("version", VERSIONS)
def test_failing_calls_in_a_row_then_a_second_instance(native_fmus, version):
    r = run_in_child(children.failures_then_second_instance, _path(native_fmus, version))
    assert r["statuses"] == [ERROR] * 6
    assert np.array_equal(r["y_first"], r["y_second"])
    errors = [m for s, m in r["messages"] if s == ERROR]
    assert len(errors) == 6
    assert "unknown value reference 99999" in errors[0] and "not allowed in instantiated" in errors[4]


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("model", ["two_dof", "fe2d"])
def test_state_round_trip_is_exact(native_fmus, version, model):
    r = run_in_child(children.state_round_trip, _path(native_fmus, version, model))
    assert np.array_equal(r["first"], r["again"])
    assert np.array_equal(r["first"], r["other"])


@pytest.mark.parametrize("version", VERSIONS)
def test_reset_returns_to_rest(native_fmus, version):
    r = run_in_child(children.reset_run, _path(native_fmus, version, "fe2d"))
    assert r["reset_outputs"] == [0.0, 0.0]
    assert np.array_equal(r["first"], r["second"])


@pytest.mark.parametrize("version", VERSIONS)
def test_instances_in_one_process_are_independent(native_fmus, version):
    r = run_in_child(children.many_instances, _path(native_fmus, version, "fe2d"))
    for interleaved, solo in zip(r["interleaved"], r["solo"]):
        assert np.array_equal(interleaved, solo)

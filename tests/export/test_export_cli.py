"""``trackcore export``: a valid native FMU of the values given, progress and timings on
stderr, and every refusal as one stderr line ``trackcore: error: ...`` naming the
culprit, exit status 2, nothing written.

References: fmpy's validation (no message), the model description's start values (the
parameters given), and ``trackcore.registry.state_space`` for the state count.
"""
from __future__ import annotations

import subprocess
import sys

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from trackcore.cli import main


def test_export_two_dof_writes_a_valid_fmu_with_the_values_given(tmp_path, capsys):
    from trackcore import registry
    from trackcore.parameters import TrackParameters

    out = tmp_path / "track.fmu"
    assert main(["export", "two_dof", "--param", "railpad_stiffness=5e8", "--fmi", "2", "--out", str(out)]) == 0
    assert validate_fmu(str(out)) == []
    md = read_model_description(str(out))
    start = {v.name: v.start for v in md.modelVariables}
    assert float(start["railpad_stiffness"]) == 5e8
    assert float(start["rail_density"]) == TrackParameters().rail_density
    assert md.coSimulation.modelIdentifier == "trackcore_two_dof"
    n = registry.state_space("two_dof", TrackParameters(railpad_stiffness=5e8)).n_states
    assert f"{n} states" in md.description
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("[") and str(out) in err[-1] and "FMI 2.0" in err[-1] and "total" in err[-1]


def test_export_fmi3_with_an_option(tmp_path, capsys):
    out = tmp_path / "fe2d.fmu"
    assert main(["export", "fe2d", "--option", "n_sleepers=17", "elements_per_span=2", "--fmi", "3",
                 "--f-max", "1000", "--out", str(out)]) == 0
    assert validate_fmu(str(out)) == []
    md = read_model_description(str(out))
    assert md.fmiVersion == "3.0"
    start = {v.name: v.start for v in md.modelVariables}
    assert int(start["n_sleepers"]) == 17 and float(start["reduction_f_max"]) == 1000.0
    err = capsys.readouterr().err
    assert "fe2d reduction:" in err          # the reduction's progress, as `receptance` reports it


def _no_compiler(monkeypatch):
    """No system compiler ($CC names a missing program) and no Zig."""
    import trackcore.export.build as build

    monkeypatch.setenv("CC", "no-such-cc-compiler")
    monkeypatch.setattr(build, "zig_command", lambda: None)


@pytest.mark.parametrize("argv,needle", [
    (["nosuch"], "unknown model 'nosuch'"),
    (["analytical_discrete"], "'analytical_discrete' is analytical"),
    (["two_dof", "--param", "foo=1"], "unknown parameter 'foo'"),
    (["two_dof", "--param", "rail_density=-3"], "rail_density must be positive"),
    (["two_dof", "--param", "rail_density=abc"], "rail_density must be a real number"),
    (["two_dof", "--param", "rail_density"], "--param expects NAME=VALUE"),
    (["fe2d", "--option", "ends=weird"], "ends must be 'free' or 'absorbing'"),
    (["fe2d", "--option", "colour=red"], "unknown option 'colour'"),
    (["two_dof", "--platform", "amiga"], "unknown platform 'amiga'"),
    (["two_dof", "--fmi", "4"], "argument --fmi: invalid choice: 4"),
    (["two_dof", "--f-max", "1e6"], "--f-max 1e+06 lies outside"),
    (["two_dof", "--tolerance", "0"], "--tolerance 0 lies outside"),
    (["two_dof", "--out", "{tmp}/missing/t.fmu"], "folder '{tmp}/missing' does not exist"),
    (["two_dof", "--out", "{tmp}/t.zip"], "must end in .fmu"),
    (["two_dof", "--out", "{tmp}/folder.fmu"], "not writable"),
    (["two_dof", "no_compiler"], "no-such-cc-compiler"),
    (["two_dof", "--platform", "win64", "no_compiler"], "ziglang package is not installed"),
])
def test_refusals_give_one_line_and_status_2(argv, needle, tmp_path, capsys, monkeypatch):
    (tmp_path / "folder.fmu").mkdir()
    if "no_compiler" in argv:
        argv = [a for a in argv if a != "no_compiler"]
        _no_compiler(monkeypatch)
    argv = [a.format(tmp=tmp_path) for a in argv]
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "t.fmu")]
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(["export"] + argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("trackcore: error: ") and needle.format(tmp=tmp_path) in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == before   # nothing written, not even partially


def test_export_subprocess_exit_status(tmp_path):
    """As a user runs it (``python -m trackcore``): status 0 and the FMU, status 2 and one line."""
    ok = subprocess.run([sys.executable, "-m", "trackcore", "export", "two_dof", "--out", str(tmp_path / "a.fmu")],
                        capture_output=True, text=True, timeout=300)
    assert ok.returncode == 0, ok.stderr
    assert (tmp_path / "a.fmu").is_file()
    bad = subprocess.run([sys.executable, "-m", "trackcore", "export", "two_dof", "--param", "sleeper_mass=-1",
                          "--out", str(tmp_path / "b.fmu")], capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "sleeper_mass" in bad.stderr
    assert not (tmp_path / "b.fmu").exists()

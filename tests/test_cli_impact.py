"""``trackcore impact``: its three outputs, that it passes everything through to the
library, and its refusals (one stderr line naming the culprit, exit status 2, nothing
written).

The command is a thin wrapper, so the reference for its numbers is the library call it
wraps (:func:`trackcore.interaction.simulate_impact` with the same inputs): the CSV
carries those histories to its 10 significant digits (rtol 1e-8) and summary.json the
library's summary.  The physics is tested in ``test_interaction*.py``.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from trackcore.cli import main
from trackcore.interaction import SUMMARY_KEYS, WheelFlat, simulate_impact
from trackcore.interaction.vehicle import Vehicle

HEADER = "time_s,contact_force_n,wheel_displacement_m,rail_displacement_m,irregularity_m"


def read_csv(path):
    lines = path.read_text().strip().splitlines()
    return lines[0], np.array([[float(v) for v in line.split(",")] for line in lines[1:]])


def test_outputs_equal_the_library_run(tmp_path, capsys):
    """impact.csv (header exactly as specified), summary.json (every key) and impact.png
    from a wheel flat on Model 1, equal to simulate_impact with the same inputs."""
    out = tmp_path / "run"
    argv = ["impact", "two_dof", "--speed", "20", "--irregularity", "flat", "--irr", "length=0.05",
            "--param", "wheel_mass=500", "static_wheel_load=80e3", "railpad_stiffness=2e8", "--duration", "0.02",
            "--out", str(out)]
    assert main(argv) == 0
    assert sorted(p.name for p in out.iterdir()) == ["impact.csv", "impact.png", "summary.json"]
    assert (out / "impact.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    header, data = read_csv(out / "impact.csv")
    assert header == HEADER
    from trackcore.parameters import TrackParameters

    ref = simulate_impact("two_dof", TrackParameters(railpad_stiffness=2e8),
                          vehicle=Vehicle(wheel_mass=500, static_wheel_load=80e3),
                          irregularity=WheelFlat(0.05), speed=20.0, duration=0.02)
    np.testing.assert_allclose(data[:, 0], ref.time, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(data[:, 1], ref.contact_force[:, 0], rtol=1e-8, atol=1e-6)
    np.testing.assert_allclose(data[:, 2], ref.wheel_displacement[:, 0], rtol=1e-8, atol=1e-16)
    np.testing.assert_allclose(data[:, 3], ref.rail_displacement[:, 0], rtol=1e-8, atol=1e-16)
    np.testing.assert_allclose(data[:, 4], ref.irregularity[:, 0], rtol=1e-8, atol=1e-16)
    summary = json.loads((out / "summary.json").read_text())
    assert set(SUMMARY_KEYS) <= set(summary)
    expected = ref.summary()
    for key in SUMMARY_KEYS:
        if expected[key] is None:
            assert summary[key] is None, key
        else:
            assert summary[key] == pytest.approx(expected[key], rel=1e-12), key
    assert summary["static_load_n"] == 80e3 and summary["wheel_mass_kg"] == 500
    assert summary["peak_contact_force_n"] > 80e3 and summary["min_contact_force_n"] >= 0
    assert "peak contact force" in capsys.readouterr().err


def test_csv_profile(tmp_path):
    """A measured profile (distance_m, irregularity_m) applied as given, linearly
    interpolated and zero outside: the irregularity column at t equals the profile at
    v t (reference: numpy.interp of the file's points)."""
    profile = tmp_path / "profile.csv"
    profile.write_text("distance_m,irregularity_m\n0.0,0\n0.1,-1e-4\n0.2,0\n")
    out = tmp_path / "run"
    assert main(["impact", "two_dof", "--speed", "10", "--irregularity", "csv", "--irr", f"file={profile}",
                 "--duration", "0.03", "--out", str(out)]) == 0
    _, data = read_csv(out / "impact.csv")
    expected = np.interp(10.0 * data[:, 0], [0.0, 0.1, 0.2], [0.0, -1e-4, 0.0], left=0.0, right=0.0)
    np.testing.assert_allclose(data[:, 4], expected, atol=1e-13)


@pytest.mark.parametrize("args, culprit", [
    (["two_dof", "--speed", "0"], "speed"),
    (["two_dof", "--speed", "-3"], "speed"),
    (["two_dof", "--speed", "30", "--param", "wheel_mass=0"], "wheel_mass"),
    (["two_dof", "--speed", "30", "--param", "static_wheel_load=-1"], "static_wheel_load"),
    (["two_dof", "--speed", "30", "--param", "wheel_mass=heavy"], "wheel_mass"),
    (["two_dof", "--speed", "30", "--irregularity", "flat", "--irr", "length=1.5"], "length"),
    (["two_dof", "--speed", "30", "--irregularity", "square"], "square"),
    (["two_dof", "--speed", "30", "--irregularity", "flat", "--irr", "lenght=0.05"], "lenght"),
    (["two_dof", "--speed", "30", "--irregularity", "flat"], "length"),
    (["two_dof", "--speed", "30", "--irr", "length=0.05"], "--irregularity"),
    (["two_dof", "--speed", "30", "--time-step", "1e-3"], "time_step"),
    (["two_dof", "--speed", "30", "--param", "rail_wheel_mass=1"], "rail_wheel_mass"),
    (["two_dof", "--speed", "30", "--duration", "-1"], "duration"),
    (["analytical_discrete", "--speed", "30"], "analytical"),
    (["no_such_model", "--speed", "30"], "no_such_model"),
    (["fe2d", "--speed", "30", "--option", "n_sleepers=2"], "n_sleepers"),
    (["two_dof", "--speed", "30", "--load-position", "midspan"], "load position"),
])
def test_refusals(tmp_path, capsys, args, culprit):
    out = tmp_path / "run"
    assert main(["impact", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("trackcore: error: ") and "\n" not in err and culprit in err, err
    assert not out.exists()                    # nothing half-written


@pytest.mark.parametrize("text, culprit", [
    ("distance_m,height\n0,0\n0.1,0\n", "irregularity_m"),
    ("distance_m,irregularity_m\n0,0\n0.1,abc\n", "abc"),
    ("", "empty"),
])
def test_bad_profile_csv(tmp_path, capsys, text, culprit):
    profile = tmp_path / "p.csv"
    profile.write_text(text)
    out = tmp_path / "run"
    assert main(["impact", "two_dof", "--speed", "10", "--irregularity", "csv", "--irr", f"file={profile}",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("trackcore: error: ") and "\n" not in err and culprit in err, err
    assert not out.exists()


def test_existing_output_folder_keeps_its_files_on_failure(tmp_path):
    """A failed run into an existing folder leaves what was there and adds nothing."""
    out = tmp_path / "run"
    out.mkdir()
    (out / "keep.txt").write_text("x")
    assert main(["impact", "two_dof", "--speed", "0", "--out", str(out)]) == 2
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


@pytest.mark.slow
def test_wheelset_columns_per_side(tmp_path):
    """A two-rail model carries a wheelset: every column but time per side, _left/_right,
    and a rounded flat on both wheels gives the same force on both sides (the track is
    symmetric, so the left and right histories agree)."""
    out = tmp_path / "run"
    assert main(["impact", "fe3d_rigid_sleeper", "--speed", "20", "--irregularity", "rounded_flat",
                 "--irr", "length=0.06", "depth=2e-4", "--option", "n_sleepers=21", "elements_per_span=4",
                 "--load-position", "midspan", "--duration", "0.015",
                 "--out", str(out)]) == 0
    header, data = read_csv(out / "impact.csv")
    cols = header.split(",")
    assert cols == ["time_s"] + [f"{c}_{s}" for s in ("left", "right") for c in HEADER.split(",")[1:]]
    np.testing.assert_allclose(data[:, 1], data[:, 5], rtol=1e-6, atol=1e-3)
    assert json.loads((out / "summary.json").read_text())["peak_contact_force_n"] > 100e3

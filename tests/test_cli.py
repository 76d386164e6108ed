"""The ``trackcore`` command line: output format, that it passes parameters and options
through to the library, and its misuse errors (one stderr line, exit status 2).

The CLI is a thin wrapper, so the reference for its numbers is the library call it
wraps (:func:`trackcore.registry.receptance`): the CSV must carry those values to the
10 significant digits it prints (rtol 1e-9).  The physics of those values is tested
against the analytical solutions in the model tests.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from trackcore import registry
from trackcore.cli import main
from trackcore.parameters import TrackParameters
from trackcore.studies.common import RECEPTANCE_COLUMNS
from trackcore.system import log_frequencies

HEADER = "frequency_hz,real,imag,magnitude,phase_deg"
SMALL_FE = ["--option", "n_sleepers=17", "elements_per_span=2"]


def read_csv(path_or_text) -> tuple[str, np.ndarray]:
    text = Path(path_or_text).read_text() if isinstance(path_or_text, Path) else path_or_text
    lines = [line for line in text.strip().splitlines() if not line.startswith("#")]   # what it was made with
    return lines[0], np.array([[float(v) for v in line.split(",")] for line in lines[1:]])


def receptance_from(data: np.ndarray) -> np.ndarray:
    return data[:, 1] + 1j * data[:, 2]


def test_csv_header_shape_and_columns(tmp_path):
    """Header exactly as specified; one row per log-spaced frequency; magnitude and
    phase columns consistent with real/imag; values = the library's (rtol 1e-9)."""
    out = tmp_path / "h.csv"
    assert main(["receptance", "two_dof", "--f-min", "20", "--f-max", "500", "--points", "25",
                 "--csv", str(out)]) == 0
    header, data = read_csv(out)
    assert header == HEADER == ",".join(RECEPTANCE_COLUMNS)
    assert data.shape == (25, 5)
    f = log_frequencies(20, 500, 25)
    np.testing.assert_allclose(data[:, 0], f, rtol=1e-9)
    h = receptance_from(data)
    np.testing.assert_allclose(h, registry.receptance("two_dof", None, f), rtol=1e-9)
    np.testing.assert_allclose(data[:, 3], np.abs(h), rtol=1e-8)
    np.testing.assert_allclose(data[:, 4], np.degrees(np.angle(h)), atol=1e-6)
    assert np.all(data[:, 4] <= 0) and np.all(data[:, 4] >= -180)   # passive driving point


def test_default_prints_csv_to_stdout(capsys):
    """Without --csv the CSV goes to stdout; default grid 10 Hz-2 kHz, 400 points."""
    assert main(["receptance", "analytical_continuous"]) == 0
    header, data = read_csv(capsys.readouterr().out)
    assert header == HEADER
    assert data.shape == (400, 5)
    assert data[0, 0] == pytest.approx(10.0) and data[-1, 0] == pytest.approx(2000.0)


def test_param_is_passed_to_the_model(capsys):
    """--param railpad_stiffness doubles k_p: the CSV equals the library with that
    parameter (rtol 1e-9) and differs from the default track."""
    argv = ["receptance", "two_dof", "--points", "8"]
    main(argv)
    _, default = read_csv(capsys.readouterr().out)
    main(argv + ["--param", "railpad_stiffness=390e6", "sleeper_mass=300"])
    _, stiff = read_csv(capsys.readouterr().out)
    p = TrackParameters(railpad_stiffness=390e6, sleeper_mass=300.0)
    expected = registry.receptance("two_dof", p, log_frequencies(10, 2000, 8))
    np.testing.assert_allclose(receptance_from(stiff), expected, rtol=1e-9)
    assert np.max(np.abs(receptance_from(stiff) - receptance_from(default)) / np.abs(expected)) > 0.01


def test_option_and_load_position_are_passed(capsys):
    """--option n_sleepers / elements_per_span and --load-position midspan reach fe2d:
    the CSV equals registry.receptance with those options (rtol 1e-9)."""
    main(["receptance", "fe2d", "--points", "6", *SMALL_FE, "--load-position", "midspan"])
    _, data = read_csv(capsys.readouterr().out)
    f = log_frequencies(10, 2000, 6)
    expected = registry.receptance("fe2d", None, f, n_sleepers=17, elements_per_span=2, load_position="midspan")
    np.testing.assert_allclose(receptance_from(data), expected, rtol=1e-9)
    above = registry.receptance("fe2d", None, f, n_sleepers=17, elements_per_span=2)
    assert np.max(np.abs(expected - above) / np.abs(above)) > 0.01   # mid-span differs from above a sleeper


def test_load_case_and_analytical_load_position(capsys):
    """--load names a registry load case; --load-position works for analytical_discrete."""
    assert main(["receptance", "fe2d", "--points", "3", *SMALL_FE, "--load", "single"]) == 0
    capsys.readouterr()
    assert main(["receptance", "analytical_discrete", "--points", "5", "--load-position", "midspan"]) == 0
    _, data = read_csv(capsys.readouterr().out)
    expected = registry.receptance("analytical_discrete", None, log_frequencies(10, 2000, 5), load_position="midspan")
    np.testing.assert_allclose(receptance_from(data), expected, rtol=1e-9)


def test_plot_is_written(tmp_path):
    """--plot writes a PNG file (checked by its signature)."""
    png = tmp_path / "h.png"
    assert main(["receptance", "two_dof", "--points", "20", "--csv", str(tmp_path / "h.csv"), "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_csv_and_plot_record_parameters_and_options(tmp_path, capsys):
    """The CSV's comment lines (before the header) name the model, every parameter that
    differs from Table 1 and every option's value; the plot title says the same."""
    out = tmp_path / "h.csv"
    assert main(["receptance", "fe2d", "--points", "3", *SMALL_FE, "--param", "railpad_stiffness=3e8",
                 "--csv", str(out), "--plot", str(tmp_path / "h.png")]) == 0
    comments = [line for line in out.read_text().splitlines() if line.startswith("#")]
    assert "receptance fe2d" in comments[0]
    assert comments[1] == "# parameters: railpad_stiffness=3e+08; others Table 1 defaults"
    assert "n_sleepers=17" in comments[2] and "elements_per_span=2" in comments[2] and "ends=free" in comments[2]
    from trackcore.cli import _description

    lines = _description(registry.get_model("fe2d"), TrackParameters(railpad_stiffness=3e8),
                         dict(n_sleepers=17, elements_per_span=2), None)
    assert [f"# {line}" for line in lines] == comments


def test_parameters_lists_ranges_and_the_loss_factor_rule(capsys):
    """`trackcore parameters`: each line has the range and its reason; a loss factor
    given alone replaces that layer's default dashpot, and the listing says so."""
    assert main(["parameters"]) == 0
    out = capsys.readouterr().out.splitlines()
    pad = next(line for line in out if line.startswith("railpad_loss_factor="))
    assert "replaces the default railpad dashpot" in pad and "range [0, 10]" in pad
    assert all("range [" in line for line in out)


def test_study_progress_names_each_study_with_elapsed_time(monkeypatch, capsys, tmp_path):
    """`trackcore study all` prints, on stderr, which study runs (i/n), its progress lines
    and when each is done, all with the elapsed time (run_study replaced by a stub: the
    studies themselves are tested in test_studies)."""
    import trackcore.studies as studies

    def fake(name, out, progress):
        progress("working")
        return type("Out", (), {"files": [out / f"{name}.csv"]})()

    monkeypatch.setattr(studies, "run_study", fake)
    assert main(["study", "all", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err.splitlines()
    n = len(studies.study_names())
    assert sum(f"study {i}/{n} " in line for line in err for i in range(1, n + 1)) == n
    assert all(line.startswith("[") and " s]" in line for line in err)
    assert sum("done in" in line for line in err) == n and any("working" in line for line in err)


def test_models_lists_the_registry(capsys):
    """`trackcore models` names every registered model and fe2d's options with defaults."""
    assert main(["models"]) == 0
    out = capsys.readouterr().out
    for name in registry.model_names():
        assert name in out
    assert "n_sleepers=67" in out and "ends=free" in out


@pytest.mark.parametrize("argv, needle", [
    (["receptance", "no_such_model"], "no_such_model"),
    (["receptance", "two_dof", "--param", "rail_colour=3"], "rail_colour"),
    (["receptance", "fe2d", "--option", "n_ties=5"], "n_ties"),
    (["receptance", "fe2d", "--param", "railpad_stiffness=-1"], "railpad_stiffness"),
    (["receptance", "fe2d", "--param", "railpad_stiffness=abc"], "abc"),
    (["receptance", "fe2d", "--param", "sleeper_mass=nan"], "sleeper_mass"),
    (["receptance", "two_dof", "--load-position", "midspan"], "two_dof"),
    (["receptance", "fe2d", "--option", "ends=clamped", "n_sleepers=17"], "clamped"),
    (["receptance", "fe2d", "--option", "n_sleepers=four"], "four"),
    (["receptance", "fe2d", "--option", "n_sleepers=4"], "n_sleepers"),
    (["receptance", "analytical_discrete", "--option", "load_position=edge"], "edge"),
    (["receptance", "fe2d", "--load", "left"], "left"),
    (["receptance", "two_dof", "--f-min", "100", "--f-max", "10"], "f_min"),
    (["receptance", "two_dof", "--param", "railpad_stiffness"], "railpad_stiffness"),
    (["receptance", "two_dof", "--points", "many"], "many"),
    (["study", "table99", "--out", "x"], "table99"),
    (["frobnicate"], "frobnicate"),
    # values that gave tracebacks, NaN rows, non-passive results or ran without bound
    (["receptance", "two_dof", "--f-max", "1e300", "--points", "20"], "1e+300 Hz"),
    (["receptance", "fe2d", "--param", "sleeper_spacing=1e300", "--option", "n_sleepers=21"], "sleeper_spacing"),
    (["receptance", "fe2d", "--option", "n_sleepers=100001"], "n_sleepers"),
    (["receptance", "fe3d_flexible_sleeper", "--option", "elements_per_span=100000"], "elements_per_span"),
    (["receptance", "two_dof", "--points", "10000000"], "10000000"),
    (["receptance", "two_dof", "--plot", "x.txt"], "x.txt"),
    (["receptance", "analytical_continuous", "--param", "sleeper_mass=1e300"], "sleeper_mass"),
    (["receptance", "analytical_continuous", "--param", "railpad_stiffness=1e300"], "railpad_stiffness"),
    (["receptance", "two_dof", "--param", "railpad_stiffness=1e300"], "railpad_stiffness"),
    (["receptance", "fe2d", "--param", "railpad_damping=1e300"], "railpad_damping"),
    (["receptance", "fe3d_ballast", "--option", "n_sleepers=1001", "footprint_elements=32"], "dofs and ~"),
    (["receptance", "two_dof", "--csv", "no/such/folder/x.csv"], "no/such/folder"),
    (["receptance", "analytical_discrete", "--param", "rail_second_moment=1e-9"], "rail_second_moment"),
    (["fit-ends", "two_dof"], "two_dof"),
    (["fit-ends", "fe2d", "--option", "ends=free"], "ends=free"),
    (["fit-ends", "fe3d_ballast", "--option", "n_sleepers=9"], "Model 5"),
    (["fit-ends", "fe2d", "--param", "railpad_stiffness=-1"], "railpad_stiffness"),
])
def test_misuse_gives_one_line_and_status_2(argv, needle, capsys, tmp_path, monkeypatch):
    """Each misuse: exit status 2, nothing on stdout, exactly one stderr line that
    names the offending name or value, and no traceback."""
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert needle in lines[0] and lines[0].startswith("trackcore: error:")
    assert captured.out == ""


def test_fit_ends_reports_a_shipped_network(capsys):
    """Table 1's Model 2, 9 sleepers: the shipped network (no fit), its least decaying
    mode (reference: slowest_band_mode of the model built here) and its |H| error against
    the exact semi-infinite ends, each load position outside and inside the band: within
    the 3 % the shipped networks meet (docs/end_networks.md)."""
    from trackcore import end_networks

    assert main(["fit-ends", "fe2d", "--option", "n_sleepers=9"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert "shipped with trackcore" in out[0] and "fe2d end network" in out[0]
    system = registry.build_system("fe2d", TrackParameters(), n_sleepers=9, ends="semi_infinite_network")
    hz, decay = end_networks.slowest_band_mode(system)
    assert f"{hz:.1f} Hz, decay rate {decay:.3g} 1/s" in out[1]
    rows = [line for line in out if line.startswith("  load ")]
    assert len(rows) == 2
    for row in rows:
        outside, inside = (float(x) for x in re.findall(r"([0-9.]+) %", row))
        assert 0 < outside < 3 and 0 < inside < 3, row


def _console_script() -> list[str]:
    exe = Path(sys.executable).with_name("trackcore")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("trackcore")
    if found is None:
        pytest.skip("trackcore console script not installed")
    return [found]


@pytest.mark.slow
def test_console_script_subprocess(tmp_path):
    """The installed console script runs: CSV on stdout with the header; a bad value
    exits 2 with one stderr line and no traceback; `python -m trackcore` works too."""
    env = dict(os.environ)          # as a user runs it: trackcore chooses its BLAS threads itself
    ok = subprocess.run(_console_script() + ["receptance", "two_dof", "--points", "4"],
                        capture_output=True, text=True, env=env, timeout=120)
    assert ok.returncode == 0, ok.stderr
    data_lines = [line for line in ok.stdout.splitlines() if not line.startswith("#")]
    assert data_lines[0] == HEADER and len(data_lines) == 5
    bad = subprocess.run(_console_script() + ["receptance", "fe2d", "--param", "railpad_stiffness=-1"],
                         capture_output=True, text=True, env=env, timeout=120)
    assert bad.returncode == 2
    assert len(bad.stderr.strip().splitlines()) == 1 and "Traceback" not in bad.stderr
    assert "railpad_stiffness" in bad.stderr and "-1" in bad.stderr
    mod = subprocess.run([sys.executable, "-m", "trackcore", "models"], capture_output=True, text=True,
                         env=env, timeout=120)
    assert mod.returncode == 0 and "fe2d" in mod.stdout

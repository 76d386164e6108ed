"""Native FMUs of the short Models 2-4 with fitted passive end networks
(ends='semi_infinite_network'), identified through fmpy and compared with the infinite
track -- Model 2: the exact discrete analytical receptance
(trackcore.analytical.discrete_receptance); Models 3-4: the infinite FE track of the same
model (its exact Floquet ends) -- and with the model's own frequency response (the full
M, C, K with the networks, no reduction).

Excitation as in test_fmu_identification.py (trackcore.fmu_validation.identify: periodic
multisine, h = 2e-5 s, lines every 5 Hz, 20 Hz - 2 kHz).

The pythonfmu FMUs carry the shipped networks and read fitted ones from the cache
folder; they never fit one inside the host (a fit takes tens of minutes): they refuse,
through the FMI status and the logger, naming the `trackcore fit-ends` command that
fits it."""
from __future__ import annotations

import zipfile

import numpy as np
import pytest

from trackcore import analytical, end_networks, registry
from trackcore.cli import main
from trackcore.parameters import TrackParameters

from fmu_children import try_initialise
from fmu_helpers import KINDS, ROOT, load_build_fmus, run_in_child

SHORT = dict(n_sleepers=9, elements_per_span=8, ends="semi_infinite_network")
FMI_FATAL = 4


def test_pythonfmu_fmus_carry_the_package_data(fmus):
    """build_fmus bundles pyproject.toml's package data with the sources, the shipped
    end networks included, and FE2DTrack.fmu with them builds its short model with
    network ends from them."""
    tomllib = pytest.importorskip("tomllib")
    build_fmus = load_build_fmus()
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]
    declared = {"/".join(module.split(".")[1:] + [pattern]) for module, patterns in data.items()
                for pattern in patterns}
    assert declared == set(build_fmus.PACKAGE_DATA)
    with zipfile.ZipFile(fmus["FE2DTrack"]) as z:
        carried = {name.rsplit("/", 1)[-1] for name in z.namelist() if "/end_network_fits/" in name}
    shipped = {f.name for f in (ROOT / "trackcore" / "end_network_fits").glob("*.npz")}
    assert shipped and carried == shipped
    r = run_in_child(try_initialise, fmus["FE2DTrack"], SHORT)
    assert r["failed"] is None and r["n_states"] > 0, r["messages"]
    assert any("end networks shipped with trackcore" in m for _, m in r["messages"]), r["messages"]


def test_pythonfmu_fmu_refuses_to_fit_and_reads_a_network_fitted_outside(fmus, tmp_path, monkeypatch, capsys):
    """Parameters with no network: initialisation fails at once (fmi2Fatal, pythonfmu's
    only failure status for fmi2ExitInitializationMode) with a logged error naming the
    parameter and the `trackcore fit-ends` command; that command fits the network into
    the cache folder (shortened fit stages here, seconds instead of tens of minutes, the
    file given the name the full fit would have), after which the same FMU initialises
    with it."""
    monkeypatch.setenv("TRACKCORE_CACHE", str(tmp_path))
    values = dict(n_sleepers=5, elements_per_span=2, ends="semi_infinite_network", railpad_stiffness=3.0e8)
    refused = run_in_child(try_initialise, fmus["FE2DTrack"], values)
    assert refused["failed"] == "fmi2ExitInitializationMode" and refused["status"] == FMI_FATAL
    errors = [m for s, m in refused["messages"] if s >= 3]
    command = "trackcore fit-ends fe2d --param railpad_stiffness=300000000.0 --option n_sleepers=5 elements_per_span=2"
    assert any("railpad_stiffness=300000000.0" in m and command in m for m in errors), refused["messages"]
    assert not list(tmp_path.glob("*.npz"))

    with monkeypatch.context() as short_fit:
        for name, value in (("FIT_ITERATIONS", 3), ("FIT_STAGES", ((1, 3),)), ("BAND_STAGE", (1, 3))):
            short_fit.setattr(end_networks, name, value)
        argv = command.split()[1:]
        capsys.readouterr()
        assert main(argv) == 0
        printed = capsys.readouterr()
        assert printed.err.count("end network fit for model 'fe2d' with railpad_stiffness=300000000.0") == 3
        assert f"fitted now and written to the cache folder {tmp_path}" in printed.out
        (fitted,) = tmp_path.glob("*.npz")
        key = registry.build_system("fe2d", TrackParameters(railpad_stiffness=3.0e8),
                                    **{k: v for k, v in values.items() if k != "railpad_stiffness"}
                                    ).info["end_network_key"]
    full_name = end_networks.fit_file_name(key)
    assert fitted.name != full_name
    fitted.rename(tmp_path / full_name)
    r = run_in_child(try_initialise, fmus["FE2DTrack"], values)
    assert r["failed"] is None and r["n_states"] > 0, r["messages"]
    assert any("end networks read from the cache folder" in m for _, m in r["messages"]), r["messages"]


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_fmu_of_the_short_model_with_network_ends(kind, track_fmu):
    """Identified H of FE2DTrack with the short model's options (the pythonfmu FMU with
    them as start values, the native twin exported with them): within 2 % (complex) of
    the model's own full frequency response (reduction + identification error, the FMUs'
    criterion) and, by magnitude, within the 3 % goal of the analytical receptance from
    20 Hz to 2 kHz, the 890-1030 Hz band included.  The networks are shipped with the
    package."""
    pytest.importorskip("fmpy")
    from trackcore.fmu_validation import identify

    p = TrackParameters()
    path, start = track_fmu(kind, "FE2DTrack", SHORT)
    res = identify(path, model="fe2d", step_size=2e-5, frequency_resolution=5.0, transient_periods=12,
                   start_values=start)
    f, h = res["frequencies"], res["receptance"]
    keep = (f >= 20) & (f <= 2000)
    f, h = f[keep], h[keep]
    own = registry.receptance("fe2d", p, f, **SHORT)
    e_own = np.abs(h - own) / np.abs(own)
    assert e_own.max() < 0.02, (f[e_own.argmax()], e_own.max())
    ref = analytical.discrete_receptance(p, f)
    err = np.abs(np.abs(h) - np.abs(ref)) / np.abs(ref)
    assert err.max() < 0.03, (f[err.argmax()], err.max())


@pytest.mark.slow
@pytest.mark.parametrize("model", ["fe3d_rigid_sleeper", "fe3d_flexible_sleeper"])
def test_native_fmu_of_a_short_two_rail_model_with_network_ends(model, tmp_path):
    """Models 3-4, 9 sleepers, a symmetric and an antisymmetric network per end: the
    exported FMU identified under equal wheel loads and under a left-rail load, within
    2 % (complex) of the model's own full frequency response and, by magnitude, within
    the 3 % goal of the infinite FE track of the same model (ends='semi_infinite', the
    exact Floquet ends) from 20 Hz to 2 kHz, the 890-1030 Hz band included."""
    pytest.importorskip("fmpy")
    from trackcore.export import export_model
    from trackcore.fmu_validation import identify

    p = TrackParameters()
    path, _ = export_model(model, p, SHORT, out=tmp_path / "Short.fmu")
    for case in ("symmetric", "left"):
        res = identify(path, model=model, step_size=2e-5, frequency_resolution=5.0, transient_periods=12,
                       load_case=case)
        f, h = res["frequencies"], res["receptance"]
        keep = (f >= 20) & (f <= 2000)
        f, h = f[keep], h[keep]
        own = registry.receptance(model, p, f, load_case=case, **SHORT)
        e_own = np.abs(h - own) / np.abs(own)
        assert e_own.max() < 0.02, (case, f[e_own.argmax()], e_own.max())
        ref = registry.receptance(model, p, f, load_case=case, **dict(SHORT, ends="semi_infinite"))
        err = np.abs(np.abs(h) - np.abs(ref)) / np.abs(ref)
        assert err.max() < 0.03, (case, f[err.argmax()], err.max())

"""Fixtures of the native-FMU tests: the state spaces of Model 1 (two_dof, exact) and
Model 2 (fe2d, reduced as its pythonfmu FMU reduces it, default parameters) and a
synthetic two-input model, and their FMI 2 and FMI 3 native FMUs, exported once per
session with the system C compiler."""
from __future__ import annotations

import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
for folder in (HERE, HERE.parent / "fmu"):
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))

from export_helpers import model_variables, synthetic_state_space, units  # noqa: E402

IDENTIFIERS = {"two_dof": "TwoDofTrack", "fe2d": "FE2DTrack", "synthetic": "SyntheticTrack"}


@dataclass
class ExportedModel:
    """A model ready to export: state space, variables, provenance, parameter values."""

    model: str
    state_space: object
    variables: list
    provenance: dict
    parameter_values: dict


@dataclass
class NativeFmu:
    """An exported native FMU."""

    model: str
    fmi_version: int
    path: Path
    identifier: str
    source: ExportedModel


@pytest.fixture(scope="session")
def exported_models() -> dict[str, ExportedModel]:
    from trackcore import registry
    from trackcore.export.model import parameter_values, provenance, reduced_state_space
    from trackcore.parameters import TrackParameters

    out = {}
    for model in ("two_dof", "fe2d"):
        params, options = TrackParameters(), registry.parse_options(model)
        ss = reduced_state_space(model, params, options)
        variables = model_variables(model)
        out[model] = ExportedModel(model, ss, variables,
                                   provenance(model, params, options, ss, f_max=2000.0, tolerance=0.01),
                                   parameter_values(variables, params, options, f_max=2000.0, tolerance=0.01))
    ss, variables = synthetic_state_space()
    out["synthetic"] = ExportedModel("synthetic", ss, variables, {"model": "synthetic"}, {})
    return out


@pytest.fixture(scope="session")
def native_fmus(exported_models, tmp_path_factory) -> dict[tuple[str, int], NativeFmu]:
    """(model, FMI version) -> NativeFmu for two_dof, fe2d and synthetic, FMI 2 and 3."""
    from trackcore.export import export_fmu

    folder = tmp_path_factory.mktemp("native-fmus")
    out = {}
    for model, m in exported_models.items():
        for version in (2, 3):
            ident = IDENTIFIERS[model]
            path = export_fmu(m.state_space, m.variables, model_identifier=ident,
                              description=f"test export of {model}", provenance=m.provenance,
                              parameter_values=m.parameter_values, units=units(), fmi_version=version,
                              out=folder / f"{ident}-fmi{version}.fmu")
            out[model, version] = NativeFmu(model, version, path, ident, m)
    return out


HOSTS = Path(__file__).resolve().parents[1] / "fmu" / "native_host"


@pytest.fixture(scope="session")
def hosts(tmp_path_factory):
    """The C hosts of tests/fmu/native_host (no Python in the process), compiled: {FMI version: executable}."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("needs a C compiler for the C host")
    folder = tmp_path_factory.mktemp("hosts")
    out = {}
    for version in (2, 3):
        exe = folder / f"fmi{version}_stream_host"
        subprocess.run([cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-o", str(exe),
                        str(HOSTS / f"fmi{version}_stream_host.c"), "-ldl", "-lm"], check=True)
        out[version] = exe
    return out

"""Fixtures of the fmpy-driven FMU tests: the FMUs are built once per test session (with
``build_fmus.build``, exactly as ``python build_fmus.py`` does) into a temporary folder."""
from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

from fmu_helpers import load_build_fmus, run_in_child  # noqa: E402,F401


class LazyFmus(Mapping):
    """name -> path of each FMU (TwoDofTrack, FE2DTrack, ...), each built with
    ``build_fmus.build`` (exactly as ``python build_fmus.py`` does) the first time a test
    asks for it: a quick run that needs only the small FMUs does not build Model 5's."""

    def __init__(self, dest: Path):
        self._build_fmus = load_build_fmus()
        self.dest = dest
        self._names = [self._build_fmus._slave_class(p).__name__ for p in self._build_fmus.fmu_scripts()]
        self._paths: dict[str, str] = {}

    def __getitem__(self, name: str) -> str:
        if name not in self._names:
            raise KeyError(name)
        if name not in self._paths:
            (built,) = self._build_fmus.build(self.dest, [name])
            self._paths[name] = str(built.path)
        return self._paths[name]

    def __iter__(self):
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """The FMUs by name (:class:`LazyFmus`), built once per session when first used.
    The reduced-model cache (FE3DBallastTrack ships the reduced model of its defaults,
    made at build time) is the session's fresh folder (``session_reduced_model_cache`` in
    tests/conftest.py), so the build reduces it from scratch."""
    return LazyFmus(tmp_path_factory.mktemp("fmus"))


class LazyNativeFmus:
    """The native (compiled C, ``trackcore.export``) twins of the pythonfmu FMUs, exported
    on first use per (FMU class name, options, FMI version) with the default parameters
    and those options fixed, model identifier = the class name, as ``build_fmus.py``
    exports them."""

    def __init__(self, dest: Path):
        build_fmus = load_build_fmus()
        self.models = {name: model for name, model, _ in build_fmus.native_models()}
        self.dest = dest
        self._paths: dict = {}

    def get(self, name: str, options: dict | None = None, fmi_version: int = 2) -> str:
        from trackcore.export import export_model

        key = (name, tuple(sorted((options or {}).items())), fmi_version)
        if key not in self._paths:
            tag = "_".join(f"{k}-{v}" for k, v in sorted((options or {}).items()))
            out = self.dest / f"{name}{'_' + tag if tag else ''}_fmi{fmi_version}.fmu"
            path, _ = export_model(self.models[name], None, options, out=out, fmi_version=fmi_version,
                                   model_identifier=name)
            self._paths[key] = str(path)
        return self._paths[key]


@pytest.fixture(scope="session")
def native_twins(fmus, tmp_path_factory):
    """:class:`LazyNativeFmus` (shares the session's reduced-model cache with ``fmus``)."""
    return LazyNativeFmus(tmp_path_factory.mktemp("native-fmus"))


@pytest.fixture(scope="session")
def track_fmu(fmus, native_twins):
    """track_fmu(kind, name, options) -> (FMU path, start values to set): the pythonfmu
    FMU with the options as start values, or the native twin exported with them."""

    def get(kind: str, name: str, options: dict | None = None):
        if kind == "pythonfmu":
            return fmus[name], (dict(options) if options else None)
        return native_twins.get(name, options), None

    return get

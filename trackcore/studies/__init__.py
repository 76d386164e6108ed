"""The paper's tables and figures, reproduced: one module per study, one registry.

``STUDIES`` maps a study name (``trackcore study NAME --out DIR``) to a
:class:`~trackcore.studies.common.Study` whose ``run(out_dir, progress)`` writes
``NAME.csv``, ``NAME.png`` and ``NAME.md`` into ``out_dir``.  To add a study: write
``trackcore/studies/<name>.py`` defining ``STUDY = Study(name, title, run)`` and add
the module to :data:`_MODULES` below; the CLI and the tests find it here.  Studies hold
no physics: they ask :mod:`trackcore.registry` for receptances and compare them.
"""
from __future__ import annotations

import importlib
from pathlib import Path

from ..parameters import ParameterError
from .common import Progress, Study, StudyOutput, quiet

__all__ = ["Study", "StudyOutput", "STUDIES", "register", "study_names", "get_study", "run_study"]

#: Study modules, in the order ``trackcore study all`` runs them.
_MODULES = ("table3", "table4", "figure5", "two_dof_mass", "figure6", "figure7", "figure8", "figure9",
            "impact_models")

STUDIES: dict[str, Study] = {}


def register(study: Study) -> Study:
    """Add a study to the registry (names are unique; 'all' is reserved)."""
    if study.name in STUDIES or study.name == "all":
        raise ValueError(f"study {study.name!r} registered twice or reserved")
    STUDIES[study.name] = study
    return study


for _name in _MODULES:
    register(importlib.import_module(f"{__name__}.{_name}").STUDY)


def study_names() -> list[str]:
    """Registered study names, in registration order."""
    return list(STUDIES)


def get_study(name: str) -> Study:
    """The :class:`Study` called ``name``; unknown names raise ParameterError."""
    try:
        return STUDIES[name]
    except KeyError:
        raise ParameterError(f"unknown study {name!r}; known: {', '.join(STUDIES)}, all") from None


def run_study(name: str, out_dir, progress: Progress = quiet) -> StudyOutput:
    """Run study ``name`` writing into ``out_dir`` (created if missing)."""
    study = get_study(name)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return study.run(out, progress)

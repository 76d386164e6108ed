"""README's "Library in five lines" runs as written (the examples-as-tests habit of
scikit-fem): the block executes and its results have the shapes and properties the
comments promise."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import scipy.sparse as sp

README = Path(__file__).resolve().parents[1] / "README.md"


def _library_block() -> str:
    text = README.read_text()
    section = text[text.index("## Library in five lines"):]
    match = re.search(r"```python\n(.*?)```", section, re.S)
    assert match, "README has no python block under 'Library in five lines'"
    return match.group(1)


def test_readme_library_block_runs():
    """Reference: the README's own comments (SI units; h complex of shape (400,) with
    the passive sign Im(H) <= 0; sparse matrices; a stable reduced state space)."""
    namespace: dict = {}
    exec(compile(_library_block(), str(README), "exec"), namespace)
    h, system, ss = namespace["h"], namespace["system"], namespace["ss"]
    assert h.shape == (400,) and np.iscomplexobj(h) and np.all(h.imag <= 0)
    for name in ("mass", "damping", "stiffness"):
        assert sp.issparse(getattr(system, name))
    assert isinstance(system.input_matrix, np.ndarray) and isinstance(system.output_matrix, np.ndarray)
    assert ss.n_states > 0 and ss.info["max_pole_real_part"] < 0


def test_readme_export_block_runs(tmp_path, monkeypatch):
    """README's native-FMU library call runs as written (in a temporary folder) and
    writes what its comment says: an FMI 3.0 FMU with the parameter and option given
    (reference: the model description fmpy reads) and the two timings in seconds."""
    from fmpy import read_model_description

    text = README.read_text()
    section = text[text.index("### Native FMUs"):]
    match = re.search(r"```python\n(.*?)```", section, re.S)
    assert match, "README has no python block under 'Native FMUs'"
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(match.group(1), str(README), "exec"), namespace)
    md = read_model_description(str(namespace["path"]))
    start = {v.name: v.start for v in md.modelVariables}
    assert md.fmiVersion == "3.0" and float(start["railpad_stiffness"]) == 585e6 and start["ends"] == "absorbing"
    assert set(namespace["timings"]) == {"state_space_s", "export_s"}

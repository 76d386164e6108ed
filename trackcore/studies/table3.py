"""Table 3 of the paper (Section 3.1.2): Model 2's difference of receptance magnitude
from the analytical (discrete-support) solution against the number of rail elements
per sleeper span n, at the paper's ten frequencies; load above the middle sleeper,
67 sleepers (42.9 m), free rail ends.

Reference: :func:`trackcore.analytical.discrete_receptance` (exact, Floquet), through
the registry as ``analytical_discrete``.  Beside the paper's n = 1, 2, 4, 6, 8 the
study adds n = 12 (Figure 5's mesh) and 16, and a length check (the same meshes on
135 sleepers, 87.1 m) that tells a discretisation error (independent of length) from
an end reflection (changes with length).  Each is computed with the default rail element
and with the IIE (``rail_element``), the element of the first edition of these tables.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from .. import registry
from ..parameters import TrackParameters
from .common import (Progress, Study, StudyOutput, magnitude_difference_percent, markdown_table, new_figure,
                     quiet, save_figure, write_csv, write_markdown)

#: The paper's Table 3 frequencies [Hz].
FREQUENCIES_HZ = (50.0, 100.0, 200.0, 300.0, 400.0, 500.0, 800.0, 1000.0, 2000.0, 3000.0)
#: The paper's wavelength row [m].
PAPER_WAVELENGTH_M = (6.4, 4.5, 3.2, 2.6, 2.3, 2.0, 1.6, 1.4, 1.0, 0.8)
#: The paper's Table 3: n -> |difference| [%] at :data:`FREQUENCIES_HZ`.
PAPER_DIFFERENCE_PCT = {
    1: (3.6, 4.5, 6.6, 5.1, 17.8, 46.4, 92.1, 98.1, 44.6, 63.1),
    2: (0.7, 0.9, 1.4, 1.1, 1.6, 2.5, 3.0, 153.7, 68.8, 19.5),
    4: (0.0, 0.1, 0.2, 0.1, 0.2, 0.4, 0.3, 27.6, 16.0, 66.2),
    6: (0.1, 0.1, 0.0, 0.0, 0.0, 0.1, 0.5, 7.2, 7.4, 16.1),
    8: (0.1, 0.2, 0.1, 0.1, 0.1, 0.1, 0.6, 0.4, 1.5, 9.2),
}
#: Meshes of the study: the paper's and two finer ones.
ELEMENTS_PER_SPAN = (1, 2, 4, 6, 8, 12, 16)
#: Length check: these meshes again on a longer model.
LENGTH_CHECK = dict(n_sleepers=135, elements_per_span=(8, 12))
#: The rail elements of the study: the default one (None) and the IIE.
RAIL_ELEMENTS = (None, "iie")


def bending_wavelength(params: TrackParameters, frequencies_hz) -> np.ndarray:
    """Free-rail Euler-Bernoulli bending wavelength [m], the paper's eq. (4) with
    N_element = 1: lambda = (4 pi^2 EI / (m'_r f^2))^(1/4), f in Hz."""
    f = np.asarray(frequencies_hz, dtype=float)
    return (4 * np.pi**2 * params.rail_bending_stiffness / (params.rail_mass_per_length * f**2)) ** 0.25


@dataclass
class Table3Result:
    """difference_pct[i, j]: signed difference of |H| [%] of Model 2 with
    elements_per_span[i] from the analytical one at frequencies_hz[j]."""

    frequencies_hz: np.ndarray
    wavelength_m: np.ndarray
    elements_per_span: tuple[int, ...]
    n_sleepers: int
    difference_pct: np.ndarray
    analytical: np.ndarray
    rail_element: str = ""

    def row(self, n: int) -> np.ndarray:
        """Signed differences [%] of the mesh with n elements per span."""
        return self.difference_pct[self.elements_per_span.index(n)]


def compute(params: TrackParameters | None = None, *, elements_per_span: Sequence[int] = ELEMENTS_PER_SPAN,
            n_sleepers: int = 67, frequencies_hz: Sequence[float] = FREQUENCIES_HZ,
            progress: Progress = quiet, rail_element: str | None = None) -> Table3Result:
    """Differences of Model 2 (free ends, load above the middle sleeper) from the
    discrete analytical receptance at ``frequencies_hz`` [Hz] for each mesh, with
    ``rail_element`` (None: the default)."""
    params = params or TrackParameters()
    element = rail_element or registry.get_model("fe2d").options["rail_element"].default
    f = np.asarray(frequencies_hz, dtype=float)
    reference = registry.receptance("analytical_discrete", params, f, load_position="sleeper")
    rows = []
    for n in elements_per_span:
        progress(f"table3: fe2d n_sleepers={n_sleepers} elements_per_span={n} rail_element={element}")
        h = registry.receptance("fe2d", params, f, n_sleepers=n_sleepers, elements_per_span=n,
                                load_position="sleeper", ends="free", rail_element=element)
        rows.append(magnitude_difference_percent(h, reference))
    return Table3Result(f, bending_wavelength(params, f), tuple(int(n) for n in elements_per_span),
                        int(n_sleepers), np.array(rows), reference, element)


def _pct(v: float) -> str:
    return f"{abs(v):.2f}%"


def markdown(main: Table3Result, check: Table3Result | None = None, spacing: float = 0.65,
             others: Sequence[tuple[Table3Result, Table3Result | None]] = ()) -> str:
    """Markdown of the study: trackcore's rows (each rail element: ``main`` and the
    ``others``' (result, length check) pairs) beside the paper's, and the length checks."""
    f = main.frequencies_hz
    header = ["", *[f"{x:g} Hz" for x in f]]
    rows = [["wavelength, m (trackcore, eq. 4)", *[f"{x:.2f}" for x in main.wavelength_m]]]
    if tuple(f) == FREQUENCIES_HZ:
        rows.append(["wavelength, m (paper)", *[f"{x:.1f}" for x in PAPER_WAVELENGTH_M]])
    results = [main, *(o[0] for o in others)]
    for n in main.elements_per_span:
        for r in results:
            if n in r.elements_per_span:
                rows.append([f"n = {n} ({spacing / n:.3g} m) trackcore {r.rail_element}", *[_pct(v) for v in r.row(n)]])
        if n in PAPER_DIFFERENCE_PCT and tuple(f) == FREQUENCIES_HZ:
            rows.append([f"n = {n} paper", *[f"{v:.1f}%" for v in PAPER_DIFFERENCE_PCT[n]]])
    text = ["# Table 3: |difference| of receptance magnitude, Model 2 vs analytical (discrete supports)\n",
            f"Model 2: {main.n_sleepers} sleepers, free ends, load above the middle sleeper; rail elements "
            f"{', '.join(r.rail_element for r in results)} (`rail_element`; {main.rail_element} is the default); "
            f"reference: `analytical_discrete` (exact). Generated by `trackcore study table3`.\n",
            markdown_table(header, rows)]
    if check is not None:
        crow = []
        for res, chk in ((main, check), *others):
            if chk is None:
                continue
            for n in chk.elements_per_span:
                crow.append([f"n = {n}, {res.rail_element}, {res.n_sleepers} sleepers", *[_pct(v) for v in res.row(n)]])
                crow.append([f"n = {n}, {chk.rail_element}, {chk.n_sleepers} sleepers", *[_pct(v) for v in chk.row(n)]])
        text += [f"\n## Length check ({check.n_sleepers} sleepers, "
                 f"{(check.n_sleepers - 1) * spacing:.1f} m): a difference that does not change with "
                 f"length is a discretisation error\n", markdown_table(header, crow)]
    return "\n".join(text)


def plot(path, main: Table3Result, other: Table3Result | None = None) -> Path:
    """Differences [%] against frequency, trackcore (solid; ``other`` element dotted)
    and paper (dashed)."""
    fig, ax = new_figure(1, 1, size=(8.0, 5.5))
    a = ax[0, 0]
    for k, n in enumerate(main.elements_per_span):
        color = f"C{k}"
        a.loglog(main.frequencies_hz, np.maximum(np.abs(main.row(n)), 1e-3), "o-", color=color,
                 label=f"n = {n} ({main.rail_element})")
        if other is not None and n in other.elements_per_span:
            a.loglog(other.frequencies_hz, np.maximum(np.abs(other.row(n)), 1e-3), "^:", color=color, alpha=0.8,
                     label=f"n = {n} ({other.rail_element})")
        if n in PAPER_DIFFERENCE_PCT and tuple(main.frequencies_hz) == FREQUENCIES_HZ:
            a.loglog(FREQUENCIES_HZ, np.maximum(PAPER_DIFFERENCE_PCT[n], 1e-3), "s--", color=color, mfc="none",
                     alpha=0.7, label=f"n = {n} (paper)")
    a.axhline(5.0, color="k", lw=0.8, ls=":")
    a.set_xlabel("frequency [Hz]")
    a.set_ylabel("|difference of receptance magnitude| [%]")
    a.set_title("Table 3: Model 2 vs analytical (discrete), 67 sleepers, free ends; 1e-3 % = floor", fontsize="small")
    a.grid(True, which="both", alpha=0.3)
    a.legend(fontsize="x-small", ncol=2)
    return save_figure(fig, path)


def run(out_dir, progress: Progress = quiet) -> StudyOutput:
    """Compute Table 3 (and the length check) for each of :data:`RAIL_ELEMENTS` and write
    table3.csv/.png/.md to ``out_dir``.  ``data``: (main, check) of the default element,
    then (main, check) of the IIE."""
    out = Path(out_dir)
    params = TrackParameters()
    data = []
    for element in RAIL_ELEMENTS:
        data.append(compute(params, progress=progress, rail_element=element))
        data.append(compute(params, n_sleepers=LENGTH_CHECK["n_sleepers"],
                            elements_per_span=LENGTH_CHECK["elements_per_span"], progress=progress,
                            rail_element=element))
    main, check = data[0], data[1]
    header = ["frequency_hz", "wavelength_m"]
    columns = [main.frequencies_hz, main.wavelength_m]
    for res in data:
        for n in res.elements_per_span:
            header.append(f"difference_pct_n{n}_{res.n_sleepers}sleepers_{res.rail_element}")
            columns.append(res.row(n))
    for n, values in PAPER_DIFFERENCE_PCT.items():
        header.append(f"paper_abs_difference_pct_n{n}")
        columns.append(values)
    files = [write_csv(out / "table3.csv", header, columns), plot(out / "table3.png", main, data[2])]
    others = [(data[i], data[i + 1]) for i in range(2, len(data), 2)]
    text = markdown(main, check, params.sleeper_spacing, others)
    files.append(write_markdown(out / "table3.md", text))
    return StudyOutput("table3", files, text, data=tuple(data))


STUDY = Study("table3", "Table 3: Model 2 error vs elements per sleeper span", run)

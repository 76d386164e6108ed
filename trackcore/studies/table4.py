"""Table 4 of the paper (Section 3.1.3): model length against the highest frequency
at which Model 2's receptance magnitude is within 5 % of the analytical solution,
on 400 log-spaced frequencies from 10 Hz to 2 kHz, load above the middle sleeper.

Configurations (:data:`CONFIGS`): free rail ends with n = 8 elements per span as in
the paper; the absorbing end zones of ``fe2d`` (``ends="absorbing"``, its registry
defaults) where they fit, with n = 8 and with n = 16 -- the finer mesh separates the
rail discretisation error from the end reflections; and the semi-infinite track attached
at both ends (``ends="semi_infinite"``, the model's own FE track, n = 8 and 16, and
``"semi_infinite_analytical"``, the exact rail beyond the ends, n = 16: no reflections,
so the error left is the mesh's, whatever the length; ``docs/track_ends.md``).  Each with
the default rail element, and the paper's configuration and the absorbing ends also with
the IIE (``rail_element``), the element of the first edition of this table.

"Highest frequency with error < 5 %" is made precise two ways (see
:func:`highest_frequency_within`):

* f_5: the highest grid frequency f such that the error is below 5 % at *every*
  grid frequency up to and including f;
* f_5 excluding the pinned-pinned band 890-1030 Hz: the same, ignoring the grid
  frequencies in that band.  Around the pinned-pinned frequency (942 Hz for Table 1)
  bending waves on an undamped rail hardly decay, so the reflections from free ends
  do not die out over any practical length; the band is where that shows.

Reference: ``analytical_discrete`` (exact, Floquet).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np

from .. import analytical, registry
from ..parameters import ParameterError, TrackParameters
from ..system import log_frequencies
from .common import (PINNED_PINNED_BAND_HZ, Progress, Study, StudyOutput, magnitude_difference_percent,
                     markdown_table, new_figure, quiet, save_figure, write_csv, write_markdown)

#: Sleepers of the paper's five model lengths 10.4, 20.8, 28.6, 35.1, 42.9 m (L_s = 0.65 m).
N_SLEEPERS = (17, 33, 45, 55, 67)
#: The paper's Table 4: model length [m] -> maximum frequency [Hz].
PAPER_MAX_FREQUENCY_HZ = {10.4: 500.0, 20.8: 700.0, 28.6: 800.0, 35.1: 850.0, 42.9: 2000.0}
#: Error limit [%].
LIMIT_PCT = 5.0
#: (ends, elements per span[, rail element]) of the study (no element: the default); the
#: first is the paper's.
CONFIGS = (("free", 8), ("absorbing", 8), ("absorbing", 16), ("semi_infinite", 8), ("semi_infinite", 16),
           ("semi_infinite_analytical", 16), ("free", 8, "iie"), ("absorbing", 8, "iie"), ("absorbing", 16, "iie"))


def _default_element() -> str:
    return registry.get_model("fe2d").options["rail_element"].default


def highest_frequency_within(frequencies_hz, error_pct, limit_pct: float = LIMIT_PCT,
                             exclude_hz: tuple[float, float] | None = None) -> float | None:
    """Highest grid frequency f [Hz] such that |error| < ``limit_pct`` at every grid
    frequency up to and including f, ignoring grid frequencies inside the closed
    band ``exclude_hz``; None when the lowest (considered) frequency already fails.
    ``frequencies_hz`` must be increasing."""
    f = np.asarray(frequencies_hz, dtype=float)
    e = np.abs(np.asarray(error_pct, dtype=float))
    keep = np.ones(f.size, bool) if exclude_hz is None else ~((f >= exclude_hz[0]) & (f <= exclude_hz[1]))
    f, e = f[keep], e[keep]
    bad = ~(e < limit_pct)
    if not bad.any():
        return float(f[-1])
    first = int(np.argmax(bad))
    return None if first == 0 else float(f[first - 1])


def failing_ranges(frequencies_hz, error_pct, limit_pct: float = LIMIT_PCT) -> list[tuple[float, float]]:
    """Contiguous runs (first, last grid frequency [Hz]) where |error| >= ``limit_pct``."""
    f = np.asarray(frequencies_hz, dtype=float)
    bad = ~(np.abs(np.asarray(error_pct, dtype=float)) < limit_pct)
    runs, start = [], None
    for i, b in enumerate(bad):
        if b and start is None:
            start = i
        if start is not None and (not b or i == f.size - 1):
            end = i if b else i - 1
            runs.append((float(f[start]), float(f[end])))
            start = None
    return runs


@dataclass
class Case:
    """One model of the study; ``error_pct`` is None when the model does not fit
    (``reason`` says why, e.g. absorbing zones longer than the track)."""

    n_sleepers: int
    ends: str
    elements_per_span: int
    length_m: float
    error_pct: np.ndarray | None = None
    reason: str = ""
    rail_element: str = ""


@dataclass
class Table4Result:
    frequencies_hz: np.ndarray
    cases: list[Case] = field(default_factory=list)

    def configs(self) -> list[tuple[str, int, str]]:
        """The (ends, elements_per_span, rail_element) present, in order."""
        return list(dict.fromkeys((c.ends, c.elements_per_span, c.rail_element) for c in self.cases))

    def case(self, n_sleepers: int, ends: str, elements_per_span: int = 8, rail_element: str | None = None) -> Case:
        """The case of these options (rail_element None: the default element)."""
        element = rail_element or _default_element()
        return next(c for c in self.cases if (c.n_sleepers, c.ends, c.elements_per_span, c.rail_element)
                    == (n_sleepers, ends, elements_per_span, element))

    def f5(self, c: Case, exclude_band: bool = False) -> float | None:
        """:func:`highest_frequency_within` of case ``c`` [Hz]."""
        return highest_frequency_within(self.frequencies_hz, c.error_pct,
                                        exclude_hz=PINNED_PINNED_BAND_HZ if exclude_band else None)

    def max_in_band(self, c: Case) -> float:
        """Largest |error| [%] inside the pinned-pinned band."""
        f = self.frequencies_hz
        band = (f >= PINNED_PINNED_BAND_HZ[0]) & (f <= PINNED_PINNED_BAND_HZ[1])
        return float(np.max(np.abs(c.error_pct[band])))


def compute(params: TrackParameters | None = None, *, n_sleepers: Sequence[int] = N_SLEEPERS,
            configs: Sequence[tuple] = CONFIGS, frequencies_hz=None,
            progress: Progress = quiet) -> Table4Result:
    """Error of Model 2 [%] against the discrete analytical receptance for each model
    length and (ends, elements per span[, rail element]) configuration, on
    ``frequencies_hz`` [Hz] (default: 400 log-spaced points 10 Hz - 2 kHz)."""
    params = params or TrackParameters()
    f = log_frequencies(10.0, 2000.0, 400) if frequencies_hz is None else np.asarray(frequencies_hz, float)
    reference = registry.receptance("analytical_discrete", params, f, load_position="sleeper")
    result = Table4Result(f)
    for config in configs:
        end, nel = config[:2]
        element = config[2] if len(config) > 2 else _default_element()
        for ns in n_sleepers:
            case = Case(int(ns), end, int(nel), (ns - 1) * params.sleeper_spacing, rail_element=element)
            progress(f"table4: fe2d n_sleepers={ns} ({case.length_m:.1f} m) ends={end} elements_per_span={nel} "
                     f"rail_element={element}")
            try:
                h = registry.receptance("fe2d", params, f, n_sleepers=ns, elements_per_span=nel,
                                        load_position="sleeper", ends=end, rail_element=element)
            except ParameterError as exc:   # e.g. absorbing zones that do not fit this length
                case.reason = str(exc)
            else:
                case.error_pct = magnitude_difference_percent(h, reference)
            result.cases.append(case)
    return result


def _hz(v: float | None) -> str:
    return "< 10" if v is None else f"{v:.0f}"


def _ranges(runs, most: int = 4) -> str:
    text = ", ".join(f"{a:.0f}" if a == b else f"{a:.0f}-{b:.0f}" for a, b in runs[:most])
    return (text + ", ...") if len(runs) > most else (text or "none")


def _label(end: str, nel: int, element: str = "") -> str:
    return f"{end} ends, n = {nel}" + (f", {element}" if element else "")


def markdown(res: Table4Result, params: TrackParameters) -> str:
    """The study's Markdown: the paper's row beside trackcore's, then the failing ranges."""
    ns = sorted({c.n_sleepers for c in res.cases})
    lengths = [(n - 1) * params.sleeper_spacing for n in ns]
    header = ["model length, m", *[f"{x:.1f}" for x in lengths]]
    rows = [["sleepers", *[str(n) for n in ns]],
            ["paper (free ends, n = 8): max. frequency, Hz",
             *[f"{PAPER_MAX_FREQUENCY_HZ[round(x, 1)]:.0f}" if round(x, 1) in PAPER_MAX_FREQUENCY_HZ else "-"
               for x in lengths]]]
    lo, hi = PINNED_PINNED_BAND_HZ
    for end, nel, element in res.configs():
        cs = [res.case(n, end, nel, element) for n in ns]
        cell = lambda fn: [fn(c) if c.error_pct is not None else "n/a" for c in cs]  # noqa: E731
        rows.append([f"{_label(end, nel, element)}: f_5, Hz", *cell(lambda c: _hz(res.f5(c)))])
        rows.append([f"{_label(end, nel, element)}: f_5 ignoring {lo:.0f}-{hi:.0f} Hz, Hz",
                     *cell(lambda c: _hz(res.f5(c, True)))])
        rows.append([f"{_label(end, nel, element)}: max. error in {lo:.0f}-{hi:.0f} Hz",
                     *cell(lambda c: f"{res.max_in_band(c):.1f}%")])
    fail_rows = [[f"{c.length_m:.1f} m, {_label(c.ends, c.elements_per_span, c.rail_element)}",
                  _ranges(failing_ranges(res.frequencies_hz, c.error_pct)) if c.error_pct is not None
                  else f"n/a: {c.reason}"] for c in res.cases]
    f = res.frequencies_hz
    opts = registry.parse_options("fe2d", {"ends": "absorbing"})
    absorbing = ", ".join(f"{k}={opts[k]:g}" for k in ("absorbing_length", "absorbing_damping", "absorbing_exponent"))
    return "\n".join([
        "# Table 4: model length vs highest frequency with < 5 % error in receptance magnitude\n",
        f"Model 2, load above the middle sleeper, {f.size} log-spaced frequencies {f[0]:g} Hz - {f[-1]:g} Hz; "
        f"reference `analytical_discrete` (exact); n = elements per sleeper span; rail element "
        f"(`rail_element`) {_default_element()} (the default) unless named. "
        f"f_5 = highest grid frequency such that the error is < 5 % at every grid frequency up to it. "
        f"Pinned-pinned frequency (analytical): {analytical.pinned_pinned_frequency(params):.1f} Hz. "
        f"Absorbing ends: fe2d defaults {absorbing}. Generated by `trackcore study table4`.\n",
        markdown_table(header, rows),
        "\n## Grid frequencies where the error is >= 5 % (Hz)\n",
        markdown_table(["model", "ranges"], fail_rows),
    ])


def plot(path, res: Table4Result) -> Path:
    """|error| [%] against frequency per length, one panel per configuration."""
    configs = res.configs()
    fig, ax = new_figure(len(configs), 1, size=(8.0, 3.4 * len(configs)))
    for a, (end, nel, element) in zip(ax[:, 0], configs):
        for k, c in enumerate(c for c in res.cases if (c.ends, c.elements_per_span, c.rail_element)
                              == (end, nel, element)):
            if c.error_pct is not None:
                a.loglog(res.frequencies_hz, np.maximum(np.abs(c.error_pct), 1e-4), color=f"C{k}",
                         label=f"{c.length_m:.1f} m ({c.n_sleepers} sleepers)")
        a.axhline(LIMIT_PCT, color="k", lw=0.8, ls=":")
        a.axvspan(*PINNED_PINNED_BAND_HZ, color="0.85", zorder=0)
        a.set_ylabel("|difference of |H|| [%]")
        a.set_title(f"Table 4: Model 2 vs analytical, {_label(end, nel, element)}")
        a.grid(True, which="both", alpha=0.3)
        a.legend(fontsize="x-small")
    ax[-1, 0].set_xlabel("frequency [Hz]  (grey: 890-1030 Hz pinned-pinned band)")
    return save_figure(fig, path)


def run(out_dir, progress: Progress = quiet) -> StudyOutput:
    """Compute Table 4 and write table4.csv/.png/.md to ``out_dir``."""
    out = Path(out_dir)
    params = TrackParameters()
    res = compute(params, progress=progress)
    header, columns = ["frequency_hz"], [res.frequencies_hz]
    for c in res.cases:
        if c.error_pct is not None:
            header.append(f"difference_pct_{c.n_sleepers}sleepers_{c.ends}_n{c.elements_per_span}_{c.rail_element}")
            columns.append(c.error_pct)
    files = [write_csv(out / "table4.csv", header, columns), plot(out / "table4.png", res)]
    text = markdown(res, params)
    files.append(write_markdown(out / "table4.md", text))
    return StudyOutput("table4", files, text, data=res)


STUDY = Study("table4", "Table 4: model length vs highest frequency with < 5 % error", run)

"""What every study shares: the :class:`Study` record, the comparison measure of the
paper (difference of receptance magnitude) and the writing of CSV, Markdown and PNG.

No physics here: the receptances come from :mod:`trackcore.registry`.  Plots use
matplotlib's object API with the Agg canvas, so writing a study never changes the
pyplot backend of the caller.
"""
from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np

__all__ = [
    "Study",
    "StudyOutput",
    "Progress",
    "quiet",
    "PINNED_PINNED_BAND_HZ",
    "magnitude_difference_percent",
    "RECEPTANCE_COLUMNS",
    "receptance_columns",
    "format_csv",
    "write_csv",
    "markdown_table",
    "write_markdown",
    "new_figure",
    "save_figure",
    "plot_receptances",
]

#: The band around the pinned-pinned frequency (942 Hz for Table 1) [Hz] where, with free
#: ends of an undamped rail, Model 2 does not converge to the infinite track
#: (``docs/results.md``, Table 4).
PINNED_PINNED_BAND_HZ = (890.0, 1030.0)

#: A progress callback: receives one short human-readable line (no newline).
Progress = Callable[[str], None]


def quiet(message: str) -> None:
    """The default :data:`Progress`: says nothing."""


@dataclass
class StudyOutput:
    """What a study wrote: its ``files`` (CSV, PNG, Markdown) and the Markdown text;
    ``data`` holds the computed result object for callers that want the numbers."""

    name: str
    files: list[Path]
    markdown: str
    data: object = None


@dataclass(frozen=True)
class Study:
    """One reproducible study of the paper.

    name: CLI name (``trackcore study NAME``); title: what it reproduces;
    run(out_dir, progress) -> :class:`StudyOutput` writes ``NAME.csv``, ``NAME.png``
    and ``NAME.md`` (and possibly more) into ``out_dir``."""

    name: str
    title: str
    run: Callable[[Path, Progress], StudyOutput] = field(repr=False)


def magnitude_difference_percent(receptance, reference) -> np.ndarray:
    """Signed difference of receptance magnitude [%]: 100 (|H| - |H_ref|) / |H_ref|.

    The paper's Tables 3 and 4 print its absolute value ("percentage difference of
    receptance magnitude")."""
    h = np.abs(np.asarray(receptance))
    r = np.abs(np.asarray(reference))
    return 100.0 * (h - r) / r


#: Columns of a receptance CSV (``trackcore receptance``): Hz, m/N, m/N, m/N, degrees.
RECEPTANCE_COLUMNS = ("frequency_hz", "real", "imag", "magnitude", "phase_deg")


def receptance_columns(frequencies_hz, receptance) -> list[np.ndarray]:
    """The five :data:`RECEPTANCE_COLUMNS` of receptance ``receptance`` [m/N] at
    ``frequencies_hz`` [Hz]: f, Re H, Im H, |H| [m/N] and arg H [deg]."""
    f = np.asarray(frequencies_hz, dtype=float)
    h = np.asarray(receptance, dtype=complex)
    return [f, h.real, h.imag, np.abs(h), np.degrees(np.angle(h))]


def _cell(value) -> str:
    if isinstance(value, (float, np.floating)):
        return format(float(value), ".10g")
    return str(value)


def format_csv(header: Sequence[str], columns: Iterable[Sequence]) -> str:
    """CSV text of equal-length ``columns`` under ``header`` (floats to 10 significant digits)."""
    cols = [list(c) for c in columns]
    if len(cols) != len(header):
        raise ValueError(f"{len(header)} column names for {len(cols)} columns")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for row in zip(*cols, strict=True):
        w.writerow([_cell(v) for v in row])
    return buf.getvalue()


def write_csv(path, header: Sequence[str], columns: Iterable[Sequence]) -> Path:
    """Write :func:`format_csv` of ``columns`` under ``header`` to the file ``path``."""
    path = Path(path)
    path.write_text(format_csv(header, columns))
    return path


def markdown_table(header: Sequence[str], rows: Iterable[Sequence]) -> str:
    """A GitHub-flavoured Markdown table (first column left-aligned, others right)."""
    lines = ["| " + " | ".join(header) + " |",
             "|" + "|".join([":---"] + ["---:"] * (len(header) - 1)) + "|"]
    for row in rows:
        lines.append("| " + " | ".join(str(c) for c in row) + " |")
    return "\n".join(lines) + "\n"


def write_markdown(path, text: str) -> Path:
    """Write ``text`` to ``path`` (ending with one newline)."""
    path = Path(path)
    path.write_text(text.rstrip("\n") + "\n")
    return path


def new_figure(rows: int = 1, cols: int = 1, *, size=(8.0, 6.0), sharex: bool = True):
    """A matplotlib Figure on the Agg canvas and its axes array (no pyplot state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, sharex=sharex, squeeze=False)
    return fig, axes


def save_figure(fig, path, dpi: int = 120) -> Path:
    """Save ``fig`` as PNG to ``path``."""
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    return path


def plot_receptances(path, frequencies_hz, curves: dict, title: str = "", styles: dict | None = None) -> Path:
    """Bode plot of receptances: |H| [m/N] (log) and phase [deg] against frequency
    [Hz] (log), one line per ``curves`` entry (label -> complex receptance)."""
    fig, ax = new_figure(2, 1, size=(8.0, 7.0))
    styles = styles or {}
    f = np.asarray(frequencies_hz, dtype=float)
    for label, h in curves.items():
        kw = styles.get(label, {})
        ax[0, 0].loglog(f, np.abs(h), label=label, **kw)
        ax[1, 0].semilogx(f, np.degrees(np.angle(h)), label=label, **kw)
    ax[0, 0].set_ylabel("receptance magnitude [m/N]")
    ax[1, 0].set_ylabel("phase [deg]")
    ax[1, 0].set_xlabel("frequency [Hz]")
    ax[1, 0].set_ylim(-185, 5)
    ax[1, 0].set_yticks(range(-180, 1, 45))
    for a in ax[:, 0]:
        a.grid(True, which="both", alpha=0.3)
    ax[0, 0].legend(fontsize="small")
    if title:
        ax[0, 0].set_title(title)
    return save_figure(fig, path)

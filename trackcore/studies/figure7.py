"""Figure 7 of the paper (Section 3.2.2): rigid (Model 3) against flexible (Model 4)
sleepers with soft (65 MN/m) and stiff (585 MN/m) railpads, both with the damping ratio
of the nominal pad (:meth:`TrackParameters.with_same_damping_ratio`: c_p scales with
sqrt(k_p / 195 MN/m)), equal loads on both rails, with the analytical solution (rigid
sleeper) for reference.

Also home of :func:`stiffness_variation`, the common computation and reporting of
Figures 7 and 8 (one layer's stiffness varied, rigid vs flexible sleeper).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import registry
from ..parameters import TrackParameters
from ..system import log_frequencies
from .common import (PINNED_PINNED_BAND_HZ, Progress, Study, StudyOutput, magnitude_difference_percent,
                     markdown_table, quiet, receptance_columns, write_csv, write_markdown)
from .figure6 import RESONANCE_GRID_HZ, fmt_hz, plot_pair, resonances, symmetric, two_rail_receptance

#: Curves of each panel: key -> (label, registry model, style).
CURVES = {
    "analytical": ("analytical, discrete supports (rigid sleeper)", "analytical_discrete", dict(color="k", lw=2.0)),
    "rigid": ("Model 3 (rigid sleeper)", "fe3d_rigid_sleeper", dict(color="C0", lw=1.3, ls="--")),
    "flexible": ("Model 4 (flexible sleeper)", "fe3d_flexible_sleeper", dict(color="C3", lw=1.3)),
}
#: Band [Hz] of the rigid-vs-flexible comparison measure.
COMPARISON_BAND_HZ = (50.0, 1000.0)


@dataclass
class StiffnessCase:
    """One panel: the parameters and, per curve key, the symmetric receptance [m/N] on
    the plot grid and the (first, second) resonances [Hz]."""

    label: str
    params: TrackParameters
    sym: dict
    resonance: dict

    def rigid_vs_flexible(self, f) -> tuple[float, float, float]:
        """(mean, max) of |ln(|H_4| / |H_3|)| over :data:`COMPARISON_BAND_HZ` and the
        frequency [Hz] of the max."""
        sel = (f >= COMPARISON_BAND_HZ[0]) & (f <= COMPARISON_BAND_HZ[1])
        d = np.abs(np.log(np.abs(self.sym["flexible"][sel]) / np.abs(self.sym["rigid"][sel])))
        return float(d.mean()), float(d.max()), float(f[sel][np.argmax(d)])


def stiffness_variation(cases: dict, frequencies_hz=None, progress: Progress = quiet, tag: str = "") -> list:
    """Compute each case (label -> TrackParameters): symmetric receptances of
    :data:`CURVES` at ``frequencies_hz`` [Hz] (400 log points 10 Hz - 2 kHz by default)
    and their resonances on :data:`~trackcore.studies.figure6.RESONANCE_GRID_HZ`."""
    f = log_frequencies(10.0, 2000.0, 400) if frequencies_hz is None else np.asarray(frequencies_hz, float)
    out = []
    for label, p in cases.items():
        sym, res = {}, {}
        for key, (name, model, _) in CURVES.items():
            progress(f"{tag}: {label}: {name}")
            if model == "analytical_discrete":
                sym[key] = registry.receptance(model, p, f)
                res[key] = resonances(RESONANCE_GRID_HZ, registry.receptance(model, p, RESONANCE_GRID_HZ))
            else:
                sym[key] = symmetric(two_rail_receptance(model, p, f), model)
                res[key] = resonances(RESONANCE_GRID_HZ,
                                      symmetric(two_rail_receptance(model, p, RESONANCE_GRID_HZ), model))
        out.append(StiffnessCase(label, p, sym, res))
    return out


def stiffness_markdown(title: str, intro: str, f, cases: list, paper_note: str) -> str:
    """Markdown summary of :func:`stiffness_variation` results."""
    lo, hi = PINNED_PINNED_BAND_HZ
    band = (f >= lo) & (f <= hi)
    rows = []
    for c in cases:
        p = c.params
        rows.append([c.label, f"{p.railpad.stiffness / 1e6:g}", f"{p.railpad.damping:.0f}",
                     f"{p.ballast.stiffness / 1e6:g}", f"{p.ballast.damping:.0f}"])
    lines = [f"# {title}\n", intro + "\n", "## Parameters (same damping ratio: c scales with sqrt(k))\n",
             markdown_table(["case", "k_p [MN/m]", "c_p [N s/m]", "k_b [MN/m]", "c_b [N s/m]"], rows)]
    rows = []
    for c in cases:
        for key, (name, _, _) in CURVES.items():
            first, second = c.resonance[key]
            rows.append([c.label, name, fmt_hz(first), fmt_hz(second)])
    lines += ["\n## Resonances (peaks of abs(H))\n", markdown_table(["case", "curve", "first [Hz]", "second [Hz]"], rows)]
    rows = []
    for c in cases:
        mean, mx, at = c.rigid_vs_flexible(f)
        d3 = np.abs(magnitude_difference_percent(c.sym["rigid"], c.sym["analytical"]))
        d4 = np.abs(magnitude_difference_percent(c.sym["flexible"], c.sym["analytical"]))
        rows.append([c.label, f"{mean:.3f}", f"{mx:.3f} at {at:.0f} Hz", f"{d3[~band].max():.1f}%",
                     f"{d4[~band].max():.1f}%"])
    a, b = COMPARISON_BAND_HZ
    lines += ["\n## Rigid vs flexible sleeper, and both vs analytical (400 log-spaced frequencies)\n",
              f"mean / max of abs(ln(abs(H_4) / abs(H_3))) over {a:.0f}-{b:.0f} Hz (0.1 = 10 %); max abs. "
              f"difference from the analytical, outside {lo:.0f}-{hi:.0f} Hz.\n\n",
              markdown_table(["case", "M4 vs M3 mean", "M4 vs M3 max", "M3 vs analytical", "M4 vs analytical"], rows),
              "\n" + paper_note]
    return "\n".join(lines)


def write_stiffness_study(name: str, title: str, intro: str, paper_note: str, cases: dict, out_dir,
                          progress: Progress = quiet) -> StudyOutput:
    """Run :func:`stiffness_variation` and write NAME.csv/.png/.md into ``out_dir``."""
    out = Path(out_dir)
    f = log_frequencies(10.0, 2000.0, 400)
    res = stiffness_variation(cases, f, progress, tag=name)
    header, columns = ["frequency_hz"], [f]
    for i, c in enumerate(res):
        for key, h in c.sym.items():
            header += [f"case{i + 1}_{key}_{q}" for q in ("real", "imag", "magnitude", "phase_deg")]
            columns += receptance_columns(f, h)[1:]
    panels = {f"({'ab'[i]}) {c.label}": [(CURVES[k][0], c.sym[k], CURVES[k][2]) for k in CURVES]
              for i, c in enumerate(res)}
    text = stiffness_markdown(title, intro, f, res, paper_note)
    files = [write_csv(out / f"{name}.csv", header, columns),
             plot_pair(out / f"{name}.png", f, panels, title),
             write_markdown(out / f"{name}.md", text)]
    return StudyOutput(name, files, text, data=res)


def stiffness_study(name: str, study_title: str, title: str, paper_note: str, parameter: str, symbol: str,
                    stiffnesses) -> Study:
    """The :class:`Study` comparing Models 3 and 4 for each of ``stiffnesses`` [N/m] of
    ``parameter`` ('railpad_stiffness' or 'ballast_stiffness', with that layer's damping
    ratio kept), written by :func:`write_stiffness_study`."""
    def run(out_dir, progress: Progress = quiet) -> StudyOutput:
        p = TrackParameters()
        cases = {f"{symbol} = {k / 1e6:g} MN/m": p.with_same_damping_ratio(**{parameter: k}) for k in stiffnesses}
        return write_stiffness_study(
            name, title, "67 sleepers, n = 8, free ends, equal loads on both rails, load above the middle sleeper. "
            f"Generated by `trackcore study {name}`.", paper_note, cases, out_dir, progress)

    return Study(name, study_title, run)


#: Railpad stiffnesses of Fig. 7 [N/m].
RAILPAD_STIFFNESSES = (65e6, 585e6)

STUDY = stiffness_study(
    "figure7", "Figure 7: Models 3 and 4 with soft (65 MN/m) and stiff (585 MN/m) railpads",
    "Figure 7: rigid vs flexible sleepers, soft and stiff railpads",
    "Paper: differences between Models 3 and 4 are very small with soft pads (65 MN/m) and large with "
    "stiff pads (585 MN/m); end reflections are more visible with soft pads.",
    "railpad_stiffness", "k_p", RAILPAD_STIFFNESSES)

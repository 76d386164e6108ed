"""Figure 6 of the paper (Section 3.2.1): rail receptance above a sleeper of the 3D
models under equal loads on both rails, against the discrete-support analytical solution.

(a) Model 3 (rigid sleepers) vs analytical.  (b) Model 4 (flexible sleepers), nominal
and with a 10 x stiffer sleeper (E_s = 3e11 Pa), vs analytical and Model 3.  Also:
the resonance frequencies (peaks of |H|), the sleeper's own modes (free-free, on the
ballast, on ballast and pads with the rails blocked, with the rail seats held), and
the asymmetric case of one loaded rail (point receptance H_LL and transfer
receptance H_RL, ``figure6_asymmetric.png``).

All models: 67 sleepers, 8 rail elements per span, free ends (registry defaults).
Reference: ``analytical_discrete`` (exact, Floquet).  The symmetric receptance is the
rail displacement per unit force on each rail (the registry load case "symmetric").
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.signal import find_peaks

from .. import registry
from ..models import fe3d
from ..parameters import TrackParameters
from ..system import log_frequencies
from .common import (PINNED_PINNED_BAND_HZ, Progress, Study, StudyOutput, magnitude_difference_percent,
                     markdown_table, new_figure, quiet, receptance_columns, save_figure, write_csv, write_markdown)

#: Sleeper Young's modulus factor of the "10 x stiffer sleeper" curve (Fig. 6b).
STIFF_SLEEPER_FACTOR = 10.0
#: The paper's values [Hz] (Section 3.2.1).
PAPER_HZ = {"rigid_second_resonance": 385.0, "flexible_second_resonance": 320.0, "sleeper_second_bending": 358.0}
#: Grid for locating resonances [Hz]: 2 Hz steps, refined by a parabola through the peak.
RESONANCE_GRID_HZ = np.arange(20.0, 801.0, 2.0)
#: Boundary [Hz] between the first (ballast) and second (railpad) resonance searches.
FIRST_SECOND_SPLIT_HZ = 150.0
#: Frequencies [Hz] of the sleeper seat-stiffness table.
SEAT_HZ = (100.0, 200.0, 250.0, 300.0, 330.0, 380.0, 450.0, 600.0)
SUMMARY_HZ = (50.0, 100.0, 200.0, 300.0, 400.0, 500.0, 800.0, 1000.0, 2000.0)
SLEEPER_SUPPORTS = {
    "free": "free-free",
    "ballast": "on the ballast springs",
    "ballast_and_pads": "on ballast, pads to blocked rails",
    "ballast_seats_fixed": "on ballast, rail seats held",
}


def symmetric(h2x2: np.ndarray, model: str) -> np.ndarray:
    """Receptance [m/N] of the registry's "symmetric" load case from a 2x2 receptance
    (n_f, 2, 2): left-rail displacement under unit forces on both rails."""
    return h2x2[:, 0, :] @ np.asarray(registry.get_model(model).load_cases["symmetric"], dtype=float)


def two_rail_receptance(model: str, params: TrackParameters, frequencies_hz, **options) -> np.ndarray:
    """Full 2x2 receptance [m/N] (n_f, outputs (left, right), inputs (left, right)) of a
    two-rail registry model at ``frequencies_hz`` [Hz]."""
    return registry.build_system(model, params, **options).receptance(frequencies_hz)


def refined_peak(f, magnitude, lo: float, hi: float) -> float | None:
    """Frequency [Hz] of the most prominent peak of ``magnitude`` in [lo, hi) Hz, refined
    by a parabola through the three grid points around it in (f, ln|H|); None if there
    is no peak."""
    f = np.asarray(f, dtype=float)
    y = np.log(np.asarray(magnitude, dtype=float))
    idx, props = find_peaks(y, prominence=0.0)
    sel = (f[idx] >= lo) & (f[idx] < hi)
    if not sel.any():
        return None
    i = idx[sel][np.argmax(props["prominences"][sel])]
    f0, f1, f2 = f[i - 1:i + 2]
    y0, y1, y2 = y[i - 1:i + 2]
    # vertex of the parabola through three (possibly unequally spaced) points
    den = (f0 - f1) * (f0 - f2) * (f1 - f2)
    a = (f2 * (y1 - y0) + f1 * (y0 - y2) + f0 * (y2 - y1)) / den
    b = (f2**2 * (y0 - y1) + f1**2 * (y2 - y0) + f0**2 * (y1 - y2)) / den
    return float(-b / (2 * a)) if a < 0 else float(f1)


def resonances(f, h) -> tuple[float | None, float | None]:
    """(first, second) resonance [Hz] of receptance ``h`` on grid ``f``: the most
    prominent peak of |H| below / above :data:`FIRST_SECOND_SPLIT_HZ`."""
    m = np.abs(h)
    return (refined_peak(f, m, f[0], FIRST_SECOND_SPLIT_HZ), refined_peak(f, m, FIRST_SECOND_SPLIT_HZ, f[-1]))


def fmt_hz(x) -> str:
    return "-" if x is None else f"{x:.0f}"


@dataclass
class Figure6Result:
    """frequencies_hz [Hz]; sym[key]: symmetric-load receptances [m/N] (keys
    "analytical", "rigid", "flexible", "flexible_stiff"); full[key]: 2x2 receptances of
    the FE models; resonance[key]: (first, second) [Hz] (resonance_left: of H_LL, one
    rail loaded); modes[(E factor, support)]: (frequencies [Hz], symmetry labels) of one
    sleeper; seat[key]: the sleeper's seat dynamic stiffness [N/m] at :data:`SEAT_HZ`."""

    frequencies_hz: np.ndarray
    sym: dict
    full: dict
    resonance: dict
    modes: dict = field(default_factory=dict)
    params: TrackParameters = field(default_factory=TrackParameters)
    seat: dict = field(default_factory=dict)
    resonance_left: dict = field(default_factory=dict)

    def difference_pct(self, key: str) -> np.ndarray:
        return magnitude_difference_percent(self.sym[key], self.sym["analytical"])


#: key -> (label, registry model, sleeper E factor)
CURVES = {
    "analytical": ("analytical, discrete supports (rigid sleeper)", "analytical_discrete", 1.0),
    "rigid": ("Model 3 (rigid sleeper)", "fe3d_rigid_sleeper", 1.0),
    "flexible": ("Model 4 (flexible sleeper)", "fe3d_flexible_sleeper", 1.0),
    "flexible_stiff": ("Model 4, sleeper 10 x stiffer", "fe3d_flexible_sleeper", STIFF_SLEEPER_FACTOR),
}
STYLES = {
    "analytical": dict(color="k", lw=2.2),
    "rigid": dict(color="C0", lw=1.3, ls="--"),
    "flexible": dict(color="C3", lw=1.3),
    "flexible_stiff": dict(color="C2", lw=1.2, ls="-."),
}


def compute(params: TrackParameters | None = None, frequencies_hz=None, progress: Progress = quiet,
            with_resonances: bool = True) -> Figure6Result:
    """Receptances of Figure 6 at ``frequencies_hz`` [Hz] (400 log-spaced points 10 Hz -
    2 kHz by default) and, if ``with_resonances``, the resonances and sleeper modes."""
    p = params or TrackParameters()
    f = log_frequencies(10.0, 2000.0, 400) if frequencies_hz is None else np.asarray(frequencies_hz, float)
    fr = RESONANCE_GRID_HZ
    sym, full, res, res_left = {}, {}, {}, {}
    for key, (label, model, factor) in CURVES.items():
        progress(f"figure6: {label}")
        pk = p.replace(sleeper_youngs_modulus=factor * p.sleeper_youngs_modulus)
        if model == "analytical_discrete":
            sym[key] = registry.receptance(model, pk, f)
            if with_resonances:
                res[key] = resonances(fr, registry.receptance(model, pk, fr))
        else:
            full[key] = two_rail_receptance(model, pk, f)
            sym[key] = symmetric(full[key], model)
            if with_resonances:
                hr = two_rail_receptance(model, pk, fr)
                res[key] = resonances(fr, symmetric(hr, model))
                res_left[key] = resonances(fr, hr[:, 0, 0])
    modes, seat = {}, {}
    for factor in (1.0, STIFF_SLEEPER_FACTOR) if with_resonances else ():
        pk = p.replace(sleeper_youngs_modulus=factor * p.sleeper_youngs_modulus)
        for support in SLEEPER_SUPPORTS:
            fm, _, _, labels = fe3d.sleeper_modes(pk, support)
            modes[(factor, support)] = (fm, labels)
        seat["flexible" if factor == 1.0 else "flexible_stiff"] = fe3d.seat_dynamic_stiffness(
            fe3d.flexible_sleeper_matrices(pk), SEAT_HZ)
    if with_resonances:
        seat["rigid"] = fe3d.seat_dynamic_stiffness(fe3d.rigid_sleeper_matrices(p), SEAT_HZ)
    return Figure6Result(f, sym, full, res, modes, p, seat, res_left)


def plot_pair(path, f, panels, title):
    """2 x 2 plot: magnitude (top) and phase (bottom) of two panels of curves
    (panel title -> {key: (label, h, style)})."""
    fig, ax = new_figure(2, len(panels), size=(6.2 * len(panels), 7.0))
    for col, (ptitle, curves) in enumerate(panels.items()):
        for label, h, style in curves:
            ax[0, col].loglog(f, np.abs(h), label=label, **style)
            ax[1, col].semilogx(f, np.degrees(np.angle(h)), label=label, **style)
        ax[0, col].set_title(ptitle, fontsize="medium")
        ax[0, col].legend(fontsize="small")
        ax[1, col].set_xlabel("frequency [Hz]")
        ax[1, col].set_ylim(-185, 185)
        ax[1, col].set_yticks(range(-180, 181, 90))
        for a in ax[:, col]:
            a.grid(True, which="both", alpha=0.3)
    ax[0, 0].set_ylabel("receptance magnitude [m/N]")
    ax[1, 0].set_ylabel("phase [deg]")
    fig.suptitle(title)
    return save_figure(fig, path)


def markdown(r: Figure6Result, table: Figure6Result) -> str:
    f = r.frequencies_hz
    lo, hi = PINNED_PINNED_BAND_HZ
    band = (f >= lo) & (f <= hi)
    lines = ["# Figure 6: 3D models under equal loads on both rails vs analytical\n",
             "67 sleepers, 8 rail elements per span, free ends, load above the middle sleeper. "
             "Difference = 100 (|H| - |H_ref|) / |H_ref|, H_ref the discrete-support analytical receptance. "
             "Generated by `trackcore study figure6`.\n"]
    rows = []
    for key, (label, _, _) in CURVES.items():
        if key == "analytical":
            continue
        d = np.abs(r.difference_pct(key))
        rows.append([label, f"{d[f < 500].max():.2f}%", f"{d[~band].max():.1f}% at {f[~band][np.argmax(d[~band])]:.0f} Hz",
                     f"{d.max():.1f}% at {f[np.argmax(d)]:.0f} Hz"])
    lines += ["## Difference from the analytical receptance (400 log-spaced frequencies)\n",
              markdown_table(["curve", "max. below 500 Hz", f"max. outside {lo:.0f}-{hi:.0f} Hz", "max. 10 Hz-2 kHz"],
                             rows)]
    header = ["", *[f"{x:g} Hz" for x in table.frequencies_hz]]
    rows = [[f"{CURVES[k][0]}: abs(H), 1e-9 m/N", *[f"{abs(v) * 1e9:.3f}" for v in table.sym[k]]] for k in CURVES]
    rows += [[f"{CURVES[k][0]}: difference", *[f"{v:+.1f}%" for v in table.difference_pct(k)]]
             for k in CURVES if k != "analytical"]
    lines += ["\n", markdown_table(header, rows)]
    paper = {"rigid": PAPER_HZ["rigid_second_resonance"], "analytical": None,
             "flexible": PAPER_HZ["flexible_second_resonance"], "flexible_stiff": None}
    rows = [[CURVES[k][0], fmt_hz(r.resonance[k][0]), fmt_hz(r.resonance[k][1]),
             "-" if paper[k] is None else f"[{paper[k]:.0f}]"] for k in CURVES]
    lines += ["\n## Resonances (peaks of abs(H), 2 Hz grid refined by a parabola)\n",
              markdown_table(["curve", "first [Hz]", "second [Hz]", "paper, second [Hz]"], rows)]
    rows = []
    for factor in (1.0, STIFF_SLEEPER_FACTOR):
        for support, text in SLEEPER_SUPPORTS.items():
            fm, labels = r.modes[(factor, support)]
            keep = fm > 1.0
            cells = [f"{x:.1f} {'s' if s == 'symmetric' else 'a'}" for x, s in zip(fm[keep][:6], np.asarray(labels)[keep][:6])]
            rows.append([f"E_s x {factor:g}, {text}", *cells])
    lines += ["\n## Sleeper modes (Model 4's sleeper alone; s = symmetric, a = antisymmetric about the track centre)\n",
              f"Rigid-body modes at 0 Hz omitted for the free-free sleeper. Paper: second bending mode "
              f"[~{PAPER_HZ['sleeper_second_bending']:.0f} Hz].\n\n",
              markdown_table(["sleeper", "1", "2", "3", "4", "5", "6"], rows)]
    zp = r.params.railpad.dynamic_stiffness(2 * np.pi * np.asarray(SEAT_HZ))
    rows = []
    for key in ("rigid", "flexible", "flexible_stiff"):
        zs = r.seat[key]
        rows.append([f"{CURVES[key][0]}: Z_s, MN/m", *[f"{z.real / 1e6:.0f} {z.imag / 1e6:+.0f}i" for z in zs]])
    for key in ("rigid", "flexible", "flexible_stiff"):
        zs = r.seat[key]
        kd = zp * zs / (zp + zs)
        rows.append([f"{CURVES[key][0]}: Re(k_d) / k_p", *[f"{x:.2f}" for x in kd.real / r.params.railpad_stiffness]])
    lines += ["\n## Why the second resonance moves: the sleeper seen from a rail seat (symmetric load)\n",
              "Z_s: dynamic stiffness of one sleeper on its ballast at a rail seat (force per seat / seat "
              "displacement, both seats loaded equally); k_d = Z_p Z_s / (Z_p + Z_s): the railpad in series with "
              "it, the support each rail sits on (k_p = "
              f"{r.params.railpad_stiffness / 1e6:g} MN/m).\n\n",
              markdown_table(["", *[f"{x:g} Hz" for x in SEAT_HZ]], rows)]
    rows = []
    for key in ("rigid", "flexible"):
        h = r.full[key]
        ratio = np.abs(h[:, 1, 0]) / np.abs(h[:, 0, 0])
        i = np.argmax(ratio)
        sel = [np.argmin(np.abs(f - x)) for x in (50.0, 100.0, 300.0, 1000.0)]
        first, second = r.resonance_left[key]
        rows.append([CURVES[key][0], *[f"{ratio[j]:.3g}" for j in sel], f"{ratio[i]:.3g} at {f[i]:.0f} Hz",
                     f"{np.max(np.abs(h[:, 0, 1] - h[:, 1, 0])) / np.max(np.abs(h[:, 0, 0])):.1e}",
                     fmt_hz(first), fmt_hz(second)])
    lines += ["\n## One rail loaded (left): transfer / point receptance abs(H_RL / H_LL)\n",
              markdown_table(["model", "50 Hz", "100 Hz", "300 Hz", "1000 Hz", "max.",
                              "reciprocity: max abs(H_LR - H_RL) / max abs(H_LL)", "H_LL first [Hz]",
                              "H_LL second [Hz]"], rows)]
    return "\n".join(lines)


def run(out_dir, progress: Progress = quiet) -> StudyOutput:
    """Compute Figure 6 and write figure6.csv/.png/.md and figure6_asymmetric.png to ``out_dir``."""
    out = Path(out_dir)
    r = compute(progress=progress)
    table = compute(frequencies_hz=SUMMARY_HZ, with_resonances=False)
    f = r.frequencies_hz
    header, columns = ["frequency_hz"], [f]
    for key, h in r.sym.items():
        header += [f"{key}_symmetric_{c}" for c in ("real", "imag", "magnitude", "phase_deg")]
        columns += receptance_columns(f, h)[1:]
    for key, h in r.full.items():
        for name, hh in (("left_point", h[:, 0, 0]), ("left_transfer", h[:, 1, 0])):
            header += [f"{key}_{name}_{c}" for c in ("real", "imag", "magnitude", "phase_deg")]
            columns += receptance_columns(f, hh)[1:]
    curve = lambda k: (CURVES[k][0], r.sym[k], STYLES[k])  # noqa: E731
    files = [write_csv(out / "figure6.csv", header, columns),
             plot_pair(out / "figure6.png", f,
                        {"(a) rigid sleeper": [curve("analytical"), curve("rigid")],
                         "(b) flexible sleeper": [curve("analytical"), curve("rigid"), curve("flexible"),
                                                  curve("flexible_stiff")]},
                        "Figure 6: rail receptance above a sleeper, equal loads on both rails")]
    asym = {}
    for key, ptitle in (("rigid", "Model 3 (rigid sleeper)"), ("flexible", "Model 4 (flexible sleeper)")):
        h = r.full[key]
        asym[ptitle] = [("symmetric load, H_LL + H_LR", r.sym[key], dict(color="0.6", lw=2.0)),
                        ("left rail loaded: point H_LL", h[:, 0, 0], dict(color="C0", lw=1.3)),
                        ("left rail loaded: transfer H_RL", h[:, 1, 0], dict(color="C3", lw=1.3, ls="--"))]
    files.append(plot_pair(out / "figure6_asymmetric.png", f, asym, "One rail loaded: point and transfer receptances"))
    text = markdown(r, table)
    files.append(write_markdown(out / "figure6.md", text))
    return StudyOutput("figure6", files, text, data=r)


STUDY = Study("figure6", "Figure 6: Models 3 and 4 (rigid / flexible sleepers) vs analytical, equal loads", run)

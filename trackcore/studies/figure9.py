"""Figure 9 of the paper (Section 3.2.3): Model 5 (flexible sleepers on a brick-element
ballast layer, half track, symmetric load) for several values of the correction factor
c of eq. (3), against (a) the discrete-support analytical solution and (b) Model 4.

Beyond the paper:

* the c that makes Model 5's static stiffness equal to the analytical one, found by a
  root search on the FE static compliance, and how it depends on the ballast stiffness
  k_b (32.5 - 260 MN/m), plus its value with the frictionless ('smooth') tie;
* the extra mass a lumped-ballast model (Model 4) needs on each sleeper to put its
  first resonance where Model 5's is (the paper's closing remark: "this can be improved
  by increasing the mass attributed to the sleeper"), as a fraction of the ballast
  mass under one sleeper.

Static stiffness: the analytical one is the discrete-support solution at 1e-3 Hz
(quasi-static).  Model 5's is L K^{-1} B with K = K_track + s(c) K_ballast, where
s(c) = (L_sw + c_1) / (L_sw + c) scales the ballast part (E_b of eq. (3) is
proportional to 1 / (L_sw + c)); K_ballast is obtained from two builds, so each
step of the root search is one sparse factorisation.
"""
from __future__ import annotations

import time

import numpy as np
from scipy.optimize import brentq

from .. import registry
from ..analytical import discrete_receptance
from ..linalg import sparse_lu
from ..parameters import TrackParameters
from ..reduction import progress_text
from ..system import log_frequencies
from .common import (Progress, Study, StudyOutput, markdown_table, new_figure, quiet, receptance_columns,
                     save_figure, write_csv, write_markdown)
from .figure6 import refined_peak, symmetric, two_rail_receptance

MODEL = "fe3d_ballast"
#: Correction factors of Fig. 9 [m] (the matched one is added).
PAPER_C = (0.0, 0.4)
#: Ballast stiffnesses per half sleeper for the c(k_b) table [N/m].
BALLAST_STIFFNESSES = (32.5e6, 65e6, 130e6, 260e6)
#: Band [Hz] of the first resonance search.
FIRST_RESONANCE_BAND = (20.0, 200.0)


def static_stiffness_analytical(params: TrackParameters) -> float:
    """Static point stiffness [N/m] of the infinite discretely supported rail (the
    exact Floquet solution at 1e-3 Hz)."""
    return float(1.0 / abs(discrete_receptance(params, np.array([1e-3]), "sleeper")[0]))


def _static(k, b):
    x = sparse_lu(k, ordering="NATURAL")(b)         # Model 5's dofs are banded along the track
    return float((b.T @ np.asarray(x).reshape(-1, 1))[0, 0])


def matched_correction_factor(params: TrackParameters, *, bracket=(0.0, 3.0), **options) -> dict:
    """The correction factor c [m] for which Model 5's static stiffness equals the
    analytical one for ``params`` (other parameters fixed); ``options`` are Model 5's.

    Returns dict(c, target_stiffness [N/m], stiffness_at (c -> N/m for c in PAPER_C),
    ballast_youngs_modulus [Pa] at the matched c).  Raises ValueError when the target
    is outside the stiffnesses reachable over ``bracket``."""
    lw = params.sleeper_width
    c1, c2 = 0.4, 1.0
    s1 = registry.build_system(MODEL, params.replace(ballast_correction_factor=c1), **options)
    s2 = registry.build_system(MODEL, params.replace(ballast_correction_factor=c2), **options)
    a1, a2 = 1.0 / (lw + c1), 1.0 / (lw + c2)
    k_bal = (s1.stiffness - s2.stiffness) / (a1 - a2)
    k_track = s1.stiffness - a1 * k_bal
    b = s1.input_matrix
    target = static_stiffness_analytical(params)

    def stiffness(c):
        return 1.0 / _static((k_track + k_bal / (lw + c)).tocsc(), b)

    lo, hi = bracket
    f_lo, f_hi = stiffness(lo) - target, stiffness(hi) - target
    if f_lo * f_hi > 0:
        raise ValueError(f"analytical static stiffness {target:.4g} N/m not reached for c in {bracket} m "
                         f"(FE: {f_lo + target:.4g} .. {f_hi + target:.4g} N/m)")
    c = brentq(lambda c: stiffness(c) - target, lo, hi, xtol=1e-5)
    return dict(c=float(c), target_stiffness=target, stiffness_at={cc: stiffness(cc) for cc in PAPER_C},
                ballast_youngs_modulus=params.ballast_youngs_modulus(c))


def first_resonance(f, h) -> float | None:
    """First resonance frequency [Hz]: the most prominent peak of |H| in
    :data:`FIRST_RESONANCE_BAND`."""
    return refined_peak(f, np.abs(h), *FIRST_RESONANCE_BAND)


def run(out_dir, progress: Progress = quiet) -> StudyOutput:
    """Compute Figure 9 and the c and added-mass results; write figure9.csv/.png/.md."""
    p = TrackParameters()
    f = log_frequencies()
    files = []
    say = progress

    # ------------------------------------------------------------ matched c and its dependence on k_b
    rows_c = []
    matched = {}
    for kb in BALLAST_STIFFNESSES:
        pk = p.with_same_damping_ratio(ballast_stiffness=kb)
        m = matched_correction_factor(pk)
        matched[kb] = m
        say(f"k_b = {kb / 1e6:g} MN/m: matched c = {m['c']:.4f} m")
        rows_c.append([f"{kb / 1e6:g}", f"{m['target_stiffness'] / 1e6:.2f}",
                       f"{m['stiffness_at'][0.0] / 1e6:.2f}", f"{m['stiffness_at'][0.4] / 1e6:.2f}",
                       f"{m['c']:.3f}", f"{m['ballast_youngs_modulus'] / 1e6:.2f}"])
    smooth = matched_correction_factor(p, interface="smooth")
    say(f"smooth interface: matched c = {smooth['c']:.4f} m")
    c_star = matched[65e6]["c"]

    # ------------------------------------------------------------ receptances
    curves = {}
    say("analytical and Model 4 ...")
    curves["analytical"] = registry.receptance("analytical_discrete", p, f)
    h4 = two_rail_receptance("fe3d_flexible_sleeper", p, f)
    curves["Model 4"] = symmetric(h4, "fe3d_flexible_sleeper")
    reduced_info = {}
    for c in (*PAPER_C, round(c_star, 4)):
        pc = p.replace(ballast_correction_factor=c)
        cached = registry.cached_reduction_file(MODEL, pc)
        say(f"Model 5, c = {c:g} m: " + (f"reading the reduced model from {cached}" if cached is not None else
                                         "no reduced model in the disk cache: reducing (1-2 minutes) ..."))
        t_red = time.perf_counter()
        red = registry.reduced_model(MODEL, pc, progress=lambda d: say("  " + progress_text(d)))
        say(f"  order {red.order}, {'read from the cache' if red.info.get('cache') == 'hit' else 'reduced'} in "
            f"{time.perf_counter() - t_red:.1f} s")
        reduced_info[c] = red.info
        curves[f"Model 5, c = {c:g} m"] = red.receptance(f)[:, 0, 0]

    # direct check of the reduced model at a sample of frequencies (c*)
    say("direct sparse solves at 6 frequencies (check of the reduction) ...")
    full = registry.build_system(MODEL, p.replace(ballast_correction_factor=round(c_star, 4)))
    idx = np.linspace(0, f.size - 1, 6).astype(int)
    direct = full.receptance(f[idx])[:, 0, 0]
    red_vals = curves[f"Model 5, c = {round(c_star, 4):g} m"][idx]
    check_err = np.abs(red_vals - direct) / np.abs(direct)

    # ------------------------------------------------------------ first resonances and the added mass
    fine = np.arange(FIRST_RESONANCE_BAND[0], FIRST_RESONANCE_BAND[1] + 0.1, 1.0)
    red5 = registry.reduced_model(MODEL, p.replace(ballast_correction_factor=round(c_star, 4)))
    f1_5 = first_resonance(fine, red5.receptance(fine)[:, 0, 0])

    def f1_model4(extra_mass):
        pm = p.replace(sleeper_mass=p.sleeper_mass + extra_mass)
        return first_resonance(fine, symmetric(two_rail_receptance("fe3d_flexible_sleeper", pm, fine),
                                               "fe3d_flexible_sleeper"))

    f1_4 = f1_model4(0.0)
    say(f"first resonance: Model 4 {f1_4:.1f} Hz, Model 5 {f1_5:.1f} Hz; searching the added sleeper mass ...")
    added = brentq(lambda dm: f1_model4(dm) - f1_5, 0.0, 1000.0, xtol=0.5)   # above ~2 t the peak search
    # would jump to the second resonance, which the extra mass pulls down into the band
    ballast_mass_per_sleeper = (p.ballast_density * (p.ballast_top_half_width + p.ballast_bottom_half_width)
                                * p.ballast_height * p.sleeper_spacing)
    p_added = p.replace(sleeper_mass=p.sleeper_mass + added)
    curves[f"Model 4, M_s + {added:.0f} kg"] = symmetric(
        two_rail_receptance("fe3d_flexible_sleeper", p_added, f), "fe3d_flexible_sleeper")

    # ------------------------------------------------------------ files
    header, cols = ["frequency_hz"], [f]
    for name, h in curves.items():
        slug = name.replace(" ", "_").replace(",", "").replace("=", "").replace("__", "_")
        header += [f"{slug}_magnitude", f"{slug}_phase_deg"]
        c5 = receptance_columns(f, h)
        cols += [c5[3], c5[4]]
    files.append(write_csv(out_dir / "figure9.csv", header, cols))

    fig, axes = new_figure(2, 1, size=(8.0, 9.0))
    axes = np.ravel(axes)
    styles = {name: dict(color=f"C{i}") for i, name in enumerate(curves)}
    styles["analytical"] = dict(color="k", lw=2)
    for ax, names, title in (
            (axes[0], ["analytical"] + [n for n in curves if n.startswith("Model 5")],
             "(a) Model 5 with several c vs analytical"),
            (axes[1], ["Model 4"] + [n for n in curves if n.startswith("Model 5") or n.startswith("Model 4, M_s")],
             "(b) Model 5 vs Model 4")):
        for n in names:
            ax.loglog(f, np.abs(curves[n]), label=n, **styles.get(n, {}))
        ax.set_title(title)
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("|receptance| [m/N]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    files.append(save_figure(fig, out_dir / "figure9.png"))

    summary_hz = (10.0, 50.0, 100.0, 150.0, 200.0, 300.0, 400.0, 500.0, 1000.0, 2000.0)
    si = [int(np.argmin(np.abs(f - s))) for s in summary_hz]
    rows_h = [[f"{f[i]:.0f}"] + [f"{abs(curves[n][i]):.3e}" for n in curves] for i in si]
    red_rows = [[f"{c:g}", str(info["n_dofs_full"]), str(info["order"]), str(info["n_factorizations"]),
                 f"{info['build_time_s']:.1f}", info.get("cache", "")] for c, info in reduced_info.items()]
    md = "\n".join([
        "# Figure 9: Model 5 (brick ballast layer) vs analytical and Model 4",
        "",
        "Half track (symmetric load), 67 sleepers, 8 rail elements per span, free ends, ballast mesh "
        f"{full.info['ballast_mesh_shape']} nodes (x, lateral, vertical), {full.n_dofs} dof, bonded sleeper tie. "
        "Generated by `trackcore study figure9`.",
        "",
        "## Correction factor c matching the analytical static stiffness",
        "",
        markdown_table(["k_b [MN/m]", "analytical K [MN/m]", "Model 5, c = 0 [MN/m]", "Model 5, c = 0.4 [MN/m]",
                        "matched c [m]", "E_b at matched c [MPa]"], rows_c),
        "",
        f"With the frictionless ('smooth') sleeper tie, k_b = 65 MN/m: matched c = {smooth['c']:.3f} m "
        f"(c = 0: {smooth['stiffness_at'][0.0] / 1e6:.2f} MN/m, c = 0.4: {smooth['stiffness_at'][0.4] / 1e6:.2f} MN/m).",
        "",
        "## First resonance and the mass a lumped ballast model needs",
        "",
        f"First resonance: Model 4 {f1_4:.1f} Hz, Model 5 (c = {c_star:.3f} m) {f1_5:.1f} Hz. "
        f"Model 4 reaches Model 5's first resonance with {added:.0f} kg added to each sleeper "
        f"(M_s = {p.sleeper_mass:g} kg -> {p.sleeper_mass + added:.0f} kg), "
        f"{100 * added / ballast_mass_per_sleeper:.0f} % of the ballast mass under one sleeper "
        f"({ballast_mass_per_sleeper:.0f} kg: rho (w_b1 + w_b2) h_b L_s).",
        "",
        "## Receptance magnitude [m/N]",
        "",
        markdown_table(["f [Hz]"] + list(curves), rows_h),
        "",
        "## Reduced models (rational Arnoldi, second-order Galerkin)",
        "",
        markdown_table(["c [m]", "full dof", "order", "factorisations", "time [s]", "cache"], red_rows),
        "",
        "Check against direct sparse solves (c = matched): max relative error "
        f"{check_err.max():.2e} at {', '.join(f'{x:.0f}' for x in f[idx])} Hz.",
        "",
    ])
    files.append(write_markdown(out_dir / "figure9.md", md))
    data = dict(matched=matched, smooth=smooth, c_star=c_star, first_resonance_model4=f1_4,
                first_resonance_model5=f1_5, added_sleeper_mass=added,
                ballast_mass_per_sleeper=ballast_mass_per_sleeper, check_error=check_err, curves=curves)
    return StudyOutput("figure9", files, md, data)


STUDY = Study("figure9", "Figure 9: Model 5 (brick ballast) for several c vs analytical and Model 4", run)

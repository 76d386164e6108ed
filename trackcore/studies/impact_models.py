"""The paper's question asked for impact: which track model is good enough for the
wheel-rail force at a wheel flat and at a dipped rail joint, and where does the 2-dof
model fail?

Peak contact force against speed (10-200 km/h) for a new 50 mm wheel flat (through the
wheel-centre trajectory) and a dipped joint (parabolic droops, total angle 10 mrad over
1 m), on Models 1-4 (reduced to 5 kHz) and Model 5 (its 2 kHz reduced model, beside
Model 2 reduced to the same band), with a 600 kg wheel at 100 kN (Table 1 track, load
above a sleeper).  For Model 2 the flat is also fed as its profile deviation, the input
known to mislead.  The joint's P2 force (the contact force low-passed at 200 Hz, peak)
is compared with the P2 formula of Jenkins et al. (1974), with the equivalent track mass,
stiffness and damping of the same Table 1 track and with the British values usually
quoted with the formula.  ``docs/results_impact.md`` discusses the output.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.signal import butter, sosfiltfilt

from ..analytical import discrete_receptance
from ..interaction import DippedJoint, Vehicle, WheelFlat, build_track, simulate_impact
from ..parameters import TrackParameters
from .common import (Progress, Study, StudyOutput, markdown_table, new_figure, quiet, save_figure, write_csv,
                     write_markdown)

#: Speeds [km/h].
SPEEDS_KMH = (10.0, 20.0, 30.0, 40.0, 60.0, 80.0, 100.0, 120.0, 140.0, 160.0, 180.0, 200.0)
#: Models at the default band (registry name -> label).
MODELS = {"two_dof": "Model 1 (2-dof)", "fe2d": "Model 2 (2D FE)", "fe3d_rigid_sleeper": "Model 3 (rigid sleepers)",
          "fe3d_flexible_sleeper": "Model 4 (flexible sleepers)"}
#: Model 5 and its like-for-like partner, reduced to this band [Hz].
BAND_5 = 2000.0
FLAT_LENGTH = 0.05
JOINT_ANGLE = 0.01
JOINT_LENGTH = 1.0
#: P2: peak of the contact force low-passed (zero phase, 4th-order Butterworth) at [Hz].
P2_CUTOFF_HZ = 200.0
#: The British track values usually quoted with Jenkins' P2 formula: mass [kg],
#: stiffness [N/m], damping [N s/m] per wheel.
JENKINS_BR_TRACK = (245.0, 150e6, 55.1e3)


def jenkins_p2(speed, angle, static_load, wheel_mass, track_mass, track_stiffness, track_damping):
    """Jenkins et al. (1974) P2 force [N] at a dipped joint of total angle ``angle`` [rad]
    at ``speed`` [m/s]: P0 + 2a V sqrt(M_u/(M_u + M_t)) (1 - C_t pi / (4 sqrt(K_t (M_u + M_t))))
    sqrt(K_t M_u), with the static wheel load P0 [N], unsprung mass M_u [kg] and the
    equivalent track mass M_t [kg], stiffness K_t [N/m] and damping C_t [N s/m]."""
    mu, mt, kt, ct = wheel_mass, track_mass, track_stiffness, track_damping
    v = np.asarray(speed, dtype=float)
    return static_load + angle * v * math.sqrt(mu / (mu + mt)) * (
        1.0 - ct * math.pi / (4.0 * math.sqrt(kt * (mu + mt)))) * math.sqrt(kt * mu)


def jenkins_model_exact(speed, angle, static_load, wheel_mass, track_mass, track_stiffness, track_damping):
    """Jenkins' model solved without the small-damping approximation: the wheel (M_u)
    and the track mass (M_t) move together on K_t, C_t after the joint gives the pair
    the downward velocity u = angle V M_u / (M_u + M_t) (momentum exchange of the rigid
    contact); y = (u / w_d) e^{-s t} sin(w_d t).  Returns the peaks [N] of the contact
    force P0 - M_u y'' and of the track force P0 + K_t y + C_t y' (arrays over
    ``speed`` [m/s]); underdamped tracks only."""
    mu, mt, kt, ct = wheel_mass, track_mass, track_stiffness, track_damping
    m = mu + mt
    wn = math.sqrt(kt / m)
    zeta = ct / (2.0 * math.sqrt(kt * m))
    if not zeta < 1.0:
        raise ValueError(f"the equivalent track is overdamped (damping ratio {zeta:.3g})")
    s, wd = zeta * wn, wn * math.sqrt(1.0 - zeta**2)
    t = np.linspace(0.0, 1.5 * 2 * math.pi / wd, 30001)
    y = np.exp(-s * t) * np.sin(wd * t) / wd                       # per unit initial velocity
    yd = np.exp(-s * t) * (np.cos(wd * t) - s / wd * np.sin(wd * t))
    ydd = -2.0 * s * yd - wn**2 * y
    u = angle * np.asarray(speed, dtype=float) * mu / m
    return static_load + u * np.max(-mu * ydd), static_load + u * np.max(kt * y + ct * yd)


def equivalent_track(params: TrackParameters, f_min: float = 5.0, f_max: float = 100.0) -> tuple:
    """(M_t [kg], K_t [N/m], C_t [N s/m]) of a single mass-spring-damper with the
    dynamic stiffness of the infinite discretely supported track above a sleeper
    (:func:`trackcore.analytical.discrete_receptance`), least-squares fitted from f_min
    to f_max [Hz] (Re 1/H = K_t - w^2 M_t, Im 1/H = w C_t)."""
    f = np.linspace(f_min, f_max, 60)
    w = 2 * np.pi * f
    z = 1.0 / discrete_receptance(params, f, "sleeper")
    (kt, mt), *_ = np.linalg.lstsq(np.column_stack([np.ones_like(w), -w**2]), z.real, rcond=None)
    ct = float(np.linalg.lstsq(w[:, None], z.imag, rcond=None)[0][0])
    return float(mt), float(kt), ct


def p2_force(time, force, static_load, cutoff_hz: float = P2_CUTOFF_HZ) -> float:
    """Peak [N] of the contact force [N] low-passed at ``cutoff_hz`` (zero phase)."""
    fs = 1.0 / (time[1] - time[0])
    sos = butter(4, cutoff_hz, fs=fs, output="sos")
    return float(static_load + np.max(sosfiltfilt(sos, force - static_load)))


@dataclass
class ImpactModelsResult:
    """Per case ('flat', 'flat_profile', 'joint') and model label: arrays over
    ``speeds_kmh`` of peak force [N], P2 force [N], least force [N] and time without
    contact [s]; ``states`` (label -> track states), ``bands`` (label -> Hz),
    ``histories`` (case, label) -> (time [s], force [N]) at ``history_speed_kmh``."""

    speeds_kmh: np.ndarray
    peak: dict = field(default_factory=dict)
    p2: dict = field(default_factory=dict)
    least: dict = field(default_factory=dict)
    loss: dict = field(default_factory=dict)
    states: dict = field(default_factory=dict)
    bands: dict = field(default_factory=dict)
    run_time_s: dict = field(default_factory=dict)
    histories: dict = field(default_factory=dict)
    history_speed_kmh: float = 100.0
    vehicle: Vehicle = field(default_factory=Vehicle)
    equivalent_track: tuple = ()


def compute(params: TrackParameters | None = None, *, models: dict | None = None, speeds_kmh=SPEEDS_KMH,
            options: dict | None = None, include_model5: bool = True, f_max: float | None = None,
            progress: Progress = quiet) -> ImpactModelsResult:
    """Run the impact cases on ``models`` (registry name -> label; default
    :data:`MODELS`) with model ``options`` (e.g. a small mesh), at ``speeds_kmh``;
    ``include_model5`` adds Model 5 and Model 2 at :data:`BAND_5`."""
    params = params or TrackParameters()
    models = dict(MODELS if models is None else models)
    veh = Vehicle()
    speeds = np.asarray(speeds_kmh, dtype=float)
    res = ImpactModelsResult(speeds, vehicle=veh, equivalent_track=equivalent_track(params))
    runs = [(name, label, {} if f_max is None else {"f_max": f_max}, name == "fe2d")
            for name, label in models.items()]
    if include_model5:
        runs += [("fe2d", f"Model 2 (2D FE, {BAND_5 / 1e3:g} kHz)", {"f_max": BAND_5}, False),
                 ("fe3d_ballast", f"Model 5 (ballast, {BAND_5 / 1e3:g} kHz)", {"f_max": BAND_5}, False)]
    cases = {"flat": WheelFlat(FLAT_LENGTH, wheel_radius=veh.wheel_radius),
             "flat_profile": WheelFlat(FLAT_LENGTH, wheel_radius=veh.wheel_radius, input="profile"),
             "joint": DippedJoint(JOINT_ANGLE, JOINT_LENGTH)}
    for name, label, kw, with_profile in runs:
        opts = dict(options or {}) if name != "two_dof" else {}
        track = build_track(name, params, opts, progress=progress, **kw)
        res.states[label] = track.n_states
        res.bands[label] = track.f_max if track.is_reduced else None
        for case, irr in cases.items():
            if case == "flat_profile" and not with_profile:
                continue
            progress(f"impact_models: {label}, {case}")
            key = (case, label)
            out = {k: [] for k in ("peak", "p2", "least", "loss")}
            t_run = 0.0
            for kmh in speeds:
                r = simulate_impact(name, params, opts, vehicle=veh, irregularity=irr, speed=kmh / 3.6, track=track)
                f = r.contact_force.max(axis=1)
                out["peak"].append(r.peak_force())
                out["p2"].append(p2_force(r.time, f, veh.static_wheel_load))
                out["least"].append(float(r.contact_force.min()))
                out["loss"].append(r.summary()["loss_of_contact_s"])
                t_run += r.meta["run_time_s"]
                if abs(kmh - res.history_speed_kmh) < 1e-9:
                    res.histories[key] = (r.time - irr.extent[0] / r.meta["speed_m_s"], f)
            for k, v in out.items():
                getattr(res, k)[key] = np.array(v)
            res.run_time_s[key] = t_run
    return res


def _columns(res: ImpactModelsResult):
    header = ["speed_km_h", "speed_m_s"]
    cols = [res.speeds_kmh, res.speeds_kmh / 3.6]
    for (case, label), peak in res.peak.items():
        tag = f"{case}|{label}"
        header += [f"peak_n|{tag}", f"p2_n|{tag}", f"min_n|{tag}", f"loss_of_contact_s|{tag}"]
        cols += [peak, res.p2[(case, label)], res.least[(case, label)], res.loss[(case, label)]]
    mt, kt, ct = res.equivalent_track
    veh = res.vehicle
    for tag, track in (("table1_equivalent_track", (mt, kt, ct)), ("british_track", JENKINS_BR_TRACK)):
        header.append(f"jenkins_p2_n|{tag}")
        cols.append(jenkins_p2(res.speeds_kmh / 3.6, JOINT_ANGLE, veh.static_wheel_load, veh.wheel_mass, *track))
    contact, track_force = jenkins_model_exact(res.speeds_kmh / 3.6, JOINT_ANGLE, veh.static_wheel_load,
                                               veh.wheel_mass, mt, kt, ct)
    header += ["jenkins_model_exact_contact_n|table1_equivalent_track",
               "jenkins_model_exact_track_force_n|table1_equivalent_track"]
    cols += [contact, track_force]
    return header, cols


def plot(path, res: ImpactModelsResult) -> Path:
    """Peak force [kN] against speed [km/h]: the flat (left) and the joint (right, with
    P2 and Jenkins' formula)."""
    fig, ax = new_figure(1, 2, size=(12.0, 5.5), sharex=False)
    v = res.speeds_kmh
    labels = list(dict.fromkeys(label for _, label in res.peak))
    style = {label: f"C{i}" for i, label in enumerate(labels)}
    for (case, label), peak in res.peak.items():
        if case == "flat":
            ax[0, 0].plot(v, peak / 1e3, "o-", color=style[label], label=label)
        elif case == "flat_profile":
            ax[0, 0].plot(v, peak / 1e3, "x:", color=style[label], label=f"{label}, profile input")
        else:
            ax[0, 1].plot(v, peak / 1e3, "o-", color=style[label], label=f"{label} peak")
            ax[0, 1].plot(v, res.p2[(case, label)] / 1e3, "s--", color=style[label], mfc="none", alpha=0.8,
                          label=f"{label} P2")
    veh = res.vehicle
    for track, text, ls in ((res.equivalent_track, "Jenkins P2, Table 1 equivalent track", "k-"),
                            (JENKINS_BR_TRACK, "Jenkins P2, British track values", "k:")):
        ax[0, 1].plot(v, jenkins_p2(v / 3.6, JOINT_ANGLE, veh.static_wheel_load, veh.wheel_mass, *track) / 1e3,
                      ls, lw=2, label=text)
    contact, _ = jenkins_model_exact(v / 3.6, JOINT_ANGLE, veh.static_wheel_load, veh.wheel_mass,
                                     *res.equivalent_track)
    ax[0, 1].plot(v, contact / 1e3, "k-.", lw=1.5, label="Jenkins' model solved exactly, contact force")
    v_c = 3.6 * math.sqrt(veh.static_wheel_load * veh.wheel_radius / veh.wheel_mass)
    ax[0, 0].axvline(v_c, color="k", lw=0.8, ls=":", label=f"rigid-track loss of contact, {v_c:.0f} km/h")
    ax[0, 0].set_title(f"new wheel flat, {FLAT_LENGTH * 1e3:g} mm (wheel-centre trajectory)")
    ax[0, 1].set_title(f"dipped joint, {JOINT_ANGLE * 1e3:g} mrad over {JOINT_LENGTH:g} m")
    for a in ax[0]:
        a.set_xlabel("speed [km/h]")
        a.set_ylabel("contact force [kN]")
        a.grid(True, alpha=0.3)
        a.legend(fontsize="x-small")
    return save_figure(fig, path)


def plot_histories(path, res: ImpactModelsResult) -> Path:
    """Contact force [kN] against time [s] from the irregularity's start, at
    ``history_speed_kmh``, for every model: flat (top) and joint (bottom)."""
    fig, ax = new_figure(2, 1, size=(9.0, 7.5), sharex=False)
    for (case, label), (t, f) in res.histories.items():
        if case == "flat_profile":
            continue
        a = ax[0, 0] if case == "flat" else ax[1, 0]
        a.plot(t * 1e3, f / 1e3, label=label)
    ax[0, 0].set_xlim(-1, 12)
    ax[1, 0].set_xlim(0, 1e3 * JOINT_LENGTH / (res.history_speed_kmh / 3.6) + 15)
    ax[0, 0].set_title(f"{res.history_speed_kmh:g} km/h: flat (top), joint (bottom)")
    for a in ax[:, 0]:
        a.set_xlabel("time from the irregularity's start [ms]")
        a.set_ylabel("contact force [kN]")
        a.grid(True, alpha=0.3)
        a.legend(fontsize="x-small")
    return save_figure(fig, path)


def _k(x):
    return f"{x / 1e3:.1f}"


def markdown(res: ImpactModelsResult) -> str:
    """Markdown tables: peak force per case and model, P2 and Jenkins, loss of contact."""
    v = res.speeds_kmh
    veh = res.vehicle
    head = ["model (states, band)", *[f"{x:g}" for x in v]]
    text = ["# Impact: peak contact force against speed, Models 1-5\n",
            f"Wheel {veh.wheel_mass:g} kg, static load {veh.static_wheel_load / 1e3:g} kN, R = {veh.wheel_radius} m; "
            "Table 1 track, load above a sleeper. Force in kN, speed in km/h. Generated by "
            "`trackcore study impact_models`.\n"]

    def label_of(label):
        b = res.bands.get(label)
        return f"{label} ({res.states[label]}, {'exact' if b is None else f'{b / 1e3:g} kHz'})"

    for case, title in (("flat", f"New wheel flat {FLAT_LENGTH * 1e3:g} mm, wheel-centre trajectory: peak force"),
                        ("flat_profile", "The same flat fed as its profile deviation: peak force"),
                        ("joint", f"Dipped joint {JOINT_ANGLE * 1e3:g} mrad over {JOINT_LENGTH:g} m: peak force")):
        rows = [[label_of(label), *[_k(x) for x in res.peak[(c, label)]]] for (c, label) in res.peak if c == case]
        if rows:
            text += [f"\n## {title}\n", markdown_table(head, rows)]
    rows = [[label_of(label), *[_k(x) for x in res.p2[(c, label)]]] for (c, label) in res.p2 if c == "joint"]
    mt, kt, ct = res.equivalent_track
    for track, name in (((mt, kt, ct), f"Jenkins P2, Table 1 equivalent track (M_t {mt:.0f} kg, K_t {kt / 1e6:.0f} "
                                        f"MN/m, C_t {ct / 1e3:.1f} kN s/m)"),
                        (JENKINS_BR_TRACK, "Jenkins P2, British track values (245 kg, 150 MN/m, 55.1 kN s/m)")):
        rows.append([name, *[_k(x) for x in jenkins_p2(v / 3.6, JOINT_ANGLE, veh.static_wheel_load,
                                                        veh.wheel_mass, *track)]])
    contact, track_force = jenkins_model_exact(v / 3.6, JOINT_ANGLE, veh.static_wheel_load, veh.wheel_mass, mt, kt, ct)
    rows.append(["Jenkins' model solved exactly, Table 1 equivalent track: contact force",
                 *[_k(x) for x in contact]])
    rows.append(["the same: track force (spring and damper)", *[_k(x) for x in track_force]])
    text += [f"\n## Dipped joint: P2 force (contact force low-passed at {P2_CUTOFF_HZ:g} Hz, peak)\n",
             markdown_table(head, rows)]
    rows = [[f"{label_of(label)}, {c}", *[f"{1e3 * x:.2f}" for x in res.loss[(c, label)]]]
            for (c, label) in res.loss if c in ("flat", "flat_profile")]
    text += ["\n## Wheel flat: time without contact [ms]\n", markdown_table(head, rows)]
    rows = [[f"{label}, {c}", f"{res.run_time_s[(c, label)]:.1f}"] for (c, label) in res.run_time_s]
    text += ["\n## Run time of the stepping, all speeds [s]\n", markdown_table(["model, case", "s"], rows)]
    return "\n".join(text)


def run(out_dir, progress: Progress = quiet) -> StudyOutput:
    """Compute the study and write impact_models.csv/.png/.md (and the force histories
    at 100 km/h, impact_models_histories.png) into ``out_dir``."""
    out = Path(out_dir)
    res = compute(progress=progress)
    header, cols = _columns(res)
    files = [write_csv(out / "impact_models.csv", header, cols), plot(out / "impact_models.png", res),
             plot_histories(out / "impact_models_histories.png", res)]
    text = markdown(res)
    files.append(write_markdown(out / "impact_models.md", text))
    return StudyOutput("impact_models", files, text, data=res)


STUDY = Study("impact_models", "Impact: peak wheel-rail force at a wheel flat and a dipped joint, Models 1-5", run)

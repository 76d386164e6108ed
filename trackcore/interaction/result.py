"""The result of an impact simulation: time histories, the summary, the CSV and the plot.

Units: time [s], forces [N], displacements and irregularity [m] (positive down /
positive where material is added), speed [m/s], Hertz constant [N/m^1.5].
"""
from __future__ import annotations

import csv
import io
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["ImpactResult", "CSV_COLUMNS", "SUMMARY_KEYS", "loss_of_contact_time"]

#: Columns of the impact CSV (a wheelset: each but ``time_s`` per side, ``_left`` / ``_right``).
CSV_COLUMNS = ("time_s", "contact_force_n", "wheel_displacement_m", "rail_displacement_m", "irregularity_m")
#: Keys of :meth:`ImpactResult.summary`.
SUMMARY_KEYS = ("peak_contact_force_n", "min_contact_force_n", "time_of_peak_s", "loss_of_contact_s",
                "static_load_n", "wheel_mass_kg", "hertz_constant", "speed_m_s", "time_step_s",
                "reduction_f_max_hz", "track_states")


def loss_of_contact_time(time, compression) -> float:
    """Total time [s] with the compression [m] below zero (zero contact force), its
    crossings located by linear interpolation between samples."""
    t = np.asarray(time, dtype=float)
    d = np.asarray(compression, dtype=float)
    d0, d1, dt = d[:-1], d[1:], np.diff(t)
    out = np.where((d0 < 0) & (d1 < 0), dt, 0.0)
    down = (d0 >= 0) & (d1 < 0)
    up = (d0 < 0) & (d1 >= 0)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(down, dt * (-d1) / (d0 - d1), out)
        out = np.where(up, dt * (-d0) / (d1 - d0), out)
    return float(np.sum(out))


@dataclass
class ImpactResult:
    """Time histories of an impact run, sampled at every time step from t = 0
    (static equilibrium): ``time`` (n,) [s]; ``contact_force`` [N], ``compression`` [m],
    ``wheel_displacement`` [m], ``rail_displacement`` [m] and ``irregularity`` [m], each
    (n, n_contacts).  ``sides`` names the contacts ((): one wheel; ('left', 'right'): a
    wheelset).  ``meta``: model, method, static load, wheel mass, Hertz constant, speed,
    time step, reduction band, track states, timings, irregularity."""

    time: np.ndarray
    contact_force: np.ndarray
    compression: np.ndarray
    wheel_displacement: np.ndarray
    rail_displacement: np.ndarray
    irregularity: np.ndarray
    sides: tuple = ()
    meta: dict = field(default_factory=dict)

    @property
    def n_contacts(self) -> int:
        return self.contact_force.shape[1]

    def peak_force(self) -> float:
        """Largest contact force [N] (over the contacts)."""
        return float(np.max(self.contact_force))

    def loss_of_contact(self) -> np.ndarray:
        """Time without contact [s], per contact."""
        return np.array([loss_of_contact_time(self.time, self.compression[:, i]) for i in range(self.n_contacts)])

    def summary(self) -> dict:
        """The summary (:data:`SUMMARY_KEYS`): peak and least contact force [N] and the
        time of the peak [s] over all contacts, the longest time without contact [s],
        the static load [N], wheel mass [kg], Hertz constant [N/m^1.5], speed [m/s],
        time step [s], reduction band [Hz] (None: not reduced) and number of track states."""
        i = int(np.argmax(np.max(self.contact_force, axis=1)))
        m = self.meta
        f_max = m.get("reduction_f_max_hz")
        return {
            "peak_contact_force_n": float(np.max(self.contact_force)),
            "min_contact_force_n": float(np.min(self.contact_force)),
            "time_of_peak_s": float(self.time[i]),
            "loss_of_contact_s": float(np.max(self.loss_of_contact())),
            "static_load_n": float(m["static_load_n"]),
            "wheel_mass_kg": float(m["wheel_mass_kg"]),
            "hertz_constant": float(m["hertz_constant"]),
            "speed_m_s": float(m["speed_m_s"]),
            "time_step_s": float(m["time_step_s"]),
            "reduction_f_max_hz": None if f_max is None else float(f_max),
            "track_states": int(m["track_states"]),
        }

    def summary_json(self) -> str:
        """:meth:`summary` as JSON text."""
        return json.dumps(self.summary(), indent=2) + "\n"

    def csv_header(self) -> list[str]:
        if not self.sides:
            return list(CSV_COLUMNS)
        return ["time_s"] + [f"{c}_{s}" for s in self.sides for c in CSV_COLUMNS[1:]]

    def csv_text(self) -> str:
        """The CSV (:data:`CSV_COLUMNS`), floats to 10 significant digits."""
        cols = [self.time]
        for i in range(self.n_contacts):
            cols += [self.contact_force[:, i], self.wheel_displacement[:, i], self.rail_displacement[:, i],
                     self.irregularity[:, i]]
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(self.csv_header())
        for row in np.column_stack(cols):
            w.writerow([format(float(v), ".10g") for v in row])
        return buf.getvalue()

    def write_csv(self, path) -> Path:
        """Write :meth:`csv_text` to ``path``."""
        path = Path(path)
        path.write_text(self.csv_text())
        return path

    def plot(self, path, title: str | None = None) -> Path:
        """PNG of the contact force [N], the wheel and rail displacements [m] and the
        irregularity [m] against time [s] (matplotlib object API, Agg canvas)."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=(8.0, 8.0), layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.subplots(3, 1, sharex=True)
        labels = [f" {s}" for s in self.sides] if self.sides else [""]
        for i, lab in enumerate(labels):
            ax[0].plot(self.time, self.contact_force[:, i] / 1e3, label=f"contact force{lab}")
            ax[1].plot(self.time, self.wheel_displacement[:, i] * 1e3, label=f"wheel{lab}")
            ax[1].plot(self.time, self.rail_displacement[:, i] * 1e3, "--", label=f"rail{lab}")
            ax[2].plot(self.time, self.irregularity[:, i] * 1e3, label=f"irregularity{lab}")
        ax[0].axhline(self.meta.get("static_load_n", 0.0) / 1e3, color="k", lw=0.7, ls=":", label="static load")
        ax[0].set_ylabel("contact force [kN]")
        ax[1].set_ylabel("displacement, down [mm]")
        ax[2].set_ylabel("irregularity [mm]")
        ax[2].set_xlabel("time [s]")
        for a in ax:
            a.grid(True, alpha=0.3)
            a.legend(fontsize="small")
        m = self.meta
        ax[0].set_title(title or (f"{m.get('model', '')} ({m.get('method', '')}), v = {m.get('speed_m_s', 0):.3g} m/s, "
                                  f"{m.get('irregularity', {}).get('kind', '')}"))
        path = Path(path)
        fig.savefig(path, dpi=110)
        return path

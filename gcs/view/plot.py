"""``gcs plot LOGDIR``: the paper's figures for one flight, from its ticks.csv.

* trajectory.png: side view (along-track x vs altitude) and top view (x vs cross-track y), the
  helicopter's attitude drawn as a fuselage segment every 0.06 s (as the paper's Fig. 8/10),
  the pad drawn where mocap measured it, the corridor outline on the top view;
* attitude.png: roll, pitch, yaw and body rates against time, commands dashed;
* position.png: along-track, cross-track and altitude position and velocity against time.
Phase boundaries are marked on every time axis.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

SEGMENT_EVERY_S = 0.06
FUSELAGE_HALF_M = 0.3


def load_ticks(log_dir: str | Path) -> dict[str, np.ndarray]:
    with open(Path(log_dir) / "ticks.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{log_dir}/ticks.csv has no rows")
    cols: dict[str, np.ndarray] = {}
    for key in rows[0]:
        vals = [r[key] for r in rows]
        if key in ("phase", "event"):
            cols[key] = np.array(vals, dtype=object)
        else:
            cols[key] = np.array([float(v) if v not in ("", None) else np.nan for v in vals])
    return cols


def phase_starts(d) -> list[tuple[float, str]]:
    out, prev = [], None
    for t, ph in zip(d["t_s"], d["phase"]):
        if ph != prev:
            out.append((float(t), str(ph)))
            prev = ph
    return out


def _mark_phases(ax, starts, t0, t1, label=True):
    for t, name in starts:
        if t0 <= t <= t1:
            ax.axvline(t, color="0.6", lw=0.7, ls=":")
            if label:
                ax.text(t, 1.0, f" {name}", transform=ax.get_xaxis_transform(), rotation=90, va="top",
                        fontsize=6, color="0.4")


def _window(d):
    """The interesting part: from the approach (or hover) to the end."""
    starts = phase_starts(d)
    names = [n for _, n in starts]
    t_start = next((t for t, n in starts if n == "APPROACH"), None)
    if t_start is None:
        t_start = next((t for t, n in starts if n == "TAKEOFF"), float(d["t_s"][0]))
    t_start = max(float(d["t_s"][0]), t_start - 0.5)
    t_end = next((t for t, n in starts if n in ("RECOVER", "BONDED")), float(d["t_s"][-1]))
    t_end = min(float(d["t_s"][-1]), t_end + (1.5 if "RECOVER" in names else 0.5))
    return t_start, t_end, starts


def plot(log_dir: str | Path, out_dir: str | Path | None = None) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = load_ticks(log_dir)
    out = Path(out_dir or log_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = d["t_s"]
    t0, t1, starts = _window(d)
    w = (t >= t0) & (t <= t1) & np.isfinite(d["x_m"])
    x, y, alt = d["x_m"][w], d["y_m"][w], -d["z_m"][w]
    pitch, yaw = d["pitch_rad"][w], d["yaw_rad"][w]
    tw = t[w]
    files = []

    # ---- trajectory: side and top views with attitude segments
    fig, (ax_s, ax_t) = plt.subplots(2, 1, figsize=(8, 8), constrained_layout=True)
    ax_s.plot(x, alt, color="0.3", lw=0.8)
    ax_t.plot(x, y, color="0.3", lw=0.8)
    next_t = -1e9
    for i in range(len(tw)):
        if tw[i] >= next_t:
            next_t = tw[i] + SEGMENT_EVERY_S
            cx, sx = math.cos(pitch[i]), math.sin(pitch[i])
            ax_s.plot([x[i] - FUSELAGE_HALF_M * cx, x[i] + FUSELAGE_HALF_M * cx],
                      [alt[i] - FUSELAGE_HALF_M * sx, alt[i] + FUSELAGE_HALF_M * sx], color="tab:blue", lw=1.2)
            cy, sy = math.cos(yaw[i]), math.sin(yaw[i])
            ax_t.plot([x[i] - FUSELAGE_HALF_M * cy, x[i] + FUSELAGE_HALF_M * cy],
                      [y[i] - FUSELAGE_HALF_M * sy, y[i] + FUSELAGE_HALF_M * sy], color="tab:blue", lw=1.2)
    pad_ok = np.isfinite(d["pad_x_m"])
    if pad_ok.any():
        px, py, pz, pa = (float(np.nanmedian(d[k][pad_ok])) for k in ("pad_x_m", "pad_y_m", "pad_z_m", "pad_pitch_rad"))
        half = 0.6
        # plate edge in the side view: along the upslope direction (cos a, -sin a) in (x, z)
        ax_s.plot([px - half * math.cos(pa), px + half * math.cos(pa)],
                  [-pz - half * math.sin(pa), -pz + half * math.sin(pa)], color="tab:brown", lw=4, label="pad")
        ax_t.add_patch(plt.Rectangle((px - half * math.cos(pa), py - half), 2 * half * math.cos(pa), 2 * half,
                                     color="tab:brown", alpha=0.5, label="pad"))
        ax_s.legend(loc="upper left", fontsize=8)
    ax_s.axhline(0.0, color="k", lw=0.8)
    ax_s.set(xlabel="along track x (north) [m]", ylabel="altitude [m]", title="Side view")
    ax_s.set_aspect("equal", adjustable="datalim")
    ax_t.set(xlabel="along track x (north) [m]", ylabel="cross track y (east) [m]", title="Top view")
    ax_t.set_aspect("equal", adjustable="datalim")
    ax_t.invert_yaxis()
    for ax in (ax_s, ax_t):
        ax.grid(alpha=0.3)
    fig.suptitle(f"{Path(log_dir).name}: attitude segments every {SEGMENT_EVERY_S} s")
    p = out / "trajectory.png"
    fig.savefig(p, dpi=130)
    plt.close(fig)
    files.append(p)

    # ---- attitude and rates
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True, constrained_layout=True)
    for key, cmd, c, lab in (("roll_rad", "roll_cmd_rad", "tab:blue", "roll"),
                             ("pitch_rad", "pitch_cmd_rad", "tab:orange", "pitch"),
                             ("yaw_rad", "yaw_cmd_rad", "tab:green", "yaw")):
        axes[0].plot(tw, np.degrees(d[key][w]), color=c, label=lab)
        axes[0].plot(tw, np.degrees(d[cmd][w]), color=c, ls="--", lw=0.8)
    for key, c, lab in (("p_rad_s", "tab:blue", "p"), ("q_rad_s", "tab:orange", "q"), ("r_rad_s", "tab:green", "r")):
        axes[1].plot(tw, np.degrees(d[key][w]), color=c, label=lab)
    axes[0].set(ylabel="attitude [deg] (dashed: command)")
    axes[1].set(ylabel="body rate [deg/s]", xlabel="time [s]")
    for ax in axes:
        ax.legend(loc="upper left", fontsize=8)
        ax.grid(alpha=0.3)
        _mark_phases(ax, starts, t0, t1, label=ax is axes[0])
    p = out / "attitude.png"
    fig.savefig(p, dpi=130)
    plt.close(fig)
    files.append(p)

    # ---- position and velocity
    fig, axes = plt.subplots(3, 2, figsize=(10, 7), sharex=True, constrained_layout=True)
    for row, (pk, vk, name, sign) in enumerate((("x_m", "vx_m_s", "along track", 1), ("y_m", "vy_m_s", "cross track", 1),
                                                 ("z_m", "vz_m_s", "altitude", -1))):
        axes[row, 0].plot(tw, sign * d[pk][w])
        axes[row, 1].plot(tw, sign * d[vk][w])
        axes[row, 0].set(ylabel=f"{name} [m]")
        axes[row, 1].set(ylabel=f"{'climb rate' if sign < 0 else name + ' speed'} [m/s]")
        for ax in axes[row]:
            ax.grid(alpha=0.3)
            _mark_phases(ax, starts, t0, t1, label=row == 0)
    axes[2, 0].set(xlabel="time [s]")
    axes[2, 1].set(xlabel="time [s]")
    p = out / "position.png"
    fig.savefig(p, dpi=130)
    plt.close(fig)
    files.append(p)
    return files

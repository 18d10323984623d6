"""``gcs plot LOGDIR``: one flight's figures, from its ``ticks.csv`` (docs/plots.md).

What a controls engineer looks at first, each against what the loops were asked for:

* trajectory.png: side view (north x against altitude) and top view (north x against east y;
  for a pad not facing south, x along its approach and y to the right: the log's approach frame),
  the same x range and equal axes so the geometry is true; the attitude drawn as a fuselage
  segment every 0.06 s (the paper's Fig. 8/10), coloured by phase; the pad where mocap
  measured it; the corridor from the flown mission (``mission.yaml`` in the log);
* position.png, velocity.png: north, east, altitude and their rates, the reference dashed;
* attitude.png: roll, pitch and yaw against the attitude target (dashed), and the body rates;
* collective.png: the collective with its [0, 1] limits and the ticks it sat at one; the
  velocity loops' integrators (wind-up shows here);
* margins.png: the corridor margin (negative: outside) and the distance to the pad's
  touchdown point.

Every time axis shows the same window (the whole flight, or ``phases`` plus a margin) with the
phases as alternating light bands, their names in a strip above the data so they never cover a
trace. Titles carry the mission, the seed, the outcome (``summary.json``) and the window.

The figures are built as ``matplotlib.figure.Figure`` objects without pyplot (``figures``), so a
test reads their axes' limits and titles instead of pixels; ``plot`` saves them. SI and radians
in the log and in here; degrees only on the attitude figure's axes.
"""
from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

SEGMENT_EVERY_S = 0.06
PHASE_COLOURS = ("C0", "C1", "C2", "C3", "C4", "C6", "C8", "C9", "tab:olive", "navy")   # no C5 (pad), C7 (path)
FUSELAGE_HALF_M = 0.3
PHASE_MARGIN_S = 0.5          # shown either side of the phases asked for
DPI = 110
FIGURES = ("trajectory", "position", "velocity", "attitude", "collective", "margins")
BAND_COLOURS = ("#dde6f0", "#f3f3f3")       # alternating phase bands, light enough to read traces on
REF_STYLE = {"color": "k", "ls": "--", "lw": 0.9}
STRIP_ROWS = 6                # at most, in the phase strip (a narrow phase's name moves down a row)
LABEL_FONT_PT = 6.5


# ------------------------------------------------------------------ the log
def load_ticks(log_dir: str | Path) -> dict[str, np.ndarray]:
    """``ticks.csv`` as columns: floats (NaN where empty), ``phase``, ``event`` and ``abort_reason`` as strings."""
    with open(Path(log_dir) / "ticks.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{log_dir}/ticks.csv has no rows")
    cols: dict[str, np.ndarray] = {}
    for key in rows[0]:
        vals = [r[key] for r in rows]
        if key in ("phase", "event", "abort_reason"):
            cols[key] = np.array(vals, dtype=object)
        else:
            cols[key] = np.array([float(v) if v not in ("", None) else np.nan for v in vals])
    return cols


def column(d: dict[str, np.ndarray], name: str) -> np.ndarray:
    """A column, or NaN throughout for one an older log does not have (no reference is drawn)."""
    return d[name] if name in d else np.full(len(d["t_s"]), np.nan)


@dataclass(frozen=True, slots=True)
class FlightMeta:
    """What identifies the flight in a title: from ``summary.json`` (``seed`` since issue 14;
    None in older logs or with ``--connect``)."""
    mission: str
    seed: int | None
    outcome: str
    abort_reason: str | None
    log_name: str
    # the log's frame: the approach frame's heading from north (summary ``approach_heading_deg``;
    # 0, the lab's NED, for a pad facing south and in older logs)
    approach_heading_deg: float = 0.0

    @property
    def axes(self) -> tuple[str, str]:
        """The horizontal axes' names in the figures."""
        return ("north", "east") if not self.approach_heading_deg else ("approach", "right of approach")

    @property
    def title(self) -> str:
        seed = "seed ?" if self.seed is None else f"seed {self.seed}"
        reason = (f" ({self.abort_reason})" if self.abort_reason not in (None, "none") and
                  self.outcome not in ("bonded", "landed") else "")
        return f"{self.mission}, {seed}, {self.outcome}{reason}"


def load_meta(log_dir: str | Path) -> FlightMeta:
    """The flight's identity; a log without a summary (a killed run) still plots, saying so."""
    log_dir = Path(log_dir)
    try:
        s = json.loads((log_dir / "summary.json").read_text())
    except (OSError, ValueError):
        s = {}
    mission = s.get("mission") or _mission_yaml(log_dir).get("name") or log_dir.name
    return FlightMeta(str(mission), s.get("seed"), s.get("outcome", "no summary.json"), s.get("abort_reason"),
                      log_dir.name, float(s.get("approach_heading_deg") or 0.0))


def _mission_yaml(log_dir: Path) -> dict:
    try:
        data = yaml.safe_load((log_dir / "mission.yaml").read_text())
    except (OSError, yaml.YAMLError):
        return {}
    return data if isinstance(data, dict) else {}


def _geometry(log_dir: Path) -> tuple[float, dict | None]:
    """(pad side, corridor) as the flown mission set them, defaults filled from its schema."""
    from gcs.mission.missionfile import SCHEMA
    m = _mission_yaml(log_dir)
    pad = m.get("pad") if isinstance(m.get("pad"), dict) else {}
    size = float(pad.get("size_m", SCHEMA["pad"]["size_m"].default))
    if not m:
        return size, None
    c = m.get("corridor") if isinstance(m.get("corridor"), dict) else {}
    return size, {k: float(c.get(k, f.default)) for k, f in SCHEMA["corridor"].items()}


# ------------------------------------------------------------------ phases and the window
@dataclass(frozen=True, slots=True)
class Span:
    """One stretch of a phase: from its first tick to the next phase's first tick (or the end)."""
    t0_s: float
    t1_s: float
    name: str
    index: int            # order in the flight: the band colour alternates on it


def phase_spans(d: dict[str, np.ndarray]) -> list[Span]:
    """The phases in flight order. The last one lasts its ticks plus one tick period, so a
    phase of one tick (DONE) still has a band and a name."""
    t, ph = d["t_s"], d["phase"]
    starts = [0] + [i for i in range(1, len(t)) if ph[i] != ph[i - 1]]
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.01
    ends = [float(t[i]) for i in starts[1:]] + [float(t[-1]) + dt]
    return [Span(float(t[a]), b, str(ph[a]), k) for k, (a, b) in enumerate(zip(starts, ends))]


@dataclass(frozen=True, slots=True)
class Window:
    t0_s: float
    t1_s: float
    phases: tuple[str, ...] | None     # None: the whole flight

    @property
    def label(self) -> str:
        span = f"{self.t0_s:.1f}-{self.t1_s:.1f} s"
        if self.phases is None:
            return f"whole flight, {span}"
        return f"{'+'.join(self.phases)} only ({span}, {PHASE_MARGIN_S:g} s either side)"

    @property
    def suffix(self) -> str:
        """File name suffix: none for the whole flight, so its files keep their names."""
        return "" if self.phases is None else "_" + "-".join(p.lower() for p in self.phases)


def parse_phases(text: str | None) -> tuple[str, ...] | None:
    """``--phase APPROACH,flare`` -> ("APPROACH", "FLARE"); None or empty: the whole flight."""
    if text is None:
        return None
    names = tuple(dict.fromkeys(p.strip().upper() for p in text.split(",") if p.strip()))
    if not names:
        raise ValueError(f"--phase {text!r}: no phase named")
    return names


def select_window(spans: Sequence[Span], phases: Sequence[str] | None, margin_s: float = PHASE_MARGIN_S) -> Window:
    """The whole flight, or from the first start to the last end of the phases named (every
    stretch of each: a HOVER entered twice covers both), widened by ``margin_s`` and clipped to
    the flight. A phase the flight never entered is an error naming those it did."""
    t_first, t_last = spans[0].t0_s, spans[-1].t1_s
    if not phases:
        return Window(t_first, t_last, None)
    flown = list(dict.fromkeys(s.name for s in spans))
    missing = [p for p in phases if p not in flown]
    if missing:
        raise ValueError(f"--phase {','.join(missing)}: not flown here (phases: {', '.join(flown)})")
    chosen = [s for s in spans if s.name in phases]
    return Window(max(t_first, min(s.t0_s for s in chosen) - margin_s),
                  min(t_last, max(s.t1_s for s in chosen) + margin_s), tuple(phases))


def label_rows(spans: Sequence[Span], win: Window, width_in: float, font_pt: float = LABEL_FONT_PT,
               rows: int = STRIP_ROWS) -> list[tuple[Span, float, int]]:
    """Where each visible phase's name goes in the strip: (span, centre time, row). Centred on
    the visible part of its band, kept inside the window, and moved down a row when it would
    overlap the name before it in that row (``width_in``: the axes' width, inches; a name's
    width estimated at 0.75 em a character, capitals). Pure, so the placement is testable."""
    s_per_in = (win.t1_s - win.t0_s) / max(width_in, 1e-3)
    half_char_s = 0.5 * 0.75 * font_pt / 72.0 * s_per_in
    ends = [-math.inf] * rows
    out = []
    for sp in spans:
        a, b = max(sp.t0_s, win.t0_s), min(sp.t1_s, win.t1_s)
        if b <= a:
            continue
        half = half_char_s * (len(sp.name) + 2)
        c = min(max(0.5 * (a + b), win.t0_s + half), win.t1_s - half)
        row = next((r for r in range(rows) if c - half >= ends[r]), min(range(rows), key=lambda r: ends[r]))
        ends[row] = c + half
        out.append((sp, c, row))
    return out


# ------------------------------------------------------------------ drawing helpers
def _figure(figsize):
    """A figure on its own Agg canvas: no pyplot state, and ``fig.canvas.draw()`` lays it out."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=figsize, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _time_axes(fig, n: int, spans, win: Window, what: str, meta: FlightMeta):
    """A phase strip on top (as many label rows as the names need) and ``n`` data axes below,
    all on the window's time range."""
    labels = label_rows(spans, win, fig.get_figwidth() - 1.3)
    rows = 1 + max((r for *_, r in labels), default=0)
    data_in = (fig.get_figheight() - 1.4) / n                   # about each data axes' height
    strip_in = 0.17 * rows + 0.06
    axes = fig.subplots(n + 1, 1, sharex=True, gridspec_kw={"height_ratios": [strip_in / data_in] + [1.0] * n})
    strip, data = axes[0], list(axes[1:])
    for ax in data:
        _bands(ax, spans, win)
        ax.grid(alpha=0.3)
    _strip(strip, spans, win, labels, rows)
    data[-1].set_xlabel("time since start, ground-station clock [s]")
    data[-1].set_xlim(win.t0_s, win.t1_s)
    fig.suptitle(f"{what}: {meta.title}\n{win.label}, log {meta.log_name}", fontsize=10)
    return data


def _bands(ax, spans, win: Window) -> None:
    for sp in spans:
        if sp.t1_s > win.t0_s and sp.t0_s < win.t1_s:
            ax.axvspan(sp.t0_s, sp.t1_s, color=BAND_COLOURS[sp.index % 2], lw=0, zorder=0)


def _strip(ax, spans, win: Window, labels, rows: int) -> None:
    """The phase names, in their own axes above the data (they cover no trace)."""
    _bands(ax, spans, win)
    for sp, c, row in labels:
        ax.text(c, 1.0 - (row + 0.5) / rows, sp.name, ha="center", va="center", fontsize=LABEL_FONT_PT,
                color="0.25", clip_on=True)
    ax.set_ylim(0.0, 1.0)
    ax.set_yticks([])
    ax.tick_params(axis="x", which="both", bottom=False, labelbottom=False)
    for side in ("left", "right", "bottom"):
        ax.spines[side].set_visible(False)
    ax.set_ylabel("phase", rotation=0, ha="right", va="center", fontsize=8)


def _unwrap(a: np.ndarray) -> np.ndarray:
    """np.unwrap over the finite samples only (a NaN would spoil every later one)."""
    out = a.copy()
    ok = np.isfinite(a)
    out[ok] = np.unwrap(a[ok])
    return out


def _in(t: np.ndarray, win: Window) -> np.ndarray:
    return (t >= win.t0_s) & (t <= win.t1_s)


# ------------------------------------------------------------------ the figures
def trajectory_figure(d, spans, win: Window, meta: FlightMeta, log_dir: Path):
    """Side and top views on one x range, equal axes (``adjustable="box"``: the data limits are
    set here, the boxes take the shape they imply, so nothing is clipped)."""
    w = _in(d["t_s"], win) & np.isfinite(d["x_m"])
    t, x, y, alt = d["t_s"][w], d["x_m"][w], d["y_m"][w], -d["z_m"][w]
    pitch, yaw, phase = d["pitch_rad"][w], d["yaw_rad"][w], d["phase"][w]
    pad_size_m, corridor = _geometry(log_dir)
    pad = _pad(d)
    xs = [x] + ([np.array([pad[0] - pad_size_m / 2, pad[0] + pad_size_m / 2])] if pad else [])
    alts = [alt] + ([[-pad[2] + pad_size_m / 2]] if pad else [])
    if win.phases is None:                          # the whole flight: the floor and the whole corridor
        alts.append([0.0])
        if corridor:
            xs.append(np.array([corridor["x_min_m"], corridor["x_max_m"]]))
            alts.append([corridor["ceiling_m"]])
    x_lo, x_hi = _span(np.concatenate(xs), 0.3, 1.0)
    alt_lo, alt_hi = _span(np.concatenate(alts), 0.3, 1.0)
    ys = [y] + ([[pad[1] - pad_size_m / 2, pad[1] + pad_size_m / 2]] if pad else [])
    if corridor and win.phases is None:
        w_max = max(corridor["half_width_start_m"], corridor["half_width_end_m"])
        ys.append([-w_max, w_max])
    y_lo, y_hi = _span(np.concatenate(ys), 0.2, 1.0)
    x_span = x_hi - x_lo
    width_in = 9.0
    scale = (width_in - 2.6) / x_span                     # inches per metre on both axes
    h_side, h_top = (alt_hi - alt_lo) * scale, (y_hi - y_lo) * scale
    fig = _figure((width_in, min(12.0, max(4.5, h_side + h_top + 1.6))))
    ax_s, ax_t = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [max(h_side, 0.8), max(h_top, 0.8)]})
    # a phase keeps its colour whatever the window (flight order of first entry)
    # (C5 is the pad's brown and C7 the path's grey: a phase never takes either)
    colour = {n: PHASE_COLOURS[k % len(PHASE_COLOURS)] for k, n in enumerate(dict.fromkeys(sp.name for sp in spans))}
    ax_s.plot(x, alt, color="0.55", lw=0.7, zorder=1)
    ax_t.plot(x, y, color="0.55", lw=0.7, zorder=1)
    next_t = -math.inf
    drawn: set[str] = set()
    for i in range(len(t)):
        if t[i] < next_t:
            continue
        next_t = t[i] + SEGMENT_EVERY_S
        c = colour.get(str(phase[i]), "0.3")
        lab = None if phase[i] in drawn else str(phase[i])
        drawn.add(str(phase[i]))
        cp, sp_ = math.cos(pitch[i]), math.sin(pitch[i])
        ax_s.plot([x[i] - FUSELAGE_HALF_M * cp, x[i] + FUSELAGE_HALF_M * cp],
                  [alt[i] - FUSELAGE_HALF_M * sp_, alt[i] + FUSELAGE_HALF_M * sp_], color=c, lw=1.1, label=lab)
        cy, sy = math.cos(yaw[i]), math.sin(yaw[i])
        ax_t.plot([x[i] - FUSELAGE_HALF_M * cy, x[i] + FUSELAGE_HALF_M * cy],
                  [y[i] - FUSELAGE_HALF_M * sy, y[i] + FUSELAGE_HALF_M * sy], color=c, lw=1.1)
    if pad:
        px, py, pz, pa = pad
        h = pad_size_m / 2
        # the plate in the side view: along the upslope direction (cos a, sin a) in (x, altitude)
        ax_s.plot([px - h * math.cos(pa), px + h * math.cos(pa)], [-pz - h * math.sin(pa), -pz + h * math.sin(pa)],
                  color="tab:brown", lw=4, solid_capstyle="butt", label="pad (mocap)", zorder=3)
        from matplotlib.patches import Rectangle
        ax_t.add_patch(Rectangle((px - h * math.cos(pa), py - h), 2 * h * math.cos(pa), 2 * h, color="tab:brown",
                                 alpha=0.5, zorder=0))
    if corridor:
        c = corridor
        ax_t.plot([c["x_min_m"], c["x_max_m"], c["x_max_m"], c["x_min_m"], c["x_min_m"]],
                  [-c["half_width_start_m"], -c["half_width_end_m"], c["half_width_end_m"], c["half_width_start_m"],
                   -c["half_width_start_m"]], color="0.4", ls="--", lw=0.8, label="corridor")
        ax_s.plot([c["x_min_m"], c["x_min_m"], c["x_max_m"], c["x_max_m"]], [0.0, c["ceiling_m"], c["ceiling_m"], 0.0],
                  color="0.4", ls="--", lw=0.8, label="corridor")
    ax_s.axhline(0.0, color="k", lw=0.8)
    # x (north, or along the approach) to the right and up up: the viewer stands on the +y side
    side = "from the east (looking west)" if not meta.approach_heading_deg else "from the approach's right"
    ax_s.set(ylabel="altitude (up) [m]", title=f"side view, {side}", xlim=(x_lo, x_hi),
             ylim=(alt_lo, alt_hi))
    ax_t.set(xlabel=f"{meta.axes[0]} x [m]", ylabel=f"{meta.axes[1]} y [m]", title="top view, looking down",
             ylim=(y_hi, y_lo))
    for ax in (ax_s, ax_t):
        ax.set_aspect("equal", adjustable="box")
        ax.grid(alpha=0.3)
        ax.tick_params(labelbottom=True)
    ax_s.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, title="segments by phase",
                title_fontsize=7)
    ax_t.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7)
    fig.suptitle(f"Trajectory: {meta.title}\n{win.label}, log {meta.log_name}; attitude every {SEGMENT_EVERY_S} s",
                 fontsize=10)
    return fig


def _pad(d) -> tuple[float, float, float, float] | None:
    ok = np.isfinite(column(d, "pad_x_m"))
    if not ok.any():
        return None
    return tuple(float(np.median(d[k][ok])) for k in ("pad_x_m", "pad_y_m", "pad_z_m", "pad_pitch_rad"))


def _span(v: np.ndarray, pad_m: float, min_m: float) -> tuple[float, float]:
    v = v[np.isfinite(v)]
    lo, hi = (float(v.min()), float(v.max())) if len(v) else (0.0, 0.0)
    mid, half = 0.5 * (lo + hi), max(0.5 * (hi - lo) + pad_m, 0.5 * min_m)
    return mid - half, mid + half


def _track_figure(d, spans, win: Window, meta: FlightMeta, name: str, rows, ref_label: str):
    """Three NED axes against their references, one per row: ``rows`` of (column, reference
    column, label, sign: -1 draws NED z as up)."""
    fig = _figure((9, 7))
    axes = _time_axes(fig, 3, spans, win, name, meta)
    t = d["t_s"]
    for ax, (k, ref, label, sign) in zip(axes, rows):
        ax.plot(t, sign * d[k], color="tab:blue", lw=1.0, label="estimate")
        ax.plot(t, sign * column(d, ref), **REF_STYLE, label=ref_label)
        ax.set_ylabel(label)
    axes[0].legend(loc="upper left", fontsize=7)
    _fit_y(axes, t, win)
    return fig


def position_figure(d, spans, win: Window, meta: FlightMeta):
    a, b = meta.axes
    return _track_figure(d, spans, win, meta, "Position", (("x_m", "x_cmd_m", f"{a} x [m]", 1.0),
                                                           ("y_m", "y_cmd_m", f"{b} y [m]", 1.0),
                                                           ("z_m", "z_cmd_m", "altitude -z [m]", -1.0)), "reference")


def velocity_figure(d, spans, win: Window, meta: FlightMeta):
    a, b = meta.axes
    return _track_figure(d, spans, win, meta, "Velocity", (("vx_m_s", "vx_cmd_m_s", f"{a} v_x [m/s]", 1.0),
                                                           ("vy_m_s", "vy_cmd_m_s", f"{b} v_y [m/s]", 1.0),
                                                           ("vz_m_s", "vz_cmd_m_s", "climb -v_z [m/s]", -1.0)),
                         "reference (position law + feed-forward)")


def attitude_figure(d, spans, win: Window, meta: FlightMeta):
    fig = _figure((9, 8.5))
    axes = _time_axes(fig, 4, spans, win, "Attitude", meta)
    t = d["t_s"]
    for ax, (k, cmd, label, wrap) in zip(axes, (("roll_rad", "roll_cmd_rad", "roll [deg]", False),
                                                ("pitch_rad", "pitch_cmd_rad", "pitch [deg]", False),
                                                ("yaw_rad", "yaw_cmd_rad", "yaw [deg]", True))):
        f = _unwrap if wrap else (lambda a: a)
        ax.plot(t, np.degrees(f(d[k])), color="tab:blue", lw=1.0, label="estimate")
        ax.plot(t, np.degrees(f(d[cmd])), **REF_STYLE, label="attitude target")
        ax.set_ylabel(label)
    axes[0].legend(loc="upper left", fontsize=7)
    for k, c, lab in (("p_rad_s", "tab:blue", "p"), ("q_rad_s", "tab:orange", "q"), ("r_rad_s", "tab:green", "r")):
        axes[3].plot(t, np.degrees(d[k]), color=c, lw=0.9, label=lab)
    axes[3].set_ylabel("body rate FRD [deg/s]")
    axes[3].legend(loc="upper left", fontsize=7, ncol=3)
    _fit_y(axes, t, win)
    return fig


def collective_figure(d, spans, win: Window, meta: FlightMeta):
    fig = _figure((9, 6))
    axes = _time_axes(fig, 2, spans, win, "Collective", meta)
    t, coll = d["t_s"], d["collective"]
    ax = axes[0]
    ax.plot(t, coll, color="tab:purple", lw=1.0, label="collective command")
    for lim in (0.0, 1.0):
        ax.axhline(lim, color="tab:red", ls=":", lw=0.8)
    sat = column(d, "collective_saturated") == 1.0
    shown = sat & _in(t, win)
    ax.plot(t[sat], coll[sat], ls="none", marker="|", ms=6, color="tab:red",
            label=f"at a limit ({int(shown.sum())} ticks shown)")
    ax.set(ylabel="collective [0..1]", ylim=(-0.05, 1.05))
    ax.legend(loc="upper left", fontsize=7)
    for k, c, lab in (("i_u_m_s", "tab:blue", "i_u (forward)"), ("i_v_m_s", "tab:orange", "i_v (right)"),
                      ("i_vz_m_s", "tab:green", "i_vz (down)")):
        axes[1].plot(t, d[k], color=c, lw=0.9, label=lab)
    axes[1].set_ylabel("velocity-loop\nintegrators [m/s]")
    axes[1].legend(loc="upper left", fontsize=7, ncol=3)
    _fit_y(axes[1:], t, win)
    return fig


def margins_figure(d, spans, win: Window, meta: FlightMeta):
    fig = _figure((9, 6))
    axes = _time_axes(fig, 2, spans, win, "Corridor margin and pad distance", meta)
    t = d["t_s"]
    m = column(d, "corridor_margin_m")
    ax = axes[0]
    ax.plot(t, m, color="tab:blue", lw=1.0, label="margin to the nearest wall, end or ceiling")
    ax.axhline(0.0, color="tab:red", lw=0.8)
    ax.fill_between(t, m, 0.0, where=np.nan_to_num(m, nan=1.0) < 0.0, interpolate=True, color="tab:red", alpha=0.3,
                    label="outside")
    w = _in(t, win) & np.isfinite(m)
    if w.any():
        i = int(np.flatnonzero(w)[np.argmin(m[w])])
        ax.plot(t[i], m[i], "v", color="tab:red")
        ax.annotate(f"min {m[i]:.2f} m ({d['phase'][i]})", (t[i], m[i]), textcoords="offset points", xytext=(0, 8),
                    ha="center", fontsize=7)
    ax.set_ylabel("corridor margin [m]")
    ax.legend(loc="upper left", fontsize=7)
    pd = column(d, "pad_distance_m")
    axes[1].plot(t, pd, color="tab:brown", lw=1.0, label="CG to the measured pad's touchdown point")
    axes[1].set_ylabel("pad distance [m]")
    axes[1].legend(loc="upper right", fontsize=7)
    _fit_y(axes, t, win, include=(0.0,))           # the wall (margin 0) and the pad (distance 0) in view
    return fig


def _fit_y(axes, t: np.ndarray, win: Window, include: Sequence[float] = ()) -> None:
    """Y limits from what is inside the window (autoscale would count the hidden samples),
    and the values in ``include``."""
    w = _in(t, win)
    for ax in axes:
        vals = [ln.get_ydata()[w] for ln in ax.get_lines() if len(ln.get_ydata()) == len(t)]
        v = np.concatenate(vals + [np.asarray(include, dtype=float)]) if vals else np.zeros(0)
        v = v[np.isfinite(v)]
        if len(v):
            lo, hi = float(v.min()), float(v.max())
            pad = max(0.08 * (hi - lo), 0.02 * max(abs(lo), abs(hi)), 1e-3)
            ax.set_ylim(lo - pad, hi + pad)


# ------------------------------------------------------------------ the command
def figures(log_dir: str | Path, phases: Sequence[str] | None = None) -> tuple[Window, dict]:
    """The flight's window and its figures by name (``FIGURES``), unsaved."""
    log_dir = Path(log_dir)
    d = load_ticks(log_dir)
    meta = load_meta(log_dir)
    spans = phase_spans(d)
    win = select_window(spans, phases)
    figs = {"trajectory": trajectory_figure(d, spans, win, meta, log_dir),
            "position": position_figure(d, spans, win, meta),
            "velocity": velocity_figure(d, spans, win, meta),
            "attitude": attitude_figure(d, spans, win, meta),
            "collective": collective_figure(d, spans, win, meta),
            "margins": margins_figure(d, spans, win, meta)}
    return win, figs


def plot(log_dir: str | Path, out_dir: str | Path | None = None, phases: Sequence[str] | None = None) -> list[Path]:
    """Write the figures (``NAME.png``, or ``NAME_phase-phase.png`` for a phase window) into
    ``out_dir`` (default: the log directory); their paths."""
    win, figs = figures(log_dir, phases)
    out = Path(out_dir or log_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    for name in FIGURES:
        p = out / f"{name}{win.suffix}.png"
        figs[name].savefig(p, dpi=DPI)
        files.append(p)
    return files

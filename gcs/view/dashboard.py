"""Live terminal telemetry dashboard: a pure function from a Snapshot to a rich renderable.

The runner builds a `Snapshot` of plain values once per screen refresh. `render` lays it
out for a full-screen `rich.live.Live`; `render_text` renders it into a capture console
(for golden tests and logs); `plain_line` is the one-line progress output used when
stdout is not a terminal. Nothing here reads a clock, keeps state or does I/O, and this
is the only gcs module that imports rich. Inside the snapshot everything is SI and
radians in NED (world) / FRD (body) frames; degrees and milliseconds exist only on screen.
"""
from __future__ import annotations

import io
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from rich import box
from rich.cells import cell_len
from rich.console import Console, ConsoleOptions, Group, RenderableType, RenderResult
from rich.layout import Layout
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

Vec3 = tuple[float, float, float]

BLOCKS = "▁▂▃▄▅▆▇█"
HEARTBEAT_STALE_S = 3.0     # ArduPilot's GCS failsafe waits longer; we want to see it first
MOCAP_STALE_S = 0.1         # ~10 missed frames at 100 Hz
MARGIN_OK_M = 0.5           # corridor margin above this: green
MARGIN_WARN_M = 0.2         # between WARN and OK: yellow; below: red
DASH = "—"
NO_ABORT = ("", "none")


@dataclass(frozen=True, slots=True)
class Snapshot:
    """Everything the operator sees, as plain values (no arrays, no project objects).

    Positions/velocities are NED metres and m/s, attitudes radians (roll, pitch, yaw),
    body rates FRD rad/s, times seconds. None means "not known yet" (e.g. before the
    first mocap sample) and is shown as a dash. Trends are recent samples, oldest first.
    """

    mission: str
    t_s: float
    phase: str
    phase_t_s: float
    phases: tuple[tuple[str, float], ...]
    armed: bool
    mode: str
    spool_pct: float
    landed_state: str
    pos_ned_m: Vec3 | None
    vel_ned_m_s: Vec3 | None
    euler_rad: Vec3 | None
    omega_frd_rad_s: Vec3 | None
    cmd_euler_rad: Vec3 | None
    collective: float | None
    collective_saturated: bool
    tilt_saturated: bool
    integrators_m_s: Vec3
    pos_cmd_ned_m: Vec3 | None
    vel_cmd_ned_m_s: Vec3 | None
    pad_pos_ned_m: Vec3 | None
    pad_pitch_rad: float | None
    pad_distance_m: float | None
    pad_alignment_rad: float | None
    corridor_margin_m: float | None
    link_rx_hz: float
    link_tx_hz: float
    link_rtt_s: float | None
    link_lost: int
    heartbeat_age_s: float | None
    mocap_rate_hz: float
    mocap_age_s: float | None
    mocap_dropouts: int
    mocap_rejected: int
    statustext: tuple[str, ...]
    events: tuple[str, ...]
    trend_alt_m: tuple[float, ...]
    trend_speed_m_s: tuple[float, ...]
    trend_pitch_rad: tuple[float, ...]
    abort_reason: str
    outcome: str | None
    keys_hint: str = "a: abort now   q: abort, then quit once safe"


# ------------------------------------------------------------------ pure helpers
def sparkline(values: Iterable[float], width: int) -> str:
    """Block-character sparkline of `values` (oldest first), exactly `width` cells.

    More samples than cells: each cell is the mean of its bucket, so the whole window
    stays visible. Fewer: right-aligned (newest at the right edge), padded with spaces.
    Non-finite samples are gaps (spaces); a constant series sits at mid height.
    """
    if width <= 0:
        return ""
    vals = [math.nan if v is None else float(v) for v in values]
    n = len(vals)
    if n > width:
        cells = [_mean([v for v in vals[i * n // width:(i + 1) * n // width] if math.isfinite(v)])
                 for i in range(width)]
    else:
        cells = [math.nan] * (width - n) + vals
    finite = [v for v in cells if math.isfinite(v)]
    if not finite:
        return " " * width
    lo, hi = min(finite), max(finite)
    span = hi / 2 - lo / 2          # halved so that hi - lo cannot overflow to inf

    def block(v: float) -> str:
        if not math.isfinite(v):
            return " "
        return BLOCKS[3] if span <= 0 else BLOCKS[min(7, max(0, round((v / 2 - lo / 2) / span * 7)))]
    return "".join(map(block, cells))


def _mean(xs: list[float]) -> float:
    if not xs:
        return math.nan
    m = sum(x / len(xs) for x in xs)
    return m if math.isfinite(m) else xs[-1]


def _num(x: float | None, fmt: str = "+.2f") -> str:
    """Format a number for a fixed-width cell; huge values switch to 3 significant digits."""
    if x is None:
        return DASH
    if math.isfinite(x) and abs(x) >= 1e5:
        fmt = fmt.rsplit(".", 1)[0] + ".3g"
    return format(x, fmt)


def _deg(x: float | None) -> float | None:
    return None if x is None else math.degrees(x)


def _vec(v: Vec3 | None, fmt: str = "+6.2f", k: float = 1.0) -> Text:
    if v is None:
        return Text(DASH, "dim")
    return Text(" ".join(_num(c * k, fmt) for c in v))


def _one_line(text: str) -> str:
    return " ".join(str(text).splitlines())


def margin_style(margin_m: float | None) -> str:
    """Corridor margin colour: green > 0.5 m, yellow 0.2-0.5 m, red below (and NaN)."""
    if margin_m is None:
        return "dim"
    return "green" if margin_m > MARGIN_OK_M else "yellow" if margin_m >= MARGIN_WARN_M else "bold red"


def _stale(age_s: float | None, limit_s: float) -> bool:
    return not (age_s is not None and age_s <= limit_s)     # None/NaN count as stale


def _phase_style(phase: str) -> str:
    if phase in ("ABORT", "FAILSAFE_LAND"):
        return "bold white on red"
    return {"FLARE": "bold magenta", "BONDED": "bold green", "DONE": "bold green"}.get(phase, "bold cyan")


@dataclass(frozen=True)
class _Sized:
    """Builds its content at render time, when the panel's width and height are known."""

    build: Callable[[int, int | None], RenderableType]

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        yield self.build(options.max_width, options.height)


# ------------------------------------------------------------------ panels
def _timeline(phases: tuple[tuple[str, float], ...], width: int) -> Text:
    """Phases so far as one line; drops the oldest entries when it does not fit."""
    parts = [f"{_one_line(name)} {_num(t, '.1f')}" for name, t in phases]
    if not parts:
        return Text("no phases yet", "dim")
    for k in range(len(parts)):
        head = ("… " if k else "") + "".join(p + " › " for p in parts[k:-1])
        if cell_len(head + parts[-1]) <= width:
            break
    return Text.assemble((head, "dim"), (parts[-1], "bold"), no_wrap=True, overflow="ellipsis")


def _header(s: Snapshot) -> Panel:
    top = Table.grid(expand=True)
    top.add_column(no_wrap=True)
    top.add_column(justify="right", no_wrap=True)
    phase = Text.assemble((_one_line(s.phase), _phase_style(s.phase)), f"  {_num(s.phase_t_s, '.1f')} s in phase")
    if s.abort_reason not in NO_ABORT:
        nominal = s.abort_reason == "landing_sequence"      # the abort that always follows the flare
        phase.append(f"   abort: {_one_line(s.abort_reason)}", "yellow" if nominal else "bold red")
    top.add_row(phase, Text(f"t {_num(s.t_s, '.2f')} s", "bold"))
    status = Text.assemble(
        ("ARMED", "bold red") if s.armed else ("disarmed", "green"),
        "   mode ", (_one_line(s.mode), "bold"),
        f"   spool {_num(s.spool_pct, '.0f')} %",
        "   landed ", (_one_line(s.landed_state), "bold"), no_wrap=True, overflow="ellipsis")
    return Panel(Group(top, status, _Sized(lambda w, h: _timeline(s.phases, w))),
                 title=Text(f"mission {_one_line(s.mission)}", "bold"), title_align="left")


def _state(s: Snapshot) -> Panel:
    t = Table(box=box.SIMPLE_HEAD, show_edge=False, expand=True, pad_edge=False)
    t.add_column("", no_wrap=True)
    t.add_column("state", justify="right", no_wrap=True)
    t.add_column("command", justify="right", no_wrap=True)
    d = math.degrees(1.0)
    t.add_row("pos NED m", _vec(s.pos_ned_m), _vec(s.pos_cmd_ned_m))
    t.add_row("vel NED m/s", _vec(s.vel_ned_m_s), _vec(s.vel_cmd_ned_m_s))
    t.add_row("att rpy deg", _vec(s.euler_rad, "+6.1f", d), _vec(s.cmd_euler_rad, "+6.1f", d))
    t.add_row("rate pqr deg/s", _vec(s.omega_frd_rad_s, "+6.1f", d), Text("onboard loop", "dim"))
    return Panel(t, title="state vs command", title_align="left")


def _flag(name: str, on: bool) -> Text:
    return Text(f" {name} SAT ", "bold white on red") if on else Text(f"{name.lower()} ok", "dim")


def _control(s: Snapshot) -> Panel:
    g = Table.grid(padding=(0, 1))
    g.add_column(style="bold", no_wrap=True, min_width=16)
    for _ in range(4):
        g.add_column(no_wrap=True, overflow="ellipsis")
    r, p, y = (None, None, None) if s.cmd_euler_rad is None else (_deg(a) for a in s.cmd_euler_rad)
    g.add_row("att target deg", Text(f"roll {_num(r, '+.1f')}"), Text(f"pitch {_num(p, '+.1f')}"),
              Text(f"yaw {_num(y, '+.1f')}"), _flag("TILT", s.tilt_saturated))
    g.add_row("collective", Text(_num(s.collective, ".3f")), "", "", _flag("COLL", s.collective_saturated))
    iu, iv, ivz = s.integrators_m_s
    g.add_row("integrators m/s", Text(f"i_u {_num(iu)}"), Text(f"i_v {_num(iv)}"), Text(f"i_vz {_num(ivz)}"), "")
    return Panel(g, title="attitude target & collective", title_align="left")


def _trends(s: Snapshot) -> Panel:
    d = math.degrees(1.0)
    rows = (("alt m", s.trend_alt_m, 1.0, "+.2f"), ("vx m/s", s.trend_speed_m_s, 1.0, "+.2f"),
            ("pitch deg", s.trend_pitch_rad, d, "+.1f"))

    def build(width: int, _height: int | None) -> Table:
        n = max(1, width - 41)
        g = Table.grid(padding=(0, 1))
        for w, justify in ((10, "left"), (n, "left"), (9, "right"), (19, "right")):
            g.add_column(width=w, justify=justify, no_wrap=True, overflow="ellipsis")
        for label, vals, k, fmt in rows:
            v = [x * k for x in vals]
            fin = [x for x in v if math.isfinite(x)]
            rng = f"{_num(min(fin), fmt)} … {_num(max(fin), fmt)}" if fin else ""
            g.add_row(Text(label, "bold"), Text(sparkline(v, n), "cyan"),
                      Text(_num(v[-1], fmt) if v else DASH), Text(rng, "dim"))
        return g

    return Panel(_Sized(build), title="trends (now, min … max)", title_align="left")


def margin_text(margin_m: float | None) -> Text:
    """The corridor margin cell: value in metres, coloured, and VIOLATED when negative."""
    text = Text(f"{_num(margin_m)} m", margin_style(margin_m))
    if margin_m is not None and margin_m < 0:
        text.append("  VIOLATED", "bold white on red")
    return text


def _pad(s: Snapshot) -> Panel:
    g = Table.grid(padding=(0, 2))
    g.add_column(style="bold", no_wrap=True)
    g.add_column(no_wrap=True)
    g.add_row("pad pos NED m", _vec(s.pad_pos_ned_m))
    g.add_row("pad pitch", Text(f"{_num(_deg(s.pad_pitch_rad), '.1f')} deg"))
    g.add_row("distance", Text(f"{_num(s.pad_distance_m, '.2f')} m"))
    g.add_row("alignment", Text(f"{_num(_deg(s.pad_alignment_rad), '.1f')} deg"))
    g.add_row("corridor margin", margin_text(s.corridor_margin_m))
    return Panel(g, title="pad & corridor", title_align="left")


def _health(s: Snapshot) -> Panel:
    hb_stale = _stale(s.heartbeat_age_s, HEARTBEAT_STALE_S)
    mc_stale = _stale(s.mocap_age_s, MOCAP_STALE_S)
    g = Table.grid(padding=(0, 1))
    g.add_column(no_wrap=True)
    g.add_column(width=5, no_wrap=True)
    g.add_column(no_wrap=True, overflow="ellipsis")
    ok = lambda stale: Text("STALE", "bold white on red") if stale else Text("ok", "green")  # noqa: E731
    warn = lambda n: (str(n), "yellow" if n else "")  # noqa: E731
    rtt = None if s.link_rtt_s is None else s.link_rtt_s * 1e3
    mage = None if s.mocap_age_s is None else s.mocap_age_s * 1e3
    rates = f"rx {_num(s.link_rx_hz, '.1f')} Hz  tx {_num(s.link_tx_hz, '.1f')} Hz"
    g.add_row(Text("link", "bold"), ok(hb_stale), Text(f"{rates}  rtt {_num(rtt, '.1f')} ms"))
    g.add_row("", "", Text.assemble("lost ", warn(s.link_lost), "  heartbeat ",
                                    (f"{_num(s.heartbeat_age_s, '.2f')} s", "bold red" if hb_stale else "")))
    g.add_row(Text("mocap", "bold"), ok(mc_stale),
              Text.assemble(f"rate {_num(s.mocap_rate_hz, '.1f')} Hz  age ",
                            (f"{_num(mage, '.1f')} ms", "bold red" if mc_stale else "")))
    g.add_row("", "", Text.assemble("dropouts ", warn(s.mocap_dropouts), "  rejected ", warn(s.mocap_rejected)))
    return Panel(g, title="link & mocap health", title_align="left")


def _tail(title: str, lines: tuple[str, ...]) -> Panel:
    """Newest-last lines; shows as many of the newest as the panel has room for."""
    def build(_width: int, height: int | None) -> RenderableType:
        k = len(lines) if height is None else max(0, height)
        shown = lines[len(lines) - min(k, len(lines)):]
        if not shown:
            return Text("none yet", "dim")
        return Group(*(Text(_one_line(line), no_wrap=True, overflow="ellipsis") for line in shown))
    return Panel(_Sized(build), title=title, title_align="left")


def _footer(s: Snapshot) -> Panel:
    g = Table.grid(expand=True)
    g.add_column(no_wrap=True, overflow="ellipsis")
    g.add_column(justify="right", no_wrap=True, overflow="ellipsis")
    outcome = Text(f" outcome: {_one_line(s.outcome)} ", "bold reverse") if s.outcome is not None else Text("")
    g.add_row(Text(_one_line(s.keys_hint), "dim"), outcome)
    return Panel(g, box=box.ROUNDED)


# ------------------------------------------------------------------ public renderers
def render(s: Snapshot) -> RenderableType:
    """The full-screen dashboard for one snapshot (a Layout that fills the console)."""
    root = Layout(name="root")
    root.split_column(
        Layout(_header(s), name="header", size=5),
        Layout(name="top", size=13),
        Layout(_trends(s), name="trends", size=5),
        Layout(name="messages", minimum_size=3),
        Layout(_footer(s), name="footer", size=3),
    )
    root["top"].split_row(Layout(name="left", ratio=11), Layout(name="right", ratio=9))
    root["left"].split_column(Layout(_state(s), size=8), Layout(_control(s)))
    root["right"].split_column(Layout(_pad(s), size=7), Layout(_health(s)))
    root["messages"].split_row(Layout(_tail("vehicle STATUSTEXT", s.statustext)),
                               Layout(_tail("sequencer events", s.events)))
    return root


def render_text(s: Snapshot, width: int = 120, height: int = 40) -> str:
    """Render into a capture console and return the plain text (deterministic)."""
    console = Console(file=io.StringIO(), width=width, height=height, record=True,
                      color_system=None, force_terminal=False, legacy_windows=False)
    console.print(render(s))
    return console.export_text()


def plain_line(s: Snapshot) -> str:
    """One progress line for non-terminal output (logs, CI)."""
    parts = [f"[{_num(s.t_s, '8.2f')}] {_one_line(s.phase):<10} +{_num(s.phase_t_s, '.1f')}s"]
    if s.pos_ned_m is None:
        parts.append("no pose")
    else:
        n, e, d = s.pos_ned_m
        parts.append(f"pos N {_num(n, '+6.2f')} E {_num(e, '+6.2f')} alt {_num(-d, '5.2f')} m")
    if s.euler_rad is not None:
        parts.append("att " + " ".join(_num(_deg(a), "+6.1f") for a in s.euler_rad) + " deg")
    if s.collective is not None:
        parts.append(f"coll {_num(s.collective, '.2f')}" + (" SAT" if s.collective_saturated else ""))
    if s.corridor_margin_m is not None:
        parts.append(f"margin {_num(s.corridor_margin_m)} m" + (" VIOLATED" if s.corridor_margin_m < 0 else ""))
    if s.pad_distance_m is not None:
        parts.append(f"pad {_num(s.pad_distance_m, '.2f')} m")
    if _stale(s.mocap_age_s, MOCAP_STALE_S):
        parts.append("MOCAP STALE")
    if _stale(s.heartbeat_age_s, HEARTBEAT_STALE_S):
        parts.append("LINK STALE")
    if s.abort_reason not in NO_ABORT:
        parts.append(f"abort {_one_line(s.abort_reason)}")
    if s.outcome is not None:
        parts.append(f"outcome {_one_line(s.outcome)}")
    return "  ".join(parts)

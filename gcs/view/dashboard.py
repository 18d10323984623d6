"""Live terminal telemetry dashboard: a pure function from a Snapshot to a rich renderable.

The runner builds a `Snapshot` of plain values once per screen refresh. `render` lays it
out for a full-screen `rich.live.Live`; `render_text` renders it into a capture console
(for golden tests and logs); `plain_line` is the one-line progress output used when
stdout is not a terminal. The layout follows the terminal's size at render time: a compact one
from 80x24 (the default terminal) that always shows the phase, time, armed state and mode, the
key help, link and mocap health, the last event and the abort reason; the standard one from
120x34, with the trends and the message panels; a large one from 180x48 that adds every phase
with its duration and trends of the collective and the corridor margin. Nothing here reads a
clock, keeps state or does I/O. Inside the snapshot everything is SI and
radians in NED (world) / FRD (body) frames; degrees and milliseconds exist only on screen.
"""
from __future__ import annotations

import io
import math
import textwrap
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
STANDARD_MIN = (120, 34)    # columns, rows: below either, the compact layout
LARGE_MIN = (180, 48)       # both at least: the large layout
# A trend's vertical span is at least this (its own units), so noise on a flat signal stays flat:
# a few mocap millimetres on a steady hover must not fill the sparkline.
TREND_MIN_SPAN = {"alt": 0.5, "speed": 0.5, "pitch": math.radians(10.0), "collective": 0.2, "margin": 0.5}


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
    runup_pct: float | None     # the autopilot's rotor run-up, estimated from its H_RSC_* times (no message says it)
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
    link_bad_packets: int       # datagrams that were not MAVLink (or failed their signature)
    heartbeat_age_s: float | None
    mocap_rate_hz: float
    mocap_age_s: float | None
    mocap_bad_packets: int      # mocap datagrams that could not be decoded
    mocap_rejected: int         # decoded poses the estimator refused (NaN, non-unit quaternion, jump)
    statustext: tuple[str, ...]
    events: tuple[str, ...]
    trend_alt_m: tuple[float, ...]
    trend_speed_m_s: tuple[float, ...]
    trend_pitch_rad: tuple[float, ...]
    abort_reason: str
    outcome: str | None
    keys_hint: str = "a: abort now   q: abort, then quit once safe"
    mocap_gaps: int = 0         # times the helicopter's poses stopped for longer than 0.1 s (the runner counts)
    trend_collective: tuple[float, ...] = ()
    trend_margin_m: tuple[float, ...] = ()
    rpm: float | None = None    # the rotor speed, when an RPM sensor streams one
    # the frame of the positions, velocities and yaw: the approach frame's heading from north
    # (gcs.estimation.approach_frame); 0 is the lab's NED
    approach_heading_deg: float = 0.0


# ------------------------------------------------------------------ pure helpers
def sparkline(values: Iterable[float], width: int, min_span: float = 0.0) -> str:
    """Block-character sparkline of `values` (oldest first), exactly `width` cells.

    More samples than cells: each cell is the mean of its bucket, so the whole window
    stays visible. Fewer: right-aligned (newest at the right edge), padded with spaces.
    Non-finite samples are gaps (spaces); a constant series sits at mid height. The vertical
    scale spans at least `min_span` (centred on the samples' range), so small noise stays small.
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
    if hi / 2 - lo / 2 < min_span / 2:
        mid = lo / 2 + hi / 2
        lo, hi = mid - min_span / 2, mid + min_span / 2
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
    out = format(x, fmt)
    if out.lstrip().startswith("-") and not any(c in "123456789" for c in out):    # a negative zero: "-0.00"
        out = out.replace("-", "+" if "+" in fmt else " " if fmt[:1].isdigit() else "", 1)
    return out


def _deg(x: float | None) -> float | None:
    return None if x is None else math.degrees(x)


def _vec(v: Vec3 | None, fmt: str = "+6.2f", k: float = 1.0) -> Text:
    """A vector's components; a NaN component (an axis with no command, e.g. the approach's
    along-track position, flown on speed) is a dash in its column."""
    if v is None:
        return Text(DASH, "dim")
    width = len(format(0.0, fmt))
    return Text(" ".join(DASH.rjust(width) if isinstance(c, float) and math.isnan(c) else _num(c * k, fmt)
                         for c in v))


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


def _abort_text(reason: str) -> Text:
    """The abort reason, always shown: dim when none, yellow for the abort that follows every
    flare (the paper's landing sequence), red for any other."""
    if reason in NO_ABORT:
        return Text("abort: none", "dim")
    return Text(f"abort: {_one_line(reason)}", "yellow" if reason == "landing_sequence" else "bold red")


def _header(s: Snapshot) -> Panel:
    top = Table.grid(expand=True)
    top.add_column(no_wrap=True, overflow="ellipsis")
    top.add_column(justify="right", no_wrap=True)
    phase = Text.assemble((_one_line(s.phase), _phase_style(s.phase)), f"  {_num(s.phase_t_s, '.1f')} s in phase   ",
                          _abort_text(s.abort_reason), no_wrap=True, overflow="ellipsis")
    top.add_row(phase, Text(f"t {_num(s.t_s, '.2f')} s", "bold"))
    status = Text.assemble(
        ("ARMED", "bold red") if s.armed else ("disarmed", "green"),
        "   mode ", (_one_line(s.mode), "bold"),
        f"   run-up {_num(s.runup_pct, '.0f')} %" + ("" if s.rpm is None else f" ({_num(s.rpm, '.0f')} rpm)"),
        "   landed ", (_one_line(s.landed_state), "bold"), no_wrap=True, overflow="ellipsis")
    return Panel(Group(top, status, _Sized(lambda w, h: _timeline(s.phases, w))),
                 title=Text(f"mission {_one_line(s.mission)}", "bold"), title_align="left")


STATE_ROWS = ("pos NED m", "vel NED m/s", "att rpy deg", "rate pqr deg/s")
# a pad not facing south: the ground station's approach frame (x along the approach, y right, down)
APPROACH_ROWS = ("pos xyD m", "vel xyD m/s", "att rpy deg", "rate pqr deg/s")


def _axes(s: Snapshot) -> tuple[str, str]:
    """The horizontal axes' names: north and east, or along and across the approach."""
    return ("N", "E") if s.approach_heading_deg == 0.0 else ("x", "y")


def _state_rows(s: Snapshot) -> list[tuple[str, Text, Text]]:
    """(label, state, command) for position, velocity, attitude and body rate. The command of a
    position axis the guidance does not hold (e.g. the approach's along-track axis, flown on
    speed) is a dash; body rates are the onboard loop's, never commanded from here."""
    d = math.degrees(1.0)
    rows = STATE_ROWS if s.approach_heading_deg == 0.0 else APPROACH_ROWS
    return [(rows[0], _vec(s.pos_ned_m), _vec(s.pos_cmd_ned_m)),
            (rows[1], _vec(s.vel_ned_m_s), _vec(s.vel_cmd_ned_m_s)),
            (rows[2], _vec(s.euler_rad, "+6.1f", d), _vec(s.cmd_euler_rad, "+6.1f", d)),
            (rows[3], _vec(s.omega_frd_rad_s, "+6.1f", d), Text("onboard loop", "dim"))]


def _state(s: Snapshot) -> Panel:
    t = Table(box=box.SIMPLE_HEAD, show_edge=False, expand=True, pad_edge=False)
    t.add_column("", no_wrap=True)
    t.add_column("state", justify="right", no_wrap=True)
    t.add_column("command", justify="right", no_wrap=True)
    for row in _state_rows(s):
        t.add_row(*row)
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


def _trend_rows(s: Snapshot, extended: bool) -> list[tuple[str, tuple[float, ...], float, str, float]]:
    """(label, samples, scale to display units, format, minimum span in display units)."""
    d = math.degrees(1.0)
    rows = [("alt m", s.trend_alt_m, 1.0, "+.2f", TREND_MIN_SPAN["alt"]),
            ("vx m/s", s.trend_speed_m_s, 1.0, "+.2f", TREND_MIN_SPAN["speed"]),
            ("pitch deg", s.trend_pitch_rad, d, "+.1f", TREND_MIN_SPAN["pitch"] * d)]
    if extended:
        rows += [("collective", s.trend_collective, 1.0, ".3f", TREND_MIN_SPAN["collective"]),
                 ("margin m", s.trend_margin_m, 1.0, "+.2f", TREND_MIN_SPAN["margin"])]
    return rows


def _trends(s: Snapshot, extended: bool = False) -> Panel:
    rows = _trend_rows(s, extended)

    def build(width: int, _height: int | None) -> Table:
        n = max(1, width - 42)
        g = Table.grid(padding=(0, 1))
        for w, justify in ((11, "left"), (n, "left"), (8, "right"), (19, "right")):
            g.add_column(width=w, justify=justify, no_wrap=True, overflow="ellipsis")
        for label, vals, k, fmt, min_span in rows:
            v = [x * k for x in vals]
            fin = [x for x in v if math.isfinite(x)]
            rng = f"{_num(min(fin), fmt)} … {_num(max(fin), fmt)}" if fin else ""
            g.add_row(Text(label, "bold"), Text(sparkline(v, n, min_span), "cyan"),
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
    g.add_row("pad pos NED m" if s.approach_heading_deg == 0.0 else "pad pos xyD m", _vec(s.pad_pos_ned_m))
    g.add_row("pad pitch", Text(f"{_num(_deg(s.pad_pitch_rad), '.1f')} deg"))
    g.add_row("distance", Text(f"{_num(s.pad_distance_m, '.2f')} m"))
    g.add_row("alignment", Text(f"{_num(_deg(s.pad_alignment_rad), '.1f')} deg"))
    g.add_row("corridor margin", margin_text(s.corridor_margin_m))
    return Panel(g, title="pad & corridor", title_align="left")


def _ok(stale: bool) -> Text:
    return Text("STALE", "bold white on red") if stale else Text("ok", "green")


def _count(n: int) -> tuple[str, str]:
    return str(n), "yellow" if n else ""


def _health_lines(s: Snapshot) -> tuple[Text, Text, Text, Text]:
    """Link: rates, round trip, heartbeat age, bad packets; mocap: rate, age, gaps, rejected
    poses, bad packets. (first and second line of each)."""
    hb_stale = _stale(s.heartbeat_age_s, HEARTBEAT_STALE_S)
    mc_stale = _stale(s.mocap_age_s, MOCAP_STALE_S)
    rtt = None if s.link_rtt_s is None else s.link_rtt_s * 1e3
    mage = None if s.mocap_age_s is None else s.mocap_age_s * 1e3
    link1 = Text(f"rx {_num(s.link_rx_hz, '.1f')} Hz  tx {_num(s.link_tx_hz, '.1f')} Hz  rtt {_num(rtt, '.1f')} ms")
    link2 = Text.assemble("heartbeat ", (f"{_num(s.heartbeat_age_s, '.2f')} s", "bold red" if hb_stale else ""),
                          "  bad packets ", _count(s.link_bad_packets))
    mocap1 = Text.assemble(f"rate {_num(s.mocap_rate_hz, '.1f')} Hz  age ",
                           (f"{_num(mage, '.1f')} ms", "bold red" if mc_stale else ""))
    mocap2 = Text.assemble("gaps ", _count(s.mocap_gaps), "  rejected ", _count(s.mocap_rejected),
                           "  bad packets ", _count(s.mocap_bad_packets))
    return link1, link2, mocap1, mocap2


def _health(s: Snapshot) -> Panel:
    g = Table.grid(padding=(0, 1))
    g.add_column(no_wrap=True)
    g.add_column(width=5, no_wrap=True)
    g.add_column(no_wrap=True, overflow="ellipsis")
    link1, link2, mocap1, mocap2 = _health_lines(s)
    g.add_row(Text("link", "bold"), _ok(_stale(s.heartbeat_age_s, HEARTBEAT_STALE_S)), link1)
    g.add_row("", "", link2)
    g.add_row(Text("mocap", "bold"), _ok(_stale(s.mocap_age_s, MOCAP_STALE_S)), mocap1)
    g.add_row("", "", mocap2)
    return Panel(g, title="link & mocap health", title_align="left")


def _wrapped_tail(lines: Iterable[str], width: int, rows: int) -> list[str]:
    """The newest whole lines that fit in ``rows`` rows of ``width`` cells, oldest first, each
    wrapped at words (continuations indented), so that a long event is read to its end (the
    cause of an abort is often its last words). The newest line alone is cut to ``rows``."""
    out: list[str] = []
    for line in reversed(list(lines)):
        text = _one_line(line)
        indent = " " * min(len(text) - len(text.lstrip()) + 4, max(0, width // 2))
        parts = textwrap.wrap(text, max(8, width), subsequent_indent=indent, drop_whitespace=False,
                              break_on_hyphens=False) or [""]
        if out and len(out) + len(parts) > rows:
            break
        out = parts + out
    return out[:max(1, rows)]


def _tail(title: str, lines: tuple[str, ...]) -> Panel:
    """Newest-last lines; shows as many of the newest as the panel has room for."""
    def build(width: int, height: int | None) -> RenderableType:
        shown = _wrapped_tail(lines, width, len(lines) * 4 if height is None else max(1, height))
        if not lines:
            return Text("none yet", "dim")
        return Group(*(Text(line, no_wrap=True, overflow="ellipsis") for line in shown))
    return Panel(_Sized(build), title=title, title_align="left")


def _outcome(s: Snapshot) -> Text:
    return Text(f" outcome: {_one_line(s.outcome)} ", "bold reverse") if s.outcome is not None else Text("")


def _footer_lines(s: Snapshot) -> RenderableType:
    """The key help, and the outcome once there is one: on the same line when both fit, else the
    outcome on a line of its own above the keys."""
    keys = Text(_one_line(s.keys_hint), "bold", no_wrap=True, overflow="ellipsis")

    def build(width: int, _height: int | None) -> RenderableType:
        outcome = _outcome(s)
        if outcome.cell_len and cell_len(keys.plain) + 2 + outcome.cell_len > width:
            return Group(Text.assemble(outcome, no_wrap=True, overflow="ellipsis"), keys)
        g = Table.grid(expand=True)
        g.add_column(no_wrap=True, overflow="ellipsis")
        g.add_column(justify="right", no_wrap=True, overflow="ellipsis")
        g.add_row(keys, outcome)
        return g
    return _Sized(build)


def _footer_rows(s: Snapshot, width: int) -> int:
    """How many lines ``_footer_lines`` takes at this content width."""
    return 2 if s.outcome is not None and cell_len(_one_line(s.keys_hint)) + 2 + _outcome(s).cell_len > width else 1


def _footer(s: Snapshot) -> Panel:
    return Panel(_footer_lines(s), box=box.ROUNDED)


def _phase_list(s: Snapshot) -> Panel:
    """Large layout: every phase entered, its start and how long it lasted (the current one so far)."""
    def build(_width: int, height: int | None) -> RenderableType:
        g = Table.grid(padding=(0, 1))
        g.add_column(no_wrap=True, overflow="ellipsis")
        g.add_column(justify="right", no_wrap=True)
        g.add_column(justify="right", no_wrap=True)
        rows = [(name, t, (s.phases[i + 1][1] if i + 1 < len(s.phases) else s.t_s) - t)
                for i, (name, t) in enumerate(s.phases)]
        k = len(rows) if height is None else max(1, height)
        if len(rows) > k:                 # the newest that fit, the first line says how many are hidden
            rows = rows[len(rows) - k + 1:]
            g.add_row(Text(f"… {len(s.phases) - len(rows)} earlier", "dim"), "", "")
        for i, (name, t, dur) in enumerate(rows):
            style = _phase_style(name) if i == len(rows) - 1 else ""
            g.add_row(Text(_one_line(name), style), Text(f"{_num(t, '.2f')} s", "dim"), Text(f"{_num(dur, '.2f')} s"))
        return g if s.phases else Text("no phases yet", "dim")
    return Panel(_Sized(build), title="phases (start, duration)", title_align="left")


# ------------------------------------------------------------------ compact layout (80x24 up)
def _compact_state(s: Snapshot) -> Panel:
    """Position, velocity and attitude against their commands, one column per component so the
    digits line up (a number is never cut: a cut sign or digit reads as another number)."""
    d = math.degrees(1.0)
    g = Table.grid(padding=(0, 1))
    g.add_column(style="bold", no_wrap=True, min_width=11)
    for _ in range(3):
        g.add_column(justify="right", no_wrap=True, min_width=6)
    g.add_column(justify="center", no_wrap=True, width=1)
    for _ in range(3):
        g.add_column(justify="right", no_wrap=True, min_width=6)

    def cells(v: Vec3 | None, fmt: str, k: float) -> list[Text]:
        if v is None:
            return [Text(DASH, "dim")] * 3
        return [Text(DASH, "dim") if isinstance(c, float) and math.isnan(c) else Text(_num(c * k, fmt)) for c in v]
    for (label, _, _), (v, c, fmt, k) in zip(_state_rows(s), (
            (s.pos_ned_m, s.pos_cmd_ned_m, "+.2f", 1.0), (s.vel_ned_m_s, s.vel_cmd_ned_m_s, "+.2f", 1.0),
            (s.euler_rad, s.cmd_euler_rad, "+.1f", d))):
        g.add_row(label, *cells(v, fmt, k), Text("→", "dim"), *cells(c, fmt, k))
    return Panel(g, title="state → command", title_align="left")


def _compact_pad(s: Snapshot) -> Text:
    """Pad distance, alignment and the corridor margin (with VIOLATED) on one full-width line."""
    return Text.assemble((" pad ", "bold"), f"{_num(s.pad_distance_m, '.2f')} m", ("   align ", "bold"),
                         f"{_num(_deg(s.pad_alignment_rad), '.1f')} deg", ("   corridor margin ", "bold"),
                         margin_text(s.corridor_margin_m), no_wrap=True, overflow="ellipsis")


def _compact_control(s: Snapshot) -> Text:
    r, p, _y = (None, None, None) if s.cmd_euler_rad is None else (_deg(a) for a in s.cmd_euler_rad)
    return Text.assemble((" collective ", "bold"), _num(s.collective, ".3f"), " ", _flag("COLL", s.collective_saturated),
                         ("   target ", "bold"), f"roll {_num(r, '+.1f')} pitch {_num(p, '+.1f')} deg ",
                         _flag("TILT", s.tilt_saturated), no_wrap=True, overflow="ellipsis")


def _compact_health(s: Snapshot) -> Panel:
    hb_stale = _stale(s.heartbeat_age_s, HEARTBEAT_STALE_S)
    mc_stale = _stale(s.mocap_age_s, MOCAP_STALE_S)
    rtt = None if s.link_rtt_s is None else s.link_rtt_s * 1e3
    mage = None if s.mocap_age_s is None else s.mocap_age_s * 1e3
    g = Table.grid(padding=(0, 1))
    g.add_column(style="bold", no_wrap=True, width=5)
    g.add_column(width=5, no_wrap=True)
    g.add_column(no_wrap=True, overflow="ellipsis")
    g.add_row("link", _ok(hb_stale), Text.assemble(
        "heartbeat ", (f"{_num(s.heartbeat_age_s, '.2f')} s", "bold red" if hb_stale else ""),
        f"  rx {_num(s.link_rx_hz, '.0f')} tx {_num(s.link_tx_hz, '.0f')} Hz  rtt {_num(rtt, '.1f')} ms",
        "  bad packets ", _count(s.link_bad_packets)))
    g.add_row("mocap", _ok(mc_stale), Text.assemble(
        f"rate {_num(s.mocap_rate_hz, '.0f')} Hz  age ", (f"{_num(mage, '.0f')} ms", "bold red" if mc_stale else ""),
        "  gaps ", _count(s.mocap_gaps), "  rejected ", _count(s.mocap_rejected),
        "  bad packets ", _count(s.mocap_bad_packets)))
    return Panel(g, title="link & mocap health", title_align="left")


def _compact_messages(s: Snapshot) -> Panel:
    """The newest sequencer events that fit, and the vehicle's last STATUSTEXT on the last line."""
    def build(width: int, height: int | None) -> RenderableType:
        rows = max(1, (height or 2) - (1 if s.statustext else 0))
        lines = [Text(line, no_wrap=True, overflow="ellipsis") for line in _wrapped_tail(s.events, width, rows)] \
            or [Text("no events yet", "dim")]
        if s.statustext:
            lines.append(Text.assemble(("vehicle: ", "dim"), _one_line(s.statustext[-1]), no_wrap=True,
                                       overflow="ellipsis"))
        return Group(*lines)
    return Panel(_Sized(build), title="events (newest last)", title_align="left")


def _compact(s: Snapshot, width: int) -> Layout:
    root = Layout(name="root")
    root.split_column(
        Layout(_header(s), name="header", size=5),
        Layout(_compact_state(s), name="state", size=5),
        Layout(_compact_pad(s), name="pad", size=1),
        Layout(_compact_control(s), name="control", size=1),
        Layout(_compact_health(s), name="health", size=4),
        Layout(_compact_messages(s), name="messages", minimum_size=3),
        Layout(_footer_lines(s), name="footer", size=_footer_rows(s, width)),
    )
    return root


# ------------------------------------------------------------------ standard and large layouts
def _standard(s: Snapshot, width: int, large: bool = False) -> Layout:
    n_trends = len(_trend_rows(s, large))
    root = Layout(name="root")
    root.split_column(
        Layout(_header(s), name="header", size=5),
        Layout(name="top", size=13),
        Layout(name="trends", size=n_trends + 2),
        Layout(name="messages", minimum_size=3),
        Layout(_footer(s), name="footer", size=2 + _footer_rows(s, width - 4)),
    )
    root["top"].split_row(Layout(name="left", ratio=11), Layout(name="right", ratio=9))
    root["left"].split_column(Layout(_state(s), size=8), Layout(_control(s)))
    root["right"].split_column(Layout(_pad(s), size=7), Layout(_health(s)))
    root["trends"].update(_trends(s, extended=large))
    root["messages"].split_row(Layout(_tail("vehicle STATUSTEXT", s.statustext), ratio=2),
                               Layout(_tail("sequencer events", s.events), ratio=2),
                               *([Layout(_phase_list(s), ratio=1)] if large else []))
    return root


def layout_name(width: int, height: int) -> str:
    """Which layout a terminal of this size gets: compact, standard or large."""
    if width >= LARGE_MIN[0] and height >= LARGE_MIN[1]:
        return "large"
    if width >= STANDARD_MIN[0] and height >= STANDARD_MIN[1]:
        return "standard"
    return "compact"


@dataclass(frozen=True)
class _Adaptive:
    """Chooses the layout when rich renders it, from the size the terminal has then."""

    s: Snapshot

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        width = options.max_width
        name = layout_name(width, options.height or console.height)
        yield _compact(self.s, width) if name == "compact" else _standard(self.s, width, large=name == "large")


# ------------------------------------------------------------------ public renderers
def render(s: Snapshot) -> RenderableType:
    """The full-screen dashboard for one snapshot: a layout that fills the console, chosen by its
    size (``layout_name``)."""
    return _Adaptive(s)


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
        a, b = _axes(s)
        parts.append(f"pos {a} {_num(n, '+6.2f')} {b} {_num(e, '+6.2f')} alt {_num(-d, '5.2f')} m")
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

"""Dashboard: a pure function from a Snapshot to a renderable, checked by rendering into a
capture console (as rich's own tests/test_live.py does).

Golden renders live in tests/golden/dashboard_<name>.txt; run with UPDATE_GOLDEN=1 to
rewrite them after an intended layout change, then read the diff.
"""
from __future__ import annotations

import dataclasses
import io
import math
import os
import re
from pathlib import Path

import pytest
from hypothesis import given, settings, strategies as st
from rich.console import Console

from gcs.view.dashboard import (BLOCKS, TREND_MIN_SPAN, Snapshot, layout_name, plain_line, render,
                                render_text, sparkline)

GOLDEN = Path(__file__).resolve().parent / "golden"
D = math.radians


def snap(**changes) -> Snapshot:
    """A healthy hovering snapshot; override any field by keyword."""
    base = Snapshot(
        mission="slope60", t_s=24.5, phase="HOVER", phase_t_s=6.25,
        phases=(("PREFLIGHT", 0.0), ("ARM", 1.2), ("SPOOL_UP", 1.9), ("TAKEOFF", 9.4), ("HOVER", 18.25)),
        armed=True, mode="GUIDED", runup_pct=100.0, landed_state="IN_AIR",
        pos_ned_m=(0.03, -0.02, -1.51), vel_ned_m_s=(0.01, 0.0, -0.02),
        euler_rad=(D(0.4), D(-1.1), D(90.2)), omega_frd_rad_s=(D(0.5), D(-0.3), D(0.1)),
        cmd_euler_rad=(D(0.3), D(-1.0), D(90.0)), collective=0.612,
        collective_saturated=False, tilt_saturated=False, integrators_m_s=(0.012, -0.004, 0.081),
        pos_cmd_ned_m=(0.0, 0.0, -1.5), vel_cmd_ned_m_s=(0.0, 0.0, 0.0),
        pad_pos_ned_m=(3.0, 0.0, -0.9), pad_pitch_rad=D(60.0), pad_distance_m=3.07, pad_alignment_rad=D(58.9),
        corridor_margin_m=1.2,
        link_rx_hz=52.0, link_tx_hz=50.0, link_rtt_s=0.0042, link_bad_packets=0, heartbeat_age_s=0.31,
        mocap_rate_hz=100.0, mocap_age_s=0.006, mocap_bad_packets=0, mocap_rejected=0,
        statustext=("ArduPilot Heli SITL", "EKF3 IMU0 is using external nav data", "Arming motors"),
        events=("phase PREFLIGHT -> ARM", "phase ARM -> SPOOL_UP", "phase SPOOL_UP -> TAKEOFF",
                "phase TAKEOFF -> HOVER"),
        trend_alt_m=tuple(1.5 * min(1.0, i / 40) + 0.01 * math.sin(i) for i in range(120)),
        trend_speed_m_s=tuple(0.05 * math.sin(i / 7) for i in range(120)),
        trend_pitch_rad=tuple(D(-1.0 + 0.5 * math.sin(i / 5)) for i in range(120)),
        abort_reason="none", outcome=None, mocap_gaps=0,
        trend_collective=tuple(0.6 + 0.004 * math.sin(i / 3) for i in range(120)),
        trend_margin_m=tuple(1.2 + 0.01 * math.sin(i / 9) for i in range(120)),
    )
    return dataclasses.replace(base, **changes)


def _none_fields(s: Snapshot) -> dict:
    return {f.name: None for f in dataclasses.fields(Snapshot) if "None" in str(f.type)}


SNAPSHOTS = {
    "before_mocap": lambda: snap(
        **_none_fields(snap()), t_s=0.8, phase="PREFLIGHT", phase_t_s=0.8, phases=(("PREFLIGHT", 0.0),),
        armed=False, mode="STABILIZE", landed_state="ON_GROUND", integrators_m_s=(0.0, 0.0, 0.0),
        link_rx_hz=12.0, link_tx_hz=2.0, link_bad_packets=0, mocap_rate_hz=0.0, mocap_bad_packets=0, mocap_rejected=0,
        statustext=("ArduPilot Heli SITL",), events=(), trend_alt_m=(), trend_speed_m_s=(), trend_pitch_rad=(),
        abort_reason="none"),
    "hovering": snap,
    "flare": lambda: snap(
        t_s=31.82, phase="FLARE", phase_t_s=0.42,
        phases=snap().phases + (("APPROACH", 26.0), ("FLARE", 31.4)),
        pos_ned_m=(2.71, 0.01, -1.02), vel_ned_m_s=(1.9, 0.0, 0.35),
        euler_rad=(D(0.2), D(60.0), D(90.0)), omega_frd_rad_s=(D(1.0), D(85.0), D(-0.5)),
        cmd_euler_rad=(D(0.0), D(62.0), D(90.0)), collective=1.0, collective_saturated=True, tilt_saturated=True,
        integrators_m_s=(0.21, -0.01, 0.33), pos_cmd_ned_m=(2.8, 0.0, -1.0), vel_cmd_ned_m_s=(2.0, 0.0, 0.3),
        pad_distance_m=0.31, pad_alignment_rad=D(4.2), corridor_margin_m=0.15,
        events=snap().events + ("phase HOVER -> APPROACH", "flare solution: pitch 60.0 deg, entry 1.95 m/s",
                                "phase APPROACH -> FLARE"),
        trend_alt_m=tuple(1.5 - 0.5 * max(0, i - 60) / 60 for i in range(120)),
        trend_speed_m_s=tuple(2.0 * min(1.0, max(0, i - 60) / 40) for i in range(120)),
        trend_pitch_rad=tuple(D(60.0 * max(0, i - 100) / 20) for i in range(120))),
    "bonded": lambda: snap(
        t_s=40.06, phase="DONE", phase_t_s=0.0,
        phases=snap().phases + (("APPROACH", 26.0), ("FLARE", 31.4), ("ABORT", 32.0), ("BONDED", 32.1),
                                ("DISARM", 38.0), ("DONE", 40.06)),
        armed=False, runup_pct=0.0, landed_state="ON_GROUND", mode="GUIDED",
        pos_ned_m=(2.99, 0.0, -0.91), vel_ned_m_s=(0.0, 0.0, 0.0), euler_rad=(D(0.1), D(59.6), D(90.1)),
        omega_frd_rad_s=(0.0, 0.0, 0.0), collective=0.0, corridor_margin_m=0.62, pad_distance_m=0.02,
        pad_alignment_rad=D(0.7), abort_reason="landing_sequence",
        statustext=("Arming motors", "SITL: pad contact, bonded", "Disarming motors"),
        pos_cmd_ned_m=None, vel_cmd_ned_m_s=None, cmd_euler_rad=(0.0, 0.0, D(90.1)),
        events=("phase FLARE -> ABORT (landing_sequence)", "phase ABORT -> BONDED",
                "bonded: held still against the pull-off for 0.50 s (0.003 m/s, 0.006 rad/s): rotor down, "
                "disarming", "phase BONDED -> DISARM", "phase DISARM -> DONE"),
        outcome="bonded"),
    "stale_link": lambda: snap(
        t_s=27.3, phase="FAILSAFE_LAND", phase_t_s=1.1, phases=snap().phases + (("FAILSAFE_LAND", 26.2),),
        mode="LAND", link_rx_hz=0.0, link_tx_hz=50.0, link_rtt_s=None, link_bad_packets=17, heartbeat_age_s=4.2,
        mocap_rate_hz=3.5, mocap_age_s=0.35, mocap_bad_packets=4, mocap_rejected=2, abort_reason="mocap_lost",
        events=snap().events + ("mocap stale 0.35 s > 0.10 s", "abort: mocap_lost",
                                "phase HOVER -> FAILSAFE_LAND")),
    "corridor_out": lambda: snap(
        t_s=21.40, phase="RECOVER", phase_t_s=0.6,
        phases=snap().phases + (("APPROACH", 19.0), ("ABORT", 20.3), ("RECOVER", 20.8)),
        pos_ned_m=(1.94, -1.62, -2.71), vel_ned_m_s=(-0.41, -0.85, -0.12), euler_rad=(D(-18.2), D(4.1), D(0.3)),
        cmd_euler_rad=(D(20.0), D(-3.0), 0.0), tilt_saturated=True, corridor_margin_m=-0.95,
        pos_cmd_ned_m=(1.0, 0.0, -2.0), vel_cmd_ned_m_s=(-0.5, 1.0, 0.35), abort_reason="corridor",
        events=snap().events + ("phase HOVER -> APPROACH", "abort: corridor",
                                "phase APPROACH -> ABORT (corridor)", "abort (corridor): braked, recovering",
                                "phase ABORT -> RECOVER"),
        trend_margin_m=tuple(1.2 - 2.15 * max(0, i - 90) / 30 for i in range(120))),
}


SIZES = ((80, 24), (120, 40), (200, 50))     # the default terminal, the standard and the large layout


@pytest.mark.parametrize("size", SIZES, ids=lambda wh: f"{wh[0]}x{wh[1]}")
@pytest.mark.parametrize("name", sorted(SNAPSHOTS))
def test_golden_render(name, size):
    width, height = size
    text = render_text(SNAPSHOTS[name](), width, height)
    lines = text.splitlines()
    assert len(lines) == height and all(len(line) <= width for line in lines)
    path = GOLDEN / f"dashboard_{name}_{width}x{height}.txt"
    if os.environ.get("UPDATE_GOLDEN") == "1":
        path.parent.mkdir(exist_ok=True)
        path.write_text(text, encoding="utf-8")
    assert text == path.read_text(encoding="utf-8"), f"render differs from {path}; UPDATE_GOLDEN=1 to accept"


@pytest.mark.parametrize("size, name", [((80, 24), "compact"), ((119, 60), "compact"), ((200, 33), "compact"),
                                        ((120, 34), "standard"), ((179, 60), "standard"), ((200, 47), "standard"),
                                        ((180, 48), "large"), ((300, 100), "large")])
def test_the_layout_follows_the_terminal_size(size, name):
    assert layout_name(*size) == name


CUT = re.compile(r"\S…")      # rich's overflow ellipsis right after a character: a cut label or number


@pytest.mark.parametrize("size", [(80, 24), (100, 30), (119, 33), (120, 34), (150, 45), (180, 48), (200, 50),
                                  (240, 70)], ids=lambda wh: f"{wh[0]}x{wh[1]}")
@pytest.mark.parametrize("name", sorted(SNAPSHOTS))
def test_no_label_or_number_is_cut(name, size):
    """From the default terminal up, every label and number is whole (the first round cut most
    labels to "…" at 80x24); the phase timeline drops its oldest entries instead."""
    text = render_text(SNAPSHOTS[name](), *size)
    cut = [line for line in text.splitlines() if CUT.search(line)]
    assert not cut, "\n".join(cut)


@pytest.mark.parametrize("size", [(80, 24), (120, 40), (200, 50)], ids=lambda wh: f"{wh[0]}x{wh[1]}")
@pytest.mark.parametrize("name", sorted(SNAPSHOTS))
def test_every_layout_shows_what_an_operator_must_see(name, size):
    """Phase, time, armed state and mode, the key help, link and mocap health, the last event
    and the abort reason, at every size."""
    s = SNAPSHOTS[name]()
    text = render_text(s, *size)
    lines = text.splitlines()
    assert lines[1].startswith(f"│ {s.phase} ") and lines[1].rstrip(" │").endswith(f"t {s.t_s:.2f} s")
    assert ("ARMED" if s.armed else "disarmed") in text and f"mode {s.mode}" in text
    bottom = "".join(lines[-3:])                                   # the footer: its line or its panel
    assert "a: abort now" in bottom and "q: abort, then quit once safe" in bottom
    assert re.search(r"link +(ok|STALE)", text) and re.search(r"mocap +(ok|STALE)", text)
    assert f"abort: {s.abort_reason}" in text
    if s.events:                                                  # the newest event, whole (wrapped at words)
        assert " ".join(s.events[-1].split()) in " ".join(" ".join(ln.strip("│ ") for ln in lines).split())
    if s.outcome:
        assert f"outcome: {s.outcome}" in text


@pytest.mark.parametrize("size", [(80, 24), (160, 48), (200, 50)], ids=lambda wh: f"{wh[0]}x{wh[1]}")
def test_a_long_flight_keeps_its_timeline_on_one_line(size):
    """Thirty phases (aborts and recoveries): the timeline keeps the newest that fit and marks the
    rest (the first round's overflowed after ten at 160x48); the large layout's phase list too."""
    names = ("HOVER", "APPROACH", "FLARE", "ABORT", "RECOVER", "FAILSAFE_LAND")
    phases = tuple((names[k % len(names)], 10.0 + 1.25 * k) for k in range(30))
    s = snap(phases=phases, phase=phases[-1][0], t_s=50.0)
    text = render_text(s, *size)
    lines = text.splitlines()
    assert len(lines) == size[1] and all(len(line) <= size[0] for line in lines)
    timeline = next(line for line in lines if "› " in line)
    assert timeline.lstrip("│ ").startswith("… ") and f"{phases[-1][0]} {phases[-1][1]:.1f}" in timeline
    assert not [line for line in lines if CUT.search(line)]
    if size == (200, 50):
        assert re.search(r"… \d+ earlier", text) and f"{phases[-1][1]:.2f} s" in text


def test_the_large_layout_adds_every_phase_and_more_trends():
    s = SNAPSHOTS["bonded"]()
    large, standard = render_text(s, 200, 50), render_text(s, 120, 40)
    assert "phases (start, duration)" in large and "phases (start, duration)" not in standard
    for name, t in s.phases:
        assert re.search(rf"{name} +{t:.2f} s", large), name
    assert "collective" in large.split("trends")[1] and "margin m" in large
    assert "margin m" not in standard


def test_a_command_axis_without_a_reference_is_a_dash():
    s = snap(pos_cmd_ned_m=(math.nan, 0.0, -1.2))
    for size in SIZES:
        line = next(ln for ln in render_text(s, *size).splitlines() if "│ pos NED m" in ln)
        assert re.search(r"— +\+0\.00 +-1\.20", line), line


def test_counters_are_named_for_what_they_count():
    s = snap(link_bad_packets=3, mocap_bad_packets=5, mocap_rejected=7, mocap_gaps=2)
    for size in SIZES:
        text = render_text(s, *size)
        assert "bad packets 3" in text and "bad packets 5" in text
        assert "rejected 7" in text and "gaps 2" in text
        assert "dropouts" not in text and "lost" not in text


def test_render_is_deterministic():
    assert render_text(SNAPSHOTS["flare"]()) == render_text(SNAPSHOTS["flare"]())


def test_flare_shows_saturation_and_red_margin():
    text = render_text(SNAPSHOTS["flare"]())
    assert "TILT SAT" in text and "COLL SAT" in text and "+0.15 m" in text and "+60.0" in text


# ------------------------------------------------------------------ styles
def _segments(s: Snapshot, width=120, height=40):
    console = Console(file=io.StringIO(), width=width, height=height, color_system="standard",
                      force_terminal=True, legacy_windows=False)
    return [seg for line in console.render_lines(render(s), console.options, pad=False) for seg in line]


def _colours_of(s: Snapshot, needle: str) -> set[str]:
    return {seg.style.color.name for seg in _segments(s)
            if needle in seg.text and seg.style is not None and seg.style.color is not None}


@pytest.mark.parametrize("margin, colour", [(2.0, "green"), (0.51, "green"), (0.3, "yellow"),
                                            (0.2, "yellow"), (0.1, "red"), (-0.05, "red")])
def test_corridor_margin_colour(margin, colour):
    s = snap(corridor_margin_m=margin)
    assert _colours_of(s, f"{margin:+.2f} m") == {colour}


def test_red_only_when_margin_small():
    """With link and mocap healthy and disarmed, the margin is the only thing that can be red."""
    def reds(margin):
        return [seg.text for seg in _segments(snap(corridor_margin_m=margin, armed=False))
                if seg.style is not None and seg.style.color is not None and seg.style.color.name == "red"]
    assert reds(2.0) == []
    assert [t.strip() for t in reds(0.1)] == ["+0.10 m"]
    assert "VIOLATED" in render_text(snap(corridor_margin_m=-0.01))
    assert "VIOLATED" not in render_text(snap(corridor_margin_m=0.01))


@pytest.mark.parametrize("changes, needle", [
    ({"heartbeat_age_s": 3.5}, "3.50 s"), ({"heartbeat_age_s": None}, "— s"),
    ({"mocap_age_s": 0.15}, "150.0 ms"), ({"mocap_age_s": None}, "— ms")])
def test_stale_ages_are_red(changes, needle):
    assert "red" in _colours_of(snap(**changes), needle)
    fresh = snap(heartbeat_age_s=2.9, mocap_age_s=0.09)
    assert "red" not in {c for n in ("2.90 s", "90.0 ms") for c in _colours_of(fresh, n)}


# ------------------------------------------------------------------ plain line
def test_plain_line():
    line = plain_line(SNAPSHOTS["flare"]())
    assert "\n" not in line
    assert line.startswith("[   31.82] FLARE") and "alt  1.02 m" in line and "coll 1.00 SAT" in line
    assert "margin +0.15 m" in line
    before = plain_line(SNAPSHOTS["before_mocap"]())
    assert "no pose" in before and "MOCAP STALE" in before and "LINK STALE" in before
    assert "outcome bonded" in plain_line(SNAPSHOTS["bonded"]())


# ------------------------------------------------------------------ properties
floats = st.floats(allow_nan=True, allow_infinity=True)
opt = lambda strat: st.none() | strat  # noqa: E731
vec3 = st.tuples(floats, floats, floats)
small = st.lists(floats, max_size=300).map(tuple)
text = st.text(max_size=60)

snapshots = st.builds(
    Snapshot,
    mission=text, t_s=floats, phase=text | st.sampled_from(["FLARE", "ABORT", "BONDED"]), phase_t_s=floats,
    phases=st.lists(st.tuples(text, floats), max_size=20).map(tuple), armed=st.booleans(), mode=text,
    runup_pct=opt(floats), rpm=opt(floats), landed_state=text, pos_ned_m=opt(vec3), vel_ned_m_s=opt(vec3), euler_rad=opt(vec3),
    omega_frd_rad_s=opt(vec3), cmd_euler_rad=opt(vec3), collective=opt(floats),
    collective_saturated=st.booleans(), tilt_saturated=st.booleans(), integrators_m_s=vec3,
    pos_cmd_ned_m=opt(vec3), vel_cmd_ned_m_s=opt(vec3), pad_pos_ned_m=opt(vec3), pad_pitch_rad=opt(floats),
    pad_distance_m=opt(floats), pad_alignment_rad=opt(floats), corridor_margin_m=opt(floats),
    link_rx_hz=floats, link_tx_hz=floats, link_rtt_s=opt(floats), link_bad_packets=st.integers(0, 10**12),
    heartbeat_age_s=opt(floats), mocap_rate_hz=floats, mocap_age_s=opt(floats),
    mocap_bad_packets=st.integers(0, 10**12), mocap_rejected=st.integers(0, 10**12),
    mocap_gaps=st.integers(0, 10**12), trend_collective=small, trend_margin_m=small,
    statustext=st.lists(text, max_size=12).map(tuple), events=st.lists(text, max_size=12).map(tuple),
    trend_alt_m=small, trend_speed_m_s=small, trend_pitch_rad=small,
    abort_reason=text, outcome=opt(text), keys_hint=text,
)


@settings(max_examples=150, deadline=None)
@given(s=snapshots, size=st.sampled_from([(120, 40), (80, 24), (200, 60), (40, 10)]))
def test_render_never_raises(s, size):
    width, height = size
    out = render_text(s, width=width, height=height)
    assert len(out.splitlines()) == height
    assert "\n" not in plain_line(s)


@given(values=st.lists(opt(floats), max_size=400), width=st.integers(0, 200))
def test_sparkline_shape(values, width):
    line = sparkline(values, width)
    assert len(line) == width
    assert set(line) <= set(BLOCKS) | {" "}


def test_sparkline_cases():
    assert sparkline([], 5) == "     "
    assert sparkline([3.0] * 4, 4) == BLOCKS[3] * 4
    assert sparkline([0.0, 1.0], 4) == "  " + BLOCKS[0] + BLOCKS[-1]
    assert sparkline([0.0, math.nan, 1.0], 3) == BLOCKS[0] + " " + BLOCKS[-1]
    assert sparkline(range(8), 8) == BLOCKS
    assert sparkline(range(800), 8) == BLOCKS      # bucket means keep the whole window
    assert sparkline([1.0], 0) == ""


def test_a_trend_spans_at_least_its_minimum():
    """A flat altitude with millimetre noise stays one flat row, not a full-height sparkline; a
    real climb still fills it."""
    noisy = [1.5 + 0.003 * math.sin(i) for i in range(60)]
    flat = sparkline(noisy, 60, TREND_MIN_SPAN["alt"])
    assert set(flat) <= set(BLOCKS[3:5])
    assert set(sparkline(noisy, 60)) >= {BLOCKS[0], BLOCKS[-1]}       # without the floor: noise fills it
    climb = sparkline([i / 40 for i in range(60)], 60, TREND_MIN_SPAN["alt"])
    assert climb[0] == BLOCKS[0] and climb[-1] == BLOCKS[-1]

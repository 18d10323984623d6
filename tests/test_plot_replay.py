"""gcs plot and gcs replay on a recorded lockstep slope60 flight, and gcs plot on a tiny campaign.

The figures are checked through the matplotlib objects ``gcs.view.plot.figures`` returns (axes
limits, titles, which axes hold which text), not through pixels; the command line through real
processes (files written, exit statuses, messages).
"""
from __future__ import annotations

import csv
import json
import math
import shutil
import struct
import subprocess
import sys

import numpy as np
import pytest

from procs import IDEAL, MISSIONS, ROOT, run_gcs

pytestmark = pytest.mark.integration

TIME_FIGURES = ("position", "velocity", "attitude", "collective", "margins")


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    d = tmp_path_factory.mktemp("slope60")
    code, s, log = run_gcs(d, MISSIONS / "slope60.yaml", "--lockstep", *IDEAL)
    assert code == 0 and s["outcome"] == "bonded", log
    return d / "log", s


def _gcs_plot(*args, timeout=180):
    return subprocess.run([sys.executable, "-m", "gcs", "plot", *map(str, args)], cwd=ROOT, capture_output=True,
                          text=True, timeout=timeout)


def _png_size(path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    return struct.unpack(">II", data[16:24])


def _phase_starts(s) -> dict[str, float]:
    out: dict[str, float] = {}
    for p in s["phases"]:
        out.setdefault(p["name"], p["t_start_s"])
    return out


# ------------------------------------------------------------------ what the flight logged
def test_the_log_and_summary_carry_what_the_figures_need(flight):
    """References, the collective's limit flag and the pad distance are in ticks.csv (issue
    14); the seed is in the log's own summary.json, where gcs plot reads its titles."""
    from gcs.view.plot import load_ticks
    log_dir, s = flight
    d = load_ticks(log_dir)
    assert json.loads((log_dir / "summary.json").read_text())["seed"] == 0
    hover = d["phase"] == "HOVER"
    assert np.allclose(d["x_cmd_m"][hover], 2.0) and np.allclose(d["z_cmd_m"][hover], -2.64)   # the mission's
    # the tick that enters APPROACH still flies the hover's guidance (the sequencer's step
    # returns it with the transition), so the approach's references start one tick later
    approach = d["phase"] == "APPROACH"
    approach[np.flatnonzero(approach)[0]] = False
    assert np.isnan(d["x_cmd_m"][approach]).all()                   # no loop on the along-track position
    vx_cmd = d["vx_cmd_m_s"][approach]                               # the forward speed, commanded directly:
    assert ((vx_cmd > 0.0) & (vx_cmd <= 3.0 + 1e-9)).all()           # ramped up to at most the mission's 3 m/s
    assert np.isfinite(d["vz_cmd_m_s"][approach]).all()
    assert set(np.unique(d["collective_saturated"][np.isfinite(d["collective_saturated"])])) <= {0.0, 1.0}
    bonded = d["phase"] == "BONDED"
    # on the plate near its centre: the flare plans contacts within 0.35 m of the touchdown point
    # along the slope; this flight bonds 0.22 m from it
    assert (d["pad_distance_m"][bonded] < 0.3).all()
    assert d["pad_distance_m"][np.isfinite(d["pad_distance_m"])].max() > 3.0     # from the start, 4.5 m away


# ------------------------------------------------------------------ the command
def test_plot_writes_every_figure(flight, tmp_path):
    from gcs.view.plot import FIGURES
    log_dir, _ = flight
    out = _gcs_plot(log_dir, "--out", tmp_path)
    assert out.returncode == 0, out.stderr
    assert {"velocity", "collective", "margins"} <= set(FIGURES)     # the figures the user missed
    written = out.stdout.split()
    assert written == [str(tmp_path / f"{name}.png") for name in FIGURES]
    for name in FIGURES:
        w, h = _png_size(tmp_path / f"{name}.png")
        assert 600 < w <= 1200 and 400 < h <= 1400, (name, w, h)    # dpi ~110: modest files
        assert (tmp_path / f"{name}.png").stat().st_size > 20_000


def test_plot_phase_writes_suffixed_files_and_refuses_a_phase_not_flown(flight, tmp_path):
    from gcs.view.plot import FIGURES
    log_dir, _ = flight
    out = _gcs_plot(log_dir, "--out", tmp_path, "--phase", "approach,FLARE")
    assert out.returncode == 0, out.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(f"{n}_approach-flare.png" for n in FIGURES)
    bad = _gcs_plot(log_dir, "--out", tmp_path / "x", "--phase", "APPROACH,RECOVER")
    assert bad.returncode == 2
    assert str(log_dir) in bad.stderr and "RECOVER" in bad.stderr and "not flown" in bad.stderr
    assert not (tmp_path / "x").exists()


def test_plot_of_a_directory_that_is_neither_is_bad_input(tmp_path):
    (tmp_path / "stuff").mkdir()
    (tmp_path / "stuff" / "notes.txt").write_text("not a log")
    for d in (tmp_path / "stuff", tmp_path / "missing"):
        out = _gcs_plot(d, timeout=60)
        assert out.returncode == 2 and str(d) in out.stderr, out.stderr
        assert out.stdout == ""
    assert "ticks.csv" in _gcs_plot(tmp_path / "stuff", timeout=60).stderr     # says what it looked for


def test_plot_help_describes_its_arguments_and_exit_statuses():
    from gcs.view.plot import PHASE_MARGIN_S
    out = _gcs_plot("--help", timeout=60)
    assert out.returncode == 0
    text = " ".join(out.stdout.split())
    assert "DIR" in text and "ticks.csv" in text and "report.json" in text and "sweep.json" in text
    assert "--out OUTDIR" in text and "default: DIR itself" in text
    assert "--phase NAME[,NAME]" in text and "default: the whole flight" in text
    assert f"plus {PHASE_MARGIN_S:g} s either side" in text
    assert "exit status: 0 figures written" in text and " 2 bad input" in text


# ------------------------------------------------------------------ the figures themselves
def _time_axes(fig):
    """(phase strip, data axes) of a time figure: the strip is the top axes, without y ticks."""
    axes = fig.axes
    assert len(axes[0].get_yticks()) == 0
    return axes[0], axes[1:]


def test_every_figure_shows_the_whole_flight_by_default_and_names_the_run(flight):
    from gcs.view.plot import figures, load_ticks
    log_dir, s = flight
    t = load_ticks(log_dir)["t_s"]
    win, figs = figures(log_dir)
    # from the first tick to the last one's end: no hidden 12.5 s start
    assert (win.t0_s, win.phases) == (t[0], None) and win.t1_s == pytest.approx(t[-1] + 0.01)
    for name, fig in figs.items():
        title = fig.get_suptitle()
        assert "slope60" in title and "seed 0" in title and "bonded" in title, (name, title)
        assert f"whole flight, {t[0]:.1f}-{win.t1_s:.1f} s" in title, (name, title)
    for name in TIME_FIGURES:
        strip, data = _time_axes(figs[name])
        for ax in (strip, *data):
            assert ax.get_xlim() == pytest.approx((win.t0_s, win.t1_s)), name


def test_phase_option_restricts_every_figure_to_those_phases(flight):
    from gcs.view.plot import PHASE_MARGIN_S, figures
    log_dir, s = flight
    starts = _phase_starts(s)
    win, figs = figures(log_dir, ("APPROACH", "FLARE"))
    t0, t1 = starts["APPROACH"] - PHASE_MARGIN_S, starts["ABORT"] + PHASE_MARGIN_S    # FLARE ends at ABORT
    assert (win.t0_s, win.t1_s) == pytest.approx((t0, t1), abs=0.011)               # one 10 ms tick
    for name in TIME_FIGURES:
        fig = figs[name]
        assert "APPROACH+FLARE only" in fig.get_suptitle() and f"{t0:.1f}-{t1:.1f} s" in fig.get_suptitle()
        for ax in fig.axes:
            assert ax.get_xlim() == pytest.approx((win.t0_s, win.t1_s)), name
    # the trajectory too: only that stretch is drawn, so its x range starts past the take-off point
    side = figs["trajectory"].axes[0]
    assert "APPROACH+FLARE only" in figs["trajectory"].get_suptitle()
    x = np.concatenate([ln.get_xdata() for ln in _segments(side)])
    assert x.min() > 1.0 and side.get_xlim()[0] > 1.0


def _segments(ax):
    """The attitude segments of a trajectory view (two points, 1.1 pt wide)."""
    return [ln for ln in ax.get_lines() if len(ln.get_xdata()) == 2 and ln.get_linewidth() == pytest.approx(1.1)]


def test_y_limits_fit_the_window_not_the_whole_flight(flight):
    """The pitch axis of a HOVER window spans the hover's pitch (and the approach's start), not
    the flare's 60 deg that the whole flight's axis must reach."""
    from gcs.view.plot import figures
    log_dir, _ = flight
    pitch_axes = {}
    for phases in (None, ("HOVER",)):
        _, figs = figures(log_dir, phases)
        pitch_axes[phases] = _time_axes(figs["attitude"])[1][1]
    assert pitch_axes[None].get_ylim()[1] > 55.0
    assert pitch_axes[("HOVER",)].get_ylim()[1] < 30.0


def test_trajectory_views_share_x_and_draw_metres_equal(flight):
    from gcs.view.plot import figures
    log_dir, s = flight
    names = {p["name"] for p in s["phases"]}
    for phases in (None, ("APPROACH", "FLARE")):
        _, figs = figures(log_dir, phases)
        fig = figs["trajectory"]
        side, top = fig.axes[:2]
        fig.canvas.draw()
        assert side.get_xlim() == top.get_xlim()
        for ax in (side, top):
            assert ax.get_aspect() == 1.0
            box = ax.get_window_extent()
            (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
            # pixels per metre along x and along y: equal, so a 60 deg pad looks 60 deg
            assert box.width / abs(x1 - x0) == pytest.approx(box.height / abs(y1 - y0), rel=0.02)
        assert top.get_ylim()[0] > top.get_ylim()[1]                 # east down: looking down, north right
        # the side view: north grows to the right and altitude up, so it is seen from the east
        assert side.get_xlim()[0] < side.get_xlim()[1] and side.get_ylim()[0] < side.get_ylim()[1]
        assert "looking west" in side.get_title()
        # no phase is drawn in the pad's colour or the path's grey
        from matplotlib.colors import to_rgba
        pad = {to_rgba(ln.get_color()) for ln in side.get_lines() if ln.get_label() == "pad (mocap)"}
        phases = {to_rgba(ln.get_color()) for ln in side.get_lines() if ln.get_label() in names}
        assert pad and phases and not pad & phases and to_rgba("0.55") not in phases


def test_phase_names_sit_in_their_own_strip_not_on_the_traces(flight):
    from gcs.view.plot import figures
    log_dir, s = flight
    names = {p["name"] for p in s["phases"]}
    _, figs = figures(log_dir)
    for name in TIME_FIGURES:
        strip, data = _time_axes(figs[name])
        assert {t.get_text() for t in strip.texts} == names, name     # every phase named, once each
        assert not strip.get_lines()                                  # and no data in the strip
        for ax in data:
            assert not {t.get_text() for t in ax.texts} & names, name


def test_phase_labels_take_another_row_rather_than_overlap():
    from gcs.view.plot import Span, Window, label_rows
    spans = [Span(0.0, 10.0, "SPOOL_UP", 0), Span(10.0, 10.3, "FLARE", 1), Span(10.3, 10.6, "ABORT", 2),
             Span(10.6, 11.0, "BONDED", 3), Span(11.0, 12.0, "DONE", 4)]
    win = Window(0.0, 12.0, None)
    placed = label_rows(spans, win, width_in=7.0)
    assert [sp.name for sp, _, _ in placed] == [sp.name for sp in spans]
    rows = [r for *_, r in placed]
    assert rows[0] == 0 and len(set(rows[1:4])) == 3                  # three narrow neighbours: three rows
    assert all(win.t0_s <= c <= win.t1_s for _, c, _ in placed)
    assert label_rows(spans, Window(10.35, 10.5, ("ABORT",)), 7.0) == [(spans[2], pytest.approx(10.425), 0)]


def test_side_view_draws_a_segment_every_60_ms_ending_along_the_pad(flight):
    from gcs.view.plot import SEGMENT_EVERY_S, figures
    log_dir, _ = flight
    win, figs = figures(log_dir, ("APPROACH", "FLARE"))
    side = figs["trajectory"].axes[0]
    segs = _segments(side)
    assert abs(len(segs) - (win.t1_s - win.t0_s) / SEGMENT_EVERY_S) <= 2
    (xa, xb), (za, zb) = segs[-1].get_xdata(), segs[-1].get_ydata()
    assert math.degrees(math.atan2(zb - za, xb - xa)) == pytest.approx(60.0, abs=5.0)    # on the 60 deg pad


# ------------------------------------------------------------------ campaigns
@pytest.fixture(scope="module")
def tiny_campaign(tmp_path_factory):
    """A real `gcs campaign` of two short runs (the default, randomised lab world)."""
    out = tmp_path_factory.mktemp("campaign") / "out"
    proc = subprocess.run([sys.executable, "-m", "gcs", "campaign", "--mission", str(MISSIONS / "slope60.yaml"),
                           "--runs", "2", "--workers", "2", "--max-sim-time", "60", "--out", str(out),
                           "--no-progress"], cwd=ROOT, capture_output=True, text=True, timeout=400)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out


def test_plot_of_a_campaign_dir_redraws_its_figures(tiny_campaign, tmp_path):
    rep = json.loads((tiny_campaign / "report.json").read_text())
    names = [p.rsplit("/", 1)[-1] for p in rep["plots"]]
    assert {"touchdown.png", "histograms.png"} <= set(names)
    out = _gcs_plot(tiny_campaign, "--out", tmp_path)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == [str(tmp_path / n) for n in names]          # the same figures the campaign drew
    for n in names:
        assert _png_size(tmp_path / n)[0] > 300 and (tmp_path / n).stat().st_size > 10_000
    # in place, by default; a --phase makes no sense for a campaign
    for n in names:
        (tiny_campaign / n).unlink()
    assert _gcs_plot(tiny_campaign).returncode == 0 and all((tiny_campaign / n).exists() for n in names)
    bad = _gcs_plot(tiny_campaign, "--phase", "FLARE")
    assert bad.returncode == 2 and str(tiny_campaign) in bad.stderr and "--phase" in bad.stderr


def test_a_moved_campaign_still_redraws(tiny_campaign, tmp_path):
    """The report names its mission by absolute path; a copied output dir whose mission path
    is gone takes the title from the file name and the pad from its world.yaml."""
    from gcs.app.campaign import _mission_label
    moved = tmp_path / "moved"
    shutil.copytree(tiny_campaign, moved, ignore=shutil.ignore_patterns("runs"))
    rep = json.loads((moved / "report.json").read_text())
    rep["mission"] = str(tmp_path / "gone" / "slope60.yaml")
    (moved / "report.json").write_text(json.dumps(rep))
    assert _mission_label(rep, moved) == ("slope60", 1.2)
    out = _gcs_plot(moved, "--out", tmp_path / "figs")
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "figs" / "touchdown.png").exists()


def test_runs_csv_reads_back_as_the_judges_rows(flight, tmp_path):
    """What gcs plot redraws from is what the campaign drew from: write_rows_csv's inverse."""
    from gcs.app import judge
    from gcs.app.campaign import read_rows_csv, write_rows_csv
    from gcs.control.corridor import Corridor
    log_dir, s = flight
    corridor = Corridor(-0.5, 5.5, 0.5, 1.5, 3.0)
    recs = [{"index": 0, "seed": 0, "status": "ok", "exit": 0, "summary": s, "wall_s": 12.25},
            {"index": 1, "seed": 1, "status": "hang", "exit": None, "summary": None, "wall_s": 600.0}]
    rows = [judge.judge_run(r, corridor, has_pad=True) for r in recs]
    assert rows[0]["success"] is True and rows[0]["contact_upslope_m"] is not None
    write_rows_csv(tmp_path / "runs.csv", rows)
    back = read_rows_csv(tmp_path / "runs.csv")
    keys = list(dict.fromkeys(k for r in rows for k in r))
    assert back == [{k: r.get(k) for k in keys} for r in rows]
    with open(tmp_path / "runs.csv", newline="") as f:
        assert next(csv.reader(f)) == keys


# ------------------------------------------------------------------ replay
def test_replay_plays_the_flight_back_in_order(flight):
    log_dir, s = flight
    out = subprocess.run([sys.executable, "-m", "gcs", "replay", str(log_dir), "--speed", "50",
                          "--no-dashboard"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    text = out.stdout
    order = [text.find(f"] {p} ") for p in ("TAKEOFF", "HOVER", "APPROACH")]
    assert all(i >= 0 for i in order) and order == sorted(order)
    assert "outcome bonded" in text.splitlines()[-1]


def test_replayed_snapshots_carry_the_logged_commands(flight):
    """The replay's state-vs-command column and saturation flag come from the log's own columns."""
    from gcs.view.plot import load_ticks
    from gcs.view.replay import snapshots
    log_dir, _ = flight
    d = load_ticks(log_dir)
    snaps = {round(t, 3): snap for t, snap in snapshots(log_dir)}
    approach = [snap for snap in snaps.values() if snap.phase == "APPROACH"][1:]     # past the hand-over tick
    assert approach and all(math.isnan(a.pos_cmd_ned_m[0]) and a.vel_cmd_ned_m_s[0] > 0.0 for a in approach)
    flags = {round(float(t), 3): bool(f) for t, f in zip(d["t_s"], d["collective_saturated"]) if f == f}
    assert {t: snap.collective_saturated for t, snap in snaps.items() if t in flags} == \
        {t: flags[t] for t in snaps if t in flags}


def test_replay_stopped_with_ctrl_c_exits_130_not_bad_input(flight):
    import signal
    import time
    log_dir, _ = flight
    proc = subprocess.Popen([sys.executable, "-m", "gcs", "replay", str(log_dir), "--speed", "1", "--no-dashboard"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline()            # playing
        time.sleep(0.3)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 130
    finally:
        proc.kill()


def test_replay_of_a_missing_log_is_bad_input(tmp_path):
    out = subprocess.run([sys.executable, "-m", "gcs", "replay", str(tmp_path / "nope"), "--no-dashboard"],
                         cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "nope" in out.stderr

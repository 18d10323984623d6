"""``gcs campaign`` and ``gcs sweep``: many lockstep landings, judged against the SITL's truth.

Each run is a real ``gcs run --lockstep`` subprocess (the same code path as a single flight, the
embedded SITL), seed S+k for run k, its summary and logs under ``OUT/runs/NNN/``. The runs fan
out over local processes (``--workers K``: K flights at a time, each a ground station and its
SITL taking turns) or, with ``--scheduler``, over a dask.distributed cluster: the same
``run_one`` submitted to a ``distributed.Client``. The judge (``gcs.app.judge``) turns the
summaries into ``report.json`` and ``runs.csv``; ``gcs.view.campaign`` draws the figures and
the progress bar. docs/campaign.md has the usage, the outputs and the judge's rules.

The campaign is a harness around the ground station, not part of it: it reads and writes world
files (the SITL is the one that interprets them), but the flights themselves only ever hand the
world to the SITL unread.
"""
from __future__ import annotations

import concurrent.futures
import copy
import csv
import math
import os
import re
import signal
import socket
import subprocess
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml

from contract.schema import FileError, parse_yaml
from gcs.app import judge
from gcs.app.config import build_config
from gcs.io.clock import WallClock
from gcs.mission.missionfile import Mission, MissionError, load_mission

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_WORLD = ROOT / "worlds" / "lab.yaml"      # the realistic lab set (randomised per seed)
DEFAULT_MAX_SIM_S = 180.0       # 5x the longest shipped flight (hover: 36 s simulated); a hang otherwise
DEFAULT_RUN_WALL_S = 600.0      # a run still going after this much wall time is killed: a hang
HANG_GRACE_S = 20.0             # SIGINT first (the ground station stops its SITL and writes its summary)


class CampaignError(Exception):
    """Bad input to a campaign or a sweep: nothing was flown."""


@dataclass(frozen=True, slots=True)
class RunSpec:
    """One flight, everything a worker needs (paths absolute: a dask worker on another machine
    needs the same checkout and a shared ``OUT``; docs/campaign.md)."""
    index: int
    seed: int
    mission: str
    world: str
    run_dir: str
    max_sim_s: float | None
    wall_limit_s: float
    group: int = 0                 # the sweep value's index (0 for a campaign)


def gcs_run_command(spec: RunSpec, python: str) -> list[str]:
    cmd = [python, "-m", "gcs", "run", "--mission", spec.mission, "--world", spec.world, "--lockstep",
           "--no-dashboard", "--seed", str(spec.seed), "--summary-json", os.path.join(spec.run_dir, "summary.json"),
           "--log-dir", os.path.join(spec.run_dir, "log"),
           # the campaign's own wall limit acts first: a run it kills is a hang, not a `failsafe`
           "--max-wall-time", repr(spec.wall_limit_s + 2 * HANG_GRACE_S)]
    if spec.max_sim_s is not None:
        cmd += ["--max-sim-time", repr(spec.max_sim_s)]
    return cmd


def run_one(spec: RunSpec) -> dict:
    """Fly one run as a ``gcs run --lockstep`` subprocess; the record the judge reads:
    ``status`` ``ok`` (ended by itself), ``hang`` (killed at the wall limit) or ``error`` (no
    summary), the exit status, the summary, the wall time and the host. Runs on a dask worker
    too: it uses that worker's Python."""
    import json
    os.makedirs(spec.run_dir, exist_ok=True)
    summary_path = os.path.join(spec.run_dir, "summary.json")
    if os.path.exists(summary_path):
        os.remove(summary_path)
    t0 = WallClock.wall()
    status = "ok"
    with open(os.path.join(spec.run_dir, "output.txt"), "w") as out:
        proc = subprocess.Popen(gcs_run_command(spec, sys.executable), stdin=subprocess.DEVNULL, stdout=out,
                                stderr=subprocess.STDOUT)
        try:
            code = proc.wait(timeout=spec.wall_limit_s)
        except subprocess.TimeoutExpired:
            status = "hang"
            proc.send_signal(signal.SIGINT)     # KeyboardInterrupt: it stops its SITL, writes its summary
            try:
                code = proc.wait(timeout=HANG_GRACE_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                code = proc.wait()
    summary = json.loads(Path(summary_path).read_text()) if os.path.exists(summary_path) else None
    if summary is None and status == "ok":
        status = "error"
    return {"index": spec.index, "seed": spec.seed, "group": spec.group, "status": status, "exit": code,
            "wall_s": WallClock.wall() - t0, "summary": summary, "run_dir": spec.run_dir,
            "host": socket.gethostname()}


def execute(specs: Sequence[RunSpec], workers: int, scheduler: str | None,
            on_done: Callable[[dict], None], connect_timeout_s: float = 30.0) -> list[dict]:
    """Every run, K at a time on local processes, or on the dask cluster at ``scheduler``;
    ``on_done`` with each record as it finishes. Records in run order."""
    records: list[dict] = []

    def finished(rec: dict) -> None:
        records.append(rec)
        on_done(rec)

    if scheduler is None:
        # threads that each wait on one `gcs run` process: K flights at a time, no pickling
        with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, workers)) as pool:
            futures = {pool.submit(run_one, s): s for s in specs}
            for f in concurrent.futures.as_completed(futures):
                finished(_result(f.result, futures[f]))
    else:
        from distributed import Client, as_completed
        try:
            client = Client(scheduler, timeout=connect_timeout_s)
        except (OSError, TimeoutError, ValueError) as e:
            raise CampaignError(f"--scheduler {scheduler}: cannot reach the dask scheduler: {e}") from e
        with client:
            futures = {client.submit(run_one, s, pure=False, key=f"gcs-run-{os.getpid()}-{s.group}-{s.index}"): s
                       for s in specs}
            for f in as_completed(list(futures)):
                finished(_result(f.result, futures[f]))
    return sorted(records, key=lambda r: (r["group"], r["index"]))


def _result(get: Callable[[], dict], spec: RunSpec) -> dict:
    try:
        return get()
    except Exception as e:      # a worker that could not run it (missing package, lost worker): counted
        return {"index": spec.index, "seed": spec.seed, "group": spec.group, "status": "error", "exit": None,
                "wall_s": None, "summary": None, "run_dir": spec.run_dir, "host": None, "error": repr(e)}


# ------------------------------------------------------------------ world and mission files
def set_key(data: dict, key: str, value) -> None:
    """``data[a][b][c] = value`` for ``key`` = "a.b.c" (sections created as needed)."""
    *sections, last = key.split(".")
    d = data
    for s in sections:
        if not isinstance(d.get(s), dict):
            d[s] = {}
        d = d[s]
    d[last] = value


def derived_world(world: Mapping | None, mission: Mission) -> dict:
    """The world a campaign flies: the given world, plus the mission's surveyed pad and start
    where the world has none (as ``gcs run`` hands them to the SITL without ``--world``), so a
    world without a pad (worlds/lab.yaml) serves every slope mission. A randomising world's pad
    and start errors are then drawn about the survey."""
    out = copy.deepcopy(dict(world or {}))
    out.setdefault("name", "campaign")
    if mission.has_pad and not out.get("pad"):
        pad = mission.section("pad")
        out["pad"] = {"center_ned_m": [float(v) for v in pad["center_ned_m"]], "pitch_deg": float(pad["pitch_deg"]),
                      "size_m": float(pad["size_m"]), "yaw_deg": float(pad["yaw_deg"])}
    if "start_ned_m" not in out:
        out["start_ned_m"] = [float(v) for v in mission.data["start_ned_m"]]
        out.setdefault("start_yaw_deg", math.degrees(mission.hover_yaw_rad))
    return out


def _read_yaml(path: str | Path, what: str) -> dict:
    try:
        data = parse_yaml(Path(path).read_text(), str(path))     # a repeated key refused, as in load_yaml
    except OSError as e:
        raise CampaignError(f"{path}: cannot read the {what}: {e}") from e
    except FileError as e:
        raise CampaignError(str(e)) from None
    if data is not None and not isinstance(data, dict):
        raise CampaignError(f"{path}: the {what} is not a mapping")
    return data or {}


def _write_yaml(path: Path, data: Mapping, header: str) -> str:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"# {header}\n" + yaml.safe_dump(dict(data), sort_keys=False))
    return str(path.resolve())


def _load_mission(path: str) -> Mission:
    try:
        return load_mission(path)
    except MissionError as e:
        raise CampaignError(str(e)) from e


def _world_source(world: str | None) -> Path:
    src = Path(world) if world else DEFAULT_WORLD
    if not src.exists():
        raise CampaignError(f"{src}: no such world file" + ("" if world else " (the default lab set; pass --world)"))
    return src


def parse_values(text: str) -> list[float]:
    """``A:B:STEP`` (B included when on the grid) or ``v1,v2,...``."""
    try:
        if ":" in text:
            a, b, step = (float(x) for x in text.split(":"))
            if step <= 0 or b < a:
                raise ValueError("need A <= B and STEP > 0")
            n = int(math.floor((b - a) / step + 1e-9)) + 1
            return [float(f"{a + i * step:.12g}") for i in range(n)]
        values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError as e:
        raise CampaignError(f"--values {text!r}: {e}") from e
    if not values:
        raise CampaignError(f"--values {text!r}: no values")
    return values


# ------------------------------------------------------------------ the campaign
def _specs(mission: str, world: str, runs: int, seed: int, out: Path, max_sim_s: float | None, wall_limit_s: float,
           group: int = 0) -> list[RunSpec]:
    return [RunSpec(k, seed + k, mission, world, str((out / "runs" / f"{k:03d}").resolve()), max_sim_s, wall_limit_s,
                    group) for k in range(runs)]


def _corridor(mission: Mission):
    return build_config(mission).seq.corridor      # the ground station's own corridor, as it flies it


def report_for(records: Sequence[Mapping], mission: Mission, wall_time_s: float) -> tuple[dict, list[dict]]:
    rows = [judge.judge_run(r, _corridor(mission), mission.has_pad, mission.frame) for r in records]
    return judge.aggregate(rows, has_pad=mission.has_pad, wall_time_s=wall_time_s), rows


def write_rows_csv(path: Path, rows: Sequence[Mapping]) -> None:
    fields: list[str] = []
    for r in rows:
        fields += [k for k in r if k not in fields]
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        for r in rows:
            w.writerow({k: "" if r.get(k) is None else r[k] for k in fields})


_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


def _cell(text: str):
    """One runs.csv cell back to the judge's value: empty -> None, True/False, int, float, else
    the string (a verdict such as ``nan`` is not a number here: only digits parse)."""
    if text == "":
        return None
    if text in ("True", "False"):
        return text == "True"
    if _NUMBER.match(text):
        return int(text) if re.fullmatch(r"[+-]?\d+", text) else float(text)
    return text


def read_rows_csv(path: Path) -> list[dict]:
    """The judge's rows as ``write_rows_csv`` wrote them (its inverse: floats are written with
    ``repr`` precision by ``csv``, so they come back exact); a cell a row did not have is None."""
    with open(path, newline="") as f:
        return [{k: _cell(v) for k, v in r.items()} for r in csv.DictReader(f)]


def _mission_label(report: Mapping, out_dir: Path) -> tuple[str, float | None]:
    """(title, pad side) for a campaign's figures, as ``run_campaign`` drew them: the mission's
    name and surveyed pad; a mission file no longer there falls back on its file name and the
    pad of the world flown (``world.yaml`` in the output, which carries the survey)."""
    try:
        m = load_mission(report["mission"])
        pad = m.section("pad")
        return m.name, None if pad is None else pad["size_m"]
    except (KeyError, TypeError, MissionError):
        pass
    world = out_dir / "world.yaml"
    try:
        pad = (yaml.safe_load(world.read_text()) or {}).get("pad") or {}
    except (OSError, yaml.YAMLError, AttributeError):
        pad = {}
    return Path(str(report.get("mission", out_dir.name))).stem, pad.get("size_m")


def replot(out_dir: str | Path, dest: str | Path | None = None) -> list[str]:
    """``gcs plot OUT``: redraw a campaign's figures (``report.json`` and ``runs.csv``) or a
    sweep's (``sweep.json``) into ``dest`` (default ``OUT``), with the same drawing as the run
    that wrote them (``gcs.view.campaign``); the paths. ``CampaignError`` for a directory that
    is neither, naming it."""
    import json
    from gcs.view.campaign import plot_campaign, plot_sweep
    out_dir = Path(out_dir)
    dest_dir = Path(dest or out_dir)
    try:
        if (out_dir / "sweep.json").exists():
            res = json.loads((out_dir / "sweep.json").read_text())
            title, _ = _mission_label(res, out_dir)
            dest_dir.mkdir(parents=True, exist_ok=True)
            return [plot_sweep(res["points"], str(dest_dir), res["param"], f"{title}: success against {res['param']}")]
        if (out_dir / "report.json").exists() and (out_dir / "runs.csv").exists():
            rep = json.loads((out_dir / "report.json").read_text())
            rows = read_rows_csv(out_dir / "runs.csv")
            title, pad_size_m = _mission_label(rep, out_dir)
            dest_dir.mkdir(parents=True, exist_ok=True)
            return plot_campaign(rows, str(dest_dir), pad_size_m, title)
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise CampaignError(f"{out_dir}: cannot redraw its figures: {e!r}") from e
    raise CampaignError(f"{out_dir}: not a campaign or sweep output (no report.json with runs.csv, no sweep.json)")


def _write_json(path: Path, data) -> None:
    import json
    path.write_text(json.dumps(data, indent=2))


def _check(runs: int, workers: int, max_sim_s: float | None, wall_limit_s: float) -> None:
    if runs < 1:
        raise CampaignError("--runs must be at least 1")
    if workers < 1:
        raise CampaignError("--workers must be at least 1")
    if max_sim_s is not None and max_sim_s <= 0:
        raise CampaignError("--max-sim-time must be positive")
    if wall_limit_s <= 0:
        raise CampaignError("--run-wall-limit must be positive")


def run_campaign(*, mission: str, world: str | None, runs: int, seed: int, out: str, workers: int,
                 scheduler: str | None = None, max_sim_s: float | None = DEFAULT_MAX_SIM_S,
                 wall_limit_s: float = DEFAULT_RUN_WALL_S, plain: bool = False, command: Sequence[str] = ()) -> dict:
    """Fly the campaign; write report.json, runs.csv and the figures into ``out``; the report."""
    from gcs.view.campaign import CampaignProgress, plot_campaign
    _check(runs, workers, max_sim_s, wall_limit_s)
    m = _load_mission(mission)
    src = _world_source(world)
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    world_path = _write_yaml(out_dir / "world.yaml", derived_world(_read_yaml(src, "world"), m),
                             f"derived by gcs campaign from {src} (the mission's survey where the world has no pad or start)")
    specs = _specs(str(Path(mission).resolve()), world_path, runs, seed, out_dir, max_sim_s, wall_limit_s)
    corridor = _corridor(m)
    progress = CampaignProgress(runs, f"campaign {m.name}", plain=plain)
    t0 = WallClock.wall()
    try:
        records = execute(specs, workers, scheduler,
                          lambda rec: progress.done(judge.judge_run(rec, corridor, m.has_pad, m.frame)))
    finally:
        progress.close()
    wall = WallClock.wall() - t0
    report, rows = report_for(records, m, wall)
    report = {"mission": str(Path(mission).resolve()), "world": str(src.resolve()), "world_flown": world_path,
              **report, "seeds": [s.seed for s in specs], "command": list(command),
              "fan_out": {"scheduler": scheduler} if scheduler else {"local_workers": workers},
              "max_sim_time_s": max_sim_s, "run_wall_limit_s": wall_limit_s}
    _write_json(out_dir / "report.json", report)
    write_rows_csv(out_dir / "runs.csv", rows)
    pad = m.section("pad")
    report["plots"] = plot_campaign(rows, str(out_dir), None if pad is None else pad["size_m"], m.name)
    _write_json(out_dir / "report.json", report)
    return report


# ------------------------------------------------------------------ the sweep
PAD_PITCH_KEY = "pad.pitch_deg"


def sweep_files(mission_path: str, mission: Mission, world: Mapping, key: str, value: float,
                value_dir: Path) -> tuple[str, str]:
    """The mission and world flown at one value: the world with ``key`` set; for ``pad.pitch_deg``
    the mission's surveyed pitch too (the operator knows the pad). Written into ``value_dir``."""
    w = derived_world(world, mission)
    mission_out = str(Path(mission_path).resolve())
    if key == PAD_PITCH_KEY:
        if not mission.has_pad:
            raise CampaignError(f"{mission_path}: --param {key}: the mission has no pad")
        md = _read_yaml(mission_path, "mission")
        md["vehicle"] = str((Path(mission_path).resolve().parent / md["vehicle"]).resolve())
        md["pad"]["pitch_deg"] = value
        mission_out = _write_yaml(value_dir / "mission.yaml", md,
                                  f"derived by gcs sweep from {mission_path}: pad.pitch_deg = {value:g}")
        try:
            load_mission(mission_out)
        except MissionError as e:
            raise CampaignError(f"--param {key} = {value:g}: {e}") from e
    set_key(w, key, value)
    world_out = _write_yaml(value_dir / "world.yaml", w, f"derived by gcs sweep: {key} = {value:g}")
    return mission_out, world_out


def run_sweep(*, mission: str, world: str | None, param: str, values: Sequence[float], runs_per_value: int, seed: int,
              out: str, workers: int, scheduler: str | None = None, max_sim_s: float | None = DEFAULT_MAX_SIM_S,
              wall_limit_s: float = DEFAULT_RUN_WALL_S, plain: bool = False, command: Sequence[str] = ()) -> dict:
    """A small campaign per value (the same seeds S..S+R-1 at every value), flown as one pool;
    each value's report.json and runs.csv in ``out/values/NN/``; sweep.json, sweep.csv and
    sweep.png in ``out``."""
    from gcs.view.campaign import CampaignProgress, plot_sweep
    _check(runs_per_value, workers, max_sim_s, wall_limit_s)
    if not param or any(not part for part in param.split(".")):
        raise CampaignError(f"--param {param!r}: a world key path such as airframe.servo_delay_s")
    m = _load_mission(mission)
    src = _world_source(world)
    base = _read_yaml(src, "world")
    out_dir = Path(out)
    out_dir.mkdir(parents=True, exist_ok=True)
    specs, flown = [], []
    for g, v in enumerate(values):
        vdir = out_dir / "values" / f"{g:02d}"
        mpath, wpath = sweep_files(mission, m, base, param, v, vdir)
        flown.append((mpath, wpath))
        specs += _specs(mpath, wpath, runs_per_value, seed, vdir, max_sim_s, wall_limit_s, g)
    missions = [_load_mission(mp) for mp, _ in flown]       # each value's mission: its corridor
    progress = CampaignProgress(len(specs), f"sweep {m.name} {param}", plain=plain)
    t0 = WallClock.wall()
    try:
        records = execute(specs, workers, scheduler, lambda rec: progress.done(
            judge.judge_run(rec, _corridor(missions[rec["group"]]), m.has_pad, missions[rec["group"]].frame)))
    finally:
        progress.close()
    wall = WallClock.wall() - t0
    points = []
    for g, v in enumerate(values):
        group = [r for r in records if r["group"] == g]
        rep, rows = report_for(group, missions[g], wall)
        rep.pop("runs_per_min")
        vdir = out_dir / "values" / f"{g:02d}"
        _write_json(vdir / "report.json", {"value": v, "param": param, "mission": flown[g][0], "world_flown": flown[g][1],
                                           **rep, "seeds": [r["seed"] for r in group]})
        write_rows_csv(vdir / "runs.csv", rows)
        points.append({"value": v, "runs": rep["runs"], "successes": rep["successes"],
                       "success_rate": rep["success_rate"], "success_ci95": rep["success_ci95"],
                       "crashes": rep["crashes"], "timeouts": rep["timeouts"], "hangs": rep["hangs"],
                       "errors": rep["errors"], "truth_disagreements": rep["truth_disagreements"]["runs"],
                       "corridor_violations": rep["corridor_violations"]["runs"],
                       "pos_err_p50_m": rep["touchdown"]["pos_err_m"]["p50"],
                       "misalignment_p50_deg": rep["touchdown"]["misalignment_deg"]["p50"],
                       "outcomes": rep["outcomes"], "dir": str(vdir.resolve())})
    result = {"mission": str(Path(mission).resolve()), "world": str(src.resolve()), "param": param,
              "values": list(values), "runs_per_value": runs_per_value,
              "seeds": [seed + k for k in range(runs_per_value)], "points": points,
              "success_definition": f"SITL verdict {judge.success_verdict(m.has_pad)} in a finished run",
              "wall_time_s": wall, "runs_per_min": 60.0 * len(specs) / wall if wall > 0 else None,
              "command": list(command), "fan_out": {"scheduler": scheduler} if scheduler else {"local_workers": workers},
              "max_sim_time_s": max_sim_s, "run_wall_limit_s": wall_limit_s}
    _write_json(out_dir / "sweep.json", result)
    flat = [{k: v for k, v in p.items() if k not in ("outcomes", "success_ci95", "dir")}
            | {"ci95_lo": p["success_ci95"][0], "ci95_hi": p["success_ci95"][1]} for p in points]
    write_rows_csv(out_dir / "sweep.csv", flat)
    result["plot"] = plot_sweep(points, str(out_dir), param, f"{m.name}: success against {param}")
    _write_json(out_dir / "sweep.json", result)
    return result

"""What a campaign shows and draws: the live progress bar (rich) and the report's figures
(matplotlib, Agg). Plain values in (the judge's rows, ``gcs.app.judge``), files and the terminal out.
"""
from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence

CONTACT_LABELS = {"pos_err_m": "position error (m)", "misalignment_deg": "misalignment (deg)",
                  "normal_speed_m_s": "normal speed (m/s)", "tangential_speed_m_s": "tangential speed (m/s)"}


class CampaignProgress:
    """A rich progress bar with the live success rate; ``plain=True`` prints one line per run
    instead (logs, CI). ``done(row)`` after each run; ``close()`` at the end."""

    def __init__(self, total: int, label: str, plain: bool = False):
        self.total, self.label, self.plain = total, label, plain
        self.n = self.ok = 0
        self._bar = None
        if not plain:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
            self._bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                 TextColumn("{task.fields[rate]}"), TimeElapsedColumn())
            self._task = self._bar.add_task(label, total=total, rate="")
            self._bar.start()

    def done(self, row: Mapping) -> None:
        self.n += 1
        self.ok += bool(row["success"])
        rate = f"success {self.ok}/{self.n} ({100.0 * self.ok / self.n:.0f} %)"
        if self._bar is not None:
            self._bar.update(self._task, advance=1, rate=rate)
        else:
            print(f"{self.label}: run {row['run']:03d} seed {row['seed']}: {row['status']}, gcs {row['outcome']}, "
                  f"sitl {row['verdict']} ({row['wall_s']:.1f} s wall); {rate}", flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_campaign(rows: Sequence[Mapping], out_dir: str, pad_size_m: float | None, title: str) -> list[str]:
    """touchdown.png (first contacts on the pad, in the pad frame), histograms.png (the first
    contact's figures), drawn.png (outcome against each drawn value, if any). Returns the paths."""
    plt = _pyplot()
    files = []
    contacts = [r for r in rows if r.get("contact_upslope_m") is not None]
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    if pad_size_m:
        h = pad_size_m / 2
        ax.plot([-h, h, h, -h, -h], [-h, -h, h, h, -h], "k-", lw=1.5, label=f"pad {pad_size_m:g} m")
    for ok, colour, name in ((True, "tab:green", "success"), (False, "tab:red", "no success")):
        pts = [r for r in contacts if bool(r["success"]) is ok]
        ax.scatter([r["contact_lateral_m"] for r in pts], [r["contact_upslope_m"] for r in pts], s=18,
                   c=colour, label=f"{name} ({len(pts)})")
    ax.set_aspect("equal")
    ax.set_xlabel("lateral (m)")
    ax.set_ylabel("upslope (m)")
    ax.set_title(f"{title}: first contact, CG in the pad frame")
    ax.legend(loc="upper right", fontsize=8)
    files.append(_save(fig, out_dir, "touchdown.png"))
    fig, axes = plt.subplots(2, 2, figsize=(9, 6.5))
    for ax, (key, label) in zip(axes.flat, CONTACT_LABELS.items()):
        vals = [r[key] for r in contacts if r.get(key) is not None]
        if vals:
            ax.hist(vals, bins=max(5, min(30, int(math.sqrt(len(vals))) * 2)), color="tab:blue")
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
    fig.suptitle(f"{title}: first contact ({len(contacts)} of {len(rows)} runs)")
    fig.tight_layout()
    files.append(_save(fig, out_dir, "histograms.png"))
    keys = sorted({k for r in rows for k in r if k.startswith("drawn:")})
    if keys:
        outcomes = sorted({str(r["verdict"]) for r in rows})
        cols = min(3, len(keys))
        nrows = math.ceil(len(keys) / cols)
        fig, axes = plt.subplots(nrows, cols, figsize=(4.2 * cols, 2.6 * nrows), squeeze=False)
        for ax, key in zip(axes.flat, keys):
            pts = [r for r in rows if isinstance(r.get(key), (int, float))]
            ax.scatter([r[key] for r in pts], [outcomes.index(str(r["verdict"])) for r in pts], s=12,
                       c=["tab:green" if r["success"] else "tab:red" for r in pts])
            ax.set_yticks(range(len(outcomes)), outcomes)
            ax.set_xlabel(key.removeprefix("drawn:"), fontsize=8)
        for ax in list(axes.flat)[len(keys):]:
            ax.set_visible(False)
        fig.suptitle(f"{title}: SITL verdict against each drawn value (green: success)")
        fig.tight_layout()
        files.append(_save(fig, out_dir, "drawn.png"))
    return files


def plot_sweep(points: Sequence[Mapping], out_dir: str, param: str, title: str) -> str:
    """sweep.png: success rate with its Wilson 95 % interval against the swept value."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    x = [p["value"] for p in points]
    y = [p["success_rate"] for p in points]
    lo = [p["success_rate"] - p["success_ci95"][0] for p in points]
    hi = [p["success_ci95"][1] - p["success_rate"] for p in points]
    ax.errorbar(x, y, yerr=[lo, hi], fmt="o-", capsize=4)
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel(param)
    ax.set_ylabel("success rate (Wilson 95 %)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    return _save(fig, out_dir, "sweep.png")


def _save(fig, out_dir: str, name: str) -> str:
    path = os.path.join(out_dir, name)
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt
    plt.close(fig)
    return path

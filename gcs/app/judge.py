"""The campaign's judge: one flight's summary against the SITL's truth, and a campaign's report.

Pure functions of plain values (a run record is a dict: ``index``, ``seed``, ``status``,
``summary``, ``wall_s``); ``gcs.app.campaign`` does the flying and the files. The rules are
those of docs/campaign.md, "The judge's rules":

* success is the SITL's truth verdict, never the ground station's word: ``bonded`` for a
  mission with a pad, ``landed`` for one without (a hover), in a run the ground station
  finished (not a timeout, a hang or an error);
* touchdown figures are the FIRST pad contact's (``sitl_truth.first_contact``; a truth JSON
  without it falls back to ``sitl_truth.touchdown``);
* the corridor is judged from the true CG track (``sitl_truth.track_ned_m``) with the ground
  station's own corridor geometry (``gcs.control.corridor.Corridor.margin_m``), post-flight; a
  truth JSON without a track is judged on its final position only, and says so;
* a truth disagreement is a ground-station outcome whose claim the SITL's verdict contradicts
  (``CLAIMED_VERDICTS``).
"""
from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from gcs.control.corridor import Corridor
from gcs.estimation.approach_frame import ApproachFrame

Z95 = 1.959963984540054          # the standard normal's 97.5 % quantile

# What each ground-station outcome claims about the vehicle's end state, as SITL verdicts it
# agrees with. `aborted` is an abort that landed again on the floor (not on the pad); `failsafe`
# claims neither a bond nor a crash: the vehicle was left to land itself, or the wall-time cap
# ended the flight with it still flying. `timeout` (the simulated-time limit ended a flight the
# ground station had not finished) claims the flight has not ended: a timeout with the vehicle
# bonded or crashed is the ground station not seeing the end (the RECOVER hang); `landed`
# agrees (the SITL also says `landed` for a vehicle that has not taken off yet).
# A hang (the process killed at the wall limit) claims nothing and is never a disagreement.
CLAIMED_VERDICTS: Mapping[str, frozenset[str]] = {
    "bonded": frozenset({"bonded"}),
    "landed": frozenset({"landed"}),
    "aborted": frozenset({"landed"}),
    "crashed": frozenset({"crashed"}),
    "failsafe": frozenset({"landed", "flying"}),
    "timeout": frozenset({"flying", "landed"}),
}

CONTACT_FIGURES = ("pos_err_m", "misalignment_deg", "normal_speed_m_s", "tangential_speed_m_s")


def wilson_ci95(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (Wilson 1927, JASA 22:209), [lo, hi].
    n = 0 gives the uninformative [0, 1]."""
    if n <= 0:
        return 0.0, 1.0
    if not 0 <= successes <= n:
        raise ValueError(f"{successes} successes of {n} runs")
    p = successes / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    # at p = 0 and p = 1 the bound is exactly 0 or 1 (centre and half cancel); rounding must not hide it
    return (0.0 if successes == 0 else max(0.0, centre - half)), (1.0 if successes == n else min(1.0, centre + half))


def success_verdict(has_pad: bool) -> str:
    return "bonded" if has_pad else "landed"


def disagrees(outcome: str | None, verdict: str | None) -> bool:
    """The ground station's outcome claims an end state the SITL's verdict contradicts."""
    if outcome is None or verdict is None or outcome not in CLAIMED_VERDICTS:
        return False
    return verdict not in CLAIMED_VERDICTS[outcome]


def first_contact(truth: Mapping | None) -> tuple[dict | None, str | None]:
    """The first pad contact's state and where it came from (``first_contact`` or ``touchdown``)."""
    if not truth:
        return None, None
    if truth.get("first_contact") is not None:
        return dict(truth["first_contact"]), "first_contact"
    if truth.get("touchdown") is not None:
        return dict(truth["touchdown"]), "touchdown"
    return None, None


def contact_figures(contact: Mapping | None) -> dict[str, float | None]:
    """Position error (in-plane distance of the CG from the pad centre, from ``pos_pad_m`` =
    [upslope, lateral, height]), misalignment, normal and tangential speed."""
    if contact is None:
        return dict.fromkeys(CONTACT_FIGURES)
    pos = contact.get("pos_pad_m")
    return {"pos_err_m": None if pos is None else math.hypot(float(pos[0]), float(pos[1])),
            "misalignment_deg": _num(contact.get("alignment_deg")),
            "normal_speed_m_s": _num(contact.get("normal_speed_m_s")),
            "tangential_speed_m_s": _num(contact.get("tangential_speed_m_s"))}


def _num(v) -> float | None:
    return None if v is None else float(v)


def corridor_excursion_m(points_ned_m: Iterable[Sequence[float]], corridor: Corridor,
                         frame: ApproachFrame = ApproachFrame()) -> float | None:
    """How far (m) the points (lab NED) leave the corridor (given in the approach ``frame``) at
    worst, by the ground station's own margin (ends and ceiling included); 0 if they stay
    inside; None for no points."""
    worst = math.inf
    for p in points_ned_m:
        worst = min(worst, corridor.margin_m(frame.vec_in(p)))
    return None if worst == math.inf else max(0.0, -worst)


def judge_corridor(truth: Mapping | None, corridor: Corridor,
                   frame: ApproachFrame = ApproachFrame()) -> tuple[float | None, str | None]:
    """(excursion in m, source): from the true track (``track``), else from the final position
    only (``final_position``), else (None, None)."""
    if not truth:
        return None, None
    track = truth.get("track_ned_m")
    if track:
        return corridor_excursion_m((row[1:4] for row in track), corridor, frame), "track"
    if truth.get("final_pos_ned_m") is not None:
        return corridor_excursion_m([truth["final_pos_ned_m"]], corridor, frame), "final_position"
    return None, None


def flat_drawn(drawn: Mapping | None) -> dict[str, float]:
    """``sitl_truth.drawn`` as flat columns: a vector ``k`` becomes ``k[0]``, ``k[1]``, ..."""
    out: dict[str, float] = {}
    for k, v in (drawn or {}).items():
        if isinstance(v, (list, tuple)):
            for i, x in enumerate(v):
                out[f"{k}[{i}]"] = x
        else:
            out[k] = v
    return out


def finished(record: Mapping) -> bool:
    """The run ended by itself and the ground station finished the flight: not a hang, not an
    error, not a timeout (a vehicle the SITL shows down while its ground station is still
    flying it is not a landing an operator has; for a hover, ``landed`` is also the verdict of
    a vehicle that never took off)."""
    s = record.get("summary") or {}
    return record["status"] == "ok" and s.get("outcome") not in (None, "timeout")


def judge_run(record: Mapping, corridor: Corridor, has_pad: bool, frame: ApproachFrame = ApproachFrame()) -> dict:
    """One run's row: its seed, status, the ground station's outcome, the SITL's verdict,
    success, the first contact's figures, bounces, the corridor excursion from truth, the drawn
    values. ``record["status"]``: ``ok`` (the process ended by itself), ``hang`` (killed at the
    wall limit) or ``error`` (no summary)."""
    s = record.get("summary") or {}
    truth = s.get("sitl_truth") or None
    outcome = s.get("outcome") if record["status"] != "hang" else "hang"
    verdict = None if truth is None else truth.get("verdict")
    contact, source = first_contact(truth)
    excursion, corridor_from = judge_corridor(truth, corridor, frame)
    bounces = None if truth is None or truth.get("bounces") is None else int(truth["bounces"])
    row = {"run": record["index"], "seed": record["seed"], "status": record["status"],
           "exit": record.get("exit"), "outcome": outcome, "abort_reason": s.get("abort_reason"),
           "verdict": verdict, "success": finished(record) and verdict == success_verdict(has_pad),
           "disagreement": record["status"] == "ok" and disagrees(outcome, verdict),
           "contact_from": source, **contact_figures(contact),
           "contact_upslope_m": None if contact is None or contact.get("pos_pad_m") is None else float(contact["pos_pad_m"][0]),
           "contact_lateral_m": None if contact is None or contact.get("pos_pad_m") is None else float(contact["pos_pad_m"][1]),
           "bounces": bounces, "corridor_excursion_m": excursion, "corridor_from": corridor_from,
           "corridor_violated": None if excursion is None else excursion > 0.0,
           "sim_time_s": s.get("sim_time_s"), "wall_s": record.get("wall_s")}
    row.update({f"drawn:{k}": v for k, v in flat_drawn(None if truth is None else truth.get("drawn")).items()})
    return row


def percentiles(values: Sequence[float]) -> dict[str, float | None]:
    if not values:
        return {"p50": None, "p95": None, "max": None}
    a = np.asarray(values, dtype=float)
    return {"p50": float(np.percentile(a, 50)), "p95": float(np.percentile(a, 95)), "max": float(a.max())}


def aggregate(rows: Sequence[Mapping], *, has_pad: bool, wall_time_s: float) -> dict:
    """The campaign report's figures from the runs' rows (``judge_run``): every count over all
    runs (a hang or an error counts as a failure)."""
    n = len(rows)
    k = sum(1 for r in rows if r["success"])
    lo, hi = wilson_ci95(k, n)
    contacts = [r for r in rows if r["contact_from"] is not None]
    judged_bounces = [r for r in rows if r["bounces"] is not None]
    judged_corridor = [r for r in rows if r["corridor_excursion_m"] is not None]
    violated = [r for r in judged_corridor if r["corridor_excursion_m"] > 0.0]
    disagreements = [r for r in rows if r["disagreement"]]
    return {
        "runs": n,
        "success_definition": f"SITL verdict {success_verdict(has_pad)} in a finished run (no timeout, hang or error)",
        "successes": k,
        "success_rate": k / n if n else None,
        "success_ci95": [lo, hi],
        "outcomes": {"sitl_verdict": _counts(r["verdict"] for r in rows),
                     "gcs_outcome": _counts(r["outcome"] for r in rows),
                     "run_status": _counts(r["status"] for r in rows)},
        "touchdown": {"runs_with_contact": len(contacts),
                      "from": _counts(r["contact_from"] for r in contacts),
                      **{f: percentiles([r[f] for r in contacts if r[f] is not None]) for f in CONTACT_FIGURES}},
        "bounces": {"total": sum(r["bounces"] for r in judged_bounces),
                    "runs_with_bounce": sum(1 for r in judged_bounces if r["bounces"] >= 1),
                    "runs_judged": len(judged_bounces)},
        "corridor_violations": {"runs": len(violated), "runs_judged": len(judged_corridor),
                                "from": _counts(r["corridor_from"] for r in judged_corridor),
                                "max_excursion_m": max((r["corridor_excursion_m"] for r in judged_corridor), default=None),
                                "violating_runs": [r["run"] for r in violated]},
        "truth_disagreements": {"runs": len(disagreements),
                                "cases": [{"run": r["run"], "seed": r["seed"], "gcs_outcome": r["outcome"],
                                           "sitl_verdict": r["verdict"]} for r in disagreements],
                                "mapping": {o: sorted(v) for o, v in CLAIMED_VERDICTS.items()}},
        "crashes": sum(1 for r in rows if r["verdict"] == "crashed"),
        "hangs": sum(1 for r in rows if r["status"] == "hang"),
        "timeouts": sum(1 for r in rows if r["outcome"] == "timeout"),
        "errors": sum(1 for r in rows if r["status"] == "error"),
        "wall_time_s": wall_time_s,
        "runs_per_min": 60.0 * n / wall_time_s if wall_time_s > 0 else None,
        "run_wall_s": percentiles([r["wall_s"] for r in rows if r["wall_s"] is not None]),
    }


def _counts(values: Iterable) -> dict[str, int]:
    return dict(sorted(Counter(str(v) for v in values).items()))

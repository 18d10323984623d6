"""``gcs plot DIR``: what kind of directory DIR is, and who draws it.

A flight's log (``ticks.csv``: ``gcs run --log-dir``) goes to ``gcs.view.plot``; a campaign's
or a sweep's output (``gcs campaign/sweep --out``) to ``gcs.app.campaign.replot``, which redraws
with the same code the campaign drew with. This module only decides and turns every failure
into one ``PlotError`` naming the path, so the command line has one message and one exit
status (2) for bad input. docs/plots.md describes the figures.
"""
from __future__ import annotations

from pathlib import Path


class PlotError(Exception):
    """Nothing to draw, or nothing drawable, at the path given (the message names it)."""


def plot_dir(path: str | Path, out: str | Path | None = None, phase: str | None = None) -> list[str]:
    """Draw DIR's figures into ``out`` (default DIR); ``phase``: ``NAME[,NAME]`` to restrict a
    flight's figures to those phases. The paths written."""
    from gcs.app.campaign import CampaignError, replot
    from gcs.view import plot as flight
    p = Path(path)
    if not p.is_dir():
        raise PlotError(f"{p}: no such directory")
    if (p / "ticks.csv").exists():
        try:
            return [str(f) for f in flight.plot(p, out, flight.parse_phases(phase))]
        except (OSError, ValueError, KeyError) as e:
            raise PlotError(f"{p}: {e}") from e
    if phase is not None:
        raise PlotError(f"{p}: --phase applies to a flight's log (ticks.csv), and there is none here")
    try:
        return replot(p, out)
    except CampaignError as e:
        raise PlotError(f"{e}; nor a flight log (no ticks.csv)") from e

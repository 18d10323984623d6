"""Shared helpers for the unit suite: paths and the real mission configurations."""
from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path

import pytest
from hypothesis import settings

from gcs.mission.missionfile import load_mission
from gcs.app.config import build_config

ROOT = Path(__file__).resolve().parents[1]
MISSIONS = ROOT / "missions"
BAD_MISSIONS = Path(__file__).resolve().parent / "missions_bad"

# Property tests are seeded: the same examples on every run, so a failure replays exactly.
# HYPOTHESIS_PROFILE=explore draws fresh random examples (and more of them) when hunting bugs.
settings.register_profile("seeded", derandomize=True, deadline=None)
settings.register_profile("explore", max_examples=1000, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "seeded"))


def config_for(name: str):
    """(SequencerConfig, VehicleModel, Gains) exactly as the ground station builds them."""
    c = build_config(load_mission(MISSIONS / f"{name}.yaml"))
    return c.seq, c.model, c.gains


@pytest.fixture(scope="session")
def slope60():
    return config_for("slope60")


@pytest.fixture(scope="session")
def hover_mission():
    return config_for("hover")


# Real-time flights are timing-sensitive: a 100 ms stall of either process is a mocap loss, as
# it would be on a real machine that busy (docs/performance.md). They run in their own serial
# pass (`pytest -m realtime`); should they be selected into a parallel run (`-n 2`), they
# therefore run alone: a real-time test holds an exclusive lock, every other test a shared one
# (one lock file for all xdist workers of a run).
_FLIGHT_LOCK = Path(tempfile.gettempdir()) / f"gcs-slope-landing-flights-{os.getppid()}.lock"


@pytest.fixture(autouse=True)
def _flights_take_turns(request):
    marks = {m.name for m in request.node.iter_markers()}
    with open(_FLIGHT_LOCK, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX if "realtime" in marks else fcntl.LOCK_SH)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


# The motioncapture package's qualisys client binds UDP port 6734 on every address
# (gcs.io.mocap.QUALISYS_CLIENT_UDP_PORT): one such client per machine at a time. The tests that
# start one take this lock in turn, across the xdist workers of a run and across runs.
_QUALISYS_LOCK = Path(tempfile.gettempdir()) / "gcs-qualisys-client-udp-6734.lock"


@pytest.fixture
def qualisys_client_turn():
    with open(_QUALISYS_LOCK, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)

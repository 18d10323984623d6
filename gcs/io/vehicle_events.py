"""What the vehicle told us, as typed values, and the vehicle status folded from them. Pure.

``gcs.io.link`` turns each MAVLink message from the vehicle into one of these events (no
pymavlink type leaves ``gcs.io``); ``fold(status, event, t_s)`` is the one place where the
ground station's picture of the vehicle changes.
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType

from contract.ids import AUTOPILOT_COMPID, LANDED_ON_GROUND, MODE_NAMES, PARAM_REAL32

STATUSTEXT_KEPT = 12


@dataclass(frozen=True, slots=True)
class Heartbeat:
    sysid: int
    component: int
    custom_mode: int
    armed: bool


@dataclass(frozen=True, slots=True)
class CommandAck:
    command: int
    result: int                 # MAV_RESULT
    target_system: int = 0      # ArduPilot fills these with the commanding ground station's ids
    target_component: int = 0
    component: int = AUTOPILOT_COMPID   # the vehicle component that answered


# Command kinds (``gcs.io.commands.kind_of``): what the status keeps the last result of
ARM, DISARM, FORCE_DISARM = "ARM", "DISARM", "FORCE_DISARM"
INTERLOCK_HIGH, INTERLOCK_LOW = "INTERLOCK_HIGH", "INTERLOCK_LOW"
DISARM_KINDS = frozenset({DISARM, FORCE_DISARM})


def mode_kind(mode_name: str) -> str:
    """``MODE GUIDED_NOGPS``, ``MODE LAND``: a DO_SET_MODE to that mode."""
    return f"MODE {mode_name}"


def stream_kind(message: str) -> str:
    """``SET_MESSAGE_INTERVAL RPM``: a stream request for that message."""
    return f"SET_MESSAGE_INTERVAL {message}"


@dataclass(frozen=True, slots=True)
class CommandResult:
    """One command instance settled by the ground station's command bookkeeping
    (``gcs.io.commands``): not a message from the vehicle, so it does not keep the link fresh.
    ``result`` is the MAV_RESULT that settled it, None when no ACK came after the last try
    (or, superseded, none before an emergency request of the same id replaced it)."""
    kind: str                         # ARM, DISARM, MODE LAND, SET_MESSAGE_INTERVAL RPM, ...
    command: int                      # MAV_CMD
    params: tuple[float, ...]
    result: int | None
    result_name: str                  # ACCEPTED, FAILED, ..., or "unanswered"
    tries: int                        # copies sent
    t_sent_s: float                   # first copy sent
    t_settled_s: float
    superseded: bool = False

    @property
    def accepted(self) -> bool:
        return self.result == 0       # MAV_RESULT_ACCEPTED

    @property
    def unanswered(self) -> bool:
        return self.result is None and not self.superseded

    @property
    def failed(self) -> bool:
        return not self.accepted and not self.superseded

    @property
    def text(self) -> str:
        """The operator's line for a failure, e.g. ``vehicle refused ARM: FAILED (after 1 try)``."""
        tries = f"{self.tries} {'try' if self.tries == 1 else 'tries'}"
        if self.unanswered:
            return f"vehicle did not answer {self.kind} ({tries})"
        if self.superseded:
            return f"{self.kind} superseded after {tries}"
        verb = "accepted" if self.accepted else "refused"
        return f"vehicle {verb} {self.kind}: {self.result_name} (after {tries})"


@dataclass(frozen=True, slots=True)
class StatusText:
    severity: int
    text: str


@dataclass(frozen=True, slots=True)
class LandedState:
    state: int                  # MAV_LANDED_STATE: 1 on ground, 2 in air


@dataclass(frozen=True, slots=True)
class Rpm:
    rpm: float


@dataclass(frozen=True, slots=True)
class Battery:
    voltage_v: float
    remaining_pct: int


@dataclass(frozen=True, slots=True)
class ParamValue:
    name: str
    value: float
    param_type: int = PARAM_REAL32      # MAV_PARAM_TYPE: what the float on the wire stands for


@dataclass(frozen=True, slots=True)
class AttitudeTarget:
    q_wxyz: tuple[float, float, float, float]   # the attitude the vehicle was last commanded
    thrust: float


@dataclass(frozen=True, slots=True)
class GlobalOrigin:
    """GPS_GLOBAL_ORIGIN: the EKF origin the vehicle holds (degE7, degE7, mm AMSL)."""
    lat_e7: int
    lon_e7: int
    alt_mm: int


@dataclass(frozen=True, slots=True)
class Telemetry:
    """Any other message from the vehicle: it only says the link is alive."""
    kind: str


VehicleEvent = (Heartbeat | CommandAck | CommandResult | StatusText | LandedState | Rpm | Battery | ParamValue
                | AttitudeTarget | GlobalOrigin | Telemetry)



@dataclass(frozen=True, slots=True)
class VehicleStatus:
    """The ground station's picture of the vehicle. Times are ground-station seconds."""
    sysid: int | None = None             # set by the autopilot's first heartbeat
    heartbeat_t_s: float | None = None
    mode: int | None = None
    armed: bool = False
    landed_state: int = 0
    rpm: float = 0.0
    battery_v: float | None = None
    battery_pct: int | None = None
    ekf_origin: GlobalOrigin | None = None           # the vehicle's report of its EKF origin, once it has one
    statustext: tuple[tuple[float, str], ...] = ()     # the last STATUSTEXT_KEPT (t_s, text)
    # the last settled instance of each command kind; an ACK is never the vehicle's state:
    # ``armed`` and ``mode`` change only with the vehicle's HEARTBEAT
    commands: Mapping[str, CommandResult] = field(default_factory=lambda: MappingProxyType({}))
    # when a DISARM or FORCE_DISARM was last ACCEPTED while the heartbeat still said armed;
    # cleared by the first heartbeat that says disarmed (the disarm is confirmed only then)
    disarm_accepted_t_s: float | None = None
    attitude_target: AttitudeTarget | None = None
    params: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))
    param_types: Mapping[str, int] = field(default_factory=lambda: MappingProxyType({}))   # MAV_PARAM_TYPE
    last_rx_t_s: float | None = None

    @property
    def mode_name(self) -> str:
        return MODE_NAMES.get(self.mode, str(self.mode))

    @property
    def on_ground(self) -> bool:
        return self.landed_state == LANDED_ON_GROUND

    @property
    def disarm_unconfirmed(self) -> bool:
        """A disarm was accepted but no heartbeat has shown the vehicle disarmed since."""
        return self.disarm_accepted_t_s is not None and self.armed

    def refused(self, kind: str, since_s: float) -> CommandResult | None:
        """The last ``kind`` command, first sent at or after ``since_s``, if it failed (refused or
        unanswered); None if it was accepted, is still in flight, or was never sent since."""
        r = self.commands.get(kind)
        return r if r is not None and r.t_sent_s >= since_s and r.failed else None


def fold(s: VehicleStatus, ev: VehicleEvent, t_s: float) -> VehicleStatus:
    """The status after one event received at ``t_s`` (any message from the vehicle keeps the
    link fresh; a ``CommandResult`` is the ground station's own bookkeeping and does not)."""
    if isinstance(ev, CommandResult):
        return replace(s, **_changes(s, ev, t_s))
    return replace(s, last_rx_t_s=t_s, **_changes(s, ev, t_s))


def _changes(s: VehicleStatus, ev: VehicleEvent, t_s: float) -> dict:
    if isinstance(ev, Heartbeat):
        if ev.component != AUTOPILOT_COMPID:
            return {}
        return {"sysid": ev.sysid, "heartbeat_t_s": t_s, "mode": ev.custom_mode, "armed": ev.armed,
                "disarm_accepted_t_s": s.disarm_accepted_t_s if ev.armed else None}
    if isinstance(ev, CommandResult):
        ch = {"commands": MappingProxyType({**s.commands, ev.kind: ev})}
        if ev.kind in DISARM_KINDS and ev.accepted and s.armed:
            ch["disarm_accepted_t_s"] = t_s
        return ch
    if isinstance(ev, StatusText):
        return {"statustext": (s.statustext + ((t_s, ev.text),))[-STATUSTEXT_KEPT:]}
    if isinstance(ev, LandedState):
        return {"landed_state": ev.state}
    if isinstance(ev, Rpm):
        return {"rpm": ev.rpm}
    if isinstance(ev, Battery):
        return {"battery_v": ev.voltage_v, "battery_pct": ev.remaining_pct}
    if isinstance(ev, ParamValue):
        return {"params": MappingProxyType({**s.params, ev.name: ev.value}),
                "param_types": MappingProxyType({**s.param_types, ev.name: ev.param_type})}
    if isinstance(ev, AttitudeTarget):
        return {"attitude_target": ev}
    if isinstance(ev, GlobalOrigin):
        return {"ekf_origin": ev}
    return {}


def fold_all(s: VehicleStatus, events: Iterable[VehicleEvent], t_s: float) -> VehicleStatus:
    for ev in events:
        s = fold(s, ev, t_s)
    return s

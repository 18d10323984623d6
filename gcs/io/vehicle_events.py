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
CRASH_WORDS = ("strike", "impact", "crashed")


@dataclass(frozen=True, slots=True)
class Heartbeat:
    sysid: int
    component: int
    custom_mode: int
    armed: bool


@dataclass(frozen=True, slots=True)
class CommandAck:
    command: int
    result: int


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
class Telemetry:
    """Any other message from the vehicle: it only says the link is alive."""
    kind: str


VehicleEvent = Heartbeat | CommandAck | StatusText | LandedState | Rpm | Battery | ParamValue | AttitudeTarget | Telemetry


def crash_text(text: str) -> bool:
    """A world event from the SITL that reports a crash (rotor or tail strike, impact)."""
    return text.startswith("SITL: ") and any(w in text for w in CRASH_WORDS)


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
    statustext: tuple[tuple[float, str], ...] = ()     # the last STATUSTEXT_KEPT (t_s, text)
    acks: Mapping[int, int] = field(default_factory=lambda: MappingProxyType({}))
    attitude_target: AttitudeTarget | None = None
    params: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))
    param_types: Mapping[str, int] = field(default_factory=lambda: MappingProxyType({}))   # MAV_PARAM_TYPE
    last_rx_t_s: float | None = None
    crash_reported: bool = False

    @property
    def mode_name(self) -> str:
        return MODE_NAMES.get(self.mode, str(self.mode))

    @property
    def on_ground(self) -> bool:
        return self.landed_state == LANDED_ON_GROUND


def fold(s: VehicleStatus, ev: VehicleEvent, t_s: float) -> VehicleStatus:
    """The status after one event received at ``t_s`` (any message keeps the link fresh)."""
    return replace(s, last_rx_t_s=t_s, **_changes(s, ev, t_s))


def _changes(s: VehicleStatus, ev: VehicleEvent, t_s: float) -> dict:
    if isinstance(ev, Heartbeat):
        if ev.component != AUTOPILOT_COMPID:
            return {}
        return {"sysid": ev.sysid, "heartbeat_t_s": t_s, "mode": ev.custom_mode, "armed": ev.armed}
    if isinstance(ev, CommandAck):
        return {"acks": MappingProxyType({**s.acks, ev.command: ev.result})}
    if isinstance(ev, StatusText):
        return {"statustext": (s.statustext + ((t_s, ev.text),))[-STATUSTEXT_KEPT:],
                "crash_reported": s.crash_reported or crash_text(ev.text)}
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
    return {}


def fold_all(s: VehicleStatus, events: Iterable[VehicleEvent], t_s: float) -> VehicleStatus:
    for ev in events:
        s = fold(s, ev, t_s)
    return s

"""``gcs check``: the whole preflight against a vehicle and a mocap system, without arming.

The flight's own loop and rules, not a copy of them: a ``Runner`` (``gcs.app.runner``) reads
the link and mocap and builds the sequencer's ``Inputs`` each tick exactly as a flight does; the
sequencer's PREFLIGHT phase (``gcs.mission.sequencer.step``) decides when to request the streams
and write the parameters, and the runner sends them. Only two requests ever leave here, by
construction (``ALLOWED``): SET_PARAMS and REQUEST_STREAMS; plus one motor interlock LOW. The
sequencer's MODE_GUIDED, and anything after PREFLIGHT (ARM, interlock high), never go out: the
sequencer is shown a vehicle that is not in GUIDED_NOGPS, so it never leaves PREFLIGHT.

Each item of the checklist is a pure function of what the runner holds (``checklist``), using
the flight's own checks: ``StreamMonitor.missing``' rates, ``gcs.mission.params.problems``,
the preflight's mocap rate, ``gcs.mission.sequencer.pad_problem`` (the measured pad against the
survey and the corridor, as before the approach), the battery reserve. The check ends as soon
as every item passes (after a full rate window), or at its timeout with the items as they are.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

from contract.links import LinkSpec
from gcs.io.bandwidth import CONTROL_RATE_HZ, bandwidth_problem, capacity_bytes_per_s, flows
from gcs.io.streams import WINDOW_S, RateWindow
from gcs.mission.params import problems as param_problems
from gcs.mission.sequencer import Phase, Request, SeqState, pad_problem, step

ALLOWED = frozenset({Request.SET_PARAMS, Request.REQUEST_STREAMS})   # what the check lets the sequencer ask
LISTEN_ONLY = frozenset({Request.REQUEST_STREAMS})     # to a vehicle that is armed (or not heard yet)
SETTLE_S = WINDOW_S + 0.5          # no verdict before the rate windows have filled once after the requests


@dataclass(frozen=True, slots=True)
class Item:
    name: str        # "link", "stream ATTITUDE", "parameter GUID_OPTIONS", ...
    ok: bool
    detail: str      # what was measured
    fix: str = ""    # on a FAIL: what to do about it

    def line(self, width: int = 22) -> str:
        text = f"{'PASS' if self.ok else 'FAIL'}  {self.name:<{width}} {self.detail}"
        return text if self.ok or not self.fix else f"{text}\n      fix: {self.fix}"


def bandwidth_item(spec: LinkSpec, config, signing: bool) -> Item:
    """What the mission keeps on the link (setpoints, forwarded poses, heartbeats, the requested
    streams: ``gcs.io.bandwidth``) against what the link carries; a network link always does.
    The same rule and rates as ``gcs run``'s refusal (``CONTROL_RATE_HZ`` setpoints), so the two
    never disagree on a link."""
    problem = bandwidth_problem(config, link_kind(spec), spec.baud, signing=signing)
    if problem is not None:
        return Item("bandwidth", False, problem, "a faster link, or lower the rates named")
    need = sum(f.bytes_per_s for f in flows(config.extnav, signing, CONTROL_RATE_HZ))
    where = f"{spec.baud} baud carries about {capacity_bytes_per_s('serial', spec.baud):.0f} B/s" if spec.baud \
        else f"a {spec.kind} link"
    return Item("bandwidth", True, f"{need:.0f} B/s needed; {where}")


VISO_MAVLINK = 1     # AP_VisualOdom: VISO_TYPE 1 takes VISION_POSITION_ESTIMATE over MAVLink; 0 ignores them


def extnav_item(extnav, params) -> Item:
    """Whether the autopilot takes the poses the ground station forwards (mission ``extnav``):
    with ArduPilot's default VISO_TYPE 0 every VISION_POSITION_ESTIMATE is ignored, silently. The
    flight itself flies on the ground station's own estimate; the vehicle's EKF needs them for
    what it does on its own (its GUID_TIMEOUT hold, a failsafe's descent)."""
    if not extnav.enabled:
        return Item("external navigation", True, "not forwarded (the mission's extnav.enabled is false)")
    viso = params.get("VISO_TYPE")
    if viso is None:
        return Item("external navigation", False, "VISO_TYPE unread", "the link and the PARAM_VALUE answer first")
    if int(viso) != VISO_MAVLINK:
        return Item("external navigation", False, f"VISO_TYPE {int(viso)}: the autopilot ignores the forwarded poses",
                    "set VISO_TYPE 1 (MAVLink) and EK3_SRC1_POSXY, EK3_SRC1_POSZ, EK3_SRC1_YAW 6 (ExternalNav), then "
                    "reboot the autopilot (docs/real-lab.md)")
    return Item("external navigation", True, f"VISO_TYPE {VISO_MAVLINK}: forwarded at {extnav.rate_hz:g} Hz")


def link_kind(spec: LinkSpec) -> str:
    """The bandwidth model's kind of a parsed link: serial, or a network link (udp, tcp)."""
    return "serial" if spec.kind == "serial" else "tcp" if spec.kind.startswith("tcp") else "udp"


class MocapTap:
    """The mocap source as the runner sees it, with each pose's capture and receive times kept
    per rigid body (the rate and latency items)."""

    def __init__(self, source):
        self._source = source
        self.rate = {"heli": RateWindow(), "pad": RateWindow()}
        self.delays: dict[str, list[tuple[float, float]]] = {"heli": [], "pad": []}   # (t_rx, t_rx - t_capture)
        self.last_rx: dict[str, float] = {}

    def __getattr__(self, name):          # fileno, close, port, received, bad: the source's own
        return getattr(self._source, name)

    def poll(self, now_s: float):
        out = self._source.poll(now_s)
        for s in out:
            if s.body in self.rate:
                self.rate[s.body].received(s.t_rx_s)
                d = self.delays[s.body]
                d.append((s.t_rx_s, s.t_rx_s - s.t_s))
                while d and s.t_rx_s - d[0][0] > WINDOW_S:
                    del d[0]
                self.last_rx[s.body] = s.t_rx_s
        return out


def checklist(runner, tap: MocapTap, now: float, interlock, inp) -> tuple[Item, ...]:
    """Every item, from the runner's state now and the tick's sequencer ``Inputs`` (built once a
    tick: building them steps the impact detector); ``interlock``: the interlock-low command's
    ``CommandResult``, or None while it is unanswered."""
    link, v, c, cfg = runner.link, runner.vehicle, runner.config, runner.cfg
    items = []
    where = f"{link.spec.kind} {link.peer}"
    if inp.link_ok:
        rtt = f", command round trip {1e3 * link.rtt_s:.0f} ms" if link.rtt_s is not None else ""
        items.append(Item("link", True, f"{where}: vehicle {v.sysid} heartbeat, {link.rx_count} messages in, "
                                        f"{link.bad_packets} bad{rtt}"))
    else:
        items.append(Item("link", False, f"{where}: no vehicle heartbeat",
                          "check the URI (and the baud rate of a serial link), the radio or cable, and that the "
                          "vehicle is powered"))
    for s in link.streams.streams:
        if not s.checked:
            continue
        hz = link.streams.rate_hz(s.name, now)
        low = f"{s.name} {hz:.1f} Hz of {s.rate_hz:g} Hz" in inp.streams_missing
        items.append(Item(f"stream {s.name}", inp.link_ok and not low, f"{hz:.1f} Hz of {s.rate_hz:g} Hz ({s.why})",
                          f"the vehicle does not send {s.name} as asked (MAV_CMD_SET_MESSAGE_INTERVAL): check its "
                          f"SRn_/MAVn stream settings and the link's bandwidth" if inp.link_ok else "the link first"))
    wanted = len(c.vehicle_params) + len(c.vehicle_bits) + len(c.vehicle_checks)
    probs = param_problems(v.params, v.param_types, c.vehicle_params, c.vehicle_bits, c.vehicle_checks)
    if not probs and inp.link_ok:
        items.append(Item("parameters", True, f"{len(c.vehicle_params)} written and read back, {len(c.vehicle_bits)} "
                                              f"bitmask(s) set, {len(c.vehicle_checks)} read and in range"))
    elif not inp.link_ok:
        items.append(Item("parameters", False, f"{wanted} not read: no link", "the link first"))
    for p in probs if inp.link_ok else ():
        what, _, fix = p.partition(": ")
        items.append(Item(f"parameter {what.split()[0]}", False, what, fix))
    if interlock is not None and interlock.accepted and not v.armed:
        items.append(Item("interlock", True, "motor interlock low (accepted), vehicle disarmed"))
    elif v.armed:
        items.append(Item("interlock", False, "the vehicle is ARMED", "disarm it before the check and the flight"))
    else:
        got = "unanswered" if interlock is None else interlock.text
        items.append(Item("interlock", False, f"motor interlock low: {got}",
                          "check the autopilot takes MAV_CMD_DO_AUX_FUNCTION 32 (H_RSC_MODE, RC8_OPTION 32)"))
    heli_hz, pad_hz = tap.rate["heli"].rate_hz(now), tap.rate["pad"].rate_hz(now)
    items.append(Item("mocap heli", inp.est_fresh and inp.mocap_rate_ok,
                      f"{heli_hz:.0f} Hz (at least {c.mocap_min_rate_hz:g} Hz)" if inp.est_fresh else
                      "no helicopter pose", "check the mocap system tracks rigid body 'heli' (id 1) and sends to "
                                            "this ground station (--mocap)"))
    spread = _spread_ms(tap.delays["heli"])
    limit_ms = 1e3 * 1.5 / c.mocap_min_rate_hz      # the coasting threshold: a pose later than this is coasted
    items.append(Item("mocap latency", spread is not None and spread <= limit_ms,
                      "no poses" if spread is None else
                      f"arrival jitter {spread:.1f} ms (receive minus capture time, p95 less min; at most "
                      f"{limit_ms:.0f} ms); the absolute latency needs a clock both ends share",
                      "a busy network or mocap host: poses arrive late and the estimator coasts"))
    if cfg.has_pad:
        fresh = "pad" in tap.last_rx and now - tap.last_rx["pad"] <= 1.0
        items.append(Item("mocap pad", fresh and runner.pad is not None,
                          f"{pad_hz:.0f} Hz" if fresh else "no pad pose in the last second",
                          "check the mocap system tracks rigid body 'pad' (id 2)"))
        if runner.pad is not None:
            why = pad_problem(runner.pad, cfg)
            frame = runner.config.frame            # the runner measures in the approach frame
            p = frame.vec_out(runner.pad.center_ned_m)
            at = (f"at N {p[0]:.2f} E {p[1]:.2f} D {p[2]:.2f} m, pitch {_deg(runner.pad.pitch_rad):.1f} deg, "
                  f"heading {_deg(frame.yaw_out(runner.pad.heading_rad)):.1f} deg")
            items.append(Item("pad pose", why is None, at + ("" if why is None else f": {why}"),
                              "move the pad to its survey, or survey it again (the mission's pad section)"))
        else:
            items.append(Item("pad pose", False, "not measured", "the pad's mocap first"))
    else:
        items.append(Item("pad", True, "none in this mission"))
    if v.battery_v is None:
        items.append(Item("battery", False, "not reported", "the SYS_STATUS stream first"))
    else:
        items.append(Item("battery", v.battery_v >= c.battery_reserve_v,
                          f"{v.battery_v:.2f} V (reserve {c.battery_reserve_v:g} V)"
                          + ("" if v.battery_pct is None or v.battery_pct < 0 else f", {v.battery_pct} %"),
                          "charge or change the battery"))
    items.append(extnav_item(runner.config.extnav, v.params))
    items.append(bandwidth_item(link.spec, runner.config, link.signing))
    return tuple(items)


def _deg(rad: float) -> float:
    return rad * 57.29577951308232


def _spread_ms(delays: list[tuple[float, float]]) -> float | None:
    """How much later than the earliest the poses of the last window arrived (p95 less min), ms."""
    if len(delays) < 5:
        return None
    d = sorted(x for _, x in delays)
    return 1e3 * (d[int(0.95 * (len(d) - 1))] - d[0])


class Check:
    """The check's tick, given to ``Runner.loop``: the sequencer's PREFLIGHT for the requests
    (filtered to ``ALLOWED``), one interlock LOW once the vehicle is heard, the checklist."""

    def __init__(self, runner, tap: MocapTap, timeout_s: float):
        self.runner, self.tap, self.timeout_s = runner, tap, timeout_s
        self.seq = SeqState()
        self.t0: float | None = None
        self.t_asked: float | None = None
        self.items: tuple[Item, ...] = ()
        self.finished = False
        self.interlock_sent = False
        self.t_viso: float | None = None

    def _interlock(self):
        r = self.runner.vehicle.commands.get("INTERLOCK_LOW")
        return r if self.interlock_sent else None

    def tick(self, now: float, dt: float, gap_s=None, late=False) -> None:
        r = self.runner
        if self.t0 is None:
            self.t0 = now
        r._follow_param_reads()
        inp = replace(r._inputs(now, dt, False), guided=False)   # never GUIDED: the sequencer stays in PREFLIGHT
        seq, out = step(self.seq, inp, r.cfg)
        if seq.phase is Phase.PREFLIGHT:
            self.seq = seq
        # An armed vehicle (a helicopter in the air, or one someone else is flying) is only
        # listened to: no parameter write and no interlock command, which would stop its rotor.
        # Only a heartbeat that says disarmed lets them out; the checklist fails "the vehicle is ARMED".
        disarmed = r.vehicle.heartbeat_t_s is not None and not r.vehicle.armed
        r._requests([q for q in out.requests if q in (ALLOWED if disarmed else LISTEN_ONLY)], now)
        if out.requests and self.t_asked is None:
            self.t_asked = now
        if disarmed and r.link.vehicle_seen and not self.interlock_sent:
            r.link.motor_interlock(False, now)
            self.interlock_sent = True
        if (r.link.vehicle_seen and "VISO_TYPE" not in r.vehicle.params
                and (self.t_viso is None or now - self.t_viso >= 1.0)):
            r.link.param_read("VISO_TYPE")             # a read only: asked again each second until answered
            self.t_viso = now
        r.link.service(now)
        self.items = checklist(r, self.tap, now, self._interlock(), inp)
        settled = self.t_asked is not None and now - self.t_asked >= SETTLE_S
        if (settled and all(i.ok for i in self.items)) or now - self.t0 >= self.timeout_s:
            self.finished = True

    def done(self) -> bool:
        return self.finished

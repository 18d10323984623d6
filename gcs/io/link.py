"""The ground station's MAVLink link to the vehicle (pymavlink): heartbeats, commands with
ACK and retries (their bookkeeping is ``gcs.io.commands``), SET_ATTITUDE_TARGET out, and the
vehicle's messages in as typed events (``gcs.io.vehicle_events``): no pymavlink type leaves
this module. No wall clock: time is passed in by the runner.

The link's bytes go over one of ``contract.links``' transports, named by the URI (UDP, TCP or a
serial line); this module only encodes and decodes (``contract.transport.Receiver``, told
whether the transport is a stream)."""
from __future__ import annotations

from contract.links import LinkSpec, open_transport, parse_link
from contract.ids import (AUTOPILOT_COMPID, AUX_SWITCH_HIGH, AUX_SWITCH_LOW, FORCE_DISARM_MAGIC, GCS_COMPID,
                          GCS_SYSID, MOTOR_INTERLOCK_AUX, RATE_IGNORE_BITS, VEHICLE_SYSID)
from contract.mav import mavlink
from contract.signing import Verifier, enable_signing
from contract.transport import Receiver
from gcs.estimation.extnav import GlobalOrigin, VisionPose
from gcs.io.clock import unix_time_s
from gcs.io.commands import CommandBook, Copy
from gcs.io.streams import STREAMS, Stream, StreamMonitor
from gcs.io.vehicle_events import (AttitudeTarget, Battery, CommandAck, CommandResult, GlobalOrigin, Heartbeat,
                                   LandedState, ParamValue, Rpm, StatusText, Telemetry, VehicleEvent)


def _text(v) -> str:
    return (v if isinstance(v, str) else v.decode(errors="replace")).rstrip("\x00")


def vehicle_event(m) -> VehicleEvent:
    """The typed event one pymavlink message from the vehicle carries."""
    kind = m.get_type()
    if kind == "HEARTBEAT":
        return Heartbeat(m.get_srcSystem(), m.get_srcComponent(), int(m.custom_mode),
                         bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED))
    if kind == "COMMAND_ACK":
        return CommandAck(int(m.command), int(m.result), int(m.target_system), int(m.target_component),
                          m.get_srcComponent())
    if kind == "STATUSTEXT":
        return StatusText(int(m.severity), _text(m.text))
    if kind == "EXTENDED_SYS_STATE":
        return LandedState(int(m.landed_state))
    if kind == "RPM":
        return Rpm(float(m.rpm1))
    if kind == "SYS_STATUS":
        return Battery(m.voltage_battery / 1000.0, int(m.battery_remaining))
    if kind == "PARAM_VALUE":
        return ParamValue(_text(m.param_id), float(m.param_value), int(m.param_type))
    if kind == "ATTITUDE_TARGET":
        return AttitudeTarget(tuple(float(v) for v in m.q), float(m.thrust))
    if kind == "GPS_GLOBAL_ORIGIN":
        return GlobalOrigin(int(m.latitude), int(m.longitude), int(m.altitude))
    return Telemetry(kind)


class VehicleLink:
    RETRY_S = CommandBook.RETRY_S
    MAX_TRIES = CommandBook.MAX_TRIES

    def __init__(self, uri: str, target_system: int = VEHICLE_SYSID, signing_key: bytes | None = None):
        """Opens the link ``uri`` names (``contract.links``): ValueError for a URI that is not
        one, OSError for a link that cannot be opened."""
        self.spec: LinkSpec = parse_link(uri)
        self.conn = open_transport(self.spec)             # bytes in and out
        self.mav: mavlink.MAVLink = mavlink.MAVLink(self.conn, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        verifier = None
        self.signing = signing_key is not None        # frames carry a 13-byte signature (bandwidth)
        if signing_key is not None:
            enable_signing(self.mav, signing_key, unix_time_s)
            verifier = Verifier(signing_key, unix_time_s)
        self._rx = Receiver(verifier, stream=self.spec.stream)
        self.target = target_system
        self.sysid = GCS_SYSID
        self.vehicle_seen = False
        self.commands = CommandBook()                      # every COMMAND_LONG, its ACKs and its result
        self._results: list[CommandResult] = []            # settled outside poll, handed out by the next one
        self.streams = StreamMonitor()
        self.foreign = 0
        self.rx_count = 0
        self.rx_from_vehicle = 0
        self.tx_count = 0
        self._last_hb_sent = -1e9
        self.on_frame = None          # callback(msgbuf: bytes) for every frame in or out (the tlog)

    @property
    def rtt_s(self) -> float | None:
        """The last command round trip (copy sent to its ACK), s."""
        return self.commands.rtt_s

    @property
    def local_port(self) -> int:
        """A UDP or TCP link's own port (0 for a serial line)."""
        return getattr(self.conn, "local_port", 0)

    @property
    def peer(self) -> str:
        """The vehicle's address (host:port, or the serial device and its baud), if known."""
        if self.spec.kind == "serial":
            return str(self.spec)
        addr = next(iter(getattr(self.conn, "peers", ())), None) or getattr(self.conn, "peer", None)
        return f"{addr[0]}:{addr[1]}" if addr else "?"

    @property
    def baud(self) -> int | None:
        """A serial line's rate in bit/s (None on UDP and TCP): what the bandwidth check needs."""
        return self.spec.baud

    def fileno(self) -> int:
        return self.conn.fileno()

    @property
    def bad_packets(self) -> int:
        """Datagrams or frames dropped as garbage, or for failing the signature check."""
        return self._rx.bad + self._rx.rejected

    @property
    def link_errors(self) -> int:
        """Breaks of the transport itself (a TCP peer gone, a serial device lost), each survived."""
        return self.conn.errors

    @property
    def tx_dropped(self) -> int:
        """Frames not sent because a stream link was still busy with the one before."""
        return self.conn.dropped

    # ---------------------------------------------------------------- receive
    def poll(self, now_s: float, max_datagrams: int = 5000) -> list[VehicleEvent]:
        """Every message from the vehicle available now, as events, in order of arrival, each
        ``CommandAck`` followed by the ``CommandResult`` it settles; results settled since the
        last poll (unanswered after the last try) come first. Traffic from other systems is
        counted in ``foreign`` and dropped."""
        events: list[VehicleEvent] = list(self._results)
        self._results = []
        for m in self._rx.drain(lambda: self.conn.recv(4096), max_datagrams):
            if m.get_srcSystem() != self.target:
                self.foreign += 1
                continue
            self.rx_count += 1
            if m.get_srcComponent() == AUTOPILOT_COMPID:
                self.rx_from_vehicle += 1      # the autopilot's own messages (lockstep accounting)
            if self.on_frame:
                self.on_frame(m.get_msgbuf())
            self.streams.received(m.get_type(), now_s)
            ev = vehicle_event(m)
            events.append(ev)
            events += self._handle(ev, now_s)
        return events

    def _handle(self, ev: VehicleEvent, now_s: float) -> list[CommandResult]:
        """The link's own bookkeeping: a new vehicle is answered at once, ACKs go to the command
        book (which may let the next command of that id go). Returns the results settled."""
        if isinstance(ev, Heartbeat) and ev.component == AUTOPILOT_COMPID and not self.vehicle_seen:
            self.vehicle_seen = True
            self._last_hb_sent = -1e9
        elif isinstance(ev, CommandAck):
            copies, results = self.commands.ack(ev, now_s)
            self._send_copies(copies)
            return results
        return []

    # ---------------------------------------------------------------- send
    # What this link's streams and setpoints need against what it carries (``self.baud``; None on
    # a network link) is checked where a flight's rates are known, before arming:
    # ``gcs.io.bandwidth.bandwidth_problem``, called by ``gcs run`` and ``gcs check``. Nothing here
    # throttles: a stream link that cannot keep up drops whole frames (``tx_dropped``).

    def _send(self, msg) -> None:
        try:
            self.mav.send(msg)
            self.tx_count += 1
        except OSError:
            return
        if self.on_frame:
            self.on_frame(msg.get_msgbuf())

    def service(self, now_s: float) -> None:
        """Heartbeat at 1 Hz and command retries; call once per tick."""
        if now_s - self._last_hb_sent >= 1.0:
            self._last_hb_sent = now_s
            self._send(self.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                                 mavlink.MAV_STATE_ACTIVE))
        copies, results = self.commands.due(now_s)
        self._send_copies(copies)
        self._results += results

    def _send_copies(self, copies: list[Copy]) -> None:
        for c in copies:
            self._send(self.mav.command_long_encode(self.target, AUTOPILOT_COMPID, c.command, c.confirmation,
                                                    *c.params))

    def command(self, cmd: int, params: tuple, now_s: float, urgent: bool = False) -> None:
        """COMMAND_LONG with retries until its own COMMAND_ACK, one instance per command id at a
        time (``gcs.io.commands``); the result arrives as a ``CommandResult`` event."""
        copies, results = self.commands.request(cmd, params, now_s, urgent)
        self._send_copies(copies)
        self._results += results

    def request_streams(self, now_s: float, streams: tuple[Stream, ...] = STREAMS) -> None:
        """``MAV_CMD_SET_MESSAGE_INTERVAL`` for each stream (param1 message id, param2 interval in us),
        one at a time through the command retries, in order; each result is a ``CommandResult``
        of kind ``SET_MESSAGE_INTERVAL <name>``."""
        for s in streams:
            msg_id = getattr(mavlink, f"MAVLINK_MSG_ID_{s.name}")
            self.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (msg_id, round(1e6 / s.rate_hz)), now_s)

    def set_mode(self, mode: int, now_s: float) -> None:
        self.command(mavlink.MAV_CMD_DO_SET_MODE, (mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode), now_s)

    def arm(self, arm: bool, now_s: float, force: bool = False) -> None:
        """Arm or disarm; a force-disarm (param2 21196) is an emergency and does not wait behind a
        plain DISARM in flight. An accepted ACK is not the state: the vehicle's HEARTBEAT is."""
        self.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0 if arm else 0.0, float(FORCE_DISARM_MAGIC) if force else 0.0),
                     now_s, urgent=force and not arm)

    def motor_interlock(self, high: bool, now_s: float) -> None:
        """ArduPilot heli motor interlock, aux function 32 (same as RC8 high/low)."""
        self.command(mavlink.MAV_CMD_DO_AUX_FUNCTION, (float(MOTOR_INTERLOCK_AUX), float(AUX_SWITCH_HIGH if high else AUX_SWITCH_LOW)), now_s)

    def attitude_target(self, time_boot_ms: int, q_wxyz, thrust: float) -> None:
        self._send(self.mav.set_attitude_target_encode(
            time_boot_ms & 0xFFFFFFFF, self.target, AUTOPILOT_COMPID, RATE_IGNORE_BITS, [float(v) for v in q_wxyz],
            0.0, 0.0, 0.0, float(thrust)))

    def param_set(self, name: str, value: float, param_type: int = mavlink.MAV_PARAM_TYPE_REAL32) -> None:
        """PARAM_SET (the value as a float, as MAVLink carries every type; ``param_type`` the
        parameter's own type once the vehicle has reported it); the vehicle answers with
        PARAM_VALUE (a ``ParamValue`` event)."""
        self._send(self.mav.param_set_encode(self.target, AUTOPILOT_COMPID, name.encode(), float(value),
                                             int(param_type)))

    def param_read(self, name: str) -> None:
        """PARAM_REQUEST_READ by name; the vehicle answers with PARAM_VALUE."""
        self._send(self.mav.param_request_read_encode(self.target, AUTOPILOT_COMPID, name.encode(), -1))

    # ---------------------------------------------------------------- external navigation
    def send_extnav(self, msgs: tuple[GlobalOrigin | VisionPose, ...]) -> None:
        """The pose forwarded to the autopilot's estimator (``gcs.estimation.extnav``):
        VISION_POSITION_ESTIMATE (usec, NED position, Euler angles, 21-float covariance, reset
        counter) and, once, SET_GPS_GLOBAL_ORIGIN (degE7, degE7, mm)."""
        for m in msgs:
            if isinstance(m, VisionPose):
                self._send(self.mav.vision_position_estimate_encode(
                    m.usec, *m.pos_ned_m, *m.euler_rad, list(m.covariance), m.reset_counter))
            else:
                self._send(self.mav.set_gps_global_origin_encode(
                    self.target, round(m.lat_deg * 1e7), round(m.lon_deg * 1e7), round(m.alt_m * 1000.0)))

    def close(self) -> None:
        self.conn.close()

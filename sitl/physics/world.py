"""The simulated world: JSBSim vehicle, rotor model, pad contact, ground strikes, battery.

``World.step(controls, rotor_running)`` advances one physics step (1 ms). Everything the
vehicle side and the mocap emulator need is read from ``World.truth`` and the event list.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace

import numpy as np

from sitl.physics.fdm import Fdm, Truth
from sitl.physics.pad import (PAD_DEPTH_M, BondLimits, ContactParams, PadGeometry, TouchdownState, bond_verdict,
                      pad_contacts, touchdown_state)
from sitl.physics.rotor import RotorControls, RotorState, ground_effect_ratio, rotor_step
from sitl.physics.servo import Swashplate, TailServo
from sitl.physics.wind import Wind
from sitl.physics.airframe import SKIDS, HeliParams


class Verdict(str, enum.Enum):
    """The SITL's own view of the vehicle's fate."""
    FLYING = "flying"
    LANDED = "landed"
    BONDED = "bonded"
    CRASHED = "crashed"


@dataclass(frozen=True, slots=True)
class Event:
    t_s: float
    kind: str      # "pad_contact", "bounce", "bonded", "crash", "ground_contact", "liftoff"
    text: str


@dataclass(frozen=True, slots=True)
class Battery:
    """3S LiPo-like pack: open-circuit voltage falls with charge used, sags with current."""
    capacity_mah: float = 2200.0
    cells: int = 3
    internal_resistance_ohm: float = 0.03
    used_mah: float = 0.0
    voltage_v: float = 12.6
    current_a: float = 0.0

    def step(self, power_w: float, dt_s: float) -> "Battery":
        frac = max(0.0, 1.0 - self.used_mah / self.capacity_mah)
        ocv = self.cells * (3.5 + 0.7 * frac)
        current = power_w / max(ocv, 1.0) / 0.8  # 80 % motor + ESC efficiency, estimate
        used = self.used_mah + current * dt_s / 3.6
        return Battery(self.capacity_mah, self.cells, self.internal_resistance_ohm, used,
                       ocv - current * self.internal_resistance_ohm, current)

    @property
    def remaining_pct(self) -> int:
        return int(max(0.0, 100.0 * (1.0 - self.used_mah / self.capacity_mah)))


@dataclass(slots=True)
class Touch:
    """One pad touch: from its first contact until contact is lost (docs/model.md, "Bond rule")."""
    t0_s: float
    first: TouchdownState
    why_not: list[str]          # first-contact reasons against a bond (final)
    decided: bool = False       # bonded, or failed for good


class World:
    def __init__(self, params: HeliParams, pad: PadGeometry | None, start_ned_m=(0.0, 0.0, 0.0),
                 yaw_rad: float = 0.0, dt_s: float = 0.001,
                 bond: BondLimits = BondLimits(), contact: ContactParams | None = None,
                 wind: Wind | None = None):
        self.p = params
        self.pad = pad
        self.bond_limits = bond
        self.contact_params = ContactParams.from_airframe(params) if contact is None else contact
        self.wind = wind
        start = np.array(start_ned_m, dtype=float)
        weight_compression_m = params.mass_kg * 9.80665 / (4 * params.contact_spring_n_m)   # skid springs
        skid_below_cg_m = params.structure_points_frd_m()["SKID_LF"][2]
        start[2] = min(start[2], 0.0) - skid_below_cg_m + weight_compression_m
        self.fdm = Fdm(params, dt_s=dt_s, start_ned_m=start, yaw_rad=yaw_rad)
        self.dt_s = dt_s
        self.rotor = RotorState()
        self.battery = Battery()
        self.points = params.structure_points_frd_m()
        self.truth: Truth = self.fdm.truth()
        self.verdict = Verdict.LANDED
        self.events: list[Event] = []
        self.touchdown: TouchdownState | None = None       # the bonding touch's first contact (else the last touch's)
        self.first_contact: TouchdownState | None = None   # the first touch's first contact
        self.bounces = 0
        self.bonded_at_s: float | None = None
        self._touch: Touch | None = None
        self.swash = Swashplate(params, dt_s, params.collective_for_thrust(0.0))
        self.tail_servo = TailServo(params, dt_s)
        self._hub_frd_t = tuple(params.hub_frd_m.tolist())     # the rotor hub from the CG, FRD
        # the pad as float triples (centre, normal, upslope) and half its size, for the per-step tests
        self._pad_frame = None if pad is None else (tuple(pad.center_ned_m.tolist()), tuple(pad.normal_ned.tolist()),
                                                    tuple(pad.upslope_ned.tolist()), tuple(pad.lateral_ned.tolist()),
                                                    0.5 * pad.size_m)
        self._reach_m = max(float(np.linalg.norm(r)) for r in self.points.values())   # the farthest body point
        self._on_ground = True
        self.disturbance_ned_n: np.ndarray | None = None   # injected gusts
        self.thrust_n = 0.0

    def _event(self, kind: str, text: str) -> None:
        self.events.append(Event(self.truth.t_s, kind, text))

    @property
    def bonded(self) -> bool:
        return self.verdict is Verdict.BONDED

    @property
    def on_ground(self) -> bool:
        return self._on_ground or self.bonded

    def ground_effect(self, tr: Truth) -> float:
        """T_IGE / T_OGE: the hub's distance along the rotor axis (body +z) to the floor and, if
        the axis meets the plate inside its square, to the pad; the nearer gives more effect.
        Plain floats: it runs every physics step."""
        (r00, r01, zx), (r10, r11, zy), (r20, r21, zz) = tr.dcm_ned_from_frd.tolist()   # column 3: body z, NED
        px, py, pz = tr.pos_ned_m.tolist()
        bx, by, bz = self._hub_frd_t
        hx = px + (r00 * bx + r01 * by + zx * bz)               # the hub, NED
        hy = py + (r10 * bx + r11 * by + zy * bz)
        hz = pz + (r20 * bx + r21 * by + zz * bz)
        dist = math.inf
        if zz > 0.1:                                          # the floor, NED z = 0
            dist = -hz / zz
        pad = self._pad_frame
        if pad is not None:
            (cx, cy, cz), (nx, ny, nz), (ux, uy, uz), (lx, ly, lz), half = pad
            closing = -(nx * zx + ny * zy + nz * zz)
            if closing > 0.1:
                dx, dy, dz = hx - cx, hy - cy, hz - cz
                s = (dx * nx + dy * ny + dz * nz) / closing
                if 0.0 < s < dist:
                    ax, ay, az = dx + s * zx, dy + s * zy, dz + s * zz       # where the axis meets the plane
                    if abs(ax * ux + ay * uy + az * uz) <= half and abs(ax * lx + ay * ly + az * lz) <= half:
                        dist = s
        if not dist > 0.0:
            return 1.0
        return ground_effect_ratio(dist, self.p.rotor_radius_m, self.p.ground_effect_gain)

    def _near_pad(self, tr: Truth) -> bool:
        """Could any body point touch the plate? False when the CG is farther from the plate's
        plane, or from its square, than the body's reach (``_reach_m``): then ``pad_contacts``
        would find nothing, and is not called."""
        (cx, cy, cz), (nx, ny, nz), (ux, uy, uz), (lx, ly, lz), half = self._pad_frame
        px, py, pz = tr.pos_ned_m.tolist()
        dx, dy, dz = px - cx, py - cy, pz - cz
        reach = self._reach_m
        h = dx * nx + dy * ny + dz * nz
        return (-reach - PAD_DEPTH_M < h < reach and abs(dx * ux + dy * uy + dz * uz) < half + reach
                and abs(dx * lx + dy * ly + dz * lz) < half + reach)

    def step(self, controls: RotorControls, rotor_running: bool) -> Truth:
        tr = self.truth
        vel_air_ned = tr.vel_ned_m_s if self.wind is None else tr.vel_ned_m_s - self.wind.step()
        dcm = tr.dcm_ned_from_frd
        vel_frd = (vel_air_ned @ dcm).tolist()
        ge = self.ground_effect(tr) if self.p.ground_effect_gain else 1.0
        self.rotor, wrench = rotor_step(self.rotor, self.swash.step(controls), tr.omega_frd_rad_s.tolist(), vel_frd,
                                        rotor_running, self.p, self.dt_s, ge, self.tail_servo)
        self.thrust_n = wrench.thrust_n
        self.battery = self.battery.step(wrench.power_w + 3.0, self.dt_s)
        force, moment = wrench.force_frd_n, wrench.moment_frd_nm
        if self.disturbance_ned_n is not None and not self.bonded:
            force = dcm.T @ self.disturbance_ned_n + force
        if (self.verdict is not Verdict.CRASHED and self.pad is not None and not self.bonded
                and (self._near_pad(tr) or self._touch is not None)):
            f_pad, m_pad, contacts = pad_contacts(self.pad, tr.pos_ned_m, tr.vel_ned_m_s, dcm,
                                                  tr.omega_frd_rad_s, self.points, self.contact_params)
            force = f_pad + force
            moment = m_pad + moment
            self._pad_contact_logic(tr, contacts)
        self.fdm.set_wrench(force, moment)
        self.fdm.step()
        self.truth = self.fdm.truth()
        self._ground_logic(rotor_running)
        return self.truth

    def _pad_contact_logic(self, tr: Truth, contacts) -> None:
        """The Velcro verdict, once per touch: a touch begins at its first contact; the first
        contact's state is judged at once, and the skids must seat within the engagement
        window; the decision is final for the touch. Losing contact without a bond is a bounce;
        the next contact is a new touch (docs/model.md, "Bond rule")."""
        touch, lim = self._touch, self.bond_limits
        if not contacts:
            if touch is not None:
                self._touch = None
                self.bounces += 1
                self._event("bounce", f"pad contact lost (bounce {self.bounces})")
            return
        strikes = [c.name for c in contacts if c.name not in SKIDS]
        td = touchdown_state(self.pad, tr.pos_ned_m, tr.vel_ned_m_s, tr.dcm_ned_from_frd,
                             tr.omega_frd_rad_s, contacts, SKIDS)
        if touch is None:
            touch = self._touch = Touch(tr.t_s, td, bond_verdict(td, lim, seated=True))
            self.touchdown = td
            if self.first_contact is None:
                self.first_contact = td
            self._event("pad_contact",
                        f"pad contact: vn {td.normal_speed_m_s:.2f} vt {td.tangential_speed_m_s:.2f} m/s "
                        f"align {math.degrees(td.alignment_rad):.1f} deg")
        if strikes:
            self._crash(f"{strikes[0].lower()} strike on pad")
            return
        if touch.first.normal_speed_m_s > self.contact_params.crash_normal_speed_m_s:
            self._crash(f"hard impact on pad {touch.first.normal_speed_m_s:.2f} m/s")
            return
        if touch.decided:
            return
        if touch.why_not:
            touch.decided = True
            self._event("no_bond", "no bond: " + ", ".join(touch.why_not))
            return
        if td.skids_in_contact >= lim.skids_in_contact:
            touch.decided = True
            self.verdict = Verdict.BONDED
            self.bonded_at_s = tr.t_s
            self.touchdown = replace(td, normal_speed_m_s=touch.first.normal_speed_m_s)
            self.fdm.set_hold_down(True)
            self._event("bonded", f"velcro bond at pad ({td.pos_pad_m[0]:+.2f}, {td.pos_pad_m[1]:+.2f}) m, "
                                  f"align {math.degrees(td.alignment_rad):.1f} deg, "
                                  f"{tr.t_s - touch.t0_s:.3f} s after contact")
        elif tr.t_s - touch.t0_s > lim.engagement_window_s:
            touch.decided = True
            self._event("no_bond", "no bond: " + ", ".join(bond_verdict(touch.first, lim, seated=False)))

    def _crash(self, why: str) -> None:
        if self.verdict is not Verdict.CRASHED:
            self.verdict = Verdict.CRASHED
            self._event("crash", why)

    def _ground_logic(self, rotor_running: bool) -> None:
        touching = self.fdm.contacts_on_ground()
        on = bool(touching)
        strikes = [n for n in touching if n not in SKIDS]
        if strikes and self.verdict is not Verdict.CRASHED:
            self._crash(f"{strikes[0].lower()} strike on ground")
        if on and not self._on_ground:
            vd = float(self.truth.vel_ned_m_s[2])
            self._event("ground_contact", f"ground contact at {vd:.2f} m/s")
            if vd > self.contact_params.crash_normal_speed_m_s:
                self._crash(f"hard ground impact {vd:.2f} m/s")
        if not on and self._on_ground:
            self._event("liftoff", "liftoff")
        self._on_ground = on
        if self.verdict is Verdict.FLYING and on and not rotor_running:
            self.verdict = Verdict.LANDED
        elif self.verdict is Verdict.LANDED and not on:
            self.verdict = Verdict.FLYING

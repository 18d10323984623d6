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
from sitl.physics.pad import (BondLimits, ContactParams, PadGeometry, TouchdownState, bond_verdict,
                      pad_contacts, touchdown_state)
from sitl.physics.rotor import RotorControls, RotorState, rotor_step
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
        return replace(self, used_mah=used, voltage_v=ocv - current * self.internal_resistance_ohm,
                       current_a=current)

    @property
    def remaining_pct(self) -> int:
        return int(max(0.0, 100.0 * (1.0 - self.used_mah / self.capacity_mah)))


class World:
    def __init__(self, params: HeliParams, pad: PadGeometry | None, start_ned_m=(0.0, 0.0, 0.0),
                 yaw_rad: float = 0.0, dt_s: float = 0.001,
                 bond: BondLimits = BondLimits(), contact: ContactParams = ContactParams()):
        self.p = params
        self.pad = pad
        self.bond_limits = bond
        self.contact_params = contact
        start = np.array(start_ned_m, dtype=float)
        weight_compression_m = params.mass_kg * 9.80665 / (4 * params.contact_spring_n_m)   # skid springs
        start[2] = min(start[2], 0.0) - params.skid_depth_m + weight_compression_m
        self.fdm = Fdm(params, dt_s=dt_s, start_ned_m=start, yaw_rad=yaw_rad)
        self.dt_s = dt_s
        self.rotor = RotorState()
        self.battery = Battery()
        self.points = params.structure_points_frd_m()
        self.truth: Truth = self.fdm.truth()
        self.verdict = Verdict.LANDED
        self.events: list[Event] = []
        self.touchdown: TouchdownState | None = None
        self.bonded_at_s: float | None = None
        self._in_pad_contact = False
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

    def step(self, controls: RotorControls, rotor_running: bool) -> Truth:
        tr = self.truth
        vel_frd = tr.dcm_ned_from_frd.T @ tr.vel_ned_m_s
        self.rotor, wrench = rotor_step(self.rotor, controls, tr.omega_frd_rad_s, vel_frd,
                                        rotor_running, self.p, self.dt_s)
        self.thrust_n = wrench.thrust_n
        self.battery = self.battery.step(wrench.power_w + 3.0, self.dt_s)
        force, moment = wrench.force_frd_n, wrench.moment_frd_nm
        if self.disturbance_ned_n is not None and not self.bonded:
            force = force + tr.dcm_ned_from_frd.T @ self.disturbance_ned_n
        if self.verdict is not Verdict.CRASHED and self.pad is not None and not self.bonded:
            f_pad, m_pad, contacts = pad_contacts(self.pad, tr.pos_ned_m, tr.vel_ned_m_s,
                                                  tr.dcm_ned_from_frd, tr.omega_frd_rad_s,
                                                  self.points, self.contact_params)
            force = force + f_pad
            moment = moment + m_pad
            self._pad_contact_logic(tr, contacts)
        self.fdm.set_wrench(force, moment)
        self.fdm.step()
        self.truth = self.fdm.truth()
        self._ground_logic(rotor_running)
        return self.truth

    def _pad_contact_logic(self, tr: Truth, contacts) -> None:
        if not contacts:
            if self._in_pad_contact:
                self._in_pad_contact = False
                self._event("bounce", "pad contact lost (bounce)")
            return
        strikes = [c.name for c in contacts if c.name not in SKIDS]
        td = touchdown_state(self.pad, tr.pos_ned_m, tr.vel_ned_m_s, tr.dcm_ned_from_frd,
                             tr.omega_frd_rad_s, contacts, SKIDS)
        if not self._in_pad_contact:
            self._in_pad_contact = True
            self.touchdown = td
            self._event("pad_contact",
                        f"pad contact: vn {td.normal_speed_m_s:.2f} vt {td.tangential_speed_m_s:.2f} m/s "
                        f"align {math.degrees(td.alignment_rad):.1f} deg")
        if strikes:
            self._crash(f"{strikes[0].lower()} strike on pad")
            return
        if self.touchdown.normal_speed_m_s > self.contact_params.crash_normal_speed_m_s:
            self._crash(f"hard impact on pad {self.touchdown.normal_speed_m_s:.2f} m/s")
            return
        judged = replace(td, normal_speed_m_s=self.touchdown.normal_speed_m_s)
        if not bond_verdict(judged, self.bond_limits):
            self.verdict = Verdict.BONDED
            self.bonded_at_s = tr.t_s
            self.touchdown = replace(judged, pos_pad_m=td.pos_pad_m)
            self.fdm.set_hold_down(True)
            self._event("bonded", f"velcro bond at pad ({td.pos_pad_m[0]:+.2f}, {td.pos_pad_m[1]:+.2f}) m, "
                                  f"align {math.degrees(td.alignment_rad):.1f} deg")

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

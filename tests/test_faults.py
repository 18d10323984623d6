"""The fault grammar (contract/faults.py) and the SITL's schedule (sitl/app/faults.py)."""
from __future__ import annotations

import pytest

from contract.faults import Fault, parse_fault
from sitl.app.faults import Schedule


def test_a_fault_at_a_simulation_time():
    assert parse_fault("mocap_dropout@12.5s:0.5s") == Fault("mocap_dropout", 12.5, 0.5, None)
    s = Schedule([parse_fault("mocap_dropout@12.5s:0.5s")])
    assert [s.active("mocap_dropout", t) for t in (12.4, 12.5, 12.99, 13.0)] == [False, True, True, False]


def test_a_fault_timed_from_the_lift_off_waits_for_it():
    f = parse_fault("gust@liftoff+4s:1s")
    assert f == Fault("gust", 4.0, 1.0, "liftoff")
    s = Schedule([f])
    assert not s.active("gust", 4.5)                 # no lift-off yet: nothing is active
    s.saw("ground_contact", 1.0)
    s.saw("liftoff", 10.0)
    s.saw("liftoff", 30.0)                           # a second lift-off (after a bounce) moves nothing
    assert [s.active("gust", t) for t in (13.9, 14.0, 14.99, 15.0)] == [False, True, True, False]


def test_a_one_shot_fault_from_the_lift_off_fires_once_after_it():
    s = Schedule([parse_fault("battery_low@liftoff+2s")])
    assert not s.fire_once("battery_low", 50.0)      # before any lift-off
    s.saw("liftoff", 5.0)
    assert not s.fire_once("battery_low", 6.9)
    assert s.fire_once("battery_low", 7.0)
    assert not s.fire_once("battery_low", 7.1)


@pytest.mark.parametrize("spec,reason", [
    ("gust@touchdown+4s", "unknown anchor"),
    ("gust@liftoff4s", "is not KIND@"),
    ("wind@4s", "unknown fault kind"),
])
def test_bad_fault_specs_say_why(spec, reason):
    with pytest.raises(ValueError, match=reason):
        parse_fault(spec)

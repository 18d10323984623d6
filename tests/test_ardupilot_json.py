"""``sitl ardupilot-json`` against a scripted fake of ArduPilot's side of its JSON interface
(tests/fake_ardupilot.py, written from SIM_JSON.cpp): the physics as a real separate process
(``python -m sitl ardupilot-json``) on loopback, answering servo packets as ArduPilot reads them.

What is proved: the answer's fields, units and frames (at rest on the skids the accelerometer
reads the specific force, 1 g up in FRD, the gyro nothing, the position the start); the rotor
runs only on the RSC channel and, spun up, the collective climbs the helicopter; each cyclic
and the tail turn the body the way ArduPilot's H1 mixer means them; 16- and 32-channel packets
fly the same; a repeated frame is answered again without a step; a frame count that goes back
(ArduPilot restarted) starts the world again; bad packets are dropped and counted; a silent
ArduPilot is waited for; the mocap poses go out on the mocap path; and the shipped parameter
file `sitl/ardupilot/eolo-json.parm` says what the servo map, the airframe and the vehicle file
assume.
"""
from __future__ import annotations

import json
import math
import os
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fake_ardupilot import MAGIC_16, MAGIC_32, FakeArduPilot, pwm
from procs import ROOT

RATE_HZ = 1000
G = 9.80665
START_Z_M = -0.16 + 1.3 * G / (4 * 1500.0)       # CG on the skids: skid depth less the static compression
RSC_ON, COLL_ZERO, COLL_CLIMB = 1700, 1200, 1700  # governed RSC pulse; 0.2 (zero thrust) and 0.7 collective
TAIL_TRIM = 1680                                  # about the main-rotor torque at 0.7 collective


def _start(*extra: str, mocap_port: int | None = None) -> tuple[subprocess.Popen, int]:
    cmd = [sys.executable, "-m", "sitl", "ardupilot-json", "--port", "0",
           "--mocap-out", f"127.0.0.1:{mocap_port or 9}", *extra]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=dict(os.environ, PYTHONUNBUFFERED="1"))
    line = proc.stdout.readline()
    assert "listening on" in line, line + proc.stdout.read()
    port = int(line.split("listening on ")[1].split(",")[0].rsplit(":", 1)[1])
    return proc, port


def _stop(proc: subprocess.Popen) -> str:
    if proc.poll() is None:
        proc.terminate()
    out, _ = proc.communicate(timeout=20)
    return out


@pytest.fixture(scope="module")
def physics():
    """One physics process for the module, in a world with a pad (its mocap poses too); each
    test starts ArduPilot again (frame count 0), which starts the world again."""
    mocap = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    mocap.bind(("127.0.0.1", 0))
    proc, port = _start("--world", "worlds/slope60.yaml", mocap_port=mocap.getsockname()[1])
    yield port, mocap
    _stop(proc)
    mocap.close()


@pytest.fixture
def ardupilot(physics):
    ap = FakeArduPilot(physics[0], rate_hz=RATE_HZ)
    yield ap
    ap.close()


def test_the_answer_is_one_line_between_newlines_that_ardupilots_reader_takes(ardupilot):
    ardupilot.send_raw(ardupilot.packet(pwm()))
    ardupilot.sock.settimeout(5)
    data, _ = ardupilot.sock.recvfrom(65536)
    assert data.startswith(b"\n") and data.endswith(b"\n") and data.count(b"\n") == 2
    assert b" " not in data                        # SIM_JSON's sscanf wants "key":[x,y,z] as written
    keys = json.loads(data)
    assert {"timestamp", "imu", "position", "velocity", "quaternion"} <= set(keys)


def test_at_rest_on_its_skids_the_imu_reads_one_g_up_and_the_position_is_the_start(ardupilot):
    st = ardupilot.run(pwm(), 0.5)                # RSC off, zero-thrust collective
    assert st.t_s == pytest.approx(0.5, abs=1e-6)
    ax, ay, az = st.accel
    assert abs(ax) < 0.01 and abs(ay) < 0.01 and az == pytest.approx(-G, abs=0.03)   # FRD: specific force up
    assert max(abs(v) for v in st.gyro) < 1e-3
    assert st.pos[0] == pytest.approx(0.0, abs=1e-3) and st.pos[1] == pytest.approx(0.0, abs=1e-3)
    assert st.pos[2] == pytest.approx(START_Z_M, abs=0.005)
    assert max(abs(v) for v in st.vel) < 1e-3
    assert st.quat == pytest.approx([1.0, 0.0, 0.0, 0.0], abs=1e-4)   # level, heading north (slope60's start)
    assert st.euler == pytest.approx([0.0, 0.0, 0.0], abs=1e-4)


def test_the_collective_climbs_only_once_the_rsc_has_spun_the_rotor_up(ardupilot):
    st = ardupilot.run(pwm(collective=2000), 0.5)                      # full collective, RSC off
    assert st.pos[2] == pytest.approx(START_Z_M, abs=0.005)
    st = ardupilot.run(pwm(collective=COLL_ZERO, rsc=RSC_ON), 3.5)     # run-up at zero thrust: stays down
    assert st.pos[2] == pytest.approx(START_Z_M, abs=0.005)
    z0, t0 = st.pos[2], st.t_s
    st = ardupilot.run(pwm(collective=COLL_CLIMB, rsc=RSC_ON, tail=TAIL_TRIM), 1.0)
    climb = z0 - st.pos[2]
    print(f"\n1.0 s at collective 0.7 (SERVO3 {COLL_CLIMB} us), rotor governed: climbed {climb:.2f} m, "
          f"climb rate {-st.vel[2]:.2f} m/s, accel_body z {st.accel[2]:.2f} m/s^2")
    assert st.t_s - t0 == pytest.approx(1.0, abs=1e-6)
    assert climb > 0.5 and st.vel[2] < -1.0                            # NED: up is z decreasing
    assert st.accel[2] < -G                                            # more than 1 g of thrust


def _airborne(ap: FakeArduPilot):
    ap.run(pwm(collective=COLL_ZERO, rsc=RSC_ON), 3.5)
    return ap.run(pwm(collective=COLL_CLIMB, rsc=RSC_ON, tail=TAIL_TRIM), 0.4)


CLIMBING = dict(collective=COLL_CLIMB, rsc=RSC_ON, tail=TAIL_TRIM)


@pytest.fixture(scope="module")
def unstepped(physics):
    """The body rates 0.1 s on with no step: the world is deterministic, so a step's effect is
    its answer less this one (the climb's own trim drift taken out)."""
    ap = FakeArduPilot(physics[0], rate_hz=RATE_HZ)
    _airborne(ap)
    st = ap.run(pwm(**CLIMBING), 0.1)
    ap.close()
    return st


@pytest.mark.parametrize("axis, servo, rate_index", [("roll", "roll", 0), ("pitch", "pitch", 1), ("yaw", "tail", 2)])
def test_a_step_on_each_servo_turns_the_body_the_way_ardupilots_mixer_means(ardupilot, unstepped, axis, servo,
                                                                              rate_index):
    """H1: SERVO1 above 1500 us rolls right (p > 0), SERVO2 pitches nose up (q > 0); the tail
    servo above 1500 us yaws nose right (r > 0); FRD body rates, 0.1 s after a +150 us step in
    a climb, against the same climb without it."""
    _airborne(ardupilot)
    hold = dict(CLIMBING)
    hold[servo] = hold.get(servo, 1500) + 150
    after = ardupilot.run(pwm(**hold), 0.1)
    change = [a - b for a, b in zip(after.gyro, unstepped.gyro)]
    print(f"\n{axis}: +150 us on the {servo} servo for 0.1 s: body-rate change (p, q, r) "
          f"{', '.join(f'{c:+.2f}' for c in change)} rad/s")
    assert change[rate_index] > 0.3
    assert all(abs(c) < 0.3 * change[rate_index] for i, c in enumerate(change) if i != rate_index)


def test_32_channel_packets_fly_as_16_channel_ones(physics):
    """SERVO_32_ENABLE: magic 29569 and 32 values; channels 9..32 mean nothing to this airframe,
    and the world is deterministic, so the two answers are the same, line for line."""
    lines = {}
    for channels in (16, 32):
        ap = FakeArduPilot(physics[0], rate_hz=RATE_HZ, channels=channels)
        frame = pwm(collective=COLL_CLIMB, rsc=RSC_ON) + [1234] * (channels - 16)
        for _ in range(300):
            st = ap.step(frame)
        lines[channels] = st.raw
        ap.close()
    assert lines[16] == lines[32]
    assert json.loads(lines[32])["timestamp"] == pytest.approx(0.3, abs=1e-6)


def test_a_repeated_frame_is_answered_again_without_a_step(ardupilot):
    ardupilot.run(pwm(rsc=RSC_ON), 0.05)
    n = ardupilot.frame_counter
    ardupilot.send_raw(ardupilot.packet(pwm(rsc=RSC_ON)))
    first = ardupilot.recv()
    ardupilot.send_raw(ardupilot.packet(pwm(rsc=RSC_ON)))   # ArduPilot's resend: same count
    again = ardupilot.recv()
    assert again.raw == first.raw
    ardupilot.frame_counter = n + 1
    nxt = ardupilot.step(pwm(rsc=RSC_ON))
    assert nxt.t_s - first.t_s == pytest.approx(1.0 / RATE_HZ, abs=1e-9)


def test_a_frame_count_that_goes_back_starts_the_world_again(ardupilot):
    st = _airborne(ardupilot)
    assert st.pos[2] < START_Z_M - 0.1
    ardupilot.frame_counter = 0                                 # ArduPilot restarted
    st = ardupilot.step(pwm())
    assert st.t_s == pytest.approx(1.0 / RATE_HZ, abs=1e-9)
    assert st.pos[2] == pytest.approx(START_Z_M, abs=0.005) and max(abs(v) for v in st.vel) < 0.01


def test_the_mocap_poses_go_out_at_the_mocap_rate_where_the_state_says(physics, ardupilot):
    from contract.mav import mavlink
    from contract.mocap_wire import decode
    mocap = physics[1]
    mocap.setblocking(False)
    while True:                                                  # what earlier tests left
        try:
            mocap.recv(65536)
        except BlockingIOError:
            break
    states = [ardupilot.step(pwm()) for _ in range(500)]
    time.sleep(0.2)
    parser = mavlink.MAVLink(None)
    poses = []
    while True:
        try:
            data = mocap.recv(65536)
        except BlockingIOError:
            break
        poses += [p for p in (decode(m) for m in parser.parse_buffer(data) or []) if p is not None]
    heli = [p for p in poses if p.body == "heli"]
    pads = [p for p in poses if p.body == "pad"]
    assert 45 <= len(heli) <= 50 and len(pads) == len(heli)      # 100 Hz over 0.5 s, less the 8 ms latency
    assert pads[-1].pos_ned_m == pytest.approx([4.5, 0.0, -1.2], abs=0.005)
    assert heli[-1].pos_ned_m == pytest.approx(states[-1].pos, abs=0.005)
    assert heli[-1].q_wxyz == pytest.approx(states[-1].quat, abs=0.01)


def test_bad_packets_repeats_resets_and_gaps_are_counted_and_a_silent_ardupilot_is_waited_for(tmp_path):
    truth = tmp_path / "truth.json"
    proc, port = _start("--truth-json", str(truth), "--exit-after-idle", "3")
    ap = FakeArduPilot(port, rate_hz=RATE_HZ)
    try:
        good = ap.packet(pwm())
        bad = [b"", b"\x1a\x48", good[:20], good + b"\0",                        # short, long
               MAGIC_32.to_bytes(2, "little") + good[2:],                         # 32-channel magic, 16 values
               MAGIC_16.to_bytes(2, "little") + FakeArduPilot(port, channels=32).packet(pwm())[2:],
               (1234).to_bytes(2, "little") + good[2:],                           # no magic
               good[:2] + (0).to_bytes(2, "little") + good[4:]]                   # frame rate 0
        for b in bad:
            ap.send_raw(b)
            assert ap.recv(0.2) is None
        for _ in range(10):
            ap.step(pwm())
        ap.send_raw(ap.packet(pwm(), frame_count=ap.frame_counter - 1))           # a repeat
        assert ap.recv() is not None
        ap.frame_counter += 2                                                     # frames 10, 11 lost
        st = ap.step(pwm())
        assert st.t_s == pytest.approx(11 / RATE_HZ, abs=1e-9)                    # one frame stepped
        time.sleep(2.5)                                                           # ArduPilot stalls
        assert proc.poll() is None
        st = ap.step(pwm())
        assert st.t_s == pytest.approx(12 / RATE_HZ, abs=1e-9)                    # the world waited
        ap.frame_counter = 0
        ap.step(pwm())                                                            # ArduPilot restarted
        code = proc.wait(timeout=15)                                              # silent: --exit-after-idle 3
    finally:
        out = _stop(proc)
        ap.close()
    counts = json.loads(truth.read_text())
    assert code == 0, out
    assert {k: counts[k] for k in ("bad_packets", "frames", "repeated_frames", "skipped_frames", "resets",
                                   "sessions")} == {"bad_packets": len(bad), "frames": 13, "repeated_frames": 1,
                                                    "skipped_frames": 2, "resets": 1, "sessions": 2}
    assert counts["idle_spells"] >= 2 and "waiting for ArduPilot" in out and "restarted" in out


def test_answer_time_per_frame(ardupilot):
    """Lockstep means ArduPilot waits for every answer: what one frame costs, send to parsed
    answer on loopback (the physics step, the JSON, two datagrams and the fake's own parsing).
    Printed; the bound only catches a stall, the machine is shared."""
    ardupilot.run(pwm(rsc=RSC_ON, collective=COLL_ZERO), 1.0)
    lat = sorted(ardupilot.answer_s[10:])
    p50, p99 = statistics.median(lat) * 1e3, lat[int(0.99 * len(lat))] * 1e3
    print(f"\nanswer time per frame: p50 {p50:.3f} ms, p99 {p99:.3f} ms over {len(lat)} frames "
          f"(real time at {RATE_HZ} Hz needs under {1e3 / RATE_HZ:.2f} ms)")
    assert p50 < 20.0


def test_the_servo_rail_holds_a_servo_without_a_pulse_and_reads_the_rsc_as_the_governor():
    from sitl.physics.pwm import ServoMap, ServoRail
    rail = ServoRail(ServoMap(), collective0=0.2)
    u, running = rail.controls(pwm(roll=1950, pitch=1050, collective=1750, tail=1250, rsc=1350))
    assert (u.roll_cyclic, u.pitch_cyclic, u.collective, u.tail_pitch) == pytest.approx((1.0, -1.0, 0.75, -0.5))
    assert running and u.throttle == pytest.approx(0.5)
    u, running = rail.controls([0] * 16)                          # no pulse anywhere
    assert (u.roll_cyclic, u.pitch_cyclic, u.collective, u.tail_pitch) == pytest.approx((1.0, -1.0, 0.75, -0.5))
    assert not running and u.throttle == 0.0
    u, _ = ServoRail(ServoMap(tail_gyro=True)).controls(pwm(tail=1750))
    assert u.tail_pitch is None and u.rudder == pytest.approx(0.5)


def _parm(path: Path) -> dict[str, float]:
    out = {}
    for line in path.read_text().splitlines():
        words = line.split("#", 1)[0].split()
        if words:
            out[words[0]] = float(words[1])
    return out


def test_the_shipped_parameter_file_says_what_the_servo_map_the_airframe_and_the_vehicle_file_assume():
    from contract.ids import PARAM_INT32, PARAM_REAL32
    from gcs.mission.params import problems
    from gcs.mission.vehiclefile import load_vehicle
    from sitl.physics.airframe import HeliParams
    from sitl.physics.pwm import ServoMap
    prm = _parm(ROOT / "sitl" / "ardupilot" / "eolo-json.parm")
    m, air = ServoMap(), HeliParams()
    functions = {m.roll_ch: 33, m.pitch_ch: 34, m.collective_ch: 35, m.tail_ch: 36, m.rsc_ch: 31}
    assert {ch: prm[f"SERVO{ch}_FUNCTION"] for ch in functions} == functions
    for ch in functions:
        assert (prm[f"SERVO{ch}_MIN"], prm[f"SERVO{ch}_MAX"], prm[f"SERVO{ch}_REVERSED"]) == (1000, 2000, 0)
    assert prm["H_SW_TYPE"] == 1 and prm["H_TAIL_TYPE"] == 0 and prm["H_SW_COL_DIR"] == 0
    assert 0.45 * 2 * 500 * prm["H_CYC_MAX"] / 4500 == m.cyclic_full_us     # H1's cyclic pulse at full cyclic
    assert (prm["H_COL_MIN"], prm["H_COL_MAX"]) == (1000, 2000)
    assert (prm["H_COL_ANG_MIN"], prm["H_COL_ANG_MAX"]) == pytest.approx(
        (math.degrees(air.blade_pitch_min_rad), math.degrees(air.blade_pitch_max_rad)))
    assert prm["H_COL_HOVER"] == pytest.approx(air.hover_collective, abs=0.01)
    assert prm["H_RSC_MODE"] == 2 and 1000 + 10 * prm["H_RSC_SETPOINT"] == m.rsc_governed_us
    assert max(prm["H_RSC_RUNUP_TIME"], prm["H_RSC_RAMP_TIME"] + 1) > air.runup_time_s + prm["H_RSC_RAMP_TIME"]
    v = load_vehicle(ROOT / "vehicles" / "eolo-pro.yaml")
    types = {k: PARAM_INT32 if k in v.autopilot_bits else PARAM_REAL32 for k in prm}   # bitmasks are integers
    assert problems(prm, types, v.autopilot_params, v.autopilot_bits, v.autopilot_checks) == ()


def test_every_ardupilot_json_option_shows_its_default(capsys, monkeypatch):
    from test_cli_help import _check_defaults, _help_of, _sub
    from sitl.app import main as sitl_main
    _check_defaults(_sub(sitl_main.build_parser(), "ardupilot-json"),
                    _help_of(sitl_main.main, ["ardupilot-json"], capsys, monkeypatch))


def test_bad_input_exits_2_before_anything_is_simulated(tmp_path, capsys):
    from sitl.app import main as sitl_main
    for argv in (["--port", "70000"], ["--mocap-out", "nowhere"], ["--rsc-governed-pwm", "900"],
                 ["--exit-after-idle", "-1"]):
        with pytest.raises(SystemExit) as info:
            sitl_main.main(["ardupilot-json", *argv])
        assert info.value.code == 2, argv
    bad = tmp_path / "w.yaml"
    bad.write_text("name: w\nairframe:\n  mass_kg: -1\n")
    assert sitl_main.main(["ardupilot-json", "--world", str(bad), "--port", "0"]) == 2
    assert "mass_kg" in capsys.readouterr().err
    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind(("127.0.0.1", 0))
    try:
        assert sitl_main.main(["ardupilot-json", "--port", str(taken.getsockname()[1])]) == 2
        assert "cannot listen" in capsys.readouterr().err
    finally:
        taken.close()

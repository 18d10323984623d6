"""A bounded, seeded loopback UDP fuzzer for the MAVLink, mocap and lockstep ports."""
from __future__ import annotations

import socket
import time

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from contract import lockstep


def _frames(rng: np.random.Generator) -> list[bytes]:
    """A pool of valid frames that must all be ignored: other systems' telemetry, commands for
    another target system (ArduPilot only forwards those), malformed setpoints. A valid command
    *for this vehicle* from any system is acted on, as by ArduPilot (GCS_MAVLINK::accept_packet
    with MAV_OPTIONS 0), so the pool has none; nor does ArduPilot order setpoints by time_boot_ms."""
    other = mavlink.MAVLink(None, srcSystem=77, srcComponent=1)
    mocap_other = mavlink.MAVLink(None, srcSystem=99, srcComponent=1)
    gcs_like = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    pool = [
        other.heartbeat_encode(mavlink.MAV_TYPE_HELICOPTER, 3, 129, 20, 4).pack(other),
        other.attitude_encode(1, 1.0, 1.0, 1.0, 0, 0, 0).pack(other),
        other.statustext_encode(2, b"SITL: rotor_fwd strike on pad").pack(other),
        other.command_long_encode(9, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 21196, 0, 0, 0, 0, 0).pack(other),
        other.command_long_encode(9, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, 9, 0, 0, 0, 0, 0).pack(other),
        other.set_attitude_target_encode(10**6, 9, 1, 7, [0.0, 1.0, 0.0, 0.0], 0, 0, 0, 0.0).pack(other),
        mocap_other.att_pos_mocap_encode(1, [1, 0, 0, 0], 9.0, 9.0, -9.0).pack(mocap_other),
        other.att_pos_mocap_encode(1, [1, 0, 0, 0], 9.0, 9.0, -9.0).pack(other),
        gcs_like.heartbeat_encode(mavlink.MAV_TYPE_GCS, 8, 0, 0, 4).pack(gcs_like),
    ]
    # well-formed lockstep datagrams from the wrong address: a far-future frame, a forged answer
    pool.append(lockstep.encode(lockstep.Frame(10**9, 0, 0)))
    pool.append(lockstep.encode(lockstep.Answer(10**9, 255, 0)))
    for ms in range(1, 9):   # setpoints with a quaternion that is not unit length: refused
        pool.append(gcs_like.set_attitude_target_encode(ms, 1, 1, 7, [0.5, 0.5, 0.5, 0.6], 0, 0, 0, 0.0).pack(gcs_like))
    return pool


def fuzz(targets: list[tuple[str, int]], per_target: int, seconds: float, seed: int = 1) -> dict:
    """Send ``per_target`` datagrams to each address, spread over about ``seconds``."""
    rng = np.random.default_rng(seed)
    pool = _frames(rng)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    counts = {"random": 0, "truncated": 0, "bad_crc": 0, "valid_foreign": 0}
    batch = 50
    n_batches = max(1, per_target // batch)
    pause = seconds / n_batches
    for _ in range(n_batches):
        for addr in targets:
            for _ in range(batch):
                kind = rng.integers(4)
                if kind == 0:
                    data = rng.bytes(int(rng.integers(1, 280)))
                    counts["random"] += 1
                else:
                    frame = pool[int(rng.integers(len(pool)))]
                    if kind == 1:
                        data = frame[: int(rng.integers(1, len(frame)))]
                        counts["truncated"] += 1
                    elif kind == 2:
                        b = bytearray(frame)
                        b[-1] ^= 0xFF
                        data = bytes(b)
                        counts["bad_crc"] += 1
                    else:
                        data = frame
                        counts["valid_foreign"] += 1
                try:
                    sock.sendto(data, addr)
                except OSError:
                    pass
        time.sleep(pause)
    sock.close()
    counts["total"] = sum(counts.values())
    return counts

"""sitl/sensors/mocap.py: the mocap emulator's effects, each against its stated statistics, and
the defaults drawing exactly what they drew before the newer effects existed."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from contract.frames import q_wxyz_from_rotation
from contract.ids import BODY_HELI, BODY_PAD
from sitl.sensors.mocap import FREEZE_FRAMES, MocapEmulator, MocapNoise

POS = np.array([1.0, 2.0, -3.0])
ROT = Rotation.identity()
Q = q_wxyz_from_rotation(ROT)


def fly(noise: MocapNoise, seconds: float, seed: int = 0, bodies=(BODY_HELI,), step_s: float = 0.001):
    """Capture every body once per frame for ``seconds`` and collect deliveries: a list of
    (delivery time, sample) in delivery order, plus the emulator."""
    emu = MocapEmulator(noise, np.random.default_rng(seed))
    out = []
    steps_per_frame = int(round(emu.period_s / step_s))
    for k in range(1, int(round(seconds / step_s)) + 1):
        t = k * step_s
        if k % steps_per_frame == 0 and not emu.begin_frame(t):
            for b in bodies:
                emu.capture(t, b, POS, Q)
        out += [(t, s) for s in emu.due(t)]
    return out, emu


def test_defaults_draw_exactly_the_noise_and_nothing_else():
    """All newer effects at zero: each frame is the truth plus one normal draw of 3 for position
    and 3 for attitude from the injected generator, in that order: the stream is not shifted, so
    a seed flies the flight it flew before they existed (an oracle, the old emulator's draws)."""
    n = MocapNoise()
    emu = MocapEmulator(n, np.random.default_rng(7))
    oracle = np.random.default_rng(7)
    for k in range(50):
        t = 0.01 * k
        assert emu.begin_frame(t) is False
        emu.capture(t, BODY_HELI, POS, Q)
        want_pos = POS + oracle.normal(0.0, n.pos_sigma_m, 3)
        want_rot = Rotation.from_rotvec(oracle.normal(0.0, n.att_sigma_rad, 3)) * ROT
        (s,) = emu.due(t + n.latency_s)
        assert np.array_equal(s.pos_ned_m, want_pos)
        assert np.allclose(Rotation.from_quat(np.roll(s.q_wxyz, -1)).as_rotvec(), want_rot.as_rotvec(), atol=1e-12)
    assert emu.dropped == emu.frozen == 0


def test_position_bias_is_constant_per_body_of_the_given_magnitude():
    n = MocapNoise(pos_sigma_m=0.0, pos_bias_m=0.001)
    out, emu = fly(n, 1.009, bodies=(BODY_PAD, BODY_HELI))
    heli = [s.pos_ned_m - POS for _, s in out if s.body == BODY_HELI]
    pad = [s.pos_ned_m - POS for _, s in out if s.body == BODY_PAD]
    assert len(heli) == len(pad) == 100
    assert np.allclose(heli, heli[0], atol=1e-15) and np.allclose(pad, pad[0], atol=1e-15)
    assert np.linalg.norm(heli[0]) == pytest.approx(0.001) and np.linalg.norm(pad[0]) == pytest.approx(0.001)
    assert not np.allclose(heli[0], pad[0])                    # each rigid body its own
    _, other = fly(n, 0.1, seed=1)
    assert not np.allclose(other.bias_ned_m(BODY_HELI), emu.bias_ned_m(BODY_HELI))    # direction drawn per run
    # The direction is uniform on the sphere: over many runs the mean bias is near zero.
    dirs = [fly(n, 0.01, seed=s)[1].bias_ned_m(BODY_HELI) for s in range(400)]
    assert np.linalg.norm(np.mean(dirs, axis=0)) < 4 * 0.001 / math.sqrt(3 * 400)


def test_latency_jitter_has_its_spread_and_keeps_each_stream_in_order():
    n = MocapNoise(latency_s=0.010, latency_jitter_s=0.002)
    out, _ = fly(n, 40.0, bodies=(BODY_PAD, BODY_HELI))
    for body in (BODY_PAD, BODY_HELI):
        caps = [s.t_capture_s for _, s in out if s.body == body]
        assert caps == sorted(caps) and len(caps) == pytest.approx(4000, abs=2)   # delivered in capture order
        lat = np.array([t - s.t_capture_s for t, s in out if s.body == body])
        assert lat.mean() == pytest.approx(0.0105, abs=0.0004)   # 10 ms + delivery on the next 1 ms step (0.5 ms)
        assert lat.std() == pytest.approx(math.sqrt(0.002 ** 2 + 0.001 ** 2 / 12), rel=0.08)
    # A stream cannot overtake itself: with a jitter larger than the frame period a later frame
    # would arrive first if the emulator did not hold it back.
    out, _ = fly(replace(n, latency_jitter_s=0.02), 10.0)
    caps = [s.t_capture_s for _, s in out]
    assert caps == sorted(caps) and len(caps) > 900


def test_independent_dropouts_lose_the_stated_fraction():
    out, emu = fly(MocapNoise(dropout_prob=0.05), 100.0)
    assert emu.dropped + len(out) == pytest.approx(10000, abs=2)
    assert emu.dropped / 10000 == pytest.approx(0.05, abs=4 * math.sqrt(0.05 * 0.95 / 10000))


def bursts(noise: MocapNoise, seconds: float, seed: int = 0, emu_out: list | None = None) -> list[int]:
    """Lengths, in frames, of each run of frames lost to a burst (the emulator appended to ``emu_out``)."""
    emu = MocapEmulator(noise, np.random.default_rng(seed))
    if emu_out is not None:
        emu_out.append(emu)
    runs, run = [], 0
    for k in range(1, int(round(seconds * noise.rate_hz)) + 1):
        if emu.begin_frame(k / noise.rate_hz):
            run += 1
        elif run:
            runs.append(run)
            run = 0
    return runs + ([run] if run else [])


def test_dropout_bursts_come_at_their_rate_and_last_their_duration():
    n = MocapNoise(burst_rate_per_s=0.5, burst_duration_s=(0.05, 0.2))
    emus = []
    runs = bursts(n, 2000.0, emu_out=emus)
    # A burst starts only outside one (the mean gap is 2 s against a ~0.13 s burst): about 1000.
    expected = 2000.0 * 0.5 * (1 - 0.5 * 0.135)
    assert len(runs) == pytest.approx(expected, abs=4 * math.sqrt(expected))
    lengths = np.array(runs) / n.rate_hz
    (emu,) = emus
    assert len(emu.bursts) == len(runs) and sum(runs) == emu.dropped        # each burst recorded, each frame counted
    assert all(0.05 <= d <= 0.2 for _, d in emu.bursts)
    assert lengths.min() >= 0.05 - 0.011 and lengths.max() <= 0.2 + 0.011   # in [min, max], whole frames
    assert lengths.mean() == pytest.approx(0.125, abs=0.01)
    assert bursts(MocapNoise(), 100.0) == []                  # off by default
    assert bursts(MocapNoise(burst_rate_per_s=1.0, burst_duration_s=(0.1, 0.1)), 200.0, seed=3) \
        and set(bursts(MocapNoise(burst_rate_per_s=1.0, burst_duration_s=(0.1, 0.1)), 200.0, seed=3)) <= {10, 11}


def test_frozen_frames_repeat_the_last_frame_a_few_times():
    n = MocapNoise(freeze_rate_per_s=2.0)
    out, emu = fly(n, 100.0, step_s=0.01)
    samples = [s for _, s in out]
    runs, k = [], 1
    while k < len(samples):
        if samples[k] is samples[k - 1]:
            j = k
            while j < len(samples) and samples[j] is samples[k - 1]:
                j += 1
            runs.append(j - k)
            k = j
        else:
            k += 1
    assert sum(runs) == emu.frozen
    assert set(runs) <= set(range(FREEZE_FRAMES[0], FREEZE_FRAMES[1] + 1)) and len(set(runs)) > 1
    # Starts only after a fresh frame: 2 /s over the ~97 % of frames that are fresh, about 190.
    expected = 100 * 2.0 * (1 - emu.frozen / 10000)
    assert len(runs) == pytest.approx(expected, abs=4 * math.sqrt(expected))
    assert len(out) == 100 * 100 - 1       # a frozen frame is still delivered (the last one is in flight)

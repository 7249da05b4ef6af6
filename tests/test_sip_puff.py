"""Sip-and-puff: decoding noisy pressure traces without chatter, the mappings, and the CAN and switch sources."""
from __future__ import annotations

import json
import os
import struct
import time

import can
import numpy as np
import pytest
from lila_joystick.linux_js import JS_BUTTON, pack
from lila_sip_puff.decoder import SipPuffDecoder, Thresholds
from lila_sip_puff.device import SipPuffConfig, SipPuffInput

from lila_core import clock

DT = 0.01


def pressure_trace(segments, noise=0.08, seed=0):
    """[(seconds, kPa), ...] plateaus with sensor noise, sampled at 100 Hz."""
    rng = np.random.default_rng(seed)
    out, t = [], 0.0
    for seconds, kpa in segments:
        for _ in range(int(round(seconds / DT))):
            out.append((round(t, 4), kpa + rng.normal(0, noise)))
            t += DT
    return out


def levels(trace, th=None):
    d = SipPuffDecoder(th or Thresholds())
    seen, fired = [], []
    for t, p in trace:
        level, f = d.update(p, t)
        if not seen or seen[-1] != level:
            seen.append(level)
        if f:
            fired.append(t)
    return seen, fired


def test_noisy_plateaus_decode_once_each():
    trace = pressure_trace([(0.5, 0), (0.6, 1.0), (0.5, 0), (0.6, 3.0), (0.5, 0), (0.6, -1.0), (0.5, 0),
                            (0.6, -3.0), (0.5, 0)])
    seen, fired = levels(trace)
    assert seen == ["neutral", "soft_puff", "neutral", "hard_puff", "neutral", "soft_sip", "neutral", "hard_sip",
                    "neutral"]
    assert fired == []


def test_no_chatter_at_a_threshold():
    # hovering right at the soft threshold with noise: hysteresis and dwell keep it from flickering
    trace = pressure_trace([(0.3, 0), (3.0, 0.5), (0.5, 0)], noise=0.1, seed=3)
    seen, _ = levels(trace)
    assert len(seen) <= 3
    # and a lone 30 ms spike above hard is ignored (shorter than the dwell)
    spike = pressure_trace([(0.5, 0), (0.03, 3.0), (0.5, 0)], noise=0.0)
    assert levels(spike)[0] == ["neutral"]


def test_long_hard_sip_fires_once():
    trace = pressure_trace([(0.2, 0), (2.5, -3.0), (0.3, 0)], noise=0.05)
    seen, fired = levels(trace)
    assert seen == ["neutral", "hard_sip", "neutral"] and len(fired) == 1
    assert 1.2 < fired[0] < 1.4  # 0.2 s of rest, 0.08 s dwell, then 1.0 s of hard sip


def write(tmp_path, trace):
    path = tmp_path / "p.jsonl"
    path.write_text("".join(json.dumps({"t": t, "kpa": p}) + "\n" for t, p in trace))
    return path


def run_device(config, seconds, step=0.05):
    sim = clock.SimClock()
    frames = []
    with clock.use(sim):
        dev = SipPuffInput(config)
        dev.open()
        for k in range(int(seconds / step)):
            sim.t = k * step
            frames.append(dev.read())
        dev.close()
    return frames


def test_device_2d_and_1d_mappings_and_the_long_sip_event(tmp_path):
    path = write(tmp_path, pressure_trace([(0.5, 0), (1.0, 1.0), (0.5, 0), (1.0, 3.0), (0.5, 0), (2.0, -3.0),
                                           (0.5, 0)], noise=0.05))
    frames = run_device(SipPuffConfig(source="trace", path=path), 7.0)
    axes = {f.axes for f in frames if f is not None}
    assert {(1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (0.0, 0.0)} <= axes
    events = [f.events for f in frames if f is not None and f.events]
    assert events == [frozenset({"mode"})]
    # after the long sip fired, the held sip no longer moves the arm
    fired = next(i for i, f in enumerate(frames) if f is not None and f.events)
    assert all(f.axes == (0.0, 0.0) for f in frames[fired:fired + 10] if f is not None)
    assert frames[-1] is None  # the trace ended: no input
    one = run_device(SipPuffConfig(source="trace", path=path, mapping="1d", soft_speed=0.4,
                                   long_sip_event="gripper"), 6.0)
    assert {(0.4,), (1.0,), (-1.0,), (0.0,)} <= {f.axes for f in one if f is not None}
    assert [f.events for f in one if f is not None and f.events] == [frozenset({"gripper"})]


def test_pressure_over_can_and_a_silent_bus(request):
    channel = f"sip-{request.node.name}"
    dev = SipPuffInput(SipPuffConfig(source="can", interface="virtual", channel=channel, timeout_s=0.2,
                                     signal={"id": 0x200, "start": 0, "size": 2, "signed": True, "scale": 0.001}))
    sender = can.Bus(interface="virtual", channel=channel)
    sim = clock.SimClock()
    try:
        with clock.use(sim):
            dev.open()
            for k in range(20):  # 1.5 kPa puff, in Pa, every 10 ms of loop time
                sim.t = k * 0.01
                sender.send(can.Message(arbitration_id=0x200, data=struct.pack("<h", 1500), is_extended_id=False))
                time.sleep(0.005)
                frame = dev.read()
            assert frame is not None and frame.axes == (1.0, 0.0)
            time.sleep(0.3)
            assert dev.read() is None and not dev.connected
    finally:
        dev.close()
        sender.shutdown()


def test_switches_on_a_joystick_stream(tmp_path):
    fifo = tmp_path / "switch"
    os.mkfifo(fifo)
    sim = clock.SimClock()
    with clock.use(sim):
        dev = SipPuffInput(SipPuffConfig(source="switch", device=str(fifo), dwell_s=0.0,
                                         switch_buttons={"puff": 0, "sip": 1, "hard_sip": 2}))
        dev.open()
        w = os.open(fifo, os.O_WRONLY)
        os.write(w, pack(0, 1, JS_BUTTON, 1))
        sim.t = 0.1
        dev.read()
        sim.t = 0.2
        assert dev.read().axes == (-1.0, 0.0)  # the sip switch is a soft sip
        os.write(w, pack(1, 0, JS_BUTTON, 1) + pack(2, 1, JS_BUTTON, 2))
        sim.t = 0.3
        dev.read()
        sim.t = 0.4
        assert dev.read().axes == (0.0, -1.0)
        os.close(w)
        assert dev.read() is None and not dev.connected
        dev.close()


def test_bad_thresholds_are_a_config_error():
    with pytest.raises(Exception, match="hard_kpa"):
        SipPuffInput(SipPuffConfig(source="trace", path="x", soft_kpa=1.0, hard_kpa=1.1))

"""The CAN input on python-can's virtual bus: real frames, layouts, silence, and a bus closed mid-stream."""
from __future__ import annotations

import struct
import threading
import time

import can
import pytest
from lila_can.device import CanConfig, CanInput
from lila_can.layout import Signal

from lila_core import LilaError


def frame(x: int, y: int, buttons: int = 0, arbitration_id: int = 0x100) -> can.Message:
    return can.Message(arbitration_id=arbitration_id, data=struct.pack("<hhB", x, y, buttons), is_extended_id=False)


def wait_for(predicate, timeout=2.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        value = predicate()
        if value:
            return value
        time.sleep(0.01)
    return predicate()


@pytest.fixture
def bus_pair(request):
    channel = f"lila-test-{request.node.name}"
    dev = CanInput(CanConfig(interface="virtual", channel=channel, deadband=0.0, frame_timeout_s=0.2))
    dev.open()
    sender = can.Bus(interface="virtual", channel=channel)
    yield dev, sender
    dev.close()
    sender.shutdown()


def test_frames_become_axes_and_button_events(bus_pair):
    dev, sender = bus_pair
    assert dev.read() is None and not dev.connected  # nothing on the bus yet
    sender.send(frame(32767, -16384))
    f = wait_for(dev.read)
    assert f.axes == pytest.approx((1.0, -16384 / 32767)) and f.events == frozenset() and dev.connected
    sender.send(frame(0, 0, buttons=0b0001))
    f = wait_for(lambda: (r := dev.read()) and r.events and r)
    assert f.events == {"gripper"}
    sender.send(frame(0, 0, buttons=0b0001))
    time.sleep(0.05)
    assert dev.read().events == frozenset()  # still held: one event per press
    sender.send(frame(0, 0, buttons=0b1000))
    assert wait_for(lambda: (r := dev.read()) and r.events and r).events == {"stop"}


def test_silence_is_no_input_and_a_disconnect(bus_pair):
    dev, sender = bus_pair
    sender.send(frame(1000, 1000))
    assert wait_for(dev.read) is not None
    time.sleep(0.3)  # longer than frame_timeout_s with no frames
    assert dev.read() is None and not dev.connected


def test_bus_closed_mid_stream_never_raises(bus_pair):
    dev, sender = bus_pair
    stop = threading.Event()

    def stream():
        while not stop.is_set():
            sender.send(frame(20000, 0))
            time.sleep(0.01)

    t = threading.Thread(target=stream)
    t.start()
    try:
        assert wait_for(dev.read) is not None
        dev.reader.bus.shutdown()  # the adapter goes away under the reader
        assert wait_for(lambda: dev.reader.error is not None)
        for _ in range(20):
            assert dev.read() is None  # no input, and never an exception out of read
        assert not dev.connected
        # the device reopens the bus after reconnect_s and frames flow again
        dev.retry_at = time.monotonic()
        assert wait_for(dev.read, timeout=3.0) is not None
    finally:
        stop.set()
        t.join()


def test_custom_layout_big_endian_and_other_id(request):
    channel = f"lila-test-{request.node.name}"
    cfg = CanConfig(interface="virtual", channel=channel, profile=None, deadband=0.0,
                    axes=[Signal(id=0x321, start=1, size=2, signed=True, endian="big", scale=1 / 1000)],
                    buttons={"mode": Signal(id=0x321, start=0, bit=7)})
    dev = CanInput(cfg)
    dev.open()
    sender = can.Bus(interface="virtual", channel=channel)
    try:
        sender.send(can.Message(arbitration_id=0x100, data=struct.pack("<hhB", 32767, 0, 0), is_extended_id=False))
        sender.send(can.Message(arbitration_id=0x321, data=bytes([0x80]) + struct.pack(">h", -500),
                                is_extended_id=False))
        f = wait_for(lambda: (r := dev.read()) and r.events and r)
        assert f.axes == pytest.approx((-0.5,)) and f.events == {"mode"}
    finally:
        dev.close()
        sender.shutdown()


def test_unknown_interface_is_a_clear_error():
    dev = CanInput(CanConfig(interface="no-such-interface", channel="x"))
    with pytest.raises(LilaError, match="cannot open no-such-interface"):
        dev.open()

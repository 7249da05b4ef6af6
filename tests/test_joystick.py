"""The joystick input: mapping rules, the Linux event stream through a real FIFO, and SDL discovery."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest
from conftest import BIN, ROOT, read_steps
from lila_joystick.device import JoystickInput
from lila_joystick.linux_js import JS_AXIS, JS_BUTTON, JS_INIT, pack
from lila_joystick.mapping import JoystickConfig, Mapper, deadband

from lila_core import LilaError, clock

FEEDER = r'''
import os, sys, time
sys.path.insert(0, sys.argv[2])
from lila_joystick.linux_js import pack
fd = os.open(sys.argv[1], os.O_WRONLY)   # blocks until lila-run opens the FIFO
t0 = time.monotonic()
ms = lambda: int((time.monotonic() - t0) * 1000)
os.write(fd, pack(ms(), 0, 0x81, 0) + pack(ms(), 0, 0x82, 0) + pack(ms(), 0, 0x82, 1))
for i in range(24):                      # 1.2 s of a held stick, in real time
    os.write(fd, pack(ms(), 16384, 0x02, 0) + pack(ms(), -8192, 0x02, 1))
    time.sleep(0.05)
os.write(fd, pack(ms(), 1, 0x01, 0))     # press button 0 (gripper) ...
time.sleep(0.1)
os.write(fd, pack(ms(), 0, 0x01, 0))     # ... and release it
time.sleep(0.3)
os.close(fd)                             # the stream ends: the stick is gone
'''


def test_deadband_is_continuous_and_reaches_full_scale():
    assert deadband(0.05, 0.1) == 0.0 and deadband(0.1, 0.1) == 0.0
    assert abs(deadband(0.1001, 0.1)) < 1e-3 and deadband(1.0, 0.1) == 1.0 and deadband(-1.0, 0.1) == -1.0
    assert deadband(0.55, 0.1) == pytest.approx(0.5)


def test_mapping_axes_invert_buttons_and_deadman():
    m = Mapper(JoystickConfig(axes=[2, 0], invert=[1], deadband=0.0, scale=0.5, require_enable=5,
                              buttons={0: "gripper", 3: "stop"}))
    f = m.frame({0: 0.4, 2: -1.0}, {5: True, 0: True})
    assert f.axes == (-0.5, -0.2) and f.events == {"gripper", "enable"}
    f = m.frame({0: 0.4, 2: -1.0}, {5: True, 0: True})  # still held: no second gripper event
    assert f.events == {"enable"}
    f = m.frame({0: 0.4, 2: -1.0}, {0: False, 3: True})  # dead-man released: no motion
    assert f.axes == (0.0, 0.0) and f.events == {"stop"}


def test_buttons_read_as_axes_while_held():
    m = Mapper(JoystickConfig(axes=[0], button_axes=[4, 2], buttons={}, deadband=0.0))
    assert m.frame({0: 0.5}, {2: True}).axes == (0.5, 0.0, 1.0)
    assert m.frame({0: 0.5}, {2: True, 4: True}).axes == (0.5, 1.0, 1.0)
    assert m.frame({0: 0.5}, {}).axes == (0.5, 0.0, 0.0)


def test_event_stream_from_a_fifo(tmp_path):
    fifo = tmp_path / "js0"
    os.mkfifo(fifo)
    sim = clock.SimClock()
    with clock.use(sim):
        dev = JoystickInput(JoystickConfig(device=str(fifo), deadband=0.0))
        dev.open()
        assert dev.read() is None and dev.connected  # nobody writing yet: no data, not an error
        writer = os.open(fifo, os.O_WRONLY)
        os.write(writer, pack(0, 0, JS_BUTTON | JS_INIT, 0) + pack(0, 0, JS_AXIS | JS_INIT, 0)
                 + pack(10, 32767, JS_AXIS, 0) + pack(12, -32767, JS_AXIS, 1) + pack(15, 1, JS_BUTTON, 0)[:5])
        f = dev.read()  # a partial event stays buffered
        assert f.axes == (1.0, -1.0) and f.events == frozenset()
        os.write(writer, pack(15, 1, JS_BUTTON, 0)[5:])
        assert dev.read().events == {"gripper"}
        assert dev.read().axes == (1.0, -1.0)  # the held state is a fresh frame on every read
        os.close(writer)
        assert dev.read() is None and not dev.connected
        dev.close()


def test_missing_device_is_one_clear_line(cli, tmp_path):
    res = cli("lila-run", "--input", "joystick", "--set", "input.device=/dev/input/js9", "--steps", "3",
              "--log", str(tmp_path / "s"))
    lines = [line for line in res.stderr.splitlines() if "error" in line]
    assert res.returncode == 1 and len(lines) == 1
    assert "/dev/input/js9 not found" in lines[0] and "--input keyboard" in lines[0]


def test_sdl_without_joysticks_says_what_it_found(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_JOYSTICK_DISABLE_UDEV", "1")
    dev = JoystickInput(JoystickConfig(backend="sdl", device="0"))
    with pytest.raises(LilaError, match=r"no SDL joystick matches '0' \(found: none\).*--input keyboard"):
        dev.open()
    dev.close()


def test_lila_run_with_a_fifo_joystick(tmp_path):
    """The acceptance check: packed js_event structs in real time; axes logged as sent, the button as an event,
    and the robot stopped once the FIFO closes."""
    fifo = tmp_path / "js0"
    os.mkfifo(fifo)
    feeder = subprocess.Popen([sys.executable, "-c", FEEDER, str(fifo), str(ROOT / "plugins")])
    log = tmp_path / "session"
    res = subprocess.run([str(BIN / "lila-run"), "--robot", "cross2d", "--input", "joystick",
                          "--set", "input.backend=linux-js", "--set", f"input.device={fifo}",
                          "--set", "input.deadband=0", "--controller", "direct", "--duration", "3", "--headless",
                          "--log", str(log)], capture_output=True, text=True, timeout=60)
    feeder.wait(timeout=10)
    assert res.returncode == 0, res.stderr
    steps = read_steps(log)
    assert 45 <= len(steps) <= 60  # 3 s at 20 Hz; a loaded machine's loop may re-anchor and drop a few
    held = [s for s in steps if s["axes"] is not None]
    assert held and all(s["axes"] == [16384 / 32767, -8192 / 32767] for s in held)
    assert sum("gripper" in s["events"] for s in steps) == 1
    last_input = max(i for i, s in enumerate(steps) if s["axes"] is not None)
    tail = steps[last_input + 6:]
    assert tail and all(s["cmd_safe"] == [0.0, 0.0] for s in tail)
    assert all("input_disconnected" in s["safety"] for s in tail)
    summary = json.loads((log / "summary.json").read_text())
    assert summary["safety_events"]["input_disconnected"] >= len(tail)

"""The keyboard input through a real pseudo-terminal: arrows, WASD, events, held keys via auto-repeat."""
from __future__ import annotations

import os

import pytest
from lila_keyboard.device import KeyboardConfig, KeyboardInput
from lila_keyboard.keys import decode

from lila_core import LilaError, clock


def test_decode_sequences():
    assert decode(b"\x1b[A\x1b[Dw s\x1bOC") == ["up", "left", "w", "space", "s", "right"]
    assert decode(b"\x1b") == ["esc"]
    assert decode(b"\x1b[15~m") == ["m"]  # F5 is skipped whole


@pytest.fixture
def pty_keyboard():
    master, slave = os.openpty()
    sim = clock.SimClock()
    with clock.use(sim):
        dev = KeyboardInput(KeyboardConfig(device=os.ttyname(slave)))
        dev.open()
        yield dev, master, sim
        dev.close()
    os.close(master)
    os.close(slave)


def test_keys_become_axes_and_events(pty_keyboard):
    dev, master, sim = pty_keyboard
    os.write(master, b"\x1b[C")
    assert dev.read().axes == (0.4, 0.0)  # a first press is a nudge
    os.write(master, b"w ")
    frame = dev.read()
    assert frame.axes == (0.4, 0.4) and frame.events == {"gripper"}
    sim.t = 0.6  # past hold_s with no repeat: released
    assert dev.read().axes == (0.0, 0.0)
    os.write(master, b"m\x1b")
    assert dev.read().events == {"mode", "stop"}


def test_auto_repeat_is_a_held_key_and_events_fire_once(pty_keyboard):
    dev, master, sim = pty_keyboard
    os.write(master, b"a ")
    assert dev.read().axes == (-0.4, 0.0)  # a tap so far: a nudge
    held, gripper_events = [], 0
    for k in range(1, 40):  # auto-repeat at ~30 Hz after the first press, as a terminal sends it
        sim.t = 0.3 + k * 0.033
        os.write(master, b"a ")
        frame = dev.read()
        held.append(frame.axes[0])
        gripper_events += "gripper" in frame.events
    # the repeat's first arrival, after its delay, is one more nudge; from the second (33 ms on) it is held
    assert held[0] == -0.4 and set(held[1:]) == {-1.0} and gripper_events == 0
    sim.t += 0.2  # key released: repeats stop
    assert dev.read().axes == (0.0, 0.0)


def test_diagonals_and_the_slow_key(pty_keyboard):
    """q/e/z/c move on both axes with one key (a terminal repeats only the last key held); f toggles slow
    speed, said once per press as an event (and in the first frame); a held key is at full speed once its repeats
    arrive."""
    dev, master, sim = pty_keyboard
    os.write(master, b"e")
    frame = dev.read()
    assert frame.axes == (0.4, 0.4) and frame.events == {"speed:normal"}  # the first frame says the speed
    sim.t = 0.3
    os.write(master, b"e")  # a second press 0.3 s on: a person's second tap (or the repeat's first), a nudge
    assert dev.read().axes == (0.4, 0.4)
    sim.t = 0.333
    os.write(master, b"e")  # 33 ms on: the terminal's auto-repeat, held
    assert dev.read().axes == (1.0, 1.0)
    sim.t = 1.0
    os.write(master, b"f")
    frame = dev.read()
    assert frame.events == {"speed:slow"} and frame.axes == (0.0, 0.0)
    os.write(master, b"z")
    assert dev.read().axes == pytest.approx((-0.14, -0.14))  # slow and a nudge
    for t in (1.3, 1.333):
        sim.t = t
        os.write(master, b"z")
        frame = dev.read()
    assert frame.axes == pytest.approx((-0.35, -0.35))  # slow, held
    sim.t = 2.0
    os.write(master, b"f")
    assert dev.read().events == {"speed:normal"}


def test_hung_up_terminal_is_a_disconnect():
    master, slave = os.openpty()
    dev = KeyboardInput(KeyboardConfig(device=os.ttyname(slave)))
    dev.open()
    os.write(master, b"d")
    assert dev.read().axes == (0.4, 0.0) and dev.connected
    os.close(master)  # the SSH connection drops
    assert dev.read() is None and not dev.connected
    dev.close()
    os.close(slave)


def test_not_a_terminal_is_a_clear_error(tmp_path):
    path = tmp_path / "plain"
    path.write_text("")
    dev = KeyboardInput(KeyboardConfig(device=str(path)))
    with pytest.raises(LilaError, match="not a terminal"):
        dev.open()


def test_lila_run_keyboard_without_a_terminal(cli, tmp_path):
    res = cli("lila-run", "--input", "keyboard", "--steps", "5", "--log", str(tmp_path / "s"), input="")
    assert res.returncode == 1 and "not a terminal" in res.stderr and "Traceback" not in res.stderr


class Context:
    def __init__(self):
        self.submitted = []

    def submit_instruction(self, text):
        self.submitted.append(text)


def test_typing_an_instruction(pty_keyboard):
    dev, master, sim = pty_keyboard
    ctx = Context()
    dev.attach(ctx)
    os.write(master, b"d")
    assert dev.read().axes == (0.4, 0.0)
    os.write(master, b"iput the banana")
    assert dev.read().axes == (0.0, 0.0)  # typing: the arm is left alone
    os.write(master, b" in the baskex\x7ft\r")
    dev.read()
    assert ctx.submitted == ["put the banana in the basket"]
    os.write(master, b"igo left\x1b")  # Esc cancels the instruction, and is no stop while typing
    frame = dev.read()
    assert ctx.submitted == ["put the banana in the basket"] and "stop" not in frame.events
    sim.t = 2.0
    os.write(master, b"w")
    assert dev.read().axes == (0.0, 0.4)


def test_the_typed_line_is_shared_with_the_status_line(pty_keyboard):
    """Handed the status line's prompt (``from_display``, as a session hands it), the keyboard sets what is typed
    there, and clears it when the instruction is sent; anything else handed to it is ignored."""
    import io

    from lila_terminal.status import StatusLine

    dev, master, _ = pty_keyboard
    line = StatusLine(stream=io.StringIO())
    dev.from_display(object())
    assert dev.prompt is None
    dev.from_display(line.for_device())
    dev.attach(Context())
    os.write(master, b"ipour")
    dev.read()
    assert line.prompt.typing == "instruction> pour  (Enter sends, Esc cancels)"
    os.write(master, b"\r")
    dev.read()
    assert line.prompt.typing is None

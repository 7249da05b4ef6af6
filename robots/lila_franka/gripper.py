"""The Franka Hand through libfranka's ``Gripper``, in a process of its own: its commands block for as long as
the fingers move (seconds), which the session's loop never waits for. Closing is a grasp with a force (the
fingers stop on what they hold, pressing with ``force``), never a width to reach through the object."""
from __future__ import annotations

import ctypes
import multiprocessing as mp
import signal

OPEN_WIDTH = 0.08
SPEED = 0.1  # m/s


def run(host: str, force: float, commands, width, error) -> None:  # type: ignore[no-untyped-def]
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the session's to handle: it ramps and closes us
    try:
        import pylibfranka as pf

        gripper = pf.Gripper(host)
        width.value = float(gripper.read_once().width)
    except Exception as exc:
        error.value = f"gripper at {host}: {type(exc).__name__}: {exc}".encode()[:299]
        return
    while (close := commands.get()) is not None:
        try:
            if close:  # anything between 0 and fully open counts as held
                gripper.grasp(0.0, SPEED, force, OPEN_WIDTH, OPEN_WIDTH)
            else:
                gripper.move(OPEN_WIDTH, SPEED)
            width.value = float(gripper.read_once().width)
        except Exception as exc:
            error.value = f"gripper: {type(exc).__name__}: {exc}".encode()[:299]


class Hand:
    """Open and close without waiting; the last width the hand reported."""

    def __init__(self, host: str, force: float):
        ctx = mp.get_context("spawn")
        self.commands = ctx.Queue()
        self.width = ctx.Value("d", OPEN_WIDTH)
        self.error = ctx.Array(ctypes.c_char, 300)  # the typecode "c"'s type: a string with a .value
        self.process = ctx.Process(target=run, args=(host, force, self.commands, self.width, self.error),
                                   daemon=True, name="lila-franka-hand")
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # the child starts with Ctrl-C ignored
        try:
            self.process.start()
        finally:
            signal.signal(signal.SIGINT, previous)
        #: what the hand was last told; open to start with, as the session's gripper starts, so that a session
        #: leaves the hand as it finds it (never drops what it holds) until the person uses the gripper key
        self.closed = False

    def set(self, closed: bool) -> None:
        if closed != self.closed:
            self.closed = closed
            self.commands.put(closed)

    def close(self) -> None:
        self.commands.put(None)
        self.process.join(3.0)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(1.0)

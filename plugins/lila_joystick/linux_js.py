"""The Linux joystick API's event stream: 8-byte ``struct js_event {u32 time; s16 value; u8 type; u8 number}``.

The ``joystick`` input's ``linux-js`` backend (another input that needs a joystick's axes or buttons composes
the registry's ``joystick`` input, as the ``sip-puff`` input's switch box does; tests feed streams with ``pack``).

Type 0x01 is a button, 0x02 an axis; flag 0x80 marks the initial state the kernel sends on open. The device is
read non-blocking. An unplugged device (ENODEV) or the end of the stream (a FIFO whose writer closed) makes the
device disconnected; it is looked for again every ``reconnect_s``.
"""
from __future__ import annotations

import errno
import glob
import os
import struct

from lila_core import LilaError, now

EVENT = struct.Struct("<IhBB")
JS_BUTTON, JS_AXIS, JS_INIT = 0x01, 0x02, 0x80


def pack(time_ms: int, value: int, kind: int, number: int) -> bytes:
    """One js_event, as the kernel writes it (tests and tools feed streams with it)."""
    return EVENT.pack(time_ms & 0xFFFFFFFF, value, kind, number)


class LinuxJs:
    """The newest state of every axis (in [-1, 1]) and button of one event stream, read without blocking."""

    def __init__(self, path: str, reconnect_s: float):
        self.path, self.reconnect_s = path, reconnect_s
        self.fd: int | None = None
        self.buffer = b""
        self.axes: dict[int, float] = {}
        self.buttons: dict[int, bool] = {}
        self.got_data = False
        self.connected = False
        self.next_try = 0.0

    def open(self) -> None:
        if not os.path.exists(self.path):
            found = sorted(glob.glob("/dev/input/js*"))
            raise LilaError(f"joystick: {self.path} not found (found: {', '.join(found) or 'no joysticks'}); "
                            f"plug one in, set --set input.device=PATH, or use --input keyboard")
        self._open()

    def _open(self) -> bool:
        try:
            self.fd = os.open(self.path, os.O_RDONLY | os.O_NONBLOCK)
        except OSError:
            self.fd = None
            return False
        self.buffer, self.got_data, self.connected = b"", False, True
        return True

    def _drop(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
        self.fd, self.connected = None, False
        self.axes, self.buttons = {}, {}
        self.next_try = now() + self.reconnect_s

    def poll(self) -> bool:
        """Read whatever is waiting; True once the device's state is known (it has sent events)."""
        if self.fd is None:
            if now() < self.next_try or not self._open():
                self.next_try = max(self.next_try, now() + self.reconnect_s)
                return False
        fd = self.fd
        while fd is not None:
            try:
                chunk = os.read(fd, EVENT.size * 64)
            except BlockingIOError:
                break
            except OSError as exc:  # ENODEV: unplugged
                if exc.errno not in (errno.EAGAIN, errno.EINTR):
                    self._drop()
                    return False
                break
            if not chunk:
                if self.got_data:  # the stream ended: the writer went away
                    self._drop()
                    return False
                break  # nobody has written yet
            self.got_data = True
            self.buffer += chunk
        n = len(self.buffer) // EVENT.size
        for k in range(n):
            _, value, kind, number = EVENT.unpack_from(self.buffer, k * EVENT.size)
            if kind & ~JS_INIT & JS_AXIS:
                self.axes[number] = max(-1.0, value / 32767.0)
            elif kind & ~JS_INIT & JS_BUTTON:
                self.buttons[number] = bool(value)
        self.buffer = self.buffer[n * EVENT.size:]
        return self.got_data

    def close(self) -> None:
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None

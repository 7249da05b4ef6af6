"""Where the pressure comes from: a recorded trace, a CAN signal (through the ``can`` input), or sip/puff
switches on a joystick (read by the ``joystick`` input)."""
from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import lila_core
from lila_core import LilaError

log = logging.getLogger("lila.sip_puff")


class TraceSource:
    """JSON lines ``{"t": s, "kpa": p}`` sampled and held on the loop clock; None after the last line."""

    def __init__(self, path: Path, hold_s: float = 0.5):
        self.path, self.hold_s = Path(path), hold_s
        self.samples: list[tuple[float, float]] = []
        self.i = 0

    def open(self) -> None:
        if not self.path.is_file():
            raise LilaError(f"sip-puff: no such trace {self.path}")
        if not self.samples:  # read once: a session may open its device twice (see InputDevice)
            self._load()
        self.start: float | None = None  # it plays from the first read, the session's first step
        self.i = 0
        self.connected = True

    def _load(self) -> None:
        for n, line in enumerate(self.path.read_text().splitlines(), 1):
            if not line.strip():
                continue
            try:
                obj = json.loads(line)
                self.samples.append((float(obj["t"]), float(obj["kpa"])))
            except (ValueError, KeyError, TypeError) as exc:
                log.warning("%s:%d: malformed sample skipped (%s)", self.path.name, n, exc)

    def pressure(self) -> float | None:
        if self.start is None:
            self.start = lila_core.now()
        now = lila_core.now() - self.start
        while self.i + 1 < len(self.samples) and self.samples[self.i + 1][0] <= now:
            self.i += 1
        if not self.samples or now < self.samples[0][0] or now > self.samples[-1][0] + self.hold_s:
            return None
        return self.samples[self.i][1]

    def close(self) -> None:
        """Nothing to release."""


class CanSource:
    """A pressure signal in CAN frames, read by the registry's ``can`` input (composed, not imported): the signal
    becomes that input's one axis, scaled so ±1 is ±``full_kpa``."""

    def __init__(self, interface: str, channel: str, bitrate: int | None, signal: dict, timeout_s: float,  # type: ignore[type-arg]
                 full_kpa: float):
        self.full_kpa = full_kpa
        axis = {**signal, "scale": float(signal.get("scale", 1.0)) / full_kpa,
                "offset": float(signal.get("offset", 0.0)) / full_kpa}
        raw: dict[str, Any] = {"type": "can", "interface": interface, "channel": channel, "bitrate": bitrate,
                               "profile": None, "axes": [axis], "buttons": {}, "deadband": 0.0,
                               "frame_timeout_s": timeout_s}
        self.device = _compose("can", raw, "can", "input.signal")
        self.connected = False

    def open(self) -> None:
        self.device.open()

    def pressure(self) -> float | None:
        frame = self.device.read()
        self.connected = self.device.connected and frame is not None
        return None if frame is None else frame.axes[0] * self.full_kpa

    def close(self) -> None:
        self.device.close()


class SwitchSource:
    """Commercial sip/puff switches that present as joystick buttons: each pressed switch reads as a pressure
    beyond its level's threshold. The buttons are read by the registry's ``joystick`` input (composed, not
    imported), each held button one of its axes."""

    def __init__(self, device: str, buttons: dict[str, int], thresholds, reconnect_s: float = 1.0):  # type: ignore[no-untyped-def]
        self.names = list(buttons)
        raw = {"type": "joystick", "backend": "linux-js", "device": device, "axes": [], "buttons": {},
               "button_axes": [buttons[n] for n in self.names], "deadband": 0.0, "reconnect_s": reconnect_s}
        self.device = _compose("joystick", raw, "switch", "input.device")
        th = thresholds
        self.kpa = {"puff": th.soft_kpa + 0.5 * (th.hard_kpa - th.soft_kpa), "sip": -(th.soft_kpa + 0.5 * (
            th.hard_kpa - th.soft_kpa)), "hard_puff": th.hard_kpa * 1.5, "hard_sip": -th.hard_kpa * 1.5}

    def open(self) -> None:
        self.device.open()

    @property
    def connected(self) -> bool:
        return self.device.connected

    def pressure(self) -> float | None:
        frame = self.device.read()
        if frame is None:
            return None
        pressed = [name for name, held in zip(self.names, frame.axes) if held > 0.5]
        if not pressed:
            return 0.0
        return max((self.kpa[p] for p in pressed), key=abs)

    def close(self) -> None:
        self.device.close()


def _compose(kind: str, raw: dict, source: str, where: str) -> lila_core.InputDevice:  # type: ignore[type-arg]
    """The registry's ``kind`` input built from ``raw``, or a message naming the plugin ``source`` needs."""
    if lila_core.registry().find("inputs", kind) is None:
        raise lila_core.ConfigError(f"input.source: {source!r} needs the {kind} input plugin, which is not "
                                    "installed or is disabled")
    return lila_core.build_component("inputs", raw, where)

"""What a session looks like in rerun, on one timeline (``session``, in seconds of session time):

- ``arm/q`` the joint positions, ``arm/command`` what the controller asked for and ``arm/command_safe`` what passed
  the safety filter (rad/s), ``arm/gripper`` (1 closed);
- ``input/axes`` the device's axes; ``tool/position`` the tool's point and ``tool/path`` its path so far;
- ``camera`` the camera's frames; ``safety`` a line whenever the filter's events change; ``instruction`` each
  instruction with what it was understood as (and the reset's words); ``events`` the device's events.

The display (display.py) and ``lila view`` (view_command.py) both log through :class:`SessionRecording`.
"""
from __future__ import annotations

import uuid
from pathlib import Path

import numpy as np

from lila_core import LilaError

TIMELINE = "session"
#: the tool's path is logged again every this many steps (a line strip of all of it so far)
PATH_EVERY = 10


def _rerun():  # type: ignore[no-untyped-def]
    try:
        import rerun as rr
    except ImportError:
        raise LilaError("rerun recordings need rerun-sdk (pip install -e '.[rerun]')") from None
    return rr


class SessionRecording:
    """A recording stream of one session, written to ``save`` (an .rrd file) or sent to a viewer it spawns."""

    def __init__(self, name: str, save: Path | None = None, spawn: bool = False):
        self.rr = rr = _rerun()
        self.stream = rr.RecordingStream("lila", recording_id=uuid.uuid4())
        if save is not None:
            Path(save).parent.mkdir(parents=True, exist_ok=True)
            self.stream.save(str(save))
        elif spawn:
            self.stream.spawn()
        self.stream.send_recording_name(name)
        self.path: list[list[float]] = []
        self.safety: tuple[str, ...] = ()
        self.steps = 0
        self.t = 0.0

    def _at(self, t: float) -> None:
        self.t = float(t)
        self.stream.set_time(TIMELINE, duration=self.t)

    def step(self, record: dict) -> None:
        rr, log = self.rr, self.stream.log
        self._at(record["t"])
        log("arm/q", rr.Scalars(np.asarray(record["q"], dtype=float)))
        if record.get("cmd") is not None:
            log("arm/command", rr.Scalars(np.asarray(record["cmd"], dtype=float)))
        log("arm/command_safe", rr.Scalars(np.asarray(record["cmd_safe"], dtype=float)))
        log("arm/gripper", rr.Scalars(float(bool(record["gripper"]))))
        axes = record.get("axes")
        if axes:
            log("input/axes", rr.Scalars(np.nan_to_num(np.asarray([np.nan if a is None else a for a in axes],
                                                                   dtype=float))))
        if record.get("ee") is not None:
            self.path.append([float(x) for x in record["ee"]])
            log("tool/position", rr.Points3D([self.path[-1]], radii=0.01))
            if self.steps % PATH_EVERY == 0 and len(self.path) > 1:
                log("tool/path", rr.LineStrips3D([self.path]))
        safety = tuple(record.get("safety") or ())
        if safety != self.safety:
            self.safety = safety
            log("safety", rr.TextLog(", ".join(safety) or "ok",
                                     level=rr.TextLogLevel.WARN if safety else rr.TextLogLevel.INFO))
        if record.get("events"):
            log("events", rr.TextLog(", ".join(sorted(map(str, record["events"])))))
        if record.get("reset"):
            log("instruction", rr.TextLog(str(record["reset"])))
        self.steps += 1

    def grounded(self, t: float, info: dict) -> None:
        self._at(t)
        said = (f"{info['utterance']!r} -> {info['exemplar']!r} ({info['task']}, similarity "
                f"{info['similarity']:.2f}): {'accepted' if info['accepted'] else 'not accepted'}")
        self.stream.log("instruction", self.rr.TextLog(said))

    def instruction(self, t: float, text: str) -> None:
        self._at(t)
        self.stream.log("instruction", self.rr.TextLog(text))

    def frame(self, image: np.ndarray, t: float) -> None:
        self._at(t)
        self.stream.log("camera", self.rr.Image(np.ascontiguousarray(image)))

    def close(self) -> None:
        if len(self.path) > 1:  # the whole path, at the session's last moment (on whichever thread closes)
            self._at(self.t)
            self.stream.log("tool/path", self.rr.LineStrips3D([self.path]))
        self.stream.flush()
        self.stream.disconnect()

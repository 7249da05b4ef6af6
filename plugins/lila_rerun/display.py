"""The ``rerun`` display (``--ui rerun``): the session as a rerun recording, live in a viewer it spawns, or written
headless to ``ui.save`` (an .rrd file that ``rerun FILE.rrd`` opens later)."""
from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from lila_core import ConfigError, Display, DisplaySession

from .recording import SessionRecording

log = logging.getLogger("lila.rerun")


class RerunConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    save: Path | None = Field(None, description="write the recording to this .rrd file (no viewer needed)")
    spawn: bool | None = Field(None, description="start a rerun viewer (default: when there is a display and "
                                                 "no save file)")
    frame_hz: float = Field(2.0, ge=0, le=20, description="camera frames per second in the recording (0: none)")
    frame_scale: float = Field(0.5, ge=0.1, le=1.0, description="frame size, as a fraction of the camera's")


class RerunDisplay(Display):
    def __init__(self, config: RerunConfig):
        self.config = config
        self.frame_hz, self.frame_scale = config.frame_hz, config.frame_scale
        self.recording: SessionRecording | None = None
        self.t = 0.0

    def start(self, session: DisplaySession) -> None:
        c = self.config
        spawn = c.spawn if c.spawn is not None else c.save is None
        if c.save is None and (not spawn or not os.environ.get("DISPLAY")):
            raise ConfigError("ui: the rerun viewer needs a display; give --set ui.save=FILE.rrd to write the "
                            "recording instead (open it later with `rerun FILE.rrd`)")
        self.recording = SessionRecording("lila session", save=c.save, spawn=spawn)
        if c.save is not None:
            log.info("rerun recording: %s (open it with `rerun %s`)", c.save, c.save)

    def step(self, record: dict) -> None:
        self.t = float(record["t"])
        self.recording.step(record)  # type: ignore[union-attr]

    def frame(self, image: np.ndarray, t: float) -> None:
        self.recording.frame(image, t)  # type: ignore[union-attr]

    def event(self, name: str, info: dict) -> None:
        if self.recording is None:
            return
        if name == "grounded":
            self.recording.grounded(self.t, info)
        elif name in ("warning", "notice") and info.get("message"):
            self.recording.instruction(self.t, str(info["message"]))

    def close(self) -> None:
        if self.recording is not None:
            self.recording.close()

"""The web display: serves the operator's page for the session and turns what the page sends into the only
things a display may do, instructions and the core events (see :class:`lila_core.DisplaySession`)."""
from __future__ import annotations

import io
import logging
import math
import secrets
import sys
import time

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, FilePath, SecretStr, field_validator, model_validator

from lila_core import CORE_EVENTS, Display, DisplaySession
from lila_core.display import AT_LIMIT, MAX_INSTRUCTION, MISSED, NO_MODES, GraspCheck, ending, holds, speed_of
from lila_core.speech import screen

from .server import OperatorPage, is_loopback

log = logging.getLogger("lila.web")


#: ``ui.token: none``: no token, an explicit opt-out allowed on loopback only
NO_TOKEN = "none"


class WebConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    host: str = Field("127.0.0.1", description="address to serve on")
    port: int = Field(8765, ge=0, le=65535, description="port (0 picks a free one)")
    token: SecretStr | None = Field(None, description="required on every request; generated for each session "
                                    "when not given; 'none' turns it off (loopback only)")
    allow_hosts: list[str] = Field(default_factory=list, description="host names the page may be reached by, "
                                   "besides the bound address and localhost")
    allow_origins: list[str] = Field(default_factory=list, description="other origins (scheme://host:port) "
                                     "whose pages may open the session's WebSocket")
    frame_hz: float = Field(5.0, gt=0, le=20, description="camera frames per second sent to the page")
    frame_scale: float = Field(1.0, ge=0.1, le=1.0, description="frame size, as a fraction of the camera's "
                               "(the whole: a newcomer could not judge a 2 cm offset at half)")
    jpeg_quality: int = Field(75, ge=20, le=95)
    tls_cert: FilePath | None = Field(None, description="certificate (PEM) to serve the page over HTTPS/WSS with; "
                                      "with tls_key")
    tls_key: FilePath | None = Field(None, description="the certificate's private key (PEM)")

    @field_validator("token")
    @classmethod
    def _token_length(cls, token: SecretStr | None) -> SecretStr | None:
        if token is not None and token.get_secret_value() != NO_TOKEN and len(token.get_secret_value()) < 8:
            raise ValueError(f"a token has at least 8 characters (or is {NO_TOKEN!r}, loopback only)")
        return token

    @model_validator(mode="after")
    def _no_token_on_loopback_only(self) -> WebConfig:
        if self.token is not None and self.token.get_secret_value() == NO_TOKEN and not is_loopback(self.host):
            raise ValueError(f"token: {NO_TOKEN!r} is allowed on loopback only; {self.host} is reachable from "
                             "other machines")
        if (self.tls_cert is None) != (self.tls_key is None):
            raise ValueError("tls_cert and tls_key go together: the certificate and its private key")
        return self


class WebDisplay(Display):
    takes_instructions = True
    shows_arm = True

    def __init__(self, config: WebConfig):
        self.config = config
        self.frame_hz, self.frame_scale = config.frame_hz, config.frame_scale
        self.page: OperatorPage | None = None
        self.grasp = GraspCheck()
        self.speed: str | None = None  # the device's speed (slow, normal) once it said one
        self.session: DisplaySession | None = None

    def start(self, session: DisplaySession) -> None:
        c = self.config
        given = c.token.get_secret_value() if c.token is not None else None
        token = None if given == NO_TOKEN else given or secrets.token_urlsafe(18)
        self.session = session
        tls = (str(c.tls_cert), str(c.tls_key)) if c.tls_cert is not None and c.tls_key is not None else None
        self.page = OperatorPage(c.host, c.port, token, self.handle, tuple(c.allow_hosts), tuple(c.allow_origins),
                                 tls=tls, require_enable=session.require_enable)
        self.page.start()
        print(f"operator page: {self.page.url}", file=sys.stderr, flush=True)  # the one place the token is shown
        if token is None:
            log.warning("ui.token is 'none': any program on this machine may drive the arm through the page "
                        "(other web pages are still refused by the Origin and Host checks)")
        if tls is None and not is_loopback(c.host):
            log.warning("ui.host %s is reachable from other machines and the page is served without TLS: its token, "
                        "instructions and camera cross the network readable by anyone on it; give ui.tls_cert and "
                        "ui.tls_key to serve it over HTTPS", c.host)

    # -- what the page may do ------------------------------------------------------------------------------
    def handle(self, message: dict) -> str | None:
        """Act on one message from the page; return why it is refused, or None."""
        assert self.session is not None and self.page is not None
        kind = message.get("type")
        if kind == "instruction":
            text = message.get("text")
            if isinstance(text, str) and screen(text).kind == "stop":  # STOP, with or without a grounding
                self.session.send_event("stop")
                if len(text) <= MAX_INSTRUCTION:  # the answer ("STOP: ...") on the page, when it can be given
                    self.session.submit_instruction(text)
                return None
            if not self.session.has_grounding:
                return "this session has no grounding: instructions are not used"
            self.session.submit_instruction(text)  # a ValueError says what is wrong with it
            return None
        if kind == "event":
            name = message.get("name")
            if name not in CORE_EVENTS:
                return f"unknown event {name!r}"
            if name == "enable":  # the core ignores a display's enable; the page says so rather than pretend
                return ("'enable' is not a button: the dead-man switch is the input device's own (with the page's "
                        "pad, hold its Hold-to-move control)")
            self.session.send_event(name)
            if name == "stop":
                log.warning("STOP from the operator's page")
            return None
        if kind == "pad":
            axes = message.get("axes")
            if not (isinstance(axes, list) and len(axes) == 2 and all(
                    isinstance(a, int | float) and not isinstance(a, bool) and math.isfinite(a) and -1 <= a <= 1
                    for a in axes)):
                return "pad axes must be two numbers in [-1, 1]"
            enable = message.get("enable", False)
            if not isinstance(enable, bool):
                return "pad enable must be true or false"
            self.page.set_pad((float(axes[0]), float(axes[1])), time.perf_counter(), enable)
            return None
        return f"unknown message type {kind!r}"

    # -- what the session tells the page -------------------------------------------------------------------
    def step(self, record: dict) -> None:
        safety = list(record.get("safety") or [])
        reasons = holds(safety, self.session.reconnect if self.session is not None else None)
        if "joint_limit" in safety:
            reasons.append(f"a joint is {AT_LIMIT}")
        if record.get("ramp"):  # the session's end: why it ended, never a STOP nobody pressed
            reasons = [ending(self.session.ended_by if self.session is not None else None)]
        notice = record.get("reset") or record.get("notice")  # what a reset did (or why it was not done)
        if "mode" in record.get("events", ()) and record.get("mode") is None:
            notice = NO_MODES
        missed = self.grasp.said
        notice = self.grasp.step(record) or notice
        if notice:
            self.page.publish({"type": "notice", "message": notice})  # type: ignore[union-attr]
        elif missed and not self.grasp.said:  # the gripper opened again: "closed on nothing" is over
            self.page.publish({"type": "notice", "message": "", "ends": MISSED})  # type: ignore[union-attr]
        for event in record.get("events", ()):
            self.speed = speed_of(str(event)) or self.speed  # a device's speed key (the keyboard's f)
        cmd = record.get("cmd_safe") or []
        self.page.publish_status({  # type: ignore[union-attr]
            "type": "status", "t": record["t"], "mode": record.get("mode"), "gripper": bool(record["gripper"]),
            "progress": record.get("progress", {}), "task": record.get("task"), "safety": safety,
            "holds": reasons, "moving": bool(cmd) and float(np.max(np.abs(cmd))) > 1e-3,
            "instruction": record.get("instruction"), "axes": record.get("axes"), "ramp": bool(record.get("ramp")),
            "speed": self.speed,
        })

    def frame(self, image: np.ndarray, t: float) -> None:
        from PIL import Image

        buffer = io.BytesIO()
        Image.fromarray(image).save(buffer, format="JPEG", quality=self.config.jpeg_quality)
        self.page.publish_frame(buffer.getvalue())  # type: ignore[union-attr]

    def event(self, name: str, info: dict) -> None:
        if self.page is not None:
            self.page.publish({**info, "type": name})

    def for_device(self) -> OperatorPage | None:
        """The page the session serves, for the web input's pad."""
        return self.page

    def close(self) -> None:
        if self.page is not None:
            time.sleep(0.2)  # let the last status and "ended" reach the open pages
            self.page.close()

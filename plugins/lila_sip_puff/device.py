"""The ``sip-puff`` input: decoded levels mapped to axes (two axes, or one for 1-D models) and events."""
from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

import lila_core
from lila_core import ConfigError, InputDevice, InputFrame

from .decoder import SipPuffDecoder, Thresholds
from .sources import CanSource, SwitchSource, TraceSource


class SipPuffConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    source: Literal["trace", "can", "switch"] = Field("switch", description="where the pressure comes from")
    path: Path | None = Field(None, description="trace: JSON lines {t, kpa}")
    interface: str = Field("socketcan", description="can: python-can interface")
    channel: str = Field("can0", description="can: bus channel")
    bitrate: int | None = Field(None, gt=0)
    signal: dict = Field(default_factory=lambda: {"id": 0x200, "start": 0, "size": 2, "signed": True, "scale": 0.001},
                         description="can: where the pressure sits, in kPa, as a `can` input signal (default: id "
                                     "0x200, int16 LE, Pa)")
    full_kpa: float = Field(10.0, gt=0, description="can: the largest |pressure| read; beyond it, clipped")
    device: str = Field("/dev/input/js0", description="switch: joystick device of the switch box")
    switch_buttons: dict[str, int] = Field(default_factory=lambda: {"puff": 0, "sip": 1},
                                           description="switch: puff/sip/hard_puff/hard_sip -> button")
    soft_kpa: float = Field(0.5, gt=0, description="|pressure| for a soft sip or puff")
    hard_kpa: float = Field(2.0, gt=0, description="|pressure| for a hard sip or puff")
    hysteresis_kpa: float = Field(0.15, ge=0, description="how far below a threshold a level is left")
    dwell_s: float = Field(0.08, ge=0, le=1, description="a level must be called for this long")
    long_s: float = Field(1.0, gt=0, le=10, description="a hard sip this long fires long_sip_event")
    long_sip_event: str = Field("mode", description="event of a long hard sip: mode, gripper, …")
    mapping: Literal["2d", "1d"] = Field("2d", description="2d: soft = axis 1, hard = axis 2; 1d: one axis")
    soft_speed: float = Field(0.5, gt=0, le=1, description="1d: axis value of a soft sip or puff")
    timeout_s: float = Field(0.25, gt=0, le=5, description="can: no frame for this long is no input")


def axes_for(level: str, mapping: str, soft_speed: float) -> tuple[float, ...]:
    sign = 1.0 if level.endswith("puff") else -1.0
    if mapping == "1d":
        value = 0.0 if level == "neutral" else sign * (1.0 if level.startswith("hard") else soft_speed)
        return (value,)
    if level == "neutral":
        return (0.0, 0.0)
    return (sign, 0.0) if level.startswith("soft") else (0.0, sign)


class SipPuffInput(InputDevice):
    def __init__(self, config: SipPuffConfig):
        if config.hard_kpa <= config.soft_kpa + config.hysteresis_kpa:
            raise ConfigError("input.hard_kpa: must exceed soft_kpa + hysteresis_kpa")
        self.config = c = config
        self.thresholds = Thresholds(c.soft_kpa, c.hard_kpa, c.hysteresis_kpa, c.dwell_s, c.long_s)
        self.decoder = SipPuffDecoder(self.thresholds)
        if c.source == "trace":
            if c.path is None:
                raise ConfigError("input.path: required with source: trace")
            self.source: TraceSource | CanSource | SwitchSource = TraceSource(c.path)
        elif c.source == "can":
            if c.full_kpa <= c.hard_kpa:
                raise ConfigError("input.full_kpa: must exceed hard_kpa")
            self.source = CanSource(c.interface, c.channel, c.bitrate, c.signal, c.timeout_s, c.full_kpa)
        else:
            self.source = SwitchSource(c.device, c.switch_buttons, self.thresholds)

    def open(self) -> None:
        self.source.open()

    def read(self) -> InputFrame | None:
        kpa = self.source.pressure()
        self.connected = bool(self.source.connected)
        if kpa is None:
            self.decoder = SipPuffDecoder(self.thresholds)  # start from neutral when the signal returns
            return None
        level, fired = self.decoder.update(kpa, lila_core.now())
        events = frozenset({self.config.long_sip_event}) if fired else frozenset()
        if self.decoder.holding_long:
            level = "neutral"
        return InputFrame(axes=axes_for(level, self.config.mapping, self.config.soft_speed), events=events)

    def close(self) -> None:
        self.source.close()

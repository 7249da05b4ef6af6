"""Where a value sits in a CAN frame: arbitration id, byte offset and size, signedness, byte order, bit, scale."""
from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator


class Signal(BaseModel):
    model_config = ConfigDict(extra="forbid")
    id: int = Field(ge=0, le=0x1FFFFFFF, description="arbitration id of the frame that carries it")
    start: int = Field(0, ge=0, le=63, description="first byte")
    size: Literal[1, 2, 4] = Field(1, description="bytes")
    signed: bool = False
    endian: Literal["little", "big"] = "little"
    bit: int | None = Field(None, ge=0, le=31, description="a single bit of the value (buttons)")
    scale: float = 1.0
    offset: float = 0.0

    @model_validator(mode="after")
    def _bit_fits(self) -> Signal:
        if self.bit is not None and self.bit >= 8 * self.size:
            raise ValueError(f"bit {self.bit} does not fit in {self.size} byte(s)")
        return self

    def decode(self, data: bytes) -> float | None:
        """The scaled value, or None when the frame is too short to hold it."""
        raw = data[self.start:self.start + self.size]
        if len(raw) < self.size:
            return None
        value = int.from_bytes(raw, self.endian, signed=self.signed and self.bit is None)
        if self.bit is not None:
            value = (value >> self.bit) & 1
        return value * self.scale + self.offset


def generic_joystick() -> tuple[list[Signal], dict[str, Signal]]:
    """The default profile, a generic 2-axis joystick frame (this project's convention, not a vendor's): id 0x100,
    bytes 0–1 and 2–3 the x and y axes as little-endian int16 (±32767 = full deflection), byte 4 a button mask
    (bit 0 gripper, 1 mode, 2 reset, 3 stop)."""
    axes = [Signal(id=0x100, start=0, size=2, signed=True, scale=1 / 32767),
            Signal(id=0x100, start=2, size=2, signed=True, scale=1 / 32767)]
    buttons = {name: Signal(id=0x100, start=4, size=1, bit=i)
               for i, name in enumerate(("gripper", "mode", "reset", "stop"))}
    return axes, buttons

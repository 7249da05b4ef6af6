"""Decoding terminal bytes into key names, including arrow-key escape sequences."""
from __future__ import annotations

ESC = 0x1B
ARROWS = {ord("A"): "up", ord("B"): "down", ord("C"): "right", ord("D"): "left"}
PLAIN = {ord(" "): "space"}


def decode(data: bytes) -> list[str]:
    """Key names in order: 'up', 'down', 'left', 'right', 'space', 'esc', or the lower-cased character."""
    keys: list[str] = []
    i = 0
    while i < len(data):
        b = data[i]
        if b == ESC:
            # CSI (ESC [ X) or SS3 (ESC O X) arrow; a lone ESC is the Escape key
            if i + 2 < len(data) and data[i + 1] in (ord("["), ord("O")) and data[i + 2] in ARROWS:
                keys.append(ARROWS[data[i + 2]])
                i += 3
                continue
            if i + 1 < len(data) and data[i + 1] in (ord("["), ord("O")):
                # another escape sequence (function keys…): skip to its final byte
                j = i + 2
                while j < len(data) and not (0x40 <= data[j] <= 0x7E):
                    j += 1
                i = j + 1
                continue
            keys.append("esc")
            i += 1
            continue
        if b in PLAIN:
            keys.append(PLAIN[b])
        elif 0x20 < b < 0x7F:
            keys.append(chr(b).lower())
        i += 1
    return keys

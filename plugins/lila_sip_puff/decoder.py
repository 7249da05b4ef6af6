"""Pressure (kPa; puff > 0, sip < 0) into five levels, without chatter.

A level is entered only after the pressure has called for it for ``dwell_s``; leaving a level needs the pressure
to fall ``hysteresis_kpa`` below the threshold that entered it. A hard sip held for ``long_s`` fires the
configured event once and stops moving until released.
"""
from __future__ import annotations

from dataclasses import dataclass

LEVELS = ("hard_sip", "soft_sip", "neutral", "soft_puff", "hard_puff")


@dataclass
class Thresholds:
    soft_kpa: float = 0.5
    hard_kpa: float = 2.0
    hysteresis_kpa: float = 0.15
    dwell_s: float = 0.08
    long_s: float = 1.0


def magnitude(level: str) -> int:
    return {"neutral": 0, "soft_sip": 1, "soft_puff": 1, "hard_sip": 2, "hard_puff": 2}[level]


class SipPuffDecoder:
    def __init__(self, thresholds: Thresholds):
        self.th = thresholds
        self.level = "neutral"
        self.candidate: str | None = None
        self.candidate_since = 0.0
        self.entered = 0.0
        self.long_fired = False

    def _classify(self, kpa: float) -> str:
        """The level the pressure calls for, with hysteresis in favour of the current level."""
        th, cur = self.th, self.level
        side = 1 if kpa > 0 else -1
        same_side = cur != "neutral" and (cur.endswith("puff") == (side > 0))
        keep = th.hysteresis_kpa if same_side else 0.0
        a = abs(kpa)
        hard = th.hard_kpa - (keep if magnitude(cur) == 2 else 0.0)
        soft = th.soft_kpa - (keep if magnitude(cur) >= 1 else 0.0)
        name = "puff" if side > 0 else "sip"
        if a >= hard:
            return f"hard_{name}"
        if a >= soft:
            return f"soft_{name}"
        return "neutral"

    def update(self, kpa: float, t: float) -> tuple[str, bool]:
        """(current level, whether the long-hard-sip action fired now)."""
        want = self._classify(kpa)
        if want == self.level:
            self.candidate = None
        elif want != self.candidate:
            self.candidate, self.candidate_since = want, t
        elif t - self.candidate_since >= self.th.dwell_s:
            self.level, self.entered, self.candidate, self.long_fired = want, t, None, False
        fired = False
        if self.level == "hard_sip" and not self.long_fired and t - self.entered >= self.th.long_s:
            self.long_fired = fired = True
        return self.level, fired

    @property
    def holding_long(self) -> bool:
        return self.level == "hard_sip" and self.long_fired

"""Reading a bus off the control loop: a python-can Notifier keeps the newest value of every configured signal.

A bus error (or a bus closed under us) stops the notifier and marks the reader failed; ``reopen`` tries again.
Freshness is judged on the machine's monotonic clock, since frames arrive in real time whatever the loop's clock.
"""
from __future__ import annotations

import logging
import threading
import time
from typing import TYPE_CHECKING, Any

from lila_core import LilaError

from .layout import Signal

if TYPE_CHECKING:
    import can

log = logging.getLogger("lila.can")


class CanReader:
    def __init__(self, interface: str, channel: str, bitrate: int | None, signals: dict[str, Signal]):
        self.interface, self.channel, self.bitrate = interface, channel, bitrate
        self.signals = signals
        self.by_id: dict[int, list[tuple[str, Signal]]] = {}
        for name, sig in signals.items():
            self.by_id.setdefault(sig.id, []).append((name, sig))
        self.values: dict[str, float] = {}
        self.last_frame: float | None = None
        self.error: str | None = None
        self.lock = threading.Lock()
        self.bus: can.BusABC | None = None
        self.notifier: can.Notifier | None = None

    def open(self) -> None:
        try:
            import can
        except ImportError:
            raise LilaError("can: python-can is not installed (pip install python-can)") from None
        kwargs: dict[str, Any] = {"interface": self.interface, "channel": self.channel}
        if self.bitrate:
            kwargs["bitrate"] = self.bitrate
        try:
            self.bus = can.Bus(**kwargs)
        except Exception as exc:
            raise LilaError(f"can: cannot open {self.interface} channel {self.channel!r}: {exc}") from None
        self.error = None
        self.notifier = can.Notifier(self.bus, [_Listener(self)], timeout=0.05)

    def on_message(self, msg) -> None:  # type: ignore[no-untyped-def]
        wanted = self.by_id.get(msg.arbitration_id)
        if not wanted or msg.is_error_frame:
            return
        decoded = {name: sig.decode(bytes(msg.data)) for name, sig in wanted}
        with self.lock:
            for name, value in decoded.items():
                if value is not None:
                    self.values[name] = value
            if any(v is not None for v in decoded.values()):
                self.last_frame = time.monotonic()

    def on_error(self, exc: Exception) -> None:
        with self.lock:
            first = self.error is None
            self.error = str(exc) or type(exc).__name__
        if first:
            log.warning("CAN bus %s: %s; no input until it comes back", self.channel, self.error)
            # stop the notifier from outside its own thread (stop() joins that thread)
            threading.Thread(target=self._stop_notifier, daemon=True).start()

    def _stop_notifier(self) -> None:
        notifier = self.notifier
        if notifier is not None:
            try:
                notifier.stop(timeout=1.0)
            except Exception:
                pass

    def snapshot(self, max_age_s: float) -> dict[str, float] | None:
        """The newest values, or None when the bus failed or no frame came within ``max_age_s``."""
        with self.lock:
            if self.error is not None or self.last_frame is None:
                return None
            if time.monotonic() - self.last_frame > max_age_s:
                return None
            return dict(self.values)

    def close(self) -> None:
        self._stop_notifier()
        if self.bus is not None:
            try:
                self.bus.shutdown()
            except Exception:
                pass
        self.bus = self.notifier = None


class _Listener:
    """The python-can listener protocol, forwarding to the reader."""

    def __init__(self, reader: CanReader):
        self.reader = reader

    def __call__(self, msg) -> None:  # type: ignore[no-untyped-def]
        self.reader.on_message(msg)

    def on_message_received(self, msg) -> None:  # type: ignore[no-untyped-def]
        self.reader.on_message(msg)

    def on_error(self, exc: Exception) -> None:
        self.reader.on_error(exc)

    def stop(self) -> None:
        """Nothing to release."""

"""A robot on the other end of ``rlpomcp deploy``'s JSON-lines link, scripted, in-process (tests only)."""

from __future__ import annotations

import io
import json
import threading
from collections.abc import Callable


class ScriptedRobot(io.TextIOBase):
    """Both ends of the link in one object, behaving as a stream: it records rlpomcp's lines (its
    stdout), and a read (its stdin) waits for the next request and answers request ``k`` (1-based) with
    ``reply(k, locations)``, a raw text line; after the last line (``done`` or ``abort``) reads see
    end-of-stream. ``reply`` may raise (an ``OSError``: the port failed) or block (a silent robot)."""

    def __init__(self, reply: Callable[[int, list], str]) -> None:
        self.reply = reply
        self.lines: list[dict] = []
        self.requests = 0
        self._changed = threading.Condition()

    def measures(self) -> list[dict]:
        """The measure requests received so far."""
        return [m for m in self.lines if m.get("type") == "measure"]

    def _over(self) -> bool:
        return bool(self.lines) and self.lines[-1].get("type") in ("done", "abort")

    def write(self, text: str) -> int:
        with self._changed:
            self.lines += [json.loads(line) for line in text.splitlines() if line.strip()]
            self._changed.notify_all()
        return len(text)

    def readline(self) -> str:
        with self._changed:
            self._changed.wait_for(lambda: len(self.measures()) > self.requests or self._over(), timeout=60)
            if len(self.measures()) <= self.requests:
                return ""
            self.requests += 1
            locations = self.measures()[self.requests - 1]["locations"]
        return self.reply(self.requests, locations)

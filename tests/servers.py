"""Helpers for tests that start a local server (the MLflow dashboard): a free port and a health wait."""

from __future__ import annotations

import socket
import subprocess
import time


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_until_healthy(port: int, proc: subprocess.Popen, timeout: float, what: str) -> None:
    """Wait until ``http://127.0.0.1:PORT/health`` answers 200; AssertionError naming ``what`` when
    ``proc`` exits first or ``timeout`` seconds pass."""
    import httpx

    deadline = time.monotonic() + timeout
    while True:
        try:
            if httpx.get(f"http://127.0.0.1:{port}/health", timeout=2).status_code == 200:
                return
        except httpx.HTTPError:
            pass
        assert time.monotonic() < deadline and proc.poll() is None, f"{what} did not come up"
        time.sleep(1)

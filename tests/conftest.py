"""Shared fixtures. One Ray session per test run lives in tests/rl/conftest.py."""

from __future__ import annotations

import os

os.environ.setdefault("RAY_AUTH_MODE", "disabled")
os.environ.setdefault("MPLBACKEND", "Agg")

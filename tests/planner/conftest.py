"""Fixtures of the planner tests (helpers live in ``planner_worlds.py``)."""

from __future__ import annotations

import pytest
from planner_worlds import make_world

from rlpomcp.world import World


@pytest.fixture(scope="module")
def world() -> World:
    return make_world()

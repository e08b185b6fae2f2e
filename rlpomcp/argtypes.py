"""argparse value types with bounds, so a bad number is one usage line (exit 2) before anything runs.

Each type's bounds appear in its error message; the options' ``help`` states them too.

Layer 1 of :data:`rlpomcp.layers.LAYERS`: may import its own package and the layers below (``rlpomcp``,
``errors``, ``layers``); never a layer above.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

#: Seeds are NumPy seeds: non-negative and below 2**32 (the same seed on every platform).
MAX_SEED = 2**32 - 1


def bounded_int(low: int, high: int) -> Callable[[str], int]:
    """An argparse type accepting integers in ``[low, high]``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{value} is out of range; use {low} to {high:,}")
        return value

    parse.__name__ = "integer"
    return parse


def bounded_float(low: float, high: float, *, low_open: bool = False) -> Callable[[str], float]:
    """An argparse type accepting finite numbers in ``[low, high]`` (``(low, high]`` if ``low_open``)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text!r} must be a finite number")
        if value < low or value > high or (low_open and value == low):
            bracket = "(" if low_open else "["
            raise argparse.ArgumentTypeError(f"{value:g} is out of range {bracket}{low:g}, {high:g}]")
        return value

    parse.__name__ = "number"
    return parse


seed = bounded_int(0, MAX_SEED)

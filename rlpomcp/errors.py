"""Errors a user can act on. The CLI prints them as one line and exits with ``exit_code``.

Layer 0 of :data:`rlpomcp.layers.LAYERS`: imports nothing of the package.
"""

from __future__ import annotations


class RlpomcpError(Exception):
    """Base of every error meant for the user: the message says what is wrong and how to fix it."""

    exit_code: int = 1


class UsageError(RlpomcpError):
    """A wrong name, a value out of range, a missing file: the command line or a config is at fault."""

    exit_code = 2


class DataError(RlpomcpError):
    """An input data file or reply cannot be used (no usable rows, all NaN, truncated...)."""

    exit_code = 2


class FetchError(RlpomcpError):
    """A server could not be reached or kept failing after retries."""

    exit_code = 1

"""``python -m benchmarks COMMAND``: the benchmarks' command line, parsed and run as ``rlpomcp``'s is.

Each module of :data:`COMMAND_MODULES` adds its command through ``register(subparsers)``; errors are one
``rlpomcp: error:`` line and exit 2, and every command takes ``--root``
(:func:`rlpomcp.cli.run`, :func:`rlpomcp.cli.assemble`).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from rlpomcp.cli import CommandParser, assemble, run

PROG = "python -m benchmarks"
#: Modules that add a command, in the order ``--help`` lists them.
COMMAND_MODULES = ("benchmarks.planner", "benchmarks.approx", "benchmarks.train", "benchmarks.gnn")


class BenchParser(CommandParser):
    """:class:`~rlpomcp.cli.CommandParser` under this program's name."""

    top = PROG


def build_parser() -> argparse.ArgumentParser:
    """The parser of every benchmark command."""
    parser = BenchParser(prog=PROG, description="Benchmark figures of rlpomcp (planner, training), as JSON.")
    return assemble(parser, COMMAND_MODULES)


def main(argv: Sequence[str] | None = None) -> int:
    """Run one benchmark command; returns its exit code."""
    return run(build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())

"""The ``rlpomcp`` command line.

Each area registers its own subcommands through a ``register(subparsers)`` function in the modules of
:data:`COMMAND_MODULES`; those modules import nothing heavy at import time. A user-facing error
(:class:`~rlpomcp.errors.RlpomcpError`) is printed as one line and the process exits with its code
(2 for usage errors). Benchmarks are not commands of the product: ``python -m benchmarks`` in a checkout,
parsed and run by :func:`run` the same way. Every command takes ``--root`` (:mod:`rlpomcp.roots`), defined
here once.

Layer 16 of :data:`rlpomcp.layers.LAYERS` (the command line): may import any module of the package.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import re
import sys
from collections.abc import Iterator, Sequence

from rlpomcp import __version__, cliflags
from rlpomcp.errors import RlpomcpError, UsageError
from rlpomcp.progress import announce_compilation
from rlpomcp.roots import ROOT_ENV, set_project_root

#: Modules that add subcommands, in the order ``rlpomcp --help`` lists them.
COMMAND_MODULES = (
    "rlpomcp.data.cli",
    "rlpomcp.simulate",
    "rlpomcp.experiments.cli",
    "rlpomcp.evaluation.cli",
    "rlpomcp.search.oracle",
    "rlpomcp.deploy.cli",
    "rlpomcp.deploy.simrobot",
    "rlpomcp.search.cli",
    "rlpomcp.rl.policies",
)


class CommandParser(argparse.ArgumentParser):
    """argparse whose errors are one ``rlpomcp: error: ...`` line with exit code 2 (argparse's own code for
    usage errors), and which reads ``--area -5,0,3,7`` (a negative number or list) as a value, not an option.
    ``top`` is the program name of the whole command line, left out of the error's command name.
    """

    top = "rlpomcp"

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-(\.?\d|inf|nan)\S*$", re.IGNORECASE)

    def error(self, message: str) -> None:  # type: ignore[override]
        command = self.prog.removeprefix(self.top).strip()
        where = f"{command}: " if command else ""
        self.exit(2, f"rlpomcp: error: {where}{message} (see `{self.prog} --help`)\n")


def build_parser() -> argparse.ArgumentParser:
    """The full parser with every registered subcommand."""
    parser = CommandParser(
        prog="rlpomcp", description="Learned parameter selection for POMCP informative path planning."
    )
    parser.add_argument("--version", action="version", version=f"rlpomcp {__version__}")
    return assemble(parser, COMMAND_MODULES)


def assemble(parser: argparse.ArgumentParser, modules: Sequence[str]) -> argparse.ArgumentParser:
    """Give ``parser`` ``-v``, the subcommands each of ``modules`` registers (its ``register(sub)``) and
    ``--root`` on every runnable command: how the product's and the benchmarks' parsers are built."""
    cliflags.verbose(parser)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=type(parser))
    for name in modules:
        importlib.import_module(name).register(sub)
    add_root(parser)
    return parser


def add_root(parser: argparse.ArgumentParser) -> None:
    """Give every runnable command of ``parser`` the one ``--root`` flag (:func:`rlpomcp.cliflags.root`)."""
    for command in _leaf_parsers(parser):
        if "--root" not in command._option_string_actions:
            cliflags.root(command)


def _leaf_parsers(parser: argparse.ArgumentParser) -> Iterator[argparse.ArgumentParser]:
    """The parsers of the runnable commands (those without subcommands of their own), depth first."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield parser
        return
    for action in subs:
        for child in dict.fromkeys(action.choices.values()):  # aliases share a parser
            yield from _leaf_parsers(child)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script."""
    return run(build_parser(), argv)


def run(parser: argparse.ArgumentParser, argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` with ``parser`` and run the command's ``func`` under the project root, a user-facing
    error (:class:`~rlpomcp.errors.RlpomcpError`) printed as one line; returns the exit code."""
    try:
        args = parser.parse_args(argv)
    except SystemExit as stop:  # a usage error (one line already printed), --help or --version
        return stop.code if isinstance(stop.code, int) else 2
    level = logging.INFO if args.verbose else logging.WARNING
    logging.basicConfig(level=level, format="%(levelname)s %(message)s")
    before = os.environ.get(ROOT_ENV)
    try:
        args.root = set_project_root(getattr(args, "root", None))
        if args.root.exists() and not args.root.is_dir():
            raise UsageError(f"--root {args.root} is a file; give the folder that holds (or will hold) runs/")
        announce_compilation()
        return int(args.func(args) or 0)
    except RlpomcpError as err:
        print(f"rlpomcp: error: {' '.join(str(err).split())}", file=sys.stderr)  # always one line
        return err.exit_code
    except KeyboardInterrupt:
        print("rlpomcp: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (`rlpomcp ... | head`): stop quietly, as a Unix tool does.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    finally:  # a caller running several commands in one process gets each one's own root
        if before is None:
            os.environ.pop(ROOT_ENV, None)
        else:
            os.environ[ROOT_ENV] = before


if __name__ == "__main__":
    sys.exit(main())

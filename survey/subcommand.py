"""The one way a survey module becomes a `survey NAME` subcommand and a `python -m` program.

Each command module defines `add_arguments(parser)` (which sets `func(args) -> exit code`);
`survey/cli.py` calls its `register(subparsers)`, and `python -m survey.X` calls its `main()`.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterable

AddArguments = Callable[[argparse.ArgumentParser], None]


def add_subcommand(
    subparsers: argparse._SubParsersAction,
    name: str,
    help_text: str,
    module_doc: str | None,
    add_arguments: AddArguments,
) -> argparse.ArgumentParser:
    """Add `survey NAME`, described by the first paragraph of the module's docstring."""
    parser = subparsers.add_parser(name, help=help_text, description=(module_doc or "").split("\n\n")[0])
    add_arguments(parser)
    return parser


def run_standalone(
    prog: str, add_arguments: AddArguments, argv: Iterable[str] | None, description: str | None = None
) -> int:
    """Parse `argv` (default: sys.argv) for the command alone and run its handler."""
    parser = argparse.ArgumentParser(prog=prog, description=description)
    add_arguments(parser)
    args = parser.parse_args(list(argv) if argv is not None else None)
    return args.func(args)

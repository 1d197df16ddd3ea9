"""`survey`: plan photo surveys and estimate yield.

Subcommands: ``plan`` and ``show`` (the planner, `survey.plan_cli`), and — from the vision stack, when
it is installed — ``train``, ``count``, ``yield`` and ``serve``; plus ``fly`` (fly a plan on a MAVLink
vehicle, `survey.fly`) and ``demo`` (the whole field workflow, `survey.field_demo`). The planner must never
need torch, so the vision commands are registered from their modules only if those import; a command whose module
cannot be imported still appears, and says what is missing when run. ``survey plan`` and ``survey show``
do not import them at all.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Iterable

# (subcommand, module with register(subparsers), what it needs) — the yield/vision stack's commands.
EXTENSIONS: tuple[tuple[str, str, str], ...] = (
    ("train", "survey.training", "the vision extra (pip install -e '.[vision]')"),
    ("count", "survey.counting.cli", "the vision extra (pip install -e '.[vision]')"),
    ("count-batch", "survey.batch.cli", "the vision extra (and '.[scale]' for --engine ray)"),
    ("yield", "survey.yield_model", "numpy"),
    ("calibrate", "survey.calibration", "numpy"),
    ("export-model", "survey.counting.onnx_detector", "the vision extra and onnxruntime"),
    ("serve", "survey.service.cli", "the vision extra (pip install -e '.[vision]')"),
    ("fly", "survey.fly", "pymavlink"),
    ("capture", "survey.capture.cli", "pymavlink, piexif and httpx"),
    ("demo", "survey.field_demo", "the vision extra (pip install -e '.[vision]')"),
)
PLANNER_COMMANDS = ("plan", "show")


def _register_extension(sub: argparse._SubParsersAction, name: str, module: str, needs: str) -> None:
    try:
        mod = importlib.import_module(module)
        register = mod.register
    except (ImportError, AttributeError) as exc:
        reason = f"{type(exc).__name__}: {exc}"
        p = sub.add_parser(name, help=f"(unavailable: {reason}; needs {needs})", add_help=False)
        p.add_argument("rest", nargs=argparse.REMAINDER)

        def unavailable(args: argparse.Namespace, _reason: str = reason, _needs: str = needs) -> int:
            print(f"survey {name}: unavailable here ({_reason}); it needs {_needs}", file=sys.stderr)
            return 2

        p.set_defaults(func=unavailable)
        return
    before = len(sub._choices_actions)
    register(sub)
    # argparse %-formats help strings; a literal "95 %" in a registered command's help would make
    # `survey --help` crash, so escape bare % signs in what the extension just added.
    for action in sub._choices_actions[before:]:
        if action.help and "%" in action.help and "%(" not in action.help:
            action.help = action.help.replace("%", "%%")


def build_parser(include_extensions: bool = True) -> argparse.ArgumentParser:
    from survey import plan_cli

    parser = argparse.ArgumentParser(prog="survey", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    plan_cli.register(sub)
    if include_extensions:
        for name, module, needs in EXTENSIONS:
            _register_extension(sub, name, module, needs)
    return parser


def main(argv: Iterable[str] | None = None) -> int:
    args_list = list(sys.argv[1:] if argv is None else argv)
    # The planner's commands never import the vision modules (fast start, no torch needed).
    planner_only = bool(args_list) and args_list[0] in PLANNER_COMMANDS
    parser = build_parser(include_extensions=not planner_only)
    args = parser.parse_args(args_list)
    func = getattr(args, "func", None)
    if func is None:
        parser.print_help()
        return 2
    return int(func(args) or 0)


if __name__ == "__main__":
    raise SystemExit(main())

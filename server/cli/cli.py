"""The `airship-studio` command line (DESIGN.md §6).

Each sub-command lives in the module that does its work; that module exposes
``configure(parser)`` (its arguments) and ``run(args) -> int`` (exit code).
Modules are imported only when their command runs, so `airship-studio info`
does not pay for viser or FastAPI.
"""

from __future__ import annotations

import argparse
import importlib
import sys

#: command → (module, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "serve": ("server.cli.serve", "run the studio (prints the URL to open)"),
    "demos": ("server.cli.demos", "regenerate the bundled demonstrations with the synthetic pilot"),
    "train": ("server.learning.training", "train a learner from recordings"),
    "mission": ("server.learning.missions", "fly a learner on a task into a recording"),
    "practice": (
        "server.learning.practice",
        "a learner practises a task in the simulator (a new learner)",
    ),
    "sweep": (
        "server.learning.sweeps.cli",
        "search learner parameters x seeds x tasks on Ray (a preset of the best)",
    ),
    "reproduce": ("server.cli.reproduce", "re-run the dissertation's case studies"),
    "info": ("server.recording.info", "summarise an MCAP recording"),
    "bench": ("server.cli.benchmarks", "print the performance table"),
}


def build_parser(argv: list[str]) -> argparse.ArgumentParser:
    """The top-level parser; only the chosen command's module is imported."""
    parser = argparse.ArgumentParser(prog="airship-studio", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    chosen = next((a for a in argv if not a.startswith("-")), None)
    for name, (module_name, help_text) in COMMANDS.items():
        command_parser = sub.add_parser(name, help=help_text, description=help_text)
        if name == chosen:
            module = importlib.import_module(module_name)
            module.configure(command_parser)
            command_parser.set_defaults(run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `airship-studio` script."""
    args_list = sys.argv[1:] if argv is None else argv
    args = build_parser(args_list).parse_args(args_list)
    return int(args.run(args) or 0)


if __name__ == "__main__":
    sys.exit(main())

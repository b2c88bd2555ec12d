"""The command line: the sub-command table (:mod:`server.cli.cli`), the commands that live
nowhere else (demos, reproduce), and the benchmarks of `bench`."""

from server.cli.cli import main

__all__ = ["main"]

"""The ``biped-mj`` command line. Bad input gives a one-line error and exit status 2.

One module per command group registers its sub-commands (:mod:`biped_mj.cli.registry`); the
library below never imports this package. Errors: :class:`~biped_mj.errors.BipedError` (bad
input, raised by the library or by the argument helpers) and the file errors of a path the
user named are reported in one line with exit status 2; anything else is a bug and keeps its
traceback (exit status 1).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

from biped_mj.cli.registry import COMMANDS  # noqa: E402
from biped_mj.errors import BipedError  # noqa: E402

#: the modules that register sub-commands; a missing one is an error, never a silent gap
COMMAND_MODULES = (
    "biped_mj.cli.rollout",
    "biped_mj.cli.grid",
    "biped_mj.cli.viz",
    "biped_mj.cli.tune_cpg",
    "biped_mj.cli.datasets",
    "biped_mj.cli.tune_pid",
    "biped_mj.cli.train",
    "biped_mj.cli.eval",
    "biped_mj.cli.results",
    "biped_mj.cli.demo",
)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def make_parser() -> argparse.ArgumentParser:
    for mod in COMMAND_MODULES:
        importlib.import_module(mod)
    parser = _Parser(prog="biped-mj", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, (add_args, fn) in COMMANDS.items():
        p = sub.add_parser(name, help=(fn.__doc__ or "").strip().split("\n")[0])
        add_args(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    _, fn = COMMANDS[args.command]
    try:
        return int(fn(args) or 0)
    except (BipedError, FileExistsError, FileNotFoundError, IsADirectoryError,
            NotADirectoryError, PermissionError) as e:  # fmt: skip
        print(f"biped-mj {args.command}: error: {_one_line(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


def _one_line(e: BaseException) -> str:
    text = str(e) if not isinstance(e, OSError) or not e.filename else (
        f"{e.filename}: {e.strerror or e}")  # fmt: skip
    return " ".join(text.split())


if __name__ == "__main__":
    sys.exit(main())

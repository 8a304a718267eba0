"""The ``biped-mj`` command line. Bad input gives a one-line error and exit status 2.

One module per command group registers its sub-commands (:mod:`biped_mj.cli.registry`); the
library below never imports this package. Errors: :class:`~biped_mj.errors.BipedError` (bad
input, raised by the library or by the argument helpers) and the file errors of a path the
user named are reported in one line with exit status 2; anything else is a bug and keeps its
traceback (exit status 1). Every output path is checked (a directory, a parent that is not a
writable directory) before any simulation starts.

Outputs: every command REPLACES its output files, atomically and only once it has succeeded
(a temporary file beside the target, renamed over it): an existing file is never an error,
and a failed, interrupted (Ctrl-C, exit status 130) or terminated (SIGTERM, exit status 143)
command leaves the old file, or none, never a half-written one. Resumable jobs keep their
finished pieces beside the output (``grid``/``eval``: ``<out>.parts/``; ``tune-cpg``:
``<out>.state.pkl``; ``datasets build``: ``<out>/.build/``; ``train``: the run directory's
checkpoints) and refuse pieces made with other settings: ``--no-resume`` ignores them, and
``datasets build --force`` only discards a partial build made with other settings.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import threading
from pathlib import Path

#: the user's own MUJOCO_GL (None: unset). Commands render off-screen through EGL by default;
#: ``view`` opens windows, for which dm_control needs GLFW (see biped_mj.cli.view).
USER_MUJOCO_GL = os.environ.get("MUJOCO_GL")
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
    "biped_mj.cli.rl",
    "biped_mj.cli.eval",
    "biped_mj.cli.results",
    "biped_mj.cli.report",
    "biped_mj.cli.demo",
    "biped_mj.cli.robustness",
    "biped_mj.cli.limits",
    "biped_mj.cli.stability",
    "biped_mj.cli.view",
)


class Terminated(BaseException):
    """SIGTERM, raised in the main thread while a command runs, so that every cleanup (the
    temporary file of an atomic write, a video's ffmpeg) runs as for Ctrl-C."""


_terminated = threading.Event()
_interrupted = threading.Event()


def _raise_terminated(signum, frame):
    _terminated.set()  # remembered: a C call (ctypes) may wrap the exception in another
    raise Terminated(f"signal {signum}")


def _raise_interrupted(signum, frame):
    _interrupted.set()  # likewise: numba's dispatch turns it into a SystemError
    raise KeyboardInterrupt


@contextlib.contextmanager
def _sigterm_raises():
    """Turn SIGTERM into :class:`Terminated` while the block runs (main thread only), and
    keep Ctrl-C a KeyboardInterrupt even where a C call (ctypes, numba) wraps it in another
    exception (SIGINT's handler is replaced only where it is Python's default one)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    own_int = signal.getsignal(signal.SIGINT) is signal.default_int_handler
    if own_int:
        signal.signal(signal.SIGINT, _raise_interrupted)
    _terminated.clear()
    _interrupted.clear()
    try:
        yield
    except BaseException as e:
        if _terminated.is_set() and not isinstance(e, Terminated):
            raise Terminated("signal 15") from e
        if _interrupted.is_set() and not isinstance(e, KeyboardInterrupt | Terminated):
            raise KeyboardInterrupt from e
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)
        if own_int:
            signal.signal(signal.SIGINT, signal.default_int_handler)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def make_parser() -> argparse.ArgumentParser:
    for mod in COMMAND_MODULES:
        importlib.import_module(mod)
    parser = _Parser(prog="biped-mj", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name, (add_args, fn) in COMMANDS.items():
        # argparse %-formats help strings: a docstring's "25 %" must reach it as "25 %%"
        first = (fn.__doc__ or "").strip().split("\n")[0].replace("%", "%%")
        p = sub.add_parser(name, help=first)
        add_args(p)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = make_parser()
    args = parser.parse_args(argv)
    _, fn = COMMANDS[args.command]
    try:
        with _sigterm_raises():
            return int(fn(args) or 0)
    except (BipedError, FileExistsError, FileNotFoundError, IsADirectoryError,
            NotADirectoryError, PermissionError) as e:  # fmt: skip
        print(f"biped-mj {args.command}: error: {_one_line(e)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\ninterrupted{_resume_note(args)}", file=sys.stderr)  # off a progress bar's line
        return 130
    except Terminated:
        print(f"\nterminated{_resume_note(args)}", file=sys.stderr)
        return 143


def _resume_note(args) -> str:
    """What an interrupted command kept and that rerunning it resumes ('' for a command that
    does not resume, or one run with --no-resume)."""
    if getattr(args, "no_resume", False):
        return "; it ran with --no-resume, so a rerun starts afresh"
    cmd = args.command
    out = getattr(args, "out", None)
    if cmd in ("grid", "eval") and not getattr(args, "select", None):
        kept = f"its finished chunks ({out}.parts/)" if out else None
    elif cmd == "eval":
        kept = "the results of the checkpoints already evaluated (--eval-dir, default RUN/eval)"
    elif cmd == "tune-cpg":
        kept = f"its finished generations ({out}.state.pkl)"
    elif cmd == "datasets" and getattr(args, "action", None) == "build":
        kept = f"its finished chunks ({Path(out) / '.build'}/)"
    elif cmd == "train":
        kept = "the checkpoints in its run directory"
    elif cmd == "robustness":
        kept = f"its finished cells ({args.root}) and chunks ({args.parts})"
    else:
        return ""
    return f"; {kept} are kept: rerunning the same command resumes from them" if kept else ""


def _one_line(e: BaseException) -> str:
    text = str(e) if not isinstance(e, OSError) or not e.filename else (
        f"{e.filename}: {e.strerror or e}")  # fmt: skip
    return " ".join(text.split())


if __name__ == "__main__":
    sys.exit(main())

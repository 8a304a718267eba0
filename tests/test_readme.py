"""The README's ``biped-mj`` command lines: every one parses with the real parser, the cheap
ones run (shortened) in order in a temporary folder, each names every file it writes, and a
line that needs what does not exist yet (a data set, a trained run, a display) says so.

A command line is a line of a fenced code block that starts with ``biped-mj`` (backslash
continuations joined); its comment is what follows an unquoted ``#``. ``# needs ...`` marks a
line that cannot run from a fresh checkout with what the lines above it made: it is only
parsed. The other lines run in README order from a temporary folder that links the
repository's ``checkpoints/`` and ``docs/`` (the shipped networks and results), with their
sizes shrunk (:func:`shrink`: 0.3 s simulated, a 2 x 2 sub-grid, a one-generation search, a
small video); the long jobs (:data:`EXPENSIVE`) are only parsed.
"""

from __future__ import annotations

import os
import re
import shlex
from pathlib import Path

import pytest

from biped_mj.cli import main, make_parser
from biped_mj.control.cpg import is_preset_file
from biped_mj.learning.shipped import shipped_file

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: the mark of a line that needs what no line above makes
NEEDS = re.compile(r"\bneeds\b")
#: sub-commands only parsed, never run here: long even when shrunk (and with data sets)
EXPENSIVE = {"datasets build", "train", "train-rl", "tune-pid", "robustness", "view"}
#: the argument destinations that name an input file or folder
INPUTS = ("checkpoint", "replacement", "pid_json", "data", "configs", "configs_train",
          "configs_val", "configs_test", "aggregate_from", "init_from", "limits", "traj",
          "path", "runs", "inputs")  # fmt: skip
#: the destinations that may name a shipped network or PID settings instead of a path
SHIPPED = ("checkpoint", "replacement", "pid_json", "aggregate_from", "init_from")
SECONDS = "0.3"


def split_comment(text: str) -> tuple[str, str]:
    """(command, comment) of a shell line: the comment starts at the first ``#`` that is
    neither quoted nor inside a word."""
    quote = None
    for i, c in enumerate(text):
        if quote:
            quote = None if c == quote else quote
        elif c in "'\"":
            quote = c
        elif c == "#" and (i == 0 or text[i - 1].isspace()):
            return text[:i].rstrip(), text[i + 1 :].strip()
    return text.rstrip(), ""


def readme_commands() -> list[tuple[int, list[str], str]]:
    """(README line number, argv after ``biped-mj``, comment) of every command line."""
    lines = README.read_text().splitlines()
    found, in_block, i = [], False, 0
    while i < len(lines):
        line = lines[i]
        if line.lstrip().startswith("```"):
            in_block = not in_block
        elif in_block and line.lstrip().startswith("biped-mj "):
            start, text = i + 1, line.strip()
            while text.endswith("\\"):
                i += 1
                text = text[:-1].rstrip() + " " + lines[i].strip()
            command, comment = split_comment(text)
            argv = shlex.split(command)
            found.append((start, argv[1:], comment))
        i += 1
    return found


COMMANDS = readme_commands()


def subcommand(argv: list[str]) -> str:
    return " ".join(argv[:2]) if argv[0] == "datasets" else argv[0]


def subparser(argv: list[str]):
    sub = next(a for a in make_parser()._actions if a.dest == "command")
    p = sub.choices[argv[0]]
    if argv[0] == "datasets":
        p = next(a for a in p._actions if a.dest == "action").choices[argv[1]]
    return p


def parse(argv: list[str]):
    """The real parser's Namespace; a line it refuses fails the test with argparse's reason."""
    try:
        return make_parser().parse_args(argv)
    except SystemExit as e:
        pytest.fail(f"biped-mj {shlex.join(argv)}: refused by the parser (exit {e.code})")


def inputs_of(argv: list[str]) -> list[str]:
    """The input files and folders the command names (a preset file too), less the shipped
    networks and PID settings it names by name (``--checkpoint position``)."""
    ns = parse(argv)
    found = []
    for dest in INPUTS:
        v = getattr(ns, dest, None)
        kind = "pid" if dest == "pid_json" else "network"
        found += [str(x) for x in (v if isinstance(v, list) else [v]) if x is not None
                  and not (dest in SHIPPED and shipped_file(x, kind) is not None)]  # fmt: skip
    if argv[0] == "results":
        found.append(ns.cpg)
    if getattr(ns, "cpg_preset", None) and is_preset_file(ns.cpg_preset):
        found.append(ns.cpg_preset)
    return found


def shrink(argv: list[str]) -> list[str]:
    """The command with its sizes shrunk: 0.3 s simulated, 2 x 2 sub-grids, one CMA-ES
    generation of two candidates on one configuration, a 160 x 90 video."""
    flags = {s for a in subparser(argv)._actions for s in a.option_strings}
    out, i = [], 0
    while i < len(argv):
        a = argv[i]
        if a in ("--seconds", "--generations", "--popsize", "--size", "--grid", "--grids"):
            v = argv[i + 1]
            v = {"--seconds": SECONDS, "--generations": "1", "--popsize": "2",
                 "--size": "160x90"}.get(a) or ",".join(
                f"sub20_{g.rpartition('_')[2]}" for g in v.split(","))  # fmt: skip
            out += [a, v]
            i += 2
            continue
        out.append(a)
        i += 1
    saved = argv[0] == "video" and parse(argv).traj is not None  # renders, simulates nothing
    if "--seconds" in flags and "--seconds" not in out and not saved:
        out += ["--seconds", SECONDS]
    if argv[0] == "tune-cpg" and "--u0" not in out:
        out += ["--u0", "4.5", "--ramps=0"]
    if argv[0] == "video" and "--size" not in out:
        out += ["--size", "160x90"]
    return out


def files_under(root: Path) -> set[str]:
    """Every regular file under ``root`` (relative paths), not following the links."""
    found = set()
    for d, dirs, files in os.walk(root):
        dirs[:] = [x for x in dirs if not (Path(d) / x).is_symlink()]
        found |= {str((Path(d) / f).relative_to(root)) for f in files
                  if not (Path(d) / f).is_symlink()}  # fmt: skip
    return found


def test_the_readme_has_its_command_lines():
    names = {subcommand(a) for _, a, _ in COMMANDS}
    assert len(COMMANDS) >= 30
    assert {"rollout", "video", "rerun", "grid", "eval", "tune-cpg", "datasets build", "train",
            "results", "mse", "view"} <= names  # fmt: skip
    assert split_comment('x --t "1,#2" a#b  # needs c') == ('x --t "1,#2" a#b', "needs c")


@pytest.mark.parametrize(("line", "argv", "comment"), COMMANDS,
                         ids=[f"line{n}-{a[0]}" for n, a, _ in COMMANDS])  # fmt: skip
def test_readme_command_parses(line, argv, comment):
    """Each line is a real command: the parser takes it, placeholders and all."""
    parse(argv)
    assert not any(t in ("...", "[", "]") or t.startswith(("[", "{")) for t in argv), argv
    assert parse(shrink(argv)).command == argv[0]  # and its shrunk form too


def test_readme_commands_run_in_order(tmp_path, monkeypatch, capsys):
    """Top to bottom, as a reader would: an unmarked line runs (shortened; a long job is only
    parsed) with what the lines above made, exits 0 and names every file it writes; a line
    whose inputs do not exist yet is marked `# needs ...`, and a mark names something that
    is indeed missing."""
    for name in ("checkpoints", "docs"):
        (tmp_path / name).symlink_to(ROOT / name, target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    ran = 0
    for line, argv, comment in COMMANDS:
        where = f"README.md:{line}: biped-mj {shlex.join(argv)}"
        missing = [p for p in inputs_of(argv) if not Path(p).exists()]
        marked = bool(NEEDS.search(comment))
        if missing:
            assert marked, f"{where}: needs {missing}, which no line above makes: mark it " \
                           "`# needs ...`"  # fmt: skip
        if marked:
            need = NEEDS.split(comment, maxsplit=1)[1].split()[0].strip(",;()")
            if "/" in need or "." in need:  # a path: it must be what is missing
                assert not Path(need).exists(), f"{where}: marked as needing {need}, " \
                                                "which exists"  # fmt: skip
            else:  # a display, a cluster, ...
                assert need in ("a", "the"), f"{where}: what does it need? {comment!r}"
            continue
        if subcommand(argv) in EXPENSIVE or (argv[0] == "eval" and "--select" in argv):
            continue
        before = files_under(tmp_path)
        capsys.readouterr()
        rc = main(shrink(argv))
        out = capsys.readouterr()
        assert rc == 0, f"{where} (shrunk: {shlex.join(shrink(argv))}) exited {rc}: {out.err}"
        text = out.out + out.err
        for f in sorted(files_under(tmp_path) - before):
            names = [f, *(str(p) for p in Path(f).parents if str(p) != ".")]
            assert any(n in text for n in names), f"{where}: wrote {f} without naming it"
        ran += 1
    assert ran >= 15

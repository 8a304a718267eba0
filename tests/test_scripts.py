"""The experiment scripts in train/ and eval/: bash syntax, their headers, and a dry run.

Each script runs in a copy of train/ and eval/ with a PATH that holds only bash, dirname and
basename (no biped-mj, no mkdir, no cp): the dry run must succeed there, print only commands,
write nothing, and every ``biped-mj`` command it prints must be accepted by the real argument
parser (``biped_mj.cli.make_parser``), so a renamed sub-command or option breaks this test.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import itertools
import os
import re
import shlex
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
LIB = "eval/_lib.sh"
SCRIPTS = sorted(
    p.relative_to(REPO).as_posix()
    for d in ("train", "eval")
    for p in (REPO / d).glob("*.sh")
    if not p.name.startswith("_")
)
#: sample arguments for the scripts that need some; extra cases of optional arguments
ARGS: dict[str, list[str]] = {}
CASES = [(s, ARGS.get(s, [])) for s in SCRIPTS] + [("eval/table2_cpg_grids.sh", ["reference"])]
CASE_IDS = [" ".join([s, *a]) for s, a in CASES]
#: what a dry run may print: the command line and the file operations around it
ALLOWED = {"biped-mj", "mkdir", "cp"}
#: header fields every script documents (what it needs, writes, costs, and how to shorten it)
HEADER_FIELDS = ("Outputs:", "Needs:", "Usage:", "Reduced:", "Time here", "Dry run:")
#: run directories for eval/nn_results.sh (with a selection, and one without)
SELECTED_RUNS = ("runs/torque_l2-0.5_m199", "runs/position_l2-0.05_m40", "runs/pid_c1")
UNSELECTED_RUN = "runs/torque_l2-0_m1"

pytestmark = pytest.mark.skipif(shutil.which("bash") is None, reason="needs bash")


def _tool_dir(path: Path, tools: tuple[str, ...]) -> Path:
    path.mkdir()
    for tool in tools:
        found = shutil.which(tool)
        assert found, f"{tool} not found"
        (path / tool).symlink_to(found)
    return path


@pytest.fixture
def sandbox(tmp_path):
    """(repo copy with train/ and eval/ only, environment with a bare PATH)."""
    repo = tmp_path / "repo"
    for d in ("train", "eval"):
        shutil.copytree(REPO / d, repo / d)
    bare = _tool_dir(tmp_path / "bin", ("bash", "dirname", "basename"))
    assert shutil.which("biped-mj", path=str(bare)) is None
    env = {"PATH": str(bare), "HOME": str(tmp_path), "LC_ALL": "C"}
    return repo, env


@pytest.fixture(scope="module")
def parser():
    from biped_mj.cli import make_parser

    return make_parser()


def _subcommands(p: argparse.ArgumentParser) -> set[str]:
    (sub,) = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
    return set(sub.choices)


def _parse(p: argparse.ArgumentParser, argv: list[str]) -> argparse.Namespace:
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        try:
            return p.parse_args(argv)
        except SystemExit as e:
            pytest.fail(f"biped-mj rejects `{shlex.join(argv)}` (exit {e.code}): "
                        f"{err.getvalue().strip()}")  # fmt: skip


def _snapshot(root: Path) -> dict[str, bytes | None]:
    return {p.relative_to(root).as_posix(): p.read_bytes() if p.is_file() else None
            for p in root.rglob("*")}  # fmt: skip


def _bash(repo: Path, env: dict, script: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(repo / script), *args], cwd=repo, env=env,
                          capture_output=True, text=True, timeout=60)  # fmt: skip


def _commands(stdout: str) -> list[list[str]]:
    lines = stdout.splitlines()
    bad = [line for line in lines if not line.startswith("+ ")]
    assert not bad, f"dry run printed lines that are not commands: {bad}"
    return [shlex.split(line[2:]) for line in lines]


def _header(script: str) -> str:
    """The comment block after the #! line."""
    lines = (REPO / script).read_text().splitlines()[1:]
    return "\n".join(itertools.takewhile(lambda line: line.startswith("#"), lines))


def _code_lines(script: str) -> list[str]:
    return [line for line in (REPO / script).read_text().splitlines()
            if line.strip() and not line.lstrip().startswith("#")]  # fmt: skip


def test_scripts_found():
    assert "eval/table2_cpg_grids.sh" in SCRIPTS and "train/table5_torque.sh" in SCRIPTS


@pytest.mark.parametrize("script", [*SCRIPTS, LIB])
def test_bash_syntax(script):
    proc = subprocess.run(["bash", "-n", str(REPO / script)], capture_output=True, text=True,
                          timeout=30)  # fmt: skip
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize("script", SCRIPTS)
def test_script_text(script):
    text = (REPO / script).read_text()
    assert ".venv/bin/" not in text, "call biped-mj from PATH (eval/_lib.sh), not .venv/bin/"
    assert "_lib.sh" in text, "source eval/_lib.sh"
    header = _header(script)
    assert re.search(r"\b(Table|Fig|Remark)", header.splitlines()[0]), "say what it produces"
    missing = [f for f in HEADER_FIELDS if f not in header]
    assert not missing, f"header lacks {missing}"
    # every command that runs the command line or writes files goes through `run`
    for line in _code_lines(script):
        for m in re.finditer(r"(?<![\w./$-])(biped-mj|mkdir|cp)(?=\s)", line):
            assert line[: m.start()].endswith("run "), f"not through run: {line.strip()}"


@pytest.mark.parametrize("how", ["env", "flag"])
@pytest.mark.parametrize(("script", "args"), CASES, ids=CASE_IDS)
def test_dry_run(sandbox, parser, script, args, how):
    repo, env = sandbox
    if script == "eval/nn_results.sh":
        for run in (*SELECTED_RUNS, UNSELECTED_RUN):
            (repo / run).mkdir(parents=True)
        for run in SELECTED_RUNS:
            (repo / run / "selected.json").write_text("{}")
    before = _snapshot(repo)
    if how == "env":
        proc = _bash(repo, {**env, "DRY_RUN": "1"}, script, *args)
    else:
        proc = _bash(repo, env, script, "--dry-run", *args)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert _snapshot(repo) == before, "a dry run wrote files"
    commands = _commands(proc.stdout)
    assert {c[0] for c in commands} <= ALLOWED
    cli = [c[1:] for c in commands if c[0] == "biped-mj"]
    assert cli, "no biped-mj command printed"
    known = _subcommands(parser)
    for argv in cli:
        assert argv and argv[0] in known, f"unknown sub-command: biped-mj {shlex.join(argv)}"
        assert _parse(parser, argv).command == argv[0]
    for c in commands:
        if c[0] == "cp" and c[-1].startswith("biped_mj/"):  # into the package: the folder exists
            assert (REPO / c[-1]).parent.is_dir(), f"no such folder in the package: {c[-1]}"
    if script == "eval/nn_results.sh":
        printed = proc.stdout
        assert all(run in printed for run in SELECTED_RUNS)
        assert UNSELECTED_RUN not in printed
        assert sum(c[0] == "results" for c in cli) == 3


def test_dry_run_same_both_ways(sandbox):
    repo, env = sandbox
    a = _bash(repo, {**env, "DRY_RUN": "1"}, "train/table7_position.sh")
    b = _bash(repo, env, "train/table7_position.sh", "--dry-run")
    assert a.returncode == b.returncode == 0
    assert a.stdout == b.stdout


def test_dry_run_quotes_arguments(sandbox):
    repo, env = sandbox
    proc = _bash(repo, {**env, "DRY_RUN": "1", "GRIDS": "val 'x'", "FULL_GRIDS": ""},
                 "eval/table6_8_rough.sh")
    assert proc.returncode == 0, proc.stderr
    cells, summary = _commands(proc.stdout)  # the sub4 cells, then the table from every cell
    assert cells[cells.index("--grids") + 1] == "val 'x'"
    assert "--report-only" in summary and "GRIDS=val 'x' FULL_GRIDS=" in " ".join(summary)


def test_physics_mode_reaches_every_simulating_command(sandbox):
    repo, env = sandbox
    for mode in ("exact", "fast"):
        proc = _bash(repo, {**env, "DRY_RUN": "1", "PHYSICS": mode}, "eval/table2_cpg_grids.sh")
        assert proc.returncode == 0, proc.stderr
        grids = [c for c in _commands(proc.stdout) if c[:2] == ["biped-mj", "grid"]]
        assert grids and all(c[c.index("--physics") + 1] == mode for c in grids)
    proc = _bash(repo, {**env, "DRY_RUN": "1"}, "train/table5_torque.sh")
    scans = [c for c in _commands(proc.stdout) if "--select" in c]
    assert scans and all(c[c.index("--physics") + 1] == "fast" for c in scans)
    proc = _bash(repo, {**env, "DRY_RUN": "1", "PHYSICS": "slow"}, "eval/table2_cpg_grids.sh")
    assert proc.returncode == 2 and proc.stdout == ""
    assert len(proc.stderr.splitlines()) == 1 and "'slow'" in proc.stderr


def test_not_found_fails_in_one_line(sandbox):
    repo, env = sandbox
    before = _snapshot(repo)
    proc = _bash(repo, env, "eval/table2_cpg_grids.sh")
    assert proc.returncode == 2
    assert proc.stdout == ""
    assert len(proc.stderr.splitlines()) == 1 and "biped-mj not found" in proc.stderr
    assert _snapshot(repo) == before


def _stub(folder: Path, tag: str) -> Path:
    folder.mkdir(parents=True)
    stub = folder / "biped-mj"
    stub.write_text(f'#!/bin/sh\nprintf "%s\\n" "{tag} $*" >> "$STUB_LOG"\n')
    stub.chmod(0o755)
    return folder


@pytest.mark.parametrize("where", ["path", "virtualenv", "venv"])
def test_real_run_finds_biped_mj(sandbox, tmp_path, where):
    """On PATH first, else $VIRTUAL_ENV/bin, else <repo>/.venv/bin; the commands run."""
    repo, env = sandbox
    env = {**env, "STUB_LOG": str(tmp_path / "log"), "GRIDS": "val,test", "MASS_SCALES": "1,1.2",
           "PHYSICS": "fast", "FULL_GRIDS": ""}
    env["PATH"] = os.pathsep.join([str(_tool_dir(tmp_path / "bin2", ("mkdir",))), env["PATH"]])
    _stub(repo / ".venv" / "bin", "venv")
    if where in ("path", "virtualenv"):
        env["VIRTUAL_ENV"] = str(_stub(tmp_path / "env" / "bin", "virtualenv").parent)
    if where == "path":
        env["PATH"] = os.pathsep.join([str(_stub(tmp_path / "onpath", "path")), env["PATH"]])
    proc = _bash(repo, env, "eval/table9_mass.sh")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == ""
    cells, summary = (tmp_path / "log").read_text().splitlines()
    assert cells.startswith(f"{where} robustness --table 9 --controllers cpg,torque,nn+pid,nn+nn "
                            "--levels 1,1.2 --physics fast --threads 1 ")
    assert cells.endswith(" --grids val,test")
    assert summary.startswith(f"{where} robustness --table 9 --report-only --note ")
    assert summary.endswith(" --confirm docs/results/robustness_exact")

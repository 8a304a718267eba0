"""Shipped files name no path of the machine that made them (issue 31).

Every tracked text file (``git ls-files``; binaries and files over 2 MB skipped) and the
metadata of every tracked checkpoint (``*.pt``, loaded with torch: every string in it but the
tensors) is searched for an absolute path of a machine: a home, work or temporary folder
(Linux, macOS), a Python environment's ``site-packages`` folder, or a Windows drive path.
Committed files name paths relative to the repository root (``data/torque.h5``), as
:func:`biped_mj.files.shown_path` writes them.

The patterns are spelled so that this file does not match them itself.
"""

from __future__ import annotations

import re
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from biped_mj.files import repository_root

#: an absolute path of a machine. The folder names must start a path (not follow a word, a
#: dot or another folder: ``runs/work/x`` is relative); ``site-packages`` must follow a
#: folder (prose about "the site-packages folder" names no machine); a Windows drive is an
#: upper-case letter, a colon and a separator (one or two backslashes, or a slash) before a
#: name.
MACHINE_PATH = re.compile(
    r"(?<![\w.~-])/(?:work|home|tmp|root|Users|var/folders|private/var)/"
    r"|[/\\](?:site|dist)-packages\b"
    r"|(?<![\w\\])[A-Z]:(?:\\\\|\\|/)(?=[\w.$])"
)

#: (file, what may occur in it) for the few hits that are no machine's path. Keep it tiny.
ALLOWED = {
    # the X server's lock files, which the script probes to pick a free display: system
    # paths that are the same on every Linux machine, not where a file was made
    "benchmarks/rerun_screenshots.py": re.compile(r"/tmp[/]\.X"),
}

MAX_BYTES = 2 * 1024 * 1024


def _tracked(root: Path) -> list[str]:
    try:
        out = subprocess.run(["git", "--no-optional-locks", "ls-files", "-z"], cwd=root,
                             capture_output=True, check=True, timeout=30).stdout  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        pytest.skip("not a git checkout (or no git): nothing tracked to search")
    return [p for p in out.decode().split("\0") if p]


@pytest.fixture(scope="module")
def tracked() -> tuple[Path, list[str]]:
    root = repository_root()
    if root is None:
        pytest.skip("runs from an installed wheel, not a checkout")
    return root, _tracked(root)


def _hits(name: str, text: str) -> Iterator[str]:
    allowed = ALLOWED.get(name)
    for m in MACHINE_PATH.finditer(text):
        start = text.rfind("\n", 0, m.start()) + 1
        end = text.find("\n", m.end())
        line = text[start : len(text) if end < 0 else end]
        if allowed is not None and allowed.search(line):
            continue
        yield f"{name}:{text.count(chr(10), 0, m.start()) + 1}: {line.strip()[:160]}"


def test_the_pattern_finds_machine_paths_and_spares_relative_ones() -> None:
    slash = "/"
    found = [f"{slash}work{slash}main/data/torque.h5", f"--out {slash}tmp{slash}x.csv",
             f'"{slash}home{slash}me/biped"', f"`{slash}Users{slash}me/x`",
             f"lib/python3.12{slash}site-packages/biped_mj", "C:" + "\\\\Users\\\\me",
             "D:" + "\\data", "E:" + "/runs/x"]  # fmt: skip
    spared = ["data/torque.h5", "runs/work/x", "docs/home/x", "~/.ray/auth_token",
              "the site-packages folder", "got:\\n{err}", "https://example.org/tmp/x",
              "/elsewhere/data/torque.h5"]  # fmt: skip
    assert [s for s in found if not MACHINE_PATH.search(s)] == []
    assert [s for s in spared if MACHINE_PATH.search(s)] == []


def test_no_tracked_text_file_names_a_machine_path(tracked) -> None:
    root, names = tracked
    bad: list[str] = []
    for name in names:
        path = root / name
        if not path.is_file() or path.is_symlink() or path.stat().st_size > MAX_BYTES:
            continue
        data = path.read_bytes()
        if b"\0" in data[:8192]:  # binary (a checkpoint, a figure): see the test below
            continue
        bad.extend(_hits(name, data.decode("utf-8", errors="replace")))
    assert not bad, ("tracked files name absolute paths of a machine (name them relative to the "
                     "repository root, files.shown_path):\n" + "\n".join(bad))  # fmt: skip


def _strings(obj: Any, key: str = "") -> Iterator[tuple[str, str]]:
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _strings(k, f"{key}.<key>")
            yield from _strings(v, f"{key}.{k}")
    elif isinstance(obj, list | tuple):
        for i, v in enumerate(obj):
            yield from _strings(v, f"{key}[{i}]")
    elif isinstance(obj, str):
        yield key, obj


def test_no_shipped_checkpoint_names_a_machine_path(tracked) -> None:
    import torch

    root, names = tracked
    checkpoints = [n for n in names if n.endswith(".pt")]
    assert checkpoints, "no tracked checkpoint"
    bad = []
    for name in checkpoints:
        ckpt = torch.load(root / name, map_location="cpu", weights_only=True)
        for key, text in _strings(ckpt):
            if MACHINE_PATH.search(text):
                bad.append(f"{name}: {key.lstrip('.')} = {text[:160]!r}")
    assert not bad, "checkpoints name absolute paths of a machine:\n" + "\n".join(bad)

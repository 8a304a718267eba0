"""The shipped networks and PID settings by name (biped_mj.learning.shipped), and the package
data's one lookup (biped_mj.files.package_data).

A bare name (``position``, ``torque_limit_l2-0.05``, ``pid``) is the shipped file; a path that
exists stands for itself, even where it is also a shipped name; anything else is one line that
lists the shipped names, exit status 2. In the repository's root a name resolves to the path a
user would type (``checkpoints/position.pt``), so results and resume checks name it alike;
the robustness command's default folder falls back to the shipped one elsewhere.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from biped_mj.cli import main
from biped_mj.control.pipelines import LoadedNet, recorded_pid, resolve_checkpoint
from biped_mj.experiments.robustness import default_controllers
from biped_mj.files import package_data
from biped_mj.learning.shipped import (
    networks_folder,
    resolve_shipped,
    shipped_dir,
    shipped_file,
    shipped_names,
)
from biped_mj.learning.training import load_checkpoint

REPO = Path(__file__).resolve().parents[1]
CKPT = REPO / "checkpoints"


def test_the_package_data_of_a_checkout_is_its_top_level_folders() -> None:
    assert package_data("models") == REPO / "models"
    assert package_data("checkpoints") == shipped_dir() == CKPT
    with pytest.raises(ValueError, match="one of"):
        package_data("docs")


def test_shipped_names() -> None:
    nets = shipped_names()
    assert {"position", "torque", "pid_replacement", "pid_replacement_limit",
            "torque_limit_l2-0.05"} <= set(nets)  # fmt: skip
    assert set(nets) == {p.relative_to(CKPT).with_suffix("").as_posix()
                         for p in [*CKPT.glob("*.pt"), *CKPT.glob("candidates/*.pt")]}
    assert shipped_names("pid") == ["pid", "pid_limit", "pid_limit_d9"]  # not selection records
    with pytest.raises(ValueError, match="kind"):
        shipped_names("data")


@pytest.mark.parametrize("name, kind, file", [
    ("position", "network", "position.pt"),
    ("position.pt", "network", "position.pt"),
    ("torque_limit_l2-0.05", "network", "torque_limit_l2-0.05.pt"),
    ("candidates/torque_c3_l2-0.5_m40_learned_e50", "network",
     "candidates/torque_c3_l2-0.5_m40_learned_e50.pt"),
    ("pid", "pid", "pid.json"),
    ("pid_limit", "pid", "pid_limit.json"),
])  # fmt: skip
def test_a_name_is_the_shipped_file(name, kind, file, monkeypatch, tmp_path) -> None:
    monkeypatch.chdir(REPO)  # where a user would type checkpoints/NAME.pt
    assert resolve_shipped(name, kind) == Path("checkpoints", file)
    monkeypatch.chdir(tmp_path)  # elsewhere: the shipped file's own path
    assert resolve_shipped(name, kind) == CKPT / file


def test_a_path_that_exists_is_itself(monkeypatch, tmp_path) -> None:
    monkeypatch.chdir(tmp_path)
    Path("position").mkdir()  # a run directory that happens to share a shipped name
    assert resolve_shipped("position") == Path("position")
    assert resolve_shipped(CKPT / "torque.pt") == CKPT / "torque.pt"
    assert shipped_file("pid", "network") is None and shipped_file("torque", "pid") is None


def test_an_unknown_name_lists_the_shipped_ones(monkeypatch, tmp_path) -> None:
    monkeypatch.chdir(tmp_path)
    with pytest.raises(FileNotFoundError) as e:
        resolve_shipped("positon", flag="--checkpoint")
    assert str(e.value).startswith("--checkpoint positon: no such file or directory, nor "
                                   "shipped network of that name (shipped: ")  # fmt: skip
    assert "position, torque" in str(e.value)
    with pytest.raises(FileNotFoundError, match=r"\(shipped: pid, pid_limit, pid_limit_d9\)$"):
        resolve_shipped("checkpoints/pid.json", "pid")  # a path, not a name, from elsewhere


def test_the_python_api_takes_names(monkeypatch, tmp_path) -> None:
    monkeypatch.chdir(tmp_path)
    assert resolve_checkpoint("position") == CKPT / "position.pt"
    net = LoadedNet.load("position")
    assert net.path == CKPT / "position.pt" and net.epoch == load_checkpoint("position")["epoch"]
    by_name, by_path = recorded_pid("position"), recorded_pid(CKPT / "position.pt")
    assert by_name == by_path and by_name is not None


@pytest.mark.parametrize("argv, shown", [
    (["eval", "--pipeline", "torque", "--checkpoint", "torqe", "--grid", "sub16_val"],
     "--checkpoint torqe: no such file or directory, nor shipped network of that name"),
    (["eval", "--pipeline", "nn+nn", "--checkpoint", "position", "--replacement", "pid_rep",
      "--grid", "sub16_val"], "--replacement pid_rep: no such file or directory"),
    (["eval", "--pipeline", "nn+pid", "--checkpoint", "position", "--pid-json", "pdi",
      "--grid", "sub16_val"], "--pid-json pdi: no such file or directory, nor shipped PID "
                              "settings of that name (shipped: pid, pid_limit, pid_limit_d9)"),
    (["rollout", "--controller", "torque", "--checkpoint", "torqe", "--seconds", "0.1"],
     "checkpoint torqe: no such file or directory, nor shipped network"),
    (["robustness", "--table", "9", "--controller", "mine=nn+pid:position:pdi", "--list"],
     "--controller mine: pdi: no such file or directory, nor shipped PID settings"),
])  # fmt: skip
def test_a_bad_name_on_the_command_line_is_one_line(argv, shown, capsys, monkeypatch,
                                                    tmp_path) -> None:  # fmt: skip
    monkeypatch.chdir(tmp_path)
    assert main([*argv, "--out", str(tmp_path / "x.csv")] if argv[0] == "eval" else argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and shown in err, err
    assert not (tmp_path / "x.csv").exists()


def test_the_default_networks_folder_works_from_anywhere(monkeypatch, tmp_path) -> None:
    monkeypatch.chdir(REPO)  # the paths the committed results were made with
    specs = default_controllers()
    assert networks_folder() == Path("checkpoints")
    assert specs["nn+nn"].files() == {"checkpoint": "checkpoints/position.pt",
                                      "replacement": "checkpoints/pid_replacement.pt"}
    assert specs == default_controllers("checkpoints")
    monkeypatch.chdir(tmp_path)  # no checkpoints/ here: the shipped ones
    specs = default_controllers()
    assert specs["torque"].checkpoint == str(CKPT / "torque.pt")
    assert specs["nn+pid"].pid == default_controllers(CKPT)["nn+pid"].pid is not None
    Path("checkpoints").mkdir()  # one here is used, as before
    assert default_controllers()["torque"].checkpoint == "checkpoints/torque.pt"

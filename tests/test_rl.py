"""The RL baseline: SAME_STEP autoreset, the SB3 adapter, policy checkpoints, evaluation.

Small sizes throughout (a few environments, short episodes, a few thousand env-steps); the
real MuJoCo batch and SB3's PPO, nothing mocked.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from gymnasium.vector import AutoresetMode  # noqa: E402

from biped_mj.experiments.grid import SweepSettings, cpg_factory, grid_configs, run_grid  # noqa: E402
from biped_mj.experiments.success import two_legged  # noqa: E402
from biped_mj.gym import ppo  # noqa: E402
from biped_mj.gym.sb3 import Sb3VecEnv  # noqa: E402
from biped_mj.gym.vector import TagaBipedVectorEnv  # noqa: E402
from biped_mj.physics.config import PhysicsMode, RunConfig  # noqa: E402


@pytest.mark.parametrize(("cpg", "limit"), [("residual", 0.05), ("none", 2.0)])
def test_same_step_autoreset_gives_the_next_step_episodes(cpg: str, limit: float) -> None:
    """SAME_STEP's episodes are NEXT_STEP's without the reset step: at an episode's end its
    final_obs is NEXT_STEP's last observation and the observation it returns is the one
    NEXT_STEP returns at its reset step; the next episode then runs the same. Every
    environment ends together here (one configuration: a 5-step truncation with the CPG, a
    fall of the unactuated robot without it), so that both see the same actions."""
    n = 3
    kw = dict(cpg=cpg, physics="fast", time_limit=limit, options={"u0": 4.5})
    nxt = TagaBipedVectorEnv(n, **kw)
    same = TagaBipedVectorEnv(n, autoreset_mode="SameStep", **kw)
    assert same.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP
    np.testing.assert_array_equal(nxt.reset(seed=3)[0], same.reset(seed=3)[0])
    scale = 0.05 if cpg == "residual" else 0.0
    acts = iter(np.random.default_rng(0).uniform(-scale, scale, (10_000, n, 6)))
    ends = 0
    for _ in range(2 * int(limit / 0.01) + 4):
        a = next(acts)
        o_n, r_n, te_n, tr_n, _ = nxt.step(a)
        o_s, r_s, te_s, tr_s, info = same.step(a)
        np.testing.assert_array_equal(r_n, r_s)
        np.testing.assert_array_equal(te_n, te_s)
        np.testing.assert_array_equal(tr_n, tr_s)
        done = te_n | tr_n
        if done.any():
            assert done.all()
            ends += 1
            np.testing.assert_array_equal(info["final_obs"], o_n)
            assert info["_final_obs"].all() and "reason" in info["final_info"]
            o_n, r_n, *_ = nxt.step(next(acts))  # NEXT_STEP's reset step
            np.testing.assert_array_equal(o_s, o_n)
            assert (r_n == 0).all()
        else:
            np.testing.assert_array_equal(o_n, o_s)
        if ends == 2:
            break
    assert ends == 2
    nxt.close()
    same.close()


def test_sb3_adapter_marks_terminal_observations_and_time_limits() -> None:
    env = Sb3VecEnv(2, seed=0, physics="fast", cpg="residual", time_limit=0.03)
    obs = env.reset()
    assert obs.dtype == np.float32 and obs.shape == (2, 51)
    dones_seen = 0
    for _ in range(3):
        env.step_async(np.zeros((2, 6)))
        obs, rew, done, infos = env.step_wait()
        assert rew.dtype == np.float32
    assert done.all()  # the 3-step time limit
    for info in infos:
        dones_seen += 1
        assert info["terminal_observation"].shape == (51,)
        assert info["TimeLimit.truncated"] is True
        assert "success" in info and "reason" in info
        assert info["config"]["u0"] == pytest.approx(4.5)
    assert not np.array_equal(obs, np.stack([i["terminal_observation"] for i in infos]))
    assert dones_seen == 2
    env.close()


def test_zero_residual_policy_is_the_cpg_on_a_grid() -> None:
    """The evaluation path (the vector env, the paper's judge in the loop) gives the CPG's
    verdicts of the sweeps for a zero residual."""
    cfgs = grid_configs("sub8_val")
    rows = ppo.evaluate_policy(lambda o: np.zeros((o.shape[0], 6)), cfgs, cpg="residual",
                               physics="fast", env_kwargs={"task": "walk", "time_limit": 3.0})
    res = run_grid(cfgs, cpg_factory(), SweepSettings(seconds=3.0, nthread=1, resume=False),
                   PhysicsMode.named("fast"))
    assert [r["success"] for r in rows] == [int(r["success"]) for r in res.rows]
    assert [r["reason"] for r in rows] == [r["reason"] for r in res.rows]
    assert 0 < ppo.walks(rows) < len(rows)


def _tiny(**kw) -> ppo.PPOSettings:
    base = dict(variant="residual", steps=1024, num_envs=4, n_steps=128, batch_size=256,
                n_epochs=2, save_every=512, curve_grid="sub8_val")
    return ppo.PPOSettings(**{**base, **kw})


def test_training_is_deterministic_resumes_and_writes_self_describing_checkpoints(tmp_path) -> None:
    a = ppo.train(_tiny(), tmp_path / "a", progress=False)
    b = ppo.train(_tiny(), tmp_path / "b", progress=False)
    assert a["env_steps"] == b["env_steps"] == 1024
    pa, pb = ppo.load_policy(tmp_path / "a"), ppo.load_policy(tmp_path / "b")
    for (ka, va), (kb, vb) in zip(pa.net.state_dict().items(), pb.net.state_dict().items(),
                                  strict=True):
        assert ka == kb and np.array_equal(va.numpy(), vb.numpy())
    curve = ppo.curve_rows(tmp_path / "a")
    assert [r["env_steps"] for r in curve] == [512, 1024]
    assert [r["walks"] for r in curve] == [r["walks"] for r in ppo.curve_rows(tmp_path / "b")]
    meta = pa.metadata
    assert meta["settings"]["variant"] == "residual" and meta["env_steps"] == 1024
    assert len(meta["observation_names"]) == 51 and meta["action_names"][0] == "Tr1"
    assert "provenance" in meta and pa.obs_mean is not None
    # resume: more steps continue from the saved state, the curve grows
    c = ppo.train(_tiny(steps=1536), tmp_path / "a", progress=False)
    assert c["env_steps"] == 1536
    assert [r["env_steps"] for r in ppo.curve_rows(tmp_path / "a")] == [512, 1024, 1536]
    # a fixed setting may not change on resume
    with pytest.raises(Exception, match="seed"):
        ppo.train(_tiny(steps=2048, seed=1), tmp_path / "a", progress=False)


def _main(argv: list[str], capsys) -> tuple[int, str, str]:
    from biped_mj.cli import main

    try:
        rc = main(argv)
    except SystemExit as e:
        rc = e.code
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_policy_eval_cli_and_bad_input(tmp_path, capsys) -> None:
    run = tmp_path / "run"
    ppo.train(_tiny(steps=512), run, progress=False)
    out = tmp_path / "r.csv"
    rc, text, err = _main(["eval", "--pipeline", "policy", "--checkpoint", str(run), "--grid",
                           "sub8_val", "--physics", "fast", "--seconds", "1", "--out", str(out)],
                          capsys)
    assert rc == 0, err
    assert "policy on sub8_val" in text and out.is_file()
    assert '"pipeline": "policy"' in out.read_text()
    rc, text, err = _main(["eval", "--pipeline", "policy", "--checkpoint", str(run), "--select",
                           "--grids", "sub8_val", "--final", "none", "--physics", "fast",
                           "--seconds", "1"], capsys)
    assert rc == 0, err
    assert (run / "selected.pt").is_file() and (run / "selection.csv").is_file()
    rc, _, err = _main(["eval", "--pipeline", "policy", "--checkpoint", "checkpoints/torque.pt",
                        "--grid", "sub8_val", "--out", str(tmp_path / "x.csv")], capsys)
    assert rc == 2 and "not an RL policy checkpoint" in err and err.count("\n") == 1
    assert not (tmp_path / "x.csv").exists()
    rc, _, err = _main(["train-rl", "--variant", "residual", "--batch-size", "1000", "--out",
                        str(tmp_path / "y")], capsys)
    assert rc == 2 and "batch_size (1000)" in err


def test_policy_rollout_is_a_trajectory_the_viewers_read(tmp_path) -> None:
    from biped_mj.viz.rerun_log import load_traj

    run = tmp_path / "run"
    ppo.train(_tiny(steps=512), run, progress=False)
    pol = ppo.load_policy(run)
    traj = ppo.policy_rollout(pol, RunConfig(u0=4.5), physics="fast", seconds=0.5)
    assert traj["t"][-1] == pytest.approx(0.5) and traj["x"].shape == (51, 14)
    from biped_mj.experiments.rollout import save_npz

    save_npz(tmp_path / "t.npz", traj)
    loaded = load_traj(tmp_path / "t.npz")
    assert loaded["meta"]["variant"] == "residual"
    assert "cpg_u" in loaded


def test_the_report_section_counts_the_result_files(tmp_path) -> None:
    """reporting.rl reads what eval/rl_ppo.sh writes: the walks, the CPG on the same
    configurations, the two-legged count and the learning curve, from the files alone."""
    import shutil

    from biped_mj.experiments.grid import write_results
    from biped_mj.reporting import rl

    run = tmp_path / "run"
    ppo.train(_tiny(steps=512), run, progress=False)
    pol = ppo.load_policy(run)
    res = tmp_path / "results"
    (res / "rl").mkdir(parents=True)
    shutil.copy(run / "curve.csv", res / "rl" / "residual_curve.csv")
    shutil.copy(run / "run.json", res / "rl" / "residual_run.json")
    counts = {}
    for g in ("train", "val", "test"):
        cfgs = grid_configs(f"sub8_{g}")
        rows, _ = ppo.evaluate_to_file(pol, g, cfgs, res / "rl" / f"residual_{g}_fast.csv",
                                       "fast", seconds=2.0)
        cpg = run_grid(cfgs, cpg_factory(), SweepSettings(seconds=2.0, nthread=1, resume=False),
                       PhysicsMode.named("fast"))
        write_results(res / f"cpg_mujoco_{g}_fast.csv", cpg, {"job": "test"})
        counts[g] = (ppo.walks(rows), len(rows), int(sum(r["success"] for r in cpg.rows)),
                     sum(two_legged(r) and r["success"] for r in rows))
    s = rl.summary(res)
    d = s["variants"]["residual"]
    for g, (w, n, c, two) in counts.items():
        assert (d["grids"][g]["walks"], d["grids"][g]["n"], d["grids"][g]["cpg"]) == (w, n, c)
        assert d["grids"][g]["two_legged"] == two
    assert [r["env_steps"] for r in d["curve"]] == [512]
    text = "\n".join(rl.markdown(s))
    w, n, _, _ = counts["val"]
    assert f"{w}/{n} ({100 * w / n:.2f} %" in text
    fig = rl.curve_figure(s, res)
    assert fig["curves"]["PPO residual"] == ([512], [d["curve"][0]["walks"]])

"""Training, saving, resuming and re-evaluating RL agents (medrob_gym.rl.train / evaluate)."""

from __future__ import annotations

import dataclasses
import json
import warnings
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from medrob_gym.baselines.registry import agents_for, make_agent
from medrob_gym.baselines.residual import agent_name
from medrob_gym.baselines.rl import shipped_agents

from medrob_gym.cli import main
from medrob_gym.envs import ENV_IDS
from medrob_gym.envs.task import task_of
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.rl.config import ALGOS, OFF_POLICY, read_config_file
from medrob_gym.rl.evaluate import evaluate_agent, read_metadata, same_score
from medrob_gym.rl.train import Args, AtomicCheckpoint, build_model, read_checkpoints, train

#: episodes are cut to this many steps in the smoke runs (gym.make's max_episode_steps)
SHORT = {"env_kwargs": {"max_episode_steps": 48}}


def tiny(algo: str) -> dict[str, Any]:
    """Hyperparameters that make one update cheap (a smoke run of a few hundred steps)."""
    if algo in OFF_POLICY:
        return {"learning_starts": 64, "buffer_size": 2000, "batch_size": 32, **SHORT}
    small = {"n_steps": 32, "n_envs": 2, **SHORT}
    if algo == "ppo_lstm":  # a small LSTM: the smoke runs stay cheap
        lstm = {"net_arch": [16], "lstm_hidden_size": 8}
        return {**small, "batch_size": 32, "n_epochs": 2, "policy_kwargs": lstm}
    return {**small, "batch_size": 32, "n_epochs": 2} if algo == "ppo" else small


def config_pairs() -> list[tuple[str, str]]:
    """Every (algo, env id) with a block in configs/, plus `default` on MedRob ids without one."""
    pairs = []
    for algo in ALGOS:
        sections = read_config_file(algo)
        pairs += [(algo, s) for s in sections if s != "default"]
        pairs += [(algo, e) for e in ENV_IDS if e not in sections]
    return pairs


def quick_args(tmp_path: Path, algo: str, env_id: str, **kw: Any) -> Args:
    defaults: dict[str, Any] = {
        "algo": algo,
        "env_id": env_id,
        "timesteps": 192,
        "out": tmp_path,
        "eval_freq": 96,
        "eval_episodes": 2,
        "checkpoint_freq": 96,
        "progress_bar": False,
        "hyperparams": tiny(algo),
    }
    return Args(**{**defaults, **kw})


@pytest.mark.parametrize(("algo", "env_id"), config_pairs())
def test_smoke_training_of_every_configured_pair(tmp_path: Path, algo: str, env_id: str) -> None:
    result = train(quick_args(tmp_path, algo, env_id))
    assert result.timesteps >= 192
    meta = read_metadata(result.agent_path)
    assert meta["algo"] == algo and meta["env_id"] == env_id and meta["seed"] == 0
    assert {"stable_baselines3", "torch", "gymnasium", "numpy"} <= set(meta["library_versions"])
    assert meta["config"]["n_timesteps"] > 0  # the block as written in the file
    assert np.isfinite(meta["evaluation"]["mean_return"])
    if env_id.startswith("MedRob/"):
        assert meta["evaluation"]["metrics"], "MedRob envs report episode_metrics()"
    # periodic evaluations, TensorBoard events, the learning curve
    with np.load(result.run_dir / "eval" / "evaluations.npz") as data:
        assert list(data["timesteps"])[:2] == [96, 192] or len(data["timesteps"]) >= 2
    assert any((result.run_dir / "tb").rglob("events.out.tfevents.*"))
    assert (result.run_dir / "eval" / "curve.png").stat().st_size > 0


@pytest.mark.parametrize("algo", ["ppo", "ppo_lstm"])
def test_saved_agent_reloads_and_reproduces_its_stored_score(tmp_path: Path, algo: str) -> None:
    env_id = "MedRob/Tracking-v0"
    result = train(quick_args(tmp_path, algo, env_id, eval_episodes=3))
    # the metadata inside the zip (json in its `data` entry) is the sidecar's
    with zipfile.ZipFile(result.agent_path) as zf:
        inside = json.loads(zf.read("data"))["medrob_metadata"]
        # deflated (SB3 stores them: the shipped Teleop agent would be over 1 MB)
        assert {i.compress_type for i in zf.infolist()} == {zipfile.ZIP_DEFLATED}
    assert inside == read_metadata(result.agent_path) == result.metadata
    again, meta = evaluate_agent(result.agent_path)
    stored = meta["evaluation"]
    assert again.returns == pytest.approx(stored["returns"], rel=1e-6)
    assert same_score(again.mean_return, stored["mean_return"])
    for key, value in stored["metrics"].items():
        assert again.metrics[key] == pytest.approx(value, rel=1e-6)
    # other seeds give another score (the check above can fail)
    other, _ = evaluate_agent(result.agent_path, seed=stored["seed"] + 100)
    assert other.returns != pytest.approx(stored["returns"], rel=1e-6)


def test_saved_agent_with_obs_normalization_reproduces(tmp_path: Path) -> None:
    result = train(quick_args(tmp_path, "a2c", "Pendulum-v1"))  # the Pendulum a2c block normalizes
    meta = result.metadata
    assert meta["obs_normalization"] is not None and len(meta["obs_normalization"]["mean"]) == 3
    again, _ = evaluate_agent(result.agent_path)
    assert same_score(again.mean_return, meta["evaluation"]["mean_return"])


def _first_update_weights(algo: str, env_id: str, seed: int) -> dict[str, torch.Tensor]:
    args = Args(algo=algo, env_id=env_id, seed=seed, hyperparams=tiny(algo))
    model = build_model(args)
    steps = 64 + 1 if algo in OFF_POLICY else 32 * 2  # one rollout / one gradient step
    model.learn(steps)
    return {k: v.clone() for k, v in model.policy.state_dict().items()}


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_same_seed_same_weights_after_first_update(algo: str) -> None:
    env_id = "MedRob/Tracking-v0"
    a = _first_update_weights(algo, env_id, seed=3)
    b = _first_update_weights(algo, env_id, seed=3)
    c = _first_update_weights(algo, env_id, seed=4)
    assert a.keys() == b.keys()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not all(torch.equal(a[k], c[k]) for k in a)


def test_resume_continues_model_replay_buffer_and_curve(tmp_path: Path) -> None:
    hp = {**tiny("sac"), "policy_kwargs": {"net_arch": [32, 32]}}
    first = train(quick_args(tmp_path, "sac", "Pendulum-v1", timesteps=192, hyperparams=hp))
    assert first.model.replay_buffer.size() == 192  # type: ignore[attr-defined]
    history = read_checkpoints(first.run_dir / "checkpoints")
    assert history[-1]["timesteps"] == 192 and "replay_buffer" in history[-1]
    with pytest.raises(InvalidArgumentError, match="already holds a finished run"):
        train(quick_args(tmp_path, "sac", "Pendulum-v1", timesteps=384, hyperparams=hp))
    second = train(
        quick_args(tmp_path, "sac", "Pendulum-v1", timesteps=384, resume=True, hyperparams=hp)
    )
    assert second.timesteps == 384
    assert second.model.replay_buffer.size() == 384  # type: ignore[attr-defined]
    with np.load(second.run_dir / "eval" / "evaluations.npz") as data:
        assert list(data["timesteps"]) == [96, 192, 288, 384]


def test_resume_restores_vecnormalize_statistics(tmp_path: Path) -> None:
    first = train(quick_args(tmp_path, "a2c", "Pendulum-v1", timesteps=128))
    count_1 = first.model.get_vec_normalize_env().obs_rms.count  # type: ignore[union-attr]
    second = train(quick_args(tmp_path, "a2c", "Pendulum-v1", timesteps=256, resume=True))
    count_2 = second.model.get_vec_normalize_env().obs_rms.count  # type: ignore[union-attr]
    assert count_2 == pytest.approx(count_1 + 128, abs=8)  # continued, not restarted


def test_a_video_plays_in_real_time_at_most_30_fps() -> None:
    # bugs caught: a frame per step at Teleop's 200 Hz (a GIF no viewer plays at 200 fps, and
    # 1.4 GB of frames), a stride that drops the first frame, a wrong fps for the stride
    from medrob_gym.rl.evaluate import VIDEO_MAX_FPS, evaluate_policy_fn, video_rate

    assert VIDEO_MAX_FPS == 30.0
    assert video_rate("MedRob/Teleop-v1") == (7, pytest.approx(200 / 7))
    assert video_rate("MedRob/Tracking-v1") == (1, 26.0)
    assert video_rate("MedRob/PIDTuning-v0") == (1, 4.0)
    env = gym.make("MedRob/Teleop-v1")
    policy = lambda obs: np.zeros(env.action_space.shape, dtype=np.float32)  # noqa: E731
    frames: list[np.ndarray] = []
    steps: list[int] = []

    class Count:
        total: int | None = None

        def update(self, n: int) -> None:
            steps.append(n)

    kw = {"episodes": 2, "seed": 5, "env_kwargs": {"max_episode_steps": 15}}
    bar = Count()
    with_video = evaluate_policy_fn(policy, "MedRob/Teleop-v1", frames=frames, progress=bar, **kw)
    assert bar.total == 2 * 15  # set from the env's (overridden) episode length
    assert len(frames) == 3  # before steps 0, 7 and 14 of the first episode
    assert frames[0].shape == (480, 480, 3) and not np.array_equal(frames[0], frames[2])
    assert steps == [1] * 30  # the progress bar hears of every step of both episodes
    assert with_video.returns == evaluate_policy_fn(policy, "MedRob/Teleop-v1", **kw).returns


def test_resume_without_checkpoint_is_an_error(tmp_path: Path) -> None:
    with pytest.raises(InvalidArgumentError, match="no checkpoint"):
        train(quick_args(tmp_path, "ppo", "Pendulum-v1", resume=True))


def test_checkpoint_killed_mid_save_keeps_the_previous_latest(tmp_path: Path) -> None:
    model = build_model(Args(algo="ppo", env_id="Pendulum-v1", hyperparams=tiny("ppo")))
    ckpt = AtomicCheckpoint(1, tmp_path)
    ckpt.init_callback(model)
    ckpt.save()
    before = (tmp_path / "latest.json").read_text()
    model.num_timesteps = 999

    def crash(path: Any, *args: Any, **kwargs: Any) -> None:
        Path(path).write_bytes(b"half a zip")
        raise KeyboardInterrupt

    model.save = crash  # type: ignore[method-assign]
    with pytest.raises(KeyboardInterrupt):
        ckpt.save()
    assert (tmp_path / "latest.json").read_text() == before
    assert not (tmp_path / "step_999.zip").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["latest.json", "step_0.zip"]


def test_command_line_train_and_evaluate(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    hp = ["n_steps=32", "batch_size=32", "n_epochs=1", "env_kwargs={max_episode_steps: 48}"]
    argv = ["train", "--algo", "ppo", "--env", "Pendulum-v1", "--timesteps", "64", "--n-envs", "1"]
    argv += [
        "--out",
        str(tmp_path),
        "--eval-episodes",
        "2",
        "--eval-freq",
        "32",
        "--no-progress",
        "--hyperparams",
        *hp,
    ]
    argv += ["--export", str(tmp_path / "exported")]
    assert main(argv) == 0
    agent = tmp_path / "ppo-Pendulum-v1-s0" / "agent.zip"
    assert agent.is_file()
    assert sorted(p.suffix for p in (tmp_path / "exported").iterdir()) == [".json", ".png", ".zip"]
    assert main(["evaluate", "--agent", str(agent), "--video", str(tmp_path / "ep.gif")]) == 0
    out = capsys.readouterr().out
    assert "reproduces" in out and (tmp_path / "ep.gif").stat().st_size > 0
    assert main(["evaluate", "--agent", str(agent), "--episodes", "1", "--no-progress"]) == 0
    assert "reproduces" not in capsys.readouterr().out  # 1 episode: not the stored setup
    # --rescore stores the (here: unchanged) score again and keeps the old one
    stored = read_metadata(agent)["evaluation"]
    size = agent.stat().st_size
    assert main(["evaluate", "--agent", str(agent), "--rescore"]) == 0
    # rewritten deflated, as train() writes it (SB3's save stores the members uncompressed)
    with zipfile.ZipFile(agent) as zf:
        assert {i.compress_type for i in zf.infolist()} == {zipfile.ZIP_DEFLATED}
    assert agent.stat().st_size < 1.05 * size
    meta = read_metadata(agent)
    assert meta["evaluation_history"] == [stored]
    assert same_score(meta["evaluation"]["mean_return"], stored["mean_return"])
    assert main(["evaluate", "--agent", str(agent)]) == 0


def test_command_line_errors_are_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["train", "--algo", "ppo", "--env", "NoSuch-v0", "--out", str(tmp_path)]) == 2
    assert "unknown environment id 'NoSuch-v0'" in capsys.readouterr().err
    argv = ["train", "--algo", "ppo", "--env", "Pendulum-v1", "--hyperparams", "n_steps=lots"]
    assert main([*argv, "--out", str(tmp_path)]) == 2
    assert "'n_steps' must be int" in capsys.readouterr().err
    assert main(["evaluate", "--agent", str(tmp_path / "none.zip")]) == 2
    assert "none.zip does not exist" in capsys.readouterr().err
    assert main(["evaluate", "--agent", "ppo-Tracking-v9"]) == 2
    err = capsys.readouterr().err
    assert (
        "ppo-Tracking-v9 is neither a file nor a shipped agent (did you mean 'ppo-Tracking-v1'?)"
        in err
    )
    assert "sac-PIDTuning-v0" in err and err.count("\n") == 1
    assert main(["evaluate", "--agent", "sac-PIDTuning-v0", "--rescore"]) == 2
    assert "give the path of the file to rewrite" in capsys.readouterr().err


def test_a_shipped_agent_is_evaluated_by_its_name(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """``medrob evaluate --agent sac-PIDTuning-v0`` from any folder plays the packaged file
    (bugs caught: the name looked up in the current folder only; a file of that name in the
    current folder not preferred to the shipped one)."""
    from medrob_gym.baselines.rl import AGENT_DIR, resolve_agent_file

    monkeypatch.chdir(tmp_path)
    assert resolve_agent_file("sac-PIDTuning-v0") == AGENT_DIR / "sac-PIDTuning-v0.zip"
    (tmp_path / "sac-PIDTuning-v0").write_text("mine")
    assert resolve_agent_file("sac-PIDTuning-v0") == Path("sac-PIDTuning-v0")  # the user's own
    assert resolve_agent_file(Path("sub/ppo-Tracking-v1")) == Path("sub/ppo-Tracking-v1")
    (tmp_path / "sac-PIDTuning-v0").unlink()
    argv = ["evaluate", "--agent", "sac-PIDTuning-v0", "--episodes", "2", "--no-progress"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert out.startswith("sac on MedRob/PIDTuning-v0: return") and "over 2 ep." in out


def test_the_progress_total_of_an_env_without_a_time_limit() -> None:
    """PIDTuning has no max_episode_steps: the bar's total is episodes x ``iterations`` (bug
    caught: no total, a bar without an end)."""
    from medrob_gym.rl.evaluate import evaluate_policy_fn

    class Count:
        total: int | None = None
        n = 0

        def update(self, n: int) -> None:
            self.n += n

    bar = Count()
    kw = {"env_kwargs": {"iterations": 4}, "episodes": 3, "progress": bar}
    result = evaluate_policy_fn(lambda obs: np.zeros(4, np.float32), "MedRob/PIDTuning-v0", **kw)
    assert bar.total == 3 * 4 and bar.n == sum(result.lengths) <= 12


@pytest.mark.parametrize("zip_path", [p for p, _ in shipped_agents()], ids=lambda p: p.stem)
def test_committed_agents_are_leaderboard_agents_reproducing_their_score(zip_path: Path) -> None:
    meta = read_metadata(zip_path)
    name = agent_name(meta["algo"], meta.get("env_wrapper"))
    assert zip_path.stem == f"{name}-{meta['env_id'].rsplit('/', 1)[1]}"
    spec = agents_for(meta["env_id"])[name]
    assert spec.kind == "rl" and zip_path.name in spec.description
    agent = make_agent(meta["env_id"], name)
    env = gym.make(meta["env_id"], **meta["env_kwargs"])
    seed = meta["evaluation"]["seed"]  # the first episode of the stored evaluation
    obs, info = env.reset(seed=seed)
    task = task_of(env)
    agent.reset(task, seed=seed)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(agent.act(obs, task.measurements(info)))
        total += float(reward)
        done = terminated or truncated
    assert same_score(total, meta["evaluation"]["returns"][0])
    # the file is small enough to commit
    assert zip_path.stat().st_size <= 1_000_000  # issue 16: at most 1 MB per agent
    assert zip_path.with_suffix(".png").is_file()


def test_periodic_evaluations_run_the_same_episodes(tmp_path: Path) -> None:
    """With a frozen policy (learning rate 0) every point of the learning curve is the same."""
    frozen = {**tiny("ppo"), "learning_rate": 0.0}
    result = train(
        quick_args(tmp_path, "ppo", "Pendulum-v1", timesteps=256, eval_freq=64, hyperparams=frozen)
    )
    with np.load(result.run_dir / "eval" / "evaluations.npz") as data:
        results = data["results"]
    assert len(results) == 4 and len({tuple(r) for r in results}) == 1
    assert results[0][0] != results[0][1]  # two different episodes per evaluation


@pytest.fixture
def system_temp(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """The system's temporary directory, redirected to an empty folder (SB3_LOGDIR unset)."""
    import tempfile

    monkeypatch.delenv("SB3_LOGDIR", raising=False)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    return tmp_path


def _sb3_folders(folder: Path) -> list[str]:
    # only SB3's folders: torch may put its own cache folder there on first use
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("SB3-"))


@pytest.mark.parametrize("verbose", [0, 1])
def test_build_model_learns_without_leaving_a_folder_in_the_temp_dir(
    system_temp: Path, verbose: int, capsys: pytest.CaptureFixture[str]
) -> None:
    # SB3's default logger makes an empty SB3-<date> folder there at every learn()
    model = build_model(
        Args(algo="ppo", env_id="Pendulum-v1", hyperparams=tiny("ppo"), verbose=verbose)
    )
    model.learn(64)
    model.learn(64, reset_num_timesteps=False)
    assert _sb3_folders(system_temp) == []
    out = capsys.readouterr().out
    assert ("total_timesteps" in out) == bool(verbose), out  # --verbose still reaches stdout


def test_the_rl_benchmark_leaves_no_folder_in_the_temp_dir(system_temp: Path) -> None:
    from medrob_gym.bench.rl import _learner, _sb3_default_ppo

    _learner("ppo", "CartPole-v1", 2, {"n_steps": 32, "batch_size": 32, "n_epochs": 1})()
    _learner("td3", "Pendulum-v1", 1, {"learning_starts": 0, "batch_size": 32})()
    learn, steps = _sb3_default_ppo("CartPole-v1")
    learn()
    assert steps == 2048  # SB3's default n_steps: the anchor is the library's default PPO
    assert _sb3_folders(system_temp) == []


def _one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("seed", ["-1", "99999999999", "4294967295"])
def test_a_bad_train_seed_is_a_one_line_error_before_any_folder(
    tmp_path: Path, seed: str, capsys: pytest.CaptureFixture[str]
) -> None:
    # bugs caught: numpy's/gymnasium's "Seed must be ..." traceback (exit 1) after the run
    # folder and its monitor/ were made; a seed valid itself whose periodic-evaluation seed
    # (seed + 500000) is not (4294967295)
    out = tmp_path / "runs"
    argv = ["train", "--algo", "ppo", "--env", "Pendulum-v1", "--seed", seed, "--timesteps", "10"]
    assert main([*argv, "--out", str(out), "--no-progress"]) == 2
    assert "--seed: must be" in _one_line_error(capsys)
    assert not out.exists()


def test_the_library_checks_the_seeds_a_run_derives(tmp_path: Path) -> None:
    out = tmp_path / "runs"
    for bad in (-1, 2**32 - 1):  # up front, when the Args are made
        with pytest.raises(InvalidArgumentError, match="seed: must be"):
            Args(algo="ppo", env_id="Pendulum-v1", seed=bad, out=out)
    args = quick_args(out, "ppo", "Pendulum-v1")
    args.seed = 2**32 - 1000  # set after Args checked it: train() checks again
    with pytest.raises(InvalidArgumentError, match="seed: must be at most 4294467295"):
        train(args)
    assert not out.exists()
    # the largest valid seed trains (numpy, gymnasium and torch take it and seed + 500000)
    args.seed = 2**32 - 1 - 500_000
    assert (
        train(dataclasses.replace(args, timesteps=64, eval_freq=64)).metadata["seed"] == args.seed
    )


def test_a_bad_evaluate_seed_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # bug caught: gymnasium's "Seed must be greater or equal to zero" traceback (exit 1)
    from medrob_gym.rl.evaluate import evaluate_policy_fn

    argv = ["evaluate", "--agent", "sac-PIDTuning-v0", "--no-progress"]
    assert main([*argv, "--seed", "-1", "--episodes", "1"]) == 2
    assert "--seed: must be >= 0" in _one_line_error(capsys)
    # episode i is seeded seed + i: the last one must be < 2**32
    assert main([*argv, "--seed", str(2**32 - 1), "--episodes", "2"]) == 2
    assert "--seed: must be at most 4294967294" in _one_line_error(capsys)
    # the stored number of episodes (20) counts when --episodes is not given
    assert main([*argv, "--seed", str(2**32 - 5)]) == 2
    assert "seed: must be at most 4294967276" in _one_line_error(capsys)
    with pytest.raises(InvalidArgumentError, match="seed: must be >= 0"):
        evaluate_policy_fn(lambda obs: obs, "Pendulum-v1", episodes=1, seed=-3)


def test_a_failed_run_leaves_no_folder_behind(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # bugs caught: an invalid env kwarg (seen only when the native vector env is made) left
    # the empty run folder; --resume without a checkpoint left it with monitor/
    out = tmp_path / "runs"
    bad = {**tiny("ppo"), "env_kwargs": {"latency": 5}}
    with pytest.raises(InvalidArgumentError, match="latency: not an argument"):
        train(quick_args(out, "ppo", "MedRob/Tracking-v1", hyperparams=bad))
    assert not out.exists()
    with pytest.raises(InvalidArgumentError, match="no checkpoint"):
        train(quick_args(out, "ppo", "MedRob/PIDTuning-v0", resume=True))
    assert not out.exists()
    # a run stopped before its first checkpoint (here by Ctrl-C at its first new best model,
    # once eval/, best.zip, tb/ and monitor/ exist): its files go, a user's files stay
    import medrob_gym.rl.train as train_module

    out.mkdir()
    (out / "notes.txt").write_text("mine")
    save_best = train_module.SaveBest._on_step

    def interrupt(self: Any) -> bool:
        save_best(self)
        raise KeyboardInterrupt

    monkeypatch.setattr(train_module.SaveBest, "_on_step", interrupt)
    args = quick_args(out / "sub", "ppo", "Pendulum-v1", checkpoint_freq=10_000)
    with pytest.raises(KeyboardInterrupt):
        train(args)
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]
    # a run folder that was there before (with a user's file in it) is kept, emptied of the run
    folder = out / "sub" / "ppo-Pendulum-v1-s0"
    folder.mkdir(parents=True)
    (folder / "README").write_text("mine")
    with pytest.raises(KeyboardInterrupt):
        train(args)
    assert sorted(p.name for p in folder.iterdir()) == ["README"]
    # after a checkpoint the run is resumable: nothing is removed
    monkeypatch.setattr(train_module.SaveBest, "_on_step", save_best)

    def crash(*_args: Any, **_kwargs: Any) -> None:  # the final evaluation, after the checkpoint
        raise KeyboardInterrupt

    monkeypatch.setattr(train_module, "evaluate_policy_fn", crash)
    with pytest.raises(KeyboardInterrupt):
        train(args)
    assert read_checkpoints(folder / "checkpoints")[-1]["timesteps"] == 192
    assert {"README", "checkpoints", "eval", "best.zip", "tb"} <= {p.name for p in folder.iterdir()}


def test_a_fresh_run_refuses_a_folder_with_an_earlier_runs_files(tmp_path: Path) -> None:
    # bug caught: a re-run into the folder of a killed run reused its best.zip and learning
    # curve (curve.png drawn from the killed run's evaluations) and added a second tb/ run
    args = quick_args(tmp_path, "ppo", "Pendulum-v1")
    folder = tmp_path / "ppo-Pendulum-v1-s0"
    (folder / "eval").mkdir(parents=True)
    (folder / "eval" / "evaluations.npz").write_bytes(b"killed run")
    (folder / "best.zip").write_bytes(b"killed run")
    with pytest.raises(InvalidArgumentError, match="stopped before its first checkpoint") as err:
        train(args)
    assert "(best.zip, eval)" in str(err.value) and "remove the folder" in str(err.value)
    with pytest.raises(InvalidArgumentError, match="cannot be resumed"):
        train(dataclasses.replace(args, resume=True))
    (folder / "checkpoints").mkdir()
    entry = {"timesteps": 9984, "model": "step_9984.zip"}
    (folder / "checkpoints" / "latest.json").write_text(json.dumps({"checkpoints": [entry]}))
    with pytest.raises(InvalidArgumentError, match="unfinished run") as err:
        train(args)
    assert "9984 steps" in str(err.value) and "pass --resume" in str(err.value)
    # nothing was deleted or rewritten
    assert (folder / "best.zip").read_bytes() == b"killed run"
    assert sorted(p.name for p in folder.iterdir()) == ["best.zip", "checkpoints", "eval"]


def test_evaluate_on_another_env_says_which_env_the_agent_was_trained_on(
    capsys: pytest.CaptureFixture[str],
) -> None:
    # bugs caught: the training env_kwargs applied to the other env first ("dataset: not an
    # argument of TeleopEnv"), a TypeError traceback for a non-MedRob env
    from medrob_gym.baselines.sb3 import load_agent

    from medrob_gym.rl.evaluate import _check_env, _check_spaces

    argv = ["evaluate", "--agent", "ppo-Tracking-v1", "--episodes", "1", "--no-progress"]
    for env_id in (
        "MedRob/Teleop-v1",
        "CartPole-v1",
        "MedRob/Correlation-v0",
        "MedRob/Tracking-v0",
    ):
        assert main([*argv, "--env", env_id]) == 2, env_id
        err = _one_line_error(capsys)
        assert "env: the agent was trained on MedRob/Tracking-v1" in err, err
        assert f"{env_id} " in err and "pass the env it was trained on" in err, err
    # an env that takes the agent's env_kwargs and has its spaces is still accepted
    model, meta = load_agent("baselines/trained/ppo-Teleop-v1.zip")
    _check_env("MedRob/Teleop-v0", meta)
    _check_spaces(model, "MedRob/Teleop-v0", meta)


def test_more_steps_than_asked_for_are_explained(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # bug caught: `--timesteps 10` said "trained 64 steps" with no word why
    hp = ["n_steps=32", "batch_size=32", "n_epochs=1", "env_kwargs={max_episode_steps: 48}"]
    argv = ["train", "--algo", "ppo", "--env", "Pendulum-v1", "--n-envs", "2", "--no-progress"]
    argv += ["--out", str(tmp_path), "--eval-episodes", "1", "--hyperparams", *hp]
    assert main([*argv, "--timesteps", "10"]) == 0
    out = capsys.readouterr().out
    assert "trained 64 steps" in out
    assert "note: trained 64 steps, not the 10 asked for" in out
    assert "n_envs × n_steps = 2 × 32 = 64 steps" in out
    result = train(quick_args(tmp_path / "b", "ppo", "Pendulum-v1", timesteps=128))
    assert result.timesteps == 128 and result.note is None  # a multiple of the rollout


def test_a_video_that_cannot_be_written_is_refused_before_the_episodes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # bug caught: without imageio-ffmpeg, `--video out.mp4` ran and rendered the whole episode,
    # then crashed (ValueError: Could not find a backend ..., exit 1)
    import imageio.v2 as imageio

    import medrob_gym.rl.evaluate as evaluate_module
    from medrob_gym.rl.evaluate import check_video_path, write_video

    def no_backend(uri: Any, *args: Any, **kwargs: Any) -> None:
        raise ValueError(f"Could not find a backend to open `{uri}`` with iomode `wI`.")

    def not_run(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("the episodes ran")

    monkeypatch.setattr(imageio, "mimwrite", no_backend)
    monkeypatch.setattr(evaluate_module, "evaluate_agent", not_run)
    argv = ["evaluate", "--agent", "sac-PIDTuning-v0", "--episodes", "1", "--no-progress"]
    assert main([*argv, "--video", str(tmp_path / "ep.mp4")]) == 2
    err = _one_line_error(capsys)
    assert "--video: cannot write .mp4 videos" in err and "pip install imageio[ffmpeg]" in err
    assert "or use a .gif" in err
    assert main([*argv, "--video", str(tmp_path / "ep.avi")]) == 2
    assert "use a .gif or .mp4 file name" in _one_line_error(capsys)
    assert check_video_path(tmp_path / "ep.gif") == tmp_path / "ep.gif"  # Pillow: always
    with pytest.raises(InvalidArgumentError, match="pip install imageio"):
        write_video(tmp_path / "ep.mp4", [np.zeros((16, 16, 3), np.uint8)], "Pendulum-v1")
    assert not list(tmp_path.iterdir())


def _policy_vector(model: Any) -> torch.Tensor:
    return torch.cat([p.detach().flatten().clone() for p in model.policy.parameters()])


def test_a_run_that_cannot_learn_says_so(tmp_path: Path) -> None:
    # bugs caught: a one-rollout run with a lin_ schedule (its only update at rate 0) and a
    # --resume already at --timesteps both said "trained N steps" and changed no weight
    hp = {"n_steps": 32, "n_envs": 2, "batch_size": 32, "n_epochs": 1, **SHORT}
    lin = quick_args(
        tmp_path / "lin", "ppo", "Pendulum-v1", timesteps=64, eval_freq=64, checkpoint_freq=64,
        hyperparams={**hp, "learning_rate": "lin_1.0e-3"},
    )  # fmt: skip
    before = _policy_vector(build_model(lin))
    result = train(lin)
    assert result.note is not None and result.note.startswith(
        "note: this run learned nothing: its only update, after the rollout of n_envs × "
        "n_steps = 2 × 32 = 64 steps, comes at the end of the learning-rate schedule"
    )
    assert torch.equal(_policy_vector(result.model), before)  # the note is true: nothing moved
    result = train(dataclasses.replace(lin, resume=True))  # resumed to the same total
    assert result.note == (
        "note: nothing to train: the run is at 64 steps and --timesteps is the total (64); "
        "pass a larger --timesteps to train more"
    )
    # resumed by one rollout: again only the last update, at rate 0
    result = train(dataclasses.replace(lin, resume=True, timesteps=128))
    assert result.note is not None and "learned nothing" in result.note
    assert torch.equal(_policy_vector(result.model), before)
    # by two rollouts: the first update at 1 - 192/256 of the rate; a constant rate learns
    # from one
    result = train(dataclasses.replace(lin, resume=True, timesteps=256))
    assert result.note is None and not torch.equal(_policy_vector(result.model), before)
    const = dataclasses.replace(
        lin, out=tmp_path / "const", hyperparams={**hp, "learning_rate": 1.0e-3}
    )
    assert train(const).note is None


def test_idle_note_counts_learning_starts_and_the_schedule(tmp_path: Path) -> None:
    # the rule behind the note: the first update's progress is 1 - (start + rollout) / total
    from medrob_gym.rl.train import _idle_note

    def model(algo: str, **hp: Any) -> Any:
        return build_model(quick_args(tmp_path, algo, "Pendulum-v1", hyperparams=hp))

    ppo = model("ppo", n_steps=32, n_envs=2, batch_size=32, learning_rate="lin_1.0e-3")
    assert "learned nothing" in (_idle_note(ppo, 64) or "")
    assert "learned nothing" in (_idle_note(ppo, 50) or "")  # one rollout past 50: still one
    assert _idle_note(ppo, 65) is None  # two rollouts: the first at progress 63/65
    sac = model("sac", learning_starts=100, buffer_size=500, batch_size=16)
    assert "no update" in (_idle_note(sac, 100) or "") and "learning_starts = 100" in (
        _idle_note(sac, 100) or ""
    )
    assert _idle_note(sac, 101) is None  # updates once num_timesteps > learning_starts
    sac = model("sac", learning_starts=1, buffer_size=500, batch_size=16)
    assert "no update" in (_idle_note(sac, 1) or "")  # 1 step is not > learning_starts = 1


def test_resume_refuses_settings_other_than_the_checkpoints(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # bugs caught: --resume with new --hyperparams trained on with the checkpoint's learning
    # rate while agent.json showed the new one; a resumed 4-env run continued on the config's
    # n_envs without a word; SAC resumed with another --n-envs crashed in the replay buffer
    hp = {**tiny("sac"), "policy_kwargs": {"net_arch": [16]}}
    first = train(quick_args(tmp_path, "sac", "Pendulum-v1", timesteps=96, hyperparams=hp))
    stored = read_checkpoints(first.run_dir / "checkpoints")[-1]["settings"]
    assert stored["n_envs"] == 1 and stored["algo_kwargs"]["batch_size"] == 32
    before = sorted(p.name for p in (first.run_dir / "checkpoints").iterdir())
    argv = ["train", "--algo", "sac", "--env", "Pendulum-v1", "--out", str(tmp_path)]
    argv += ["--timesteps", "192", "--resume", "--no-progress", "--eval-episodes", "2"]
    argv += ["--hyperparams", *(f"{k}={v}" for k, v in hp.items() if k != "policy_kwargs")]
    argv += ["policy_kwargs={net_arch: [16]}"]
    assert main([*argv, "learning_rate=1.0e-5"]) == 2
    err = _one_line_error(capsys)
    assert "resume: the run in " in err and "learning_rate: 0.001 -> 1e-05" in err, err
    assert "resume it with its own (the same --n-envs" in err
    assert main([*argv, "--n-envs", "2"]) == 2
    assert "n_envs: 1 -> 2" in _one_line_error(capsys)
    assert sorted(p.name for p in (first.run_dir / "checkpoints").iterdir()) == before
    assert main(argv) == 0  # its own settings: resumed
    assert read_checkpoints(first.run_dir / "checkpoints")[-1]["timesteps"] == 192


def test_resume_from_a_damaged_checkpoint_list(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # bugs caught: a JSONDecodeError / FileNotFoundError traceback (exit 1) for a latest.json
    # that is not JSON or names a deleted checkpoint
    args = quick_args(tmp_path, "ppo", "Pendulum-v1", timesteps=128, checkpoint_freq=64)
    first = train(args)
    ckpt = first.run_dir / "checkpoints"
    assert [h["timesteps"] for h in read_checkpoints(ckpt)] == [64, 128]
    (ckpt / "step_128.zip").unlink()  # the newest is gone: resumed from the one before
    resumed = train(dataclasses.replace(args, timesteps=192, resume=True))
    out = capsys.readouterr().out
    assert (
        "note: the newest checkpoint (128 steps) is missing step_128.zip; resuming from the" in out
    )
    assert "resuming from " in out and "step_64.zip at 64 steps" in out
    assert resumed.timesteps == 192
    for text, why in [("{not json", "JSONDecodeError"), ('{"other": 1}', "no key 'checkpoints'")]:
        (ckpt / "latest.json").write_text(text)
        argv = ["train", "--algo", "ppo", "--env", "Pendulum-v1", "--out", str(tmp_path)]
        hp = [f"{k}={v}" for k, v in tiny("ppo").items() if k != "env_kwargs"]
        argv += ["--resume", "--timesteps", "256", "--hyperparams", *hp]
        assert main([*argv, "env_kwargs={max_episode_steps: 48}"]) == 2
        err = _one_line_error(capsys)
        assert f"{ckpt / 'latest.json'}: not medrob train's list of checkpoints ({why}" in err
        assert f"remove the run folder {first.run_dir} to start the run again" in err
    (ckpt / "latest.json").write_text('{"checkpoints": [{"timesteps": 64, "model": "gone.zip"}]}')
    with pytest.raises(InvalidArgumentError, match=r"are missing \(e.g. gone.zip\)"):
        train(dataclasses.replace(args, timesteps=256, resume=True))


def test_a_replaced_mapping_is_noted_before_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # bug caught: --hyperparams 'env_kwargs={...}' silently dropped the block's other env_kwargs
    # (Tracking-v1's dataset: extmarker: the agent trained on synthetic breathing)
    args = quick_args(tmp_path, "ppo", "MedRob/Tracking-v1", timesteps=64)
    args = dataclasses.replace(
        args, hyperparams={**tiny("ppo"), "env_kwargs": "{max_episode_steps: 48}"}
    )
    result = train(args)
    out = capsys.readouterr().out
    assert out.startswith("note: --hyperparams env_kwargs replaces the block's env_kwargs: dropped")
    assert "dataset: extmarker" in out.splitlines()[0]
    assert "dataset" not in result.metadata["env_kwargs"]  # what the note said


def test_a_batch_size_past_the_rollout_is_told_plainly(capsys: pytest.CaptureFixture[str]) -> None:
    """Caught: ``--n-envs 4`` against a block with ``batch_size: 1024`` gave only SB3's "after
    every 0 untruncated mini-batches, there will be a truncated mini-batch of size 128"; PPO
    then trains each epoch on one mini-batch of the whole rollout."""
    hyper = {**tiny("ppo"), "batch_size": 1024}  # n_envs 2 x n_steps 32 = 64 steps
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        model = build_model(Args(algo="ppo", env_id="Pendulum-v1", hyperparams=hyper))
    assert (model.batch_size, model.n_steps * model.n_envs) == (1024, 64)
    assert capsys.readouterr().out == (
        "note: batch_size 1024 is larger than the rollout (n_envs × n_steps = 2 × 32 = 64 "
        "steps): PPO trains each epoch on one mini-batch of 64 steps, not 1024 (pass "
        "--hyperparams batch_size=64 to say so, or a larger --n-envs or n_steps for "
        "mini-batches of 1024)\n"
    )
    assert not [w for w in caught if "mini-batch" in str(w.message)]  # SB3's, replaced
    # equal to the rollout: nothing to say; a size that does not divide it: SB3's own warning
    # (its wording is right there) goes through
    for batch, warned in [(64, False), (48, True)]:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            build_model(
                Args(algo="ppo", env_id="Pendulum-v1", hyperparams={**hyper, "batch_size": batch})
            )
        assert capsys.readouterr().out == ""
        assert any("truncated mini-batch of size 16" in str(w.message) for w in caught) is warned

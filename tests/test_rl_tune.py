"""``medrob tune``: an optuna study on the train split, resumable, scored by train-split episodes."""

from __future__ import annotations

import json
from pathlib import Path

import optuna
import pytest

from medrob_gym.cli import main
from medrob_gym.errors import InvalidArgumentError
from medrob_gym.rl.config import load_config
from medrob_gym.rl.tune import TuneArgs, sample_params, tune

ENV = "MedRob/PIDTuning-v0"

_FIXED = {
    "n_steps": 16,
    "batch_size": 256,
    "net_arch": "large",
    "n_epochs": 5,
    "gamma": 0.95,
    "gae_lambda": 0.9,
    "learning_rate": 1e-3,
    "clip_range": 0.3,
    "ent_coef": 1e-4,
}


def _config(tmp_path: Path) -> Path:
    # a short PIDTuning episode (2 trials of 0.3 s responses) keeps a trial at a few seconds
    path = tmp_path / "ppo.yml"
    path.write_text(
        f"{ENV}:\n  n_envs: 1\n  n_timesteps: 1000\n  policy: MlpPolicy\n  normalize: true\n"
        "  env_kwargs: {iterations: 2, duration_s: 0.3, disturbance_time_s: 0.15}\n"
    )
    return path


def _args(tmp_path: Path, **kw: object) -> TuneArgs:
    base = dict(
        algo="ppo",
        env_id=ENV,
        trials=2,
        timesteps=32,
        eval_episodes=2,
        metric="itae",
        config=_config(tmp_path),
        out=tmp_path / "study",
        progress_bar=False,
    )
    base.update(kw)
    return TuneArgs(**base)  # type: ignore[arg-type]


def test_the_ppo_space_maps_names_and_fits_the_batch_into_the_rollout() -> None:
    # bugs caught: batch_size above n_steps * n_envs (SB3 refuses it), a net_arch name passed
    # through instead of its layer sizes
    small = sample_params("ppo", optuna.trial.FixedTrial(_FIXED), n_envs=4)
    assert small["batch_size"] == 64
    assert small["policy_kwargs"] == {"net_arch": [256, 256]}
    assert small["learning_rate"] == 1e-3 and small["gae_lambda"] == 0.9
    assert sample_params("ppo", optuna.trial.FixedTrial(_FIXED), n_envs=32)["batch_size"] == 256


def test_the_ppo_lstm_space_adds_the_lstm_width_and_is_a_valid_block() -> None:
    # bugs caught: PPO's net_arch dropped when the LSTM's width is added, or a key that
    # RecurrentPPO's config check refuses (the study would fail at its first trial)
    params = sample_params(
        "ppo_lstm", optuna.trial.FixedTrial({**_FIXED, "lstm_hidden_size": 32}), 4
    )
    assert params["policy_kwargs"] == {"net_arch": [256, 256], "lstm_hidden_size": 32}
    cfg = load_config("ppo_lstm", "MedRob/Teleop-v1")
    from medrob_gym.rl.config import parse_override

    block = parse_override(cfg, {k: json.dumps(v) for k, v in params.items()})
    assert block.algo_kwargs["policy_kwargs"]["lstm_hidden_size"] == 32
    assert block.algo_kwargs["n_steps"] == 16


def test_a_study_trains_on_train_scores_by_its_metric_and_writes_the_best_block(
    tmp_path: Path,
) -> None:
    result = tune(_args(tmp_path, trials=3))
    summary = json.loads((tmp_path / "study" / "summary.json").read_text())
    trials = summary["trials"]
    assert [t["state"] for t in trials] == ["COMPLETE"] * 3
    # fANOVA importances from 3 trials on: one per searched parameter, normalised
    assert set(summary["importances"]) == set(trials[0]["params"])
    assert sum(summary["importances"].values()) == pytest.approx(1.0, abs=1e-3)
    for t in trials:
        meta = json.loads(
            (
                tmp_path
                / "study"
                / f"trial-{t['number']:03d}"
                / "ppo-PIDTuning-v0-s0"
                / "agent.json"
            ).read_text()
        )
        # the objective is the run's own train-split evaluation, not another score
        assert meta["env_kwargs"]["split"] == "train"
        assert t["value"] == pytest.approx(meta["evaluation"]["metrics"]["itae"], rel=1e-12)
        assert meta["evaluation"]["episodes"] == 2
        assert meta["config"]["learning_rate"] == t["params"]["learning_rate"]
        # bug caught: the sampled batch_size reported where the trained one was capped at
        # n_steps * n_envs (the summaries and the best: line said 256, best.yml 128)
        assert meta["config"]["batch_size"] == t["params"]["batch_size"] <= t["params"]["n_steps"]
    # (the test needs a capped trial: n_envs 1, and seed 0's trials draw some batch > n_steps)
    assert any(t["sampled"]["batch_size"] != t["params"]["batch_size"] for t in trials)
    # minimised: the best is the smaller itae (a sign slip would pick the larger)
    values = [t["value"] for t in trials]
    assert result.best_value == min(values) and summary["best"]["value"] == min(values)
    best = trials[values.index(min(values))]
    cfg = load_config("ppo", ENV, tmp_path / "study" / "best.yml")  # the checked format reads it
    assert cfg.raw["learning_rate"] == best["params"]["learning_rate"]
    assert cfg.raw["n_steps"] == best["params"]["n_steps"]
    assert cfg.raw["batch_size"] == best["params"]["batch_size"]
    assert result.best_params == best["params"] == summary["best"]["params"]
    assert cfg.env_kwargs["split"] == "train"
    md = (tmp_path / "study" / "summary.md").read_text()
    worst = trials[values.index(max(values))]
    assert md.index(f"| {best['number']} |") < md.index(f"| {worst['number']} |")
    head = md.split("\n| trial | value | wall s | ")[1].split(" |\n")[0].split(" | ")
    for t in trials:  # the table's cells are the trained values too
        row = next(line for line in md.splitlines() if line.startswith(f"| {t['number']} |"))
        assert row.split(" | ")[3 + head.index("batch_size")] == str(t["params"]["batch_size"])
    assert "Parameter importances (fANOVA over 3 trials)" in md


def test_a_resumed_study_runs_only_the_missing_trials_with_new_proposals(tmp_path: Path) -> None:
    tune(_args(tmp_path, trials=1))
    first = tmp_path / "study" / "trial-000" / "ppo-PIDTuning-v0-s0" / "agent.json"
    stamp = first.stat().st_mtime_ns
    result = tune(_args(tmp_path, trials=2))
    assert result.complete == 2
    assert first.stat().st_mtime_ns == stamp  # trial 0 was not trained again
    trials = result.summary["trials"]
    # bug caught: a resumed (or second) worker reseeded with the same seed proposes trial 0's
    # start-up parameters again
    assert trials[0]["params"] != trials[1]["params"]
    assert tune(_args(tmp_path, trials=2)).complete == 2  # nothing left to do


def test_a_study_with_other_settings_is_refused_and_an_unknown_metric_named(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tune(_args(tmp_path, trials=1))
    with pytest.raises(InvalidArgumentError, match=r"other settings \(timesteps: 32 -> 64\)"):
        tune(_args(tmp_path, trials=1, timesteps=64))
    assert main(_argv(tmp_path, "b", "--metric", "itea")) == 2
    err = capsys.readouterr().err
    assert "no episode metric 'itea'" in err and "itae" in err and "Traceback" not in err
    assert main(_argv(tmp_path, "c", "--trials", "0")) == 2
    assert "--trials: must be >= 1" in capsys.readouterr().err
    assert main(_argv(tmp_path, "d", "--metric", "itae")) == 0
    assert "best: " in capsys.readouterr().out


def test_the_committed_pidtuning_block_is_the_studys_best_trial() -> None:
    # bug caught: a transcription slip between the study's best trial and configs/ppo.yml
    # (a swapped gamma / gae_lambda, a wrong net size, the learning rate off by a decade)
    from medrob_gym.rl.train import Args, resolve_config

    study = Path(__file__).parents[1] / "docs" / "studies" / "ppo-PIDTuning-v0.json"
    block = json.loads(study.read_text())["best"]["block"]
    raw = resolve_config(Args(algo="ppo", env_id=ENV)).raw
    # the final budget is longer than a trial's; the learning rate is rounded, ent_coef 9e-8 -> 0
    rounded = ("n_timesteps", "learning_rate", "ent_coef")
    assert {k: v for k, v in raw.items() if k not in rounded} == {
        k: v for k, v in block.items() if k not in rounded
    }
    assert raw["learning_rate"] == pytest.approx(block["learning_rate"], rel=5e-3)
    assert raw["ent_coef"] == pytest.approx(block["ent_coef"], abs=1e-6)


def test_a_bad_seed_is_a_one_line_error_before_the_study_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # bug caught: TPESampler's "Seed must be between 0 and 2**32 - 1" traceback (exit 1), after
    # study.db was made
    argv = ["tune", "--algo", "ppo", "--env", ENV, "--trials", "1", "--timesteps", "10"]
    for seed in ("-1", str(2**32 - 1)):
        assert main([*argv, "--seed", seed, "--out", str(tmp_path / "s"), "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert "--seed: must be" in err and err.count("\n") == 1, err
    for seed in (-1, 2**32 - 10):  # the library too
        with pytest.raises(InvalidArgumentError, match="seed: must be"):
            tune(_args(tmp_path, seed=seed))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ppo.yml"]


def _argv(tmp_path: Path, out: str, *extra: str) -> list[str]:
    cfg = str(_config(tmp_path))
    return [
        "tune",
        "--algo",
        "ppo",
        "--env",
        ENV,
        "--config",
        cfg,
        "--trials",
        "1",
        "--timesteps",
        "32",
        "--eval-episodes",
        "1",
        "--no-progress",
        "--out",
        str(tmp_path / out),
        *extra,
    ]


def test_a_metric_the_env_lacks_is_refused_before_training_and_before_the_study_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    # bug caught: the error came after a whole trial had trained, and study.db kept the wrong
    # metric, so the corrected command was refused ("holds a study with other settings")
    import medrob_gym.rl.train as train_module

    def no_training(args: object) -> None:
        raise AssertionError("trained")

    monkeypatch.setattr(train_module, "train", no_training)
    assert main(_argv(tmp_path, "b", "--metric", "rmse_mm")) == 2
    err = capsys.readouterr().err
    assert err.startswith("medrob tune: error: metric: MedRob/PIDTuning-v0 has no episode ")
    assert "'rmse_mm' (it has: " in err and "itae" in err and err.count("\n") == 1, err
    with pytest.raises(InvalidArgumentError, match=r"no episode metric 'itea' \(it has: .*itae"):
        tune(_args(tmp_path, metric="itea"))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ppo.yml"]  # no study folder


def test_a_metric_missing_from_an_episode_stops_the_study_without_optuna_s_traceback(
    tmp_path: Path, caplog: pytest.LogCaptureFixture, monkeypatch: pytest.MonkeyPatch
) -> None:
    # (an env whose reset reports a metric its episodes lack: the check after the trial)
    # raised from the objective, optuna logged "Trial 0 failed ... because of the following
    # error" with a whole traceback before the command's one line, and went on to trial 1
    import optuna

    import medrob_gym.rl.tune as tune_module

    monkeypatch.setattr(tune_module, "env_metric_names", lambda cfg: ["itea"])
    optuna.logging.enable_propagation()  # its records reach caplog
    try:
        with (
            caplog.at_level("WARNING"),
            pytest.raises(
                InvalidArgumentError, match=r"^metric: .* has no episode metric 'itea' \(it has: "
            ),
        ):
            tune(_args(tmp_path, trials=3, metric="itea", eval_episodes=1))
    finally:
        optuna.logging.disable_propagation()
    assert not [r for r in caplog.records if "failed" in r.getMessage()], caplog.text
    study = optuna.load_study(
        study_name=None, storage=f"sqlite:///{tmp_path / 'study' / 'study.db'}"
    )
    assert len(study.trials) == 1  # stopped after the first trial, not three


def test_ctrl_c_is_one_line_and_the_same_command_resumes_the_study(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    caplog: pytest.LogCaptureFixture,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # bug caught: optuna's "Trial 0 failed with parameters ... KeyboardInterrupt()" warning and
    # ~40 lines of traceback before "medrob tune: interrupted"
    import optuna

    import medrob_gym.rl.train as train_module

    real_train = train_module.train

    def interrupted(args: train_module.Args, **kwargs: object) -> object:
        # a run interrupted after its checkpoint (e.g. in the final evaluation) keeps files
        ckpt = Path(args.out) / "ppo-PIDTuning-v0-s0" / "checkpoints"
        ckpt.mkdir(parents=True)
        (ckpt / "ckpt_32_steps.zip").write_bytes(b"")
        raise KeyboardInterrupt

    monkeypatch.setattr(train_module, "train", interrupted)
    argv = _argv(tmp_path, "study", "--metric", "itae", "--trials", "2")
    optuna.logging.enable_propagation()  # its records reach caplog
    try:
        with caplog.at_level("WARNING"):
            assert main(argv) == 130
    finally:
        optuna.logging.disable_propagation()
    assert capsys.readouterr().err == "medrob tune: interrupted\n"
    assert not caplog.records, caplog.text
    folder = tmp_path / "study"
    assert not (folder / "trial-000").exists()  # the interrupted trial's partial run
    summary = json.loads((folder / "summary.json").read_text())
    assert [(t["state"], t["interrupted"]) for t in summary["trials"]] == [("PRUNED", True)]
    assert "trial 0 (interrupted)" in (folder / "summary.md").read_text()

    monkeypatch.setattr(train_module, "train", real_train)
    assert main(argv) == 0  # the same command: the interrupted trial does not count
    assert "2 complete trials in" in capsys.readouterr().out
    summary = json.loads((folder / "summary.json").read_text())
    assert [t["state"] for t in summary["trials"]] == ["PRUNED", "COMPLETE", "COMPLETE"]
    assert sorted(p.name for p in folder.glob("trial-*")) == ["trial-001", "trial-002"]


def test_a_block_mapping_the_sampler_replaces_is_noted_once_per_study(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # bug caught: every trial printed train()'s "--hyperparams policy_kwargs replaces ..." note
    # (the user passed no --hyperparams), with a different "repeat the keys" hint per draw
    path = tmp_path / "with-policy-kwargs.yml"  # _args rewrites _config's file
    path.write_text(_config(tmp_path).read_text() + "  policy_kwargs: {log_std_init: -1.0}\n")
    tune(_args(tmp_path, config=path, trials=2))
    notes = [line for line in capsys.readouterr().out.splitlines() if line.startswith("note:")]
    assert notes == [
        "note: a trial's sampled policy_kwargs replaces the block's policy_kwargs: dropped "
        "log_std_init: -1.0 (the sampled mapping replaces the block's, as in rl-zoo3)"
    ]

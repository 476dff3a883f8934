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
    # minimised: the best is the smaller itae (a sign slip would pick the larger)
    values = [t["value"] for t in trials]
    assert result.best_value == min(values) and summary["best"]["value"] == min(values)
    best = trials[values.index(min(values))]
    cfg = load_config("ppo", ENV, tmp_path / "study" / "best.yml")  # the checked format reads it
    assert cfg.raw["learning_rate"] == best["params"]["learning_rate"]
    assert cfg.raw["n_steps"] == best["params"]["n_steps"]
    assert cfg.env_kwargs["split"] == "train"
    md = (tmp_path / "study" / "summary.md").read_text()
    worst = trials[values.index(max(values))]
    assert md.index(f"| {best['number']} |") < md.index(f"| {worst['number']} |")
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
    cfg = str(_config(tmp_path))
    argv = [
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
    ]
    assert main([*argv, "--metric", "itea", "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert "no episode metric 'itea'" in err and "itae" in err and "Traceback" not in err
    assert main([*argv, "--trials", "0", "--out", str(tmp_path / "c")]) == 2
    assert "--trials: must be >= 1" in capsys.readouterr().err
    assert main([*argv, "--metric", "itae", "--out", str(tmp_path / "d")]) == 0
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


def test_a_metric_the_env_lacks_stops_the_study_without_optuna_s_traceback(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    # raised from the objective, optuna logged "Trial 0 failed ... because of the following
    # error" with a whole traceback before the command's one line, and went on to trial 1
    import optuna

    from medrob_gym.errors import InvalidArgumentError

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

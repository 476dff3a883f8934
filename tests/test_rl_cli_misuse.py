"""A new user's mistakes with ``medrob train`` / ``tune`` / ``evaluate``: one line, exit 2, what to
do instead; and docs/leaderboard.md's recipe for putting a trained agent on the leaderboard."""

from __future__ import annotations

import re
import zipfile
from pathlib import Path
from typing import Any

import gymnasium as gym
import pytest
from medrob_gym.baselines.rl import shipped_agents
from medrob_gym.baselines.sb3 import SB3Agent, load_agent

from medrob_gym.cli import build_parser, main
from medrob_gym.envs.task import task_of
from medrob_gym.errors import ConfigError, InvalidArgumentError
from medrob_gym.rl.evaluate import check_env_id

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


# --------------------------------------------------------------------------------------------
# medrob evaluate --agent <a path that does not exist>
# --------------------------------------------------------------------------------------------


def test_a_missing_agent_file_is_said_to_not_exist(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Bug caught: ``--agent nonexist.zip`` said "is not an agent .zip file", as if the file
    were there but of the wrong kind."""
    monkeypatch.chdir(tmp_path)
    assert main(["evaluate", "--agent", "nonexist.zip"]) == 2
    err = _one_line_error(capsys)
    assert "--agent: nonexist.zip does not exist;" in err
    assert "not an agent .zip" not in err
    # how to name a shipped agent instead, and which there are
    assert "name a shipped agent, without a folder or .zip:" in err
    assert all(p.stem in err for p, _ in shipped_agents())
    # a shipped agent's name given as a file name: the name it means
    assert main(["evaluate", "--agent", "ppo-Tracking-v1.zip"]) == 2
    assert "does not exist (did you mean 'ppo-Tracking-v1'?)" in _one_line_error(capsys)
    assert main(["evaluate", "--agent", str(tmp_path / "runs" / "agent.zip"), "--rescore"]) == 2
    assert f"{tmp_path / 'runs' / 'agent.zip'} does not exist" in _one_line_error(capsys)


def test_an_existing_file_that_is_not_an_agent_keeps_its_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = tmp_path / "notes.txt"
    text.write_text("not an agent")
    assert main(["evaluate", "--agent", str(text)]) == 2
    assert f"agent: {text} is not an agent .zip file" in _one_line_error(capsys)
    assert main(["evaluate", "--agent", str(tmp_path)]) == 2  # a folder
    assert "is not an agent .zip file" in _one_line_error(capsys)
    fake = tmp_path / "fake.zip"
    fake.write_text("not a zip")
    assert main(["evaluate", "--agent", str(fake)]) == 2
    assert "not a zip file" in _one_line_error(capsys)


def test_the_library_says_a_missing_agent_file_does_not_exist(tmp_path: Path) -> None:
    missing = tmp_path / "none.zip"
    with pytest.raises(InvalidArgumentError, match=r"^agent: .*none\.zip does not exist"):
        load_agent(missing)
    with zipfile.ZipFile(tmp_path / "empty.zip", "w"):
        pass
    with pytest.raises(ConfigError, match="not a stable-baselines3 agent file"):
        load_agent(tmp_path / "empty.zip")  # exists: its own error, unchanged
    agent = SB3Agent(missing)  # loaded on the first reset (a leaderboard plugin's agent)
    env = gym.make("MedRob/PIDTuning-v0")
    try:
        with pytest.raises(InvalidArgumentError, match="does not exist"):
            agent.reset(task_of(env))
    finally:
        env.close()


# --------------------------------------------------------------------------------------------
# medrob train / tune --env Tracking-v1 (a short id)
# --------------------------------------------------------------------------------------------


def test_env_id_hint() -> None:
    from medrob_gym.rl.evaluate import env_id_hint

    assert env_id_hint("Tracking-v1") == " (did you mean 'MedRob/Tracking-v1'?)"
    assert env_id_hint("PIDTuning-v0") == " (did you mean 'MedRob/PIDTuning-v0'?)"
    assert env_id_hint("MedRob/Trackin-v1") == " (did you mean 'MedRob/Tracking-v1'?)"  # typo
    assert env_id_hint("MedRob/Tracking-v1") == ""  # registered: nothing to hint
    assert env_id_hint("Pendulum-v1") == ""
    assert env_id_hint("NoSuch-v0") == ""
    assert env_id_hint(None) == ""  # type: ignore[arg-type]
    with pytest.raises(
        InvalidArgumentError,
        match=r"^env: unknown environment id 'Tracking-v1' \(did you mean 'MedRob/Tracking-v1'\?\); "
        r"ours: MedRob/",
    ):
        check_env_id("Tracking-v1")
    assert check_env_id("MedRob/Tracking-v1") == "MedRob/Tracking-v1"


@pytest.mark.parametrize("command", ["train", "tune"])
def test_a_short_env_id_is_refused_with_the_full_one(
    command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Bug caught: ``--env Tracking-v1`` refused without the id it stands for (``medrob
    leaderboard --envs`` takes short ids). Still refused: the full id names the run folder and
    is stored in the agent file."""
    out = tmp_path / "out"
    argv = [command, "--algo", "ppo", "--env", "Tracking-v1", "--timesteps", "10"]
    assert main([*argv, "--out", str(out), "--no-progress"]) == 2
    err = _one_line_error(capsys)
    assert "unknown environment id 'Tracking-v1' (did you mean 'MedRob/Tracking-v1'?)" in err
    assert not out.exists()


# --------------------------------------------------------------------------------------------
# docs/leaderboard.md: "Your own trained agent"
# --------------------------------------------------------------------------------------------


def _section() -> str:
    text = (DOCS / "leaderboard.md").read_text(encoding="utf-8")
    match = re.search(r"### Your own trained agent\n(.*?)\n#", text, re.S)
    assert match, "docs/leaderboard.md has no 'Your own trained agent' section"
    return match.group(1)


def test_the_trained_agent_plugin_of_the_docs_registers_the_run_of_its_command(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The plugin module shown registers SB3Agent with the agent file that the `medrob train`
    command shown writes, on its env, by register_agent's real signature; the leaderboard
    command shown parses."""
    import inspect

    import medrob_gym.baselines.registry as registry

    from medrob_gym.rl.train import Args, run_dir

    section = _section()
    (plugin,) = re.findall(r"```py\n(.*?)```", section, re.S)
    calls: list[tuple[tuple[Any, ...], dict[str, Any]]] = []

    def record(*args: Any, **kwargs: Any) -> None:
        inspect.signature(registry.register_agent).bind(*args, **kwargs)
        calls.append((args, kwargs))

    monkeypatch.setattr(registry, "register_agent", record)  # nothing is registered
    module = tmp_path / "my_agents.py"
    exec(compile(plugin, str(module), "exec"), {"__file__": str(module), "__name__": "my_agents"})
    ((env_id, name, factory, _), kwargs) = calls[0]
    assert factory is SB3Agent and kwargs["kind"] == "rl"
    inspect.signature(SB3Agent).bind(**{k: v for k, v in kwargs.items() if k != "kind"})

    train = re.search(r"^medrob train (.*?)\s+#", section, re.M)
    assert train
    parsed = build_parser().parse_args(["train", *train.group(1).split()])
    assert parsed.env == env_id
    run = run_dir(Args(algo=parsed.algo, env_id=parsed.env, seed=parsed.seed, out=parsed.out))
    assert Path(kwargs["path"]) == tmp_path / run / "agent.zip"  # beside the module
    assert f"medrob evaluate --agent {run / 'agent.zip'}" in section

    board = re.search(r"medrob leaderboard (.*)", section)
    assert board
    parsed = build_parser().parse_args(["leaderboard", *board.group(1).split()])
    assert parsed.imports == [module.stem] and parsed.envs == [env_id.split("/")[1]]
    assert f"`{name}`" in section
    assert "pickled" in section  # the trust note

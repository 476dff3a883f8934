"""The package skeleton: registration, the CLI, the agent registry, atomic writes."""

from __future__ import annotations

import json

import gymnasium as gym
import pytest

import medrob_gym
from medrob_gym import cli
from medrob_gym.errors import InvalidArgumentError, MedRobError
from medrob_gym.io import atomic_write_json


def test_every_env_id_is_registered() -> None:
    for env_id in medrob_gym.ENV_IDS:
        assert env_id in gym.registry, env_id


def test_register_is_idempotent() -> None:
    before = len(gym.registry)
    medrob_gym.register_envs()
    assert len(gym.registry) == before


def test_cli_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0
    assert medrob_gym.__version__ in capsys.readouterr().out


def test_cli_without_command_prints_help(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main([]) == 2
    assert "usage: medrob" in capsys.readouterr().out


def test_user_errors_are_value_errors() -> None:
    assert issubclass(InvalidArgumentError, ValueError)
    assert issubclass(InvalidArgumentError, MedRobError)


def test_atomic_write_json_leaves_no_temporary(tmp_path) -> None:  # type: ignore[no-untyped-def]
    target = tmp_path / "sub" / "x.json"
    atomic_write_json(target, {"b": 1, "a": [1, 2]})
    assert json.loads(target.read_text()) == {"a": [1, 2], "b": 1}
    assert [p.name for p in target.parent.iterdir()] == ["x.json"]


def test_atomic_write_keeps_old_file_on_failure(tmp_path) -> None:  # type: ignore[no-untyped-def]
    target = tmp_path / "x.json"
    atomic_write_json(target, {"ok": True})
    with pytest.raises(TypeError):  # NaN is written as null (tests/test_output_paths.py)
        atomic_write_json(target, {"bad": object()})
    assert json.loads(target.read_text()) == {"ok": True}
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]


def test_atomic_write_gives_ordinary_permissions(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import os

    target = tmp_path / "x.txt"
    atomic_write_json(target, {})
    umask = os.umask(0)
    os.umask(umask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~umask

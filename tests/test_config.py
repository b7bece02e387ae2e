"""Config loading: defaults validate, unknown keys and wrong types are named errors."""

from pathlib import Path

import pytest

from pacerplus.core.config import config_hash, load_config
from pacerplus.core.errors import ConfigError


def test_default_config_validates() -> None:
    cfg = load_config()
    assert cfg["run"]["seed"] == 0
    assert set(cfg) >= {"run", "ingest", "terrain", "keypoints", "pose3d", "masks", "simulate"}


def test_user_file_merges_over_defaults(tmp_path: Path) -> None:
    user = tmp_path / "user.yaml"
    user.write_text("run:\n  seed: 7\n")
    cfg = load_config(user)
    assert cfg["run"]["seed"] == 7
    assert cfg["run"]["threads"] == load_config()["run"]["threads"]
    assert config_hash(cfg) != config_hash(load_config())


def test_unknown_key_is_named(tmp_path: Path) -> None:
    user = tmp_path / "user.yaml"
    user.write_text("run:\n  sead: 7\n")
    with pytest.raises(ConfigError, match=r"user\.yaml: unknown key 'run\.sead'"):
        load_config(user)


def test_unknown_section_is_named(tmp_path: Path) -> None:
    user = tmp_path / "user.yaml"
    user.write_text("nonsense: {a: 1}\n")
    with pytest.raises(ConfigError, match="unknown key 'nonsense'"):
        load_config(user)


def test_wrong_type_is_named(tmp_path: Path) -> None:
    user = tmp_path / "user.yaml"
    user.write_text("run:\n  seed: seven\n")
    with pytest.raises(ConfigError, match=r"user\.yaml: key 'run\.seed'"):
        load_config(user)

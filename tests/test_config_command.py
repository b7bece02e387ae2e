"""`pacerplus config list|show|path`: the shipped configs, reachable without the repository."""

from __future__ import annotations

import yaml

from pacerplus.core.config import load_config
from pacerplus.core.paths import CONFIG_DIR, DEFAULT_CONFIG, PROFILES_DIR, TRAIN_CONFIG_DIR
from pacerplus.pipeline.cli import main


def test_show_prints_the_default_and_a_copy_of_it_is_a_valid_user_config(tmp_path, capsys):
    assert main(["config", "show"]) == 0
    text = capsys.readouterr().out
    assert text == DEFAULT_CONFIG.read_text()
    mine = tmp_path / "my.yaml"
    mine.write_text(text.replace("threads: 0", "threads: 1", 1))
    assert load_config(mine) == yaml.safe_load(mine.read_text())  # the full copy is itself the merged config


def test_path_names_train_configs_and_profile_folders(capsys):
    assert main(["config", "path", "train/smoke"]) == 0
    assert capsys.readouterr().out.strip() == str(TRAIN_CONFIG_DIR / "smoke.yaml")
    assert main(["config", "path", "train/smoke.yaml"]) == 0
    assert capsys.readouterr().out.strip() == str(TRAIN_CONFIG_DIR / "smoke.yaml")
    assert main(["config", "path", "profiles/slurm"]) == 0
    assert capsys.readouterr().out.strip() == str(PROFILES_DIR / "slurm")


def test_list_names_every_shipped_yaml(capsys):
    assert main(["config", "list"]) == 0
    rows = dict(line.split(None, 1) for line in capsys.readouterr().out.splitlines())
    want = {p.relative_to(CONFIG_DIR).with_suffix("").as_posix() for p in CONFIG_DIR.rglob("*.yaml")}
    assert set(rows) == want and {"default", "train/default", "train/smoke", "profiles/local/config"} <= want


def test_unknown_name_or_a_folder_to_show_is_one_line_exit_2(capsys):
    assert main(["config", "show", "nope"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nope: no such shipped config" in err and "train/smoke" in err
    assert main(["config", "path", "../.."]) == 2  # nothing outside configs/
    capsys.readouterr()
    assert main(["config", "show", "profiles/slurm"]) == 2
    assert "a folder" in capsys.readouterr().err

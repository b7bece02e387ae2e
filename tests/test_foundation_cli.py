"""The CLI lists its sub-commands, each with its own --help; errors become one line + exit 2."""

import subprocess
import sys

import pytest

from pacerplus.pipeline.cli import COMMAND_MODULES, _load_commands, build_parser, main

COMMAND_NAMES = [m.NAME for m in _load_commands()]  # a module's NAME may differ from its file (import_video: import-video)


def _subcommands() -> list[str]:
    parser = build_parser()
    action = next(a for a in parser._actions if a.dest == "command")
    return sorted(action.choices)


def test_every_listed_command_module_is_present() -> None:
    assert len(COMMAND_NAMES) == len(COMMAND_MODULES) and sorted(COMMAND_NAMES) == _subcommands()


@pytest.mark.parametrize("name", sorted(COMMAND_NAMES))
def test_each_subcommand_has_help(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main([name, "--help"])
    assert exc.value.code == 0
    assert f"pacerplus {name}" in capsys.readouterr().out


def test_top_level_help_lists_subcommands() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "pacerplus", "--help"], capture_output=True, text=True, check=True
    ).stdout
    for name in COMMAND_NAMES:
        assert name in out


def test_stage_with_bad_config_is_one_line_error(tmp_path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("masks: {threshold: 3}\n")
    proc = subprocess.run(
        [sys.executable, "-m", "pacerplus", "stage", "ingest", "--log", str(tmp_path),
         "--run", str(tmp_path / "run"), "--segment", "s", "--config", str(bad)],
        capture_output=True, text=True,
    )
    assert proc.returncode == 3  # bad input (pacerplus.core.errors)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "bad.yaml" in lines[0] and "masks.threshold" in lines[0]

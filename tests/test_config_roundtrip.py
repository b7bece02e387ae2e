"""One source of every default: each stage's settings dataclass (its declaration's `settings`) equals
its section of the shipped configs/default.yaml, its fields are its JSON schema's properties, and the YAML
validates; the comments of configs/default.yaml stay short; the README stays a guide."""

from __future__ import annotations

import dataclasses
import math
import re
import types
import typing
from pathlib import Path
from typing import Any

import pytest
import yaml

from pacerplus.core.config import validate
from pacerplus.core.paths import DEFAULT_CONFIG, SCHEMA_DIR
from pacerplus.core.settings import RunSettings, from_section, to_section
from pacerplus.pipeline.registry import STAGES, declaration

SECTIONS = ("run", *STAGES)
MAX_COMMENT_LINES = 2
COMMENT_WIDTH = 120  # a comment line longer than this counts as one more line per 120 characters
README_MAX_LINES = 250


def _settings_class(section: str) -> type:
    return RunSettings if section == "run" else declaration(section).settings


def _default_yaml() -> dict[str, Any]:
    return yaml.safe_load(DEFAULT_CONFIG.read_text())


def _schema(section: str) -> dict[str, Any]:
    import json

    return json.loads((SCHEMA_DIR / "config" / f"{section}.schema.json").read_text())


@pytest.mark.parametrize("section", SECTIONS)
def test_the_settings_dataclass_is_the_yaml_section(section: str) -> None:
    cls = _settings_class(section)
    assert dataclasses.is_dataclass(cls), f"{section}: settings is {cls!r}, not a dataclass"
    assert cls.__dataclass_params__.frozen, f"{section}: {cls.__name__} is not frozen"
    yaml_section = _default_yaml()[section]
    assert to_section(cls()) == yaml_section
    assert from_section(cls, yaml_section, section) == cls()


def _object_schemas(schema: dict[str, Any]) -> list[dict[str, Any]]:
    """The object schemas a property may take (itself, an anyOf / oneOf option, array items)."""
    out = []
    if "properties" in schema:
        out.append(schema)
    for key in ("anyOf", "oneOf"):
        for option in schema.get(key, []):
            out += _object_schemas(option)
    if isinstance(schema.get("items"), dict):
        out += _object_schemas(schema["items"])
    return out


def _dataclass_of(tp: Any) -> type | None:
    """The dataclass inside an annotation (X, X | None, tuple[X, ...]), if any."""
    if dataclasses.is_dataclass(tp):
        return tp
    if typing.get_origin(tp) in (typing.Union, types.UnionType, tuple):
        for arg in typing.get_args(tp):
            found = _dataclass_of(arg)
            if found is not None:
                return found
    return None


def _compare(cls: type, schema: dict[str, Any], where: str) -> list[str]:
    problems = []
    fields = {f.name for f in dataclasses.fields(cls)}
    props = set(schema["properties"])
    if fields != props:
        problems.append(f"{where}: fields not in the schema {sorted(fields - props)}, "
                        f"schema properties not fields {sorted(props - fields)}")
    hints = typing.get_type_hints(cls)
    for name in sorted(fields & props):
        inner = _dataclass_of(hints[name])
        options = _object_schemas(schema["properties"][name])
        if inner is not None and options:
            problems += _compare(inner, options[0], f"{where}.{name}")
        elif inner is not None:
            problems.append(f"{where}.{name}: a dataclass, but the schema gives it no properties")
    return problems


@pytest.mark.parametrize("section", SECTIONS)
def test_the_dataclass_fields_are_the_schemas_properties(section: str) -> None:
    cls = _settings_class(section)
    assert dataclasses.is_dataclass(cls), f"{section}: settings is {cls!r}, not a dataclass"
    problems = _compare(cls, _schema(section), section)
    assert not problems, "\n".join(problems)


def test_the_default_yaml_validates() -> None:
    config = _default_yaml()
    validate(config, "config.schema.json", str(DEFAULT_CONFIG))
    for section in SECTIONS:
        validate(config[section], f"config/{section}.schema.json", f"{DEFAULT_CONFIG}:{section}")


def _comment_blocks(text: str) -> list[tuple[int, list[str]]]:
    """(first line number, lines) of each comment block after the file's header: consecutive
    comment-only lines, or a key's trailing comment with the comment-only lines after it."""
    lines = text.splitlines()
    first_key = next(i for i, ln in enumerate(lines) if re.match(r"^[A-Za-z_]\w*:", ln))
    blocks: list[tuple[int, list[str]]] = []
    current: list[str] | None = None
    for i, line in enumerate(lines[first_key:], start=first_key + 1):
        stripped = line.strip()
        code = _code_part(line)
        if stripped.startswith("#"):
            if current is None:
                current = []
                blocks.append((i, current))
            current.append(stripped)
        elif code != line.rstrip():  # a key (or list item) with a trailing comment starts a block
            current = [line[len(code):].strip()]
            blocks.append((i, current))
        else:
            current = None
    return blocks


def _code_part(line: str) -> str:
    """`line` without its trailing comment (a # outside quotes)."""
    quote = None
    for i, ch in enumerate(line):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "'\"":
            quote = ch
        elif ch == "#" and (i == 0 or line[i - 1].isspace()):
            return line[:i].rstrip()
    return line.rstrip()


def test_no_config_comment_runs_over_two_lines() -> None:
    """Comments say what a knob does in at most two lines (of 120 characters); the history of how a
    default was chosen belongs in git and docs/stages/<stage>.md."""
    too_long = []
    for lineno, block in _comment_blocks(DEFAULT_CONFIG.read_text()):
        size = sum(max(1, math.ceil(len(line) / COMMENT_WIDTH)) for line in block)
        if size > MAX_COMMENT_LINES:
            too_long.append(f"configs/default.yaml:{lineno}: {size} lines: {block[0][:60]}...")
    assert not too_long, f"{len(too_long)} comment(s) over {MAX_COMMENT_LINES} lines:\n" + "\n".join(too_long)


def test_the_readme_is_a_guide_of_at_most_250_lines() -> None:
    lines = (Path(__file__).resolve().parents[1] / "README.md").read_text().splitlines()
    assert len(lines) <= README_MAX_LINES, f"README.md: {len(lines)} lines (at most {README_MAX_LINES})"

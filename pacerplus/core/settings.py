"""Typed config sections: each stage's frozen dataclass is the one source of its defaults.

`from_section(cls, section)` builds the dataclass from a validated config section (nested
dataclasses and tuples included); `to_section(obj)` gives the plain mapping back, as the YAML
holds it. `tests/test_config_roundtrip.py` checks every declared dataclass against
`configs/default.yaml` and `data_schemas/config/<section>.schema.json`.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

from pacerplus.core.errors import ConfigError

T = TypeVar("T")


def _convert(tp: Any, value: Any, where: str) -> Any:
    """`value` (plain YAML data) as the annotated type `tp`."""
    origin = typing.get_origin(tp)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _convert(args[0], value, where) if len(args) == 1 else value
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {type(value).__name__}")
        return from_section(tp, value, where)
    if origin is tuple:
        args = typing.get_args(tp)
        item = args[0] if args else Any
        return tuple(_convert(item, v, f"{where}[{i}]") for i, v in enumerate(value))
    if origin in (dict, Mapping):
        return dict(value)
    if tp is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def from_section(cls: type[T], section: Mapping[str, Any], where: str = "") -> T:
    """The dataclass `cls` from a config mapping; missing keys take the dataclass defaults."""
    hints = typing.get_type_hints(cls)
    known = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(section) - known)
    if unknown:
        raise ConfigError(f"{where or cls.__name__}: unknown key(s) {', '.join(unknown)}")
    values = {k: _convert(hints[k], v, f"{where}.{k}" if where else k) for k, v in section.items()}
    return cls(**values)


def to_section(obj: Any) -> Any:
    """The plain mapping (lists for tuples) of a settings dataclass, as configs/default.yaml holds it."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_section(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (tuple, list)):
        return [to_section(v) for v in obj]
    if isinstance(obj, Mapping):
        return {k: to_section(v) for k, v in obj.items()}
    return obj


@dataclasses.dataclass(frozen=True)
class RunSettings:
    """The `run` section: what every stage shares."""

    seed: int = 0  # seed for every random choice in the pipeline
    threads: int = 2  # CPU threads a single job may use (onnxruntime, MuJoCo rollouts)
    pedestrians: tuple[str, ...] = ()  # restrict to these pedestrian ids (empty = all)
    contact_height: float = 0.02  # m: a foot within this of the terrain is down (simulate and evaluate)

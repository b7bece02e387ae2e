"""Load, merge and validate pipeline configuration.

`configs/default.yaml` holds every knob. A user file is deep-merged over it, then the result is
validated against `data_schemas/config.schema.json`, which `$ref`s one schema per section under
`data_schemas/config/`. Errors name the file and the key path.
"""

from __future__ import annotations

import copy
import hashlib
import json
from pathlib import Path
from typing import Any

import jsonschema
import yaml
from referencing import Registry, Resource

from pacerplus.core.errors import ConfigError
from pacerplus.core.paths import DEFAULT_CONFIG, SCHEMA_DIR

CONFIG_SCHEMA = SCHEMA_DIR / "config.schema.json"


def schema_registry() -> Registry:
    """All JSON schemas under data_schemas/, addressable by their path relative to it."""
    resources = []
    for path in sorted(SCHEMA_DIR.rglob("*.schema.json")):
        contents = json.loads(path.read_text())
        rel = path.relative_to(SCHEMA_DIR).as_posix()
        resources.append((rel, Resource.from_contents(contents)))
        if "$id" in contents:
            resources.append((contents["$id"], Resource.from_contents(contents)))
    return Registry().with_resources(resources)


def load_schema(name: str) -> dict[str, Any]:
    """A schema by its path relative to data_schemas/, e.g. 'artefacts/segment.schema.json'."""
    path = SCHEMA_DIR / name
    if not path.exists():
        raise ConfigError(f"{path}: schema not found")
    return json.loads(path.read_text())


def validate(instance: Any, schema_name: str, source: str) -> None:
    """Validate `instance` against a schema; raise ConfigError naming `source` and the key."""
    schema = load_schema(schema_name)
    validator_cls = jsonschema.validators.validator_for(schema)
    validator = validator_cls(schema, registry=schema_registry())
    _raise_first_error(validator, instance, source)


MAX_CONFIG_BYTES = 1 << 20  # a config file is a few kB; anything near this is not one


class _NoAliasLoader(yaml.SafeLoader):
    """yaml.SafeLoader that refuses anchors and aliases (`&a`, `*a`): a config needs none, and a
    few hundred bytes of nested aliases expand to gigabytes (the "billion laughs")."""

    def compose_node(self, parent: Any, index: Any) -> Any:  # noqa: ANN401 - PyYAML's signature
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise ConfigError(f"line {event.start_mark.line + 1}: YAML aliases (*{event.anchor}) are not allowed in config files")
        return super().compose_node(parent, index)


def load_yaml_file(path: str | Path, what: str = "config file") -> Any:
    """A user's YAML file (config, mask edits, motion spec): safe tags only, no aliases, at most
    MAX_CONFIG_BYTES; every problem a ConfigError naming the file."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: {what} not found")
    if path.stat().st_size > MAX_CONFIG_BYTES:
        raise ConfigError(f"{path}: {path.stat().st_size} bytes, more than a {what}'s limit of {MAX_CONFIG_BYTES}")
    try:
        return yaml.load(path.read_text(), Loader=_NoAliasLoader)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc


def _read_yaml(path: Path) -> dict[str, Any]:
    data = load_yaml_file(path) or {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    return data


def deep_merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """A copy of `base` with `over` merged in (mappings merge, everything else replaces)."""
    out = copy.deepcopy(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def load_config(path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """Default config, merged with the user's file and overrides, validated."""
    config = _read_yaml(DEFAULT_CONFIG)
    validate(config, "config.schema.json", str(DEFAULT_CONFIG))
    if path is not None:
        user = _read_yaml(Path(path))
        validate_partial(user, str(path))
        config = deep_merge(config, user)
    if overrides:
        config = deep_merge(config, overrides)
    validate(config, "config.schema.json", str(path or DEFAULT_CONFIG))
    return config


def validate_partial(user: dict[str, Any], source: str) -> None:
    """Check a user file's keys and types before merging (every key must exist in the schema)."""
    schema = load_schema("config.schema.json")
    partial = _without_required(schema)
    validator_cls = jsonschema.validators.validator_for(partial)
    registry = schema_registry()
    # Resolve section refs with `required` dropped so a user file may set just a few keys.
    resolved = {
        "type": "object",
        "additionalProperties": False,
        "properties": {
            name: _without_required(registry.resolver().lookup(sub["$ref"]).contents)
            if "$ref" in sub
            else _without_required(sub)
            for name, sub in schema["properties"].items()
        },
    }
    validator = validator_cls(resolved, registry=registry)
    _raise_first_error(validator, user, source)


def _raise_first_error(validator: Any, instance: Any, source: str) -> None:
    errors = sorted(validator.iter_errors(instance), key=lambda e: list(e.absolute_path))
    if not errors:
        return
    err = errors[0]
    key = ".".join(str(p) for p in err.absolute_path) or "<top level>"
    if err.validator == "additionalProperties":
        extra = sorted(set(err.instance) - set(err.schema.get("properties", {})))
        key = ".".join([*map(str, err.absolute_path), extra[0]]) if extra else key
        raise ConfigError(f"{source}: unknown key '{key}'")
    why = err.schema.get("description") if err.validator in ("maximum", "minimum", "maxItems", "maxLength") else None
    raise ConfigError(f"{source}: key '{key}': {err.message}" + (f" ({why})" if why else ""))


def _without_required(schema: Any) -> Any:
    if isinstance(schema, dict):
        return {k: _without_required(v) for k, v in schema.items() if k != "required"}
    if isinstance(schema, list):
        return [_without_required(v) for v in schema]
    return schema


def config_hash(config: dict[str, Any]) -> str:
    """A stable short hash of a config (sorted-key JSON, sha256, 16 hex digits)."""
    blob = json.dumps(config, sort_keys=True, separators=(",", ":"), default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:16]

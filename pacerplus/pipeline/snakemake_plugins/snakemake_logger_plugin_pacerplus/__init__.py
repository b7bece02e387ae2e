"""Snakemake logger plug-in of pacerplus: one JSON line per log event, for `pacerplus run`.

`snakemake --logger pacerplus --logger-pacerplus-path FILE` appends to FILE one JSON object per
record Snakemake logs: ``{"event": "job_info" | "job_finished" | "job_error" | "progress" |
"run_info" | "error" | ... | "info", "time": <epoch s>, "msg": ..., <the event's own fields>}`` (the fields of
snakemake_interface_logger_plugins.common.LogEvent records: jobid, rule_name, wildcards, log,
done / total, stats ...). Snakemake finds it as any logger plug-in: a top-level package named
``snakemake_logger_plugin_<name>`` on sys.path (pyproject.toml installs it; for an editable install
pacerplus.pipeline.snakemake_driver puts its folder on PYTHONPATH). It writes to a file, so
Snakemake keeps its own text output (RUN/logs/snakemake.log). Imports nothing from pacerplus.
"""

import json
from dataclasses import dataclass, field
from logging import LogRecord
from typing import Any, Optional

from snakemake_interface_logger_plugins.base import LogHandlerBase
from snakemake_interface_logger_plugins.settings import LogHandlerSettingsBase

# Fields a record may carry (`extra=` of Snakemake's logger calls), copied when present.
FIELDS = ("jobid", "job_id", "jobs", "rule_name", "rule_msg", "wildcards", "log", "output", "threads",
          "is_checkpoint", "done", "total", "stats", "exception", "aux")


@dataclass
class LogHandlerSettings(LogHandlerSettingsBase):
    path: Optional[str] = field(  # a real type, not a string: Snakemake builds its CLI option from it
       default=None, metadata={"help": "file the JSON lines are appended to", "required": True})


def _plain(value: Any) -> Any:
    """`value` as JSON data (Snakemake's file lists, wildcards and counters included)."""
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, dict) or hasattr(value, "items"):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, set)):
        return [_plain(v) for v in value]
    return str(value)


def record_event(record: LogRecord) -> dict[str, Any]:
    """The JSON object of one log record."""
    event = getattr(record, "event", None)
    out: dict[str, Any] = {"event": str(event) if event is not None else "info", "level": record.levelname,
                           "time": record.created}
    if record.msg is not None:
        out["msg"] = record.getMessage()
    for name in FIELDS:
        if hasattr(record, name):
            out[name] = _plain(getattr(record, name))
    return out


class LogHandler(LogHandlerBase):
    def __post_init__(self) -> None:
        path = getattr(self.settings, "path", None)
        if not path:
            raise ValueError("--logger-pacerplus-path FILE is required")
        self.baseFilename = path  # what Snakemake lists as this handler's log file
        self._file = open(path, "a", encoding="utf-8", buffering=1)

    def emit(self, record: LogRecord) -> None:
        try:
            self._file.write(json.dumps(record_event(record), default=str) + "\n")
            self._file.flush()
        except Exception:  # noqa: BLE001 - logging must not end the workflow
            self.handleError(record)

    def close(self) -> None:
        try:
            self._file.close()
        finally:
            super().close()

    @property
    def writes_to_stream(self) -> bool:
        return False

    @property
    def writes_to_file(self) -> bool:
        return True

    @property
    def has_filter(self) -> bool:
        return True  # every record: the driver picks what it shows

    @property
    def has_formatter(self) -> bool:
        return True

    @property
    def needs_rulegraph(self) -> bool:
        return False

"""Which format a log path is, and the v2 log the pipeline reads for it.

- A file is a v1 TFRecord segment (a v2 log is always a folder); a folder holding ``*.tfrecord``
  files is a set of v1 segments (one per file); any other path is a v2 log (or missing, which the
  v2 reader reports). A folder with both .tfrecord files and v2 component folders is refused.
- `v2_view(path)` (for `inspect`): the path itself for v2; for v1 a temporary v2 conversion,
  removed when the block ends.
- `cached_v2_log(path, cache)` (for `run`): converts v1 input into `cache` once; a rerun with the
  same input files (path, size, modification time) converts nothing, a changed file is converted
  again, the segments of files no longer given are removed. `SOURCES_FILE` in the cache records
  what each segment was made from; it is written after each segment's files are complete, so a
  conversion cut short is redone.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from pacerplus.core.artefacts import write_bytes
from pacerplus.core.errors import InputError
from pacerplus.io.waymo.schema import REQUIRED_COMPONENTS
from pacerplus.io.waymo_v1.convert import Converted, check_distinct, convert, convert_file, segment_files, segment_of

V1_SUFFIX = ".tfrecord"
V2_CACHE = "_v2_log"  # RUN/_v2_log/: the v2 conversion `pacerplus run` makes of a v1 input
SOURCES_FILE = "pacerplus-v1-sources.json"


def v1_inputs(path: str | Path) -> list[Path] | None:
    """The v1 files a path names, in name order; None when the path is (or would be) a v2 log."""
    path = Path(path)
    if path.is_file():
        return [path]
    if not path.is_dir():
        return None
    files = sorted(p for p in path.iterdir() if p.suffix == V1_SUFFIX and p.is_file())
    if not files:
        return None
    v2 = [f for f in REQUIRED_COMPONENTS if (path / f).is_dir()]
    if v2:
        raise InputError(f"{path}: holds both Waymo v1 files ({files[0].name}, ...) and v2 component folders "
                         f"({', '.join(v2)}); give one log per folder")
    return files


def is_v1(path: str | Path) -> bool:
    return v1_inputs(path) is not None


@contextmanager
def v2_view(path: str | Path, on_segment: Callable[[Converted], None] | None = None) -> Iterator[Path]:
    """The path for a v2 log; for v1 input, a temporary v2 conversion of it (removed afterwards)."""
    files = v1_inputs(path)
    if files is None:
        yield Path(path)
        return
    with tempfile.TemporaryDirectory(prefix="pacerplus-v2-") as tmp:
        convert(files, tmp, on_segment)
        yield Path(tmp)


def _stamp(path: Path) -> dict[str, Any]:
    st = path.stat()
    return {"size": st.st_size, "mtime_ns": st.st_mtime_ns}


def read_sources(cache: Path) -> dict[str, dict[str, Any]]:
    """The cache's record: source path -> {size, mtime_ns, segment}; empty when unreadable."""
    try:
        data = json.loads((cache / SOURCES_FILE).read_text())
        return {str(k): dict(v) for k, v in data["sources"].items()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return {}


def _write_sources(cache: Path, sources: dict[str, dict[str, Any]]) -> None:
    text = json.dumps({"sources": sources}, indent=2, sort_keys=True) + "\n"
    write_bytes(cache / SOURCES_FILE, text.encode())


def _complete(cache: Path, entry: dict[str, Any]) -> bool:
    have = {p.parent.name for p in segment_files(cache, entry["segment"])}
    return set(REQUIRED_COMPONENTS) <= have and set(entry.get("components", [])) <= have


def cached_v2_log(path: str | Path, cache: str | Path,
                  on_segment: Callable[[Converted | str], None] | None = None) -> Path:
    """`cache` holding the v2 conversion of the v1 input `path` (see the module docstring).

    `on_segment` gets each new conversion, or the name of each segment found up to date.
    """
    files = v1_inputs(path)
    if files is None:
        raise InputError(f"{path}: not a Waymo v1 TFRecord file or folder of them")
    cache = Path(cache)
    cache.mkdir(parents=True, exist_ok=True)
    _remove_stale_temporaries(cache)
    old = read_sources(cache)
    keys = {f: str(f.resolve()) for f in files}
    fresh = {f for f in files if keys[f] in old and old[keys[f]].get("segment") and
             {k: old[keys[f]].get(k) for k in ("size", "mtime_ns")} == _stamp(f) and _complete(cache, old[keys[f]])}
    names = {f: old[keys[f]]["segment"] for f in fresh}
    names |= check_distinct([f for f in files if f not in fresh])
    seen: dict[str, Path] = {}
    for f in files:
        if names[f] in seen:
            raise InputError(f"{f}: segment '{names[f]}' is also in {seen[names[f]]} (one file per segment)")
        seen[names[f]] = f
    sources = {keys[f]: old[keys[f]] for f in fresh}
    for key, entry in old.items():  # segments of files no longer given (or whose file changed segment)
        if key not in sources and entry.get("segment") not in seen:
            for p in segment_files(cache, str(entry.get("segment", ""))):
                p.unlink()
    _write_sources(cache, sources)
    for f in files:
        if f in fresh:
            if on_segment is not None:
                on_segment(names[f])
            continue
        done = convert_file(f, cache)
        sources[keys[f]] = {**_stamp(f), "segment": done.segment,
                            "components": sorted(p.parent.name for p in segment_files(cache, done.segment))}
        _write_sources(cache, sources)
        if on_segment is not None:
            on_segment(done)
    return cache


def _remove_stale_temporaries(cache: Path) -> None:
    """Temporary component files a killed conversion left (`SegmentWriter` names them .NAME.PID.tmp)."""
    for tmp in cache.glob("*/.*.tmp"):
        try:
            pid = int(tmp.name.rsplit(".", 2)[-2])
        except ValueError:
            continue
        if not _alive(pid):
            tmp.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    """Whether another process with this id runs (this one writes no temporaries yet)."""
    if pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


__all__ = ["V1_SUFFIX", "V2_CACHE", "SOURCES_FILE", "cached_v2_log", "is_v1", "segment_of", "v1_inputs", "v2_view"]

"""One way to open a shipped or user ONNX model with onnxruntime (CPU, quiet, a fixed thread count)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pacerplus.core.errors import InputError


def open_session(path: str | Path, threads: int, missing: str) -> Any:
    """An onnxruntime InferenceSession on the CPU with `threads` intra-op threads (at least 1) run
    sequentially; a missing file raises InputError "`path`: `missing`", an unloadable one names why."""
    import onnxruntime as ort

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: {missing}")
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = max(1, int(threads))
    opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    opts.log_severity_level = 3
    try:
        return ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    except Exception as exc:  # noqa: BLE001 - onnxruntime raises its own Fail / InvalidProtobuf types
        raise InputError(f"{path}: not a loadable ONNX model ({type(exc).__name__}: {exc})".splitlines()[0]) from exc


def custom_metadata(session: Any) -> dict[str, str]:
    """The model's metadata_props (what an exporter stored beside the graph)."""
    return dict(session.get_modelmeta().custom_metadata_map)

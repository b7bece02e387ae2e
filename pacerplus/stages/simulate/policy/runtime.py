"""The shipped policy at run time: an ONNX file run by onnxruntime (no torch needed).

The file maps raw observations [B, OBS_DIM] float32 to actions [B, 69] (PD-target offsets, rad):
the observation normaliser is folded into the graph. Its metadata (`metadata_props`) carries the
format, the observation layout signature (refused if this code's layout differs) and what the
fit recorded (`pacerplus train export`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from pacerplus.core.errors import InputError
from pacerplus.core.onnx import custom_metadata, open_session
from pacerplus.stages.simulate.policy.observations import OBS_DIM, layout_signature

FORMAT = "pacerplus-policy-onnx"
INPUT, OUTPUT = "obs", "action"


class OnnxPolicy:
    """A callable net for `PolicyController`: float32 observations [B, OBS_DIM] -> actions [B, 69]."""

    def __init__(self, path: str | Path, threads: int = 1):
        path = Path(path)
        self.session = open_session(path, threads, "policy model not found (train and export one: "
                                    "`pacerplus train fit`, `pacerplus train export`)")
        props = custom_metadata(self.session)
        if props.get("format") != FORMAT:
            raise InputError(f"{path}: not a pacerplus policy (metadata format {props.get('format')!r}, expected {FORMAT!r})")
        layout = json.loads(props.get("layout", "null"))
        if layout != layout_signature():
            raise InputError(f"{path}: built for another observation layout ({props.get('obs_dim')} dims, this code has {OBS_DIM})")
        self.path = path
        self.meta: dict[str, Any] = {k: json.loads(v) for k, v in props.items() if k != "format"}

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.session.run([OUTPUT], {INPUT: np.ascontiguousarray(obs, np.float32)})[0]

"""The lifter's ONNX export: model.pt -> one file for onnxruntime, checked against torch.

The graph maps the normalised window [B, W, 24, 3] to `positions` [B, 24, 3] and `rotations`
[B, 24, 6]; the input standardisation is folded in. The metadata carries the format, the window,
the skeleton's joint names and the training fingerprint (`runtime.Lifter` checks them).
"""

from __future__ import annotations

import io
import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pacerplus.body.skeleton import SKELETON
from pacerplus.core.artefacts import atomic_path
from pacerplus.core.errors import InputError
from pacerplus.core.torch_files import load_fitted
from pacerplus.lifter.net import FORMAT as MODEL_FORMAT, LifterNet, build_net
from pacerplus.lifter.runtime import FORMAT, INPUT, OUTPUTS, Lifter

OPSET = 17


def load_model(path: Path) -> tuple[LifterNet, dict[str, Any]]:
    """The fitted module and its metadata."""
    net, meta, _ = _load_saved(path)
    return net, meta


def _load_saved(path: Path) -> tuple[LifterNet, dict[str, Any], dict[str, Any]]:
    """`load_model` and the whole saved dict (its `mean_pose` goes into the ONNX file)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no lifter model (run `pacerplus train lifter` first)")
    return load_fitted(path, MODEL_FORMAT, "lifter", build_net)


def onnx_bytes(net: LifterNet, meta: dict[str, Any], mean_pose: np.ndarray | None = None) -> bytes:
    """The ONNX file's bytes; `mean_pose` [24, 3] (the training targets' mean, a baseline) goes into the metadata."""
    import onnx

    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(net, torch.zeros(1, net.window, SKELETON.num_joints, 3), buf, input_names=[INPUT],
                          output_names=list(OUTPUTS), dynamic_axes={INPUT: {0: "batch"}, **{o: {0: "batch"} for o in OUTPUTS}},
                          opset_version=OPSET, dynamo=False)
    model = onnx.load_from_string(buf.getvalue())
    props = {"format": FORMAT, "window": meta["window"], "joints": list(SKELETON.names), "fingerprint": meta["fingerprint"],
             "steps": meta["steps"], "normalizer": "folded"}
    if mean_pose is not None:
        props["mean_pose"] = np.round(np.asarray(mean_pose, float), 5).tolist()
    for key, value in props.items():
        p = model.metadata_props.add()
        p.key, p.value = key, value if key == "format" else json.dumps(value)
    return model.SerializeToString()


def compare(net: LifterNet, lifter: Lifter, n: int = 64, seed: int = 0) -> float:
    """Largest |onnxruntime - torch| over both outputs for n random windows."""
    rng = np.random.default_rng(seed)
    x = rng.standard_normal((n, net.window, SKELETON.num_joints, 3)).astype(np.float32) * 0.3
    x[..., 2] = rng.uniform(0, 1, x.shape[:-1])
    with torch.no_grad():
        ref = [t.numpy() for t in net(torch.from_numpy(x))]
    got = lifter.run(x)
    return float(max(np.abs(g - r).max() for g, r in zip(got, ref)))


def export(model_path: Path, out: Path) -> dict[str, Any]:
    """Write the ONNX file; its size, parameter count and the onnxruntime-vs-torch difference."""
    net, meta, saved = _load_saved(model_path)
    mean_pose = saved.get("mean_pose")
    out = Path(out)
    with atomic_path(out) as tmp:
        tmp.write_bytes(onnx_bytes(net, meta, mean_pose))
    diff = compare(net, Lifter(out))
    return {"path": str(out), "bytes": out.stat().st_size, "parameters": int(sum(p.numel() for p in net.parameters())),
            "max_abs_diff": diff, "steps": meta["steps"]}

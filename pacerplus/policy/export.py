"""`pacerplus train export`: a fitted model (MODEL_DIR/model.pt) to one ONNX file for onnxruntime.

The graph is the whole map raw observation -> action: the normaliser (mean, std, clip 5) is
folded in, so the file alone runs the policy. The observation layout signature, the fit's
fingerprint and settings and the teacher's physics settings go into the file's metadata
(`runtime.OnnxPolicy` refuses a layout this code does not build). After writing, onnxruntime's
outputs are compared with torch's on random observations.
"""

from __future__ import annotations

import io
import json
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pacerplus.core.artefacts import atomic_path
from pacerplus.core.errors import InputError
from pacerplus.core.torch_files import load_fitted
from pacerplus.policy.fit import FORMAT as MODEL_FORMAT
from pacerplus.policy.net import PolicyMLP, build_net
from pacerplus.stages.simulate.policy.runtime import FORMAT, INPUT, OUTPUT, OnnxPolicy

OPSET = 17


def load_model(model_dir: Path) -> tuple[PolicyMLP, dict[str, Any]]:
    """The fitted torch module and its metadata."""
    path = Path(model_dir) / "model.pt"
    if not path.is_file():
        raise InputError(f"{model_dir}: no model.pt (run `pacerplus train fit --out {model_dir}` first)")
    net, meta, _ = load_fitted(path, MODEL_FORMAT, "policy", build_net)
    return net, meta


def onnx_bytes(net: PolicyMLP, meta: dict[str, Any]) -> bytes:
    import onnx

    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(net, torch.zeros(1, int(meta["obs_dim"])), buf, input_names=[INPUT], output_names=[OUTPUT],
                          dynamic_axes={INPUT: {0: "batch"}, OUTPUT: {0: "batch"}}, opset_version=OPSET, dynamo=False)
    model = onnx.load_from_string(buf.getvalue())
    props = {"format": FORMAT, "normalizer": "folded", **{k: meta[k] for k in ("obs_dim", "act_dim", "hidden", "activation",
                                                                                "layout", "fingerprint", "epochs", "teacher_section")}}
    for key, value in props.items():
        p = model.metadata_props.add()
        p.key, p.value = key, value if key == "format" else json.dumps(value, sort_keys=True)
    return model.SerializeToString()


def compare(net: PolicyMLP, policy: OnnxPolicy, n: int = 256, seed: int = 0) -> float:
    """Largest |onnxruntime - torch| over n random observations (around the normaliser's mean, 3 std wide)."""
    rng = np.random.default_rng(seed)
    mean, std = net.obs_mean.numpy(), net.obs_std.numpy()
    x = (mean + 3.0 * std * rng.standard_normal((n, len(mean)))).astype(np.float32)
    with torch.no_grad():
        ref = net(torch.from_numpy(x)).numpy()
    return float(np.abs(policy(x) - ref).max())


def export(model_dir: Path, out: Path) -> dict[str, Any]:
    """Write the ONNX file; returns its size, parameter count and the onnxruntime-vs-torch difference."""
    net, meta = load_model(model_dir)
    out = Path(out)
    with atomic_path(out) as tmp:
        tmp.write_bytes(onnx_bytes(net, meta))
    diff = compare(net, OnnxPolicy(out))
    return {"path": str(out), "bytes": out.stat().st_size, "parameters": int(sum(p.numel() for p in net.parameters())),
            "max_abs_diff": diff, "epochs": meta.get("epochs")}

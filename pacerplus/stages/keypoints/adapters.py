"""Keypoint model adapters over onnxruntime, checked against the model file at load time.

Kinds (config `keypoints.model.kind`), with the tensors each expects:

* ``blazepose`` (MediaPipe BlazePose GHUM landmark model, lite/full/heavy): one input
  [N, H, W, 3] float RGB in [0, 1] (256 x 256); outputs [N, 5 L] landmarks
  (x, y, z, visibility logit, presence logit per landmark, crop pixels), [N, 1] pose flag and
  [N, 3 L] world landmarks (m, hip-centred), with L = 39 (the first 33 are body landmarks).
* ``heatmap`` (top-down COCO-17 models, ViTPose / HRNet style): one input [N, 3, H, W]
  (e.g. 256 x 192) normalised by `mean`/`std`; one output [N, 17, h, w] heatmaps.
* ``simcc`` (RTMPose style): one input [N, 3, H, W]; two outputs [N, 17, W * k] and
  [N, 17, H * k] (1-D classification along x and y, k = split ratio, usually 2).

Each adapter maps a batch of crops [N, H, W, 3] uint8 to landmark pixels in the crop, a
confidence in [0, 1] per landmark and, where the model has them, 3D landmarks.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pacerplus.core.artefacts import file_sha256
from pacerplus.core.errors import InputError
from pacerplus.core.onnx import open_session
from pacerplus.core.settings import from_section
from pacerplus.stages.keypoints.landmarks import LANDMARK_SETS
from pacerplus.stages.keypoints.settings import ModelSettings


@dataclass(frozen=True)
class ModelOutput:
    """Per crop: landmark pixels in the crop, confidences, optional 3D landmarks."""

    uv: np.ndarray  # [N, L, 2] crop pixels
    conf: np.ndarray  # [N, L] in [0, 1]
    xyz: np.ndarray | None = None  # [N, L, 3] metres, model frame (BlazePose: hip-centred)


def _dim(d: Any) -> int | None:
    return d if isinstance(d, int) and d > 0 else None


def _shape_str(shape: list[Any]) -> str:
    return "[" + ",".join(str(d) for d in shape) + "]"


class KeypointModel:
    """Base adapter: owns the session, checks the input tensor, batches crops."""

    kind = ""
    layout = "nchw"  # the input layout this kind expects

    def __init__(self, cfg: ModelSettings, threads: int = 1) -> None:
        self.cfg = cfg
        self.path = cfg.resolved_path()
        if cfg.landmarks not in LANDMARK_SETS:
            raise InputError(f"keypoints.model.landmarks: unknown landmark set '{cfg.landmarks}' (one of {sorted(LANDMARK_SETS)})")
        self.landmark_names = LANDMARK_SETS[cfg.landmarks]
        if not self.path.exists():
            raise InputError(f"{self.path}: keypoint model file not found (keypoints.model.path)")
        if cfg.sha256:
            got = file_sha256(self.path)
            if got != cfg.sha256.lower():
                raise InputError(
                    f"{self.path}: sha256 {got} does not match keypoints.model.sha256 {cfg.sha256}"
                )
        self.session = open_session(self.path, threads, "keypoint model file not found (keypoints.model.path)")
        self.input_name = self._check_input()
        self.fixed_batch = _dim(self.session.get_inputs()[0].shape[0])
        self._check_outputs()

    @property
    def input_size(self) -> tuple[int, int]:
        return self.cfg.input_size

    @property
    def has_3d(self) -> bool:
        """Whether `infer` returns 3D landmarks."""
        return False

    def _fail(self, what: str) -> InputError:
        ins = ", ".join(f"{i.name} {_shape_str(i.shape)}" for i in self.session.get_inputs())
        outs = ", ".join(f"{o.name} {_shape_str(o.shape)}" for o in self.session.get_outputs())
        return InputError(
            f"{self.path}: not a '{self.kind}' keypoint model: {what} (inputs: {ins}; outputs: {outs})"
        )

    def _check_input(self) -> str:
        inputs = self.session.get_inputs()
        if len(inputs) != 1:
            raise self._fail(f"expected one image input, found {len(inputs)}")
        shape = list(inputs[0].shape)
        if len(shape) != 4:
            raise self._fail(f"expected a rank-4 image input, got {_shape_str(shape)}")
        w, h = self.input_size
        want = [None, h, w, 3] if self.layout == "nhwc" else [None, 3, h, w]
        for got_d, want_d in zip(shape[1:], want[1:]):
            if _dim(got_d) is not None and got_d != want_d:
                raise self._fail(
                    f"input must be {self.layout.upper()} [N,{','.join(map(str, want[1:]))}] "
                    f"(keypoints.model.input_size {w}x{h}), got {_shape_str(shape)}"
                )
        if "float" not in inputs[0].type:
            raise self._fail(f"input must be float, got {inputs[0].type}")
        return inputs[0].name

    def _check_outputs(self) -> None:  # pragma: no cover - each kind overrides
        raise NotImplementedError

    def _outputs_by_rank(self, rank: int) -> list[Any]:
        return [o for o in self.session.get_outputs() if len(o.shape) == rank]

    def preprocess(self, crops: np.ndarray) -> np.ndarray:
        x = crops.astype(np.float32)
        x = (x - np.asarray(self.cfg.mean, np.float32)) / np.asarray(self.cfg.std, np.float32)
        return np.ascontiguousarray(x.transpose(0, 3, 1, 2))

    def infer(self, crops: np.ndarray, batch_size: int = 8) -> ModelOutput:
        """Run crops [N, H, W, 3] uint8 RGB (the model's input size) through the model."""
        w, h = self.input_size
        if crops.ndim != 4 or crops.shape[1:] != (h, w, 3):
            raise ValueError(f"crops must be [N,{h},{w},3], got {crops.shape}")
        step = self.fixed_batch or max(1, batch_size)
        parts = []
        for i in range(0, len(crops), step):
            chunk = crops[i : i + step]
            n = len(chunk)
            if self.fixed_batch and n < self.fixed_batch:  # pad a fixed-batch model's last chunk
                chunk = np.concatenate([chunk, np.zeros((self.fixed_batch - n, *chunk.shape[1:]), chunk.dtype)])
            outs = self.session.run(None, {self.input_name: self.preprocess(chunk)})
            names = [o.name for o in self.session.get_outputs()]
            parts.append(self.decode({k: v[:n] for k, v in zip(names, outs)}))
        if not parts:
            L = len(self.landmark_names)
            return ModelOutput(np.zeros((0, L, 2)), np.zeros((0, L)), None)
        xyz = [p.xyz for p in parts]
        return ModelOutput(
            uv=np.concatenate([p.uv for p in parts]),
            conf=np.concatenate([p.conf for p in parts]),
            xyz=np.concatenate(xyz) if all(x is not None for x in xyz) else None,
        )

    def decode(self, outputs: dict[str, np.ndarray]) -> ModelOutput:  # pragma: no cover
        raise NotImplementedError


def sigmoid(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * np.asarray(x, np.float64)))


class BlazePoseModel(KeypointModel):
    """MediaPipe BlazePose landmark model. Confidence = sigmoid(visibility) * sigmoid(presence)
    * pose flag, so a landmark counts as sure only when the model sees it, finds it inside the
    crop, and finds a person in the crop at all."""

    kind = "blazepose"
    layout = "nhwc"

    def _check_outputs(self) -> None:
        n_body = len(self.landmark_names)
        outs = self._outputs_by_rank(2)
        self.landmarks_out = self.world_out = self.flag_out = None
        for o in outs:
            d = _dim(o.shape[1])
            if d is None:
                continue
            if d % 5 == 0 and d // 5 >= n_body and self.landmarks_out is None:
                self.landmarks_out = o.name
            elif d % 3 == 0 and d // 3 >= n_body and self.world_out is None:
                self.world_out = o.name
            elif d == 1 and self.flag_out is None:
                self.flag_out = o.name
        if self.landmarks_out is None:
            raise self._fail(f"expected an output [N,{5 * n_body}+] of (x, y, z, visibility, presence) per landmark")

    @property
    def has_3d(self) -> bool:
        return self.world_out is not None

    def preprocess(self, crops: np.ndarray) -> np.ndarray:
        return np.ascontiguousarray(crops.astype(np.float32) / 255.0)

    def decode(self, outputs: dict[str, np.ndarray]) -> ModelOutput:
        L = len(self.landmark_names)
        raw = outputs[self.landmarks_out].reshape(len(outputs[self.landmarks_out]), -1, 5)[:, :L]
        conf = sigmoid(raw[..., 3]) * sigmoid(raw[..., 4])
        if self.flag_out is not None:
            conf = conf * np.clip(outputs[self.flag_out].reshape(-1, 1), 0.0, 1.0)
        xyz = None
        if self.world_out is not None:
            xyz = outputs[self.world_out].reshape(len(raw), -1, 3)[:, :L].astype(np.float64)
        return ModelOutput(uv=raw[..., :2].astype(np.float64), conf=conf, xyz=xyz)


class HeatmapModel(KeypointModel):
    """Top-down heatmap model (ViTPose, HRNet): argmax with a quarter-pixel shift towards the
    higher neighbour; confidence = the peak value clipped to [0, 1]."""

    kind = "heatmap"

    def _check_outputs(self) -> None:
        K = len(self.landmark_names)
        outs = [o for o in self._outputs_by_rank(4) if _dim(o.shape[1]) in (K, None)]
        if not outs:
            raise self._fail(f"expected a heatmap output [N,{K},h,w]")
        self.heatmap_out = outs[0].name

    def decode(self, outputs: dict[str, np.ndarray]) -> ModelOutput:
        hm = outputs[self.heatmap_out].astype(np.float64)
        N, K, h, w = hm.shape
        if K != len(self.landmark_names):
            raise InputError(f"{self.path}: heatmap output has {K} channels, expected {len(self.landmark_names)}")
        flat = hm.reshape(N, K, -1)
        idx = flat.argmax(-1)
        peak = flat.max(-1)
        y, x = np.divmod(idx, w)
        n_i, k_i = np.meshgrid(np.arange(N), np.arange(K), indexing="ij")
        xr, xl = np.minimum(x + 1, w - 1), np.maximum(x - 1, 0)
        yd, yu = np.minimum(y + 1, h - 1), np.maximum(y - 1, 0)
        dx = np.sign(hm[n_i, k_i, y, xr] - hm[n_i, k_i, y, xl]) * 0.25
        dy = np.sign(hm[n_i, k_i, yd, x] - hm[n_i, k_i, yu, x]) * 0.25
        W, H = self.input_size
        # Heatmap cell centres -> crop pixels (cell i covers [i, i+1) * stride).
        u = (x + dx + 0.5) * (W / w)
        v = (y + dy + 0.5) * (H / h)
        return ModelOutput(uv=np.stack([u, v], -1), conf=np.clip(peak, 0.0, 1.0))


class SimCCModel(KeypointModel):
    """SimCC model (RTMPose): argmax along each axis divided by the split ratio; confidence =
    the smaller of the two peak values, clipped to [0, 1]."""

    kind = "simcc"

    def _check_outputs(self) -> None:
        K = len(self.landmark_names)
        W, H = self.input_size
        outs = [o for o in self._outputs_by_rank(3) if _dim(o.shape[1]) in (K, None)]
        if len(outs) < 2:
            raise self._fail(f"expected two outputs [N,{K},W*k] and [N,{K},H*k]")
        x_out, y_out = outs[0], outs[1]
        wx, hy = _dim(x_out.shape[2]), _dim(y_out.shape[2])
        if wx is not None and hy is not None and wx * H != hy * W:
            raise self._fail(f"SimCC outputs {wx} and {hy} bins do not match input {W}x{H} with one split ratio")
        self.x_out, self.y_out = x_out.name, y_out.name

    def decode(self, outputs: dict[str, np.ndarray]) -> ModelOutput:
        sx = outputs[self.x_out].astype(np.float64)
        sy = outputs[self.y_out].astype(np.float64)
        W, H = self.input_size
        kx, ky = sx.shape[-1] / W, sy.shape[-1] / H
        u = (sx.argmax(-1) + 0.5) / kx
        v = (sy.argmax(-1) + 0.5) / ky
        conf = np.minimum(sx.max(-1), sy.max(-1))
        return ModelOutput(uv=np.stack([u, v], -1), conf=np.clip(conf, 0.0, 1.0))


ADAPTERS: dict[str, type[KeypointModel]] = {
    "blazepose": BlazePoseModel,
    "heatmap": HeatmapModel,
    "simcc": SimCCModel,
}


def load_model(model_cfg: dict[str, Any] | ModelSettings, threads: int = 1) -> KeypointModel:
    """The adapter for `keypoints.model`, with the file checked (checksum, tensor shapes)."""
    cfg = model_cfg if isinstance(model_cfg, ModelSettings) else from_section(ModelSettings, model_cfg, "keypoints.model")
    if cfg.kind not in ADAPTERS:
        raise InputError(f"keypoints.model.kind: unknown kind '{cfg.kind}' (one of {sorted(ADAPTERS)})")
    return ADAPTERS[cfg.kind](cfg, threads=threads)

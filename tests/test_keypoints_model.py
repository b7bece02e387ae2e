"""Keypoint adapters, crops, joint mapping and the `pacerplus keypoints` command, on real pixels."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import skimage.data
import torch

from pacerplus.pipeline.cli import main
from pacerplus.core.config import load_config
from pacerplus.core.errors import InputError
from pacerplus.core.paths import MODELS_DIR
from pacerplus.body.skeleton import SKELETON
from pacerplus.stages.keypoints.adapters import load_model
from pacerplus.stages.keypoints.crops import crop_for_box, extract
from pacerplus.stages.keypoints.landmarks import BLAZEPOSE_33, COCO_17, EXTRAPOLATED_FACTOR, joint_mapping
from pacerplus.core.resources import job_threads
from pacerplus.core.settings import from_section
from pacerplus.stages.keypoints.predict import KeypointEstimator
from pacerplus.stages.keypoints.settings import KeypointsSettings

K = len(COCO_17)
pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")  # torch legacy ONNX export


def _estimator(config: dict) -> KeypointEstimator:
    return KeypointEstimator.from_settings(from_section(KeypointsSettings, config["keypoints"], "keypoints"),
                                           job_threads(config, "keypoints"))


def _default_model_cfg() -> dict:
    return load_config()["keypoints"]["model"]


@pytest.fixture(scope="module")
def blazepose() -> KeypointEstimator:
    return _estimator(load_config())


class PeakHeatmap(torch.nn.Module):
    """A stand-in COCO-17 heatmap net: every channel = the image's red channel pooled by 4."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.nn.functional.avg_pool2d(x[:, :1], 4).repeat(1, K, 1, 1)


class PeakSimCC(torch.nn.Module):
    """A stand-in SimCC net: x/y distributions = the red channel's max over rows/columns, 2x bins."""

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        red = x[:, 0]
        sx = red.amax(dim=1).repeat_interleave(2, dim=-1).unsqueeze(1).repeat(1, K, 1)
        sy = red.amax(dim=2).repeat_interleave(2, dim=-1).unsqueeze(1).repeat(1, K, 1)
        return sx, sy


def _export(module: torch.nn.Module, path: Path, shape: tuple[int, ...], outputs: list[str]) -> Path:
    torch.onnx.export(
        module, torch.zeros(shape), str(path), input_names=["input"], output_names=outputs,
        dynamic_axes={"input": {0: "n"}, **{o: {0: "n"} for o in outputs}}, dynamo=False,
    )
    return path


def _dot_image(u: int, v: int) -> np.ndarray:
    """A dark 480 x 640 image with one bright red dot at (u, v); the red channel carries the peak."""
    img = np.zeros((480, 640, 3), np.uint8)
    cv2.circle(img, (u, v), 3, (255, 0, 0), -1)
    return img


def _coco_cfg(path: Path, kind: str) -> dict:
    # mean 0 / std 1: the stand-in nets read the raw 0..255 red channel.
    return {"kind": kind, "path": str(path), "sha256": "", "input_size": [192, 256], "landmarks": "coco17",
            "mean": [0, 0, 0], "std": [1, 1, 1]}


def test_blazepose_puts_face_and_shoulders_on_the_astronaut(blazepose: KeypointEstimator) -> None:
    img = skimage.data.astronaut()  # 512 x 512, a woman's head and shoulders; face at ~(230, 110)
    kp = blazepose.predict(img, np.array([[0, 0, 512, 512]]), margin=0.0)
    lm = {n: (kp.landmarks_uv[0, i], kp.landmarks_conf[0, i]) for i, n in enumerate(BLAZEPOSE_33)}
    for name in ("nose", "left_eye", "right_eye", "mouth_left", "mouth_right"):
        (u, v), c = lm[name]
        assert 170 < u < 290 and 60 < v < 170, (name, u, v)
        assert c > 0.8, (name, c)
    (lu, lv), lc = lm["left_shoulder"]
    (ru, rv), rc = lm["right_shoulder"]
    assert lu > lm["nose"][0][0] > ru  # the person's left is on the image's right (facing the camera)
    assert 150 < lv < 250 and 150 < rv < 250 and lc > 0.8 and rc > 0.8
    j = {n: kp.uv[0, i] for i, n in enumerate(SKELETON.names)}
    assert j["Neck"][1] < j["Chest"][1] < j["Spine"][1] < j["Pelvis"][1]  # derived spine is ordered
    assert kp.landmarks3d is not None and kp.landmarks3d.shape == (1, 33, 3)
    assert kp.joints3d is not None and np.abs(kp.joints3d).max() < 2.0  # metres, hip-centred


def test_blazepose_confidence_drops_on_an_empty_image(blazepose: KeypointEstimator) -> None:
    img = np.full((300, 300, 3), 128, np.uint8)
    kp = blazepose.predict(img, np.array([[0, 0, 300, 300]]), margin=0.0)
    astro = blazepose.predict(skimage.data.astronaut(), np.array([[0, 0, 512, 512]]), margin=0.0)
    assert kp.conf.mean() < 0.5 * astro.conf.mean()


def test_heatmap_adapter_decodes_a_peak_in_image_pixels(tmp_path: Path) -> None:
    path = _export(PeakHeatmap(), tmp_path / "hm.onnx", (1, 3, 256, 192), ["heatmaps"])
    est = KeypointEstimator(load_model(_coco_cfg(path, "heatmap")), batch_size=2)
    dots = [(300, 200), (330, 260), (280, 150)]
    images = [_dot_image(u, v) for u, v in dots]
    box = np.array([220, 100, 400, 340])
    crops, pixels = zip(*(est.crop(im, box, 0.1) for im in images))
    kp = est.run_crops(list(crops), np.stack(pixels))  # 3 crops in batches of 2
    for i, (u, v) in enumerate(dots):
        err = np.linalg.norm(kp.landmarks_uv[i] - [u, v], axis=-1)
        assert err.max() < 4.0, err  # heatmap stride 4 in the crop, < 1 heatmap cell
        assert np.linalg.norm(kp.uv[i, SKELETON.index("L_Elbow")] - [u, v]) < 4.0
    ext = SKELETON.index("L_Hand")
    assert np.allclose(kp.conf[:, ext], EXTRAPOLATED_FACTOR * kp.landmarks_conf[:, [7, 9]].min(-1))


def test_simcc_adapter_decodes_a_peak_in_image_pixels(tmp_path: Path) -> None:
    path = _export(PeakSimCC(), tmp_path / "simcc.onnx", (1, 3, 256, 192), ["simcc_x", "simcc_y"])
    est = KeypointEstimator(load_model(_coco_cfg(path, "simcc")))
    kp = est.predict(_dot_image(350, 220), np.array([[250, 90, 450, 400]]), margin=0.2)
    err = np.linalg.norm(kp.landmarks_uv[0] - [350, 220], axis=-1)
    assert err.max() < 2.5, err


def test_model_with_wrong_input_is_rejected_with_a_clear_message(tmp_path: Path) -> None:
    path = _export(PeakHeatmap(), tmp_path / "nchw.onnx", (1, 3, 256, 192), ["heatmaps"])
    cfg = {**_default_model_cfg(), "path": str(path), "sha256": ""}  # a heatmap net posing as BlazePose
    with pytest.raises(InputError, match=r"not a 'blazepose' keypoint model: input must be NHWC \[N,256,256,3\]"):
        load_model(cfg)
    with pytest.raises(InputError, match="expected a heatmap output"):
        load_model({**_coco_cfg(tmp_path / "simcc.onnx", "heatmap"),
                    "path": str(_export(PeakSimCC(), tmp_path / "simcc.onnx", (1, 3, 256, 192), ["x", "y"]))})
    with pytest.raises(InputError, match="does not match keypoints.model.sha256"):
        load_model({**_default_model_cfg(), "sha256": "0" * 64})
    with pytest.raises(InputError, match="model file not found"):
        load_model({**_default_model_cfg(), "path": str(tmp_path / "missing.onnx")})
    (tmp_path / "junk.onnx").write_bytes(b"not a model")
    with pytest.raises(InputError, match="not a loadable ONNX model"):
        load_model({**_default_model_cfg(), "path": str(tmp_path / "junk.onnx"), "sha256": ""})


def test_crop_keeps_the_aspect_and_maps_back_exactly() -> None:
    img = np.random.default_rng(0).integers(0, 255, (400, 600, 3), dtype=np.uint8)
    c = crop_for_box(np.array([100, 50, 180, 350]), (192, 256), margin=0.25)
    x0, y0, x1, y1 = c.window()
    assert np.isclose((x1 - x0) / (y1 - y0), 192 / 256)
    assert np.isclose(y1 - y0, 300 * 1.5)  # the box height plus 25 % on each side
    px = extract(img, c)
    # A crop pixel centre maps back onto the image pixel it was sampled from.
    uv_img = c.to_image(np.array([[96.0, 128.0]]))[0]
    assert np.allclose(uv_img, [140, 200])
    assert np.array_equal(px[128, 96], img[200, 140])


def test_joint_mapping_rows_and_confidence_rule() -> None:
    for names in (BLAZEPOSE_33, COCO_17):
        m = joint_mapping(names)
        assert np.allclose(m.weights.sum(1), 1.0)
    m = joint_mapping(BLAZEPOSE_33)
    conf = np.linspace(0.1, 0.9, 33)
    jc = m.confidences(conf)
    i = {n: k for k, n in enumerate(BLAZEPOSE_33)}
    assert jc[SKELETON.index("L_Shoulder")] == conf[i["left_shoulder"]]
    assert jc[SKELETON.index("Spine")] == min(conf[i[n]] for n in ("left_shoulder", "right_shoulder"))
    assert jc[SKELETON.index("Pelvis")] == min(conf[i[n]] for n in ("left_hip", "right_hip"))
    assert jc[SKELETON.index("L_Hip")] == conf[i["left_hip"]]
    assert jc[SKELETON.index("L_Hand")] == min(conf[i[n]] for n in ("left_index", "left_pinky"))
    lm = np.random.default_rng(1).normal(size=(5, 33, 2))
    pos = m.positions(lm)
    hips = 0.5 * (lm[:, i["left_hip"]] + lm[:, i["right_hip"]])
    shoulders = 0.5 * (lm[:, i["left_shoulder"]] + lm[:, i["right_shoulder"]])
    assert np.allclose(pos[:, SKELETON.index("Pelvis")], hips + 0.15 * (shoulders - hips))


def test_keypoints_command_writes_json_and_overlay(tmp_path: Path) -> None:
    image = tmp_path / "astronaut.png"
    cv2.imwrite(str(image), cv2.cvtColor(skimage.data.astronaut(), cv2.COLOR_RGB2BGR))
    out = tmp_path / "out"
    assert main(["keypoints", str(image), "--box", "60,20,330,512", "--out", str(out)]) == 0
    doc = json.loads((out / "keypoints.json").read_text())
    assert [j["name"] for j in doc["joints"]] == list(SKELETON.names)
    head = doc["joints"][SKELETON.index("Head")]
    assert 170 < head["u"] < 290 and 60 < head["v"] < 170 and head["confidence"] > 0.8
    overlay = cv2.imread(str(out / "overlay.png"))
    assert overlay.shape == (512, 512, 3)
    assert main(["keypoints", str(image), "--box", "5,5,1", "--out", str(out)]) == 2
    assert main(["keypoints", str(tmp_path / "none.png"), "--out", str(out)]) == 3  # a missing image is bad input


def test_shipped_lite_model_loads_with_its_notice_checksum() -> None:
    notice = (MODELS_DIR / "NOTICE").read_text()
    block = notice.split("blazepose_lite.onnx\n", 1)[1]
    sha = block.split("onnx sha256:", 1)[1].split()[0]
    cfg = {**_default_model_cfg(), "path": "models/blazepose_lite.onnx", "sha256": sha}
    est = KeypointEstimator(load_model(cfg))
    kp = est.predict(skimage.data.astronaut(), np.array([[0, 0, 512, 512]]), margin=0.0)
    u, v = kp.landmarks_uv[0, BLAZEPOSE_33.index("nose")]
    assert 170 < u < 290 and 60 < v < 170

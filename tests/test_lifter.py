"""The lifter (pacerplus/lifter): input normalisation, synthetic windows, frames shared with pose3d,
training (smoke config), resume, ONNX export, config errors."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from pacerplus.body.skeleton import SKELETON, fk_numpy
from pacerplus.core.errors import ConfigError, InputError
from pacerplus.core.paths import TRAIN_CONFIG_DIR
from pacerplus.core.rotations import from_euler, to_matrix
from pacerplus.lifter.config import load_lifter_config
from pacerplus.lifter.data import build_bank, sample_windows
from pacerplus.lifter.geometry import model_from_optical, normalise, ray_rotation_optical
from pacerplus.pipeline.cli import main

SMOKE = TRAIN_CONFIG_DIR / "lifter-smoke.yaml"


@pytest.fixture(scope="module")
def cfg():
    return load_lifter_config(SMOKE)


@pytest.fixture(scope="module")
def bank(cfg):
    return build_bank(cfg.corpus(), 0, 2)


def test_ray_rotation_takes_the_optical_axis_onto_the_ray():
    rays = np.array([[0.3, -0.2, 1.0], [0.0, 0.0, 1.0], [-1.5, 0.7, 1.0]])
    R = ray_rotation_optical(rays)
    unit = rays / np.linalg.norm(rays, axis=-1, keepdims=True)
    assert np.allclose(R @ np.array([0.0, 0.0, 1.0]), unit)
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-12) and np.allclose(np.linalg.det(R), 1.0)
    # smallest rotation: its axis is perpendicular to the optical axis (no twist about it)
    axis = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], -1)
    assert np.allclose(axis[:, 2], 0.0, atol=1e-12)


def test_normalisation_does_not_depend_on_the_intrinsics_or_image_size():
    rng = np.random.default_rng(0)
    rays = np.concatenate([rng.uniform(-0.4, 0.4, (5, 24, 2)), np.ones((5, 24, 1))], -1)
    conf = rng.uniform(0.1, 1.0, (5, 24))
    box_rays = np.array([[-0.05, -0.2, 0.05, 0.2]] * 5) + rng.uniform(-0.3, 0.3, (5, 1))
    feats = []
    for f_u, f_v, c_u, c_v in [(1000.0, 1000.0, 960.0, 640.0), (2000.0, 2000.0, 1920.0, 1280.0), (500.0, 520.0, 300.0, 250.0)]:
        uv = np.stack([f_u * rays[..., 0] + c_u, f_v * rays[..., 1] + c_v], -1)
        box = np.stack([f_u * box_rays[:, 0] + c_u, f_v * box_rays[:, 1] + c_v, f_u * box_rays[:, 2] + c_u,
                        f_v * box_rays[:, 3] + c_v], -1)
        feats.append(normalise(uv, conf, box, np.array([f_u, f_v, c_u, c_v])))
    assert np.abs(feats[0][..., :2]).max() > 0.1
    assert np.allclose(feats[0], feats[1], atol=1e-9)
    # another pixel aspect: the box height is measured in f_v units, so x and y stay the same rays
    assert np.allclose(feats[0], feats[2], atol=1e-9)


def test_normalisation_is_centred_on_the_box_and_scaled_by_its_height():
    intr = np.array([1000.0, 1000.0, 500.0, 400.0])
    box = np.array([[600.0, 300.0, 700.0, 500.0]])  # centre (650, 400), 200 px tall
    uv = np.array([[[650.0, 400.0], [650.0, 500.0]] + [[650.0, 400.0]] * 22])
    conf = np.ones((1, 24))
    conf[0, 5] = 0.0
    x = normalise(uv, conf, box, intr)
    assert np.allclose(x[0, 0], [0.0, 0.0, 1.0], atol=1e-9)  # the box centre's ray is the model axis
    assert x[0, 1, 1] == pytest.approx(0.5, abs=0.02) and abs(x[0, 1, 0]) < 1e-9  # half a box height below
    assert np.all(x[0, 5] == 0.0)  # confidence 0: (0, 0, 0)
    assert np.all(normalise(np.full((1, 24, 2), np.nan), conf, box, intr) == 0.0)
    assert np.all(normalise(uv, conf, np.full((1, 4), np.nan), intr) == 0.0)


def test_windows_shapes_confidences_and_targets(cfg, bank):
    W, h = cfg.window, cfg.window // 2
    b = sample_windows(bank, cfg, np.random.default_rng(3), 128)
    assert b.x.shape == (128, W, 24, 3) and b.pos.shape == (128, 24, 3) and b.rot.shape == (128, 24, 3, 3)
    assert np.isfinite(b.x).all() and (b.x[..., 2] >= 0).all() and (b.x[..., 2] <= 1).all()
    assert np.isfinite(b.box[:, h]).all()  # the centre frame is always seen
    assert np.allclose(b.pos[:, 0], 0.0)
    assert np.allclose(b.rot @ np.swapaxes(b.rot, -1, -2), np.eye(3), atol=1e-5)
    # model frame: y is image down, so the head is above (smaller y than) the pelvis when upright
    assert (b.pos[:, SKELETON.index("Head"), 1] < -0.3).mean() > 0.9
    # occlusion: some keypoints dropped; without it only those outside the image
    clean = sample_windows(bank, cfg, np.random.default_rng(3), 128, occlusion=False)
    seen_c = clean.x[:, h, :, 2] > 0
    assert (b.x[:, h, :, 2] == 0).mean() > (~seen_c).mean()
    # rotations and positions agree: FK of the targets' rotations ~ the positions (bones scaled <= ~20 %)
    from pacerplus.core.rotations import from_matrix

    p, _ = fk_numpy(np.zeros((128, 3)), from_matrix(b.rot.astype(float)))
    assert np.linalg.norm(p - b.pos, axis=-1).mean() < 0.06


def test_window_batch_is_a_function_of_the_seed(cfg, bank):
    a = sample_windows(bank, cfg, np.random.default_rng([0, 7]), 16)
    b = sample_windows(bank, cfg, np.random.default_rng([0, 7]), 16)
    c = sample_windows(bank, cfg, np.random.default_rng([0, 8]), 16)
    assert np.array_equal(a.x, b.x) and not np.array_equal(a.x, c.x)


def _project_waymo(points_w: np.ndarray, world_from_vehicle: np.ndarray, vehicle_from_camera: np.ndarray, intr: np.ndarray):
    """Waymo pinhole (docs/CONVENTIONS.md): camera x forward, y left, z up; u = c_u - f_u y / x."""
    cam_from_world = np.linalg.inv(world_from_vehicle @ vehicle_from_camera)
    p = points_w @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]
    return np.stack([intr[2] - intr[0] * p[..., 1] / p[..., 0], intr[3] - intr[1] * p[..., 2] / p[..., 0]], -1)


class _Oracle:
    """A stand-in lifter returning given model-frame outputs, row by row."""

    window = 3

    def __init__(self, pos, rot):
        self.pos, self.rot = pos, rot

    def __call__(self, x):
        return self.pos[: len(x)], self.rot[: len(x)]


def test_lifter_targets_turn_the_model_frame_into_the_world_as_pose3d_does():
    """A pose seen by a yawed, pitched Waymo camera on a moving, turned vehicle: the true pose in
    the lifter's model frame (optical frame turned onto the box centre's ray) through
    lifter_targets gives back the world's pelvis-relative joints and pelvis orientation."""
    from pacerplus.lifter.targets import lifter_targets

    F = 3
    local = np.tile(np.array([1.0, 0.0, 0.0, 0.0]), (F, 24, 1))
    local[:, 0] = from_euler("z", np.array([[0.4], [1.2], [-2.0]]))
    local[:, SKELETON.index("L_Knee")] = from_euler("y", np.array([[0.5], [1.0], [0.2]]))
    root = np.array([[8.0, 3.0, 0.95], [8.5, 3.2, 0.95], [9.0, 3.4, 0.95]])
    joints, wq = fk_numpy(root, local)
    wfv = {}
    for f in range(F):
        m = np.eye(4)
        m[:3, :3] = to_matrix(from_euler("z", np.array([0.3 + 0.1 * f])))
        m[:3, 3] = [1.0 + f, -2.0, 0.0]
        wfv[100 + f] = m
    vfc = np.eye(4)
    vfc[:3, :3] = to_matrix(from_euler("zy", np.array([0.35, 0.05])))
    vfc[:3, 3] = [1.5, 0.0, 1.6]
    intr = np.array([1200.0, 1180.0, 900.0, 640.0])
    uv = np.stack([_project_waymo(joints[f], wfv[100 + f], vfc, intr) for f in range(F)])
    box = np.concatenate([uv.min(1) - 10.0, uv.max(1) + 10.0], -1)
    optical_from_waymo = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])
    pos_m, rot_m = np.zeros((F, 24, 3)), np.tile(np.eye(3), (F, 24, 1, 1))
    for f in range(F):
        cam_from_world = np.linalg.inv(wfv[100 + f] @ vfc)[:3, :3]
        M = model_from_optical(box[f], intr) @ optical_from_waymo @ cam_from_world
        pos_m[f] = (joints[f] - joints[f, :1]) @ M.T
        rot_m[f, 0] = M @ to_matrix(wq[f, 0])
        rot_m[f, 1:] = to_matrix(local[f, 1:])
    kp = {"frame_index": np.array([100, 101, 102]), "camera": np.array([1, 1, 1]), "uv": uv, "conf": np.ones((F, 24)), "box": box}
    cameras = {1: {"intrinsic_vector": list(intr) + [0.0] * 5, "vehicle_from_camera": vfc}}
    vec, quats = lifter_targets(kp, cameras, wfv, _Oracle(pos_m, rot_m))
    assert np.allclose(vec, joints - joints[:, :1], atol=1e-9)
    assert np.allclose(np.abs((quats[:, 0] * wq[:, 0]).sum(-1)), 1.0, atol=1e-9)
    # an unseen frame is NaN
    kp["camera"] = np.array([1, -1, 1])
    vec, _ = lifter_targets(kp, cameras, wfv, _Oracle(pos_m[[0, 2]], rot_m[[0, 2]]))
    assert np.isnan(vec[1]).all() and np.allclose(vec[2], joints[2] - joints[2, :1], atol=1e-9)


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("lifter") / "run"
    assert main(["train", "lifter", "--config", str(SMOKE), "--out", str(out)]) == 0
    return out


def test_smoke_training_learns_and_exports(smoke_run):
    import json

    summary = json.loads((smoke_run / "summary.json").read_text())
    rows = list(__import__("csv").DictReader((smoke_run / "curves.csv").open()))
    assert len(rows) == 2
    assert float(rows[-1]["train_loss"]) < 0.8 * float(rows[0]["train_loss"])
    fin = summary["final"]
    assert fin["mpjpe_mm"] < 0.85 * fin["mean_pose_mm"]
    assert summary["onnx"]["max_abs_diff"] < 1e-5
    assert (smoke_run / "lifter.onnx").stat().st_size > 1000


def test_onnx_matches_torch_on_real_windows(smoke_run, cfg, bank):
    from pacerplus.lifter.export import load_model
    from pacerplus.lifter.runtime import Lifter
    from pacerplus.lifter.train import predict

    net, _ = load_model(smoke_run / "model.pt")
    b = sample_windows(bank, cfg, np.random.default_rng(11), 64)
    p_t, r_t = predict(net, b.x)
    p_o, r_o = Lifter(smoke_run / "lifter.onnx")(b.x)
    assert np.abs(p_t - p_o).max() < 1e-5 and np.abs(r_t - r_o).max() < 1e-5


def test_a_killed_run_resumes_where_an_unbroken_one_ends(tmp_path, smoke_run, monkeypatch):
    import torch

    from pacerplus.lifter import train as train_mod

    class Stop(Exception):
        pass

    def stop_at_40(step, total):
        if step == 40:
            raise Stop

    cfg = load_lifter_config(SMOKE)
    with pytest.raises(Stop):
        train_mod.train(cfg, tmp_path / "r", on_step=stop_at_40)
    assert not (tmp_path / "r" / "model.pt").exists()
    res = train_mod.train(cfg, tmp_path / "r")
    assert res.steps_run == 20  # from the step-40 checkpoint
    a = torch.load(tmp_path / "r" / "model.pt", weights_only=False)["state_dict"]
    b = torch.load(smoke_run / "model.pt", weights_only=False)["state_dict"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert train_mod.train(cfg, tmp_path / "r").steps_run == 0  # complete: nothing to do


def test_bad_config_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"window": 4}))
    assert main(["train", "lifter", "--config", str(bad), "--out", str(tmp_path / "o")]) == ConfigError.exit_code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'window': must be odd" in err and str(bad) in err
    bad.write_text(yaml.safe_dump({"train": {"steps": 0}}))
    assert main(["train", "lifter", "--config", str(bad), "--out", str(tmp_path / "o")]) == ConfigError.exit_code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "steps" in err
    bad.write_text(yaml.safe_dump({"camera": {"distance": [40.0, 4.0]}}))
    with pytest.raises(ConfigError, match="camera.distance"):
        load_lifter_config(bad)
    bad.write_text(yaml.safe_dump({"motions": {"corpus": {"sources": {"bogus": 1.0}}}}))
    with pytest.raises(ConfigError, match="sources"):
        load_lifter_config(bad)
    assert not (tmp_path / "o").exists()


def test_another_onnx_file_is_refused_in_one_line():
    from pacerplus.core.paths import MODELS_DIR
    from pacerplus.lifter.runtime import Lifter

    with pytest.raises(InputError, match="not a pacerplus lifter"):
        Lifter(MODELS_DIR / "policy" / "policy.onnx")
    with pytest.raises(InputError, match="not found"):
        Lifter(MODELS_DIR / "nope.onnx")


def test_a_folder_of_another_config_is_refused(smoke_run, tmp_path):
    from pacerplus.lifter.train import train

    other = tmp_path / "other.yaml"
    other.write_text(yaml.safe_dump({"train": {"lr": 1.0e-3}}))
    with pytest.raises(InputError, match="another config"):
        train(_merged(SMOKE, other), smoke_run)


def _merged(*paths):
    from pacerplus.core.config import deep_merge

    data: dict = {}
    for p in paths:
        data = deep_merge(data, yaml.safe_load(p.read_text()))
    merged = p.parent / "merged.yaml"
    merged.write_text(yaml.safe_dump(data))
    return load_lifter_config(merged)

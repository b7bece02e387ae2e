"""pose3d: IK on the fixed skeleton, camera-to-world rotation, root placement, and the stage."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation
import pytest

from pacerplus.core.artefacts import read_npz, write_npz
from pacerplus.core.config import load_config, validate
from pacerplus.motion.clip import MotionClip
from pacerplus.core.rotations import from_euler, quat_mul, yaw_of
from pacerplus.body.skeleton import SKELETON, a_pose_local_quat, fk_numpy
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage
from pacerplus.io.waymo.testing import write_test_log
from pacerplus.stages.pose3d.camera import CAMERA_FROM_MODEL, ray_direction, world_from_model
from pacerplus.stages.pose3d.ik import IKConfig, Reprojection, fit_rotations
from pacerplus.stages.pose3d.placement import GroundModel, feet_on_ground, lowest_foot_points, with_heading


def waving_motion(F: int = 30, fps: float = 10.0) -> np.ndarray:
    """[F, 24, 4] A-pose, body turned 30 deg, left arm waving overhead at 1.5 Hz, knees bending."""
    t = np.arange(F) / fps
    q = np.repeat(a_pose_local_quat()[None], F, 0)
    q[:, 0] = from_euler("z", np.full((F, 1), 30.0), degrees=True)
    ls, le = SKELETON.index("L_Shoulder"), SKELETON.index("L_Elbow")
    q[:, ls] = from_euler("x", (-10 + 60 * np.sin(2 * np.pi * 1.5 * t))[:, None], degrees=True)
    q[:, le] = from_euler("z", np.full((F, 1), -60.0), degrees=True)
    for side in ("L", "R"):
        q[:, SKELETON.index(f"{side}_Knee")] = from_euler("y", (20 + 15 * np.sin(2 * np.pi * 0.5 * t))[:, None], degrees=True)
    return q


def _pelvis_relative(q: np.ndarray) -> np.ndarray:
    pos, _ = fk_numpy(np.zeros((len(q), 3)), q)
    return pos - pos[:, :1]


@pytest.mark.parametrize("smoothing", [0.0, 1.0])
def test_ik_recovers_a_waving_motion_from_noisy_joints(smoothing: float) -> None:
    truth = waving_motion()
    clean = _pelvis_relative(truth)
    rng = np.random.default_rng(0)
    noisy = clean * 1.08 + rng.normal(0, 0.015, clean.shape)  # another body size, 1.5 cm noise
    weights = np.ones(clean.shape[:2])
    fitted = _pelvis_relative(fit_rotations(noisy, weights, IKConfig(smoothing=smoothing, iterations=150)))
    mpjpe = np.linalg.norm(fitted - clean, axis=-1).mean()
    assert mpjpe < 0.03, mpjpe
    wrist = SKELETON.index("L_Wrist")
    amp_true = np.ptp(clean[:, wrist, 2])
    amp_fit = np.ptp(fitted[:, wrist, 2])
    assert amp_fit > 0.85 * amp_true, (amp_fit, amp_true)  # the fast wave is not blurred away


def test_ik_smoothing_reduces_jitter_and_fills_unseen_frames() -> None:
    truth = waving_motion()
    clean = _pelvis_relative(truth)
    noisy = clean + np.random.default_rng(1).normal(0, 0.02, clean.shape)
    weights = np.ones(clean.shape[:2])
    weights[12:15] = 0.0  # three unseen frames
    noisy[12:15] = np.nan

    def jitter(p: np.ndarray) -> float:
        return float(np.linalg.norm(p[2:] - 2 * p[1:-1] + p[:-2], axis=-1).mean())

    rough = _pelvis_relative(fit_rotations(noisy, weights, IKConfig(smoothing=0.0, iterations=150)))
    smooth = _pelvis_relative(fit_rotations(noisy, weights, IKConfig(smoothing=4.0, iterations=150)))
    assert jitter(smooth) < 0.8 * jitter(rough)
    gap = np.linalg.norm(smooth[12:15] - clean[12:15], axis=-1).mean()
    assert gap < 0.08, gap  # the gap is bridged from its neighbours


def test_ik_reprojection_corrects_image_plane_errors_of_the_3d_guess() -> None:
    truth = waving_motion(F=12)
    clean = _pelvis_relative(truth)
    F = len(clean)
    anchor = np.tile([6.0, 0.5, 0.95], (F, 1))
    intrinsic = np.array([1000.0, 1000.0, 640.0, 480.0])
    cam = clean + anchor[:, None]  # camera at the world origin looking along +x (Waymo axes)
    uv = np.stack([intrinsic[2] - intrinsic[0] * cam[..., 1] / cam[..., 0],
                   intrinsic[3] - intrinsic[1] * cam[..., 2] / cam[..., 0]], -1)
    guess = clean.copy()
    guess[..., 1:] += np.random.default_rng(2).normal(0, 0.06, guess.shape[:2] + (2,))  # 6 cm across the view
    guess -= guess[:, :1]
    reproj = Reprojection(anchor=anchor, camera_from_world=np.tile(np.eye(4), (F, 1, 1)), intrinsic=np.tile(intrinsic, (F, 1)),
                          uv=uv, weights=np.ones((F, 24)), height_px=np.full(F, 1.7 * 1000 / 6.0))
    w = np.ones((F, 24))
    plain = _pelvis_relative(fit_rotations(guess, w, IKConfig(smoothing=0.0, iterations=150, reprojection=0.0)))
    with_2d = _pelvis_relative(fit_rotations(guess, w, IKConfig(smoothing=0.0, iterations=150), reproj=reproj))
    err_plain = np.linalg.norm(plain - clean, axis=-1).mean()
    err_2d = np.linalg.norm(with_2d - clean, axis=-1).mean()
    assert err_2d < 0.8 * err_plain, (err_2d, err_plain)


def test_world_from_model_turns_image_axes_into_world_axes() -> None:
    intrinsic = np.array([1000.0, 1000.0, 960.0, 640.0, 0, 0, 0, 0, 0])
    ego_yaw = np.deg2rad(40)
    wfv = np.eye(4)
    wfv[:3, :3] = [[np.cos(ego_yaw), -np.sin(ego_yaw), 0], [np.sin(ego_yaw), np.cos(ego_yaw), 0], [0, 0, 1]]
    rot = world_from_model(np.array([960.0, 640.0]), intrinsic, np.eye(4), wfv)
    assert np.allclose(rot @ [0, -1, 0], [0, 0, 1])  # image up -> world up
    assert np.allclose(rot @ [0, 0, 1], [np.cos(ego_yaw), np.sin(ego_yaw), 0])  # depth -> camera forward
    # A crop on the image's right looks along a ray to the camera's right (-y in Waymo camera).
    d = ray_direction(np.array([1960.0, 640.0]), intrinsic)
    assert d[1] < 0 and np.isclose(np.linalg.norm(d), 1)
    side = world_from_model(np.array([1960.0, 640.0]), intrinsic, np.eye(4), np.eye(4))
    assert np.allclose(side @ [0, 0, 1], d) and np.allclose(CAMERA_FROM_MODEL @ [1, 0, 0], [0, -1, 0])


def test_placement_sets_heading_and_puts_the_lowest_foot_on_the_ground() -> None:
    q = np.repeat(a_pose_local_quat()[None], 4, 0)
    q[:, 0] = quat_mul(from_euler("x", np.full((4, 1), 5.0), degrees=True), q[:, 0])
    heading = np.array([0.0, 0.5, 1.0, -2.0])
    q[:, 0] = with_heading(q[:, 0], heading)
    assert np.allclose(yaw_of(q[:, 0]), heading)
    ground = GroundModel(None, np.array([0.1, 0.2, 0.3, 0.4]))
    root = feet_on_ground(np.array([[1.0, 2.0]] * 4), q, ground)
    low = lowest_foot_points(root, q)
    assert np.allclose(low[:, 2], [0.1, 0.2, 0.3, 0.4])
    assert 0.85 < root[0, 2] - 0.1 < 1.0  # a standing pelvis ~0.94 m above the ground


@pytest.fixture(scope="module")
def pose3d_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str, dict]:
    root = tmp_path_factory.mktemp("pose3d_stage")
    log = write_test_log(root / "log", n_frames=5, n_pedestrians=1, image_size=(320, 240), seed=5)
    config = load_config(overrides={"keypoints": {"min_box_height": 8, "overlays": 0, "threads": 1},
                                    "pose3d": {"iterations": 60}})
    for stage, ped in (("ingest", None), ("keypoints", "ped_00"), ("pose3d", "ped_00")):
        run_stage(StageContext(stage, config, root / "log", root / "run", log.segment, pedestrian=ped))
    return root / "run", log.segment, config


def test_pose3d_stage_writes_a_30hz_world_reference_on_the_box_track(pose3d_run) -> None:
    run_dir, segment, _ = pose3d_run
    path = run_dir / segment / "pose3d" / "ped_00" / "reference.npz"
    clip = MotionClip.load(path)
    arrays, meta = read_npz(path)
    validate(meta, "artefacts/pose3d.schema.json", str(path))
    assert clip.fps == 30.0 and clip.num_frames == 13  # 5 log frames at 10 Hz = 0.4 s
    assert arrays["conf"].shape == (13, 24) and np.allclose(arrays["t"], clip.times)
    import pyarrow.parquet as pq

    tr = pq.read_table(run_dir / segment / "ingest" / "tracks.parquet").to_pydict()
    cx, cy, cz, h, hd = (np.array(tr[k]) for k in ("center_x", "center_y", "center_z", "height", "heading"))
    assert np.allclose(clip.root_pos[::3, :2], np.stack([cx, cy], -1), atol=1e-6)  # root on the box centre
    assert np.allclose(np.cos(clip.heading()[::3] - hd), 1.0, atol=1e-6)  # box heading
    low = lowest_foot_points(clip.root_pos, clip.local_quat)
    assert np.allclose(low[::3, 2], cz - h / 2, atol=1e-6)  # feet on the box bottom (no terrain)
    assert meta["ground"] == "box bottom"


# --- optional HMR adapter ------------------------------------------------------------------------

import torch  # noqa: E402

from pacerplus.core.errors import InputError  # noqa: E402
from pacerplus.core.rotations import to_rotvec  # noqa: E402
from pacerplus.stages.pose3d.hmr import HMRModel, smpl_to_local_quat
from pacerplus.stages.pose3d.settings import HMRSettings  # noqa: E402

KNEE_BEND = 0.5  # rad, about SMPL x (the knee's flexion axis in SMPL's frame)


class ConstantSMPL(torch.nn.Module):
    """A stand-in HMR net: always the same SMPL pose (upright facing the camera, left knee bent)."""

    def __init__(self, size: int) -> None:
        super().__init__()
        pose = torch.zeros(72)
        pose[0] = np.pi  # SMPL y-up body -> optical y-down frame: upright in the image
        pose[3 * 4] = KNEE_BEND  # SMPL joint 4 = L_Knee
        self.register_buffer("pose", pose)
        self.size = size

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.pose.expand(x.shape[0], 72) + 0.0 * x.mean(dim=(1, 2, 3), keepdim=False)[:, None]


def _export_hmr(tmp: Path, outputs: int = 72) -> Path:
    net = ConstantSMPL(64) if outputs == 72 else torch.nn.Sequential(torch.nn.Flatten(), torch.nn.LazyLinear(outputs))
    x = torch.zeros(1, 3, 64, 64)
    net(x)
    path = tmp / f"hmr_{outputs}.onnx"
    torch.onnx.export(net, x, str(path), input_names=["img"], output_names=["pose"],
                      dynamic_axes={"img": {0: "n"}, "pose": {0: "n"}}, dynamo=False)
    return path


def _hmr_cfg(path: Path) -> HMRSettings:
    return HMRSettings(str(path), "", (64, 64), (0.0, 0.0, 0.0), (255.0, 255.0, 255.0), 0.2)


def test_smpl_frame_maps_onto_the_humanoid_frame() -> None:
    mats = np.repeat(np.eye(3)[None, None], 24, axis=1).copy()
    mats[0, 4] = Rotation.from_rotvec([KNEE_BEND, 0, 0]).as_matrix()  # SMPL L_Knee about SMPL x
    q = smpl_to_local_quat(mats)[0]
    rv = to_rotvec(q[SKELETON.index("L_Knee")])
    assert np.allclose(rv, [0.0, KNEE_BEND, 0.0])  # humanoid y (left) = SMPL x
    assert np.allclose(to_rotvec(q[SKELETON.index("R_Knee")]), 0.0)


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_hmr_adapter_checks_tensors_and_decodes_the_pose(tmp_path: Path) -> None:
    model = HMRModel(_hmr_cfg(_export_hmr(tmp_path)))
    q = model.infer(np.zeros((3, 64, 64, 3), np.uint8))
    assert q.shape == (3, 24, 4)
    assert np.allclose(to_rotvec(q[:, SKELETON.index("L_Knee")]), [0.0, KNEE_BEND, 0.0], atol=1e-5)
    with pytest.raises(InputError, match="not an HMR"):
        HMRModel(_hmr_cfg(_export_hmr(tmp_path, outputs=10)))
    with pytest.raises(InputError, match=r"input must be NCHW \[N,3,224,224\]"):
        HMRModel(HMRSettings(str(_export_hmr(tmp_path)), "", (224, 224), (0, 0, 0), (1, 1, 1), 0.2))


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_pose3d_stage_uses_a_configured_hmr_model(pose3d_run, tmp_path: Path) -> None:
    run_dir, segment, config = pose3d_run
    path = _export_hmr(tmp_path)
    cfg = {**config, "pose3d": {**config["pose3d"], "iterations": 150, "reprojection": 0.0,  # 2D here is junk
                                "hmr": {**config["pose3d"]["hmr"], "path": str(path), "input_size": [64, 64]}}}
    log_dir = run_dir.parent / "log"
    # The test log's people are flat rectangles, so the keypoint model is unsure everywhere: give
    # this copy of the run a confident detector's confidences (the IK weights).
    import shutil

    run_copy = tmp_path / "run"
    shutil.copytree(run_dir, run_copy)
    kp_path = run_copy / segment / "keypoints" / "ped_00" / "keypoints.npz"
    arrays, meta = read_npz(kp_path)
    write_npz(kp_path, meta=meta, **{**arrays, "conf": np.ones_like(arrays["conf"])})
    run_stage(StageContext("pose3d", cfg, log_dir, run_copy, segment, pedestrian="ped_00"))
    clip = MotionClip.load(run_copy / segment / "pose3d" / "ped_00" / "reference.npz")
    assert "HMR" in clip.meta["source"]
    knee = to_rotvec(clip.local_quat[:, SKELETON.index("L_Knee")])
    assert np.allclose(knee[:, 1], KNEE_BEND, atol=0.15), knee  # the HMR pose survives the IK fit
    pos = clip.joint_positions()
    assert (pos[:, SKELETON.index("Head"), 2] > pos[:, 0, 2] + 0.3).all()  # upright in the world


def test_pose3d_stage_is_deterministic(pose3d_run) -> None:
    run_dir, segment, config = pose3d_run
    path = run_dir / segment / "pose3d" / "ped_00" / "reference.npz"
    first = path.read_bytes()
    run_stage(StageContext("pose3d", config, run_dir.parent / "log", run_dir, segment, pedestrian="ped_00"))
    assert path.read_bytes() == first

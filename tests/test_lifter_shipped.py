"""The shipped lifter (pacerplus/models/lifter/lifter.onnx): its card's sha256, held-out synthetic
windows far better than the mean pose, pose3d-style world targets through a Waymo camera, no torch."""

from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
import pytest

from pacerplus.core.artefacts import file_sha256
from pacerplus.core.paths import MODELS_DIR
from pacerplus.lifter.config import load_lifter_config
from pacerplus.lifter.data import build_bank, sample_windows
from pacerplus.lifter.runtime import SHIPPED, Lifter
from pacerplus.lifter.train import mpjpe_mm, rotation_error_deg

CARD = MODELS_DIR / "lifter" / "MODEL_CARD.md"


@pytest.fixture(scope="module")
def lifter():
    return Lifter(SHIPPED)


@pytest.fixture(scope="module")
def cfg():
    return load_lifter_config()


def test_the_card_names_the_shipped_file_and_its_sha256():
    text = CARD.read_text()
    sha = re.search(r"sha256 `([0-9a-f]{64})`", text)
    assert sha and sha.group(1) == file_sha256(SHIPPED)
    assert SHIPPED.stat().st_size < 8e6


def test_held_out_motions_and_cameras_beat_the_mean_pose_by_far(lifter, cfg):
    # held-out corpus seed (never trained on), cameras from another generator seed than training's
    bank = build_bank(cfg.corpus(), cfg.motions.held_out_seed, 3)
    train_bank = build_bank(cfg.corpus(), cfg.motions.seed, 3)
    mean_pose = sample_windows(train_bank, cfg, np.random.default_rng(5), 512).pos.mean(0)
    for occlusion, bound in ((False, 0.45), (True, 0.5)):
        b = sample_windows(bank, cfg, np.random.default_rng([77, int(occlusion)]), 512, occlusion=occlusion)
        pos, rot = lifter(b.x)
        ours = mpjpe_mm(pos, b.pos)
        base = mpjpe_mm(np.broadcast_to(mean_pose, b.pos.shape), b.pos)
        print(f"occlusion {occlusion}: lifter {ours:.1f} mm, mean pose {base:.1f} mm")
        assert ours < bound * base, (occlusion, ours, base)
        # the pelvis orientation in the camera's model frame (what puts the body in the world)
        assert np.median(rotation_error_deg(rot[:, 0], b.rot[:, 0])) < 20.0


def test_world_targets_through_a_waymo_camera(lifter, cfg):
    """A held-out walk seen by a yawed camera of a turned vehicle: lifter_targets' world vectors
    are close to the truth's pelvis-relative joints (the frames: tests/test_lifter.py)."""
    from pacerplus.core.rotations import from_euler, to_matrix
    from pacerplus.lifter.targets import lifter_targets
    from pacerplus.policy.corpus import build_reference, sample_item

    clip = build_reference(sample_item(cfg.corpus(), cfg.motions.held_out_seed, 5)).clip
    joints = clip.joint_positions()[::3]  # 10 Hz
    F = len(joints)
    wfv = {}
    for f in range(F):
        m = np.eye(4)
        m[:3, :3] = to_matrix(from_euler("z", np.array([0.2])))
        m[:3, 3] = joints[f, 0] + np.array([-12.0, -5.0, -joints[f, 0, 2]])  # the car keeps its distance
        wfv[f] = m
    vfc = np.eye(4)
    vfc[:3, :3] = to_matrix(from_euler("z", np.array([0.2])))
    vfc[:3, 3] = [1.5, 0.0, 1.8]
    intr = np.array([1500.0, 1500.0, 960.0, 640.0])
    uv = np.zeros((F, 24, 2))
    for f in range(F):
        cam_from_world = np.linalg.inv(wfv[f] @ vfc)
        p = joints[f] @ cam_from_world[:3, :3].T + cam_from_world[:3, 3]
        uv[f] = np.stack([intr[2] - intr[0] * p[:, 1] / p[:, 0], intr[3] - intr[1] * p[:, 2] / p[:, 0]], -1)
    h = uv[:, :, 1].max(1) - uv[:, :, 1].min(1)
    box = np.stack([uv[:, :, 0].min(1) - 0.15 * h, uv[:, :, 1].min(1) - 0.12 * h, uv[:, :, 0].max(1) + 0.15 * h,
                    uv[:, :, 1].max(1) + 0.06 * h], -1)
    kp = {"frame_index": np.arange(F), "camera": np.ones(F, int), "uv": uv, "conf": np.full((F, 24), 0.95), "box": box}
    cameras = {1: {"intrinsic_vector": list(intr), "vehicle_from_camera": vfc}}
    vec, quats = lifter_targets(kp, cameras, wfv, lifter)
    truth = joints - joints[:, :1]
    err = np.linalg.norm(vec[:, 1:] - truth[:, 1:], axis=-1).mean() * 1000
    assert np.isfinite(vec).all() and np.isfinite(quats).all()
    print(f"world MPJPE {err:.1f} mm")
    assert err < 90.0, err
    # the pelvis orientation in the world: the body faces where the walk goes
    from pacerplus.core.rotations import to_matrix as q2m

    forward = q2m(quats[:, 0])[:, :, 0]  # the pelvis's x axis (skeleton: x forward)
    true_fwd = to_matrix(clip.local_quat[::3, 0])[:, :, 0]
    cos = (forward[:, :2] * true_fwd[:, :2]).sum(-1) / np.linalg.norm(forward[:, :2], axis=-1) / np.linalg.norm(true_fwd[:, :2], axis=-1)
    assert np.median(np.degrees(np.arccos(np.clip(cos, -1, 1)))) < 20.0


def test_run_time_needs_no_torch():
    code = ("import sys, numpy as np; from pacerplus.lifter.targets import lifter_targets; "
            "from pacerplus.lifter.runtime import Lifter; l = Lifter(); "
            "l(np.zeros((2, l.window, 24, 3), np.float32)); assert 'torch' not in sys.modules, 'torch imported'")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]

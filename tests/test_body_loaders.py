"""Loaders and writers: AMASS/SMPL .npz, BVH (ours, Mixamo/CMU style), DeepMimic JSON."""

import hashlib
import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pacerplus.core.errors import InputError
from pacerplus.motion.amass import load_amass, write_amass
from pacerplus.motion.bvh import load_bvh, write_bvh
from pacerplus.motion.deepmimic import MOTIONS_DIR, load_deepmimic, shipped_clips
from pacerplus.motion.procedural import PedestrianSpec, generate
from pacerplus.core.rotations import to_scipy
from pacerplus.body.skeleton import SKELETON

J = SKELETON.index


@pytest.fixture(scope="module")
def walk():
    return generate(PedestrianSpec(path=[(0, 0), (3, 1)], speed=1.4, seed=2, duration=1.5))


def _smpl_standing(T=20, fps=60.0, knee_deg=40.0, yaw=0.0):
    """SMPL axis-angles [T,72] for a person standing in a z-up world, left knee bent over time."""
    poses = np.zeros((T, 72))
    root = Rotation.from_euler("z", yaw) * Rotation.from_euler("x", 90, degrees=True)  # y-up body -> z-up world
    poses[:, 0:3] = root.as_rotvec()
    poses[:, 4 * 3] = np.deg2rad(knee_deg) * np.linspace(0, 1, T)  # SMPL L_Knee (index 4) about its x
    trans = np.stack([np.linspace(0, 1, T), np.zeros(T), np.full(T, 0.9)], 1)
    return poses, trans, fps


def test_amass_smpl_72_standing_knee_and_resample(tmp_path):
    poses, trans, fps = _smpl_standing()
    np.savez(tmp_path / "m.npz", poses=poses, trans=trans, mocap_framerate=fps, betas=np.zeros(10), gender="neutral")
    clip = load_amass(tmp_path / "m.npz")
    assert clip.fps == 30 and clip.num_frames == 10  # 20 frames at 60 Hz -> 10 at 30 Hz
    up = to_scipy(clip.local_quat[:, 0]).apply(SKELETON.rest_positions()[J("Torso")])
    assert np.all(up[:, 2] > 0.9 * np.linalg.norm(up[0]))  # upright in the z-up world
    assert np.isclose(clip.heading()[0], -np.pi / 2, atol=0.1)  # SMPL faces +z body = -y world here
    knee = to_scipy(clip.local_quat[:, J("L_Knee")]).as_rotvec()
    assert np.allclose(knee[:, [0, 2]], 0, atol=1e-9) and knee[-1, 1] > 0  # flexion about our y
    jp = clip.joint_positions()
    shin = jp[-1, J("L_Ankle")] - jp[-1, J("L_Knee")]
    fwd = np.array([np.cos(clip.heading()[-1]), np.sin(clip.heading()[-1])])
    assert shin[:2] @ fwd < -0.1  # the shin folds backwards
    assert np.isclose(clip.root_pos[0, 2], 0.9 - 0.2233, atol=1e-3)  # trans + the SMPL pelvis rest offset, rotated


def test_amass_smplh_156_root_orient_pose_body_and_y_up_agree(tmp_path):
    poses, trans, fps = _smpl_standing(fps=30.0)
    h = np.zeros((len(poses), 156))
    h[:, :66] = poses[:, :66]
    np.savez(tmp_path / "h.npz", poses=h, trans=trans, mocap_framerate=fps)
    np.savez(tmp_path / "b.npz", root_orient=poses[:, :3], pose_body=poses[:, 3:66], trans=trans, mocap_frame_rate=fps)
    a = load_amass(tmp_path / "h.npz")
    b = load_amass(tmp_path / "b.npz")
    assert np.allclose(a.joint_positions(), b.joint_positions())
    # the same motion expressed in a y-up world loads to the same clip
    to_y = Rotation.from_euler("x", -90, degrees=True)
    ro_y = (to_y * Rotation.from_rotvec(poses[:, :3])).as_rotvec()
    np.savez(tmp_path / "y.npz", root_orient=ro_y, pose_body=poses[:, 3:66], trans=to_y.apply(trans), mocap_framerate=fps)
    c = load_amass(tmp_path / "y.npz", up="y")
    assert np.allclose(c.joint_positions(), a.joint_positions(), atol=1e-9)


def test_amass_writer_roundtrip(tmp_path, walk):
    for up, smplh in (("z", False), ("y", True)):
        path = write_amass(walk, tmp_path / f"w_{up}.npz", up=up, smplh=smplh)
        with np.load(path) as z:
            assert z["poses"].shape == (walk.num_frames, 156 if smplh else 72)
            assert float(z["mocap_framerate"]) == 30.0
        back = load_amass(path, up=up)
        keep = [j for j in range(24) if SKELETON.names[j] not in (("L_Hand", "R_Hand") if smplh else ())]
        assert np.abs(back.joint_positions()[:, keep] - walk.joint_positions()[:, keep]).max() < 1e-6


def test_amass_bad_input(tmp_path):
    np.savez(tmp_path / "bad.npz", poses=np.zeros((5, 10)), trans=np.zeros((5, 3)), mocap_framerate=30)
    with pytest.raises(InputError, match="poses"):
        load_amass(tmp_path / "bad.npz")
    np.savez(tmp_path / "nofps.npz", poses=np.zeros((5, 72)), trans=np.zeros((5, 3)))
    with pytest.raises(InputError, match="frame rate"):
        load_amass(tmp_path / "nofps.npz")


def test_bvh_writer_roundtrip_identical(tmp_path, walk):
    path = write_bvh(walk, tmp_path / "w.bvh")
    text = path.read_text()
    assert text.startswith("HIERARCHY\nROOT Pelvis") and "Frames: 46" in text
    back = load_bvh(path)
    assert back.meta["bvh_unit"] == "m" and back.num_frames == walk.num_frames
    assert np.abs(back.joint_positions() - walk.joint_positions()).max() < 1e-6
    assert np.abs(np.abs(np.sum(back.local_quat * walk.local_quat, -1)) - 1).max() < 1e-9


def _mixamo_bvh(knee_deg: float, frames: int = 8, fps: float = 60.0) -> str:
    """A Mixamo-style BVH: 'mixamorig:' names, y up, facing +z, centimetres, an extra joint, T-pose."""
    to_file = np.array([[0.0, 1, 0], [0, 0, 1], [1, 0, 0]])  # ours (fwd, left, up) -> file (x=left, y=up, z=fwd)
    names = {
        "Pelvis": "Hips", "L_Hip": "LeftUpLeg", "L_Knee": "LeftLeg", "L_Ankle": "LeftFoot", "L_Toe": "LeftToeBase",
        "R_Hip": "RightUpLeg", "R_Knee": "RightLeg", "R_Ankle": "RightFoot", "R_Toe": "RightToeBase",
        "Torso": "Spine", "Spine": "Spine1", "Chest": "Spine2", "Neck": "Neck", "Head": "Head",
        "L_Thorax": "LeftShoulder", "L_Shoulder": "LeftArm", "L_Elbow": "LeftForeArm", "L_Wrist": "LeftHand",
        "L_Hand": "LeftHandIndex1", "R_Thorax": "RightShoulder", "R_Shoulder": "RightArm", "R_Elbow": "RightForeArm",
        "R_Wrist": "RightHand", "R_Hand": "RightHandIndex1",
    }
    out = ["HIERARCHY"]
    order = []

    def emit(j, d):
        ind = "\t" * d
        off = to_file @ SKELETON.offsets[j] * 100 * 1.1  # a 10 % taller person, in cm
        out.append(f"{ind}{'ROOT' if j == 0 else 'JOINT'} mixamorig:{names[SKELETON.names[j]]}")
        out.append(ind + "{")
        out.append(f"{ind}\tOFFSET {off[0]:.4f} {off[1]:.4f} {off[2]:.4f}")
        out.append(f"{ind}\tCHANNELS {6 if j == 0 else 3} {'Xposition Yposition Zposition ' if j == 0 else ''}Zrotation Xrotation Yrotation")
        order.append(j)
        for c in SKELETON.children(j):
            emit(c, d + 1)
        if not SKELETON.children(j):
            out.extend([f"{ind}\tEnd Site", ind + "\t{", f"{ind}\t\tOFFSET 0 0 5", ind + "\t}"])
        out.append(ind + "}")

    emit(0, 0)
    out += ["MOTION", f"Frames: {frames}", f"Frame Time: {1 / fps:.6f}"]
    for k in range(frames):
        vals = [0.0, 95.0, 10.0 * k]  # walking forward (+z in the file) 10 cm per frame
        for j in order:
            z_x_y = [0.0, knee_deg * k / (frames - 1), 0.0] if SKELETON.names[j] == "L_Knee" else [0.0, 0.0, 0.0]
            vals += z_x_y
        out.append(" ".join(f"{v:.5f}" for v in vals))
    return "\n".join(out) + "\n"


def test_bvh_mixamo_cm_y_up_is_retargeted(tmp_path):
    p = tmp_path / "mixamo.bvh"
    p.write_text(_mixamo_bvh(knee_deg=45.0))
    clip = load_bvh(p)
    assert clip.meta["bvh_unit"] == "cm"
    assert np.isclose(clip.meta["bvh_scale"], 0.01 / 1.1, rtol=1e-3)
    assert clip.fps == 30 and clip.num_frames == 4
    # forward in the file (+z) is forward (+x) here; 10 cm per 60 Hz frame, scaled to our size
    step = np.diff(clip.root_pos, axis=0)
    assert np.allclose(step[:, 0], 0.2 / 1.1, rtol=1e-3) and np.allclose(step[:, 1:], 0, atol=1e-9)
    assert np.isclose(clip.root_pos[0, 2], 0.95 / 1.1, rtol=1e-3)
    assert np.allclose(clip.heading(), 0.0, atol=1e-6)
    knee = float(np.degrees(to_scipy(clip.local_quat[-1, J("L_Knee")]).magnitude())[0])
    assert abs(knee - 45.0 * 6 / 7) < 1.0  # frame 3 at 30 Hz = file frame 6 of 7
    jp = clip.joint_positions()
    assert jp[-1, J("L_Ankle"), 0] < jp[-1, J("L_Knee"), 0] - 0.15  # shin folded back
    others = [j for j in range(24) if j not in (J("L_Knee"),)]
    assert np.degrees(to_scipy(clip.local_quat[:, others].reshape(-1, 4)).magnitude()).max() < 1.0  # same T-pose


def test_bvh_bad_input(tmp_path):
    p = tmp_path / "bad.bvh"
    p.write_text("HIERARCHY\nROOT Hips\n{\nOFFSET 0 0 0\nCHANNELS 3 Xrotation Yrotation Zrotation\n}\nMOTION\nFrames: 2\nFrame Time: 0.1\n0 0 0\n0 0\n")
    with pytest.raises(InputError, match=r"bad.bvh:11: motion line has 2 values, expected 3"):
        load_bvh(p)
    p.write_text("not a bvh")
    with pytest.raises(InputError, match="HIERARCHY"):
        load_bvh(p)


def test_deepmimic_shipped_walk_and_run():
    assert {"humanoid3d_walk", "humanoid3d_run"} <= set(shipped_clips())
    walk = load_deepmimic("humanoid3d_walk", cycles=2)
    assert walk.fps == 30 and walk.num_frames > 60
    adv = walk.root_pos[-1] - walk.root_pos[0]
    assert adv[0] > 1.5 and abs(adv[1]) < 0.2  # walks forward along +x
    jp = walk.joint_positions()
    feet = jp[:, SKELETON.indices(["L_Ankle", "R_Ankle"]), 2]
    assert feet.min() > 0.0 and feet.min() < 0.12  # ankles just above the ground
    head = jp[:, J("Head"), 2]
    assert head.min() > 1.3
    hands = jp[:, SKELETON.indices(["L_Hand", "R_Hand"]), 2]
    assert np.all(hands < jp[:, [J("L_Shoulder")], 2] - 0.3)  # arms hang down (DeepMimic rest), not a T-pose
    knees = np.degrees(to_scipy(walk.local_quat[:, J("L_Knee")]).as_rotvec()[:, 1])
    assert knees.max() > 40  # knee flexion is a positive rotation about y (backwards)
    run = load_deepmimic(MOTIONS_DIR / "humanoid3d_run.txt")
    v = np.linalg.norm(np.diff(run.root_pos[:, :2], axis=0), axis=1).mean() * run.fps
    assert v > 2.5


def test_deepmimic_notice_and_bad_file(tmp_path):
    notice = (MOTIONS_DIR / "NOTICE").read_text()
    assert "zlib" in notice
    for name in shipped_clips():
        digest = hashlib.sha256((MOTIONS_DIR / f"{name}.txt").read_bytes()).hexdigest()
        assert re.search(rf"{digest}\s+{name}.txt", notice)
    p = tmp_path / "x.txt"
    p.write_text('{"Loop": "wrap", "Frames": [[0.03, 1, 2]]}')
    with pytest.raises(InputError, match="44"):
        load_deepmimic(p)

"""AMASS / SMPL(-H) .npz motions <-> MotionClip, on the mean-shape skeleton (no SMPL model files).

Input keys: `poses` [T,156] (SMPL-H: 52 joints) or [T,72] (SMPL: 24 joints), or `root_orient`
[T,3] + `pose_body` [T,63]; `trans` [T,3]; `mocap_framerate` (or `mocap_frame_rate`). Axis-angle
rotations in SMPL joint order and SMPL's body axes (x left, y up, z forward); the world is z-up in
AMASS (`up="z"`), y-up in many other SMPL fits (`up="y"`). SMPL-H has no SMPL hand joints 22/23:
those stay at identity.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from pacerplus.core.artefacts import write_npz
from pacerplus.core.errors import InputError
from pacerplus.motion.clip import MotionClip
from pacerplus.core.rotations import from_scipy, to_scipy
from pacerplus.body.skeleton import SKELETON

# SMPL body axes (x left, y up, z forward) -> ours (x forward, y left, z up)
C = Rotation.from_matrix(np.array([[0.0, 0, 1], [1, 0, 0], [0, 1, 0]]))
# a y-up world (x, y up, z) -> z-up: +90 degrees about x
Y_UP_TO_Z_UP = Rotation.from_euler("x", 90, degrees=True)
# SMPL neutral mean-shape Pelvis joint in the model's frame (m): `trans` is the model origin
SMPL_PELVIS_REST = np.array([-0.00179506, -0.22333345, 0.02821913])


def _framerate(arrays: dict, path: Path) -> float:
    for key in ("mocap_framerate", "mocap_frame_rate", "fps", "framerate"):
        if key in arrays:
            return float(np.asarray(arrays[key]).reshape(-1)[0])
    raise InputError(f"{path}: no frame rate (expected 'mocap_framerate' or 'mocap_frame_rate')")


def smpl_axis_angles(arrays: dict, path: Path) -> np.ndarray:
    """[T, 24, 3] axis-angle per SMPL joint (SMPL order) from `poses` or `root_orient` + `pose_body`."""
    if "poses" in arrays:
        poses = np.asarray(arrays["poses"], float)
        if poses.ndim != 2 or poses.shape[1] not in (72, 156, 165):
            raise InputError(f"{path}: 'poses' must be [T,72] (SMPL) or [T,156] (SMPL-H), got {poses.shape}")
        n = 24 if poses.shape[1] == 72 else 22
        aa = np.zeros((len(poses), 24, 3))
        aa[:, :n] = poses[:, : 3 * n].reshape(-1, n, 3)
        return aa
    if "root_orient" in arrays and "pose_body" in arrays:
        ro = np.asarray(arrays["root_orient"], float)
        pb = np.asarray(arrays["pose_body"], float)
        if ro.shape[1:] != (3,) or pb.shape[1:] != (63,) or len(ro) != len(pb):
            raise InputError(f"{path}: expected root_orient [T,3] and pose_body [T,63], got {ro.shape}, {pb.shape}")
        aa = np.zeros((len(ro), 24, 3))
        aa[:, 0] = ro
        aa[:, 1:22] = pb.reshape(-1, 21, 3)
        return aa
    raise InputError(f"{path}: expected 'poses' or 'root_orient' + 'pose_body' arrays")


def clip_from_smpl(aa: np.ndarray, trans: np.ndarray, fps: float, up: str = "z", target_fps: float | None = 30.0) -> MotionClip:
    """A clip from SMPL axis-angles [T,24,3] (SMPL order) and model translations [T,3]."""
    T = len(aa)
    world = Y_UP_TO_Z_UP if up == "y" else Rotation.identity()
    ours = aa[:, SKELETON.smpl_index]  # [T,24,3] in our joint order
    local = np.empty((T, SKELETON.num_joints, 4))
    rot = Rotation.from_rotvec(ours.reshape(-1, 3))
    conj = (C * rot * C.inv()).as_quat().reshape(T, SKELETON.num_joints, 4)
    local[:] = from_scipy(Rotation.from_quat(conj.reshape(-1, 4)), (T, SKELETON.num_joints))
    root_smpl = Rotation.from_rotvec(ours[:, 0])
    local[:, 0] = from_scipy(world * root_smpl * C.inv(), (T,))
    root_pos = world.apply(np.asarray(trans, float) + root_smpl.apply(SMPL_PELVIS_REST))
    clip = MotionClip(root_pos, local, fps=float(fps), t0=0.0)
    return clip.resample(target_fps) if target_fps and abs(target_fps - fps) > 1e-9 else clip


def load_amass(path: str | Path, up: str = "z", fps: float | None = 30.0) -> MotionClip:
    """An AMASS / SMPL .npz as a MotionClip (resampled to `fps`; None keeps the file's rate)."""
    path = Path(path)
    if up not in ("y", "z"):
        raise InputError(f"{path}: up axis must be 'y' or 'z', got {up!r}")
    if not path.exists():
        raise InputError(f"{path}: file not found")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: not a readable .npz ({exc})") from exc
    aa = smpl_axis_angles(arrays, path)
    if "trans" not in arrays or np.shape(arrays["trans"]) != (len(aa), 3):
        raise InputError(f"{path}: expected 'trans' [T,3] matching the poses' {len(aa)} frames")
    clip = clip_from_smpl(aa, arrays["trans"], _framerate(arrays, path), up=up, target_fps=fps)
    clip.meta["source"] = path.name
    return clip


def smpl_from_clip(clip: MotionClip, up: str = "z") -> tuple[np.ndarray, np.ndarray]:
    """(axis-angles [T,24,3] in SMPL order, trans [T,3]) such that `clip_from_smpl` gives the clip back."""
    T = clip.num_frames
    world = Y_UP_TO_Z_UP if up == "y" else Rotation.identity()
    lq = clip.local_quat
    rot = to_scipy(lq[:, 1:].reshape(-1, 4))
    smpl_local = (C.inv() * rot * C).as_rotvec().reshape(T, SKELETON.num_joints - 1, 3)
    root_smpl = world.inv() * to_scipy(lq[:, 0]) * C
    aa_ours = np.concatenate([root_smpl.as_rotvec()[:, None], smpl_local], axis=1)
    aa = np.zeros_like(aa_ours)
    aa[:, SKELETON.smpl_index] = aa_ours
    trans = world.inv().apply(clip.root_pos) - root_smpl.apply(SMPL_PELVIS_REST)
    return aa, trans


def write_amass(clip: MotionClip, path: str | Path, up: str = "z", smplh: bool = False,
                extra: dict[str, np.ndarray] | None = None) -> Path:
    """Write an AMASS-style .npz: poses (72-d SMPL, or 156-d SMPL-H with zero hands), root_orient,
    pose_body, trans, mocap_framerate, gender 'neutral', betas zeros (mean shape); plus `extra`
    arrays (e.g. per-frame timestamps), which AMASS readers ignore."""
    aa, trans = smpl_from_clip(clip, up)
    T = clip.num_frames
    poses = aa.reshape(T, 72)
    if smplh:
        poses = np.concatenate([aa[:, :22].reshape(T, 66), np.zeros((T, 90))], axis=1)
    return write_npz(
        path,
        meta=None,
        poses=poses,
        root_orient=aa[:, 0],
        pose_body=aa[:, 1:22].reshape(T, 63),
        trans=trans,
        mocap_framerate=np.array(float(clip.fps)),
        gender=np.array("neutral"),
        betas=np.zeros(16),
        **(extra or {}),
    )

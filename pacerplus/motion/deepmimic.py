"""DeepMimic motion files (JSON: {"Loop", "Frames": [[dt, root pos, root quat, joints...], ...]}).

The humanoid3d character: y up, x forward, z to the right, metres; quaternions (w, x, y, z);
knees and elbows are 1-DoF hinges about z; rest pose with arms hanging down. Frames hold
[duration, root xyz, root quat, chest, neck, right hip, right knee, right ankle, right shoulder,
right elbow, left hip, left knee, left ankle, left shoulder, left elbow] (44 numbers).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from pacerplus.core.errors import InputError
from pacerplus.motion.clip import MotionClip
from pacerplus.motion.retarget import distribute, project_to_hinge, retarget
from pacerplus.core.paths import MOTIONS_DIR
from pacerplus.core.rotations import to_scipy
from pacerplus.body.skeleton import SKELETON

# DeepMimic axes (x forward, y up, z right) -> ours (x forward, y left, z up)
W = Rotation.from_matrix(np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]]))
# (name, number of values, our joint, parent name in the DeepMimic tree, rest bone direction in DM axes)
_LAYOUT = (
    ("chest", 4, "Torso", "root", (0, 1, 0)),
    ("neck", 4, "Neck", "chest", (0, 1, 0)),
    ("right_hip", 4, "R_Hip", "root", (0, -1, 0)),
    ("right_knee", 1, "R_Knee", "right_hip", (0, -1, 0)),
    ("right_ankle", 4, "R_Ankle", "right_knee", (1, 0, 0)),
    ("right_shoulder", 4, "R_Shoulder", "chest", (0, -1, 0)),
    ("right_elbow", 1, "R_Elbow", "right_shoulder", (0, -1, 0)),
    ("left_hip", 4, "L_Hip", "root", (0, -1, 0)),
    ("left_knee", 1, "L_Knee", "left_hip", (0, -1, 0)),
    ("left_ankle", 4, "L_Ankle", "left_knee", (1, 0, 0)),
    ("left_shoulder", 4, "L_Shoulder", "chest", (0, -1, 0)),
    ("left_elbow", 1, "L_Elbow", "left_shoulder", (0, -1, 0)),
)
FRAME_SIZE = 1 + 3 + 4 + sum(n for _, n, *_ in _LAYOUT)


def shipped_clips() -> list[str]:
    """Names of the DeepMimic clips shipped under pacerplus/data/motions/ (e.g. 'humanoid3d_walk')."""
    return sorted(p.stem for p in MOTIONS_DIR.glob("*.txt"))


def load_deepmimic(path: str | Path, fps: float = 30.0, cycles: int = 1) -> MotionClip:
    """A DeepMimic motion file as a MotionClip resampled to `fps` (looped `cycles` times if 'wrap')."""
    path = Path(path)
    if not path.exists() and (MOTIONS_DIR / f"{path}.txt").exists():
        path = MOTIONS_DIR / f"{path}.txt"
    if not path.exists():
        raise InputError(f"{path}: file not found")
    try:
        doc = json.loads(path.read_text())
        frames = np.array(doc["Frames"], dtype=float)
    except (json.JSONDecodeError, KeyError, ValueError, TypeError) as exc:
        raise InputError(f"{path}: not a DeepMimic motion file (JSON with 'Frames') ({exc})") from exc
    if frames.ndim != 2 or frames.shape[1] != FRAME_SIZE or len(frames) < 2:
        raise InputError(f"{path}: 'Frames' must be rows of {FRAME_SIZE} numbers (humanoid3d layout), got {frames.shape}")
    if cycles > 1 and doc.get("Loop") == "wrap":
        frames = _loop(frames, cycles)
    T = len(frames)
    times = np.concatenate([[0.0], np.cumsum(frames[:-1, 0])])
    root_pos = W.apply(frames[:, 1:4])
    dm_world: dict[str, Rotation] = {"root": to_scipy(frames[:, 4:8])}
    col = 8
    world_rot: dict[int, Rotation] = {0: W * dm_world["root"] * W.inv()}
    src_dir: dict[int, np.ndarray | None] = {}
    for name, n, ours, parent, rest_dir in _LAYOUT:
        vals = frames[:, col : col + n]
        col += n
        local = to_scipy(vals) if n == 4 else Rotation.from_rotvec(vals[:, :1] * np.array([[0.0, 0.0, 1.0]]))
        dm_world[name] = dm_world[parent] * local
        j = SKELETON.index(ours)
        world_rot[j] = W * dm_world[name] * W.inv()
        src_dir[j] = W.apply(np.array(rest_dir, float))
    pelvis_axes = (W.apply([0.0, 1.0, 0.0]), W.apply([0.0, 0.0, -1.0]))
    local_quat = retarget(world_rot, src_dir, pelvis_axes, T)
    local_quat = distribute(local_quat, ["Torso", "Spine", "Chest"])
    local_quat = distribute(local_quat, ["Neck", "Head"])
    local_quat = project_to_hinge(local_quat, ["L_Knee", "R_Knee"], (0.0, 1.0, 0.0))
    local_quat = project_to_hinge(local_quat, ["L_Elbow", "R_Elbow"], (0.0, 0.0, 1.0))
    # DeepMimic's times are uneven only by rounding; resample onto the uniform grid
    duration = times[-1]
    raw = MotionClip(root_pos, local_quat, fps=(T - 1) / duration, t0=0.0, meta={"source": str(path.name)})
    return raw.resample(fps)


def _loop(frames: np.ndarray, cycles: int) -> np.ndarray:
    """Repeat a wrapping clip, carrying the root's xz displacement and heading on each cycle."""
    out = [frames]
    delta = frames[-1, 1:4] - frames[0, 1:4]
    delta[1] = 0.0
    for c in range(1, cycles):
        nxt = frames[1:].copy()
        nxt[:, 1:4] += c * delta
        out.append(nxt)
    return np.concatenate(out)

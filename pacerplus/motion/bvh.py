"""BVH motion files <-> MotionClip.

Reading: parse the hierarchy and channels, compute each BVH joint's world rotation, map BVH
joints to ours by name (our own names, CMU and Mixamo styles built in, or a user map), detect the
up/forward axes and the length unit from the rest pose, retarget (motion/retarget.py) and
resample to 30 Hz. Writing: our skeleton in metres, z up, ZYX Euler channels; it reads back to
the same clip (to the printed precision).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from pacerplus.core.artefacts import write_bytes
from pacerplus.core.errors import InputError
from pacerplus.motion.clip import MotionClip
from pacerplus.motion.retarget import retarget
from pacerplus.core.rotations import to_scipy
from pacerplus.body.skeleton import SKELETON

# BVH joint name (lower case, prefix stripped) -> our joint
_GENERIC = {
    "hips": "Pelvis", "pelvis": "Pelvis", "root": "Pelvis",
    "leftupleg": "L_Hip", "lefthip": "L_Hip", "lthigh": "L_Hip", "lfemur": "L_Hip",
    "leftleg": "L_Knee", "leftknee": "L_Knee", "lshin": "L_Knee", "ltibia": "L_Knee",
    "leftfoot": "L_Ankle", "leftankle": "L_Ankle", "lfoot": "L_Ankle",
    "lefttoebase": "L_Toe", "lefttoe": "L_Toe", "ltoes": "L_Toe",
    "rightupleg": "R_Hip", "righthip": "R_Hip", "rthigh": "R_Hip", "rfemur": "R_Hip",
    "rightleg": "R_Knee", "rightknee": "R_Knee", "rshin": "R_Knee", "rtibia": "R_Knee",
    "rightfoot": "R_Ankle", "rightankle": "R_Ankle", "rfoot": "R_Ankle",
    "righttoebase": "R_Toe", "righttoe": "R_Toe", "rtoes": "R_Toe",
    "lowerback": "Torso", "spine": "Torso", "spine1": "Spine", "spine2": "Chest", "spine3": "Chest", "chest": "Chest",
    "neck": "Neck", "neck1": "Neck", "head": "Head",
    "leftshoulder": "L_Thorax", "leftcollar": "L_Thorax", "lcollar": "L_Thorax", "lclavicle": "L_Thorax",
    "leftarm": "L_Shoulder", "leftuparm": "L_Shoulder", "lshldr": "L_Shoulder", "lhumerus": "L_Shoulder",
    "leftforearm": "L_Elbow", "leftlowarm": "L_Elbow", "lforearm": "L_Elbow", "lradius": "L_Elbow",
    "lefthand": "L_Wrist", "lhand": "L_Wrist", "lwrist": "L_Wrist",
    "lefthandmiddle1": "L_Hand", "lefthandindex1": "L_Hand", "lfingers": "L_Hand",
    "rightshoulder": "R_Thorax", "rightcollar": "R_Thorax", "rcollar": "R_Thorax", "rclavicle": "R_Thorax",
    "rightarm": "R_Shoulder", "rightuparm": "R_Shoulder", "rshldr": "R_Shoulder", "rhumerus": "R_Shoulder",
    "rightforearm": "R_Elbow", "rightlowarm": "R_Elbow", "rforearm": "R_Elbow", "rradius": "R_Elbow",
    "righthand": "R_Wrist", "rhand": "R_Wrist", "rwrist": "R_Wrist",
    "righthandmiddle1": "R_Hand", "righthandindex1": "R_Hand", "rfingers": "R_Hand",
}
# CMU (cgspeed) has LowerBack, Spine, Spine1: Spine1 is the chest
CMU_MAP = {**_GENERIC, "spine": "Spine", "spine1": "Chest"}
MIXAMO_MAP = dict(_GENERIC)
_AXIS = {"X": 0, "Y": 1, "Z": 2}


@dataclass
class BvhJoint:
    name: str
    parent: int
    offset: np.ndarray
    channels: list[str] = field(default_factory=list)
    end_site: np.ndarray | None = None


@dataclass
class Bvh:
    joints: list[BvhJoint]
    frame_time: float
    motion: np.ndarray  # [T, n_channels]

    def index(self, name: str) -> int:
        return [j.name for j in self.joints].index(name)


def _strip(name: str) -> str:
    return re.sub(r"^.*:", "", name).lower().replace("_", "").replace(" ", "")


OURS_MAP = {_strip(n): n for n in SKELETON.names}
NAME_MAPS = {"ours": OURS_MAP, "cmu": CMU_MAP, "mixamo": MIXAMO_MAP}


def parse_bvh(text: str, source: str = "bvh") -> Bvh:
    tokens = text.split()
    pos = 0
    joints: list[BvhJoint] = []
    stack: list[int] = []

    def need(n: int = 1) -> list[str]:
        nonlocal pos
        if pos + n > len(tokens):
            raise InputError(f"{source}: unexpected end of file in HIERARCHY")
        out = tokens[pos : pos + n]
        pos += n
        return out

    if not tokens or tokens[0].upper() != "HIERARCHY":
        raise InputError(f"{source}: not a BVH file (expected 'HIERARCHY' first)")
    pos = 1
    pending_end = False
    while pos < len(tokens) and tokens[pos].upper() != "MOTION":
        tok = need()[0]
        up = tok.upper()
        try:
            if up in ("ROOT", "JOINT"):
                name = need()[0]
                joints.append(BvhJoint(name, stack[-1] if stack else -1, np.zeros(3)))
            elif up == "END":
                need()  # "Site"
                pending_end = True
            elif tok == "{":
                stack.append(-2 if pending_end else len(joints) - 1)
            elif tok == "}":
                top = stack.pop()
                if top == -2:
                    pending_end = False
            elif up == "OFFSET":
                off = np.array([float(x) for x in need(3)])
                if stack and stack[-1] == -2:
                    owner = next(s for s in reversed(stack) if s >= 0)
                    joints[owner].end_site = off
                else:
                    joints[-1].offset = off
            elif up == "CHANNELS":
                n = int(need()[0])
                joints[-1].channels = need(n)
            else:
                raise InputError(f"{source}: unexpected token {tok!r} in HIERARCHY")
        except (ValueError, IndexError, StopIteration) as exc:
            raise InputError(f"{source}: malformed HIERARCHY near token {pos} ({exc})") from exc
    if pos >= len(tokens) or not joints:
        raise InputError(f"{source}: no MOTION section or no joints")
    try:
        pos += 1
        assert tokens[pos].rstrip(":").upper() == "FRAMES"
        n_frames = int(tokens[pos + 1])
        assert tokens[pos + 2].upper() == "FRAME" and tokens[pos + 3].rstrip(":").upper() == "TIME"
        frame_time = float(tokens[pos + 4])
        values = np.array(tokens[pos + 5 :], dtype=float)
    except (AssertionError, IndexError, ValueError) as exc:
        raise InputError(f"{source}: malformed MOTION header (expected 'Frames: N' and 'Frame Time: dt')") from exc
    n_ch = sum(len(j.channels) for j in joints)
    if n_frames < 1 or values.size != n_frames * n_ch:
        raise InputError(f"{source}: MOTION holds {values.size} numbers, expected {n_frames} frames x {n_ch} channels")
    return Bvh(joints, frame_time, values.reshape(n_frames, n_ch))


def _rest_world(bvh: Bvh) -> np.ndarray:
    pos = np.zeros((len(bvh.joints), 3))
    for i, j in enumerate(bvh.joints):
        pos[i] = (pos[j.parent] if j.parent >= 0 else 0.0) + j.offset
    return pos


def _world_rotations(bvh: Bvh) -> tuple[list[Rotation], np.ndarray]:
    """World rotation per BVH joint [T] and the root translation [T,3] (file units and axes)."""
    T = len(bvh.motion)
    col = 0
    world: list[Rotation] = []
    root_pos = np.zeros((T, 3))
    for i, j in enumerate(bvh.joints):
        rot_axes = ""
        rot_cols = []
        for c in j.channels:
            cu = c.upper()
            if cu.endswith("POSITION") and i == 0:
                root_pos[:, _AXIS[cu[0]]] = bvh.motion[:, col]
            elif cu.endswith("ROTATION"):
                rot_axes += cu[0]
                rot_cols.append(col)
            col += 1
        if rot_axes:
            local = Rotation.from_euler(rot_axes, bvh.motion[:, rot_cols], degrees=True)  # intrinsic, as listed
        else:
            local = Rotation.from_quat(np.tile([0.0, 0, 0, 1], (T, 1)))
        world.append(world[j.parent] * local if j.parent >= 0 else local)
    if not any(c.upper().endswith("POSITION") for c in bvh.joints[0].channels):
        root_pos[:] = bvh.joints[0].offset
    return world, root_pos


def _snap_axes(fwd: np.ndarray, left: np.ndarray, up: np.ndarray) -> Rotation:
    """The axis-aligned rotation taking the file's (forward, left, up) onto our (x, y, z)."""
    m = np.zeros((3, 3))
    used = set()
    for row, v in enumerate((fwd, left, up)):
        order = np.argsort(-np.abs(v))
        k = next(int(a) for a in order if int(a) not in used)
        used.add(k)
        m[row, k] = np.sign(v[k])
    if np.linalg.det(m) < 0:  # keep it a rotation: trust up and left, derive forward
        m[0] = np.cross(m[1], m[2])
    return Rotation.from_matrix(m)


def _leg_length(rest: np.ndarray, bvh: Bvh, mapping: dict[int, int]) -> float | None:
    inv = {v: k for k, v in mapping.items()}
    hip, knee, ankle = (inv.get(SKELETON.index(n)) for n in ("L_Hip", "L_Knee", "L_Ankle"))
    if None in (hip, knee, ankle):
        return None
    return float(np.linalg.norm(rest[knee] - rest[hip]) + np.linalg.norm(rest[ankle] - rest[knee]))


def load_bvh(path: str | Path, name_map: str | dict[str, str] | None = None, fps: float | None = 30.0, scale: float | None = None) -> MotionClip:
    """A BVH file as a MotionClip on our skeleton (resampled to `fps`; None keeps the file's rate).

    `name_map`: 'ours' | 'cmu' | 'mixamo' | {bvh joint name: our joint name}; by default the
    first built-in map that names the most joints. `scale`: metres per file unit (default:
    detected from the leg length).
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: file not found")
    bvh = parse_bvh(path.read_text(errors="replace"), str(path))
    mapping = _resolve_map(bvh, name_map, path)
    rest = _rest_world(bvh)
    world, root_pos = _world_rotations(bvh)
    # axes from the rest pose: up = hips -> head (or chest), left = right hip -> left hip
    inv = {ours: b for b, ours in mapping.items()}
    hip_l, hip_r = inv.get(SKELETON.index("L_Hip")), inv.get(SKELETON.index("R_Hip"))
    top = next((inv[SKELETON.index(n)] for n in ("Torso", "Spine", "Chest", "Neck", "Head") if SKELETON.index(n) in inv), None)
    if hip_l is None or hip_r is None or top is None or 0 not in inv:
        raise InputError(f"{path}: the name map must cover the hips, both legs' hip joints and the head/neck")
    up = rest[top] - rest[inv[0]]
    left = rest[hip_l] - rest[hip_r]
    W = _snap_axes(np.cross(left, up), left, up)
    leg = _leg_length(rest, bvh, mapping)
    if scale is None:
        ours = np.linalg.norm(SKELETON.offsets[SKELETON.index("L_Knee")]) + np.linalg.norm(SKELETON.offsets[SKELETON.index("L_Ankle")])
        scale = ours / leg if leg else 1.0
    unit = _unit_name(leg)
    world_rot: dict[int, Rotation] = {}
    src_dir: dict[int, np.ndarray | None] = {}
    children: dict[int, list[int]] = {}
    for i, j in enumerate(bvh.joints):
        children.setdefault(j.parent, []).append(i)
    for b, ours_j in mapping.items():
        world_rot[ours_j] = W * world[b] * W.inv()
        src_dir[ours_j] = _bone_direction(bvh, rest, b, ours_j, mapping, children, W)
    T = len(bvh.motion)
    pelvis_axes = (W.apply(up / np.linalg.norm(up)), W.apply(left / np.linalg.norm(left)))
    local = retarget(world_rot, src_dir, pelvis_axes, T)
    root = W.apply(root_pos) * scale
    clip = MotionClip(root, local, fps=1.0 / bvh.frame_time, t0=0.0, meta={"source": path.name, "bvh_unit": unit, "bvh_scale": float(scale)})
    return clip.resample(fps) if fps and abs(fps - clip.fps) > 1e-6 else clip


def _unit_name(leg: float | None) -> str:
    if not leg:
        return "unknown"
    for name, lo, hi in (("m", 0.4, 1.3), ("cm", 40, 130), ("mm", 400, 1300), ("inch", 15, 40)):
        if lo <= leg <= hi:
            return name
    return "unknown"


def _bone_direction(bvh, rest, b, ours_j, mapping, children, W) -> np.ndarray | None:
    """Rest direction (our axes) of BVH joint b's bone towards the BVH joint mapped to our main child."""
    from pacerplus.motion.retarget import _MAIN_CHILD

    want = _MAIN_CHILD.get(SKELETON.names[ours_j])
    target = None
    if want is not None:
        inv = {v: k for k, v in mapping.items()}
        target = inv.get(SKELETON.index(want))
    if target is not None:
        d = rest[target] - rest[b]
    elif want is None:  # a leaf of ours continues the bone that leads to it
        d = bvh.joints[b].offset
    elif children.get(b):
        d = rest[children[b][0]] - rest[b]
    elif bvh.joints[b].end_site is not None:
        d = bvh.joints[b].end_site
    else:
        d = bvh.joints[b].offset
    n = np.linalg.norm(d)
    return W.apply(d / n) if n > 1e-9 else None


def _resolve_map(bvh: Bvh, name_map, path: Path) -> dict[int, int]:
    names = [j.name for j in bvh.joints]
    if isinstance(name_map, dict):
        cands = [{_strip(k): v for k, v in name_map.items()}]
    elif isinstance(name_map, str):
        if name_map not in NAME_MAPS:
            raise InputError(f"{path}: unknown name map {name_map!r}; expected one of {sorted(NAME_MAPS)}")
        cands = [NAME_MAPS[name_map]]
    else:
        cands = [OURS_MAP, CMU_MAP if any(_strip(n) == "lowerback" for n in names) else MIXAMO_MAP]
    best: dict[int, int] = {}
    for m in cands:
        out: dict[int, int] = {}
        for i, n in enumerate(names):
            ours = m.get(_strip(n))
            if ours is not None and ours in SKELETON.names and SKELETON.index(ours) not in out.values():
                out[i] = SKELETON.index(ours)
        if len(out) > len(best):
            best = out
    if len(best) < 6:
        raise InputError(f"{path}: could map only {len(best)} BVH joints to the skeleton; pass a name map")
    return best


# ---------------------------------------------------------------------------------------------
# Writer

_END_SITES = {"L_Toe": (0.06, 0.0, 0.0), "R_Toe": (0.06, 0.0, 0.0), "Head": (0.0, 0.0, 0.12), "L_Hand": (0.0, 0.08, 0.0), "R_Hand": (0.0, -0.08, 0.0)}


def bvh_text(clip: MotionClip) -> str:
    """The clip as BVH text: our skeleton in metres, z up, channels Zrotation Yrotation Xrotation."""
    lines = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        ind = "  " * depth
        kind = "ROOT" if j == 0 else "JOINT"
        lines.append(f"{ind}{kind} {SKELETON.names[j]}")
        lines.append(f"{ind}{{")
        off = SKELETON.offsets[j]
        lines.append(f"{ind}  OFFSET {off[0]:.6f} {off[1]:.6f} {off[2]:.6f}")
        if j == 0:
            lines.append(f"{ind}  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation")
        else:
            lines.append(f"{ind}  CHANNELS 3 Zrotation Yrotation Xrotation")
        kids = SKELETON.children(j)
        for c in kids:
            emit(c, depth + 1)
        if not kids:
            e = _END_SITES.get(SKELETON.names[j], (0.0, 0.0, 0.05))
            lines.extend([f"{ind}  End Site", f"{ind}  {{", f"{ind}    OFFSET {e[0]:.6f} {e[1]:.6f} {e[2]:.6f}", f"{ind}  }}"])
        lines.append(f"{ind}}}")

    emit(0, 0)
    T = clip.num_frames
    order = []
    stack = [0]
    while stack:  # BVH channel order = depth-first as written
        j = stack.pop()
        order.append(j)
        stack.extend(reversed(SKELETON.children(j)))
    euler = to_scipy(clip.local_quat.reshape(-1, 4)).as_euler("ZYX", degrees=True).reshape(T, SKELETON.num_joints, 3)
    lines += ["MOTION", f"Frames: {T}", f"Frame Time: {1.0 / clip.fps:.10f}"]
    for k in range(T):
        vals = list(clip.root_pos[k])
        for j in order:
            vals.extend(euler[k, j])
        lines.append(" ".join(f"{v:.9g}" for v in vals))
    return "\n".join(lines) + "\n"


def write_bvh(clip: MotionClip, path: str | Path) -> Path:
    return write_bytes(path, bvh_text(clip).encode())

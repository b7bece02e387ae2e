"""BVH motion files <-> MotionClip.

Reading (`load_bvh`): parse the file (motion/bvh_parse.py: one `FILE:LINE: what` line for a
malformed file), map its joints onto our 24 by name (motion/bvh_names.py: ours, CMU, Mixamo,
Truebones / Biped, Blender, Daz, or a user map), detect the up axis and the length unit from the
rest pose (each can be overridden), retarget the joints' world rotations onto our skeleton (bone
directions compared at rest, zero-length bones skipped), scale the root to our body and resample
to 30 Hz. Writing (`bvh_text`, `write_bvh`): our skeleton in metres, z up, ZYX Euler channels; it
reads back to the same clip (to the printed precision). docs/motion_formats.md has the details.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from pacerplus.body.skeleton import SKELETON
from pacerplus.core.artefacts import write_bytes
from pacerplus.core.errors import InputError
from pacerplus.core.rotations import to_scipy
from pacerplus.motion.bvh_names import NAME_MAPS, JointMap, read_name_map, resolve_map
from pacerplus.motion.bvh_parse import Bvh, BvhJoint, parse_bvh
from pacerplus.motion.clip import MotionClip
from pacerplus.motion.retarget import _MAIN_CHILD, our_bone_direction, rest_alignment, retarget

__all__ = ["NAME_MAPS", "UNITS", "Bvh", "BvhJoint", "bvh_text", "load_bvh", "parse_bvh", "write_bvh"]

log = logging.getLogger(__name__)

# metres per file unit; "cmu" is the CMU ASF length unit (1/0.45 inch) that cgspeed's conversions keep
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254, "cmu": 0.0254 / 0.45}
UP_AXES = ("x", "y", "z", "-x", "-y", "-z")
_UP_CHAIN = ("Head", "Neck", "Chest", "Spine", "Torso")  # pelvis -> these give the body's up, farthest first
_SIDE_PAIRS = (("L_Hip", "R_Hip"), ("L_Shoulder", "R_Shoulder"), ("L_Thorax", "R_Thorax"), ("L_Knee", "R_Knee"))


def load_bvh(
    path: str | Path,
    name_map: str | dict[str, str | None] | None = None,
    fps: float | None = 30.0,
    scale: float | str | None = None,
    up: str | None = None,
) -> MotionClip:
    """A BVH file as a MotionClip on our skeleton (resampled to `fps`; None keeps the file's rate).

    `name_map`: a built-in map ('ours', 'cmu', 'mixamo', 'truebones', 'blender', 'daz'), a YAML /
    JSON file or a {BVH joint name: our joint name} dict; None tries every built-in map and keeps
    the one naming the most joints. `scale`: the file's length unit, metres per unit or a name in
    UNITS (default: detected from the leg length). `up`: the file's up axis ('y', 'z', '-z', ...;
    default: detected from the rest pose, else the motion). The root is scaled to our body (the
    file's leg length onto ours); meta records the map, what was dropped and filled, the unit,
    the up axis, the file's leg and bone lengths in metres and the root's scale factor.
    """
    path = Path(path)
    src = str(path)
    try:
        text = path.read_text(errors="replace")
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    bvh = parse_bvh(text, src)
    if isinstance(name_map, (str, Path)) and str(name_map).lower().endswith((".yaml", ".yml", ".json")):
        name_map = read_name_map(name_map)
    jm = resolve_map([j.name for j in bvh.joints], name_map, src)
    rest = bvh.rest_positions()
    world, pos = bvh.fk()
    eps = 1e-4 * max(float(np.abs(rest).max()), 1e-9)  # a bone shorter than this has no direction

    length, ours_length, measured = _body_length(rest, jm, eps)
    unit_name, unit_m = _unit(length, scale, src)
    W, up_name, up_from = _world_axes(bvh, rest, pos, jm, up, eps)
    fit = ours_length / (length * unit_m) if length else 1.0

    rest_o = W.apply(rest)
    world_rot = {j: W * world[b] * W.inv() * _alignment(bvh, j, jm, rest_o, eps, W) for j, b in jm.joints.items()}
    for j in world_rot:
        world_rot[j] = _through_dropped(bvh, j, jm, world_rot[j], pos, rest_o, eps, W)
    local = retarget(world_rot, {}, None, bvh.num_frames)
    root = W.apply(pos[:, jm.joints[0]]) * unit_m * fit

    meta = {
        "source": path.name, "bvh_map": jm.name, "bvh_unit": unit_name, "bvh_unit_m": float(unit_m),
        "bvh_up": up_name, "bvh_up_from": up_from, "bvh_scale": float(unit_m * fit),
        "bvh_leg_m": float(length * unit_m) if length and measured == "leg" else None,
        "bvh_bone_lengths_m": _bone_lengths(rest, jm, unit_m), "bvh_dropped": jm.dropped, "bvh_filled": jm.filled,
    }
    _report(src, bvh, jm, meta, measured)
    rate = 1.0 / bvh.frame_time
    if (whole := round(rate)) > 0 and abs(rate - whole) <= 1e-4 * whole:  # Frame Time printed short (0.0333333): 30 Hz
        rate = float(whole)
    clip = MotionClip(root, local, fps=rate, t0=0.0, meta=meta)
    return clip.resample(fps) if fps and abs(fps - clip.fps) > 1e-6 else clip


def _report(src: str, bvh: Bvh, jm: JointMap, meta: dict, measured: str) -> None:
    log.info("%s: %d BVH joints, name map '%s': %d of our 24 joints found", src, len(bvh.joints), jm.name, len(jm.joints))
    if jm.dropped:
        log.info("%s: dropped (not on our skeleton; their rotations still move their children): %s", src, ", ".join(jm.dropped))
    if jm.filled:
        log.info("%s: filled with the rest pose (not in the file): %s", src, ", ".join(jm.filled))
    leg = f"leg {meta['bvh_leg_m']:.3f} m" if meta["bvh_leg_m"] else f"no legs, sized by the {measured}"
    log.info("%s: up %s (%s), unit %s (%.4g m), %s; root scaled x%.4g to our body",
             src, meta["bvh_up"], meta["bvh_up_from"], meta["bvh_unit"], meta["bvh_unit_m"], leg, meta["bvh_scale"])


# ---------------------------------------------------------------------------------------------
# Size and unit


def _dist(rest: np.ndarray, a: int | None, b: int | None) -> float | None:
    return None if a is None or b is None else float(np.linalg.norm(rest[a] - rest[b]))


def _body_length(rest: np.ndarray, jm: JointMap, eps: float) -> tuple[float | None, float, str]:
    """(file length in file units, our matching length in m, what was measured): the legs
    (hip -> knee -> ankle, both sides averaged), else the pelvis -> head / neck distance."""
    ours = SKELETON.rest_positions()
    legs, our_legs = [], []
    for s in ("L_", "R_"):
        hip, knee, ankle = (jm.bvh(s + n) for n in ("Hip", "Knee", "Ankle"))
        a, b = _dist(rest, hip, knee), _dist(rest, knee, ankle)
        if a is not None and b is not None and a + b > eps:
            legs.append(a + b)
            ih, ik, ia = (SKELETON.index(s + n) for n in ("Hip", "Knee", "Ankle"))
            our_legs.append(np.linalg.norm(ours[ik] - ours[ih]) + np.linalg.norm(ours[ia] - ours[ik]))
    if legs:
        return float(np.mean(legs)), float(np.mean(our_legs)), "leg"
    for name in _UP_CHAIN:
        d = _dist(rest, jm.bvh(name), jm.joints[0])
        if d is not None and d > eps:
            return d, float(np.linalg.norm(ours[SKELETON.index(name)])), f"pelvis-{name.lower()} distance"
    return None, 1.0, "nothing (no legs, no spine)"


def _unit(length: float | None, scale: float | str | None, src: str) -> tuple[str, float]:
    """(unit name, metres per unit): the given one, else the unit that makes the body human-sized."""
    if isinstance(scale, str):
        if scale in UNITS:
            return scale, UNITS[scale]
        try:
            scale = float(scale)
        except ValueError:
            raise InputError(f"{src}: unknown BVH scale {scale!r}; expected metres per unit or one of {', '.join(UNITS)}") from None
    if scale is not None:
        if not np.isfinite(scale) or scale <= 0:
            raise InputError(f"{src}: the BVH scale must be > 0 metres per unit (got {scale})")
        return next((n for n, v in UNITS.items() if np.isclose(v, scale, rtol=1e-9)), f"{scale:g} m"), float(scale)
    if not length:
        log.warning("%s: no legs or spine to measure; taking the file's unit as metres (pass a scale if it is not)", src)
        return "m", 1.0
    ours = 0.765  # the SMPL mean leg (hip -> knee -> ankle), m: a typical adult
    name = min(UNITS, key=lambda n: abs(np.log(length * UNITS[n] / ours)))
    return name, UNITS[name]


# ---------------------------------------------------------------------------------------------
# Axes


def _axis(v: np.ndarray) -> tuple[np.ndarray, float]:
    """The signed coordinate axis nearest to v, and how much of v lies along it (0..1)."""
    k = int(np.argmax(np.abs(v)))
    e = np.zeros(3)
    e[k] = np.sign(v[k]) or 1.0
    n = float(np.linalg.norm(v))
    return e, (abs(float(v[k])) / n if n > 0 else 0.0)


def _axis_name(e: np.ndarray) -> str:
    k = int(np.argmax(np.abs(e)))
    return ("+" if e[k] > 0 else "-") + "xyz"[k]


def _parse_up(up: str, src: str) -> np.ndarray:
    u = up.strip().lower().lstrip("+")
    if u not in UP_AXES:
        raise InputError(f"{src}: unknown up axis {up!r}; expected one of auto, {', '.join(UP_AXES)}")
    e = np.zeros(3)
    e["xyz".index(u[-1])] = -1.0 if u.startswith("-") else 1.0
    return e


def _world_axes(bvh: Bvh, rest: np.ndarray, pos: np.ndarray, jm: JointMap, up: str | None, eps: float) -> tuple[Rotation, str, str]:
    """The axis-aligned rotation taking the file's axes onto ours (x forward, y left, z up), the
    file's up axis and where it came from. Up: pelvis -> head at rest when that is clearly along
    an axis, else over the motion; forward: the rest pose's facing (left = right hip -> left hip)."""
    src = bvh.source
    b0 = jm.joints[0]
    top = next((b for n in _UP_CHAIN if (b := jm.bvh(n)) is not None and np.linalg.norm(rest[b] - rest[b0]) > eps), None)
    rest_up, rest_strength = _axis(rest[top] - rest[b0]) if top is not None else (None, 0.0)
    motion_up, motion_strength = None, 0.0
    if top is not None:
        v = pos[:, top] - pos[:, b0]
        n = np.linalg.norm(v, axis=1)
        ok = n > eps
        if ok.any():
            m = (v[ok] / n[ok, None]).mean(0)
            if np.linalg.norm(m) > 0.5:
                motion_up, motion_strength = _axis(m)
    if up is not None and up.strip().lower() != "auto":
        u, how = _parse_up(up, src), "given"
    elif rest_up is not None and rest_strength >= 0.8:
        u, how = rest_up, "rest pose"
    elif motion_up is not None and motion_strength >= 0.7:
        u, how = motion_up, "motion"
    else:
        u, how = np.array([0.0, 1.0, 0.0]), "default"
        log.warning("%s: no clear up axis in the rest pose or the motion; taking +y (pass up=... if it is not)", src)
    if how != "given" and motion_up is not None and motion_strength >= 0.9 and not np.allclose(motion_up, u):
        log.warning("%s: the body's up is %s in the motion but %s at rest; using %s (pass up=... to change)",
                    src, _axis_name(motion_up), _axis_name(u), _axis_name(u))
    use_rest = rest_up is not None and rest_strength >= 0.8 and np.allclose(rest_up, u)
    frame = rest if use_rest else pos[0]
    left = None
    for a, b in _SIDE_PAIRS:
        ia, ib = jm.bvh(a), jm.bvh(b)
        if ia is None or ib is None:
            continue
        v = frame[ia] - frame[ib]
        v = v - (v @ u) * u
        if np.linalg.norm(v) > eps:
            left = _axis(v)[0]
            break
    if left is None:
        left = np.roll(np.abs(u), 1)  # any axis across up
        log.warning("%s: no left/right joints to find the facing; taking %s as left", src, _axis_name(left))
    M = np.stack([np.cross(left, u), left, u])
    return Rotation.from_matrix(M), _axis_name(u), how


# ---------------------------------------------------------------------------------------------
# Rest-pose alignment


def _unit_vec(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _alignment(bvh: Bvh, j: int, jm: JointMap, rest_o: np.ndarray, eps: float, W: Rotation) -> Rotation:
    """The rest rotation taking our joint j's body part onto the BVH joint's (our axes).

    A direction is compared only where the BVH bone has a length: down our main chain to the
    first mapped joint away from this one, for our leaf joints up to a mapped ancestor, else
    towards the BVH joint's own nearest non-coincident descendant or End Site."""
    ours = SKELETON.rest_positions()
    b = jm.joints[j]
    if j == 0:
        return _pelvis_alignment(jm, rest_o, eps)
    name = SKELETON.names[j]
    if (found := _mapped_main_child(j, jm, rest_o, eps)) is not None:
        c, bc = found
        return rest_alignment(_unit_vec(ours[c] - ours[j]), _unit_vec(rest_o[bc] - rest_o[b]))
    if name not in _MAIN_CHILD:  # a leaf of ours: the bone that leads to it
        p = int(SKELETON.parents[j])
        while p >= 0:
            bp = jm.joints.get(p)
            if bp is not None and np.linalg.norm(rest_o[b] - rest_o[bp]) > eps:
                return rest_alignment(_unit_vec(ours[j] - ours[p]), _unit_vec(rest_o[b] - rest_o[bp]))
            p = int(SKELETON.parents[p])
    d = _descendant_direction(bvh, b, rest_o, eps, W)
    return rest_alignment(our_bone_direction(j), d) if d is not None else Rotation.identity()


def _mapped_main_child(j: int, jm: JointMap, rest_o: np.ndarray, eps: float) -> tuple[int, int] | None:
    """(our joint, its BVH joint): the first mapped joint down our main chain from j that is not at j's place at rest."""
    b = jm.joints[j]
    c = _MAIN_CHILD.get(SKELETON.names[j])
    while c is not None:
        bc = jm.bvh(c)
        if bc is not None and np.linalg.norm(rest_o[bc] - rest_o[b]) > eps:
            return SKELETON.index(c), bc
        c = _MAIN_CHILD.get(c)
    return None


def _through_dropped(bvh: Bvh, j: int, jm: JointMap, rot: Rotation, pos: np.ndarray, rest_o: np.ndarray, eps: float,
                     W: Rotation) -> Rotation:
    """Our joint j's world rotation swung (per frame, the smallest turn) so that its bone points at its
    mapped main child where the file's does, when dropped joints lie between the two in the file
    (CMU's Neck1, LeftFingerBase, Blender's spine.005): their rotations bend that bone too."""
    found = _mapped_main_child(j, jm, rest_o, eps) if j else None
    if found is None or bvh.joints[found[1]].parent == jm.joints[j]:
        return rot
    c, bc = found
    ours = SKELETON.rest_positions()
    have = rot.apply(np.tile(_unit_vec(ours[c] - ours[j]), (len(rot), 1)))
    want = W.apply(pos[:, bc] - pos[:, jm.joints[j]])
    n = np.linalg.norm(want, axis=1)
    want = np.where(n[:, None] > eps, want / np.maximum(n, eps)[:, None], have)  # a bone folded to nothing: leave it
    axis = np.cross(have, want)
    s, cos = np.linalg.norm(axis, axis=1), np.einsum("ij,ij->i", have, want)
    flip = (s < 1e-9) & (cos < 0)  # turned right round: about any axis across the bone
    if flip.any():
        side = np.cross(have[flip], np.eye(3)[np.argmin(np.abs(have[flip]), axis=1)])
        axis[flip], s[flip] = side, np.linalg.norm(side, axis=1)
    angle = np.arctan2(np.linalg.norm(np.cross(have, want), axis=1), cos)
    angle[flip] = np.pi
    return Rotation.from_rotvec(axis / np.maximum(s, 1e-300)[:, None] * angle[:, None]) * rot


def _descendant_direction(bvh: Bvh, b: int, rest_o: np.ndarray, eps: float, W: Rotation) -> np.ndarray | None:
    """Unit direction (our axes) from BVH joint b to its first descendant (depth first) or End Site that is not at b."""
    children: dict[int, list[int]] = {}
    for i, jt in enumerate(bvh.joints):
        children.setdefault(jt.parent, []).append(i)
    stack = [b]
    while stack:
        i = stack.pop(0)
        if i != b and np.linalg.norm(rest_o[i] - rest_o[b]) > eps:
            return _unit_vec(rest_o[i] - rest_o[b])
        end = bvh.joints[i].end_site
        if end is not None:
            d = rest_o[i] + W.apply(end) - rest_o[b]
            if np.linalg.norm(d) > eps:
                return _unit_vec(d)
        stack = children.get(i, []) + stack
    return None


def _pelvis_alignment(jm: JointMap, rest_o: np.ndarray, eps: float) -> Rotation:
    """Our pelvis' (up, left) at rest onto the BVH's: up towards the nearest spine joint away from
    the pelvis, left from the right hip to the left hip (or shoulders)."""
    ours = SKELETON.rest_positions()
    b0 = jm.joints[0]
    up = next(((rest_o[b] - rest_o[b0], ours[SKELETON.index(n)]) for n in reversed(_UP_CHAIN)
               if (b := jm.bvh(n)) is not None and np.linalg.norm(rest_o[b] - rest_o[b0]) > eps), None)
    left = None
    for a, c in _SIDE_PAIRS:
        ia, ic = jm.bvh(a), jm.bvh(c)
        if ia is not None and ic is not None and np.linalg.norm(rest_o[ia] - rest_o[ic]) > eps:
            left = (rest_o[ia] - rest_o[ic], ours[SKELETON.index(a)] - ours[SKELETON.index(c)])
            break
    if up is not None and left is not None and np.linalg.norm(np.cross(_unit_vec(up[0]), _unit_vec(left[0]))) > 1e-3:
        src = np.stack([_unit_vec(up[0]), _unit_vec(left[0])])
        dst = np.stack([_unit_vec(up[1]), _unit_vec(left[1])])
        if np.allclose(src, dst, atol=1e-12):
            return Rotation.identity()
        rot, _ = Rotation.align_vectors(src, dst, weights=[np.inf, 1.0])
        return rot
    for pair in (up, left):
        if pair is not None:
            return rest_alignment(_unit_vec(pair[1]), _unit_vec(pair[0]))
    return Rotation.identity()


def _bone_lengths(rest: np.ndarray, jm: JointMap, unit_m: float) -> dict[str, float]:
    """Our joint -> the file's length (m) from the nearest mapped ancestor joint to it."""
    out = {}
    for j, b in jm.joints.items():
        p = int(SKELETON.parents[j])
        while p >= 0 and p not in jm.joints:
            p = int(SKELETON.parents[p])
        if p >= 0:
            out[SKELETON.names[j]] = round(float(np.linalg.norm(rest[b] - rest[jm.joints[p]]) * unit_m), 6)
    return out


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

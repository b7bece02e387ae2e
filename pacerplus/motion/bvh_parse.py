"""BVH text -> hierarchy + channel values, and the skeleton's forward kinematics in the file's units and axes.

Every malformed file gets one `InputError` line `FILE:LINE: what is wrong`. A `Frames:` header that
disagrees with the number of data lines is only a warning: the data lines are read.
Conventions (as Blender and three.js read BVH): rotation channels compose intrinsically in the
order listed (R = R_c1 R_c2 ...), degrees; a joint's position channels replace the components of
its OFFSET they name; a joint without channels keeps its OFFSET and the identity rotation.
"""

from __future__ import annotations

import logging
import math
import re
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from pacerplus.core.errors import InputError

log = logging.getLogger(__name__)

_CHANNEL = re.compile(r"^([XYZ])(position|rotation)$", re.IGNORECASE)
_AXIS = {"X": 0, "Y": 1, "Z": 2}
_KEYWORDS = "ROOT, JOINT, End Site, OFFSET, CHANNELS, '{' or '}'"


@dataclass
class BvhJoint:
    name: str
    parent: int  # -1 for the root
    offset: np.ndarray  # [3] position in the parent's frame at rest (file units)
    channels: list[str] = field(default_factory=list)  # as written, e.g. ["Xposition", ..., "Zrotation"]
    end_site: np.ndarray | None = None  # the End Site's OFFSET, where the joint has one
    line: int = 0  # line of its ROOT / JOINT keyword


@dataclass
class Bvh:
    joints: list[BvhJoint]
    frame_time: float  # seconds
    motion: np.ndarray  # [T, n_channels], the channels of all joints in hierarchy order
    source: str = "bvh"

    def index(self, name: str) -> int:
        return [j.name for j in self.joints].index(name)

    @property
    def num_frames(self) -> int:
        return int(self.motion.shape[0])

    def columns(self) -> list[tuple[int, int, str, int]]:
        """(joint, column, 'position'|'rotation', axis 0..2) for every channel, in column order."""
        out, col = [], 0
        for i, j in enumerate(self.joints):
            for c in j.channels:
                m = _CHANNEL.match(c)
                out.append((i, col, m.group(2).lower(), _AXIS[m.group(1).upper()]))
                col += 1
        return out

    def rest_offsets(self) -> np.ndarray:
        """[J,3] offsets of the rest pose: OFFSET, or where it is zero and the joint has position
        channels (non-root joints that carry their bone in the channels), the channels' mean."""
        off = np.array([j.offset for j in self.joints], float)
        for i, col, kind, axis in self.columns():
            if kind == "position" and i > 0 and not np.any(self.joints[i].offset):
                off[i, axis] = float(self.motion[:, col].mean())
        return off

    def rest_positions(self) -> np.ndarray:
        """[J,3] joint positions at rest relative to the root's OFFSET (file units and axes)."""
        off = self.rest_offsets()
        pos = np.zeros_like(off)
        for i, j in enumerate(self.joints):
            pos[i] = pos[j.parent] + off[i] if j.parent >= 0 else 0.0
        return pos

    def fk(self) -> tuple[list[Rotation], np.ndarray]:
        """World rotation per joint (each [T]) and world positions [T,J,3], file units and axes."""
        T, J = self.num_frames, len(self.joints)
        trans = np.repeat(np.array([j.offset for j in self.joints], float)[None], T, axis=0)  # [T,J,3]
        rot_cols: list[list[tuple[int, int]]] = [[] for _ in range(J)]
        for i, col, kind, axis in self.columns():
            if kind == "position":
                trans[:, i, axis] = self.motion[:, col]
            else:
                rot_cols[i].append((col, axis))
        world: list[Rotation] = []
        pos = np.empty((T, J, 3))
        for i, j in enumerate(self.joints):
            local = _local_rotation(self.motion, rot_cols[i], T)
            if j.parent < 0:
                world.append(local)
                pos[:, i] = trans[:, i]
            else:
                world.append(world[j.parent] * local)
                pos[:, i] = pos[:, j.parent] + world[j.parent].apply(trans[:, i])
        return world, pos


def _local_rotation(motion: np.ndarray, cols: list[tuple[int, int]], T: int) -> Rotation:
    if not cols:
        return Rotation.from_quat(np.tile([0.0, 0.0, 0.0, 1.0], (T, 1)))
    axes = "".join("XYZ"[a] for _, a in cols)
    angles = motion[:, [c for c, _ in cols]]
    if len(cols) <= 3 and all(axes[k] != axes[k + 1] for k in range(len(axes) - 1)):
        return Rotation.from_euler(axes, angles, degrees=True)  # upper case = intrinsic, as listed
    rot = Rotation.from_euler(axes[0], angles[:, 0], degrees=True)
    for k in range(1, len(cols)):
        rot = rot * Rotation.from_euler(axes[k], angles[:, k], degrees=True)
    return rot


# ---------------------------------------------------------------------------------------------
# Parsing


def _number(tok: str, where: str, what: str) -> float:
    try:
        v = float(tok)
    except ValueError:
        raise InputError(f"{where}: {what} {tok!r} is not a number") from None
    if not math.isfinite(v):
        raise InputError(f"{where}: {what} {tok!r} is not a finite number")
    return v


def parse_bvh(text: str, source: str = "bvh") -> Bvh:
    """The hierarchy and motion of a BVH text; `source` names the file in messages."""
    lines = text.lstrip("\ufeff").splitlines()
    tokens: list[tuple[str, int]] = []
    for n, line in enumerate(lines, 1):  # up to MOTION: the motion lines are _parse_motion's, read once
        words = line.split()
        tokens.extend((tok, n) for tok in words)
        if any(w.upper() == "MOTION" for w in words):
            break
    if not tokens:
        raise InputError(f"{source}:1: empty file (expected a BVH file starting with HIERARCHY)")
    if tokens[0][0].upper() != "HIERARCHY":
        raise InputError(f"{source}:{tokens[0][1]}: not a BVH file: expected 'HIERARCHY', found {tokens[0][0][:40]!r}")
    joints, motion_line = _parse_hierarchy(tokens, source)
    return _parse_motion(lines, motion_line, joints, source)


def _same_line(tokens: list[tuple[str, int]], k: int) -> list[str]:
    """The tokens after token k on its line."""
    out, line = [], tokens[k][1]
    for tok, ln in tokens[k + 1 :]:
        if ln != line:
            break
        out.append(tok)
    return out


def _parse_hierarchy(tokens: list[tuple[str, int]], source: str) -> tuple[list[BvhJoint], int]:
    joints: list[BvhJoint] = []
    # open blocks: (joint index or -1 for an End Site, owner joint, line of its keyword)
    stack: list[tuple[int, int, int]] = []
    expect_brace: tuple[str, int, int, int] | None = None  # (what, index, owner, line) awaiting '{'
    has_offset: set[int] = set()
    root_closed = False
    k = 1
    n = len(tokens)
    while k < n:
        tok, line = tokens[k]
        up = tok.upper()
        at = f"{source}:{line}"
        if up == "MOTION":
            _check_hierarchy_closed(joints, stack, expect_brace, at, "is not closed before MOTION")
            return joints, line
        if expect_brace is not None:
            if tok != "{":
                raise InputError(f"{at}: missing '{{' after {expect_brace[0]} (line {expect_brace[3]}), found {tok!r}")
            what, idx, owner, opened = expect_brace
            stack.append((idx, owner, opened))
            expect_brace = None
            k += 1
            continue
        if up in ("ROOT", "JOINT"):
            rest = _same_line(tokens, k)
            brace = bool(rest) and rest[-1] == "{"
            name_toks = rest[:-1] if brace else rest
            if not name_toks:
                raise InputError(f"{at}: {up} without a name")
            name = " ".join(name_toks)
            if up == "ROOT":
                if joints:
                    raise InputError(f"{at}: a second ROOT {name!r}; only one skeleton per file is read")
                parent = -1
            else:
                if not joints or root_closed:
                    raise InputError(f"{at}: JOINT {name!r} outside the ROOT block (no ROOT before it)")
                if not stack or stack[-1][0] < 0:
                    raise InputError(f"{at}: JOINT {name!r} inside an End Site")
                parent = stack[-1][0]
            joints.append(BvhJoint(name, parent, np.zeros(3), line=line))
            expect_brace = (f"{up} {name}", len(joints) - 1, parent, line)
            k += 1 + len(rest) - (1 if brace else 0)
            continue
        if up == "END":
            if k + 1 >= n or tokens[k + 1][0].upper() != "SITE":
                raise InputError(f"{at}: 'End' must be followed by 'Site'")
            if not stack or stack[-1][0] < 0:
                raise InputError(f"{at}: End Site outside a joint")
            owner = stack[-1][0]
            expect_brace = ("End Site", -1, owner, line)
            k += 2
            continue
        if tok == "{":
            raise InputError(f"{at}: '{{' without a ROOT, JOINT or End Site before it")
        if tok == "}":
            if not stack:
                raise InputError(f"{at}: '}}' without a matching '{{'")
            idx, owner, opened = stack.pop()
            if idx >= 0 and idx not in has_offset:
                raise InputError(f"{source}:{opened}: JOINT {joints[idx].name} has no OFFSET")
            if not stack:
                root_closed = True
            k += 1
            continue
        if up == "OFFSET":
            if not stack:
                raise InputError(f"{at}: OFFSET outside a joint")
            vals = _same_line(tokens, k)[:3]
            if len(vals) < 3:
                raise InputError(f"{at}: OFFSET needs 3 numbers, found {len(vals)}")
            off = np.array([_number(v, at, "OFFSET value") for v in vals])
            idx, owner, _ = stack[-1]
            if idx >= 0:
                joints[idx].offset = off
                has_offset.add(idx)
            else:
                joints[owner].end_site = off
            k += 4
            continue
        if up == "CHANNELS":
            if not stack or stack[-1][0] < 0:
                raise InputError(f"{at}: CHANNELS outside a joint (an End Site has no channels)")
            idx = stack[-1][0]
            if joints[idx].channels:
                raise InputError(f"{at}: a second CHANNELS line for {joints[idx].name}")
            if k + 1 >= n or tokens[k + 1][1] != line:
                raise InputError(f"{at}: CHANNELS needs a count and channel names")
            count_tok = tokens[k + 1][0]
            if not count_tok.isdigit():
                raise InputError(f"{at}: CHANNELS count {count_tok!r} is not a whole number")
            count = int(count_tok)
            names = _same_line(tokens, k + 1)
            bad = next((t for t in names if not _CHANNEL.match(t)), None)
            if bad is not None:
                raise InputError(f"{at}: {bad[:40]!r} is not a channel name (expected X/Y/Z + position/rotation)")
            j = k + 2 + len(names)
            while len(names) < count and j < n and _CHANNEL.match(tokens[j][0]):  # names continued on the next line
                names.append(tokens[j][0])
                j += 1
            if len(names) != count:
                raise InputError(f"{at}: CHANNELS says {count} but lists {len(names)} channel names")
            keys = [c.lower() for c in names]
            if len(set(keys)) != len(keys):
                raise InputError(f"{at}: CHANNELS lists a channel twice ({' '.join(names)})")
            joints[idx].channels = names
            k = j
            continue
        raise InputError(f"{at}: unknown keyword {tok[:40]!r} in HIERARCHY (expected {_KEYWORDS})")
    at = f"{source}:{tokens[-1][1]}"
    _check_hierarchy_closed(joints, stack, expect_brace, at, "is never closed")
    raise InputError(f"{at}: no MOTION section after the HIERARCHY")


def _check_hierarchy_closed(joints: list[BvhJoint], stack: list[tuple[int, int, int]],
                            expect_brace: tuple[str, int, int, int] | None, at: str, unclosed: str) -> None:
    """Where the HIERARCHY ends (at MOTION or the file's end): no '{' pending, every block closed, a ROOT."""
    if expect_brace is not None:
        raise InputError(f"{at}: missing '{{' after {expect_brace[0]} (line {expect_brace[3]})")
    if stack:
        idx, owner, opened = stack[-1]
        what = f"JOINT {joints[idx].name}" if idx >= 0 else f"the End Site of {joints[owner].name}"
        raise InputError(f"{at}: missing '}}': {what} opened at line {opened} {unclosed}")
    if not joints:
        raise InputError(f"{at}: no ROOT joint in HIERARCHY")


_FRAMES = re.compile(r"^\s*frames\s*:?\s*(\S*)\s*$", re.IGNORECASE)
_FRAME_TIME = re.compile(r"^\s*frame\s+time\s*:?\s*(\S*)\s*$", re.IGNORECASE)


def _parse_motion(lines: list[str], motion_line: int, joints: list[BvhJoint], source: str) -> Bvh:
    start = motion_line - 1
    words = lines[start].split()
    after = words[[w.upper() for w in words].index("MOTION") + 1 :]
    if after:
        raise InputError(f"{source}:{motion_line}: unexpected {after[0][:40]!r} after MOTION")
    body = [(i + 1, l) for i, l in enumerate(lines[start + 1 :], start + 1) if l.strip()]
    if not body or not (m := _FRAMES.match(body[0][1])):
        at = body[0][0] if body else motion_line
        raise InputError(f"{source}:{at}: expected 'Frames: N' after MOTION")
    frames_line, frames_tok = body[0][0], m.group(1)
    if not frames_tok.isdigit():
        raise InputError(f"{source}:{frames_line}: Frames value {frames_tok!r} is not a whole number")
    n_header = int(frames_tok)
    if len(body) < 2 or not (m := _FRAME_TIME.match(body[1][1])):
        at = body[1][0] if len(body) > 1 else frames_line
        raise InputError(f"{source}:{at}: expected 'Frame Time: SECONDS' after the Frames line")
    dt_line = body[1][0]
    dt = _number(m.group(1), f"{source}:{dt_line}", "Frame Time")
    if dt <= 0:
        raise InputError(f"{source}:{dt_line}: Frame Time must be > 0 seconds (got {m.group(1)})")
    n_ch = sum(len(j.channels) for j in joints)
    if n_ch == 0:
        raise InputError(f"{source}:{frames_line}: the HIERARCHY declares no CHANNELS, so there is no motion to read")
    data = body[2:]
    if not data:
        raise InputError(f"{source}:{dt_line}: MOTION has no frames (the header says Frames: {n_header})")
    values = np.empty((len(data), n_ch))  # filled line by line: no list of every value as a string
    for r, (ln, text) in enumerate(data):
        vals = text.split()
        if len(vals) != n_ch:
            raise InputError(f"{source}:{ln}: motion line has {len(vals)} values, expected {n_ch} (the CHANNELS of the HIERARCHY)")
        try:
            values[r] = vals
        except ValueError:
            ok = False
        else:
            ok = bool(np.isfinite(values[r]).all())
        if not ok:
            for v in vals:
                _number(v, f"{source}:{ln}", "value")
    if len(data) != n_header:
        log.warning("%s:%d: the header says Frames: %d but %d motion lines follow; reading the %d lines",
                    source, frames_line, n_header, len(data), len(data))
    return Bvh(joints, dt, values, source)

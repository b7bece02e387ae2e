"""MotionClip -> animated glTF 2.0 binary (.glb) through pygltflib, and the animation read back.

The model is rigid: one node per skeleton joint (Pelvis the root, each joint's rest offset its
translation), each carrying its collision shape from the skeleton yaml (capsule, box or sphere, in
the joint's frame) as a mesh; one animation moves the Pelvis (translation + rotation) and turns
every joint (rotation), LINEAR, one key per frame, times from 0 s.

Frames: glTF is y up, metres. Our world (x forward, y left, z up) sits under one parent node,
`world`, whose rotation (-90 degrees about x) takes z up to y up and whose translation is the
first frame's Pelvis xy (`ANCHOR`, kept in double precision in the JSON), so the float32 keys
hold positions near the origin. Quaternions are written x, y, z, w (glTF's order).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pygltflib as gl

from pacerplus import __version__
from pacerplus.core.artefacts import write_bytes
from pacerplus.core.errors import InputError
from pacerplus.motion.clip import MotionClip
from pacerplus.body.skeleton import SKELETON

WORLD_NODE = "world"
# z up (ours) -> y up (glTF): -90 degrees about x; (x, y, z) -> (x, z, -y)
Z_UP_TO_Y_UP = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
Z_UP_TO_Y_UP_XYZW = (-np.sqrt(0.5), 0.0, 0.0, np.sqrt(0.5))
_COLOURS = {"L_": (0.20, 0.45, 0.85, 1.0), "R_": (0.85, 0.30, 0.25, 1.0), "": (0.75, 0.75, 0.72, 1.0)}
_SEGMENTS, _RINGS = 16, 4  # around and per hemisphere of a capsule / sphere


# ---------------------------------------------------------------------------------------------
# Geometry: each joint's collision shape as a triangle mesh in the joint's frame


def _capsule(p1: np.ndarray, p2: np.ndarray, r: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(positions [V,3], normals [V,3], triangles [F,3]) of a capsule from p1 to p2 (a sphere when they meet)."""
    p1, p2 = np.asarray(p1, float), np.asarray(p2, float)
    axis = p2 - p1
    h = np.linalg.norm(axis) / 2
    z = axis / (2 * h) if h > 1e-9 else np.array([0.0, 0, 1])
    x = np.cross(z, [1.0, 0, 0] if abs(z[0]) < 0.9 else [0, 1.0, 0])
    x /= np.linalg.norm(x)
    frame = np.stack([x, np.cross(z, x), z], axis=1)  # columns: the capsule's x, y, z in the joint frame
    theta = 2 * np.pi * np.arange(_SEGMENTS) / _SEGMENTS
    phis = np.pi / 2 * np.arange(1, _RINGS) / _RINGS  # strictly between equator and pole
    rings = [(-h, -p) for p in phis[::-1]] + [(-h, 0.0)] + ([(h, 0.0)] if h > 1e-9 else []) + [(h, p) for p in phis]
    pos, nrm = [(0, 0, -h - r)], [(0, 0, -1.0)]
    for shift, phi in rings:
        for t in theta:
            n = (np.cos(phi) * np.cos(t), np.cos(phi) * np.sin(t), np.sin(phi))
            nrm.append(n)
            pos.append((r * n[0], r * n[1], shift + r * n[2]))
    pos.append((0, 0, h + r))
    nrm.append((0, 0, 1.0))
    S, top = _SEGMENTS, len(pos) - 1
    tris = [(0, 1 + (j + 1) % S, 1 + j) for j in range(S)]
    for i in range(len(rings) - 1):
        a, b = 1 + i * S, 1 + (i + 1) * S
        for j in range(S):
            k = (j + 1) % S
            tris += [(a + j, a + k, b + k), (a + j, b + k, b + j)]
    last = 1 + (len(rings) - 1) * S
    tris += [(last + j, last + (j + 1) % S, top) for j in range(S)]
    centre = (p1 + p2) / 2
    return np.asarray(pos) @ frame.T + centre, np.asarray(nrm) @ frame.T, np.asarray(tris)


def _box(centre: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A box as 6 flat quads (24 vertices with face normals)."""
    pos, nrm, tris = [], [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, v = [a for a in range(3) if a != axis]
            n = np.zeros(3)
            n[axis] = sign
            base = len(pos)
            for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = n.copy()
                p[u], p[v] = su, sv
                pos.append(np.asarray(centre) + p * half)
                nrm.append(n)
            tris += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    return np.asarray(pos), np.asarray(nrm), np.asarray(tris)


def joint_mesh(j: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint j's collision shape (skeleton yaml `geom`) as (positions, normals, triangles) in its frame,
    triangles wound counter-clockwise seen from outside."""
    g = SKELETON.geoms[j]
    if "capsule" in g:
        c = np.asarray(g["capsule"], float)
        pos, nrm, tris = _capsule(c[:3], c[3:], float(g["r"]))
    elif "box" in g:
        pos, nrm, tris = _box(np.asarray(g["box"]["pos"], float), np.asarray(g["box"]["size"], float))
    else:
        pos, nrm, tris = _capsule(np.zeros(3), np.zeros(3), float(g["sphere"]))
    a, b, c = pos[tris[:, 0]], pos[tris[:, 1]], pos[tris[:, 2]]
    outward = np.einsum("ij,ij->i", np.cross(b - a, c - a), nrm[tris].sum(axis=1)) < 0
    tris[outward] = tris[outward][:, ::-1]
    return pos, nrm, tris


# ---------------------------------------------------------------------------------------------
# Writer


class _Blob:
    """The binary chunk: each array 4-byte aligned in its own buffer view."""

    def __init__(self, gltf: gl.GLTF2) -> None:
        self.gltf, self.data = gltf, bytearray()

    def add(self, array: np.ndarray, kind: str, component: int, target: int | None = None,
            bounds: bool = False) -> int:
        raw = np.ascontiguousarray(array).tobytes()
        self.gltf.bufferViews.append(gl.BufferView(buffer=0, byteOffset=len(self.data), byteLength=len(raw), target=target))
        self.data += raw + b"\0" * (-len(raw) % 4)
        flat = np.asarray(array).reshape(len(array), -1)
        acc = gl.Accessor(bufferView=len(self.gltf.bufferViews) - 1, componentType=component, count=len(array), type=kind)
        if bounds:
            acc.min, acc.max = [float(v) for v in flat.min(axis=0)], [float(v) for v in flat.max(axis=0)]
        self.gltf.accessors.append(acc)
        return len(self.gltf.accessors) - 1


def _xyzw(q_wxyz: np.ndarray) -> np.ndarray:
    q = np.asarray(q_wxyz, float)[..., [1, 2, 3, 0]]
    return (q / np.linalg.norm(q, axis=-1, keepdims=True)).astype(np.float32)


def glb_bytes(clip: MotionClip, name: str = "pedestrian", extras: dict[str, Any] | None = None) -> bytes:
    """The clip as an animated rigid-body model (.glb bytes); `extras` go into the scene's extras."""
    gltf = gl.GLTF2(asset=gl.Asset(version="2.0", generator=f"pacerplus {__version__} (pygltflib)"))
    blob = _Blob(gltf)
    gltf.materials = [gl.Material(name=f"side{k or '_centre'}", doubleSided=False,
                                  pbrMetallicRoughness=gl.PbrMetallicRoughness(baseColorFactor=list(c), metallicFactor=0.0,
                                                                               roughnessFactor=0.8))
                      for k, c in _COLOURS.items()]
    anchor = np.array([clip.root_pos[0, 0], clip.root_pos[0, 1], 0.0])
    gltf.nodes.append(gl.Node(name=WORLD_NODE, rotation=list(Z_UP_TO_Y_UP_XYZW),
                              translation=[float(v) for v in Z_UP_TO_Y_UP @ anchor], children=[1],
                              extras={"anchor": [float(v) for v in anchor], "frame": "pacerplus world, z up, m"}))
    rot = _xyzw(clip.local_quat)  # [T, 24, 4]
    for j, joint in enumerate(SKELETON.names):
        pos, nrm, tris = joint_mesh(j)
        material = next(k for k, key in enumerate(_COLOURS) if joint.startswith(key))
        prim = gl.Primitive(
            attributes=gl.Attributes(POSITION=blob.add(pos.astype(np.float32), gl.VEC3, gl.FLOAT, gl.ARRAY_BUFFER, True),
                                     NORMAL=blob.add(nrm.astype(np.float32), gl.VEC3, gl.FLOAT, gl.ARRAY_BUFFER)),
            indices=blob.add(tris.reshape(-1).astype(np.uint16), gl.SCALAR, gl.UNSIGNED_SHORT, gl.ELEMENT_ARRAY_BUFFER, True),
            material=material)
        gltf.meshes.append(gl.Mesh(name=joint, primitives=[prim]))
        offset = clip.root_pos[0] - anchor if j == 0 else SKELETON.offsets[j]
        gltf.nodes.append(gl.Node(name=joint, mesh=j, translation=[float(v) for v in offset],
                                  rotation=[float(v) for v in rot[0, j]],
                                  children=[c + 1 for c in SKELETON.children(j)]))
    times = (np.arange(clip.num_frames) / clip.fps).astype(np.float32)
    t_acc = blob.add(times, gl.SCALAR, gl.FLOAT, bounds=True)  # samplers' input: min / max required
    samplers = [gl.AnimationSampler(input=t_acc, output=blob.add((clip.root_pos - anchor).astype(np.float32), gl.VEC3, gl.FLOAT),
                                    interpolation=gl.ANIM_LINEAR)]
    channels = [gl.AnimationChannel(sampler=0, target=gl.AnimationChannelTarget(node=1, path="translation"))]
    for j in range(SKELETON.num_joints):
        samplers.append(gl.AnimationSampler(input=t_acc, output=blob.add(rot[:, j], gl.VEC4, gl.FLOAT), interpolation=gl.ANIM_LINEAR))
        channels.append(gl.AnimationChannel(sampler=len(samplers) - 1, target=gl.AnimationChannelTarget(node=j + 1, path="rotation")))
    gltf.animations = [gl.Animation(name=name, samplers=samplers, channels=channels,
                                    extras={"fps": float(clip.fps), "t0": float(clip.t0)})]
    gltf.scenes = [gl.Scene(name=name, nodes=[0], extras=dict(extras or {}))]
    gltf.scene = 0
    gltf.buffers = [gl.Buffer(byteLength=len(blob.data))]
    gltf.set_binary_blob(bytes(blob.data))
    return b"".join(gltf.save_to_bytes())


def write_glb(clip: MotionClip, path: str | Path, name: str = "pedestrian", extras: dict[str, Any] | None = None) -> Path:
    """Write `glb_bytes` atomically."""
    return write_bytes(path, glb_bytes(clip, name, extras))


# ---------------------------------------------------------------------------------------------
# Reader (what a viewer does with the file: evaluate the node tree at each key)


@dataclass(frozen=True)
class GlbAnimation:
    times: np.ndarray  # [T] key times (s, from 0)
    names: tuple[str, ...]  # the animated nodes under WORLD_NODE, in node order
    positions: np.ndarray  # [T, N, 3] each node's origin in our world frame (z up, m)
    extras: dict[str, Any]  # the scene's extras


def _accessor(gltf: gl.GLTF2, blob: bytes, index: int) -> np.ndarray:
    acc = gltf.accessors[index]
    view = gltf.bufferViews[acc.bufferView]
    dtype = {gl.FLOAT: np.float32, gl.UNSIGNED_SHORT: np.uint16, gl.UNSIGNED_INT: np.uint32}[acc.componentType]
    width = {gl.SCALAR: 1, gl.VEC3: 3, gl.VEC4: 4}[acc.type]
    start = (view.byteOffset or 0) + (acc.byteOffset or 0)
    out = np.frombuffer(blob, dtype=dtype, count=acc.count * width, offset=start)
    return out.reshape(acc.count, width) if width > 1 else out


def _matrix(t: np.ndarray, q_xyzw: np.ndarray) -> np.ndarray:
    x, y, z, w = q_xyzw
    m = np.eye(4)
    m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    m[:3, 3] = t
    return m


def read_glb(path: str | Path) -> GlbAnimation:
    """Node origins of a .glb's first animation at each key, in our z-up world frame (one line on a bad file)."""
    path = Path(path)
    try:
        gltf = gl.GLTF2.load_binary(str(path))
        blob = gltf.binary_blob()
    except Exception as exc:  # pygltflib raises assorted errors on a damaged file
        raise InputError(f"{path}: not a readable .glb ({type(exc).__name__}: {exc})") from exc
    if not gltf.animations or blob is None:
        raise InputError(f"{path}: no animation (or no binary chunk) in the .glb")
    anim = gltf.animations[0]
    keys: dict[tuple[int, str], np.ndarray] = {}
    times = None
    for ch in anim.channels:
        sampler = anim.samplers[ch.sampler]
        t = _accessor(gltf, blob, sampler.input).astype(float)
        if times is not None and not np.array_equal(t, times):
            raise InputError(f"{path}: channels with different key times")
        times = t
        keys[(ch.target.node, ch.target.path)] = _accessor(gltf, blob, sampler.output).astype(float)
    order: list[int] = []
    parent_of: dict[int, int] = {}
    stack = list(gltf.scenes[gltf.scene or 0].nodes)
    while stack:
        n = stack.pop(0)
        order.append(n)
        for c in gltf.nodes[n].children or []:
            parent_of[c] = n
            stack.append(c)
    world = np.linalg.inv(np.block([[Z_UP_TO_Y_UP, np.zeros((3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]]))
    animated = [n for n in order if gltf.nodes[n].name != WORLD_NODE]
    pos = np.empty((len(times), len(animated), 3))
    T = len(times)
    trs = {n: (keys.get((n, "translation"), np.tile(gltf.nodes[n].translation or [0.0, 0, 0], (T, 1))),
               keys.get((n, "rotation"), np.tile(gltf.nodes[n].rotation or [0.0, 0, 0, 1], (T, 1)))) for n in order}
    for k in range(T):
        mats: dict[int, np.ndarray] = {}
        for n in order:
            local = _matrix(trs[n][0][k], trs[n][1][k])
            mats[n] = mats[parent_of[n]] @ local if n in parent_of else local
        pos[k] = [(world @ mats[n])[:3, 3] for n in animated]
    extras = gltf.scenes[gltf.scene or 0].extras or {}
    return GlbAnimation(times, tuple(gltf.nodes[n].name for n in animated), pos, dict(extras))

"""The reference corpus the teacher tracks: every item rebuilt deterministically from (seed, index).

An item is a small JSON-able description (`CorpusItem`): the motion source (a procedural
`PedestrianSpec`, or a shipped DeepMimic clip with a yaw and a crop), the terrain (flat, a curb
or a ramp, by parameters), the time window, the mask (kind and hidden windows in seconds) and the
perceived-style corruption (its sizes; the noise itself is drawn from the item's seed).
`build_reference(item)` turns it into what the simulate stage gets: the reference clip, the
[T, 24] mask and the terrain. Item i depends on (seed, i) only, so a larger `items` count adds
items without changing the earlier ones.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from scipy.ndimage import gaussian_filter1d

from pacerplus.core.heightgrid import HeightGrid
from pacerplus.motion.clip import MotionClip
from pacerplus.motion.deepmimic import load_deepmimic, shipped_clips
from pacerplus.motion.procedural import PedestrianSpec, generate
from pacerplus.core.rotations import from_rotvec, quat_mul
from pacerplus.body.skeleton import SKELETON

FPS = 30.0
GESTURE_NAMES = ("wave_left", "wave_right", "phone_call_left", "phone_call_right", "point_left", "point_right",
                 "carry_bag_left", "carry_bag_right", "hands_in_pockets", "check_phone", "look_around")
LEGS = [int(j) for j in SKELETON.parts["lower"] if j != 0]
LOWER = [int(j) for j in SKELETON.parts["lower"]]
PARTS = {"legs": LEGS, "left_arm": [int(j) for j in SKELETON.parts["left_arm"]],
         "right_arm": [int(j) for j in SKELETON.parts["right_arm"]], "head": [SKELETON.index("Neck"), SKELETON.index("Head")]}
TERRAIN_EXTENT = (-6.0, 46.0, -9.0, 9.0)  # x0, x1, y0, y1 of curb / ramp grids (m): covers a 10 s run from the origin
TERRAIN_CELL = 0.05  # m, the terrain stage's cells


@dataclass(frozen=True)
class CorpusItem:
    """One training reference, as data: rebuilt by `build_reference`."""

    item_id: str
    index: int
    seed: int  # the item's own seed (search, corruption noise)
    source: dict[str, Any]  # {"kind": "procedural", "spec": PedestrianSpec dict} | {"kind": "shipped", "clip", "cycles", "yaw"}
    terrain: dict[str, Any]  # {"kind": "flat"} | {"kind": "curb", "x_up", "x_down", "height"} | {"kind": "ramp", ...}
    window: tuple[float, float]  # (start s after the source's first frame, duration s)
    mask: dict[str, Any]  # {"kind": ..., "hidden": [[part, t0, t1], ...]} (times from the window's first frame)
    corruption: dict[str, Any] | None  # perceived-style corruption sizes, or None

    def to_dict(self) -> dict[str, Any]:
        return {"item_id": self.item_id, "index": self.index, "seed": self.seed, "source": self.source,
                "terrain": self.terrain, "window": list(self.window), "mask": self.mask, "corruption": self.corruption}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "CorpusItem":
        return cls(str(d["item_id"]), int(d["index"]), int(d["seed"]), d["source"], d["terrain"],
                   (float(d["window"][0]), float(d["window"][1])), d["mask"], d.get("corruption"))


@dataclass(frozen=True)
class Reference:
    """What the teacher tracks for one item."""

    clip: MotionClip  # the reference as the simulate stage would get it (corrupted where the item says so)
    mask: np.ndarray  # [T, 24] bool
    terrain: HeightGrid | None


def item_id(seed: int, index: int) -> str:
    return f"s{seed}-{index:06d}"


def corpus_items(cfg: dict[str, Any], seed: int, count: int) -> list[CorpusItem]:
    """Items 0..count-1 of the corpus `cfg` (the `collect.corpus` config section) with `seed`."""
    return [sample_item(cfg, seed, i) for i in range(count)]


def _choice(rng: np.random.Generator, weights: dict[str, float]) -> str:
    names = sorted(weights)
    w = np.array([max(float(weights[n]), 0.0) for n in names])
    if w.sum() <= 0:
        raise ValueError(f"all weights are zero: {weights}")
    return names[int(rng.choice(len(names), p=w / w.sum()))]


def sample_item(cfg: dict[str, Any], seed: int, index: int) -> CorpusItem:
    """Item `index` of the corpus: a function of (cfg, seed, index) alone."""
    rng = np.random.default_rng([int(seed), int(index)])
    item_seed = int(rng.integers(2**31 - 1))
    duration = float(rng.uniform(*cfg["duration"]))
    preroll = float(rng.uniform(*cfg["preroll"]))
    kind = _choice(rng, cfg["sources"])
    terrain = _sample_terrain(rng, cfg) if kind == "procedural" else {"kind": "flat"}
    if kind == "procedural":
        source = {"kind": "procedural", "spec": _sample_spec(rng, cfg, terrain, preroll + duration, item_seed)}
    else:
        names = shipped_clips()
        name = names[int(rng.integers(len(names)))]
        source = {"kind": "shipped", "clip": name, "yaw": float(rng.uniform(-np.pi, np.pi)), "cycles": 0}
    mask = _sample_mask(rng, cfg, duration)
    corruption = _sample_corruption(rng) if rng.uniform() < float(cfg["perceived"]) else None
    return CorpusItem(item_id(seed, index), int(index), item_seed, source, terrain, (preroll, duration), mask, corruption)


def _sample_terrain(rng: np.random.Generator, cfg: dict[str, Any]) -> dict[str, Any]:
    kind = _choice(rng, cfg["terrain"])
    if kind == "curb":
        x_up = float(rng.uniform(1.5, 5.0))
        down = rng.uniform() < 0.5
        return {"kind": "curb", "height": float(rng.uniform(0.05, 0.15)), "x_up": x_up,
                "x_down": float(x_up + rng.uniform(2.0, 6.0)) if down else None}
    if kind == "ramp":
        return {"kind": "ramp", "grade": float(1.0 / rng.uniform(12.0, 20.0)), "x_start": float(rng.uniform(1.0, 4.0)),
                "run": float(rng.uniform(2.0, 5.0)), "top": float(rng.uniform(1.0, 3.0)), "down": bool(rng.uniform() < 0.7)}
    return {"kind": "flat"}


def _sample_spec(rng: np.random.Generator, cfg: dict[str, Any], terrain: dict[str, Any], total: float, seed: int) -> dict[str, Any]:
    band = _choice(rng, {k: v[0] for k, v in cfg["speeds"].items()})
    lo, hi = cfg["speeds"][band][1:]
    speed = float(rng.uniform(lo, hi))
    flat = terrain["kind"] == "flat"
    heading = float(rng.uniform(-np.pi, np.pi)) if flat else float(rng.uniform(-0.35, 0.35))
    spec: dict[str, Any] = {"speed": speed, "seed": int(seed), "duration": float(total), "heading": heading}
    gestures = []
    if speed < 0.05:
        spec["path"] = [[0.0, 0.0]]
        spec["speed"] = 0.0
        p_gesture = 0.7
    else:
        n_turns = 0
        if flat:
            u = rng.uniform()
            n_turns = 2 if u < cfg["turns"][1] else 1 if u < cfg["turns"][0] + cfg["turns"][1] else 0
        length = speed * total + 3.0
        cuts = np.sort(rng.uniform(0.15, 0.85, n_turns)) * length
        pts, pos, yaw, prev = [[0.0, 0.0]], np.zeros(2), heading, 0.0
        for cut in [*cuts, length]:
            pos = pos + (cut - prev) * np.array([np.cos(yaw), np.sin(yaw)])
            pts.append([float(pos[0]), float(pos[1])])
            yaw += float(rng.choice([-1, 1]) * rng.uniform(np.radians(15), np.radians(120))) if flat else float(rng.uniform(-0.3, 0.3))
            prev = cut
        spec["path"] = pts
        if rng.uniform() < float(cfg["start_from_rest"]):
            spec["start_speed"] = 0.0
        if rng.uniform() < float(cfg["stop"]):
            spec["stops"] = [{"t": float(rng.uniform(0.2, 0.8) * total), "duration": float(rng.uniform(0.5, 2.5))}]
        p_gesture = float(cfg["gesture"])
    if rng.uniform() < p_gesture:
        name = GESTURE_NAMES[int(rng.integers(len(GESTURE_NAMES)))]
        t0 = float(rng.uniform(0.0, 0.6) * total)
        gestures.append({"name": name, "t0": t0, "t1": float(min(total, t0 + rng.uniform(1.5, 6.0)))})
    spec["gestures"] = gestures
    return spec


def _sample_mask(rng: np.random.Generator, cfg: dict[str, Any], duration: float) -> dict[str, Any]:
    kind = _choice(rng, cfg["masks"])

    def window(lo: float, hi: float) -> tuple[float, float]:
        length = min(float(rng.uniform(lo, hi)), 0.8 * duration)
        t0 = float(rng.uniform(0.3, max(0.3, duration - length)))
        return t0, t0 + length

    hidden: list[list[Any]] = []
    if kind == "legs_hidden":
        hidden.append(["legs", *window(0.5, 4.0)])
    elif kind == "lower_hidden":
        hidden.append(["lower", *window(0.5, 4.0)])
    elif kind == "arm_hidden":
        hidden.append([str(rng.choice(["left_arm", "right_arm"])), *window(0.5, 4.0)])
    elif kind == "parts":
        for part in sorted(PARTS):
            if rng.uniform() < 0.4:
                hidden.append([part, *window(0.3, 3.0)])
    elif kind == "whole_hidden":
        hidden.append(["whole", *window(0.3, 1.5)])
    return {"kind": kind, "hidden": hidden}


def _sample_corruption(rng: np.random.Generator) -> dict[str, Any]:
    axis = rng.uniform(-np.pi, np.pi)
    tilt = float(np.radians(rng.uniform(3.0, 12.0)))
    return {
        "root_jitter": float(rng.uniform(0.01, 0.04)),  # m, white noise on the root xy per frame
        "root_drift": float(rng.uniform(0.02, 0.10)),  # m, low-passed (1 s) noise on the root xy
        "height_jitter": float(rng.uniform(0.0, 0.015)),  # m on the root z
        "joint_noise": float(np.radians(rng.uniform(1.0, 5.0))),  # rad, per joint rotation noise (smoothed over 0.1 s)
        "pelvis_tilt": [float(tilt * np.cos(axis)), float(tilt * np.sin(axis))],  # rad about world x / y, constant
        "hidden_wrong": bool(rng.uniform() < 0.8),  # hidden joints' rotations wrong (frozen + noise), as perception gives them
    }


# -- building ---------------------------------------------------------------------------------
def build_terrain(spec: dict[str, Any]) -> HeightGrid | None:
    """The HeightGrid an item's terrain spec describes (None: flat ground at z = 0)."""
    kind = spec["kind"]
    if kind == "flat":
        return None
    x0, x1, y0, y1 = TERRAIN_EXTENT
    c = TERRAIN_CELL
    xs = np.arange(x0, x1, c) + c / 2
    ny = int(round((y1 - y0) / c))
    if kind == "curb":
        up = xs >= spec["x_up"]
        if spec.get("x_down") is not None:
            up &= xs < spec["x_down"]
        h = np.where(up, float(spec["height"]), 0.0)
    elif kind == "ramp":
        g, top = float(spec["grade"]), float(spec["grade"]) * float(spec["run"])
        h = np.clip((xs - spec["x_start"]) * g, 0.0, top)
        if spec.get("down"):
            h = h - np.clip((xs - spec["x_start"] - spec["run"] - spec["top"]) * g, 0.0, top)
    else:
        raise ValueError(f"unknown terrain kind {kind!r}")
    return HeightGrid(origin=(x0, y0), cell=c, heights=np.repeat(h[None], ny, axis=0))


@lru_cache(maxsize=8)
def _shipped(name: str, cycles: int) -> MotionClip:
    return load_deepmimic(name, fps=FPS, cycles=cycles)


def _source_clip(item: CorpusItem, terrain: HeightGrid | None) -> MotionClip:
    src = item.source
    total = item.window[0] + item.window[1]
    if src["kind"] == "procedural":
        d = dict(src["spec"])
        d["gestures"] = [dict(g) for g in d.get("gestures", [])]
        return generate(PedestrianSpec.from_dict(d, item.item_id), terrain)
    if src["kind"] == "shipped":
        one = _shipped(src["clip"], 1)
        cycles = int(src.get("cycles") or 0) or int(np.ceil(total / max(one.duration, 1e-3))) + 1
        clip = _shipped(src["clip"], cycles)
        clip = clip.transformed(float(src["yaw"]), -clip.root_pos[0] * [1.0, 1.0, 0.0])
        return clip
    raise ValueError(f"unknown source kind {src['kind']!r}")


def build_mask(spec: dict[str, Any], num_frames: int) -> np.ndarray:
    """[T, 24] bool mask from an item's mask spec (hidden windows in s from the first frame)."""
    mask = np.ones((num_frames, SKELETON.num_joints), bool)
    t = np.arange(num_frames) / FPS
    for part, t0, t1 in spec.get("hidden", []):
        rows = (t >= t0) & (t < t1)
        joints = {"whole": list(range(SKELETON.num_joints)), "lower": LOWER}.get(part) or PARTS.get(part)
        if joints is None:
            raise ValueError(f"unknown mask part {part!r}")
        mask[np.ix_(rows, joints)] = False
    return mask


def build_reference(item: CorpusItem) -> Reference:
    """The reference clip, mask and terrain of an item (deterministic)."""
    terrain = build_terrain(item.terrain)
    clip = _source_clip(item, terrain)
    a = int(round(item.window[0] * FPS))
    b = a + int(round(item.window[1] * FPS)) + 1
    clip = clip.slice(min(a, clip.num_frames - 2), min(b, clip.num_frames))
    clip = MotionClip(clip.root_pos, clip.local_quat, fps=FPS, t0=0.0, meta={"item": item.item_id})
    mask = build_mask(item.mask, clip.num_frames)
    if item.corruption:
        clip = corrupt(clip, mask, item.corruption, np.random.default_rng([item.seed, 1]))
    return Reference(clip, mask, terrain)


def corrupt(clip: MotionClip, mask: np.ndarray, c: dict[str, Any], rng: np.random.Generator) -> MotionClip:
    """Perceived-style errors: root jitter + drift, joint rotation noise, a tilted pelvis, and hidden
    joints wrong (frozen at the last visible pose, plus noise) where the mask hides them."""
    T = clip.num_frames
    root = clip.root_pos.copy()
    root[:, :2] += rng.standard_normal((T, 2)) * c["root_jitter"]
    drift = gaussian_filter1d(rng.standard_normal((T, 2)), FPS, axis=0, mode="nearest")
    drift /= max(float(drift.std()), 1e-9)
    root[:, :2] += drift * c["root_drift"]
    root[:, 2] += rng.standard_normal(T) * c["height_jitter"]
    lq = clip.local_quat.copy()
    noise = gaussian_filter1d(rng.standard_normal((T, SKELETON.num_joints, 3)), 0.1 * FPS, axis=0, mode="nearest")
    noise *= c["joint_noise"] / max(float(noise.std()), 1e-9)
    noise[:, 0] = 0.0
    if c.get("hidden_wrong"):
        for j in range(1, SKELETON.num_joints):
            hidden = ~mask[:, j]
            if not hidden.any():
                continue
            for k in np.flatnonzero(hidden):
                lq[k, j] = lq[k - 1, j] if k > 0 else lq[k, j]  # frozen at the last visible pose
            noise[hidden, j] *= 4.0
    lq = quat_mul(lq, from_rotvec(noise))
    tilt = from_rotvec(np.array([c["pelvis_tilt"][0], c["pelvis_tilt"][1], 0.0]))
    lq[:, 0] = quat_mul(tilt[None], lq[:, 0])
    return MotionClip(root, lq, fps=clip.fps, t0=clip.t0, meta=dict(clip.meta))


def reference_from_arrays(root_pos: np.ndarray, local_quat: np.ndarray, mask: np.ndarray, terrain_spec: dict[str, Any]) -> Reference:
    """A Reference from the arrays a shard stores (no regeneration)."""
    return Reference(MotionClip(root_pos, local_quat, fps=FPS, t0=0.0), np.asarray(mask, bool), build_terrain(terrain_spec))


__all__ = ["CorpusItem", "Reference", "build_mask", "build_reference", "build_terrain", "corpus_items",
           "corrupt", "item_id", "reference_from_arrays", "sample_item"]

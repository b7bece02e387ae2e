"""MotionClip: a root trajectory plus 24 local joint rotations on a uniform time base.

Stored as .npz (`root_pos`, `local_quat`, derived `joint_pos`; metadata {fps, t0, ...}) through
`pacerplus.core.artefacts`, metadata schema `data_schemas/artefacts/motion_clip.schema.json`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from pacerplus.core.artefacts import read_npz, write_npz
from pacerplus.core.config import validate
from pacerplus.core.errors import ConfigError, InputError
from pacerplus.core.rotations import (
    canonical,
    normalize,
    quat_apply,
    quat_mul,
    slerp,
    slerp_series,
    yaw_of,
    yaw_quat,
)
from pacerplus.body.skeleton import SKELETON, fk_numpy

SCHEMA = "artefacts/motion_clip.schema.json"
DEFAULT_FPS = 30.0


@dataclass
class MotionClip:
    root_pos: np.ndarray  # [T, 3] world Pelvis position (m)
    local_quat: np.ndarray  # [T, 24, 4] wxyz, parent-relative; index 0 = Pelvis world rotation
    fps: float = DEFAULT_FPS
    t0: float = 0.0
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.root_pos = np.asarray(self.root_pos, dtype=np.float64)
        self.local_quat = canonical(normalize(np.asarray(self.local_quat, dtype=np.float64)))
        T = self.root_pos.shape[0]
        if self.root_pos.shape != (T, 3) or self.local_quat.shape != (T, SKELETON.num_joints, 4):
            raise ValueError(
                f"MotionClip: expected root_pos [T,3] and local_quat [T,{SKELETON.num_joints},4], "
                f"got {self.root_pos.shape} and {self.local_quat.shape}"
            )
        if T < 1 or self.fps <= 0:
            raise ValueError("MotionClip: needs at least one frame and fps > 0")

    # -- derived ---------------------------------------------------------------------------
    @property
    def num_frames(self) -> int:
        return int(self.root_pos.shape[0])

    def __len__(self) -> int:
        return self.num_frames

    @property
    def duration(self) -> float:
        return (self.num_frames - 1) / self.fps

    @property
    def times(self) -> np.ndarray:
        return self.t0 + np.arange(self.num_frames) / self.fps

    @property
    def root_quat(self) -> np.ndarray:
        return self.local_quat[:, 0]

    def fk(self) -> tuple[np.ndarray, np.ndarray]:
        return fk_numpy(self.root_pos, self.local_quat)

    def joint_positions(self) -> np.ndarray:
        """[T, 24, 3] world joint positions."""
        return self.fk()[0]

    def joint_rotations(self) -> np.ndarray:
        """[T, 24, 4] world joint orientations (wxyz)."""
        return self.fk()[1]

    def heading(self) -> np.ndarray:
        """[T] yaw (rad) of the Pelvis forward (x) axis."""
        return yaw_of(self.root_quat)

    def copy(self) -> "MotionClip":
        return replace(self, root_pos=self.root_pos.copy(), local_quat=self.local_quat.copy(), meta=dict(self.meta))

    # -- editing -----------------------------------------------------------------------------
    def resample(self, fps: float) -> "MotionClip":
        """The clip on a new uniform time base from t0 (positions linear, rotations slerp)."""
        if fps <= 0:
            raise ValueError("resample: fps must be > 0")
        n = int(np.floor(self.duration * fps + 1e-6)) + 1
        new_t = self.t0 + np.arange(n) / fps
        old_t = self.times
        root = np.stack([np.interp(new_t, old_t, self.root_pos[:, k]) for k in range(3)], axis=1)
        quat = slerp_series(old_t, self.local_quat, new_t)
        return MotionClip(root, quat, fps=float(fps), t0=self.t0, meta=dict(self.meta))

    def slice(self, a: int, b: int | None = None) -> "MotionClip":
        """Frames [a, b) (Python slice rules for negatives), with t0 moved to frame a."""
        idx = np.arange(self.num_frames)[a:b]
        if len(idx) == 0:
            raise ValueError(f"slice({a}, {b}) of a {self.num_frames}-frame clip is empty")
        return MotionClip(
            self.root_pos[idx], self.local_quat[idx], fps=self.fps, t0=self.t0 + idx[0] / self.fps, meta=dict(self.meta)
        )

    def slice_time(self, ta: float, tb: float) -> "MotionClip":
        """Frames with ta <= t <= tb."""
        t = self.times
        idx = np.flatnonzero((t >= ta - 1e-9) & (t <= tb + 1e-9))
        if len(idx) == 0:
            raise ValueError(f"slice_time({ta}, {tb}): no frames in [{t[0]}, {t[-1]}]")
        return self.slice(int(idx[0]), int(idx[-1]) + 1)

    def transformed(self, yaw: float, translation: np.ndarray, pivot: np.ndarray | None = None) -> "MotionClip":
        """The clip rotated by `yaw` about world z through `pivot` (default origin), then translated."""
        pivot = np.zeros(3) if pivot is None else np.asarray(pivot, float)
        qz = yaw_quat(float(yaw))
        root = quat_apply(qz, self.root_pos - pivot) + pivot + np.asarray(translation, float)
        quat = self.local_quat.copy()
        quat[:, 0] = quat_mul(qz[None], quat[:, 0])
        return MotionClip(root, quat, fps=self.fps, t0=self.t0, meta=dict(self.meta))

    def align_to(
        self,
        target_pos: np.ndarray,
        target_quat: np.ndarray | None = None,
        frame: int = 0,
        align_z: bool = False,
    ) -> "MotionClip":
        """Rotate (about z) and translate the clip so frame `frame` has the target's heading and position.

        Only xy is matched unless `align_z`; the heading is matched only if `target_quat` is given.
        """
        target_pos = np.asarray(target_pos, float)
        yaw = 0.0 if target_quat is None else float(yaw_of(np.asarray(target_quat, float)) - self.heading()[frame])
        pivot = self.root_pos[frame]
        shift = target_pos - pivot
        if not align_z:
            shift[2] = 0.0
        return self.transformed(yaw, shift, pivot=pivot)

    def concat(self, other: "MotionClip", blend_frames: int = 0, align: bool = True) -> "MotionClip":
        """This clip followed by `other` (resampled to this fps), cross-faded over `blend_frames`.

        With `align`, `other` is first moved (heading + xy) so its first frame sits on this clip's
        frame T - blend_frames (or on its last frame when blend_frames == 0; that duplicate frame
        is then dropped). Inside the window, positions blend linearly and rotations by slerp with a
        smoothstep weight.
        """
        if other.fps != self.fps:
            other = other.resample(self.fps)
        B = int(blend_frames)
        if B < 0 or B > min(self.num_frames, other.num_frames):
            raise ValueError(f"concat: blend_frames={B} must be in [0, {min(self.num_frames, other.num_frames)}]")
        anchor = self.num_frames - max(B, 1)
        if align:
            other = other.align_to(self.root_pos[anchor], self.root_quat[anchor], frame=0, align_z=False)
        if B == 0:
            start = 1 if align else 0
            root = np.concatenate([self.root_pos, other.root_pos[start:]])
            quat = np.concatenate([self.local_quat, other.local_quat[start:]])
        else:
            s = (np.arange(B) + 1) / (B + 1)
            w = s * s * (3 - 2 * s)
            a_root, b_root = self.root_pos[-B:], other.root_pos[:B]
            root_mid = (1 - w)[:, None] * a_root + w[:, None] * b_root
            quat_mid = slerp(self.local_quat[-B:], other.local_quat[:B], w[:, None])
            root = np.concatenate([self.root_pos[:-B], root_mid, other.root_pos[B:]])
            quat = np.concatenate([self.local_quat[:-B], quat_mid, other.local_quat[B:]])
        return MotionClip(root, quat, fps=self.fps, t0=self.t0, meta=dict(self.meta))

    # -- storage -----------------------------------------------------------------------------
    def to_meta(self, provenance: dict[str, Any] | None = None) -> dict[str, Any]:
        meta = {
            **self.meta,
            **(provenance or {}),
            "kind": "motion_clip",
            "fps": float(self.fps),
            "t0": float(self.t0),
            "num_frames": self.num_frames,
            "joint_names": list(SKELETON.names),
            "quat_order": "wxyz",
        }
        return meta

    def save(self, path: str | Path, provenance: dict[str, Any] | None = None) -> Path:
        """Write the clip atomically as .npz (float64 root_pos/local_quat, float32 joint_pos)."""
        meta = self.to_meta(provenance)
        validate(meta, SCHEMA, str(path))
        return write_npz(
            path,
            meta=meta,
            root_pos=self.root_pos,
            local_quat=self.local_quat,
            joint_pos=self.joint_positions().astype(np.float32),
        )

    @classmethod
    def load(cls, path: str | Path) -> "MotionClip":
        arrays, meta = read_npz(path)
        for key in ("root_pos", "local_quat"):
            if key not in arrays:
                raise InputError(f"{path}: not a motion clip (missing array '{key}')")
        try:
            validate(meta, SCHEMA, str(path))
        except ConfigError as exc:
            raise InputError(str(exc)) from exc
        if list(meta["joint_names"]) != list(SKELETON.names):
            raise InputError(f"{path}: joint_names differ from the 24-joint skeleton's order")
        rp, lq = arrays["root_pos"], arrays["local_quat"]
        if rp.ndim != 2 or rp.shape[1] != 3 or lq.shape != (rp.shape[0], SKELETON.num_joints, 4):
            raise InputError(
                f"{path}: expected root_pos [T,3] and local_quat [T,24,4], got {rp.shape} and {lq.shape}"
            )
        extra = {k: v for k, v in meta.items() if k not in ("kind", "fps", "t0", "num_frames", "joint_names", "quat_order")}
        return cls(rp, lq, fps=float(meta["fps"]), t0=float(meta["t0"]), meta=extra)

    @classmethod
    def static(cls, local_quat: np.ndarray, root_pos: np.ndarray, num_frames: int, fps: float = DEFAULT_FPS, t0: float = 0.0) -> "MotionClip":
        """A clip holding one pose for `num_frames` frames."""
        lq = np.broadcast_to(np.asarray(local_quat, float), (num_frames, SKELETON.num_joints, 4)).copy()
        rp = np.broadcast_to(np.asarray(root_pos, float), (num_frames, 3)).copy()
        return cls(rp, lq, fps=fps, t0=t0)

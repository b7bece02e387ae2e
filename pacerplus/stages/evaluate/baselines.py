"""The rows of the tables (the paper's Tables 3 and 4), each a Track of world joint positions:

- `kinematic`: the pose3d reference as estimated, no physics.
- `interpolated`: the reference with each joint's mask = 0 frames infilled by linear
  interpolation between its trusted frames (held flat before the first and after the last),
  no physics. The Pelvis is interpolated in the world frame, every other joint relative to the
  Pelvis, so a walking body keeps walking through an occlusion. A joint never trusted keeps the
  kinematic estimate.
- `physics_full`: simulate variant `full` (tracks every joint, no mask).
- `physics_masked`: simulate variant `masked` (ours: tracks mask = 1 joints, physics infills).
"""

from __future__ import annotations

import numpy as np

from pacerplus.core.catalogue import MASK, SIM
from pacerplus.stages.evaluate.inputs import PedestrianData, Track

ROWS = ("kinematic", "interpolated", "physics_full", "physics_masked")
ROW_LABELS = {
    "kinematic": "Kinematic (no physics)",
    "interpolated": "Interpolated infill (no physics)",
    "physics_full": "Physics, full body (no mask)",
    "physics_masked": "Physics, masked (ours)",
}


def interpolate_series(values: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """[T, D] values with the frames where `keep` is False replaced by linear interpolation
    between kept frames (flat beyond the ends); unchanged where nothing is kept."""
    if keep.all() or not keep.any():
        return values.copy()
    frames = np.arange(len(values))
    kept = np.flatnonzero(keep)
    return np.stack([np.interp(frames, kept, values[kept, d]) for d in range(values.shape[1])], axis=1)


def interpolate_masked(joints: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """[T, 24, 3] the joints with mask = 0 frames infilled per joint (see module docstring)."""
    out = np.empty_like(joints)
    pelvis = interpolate_series(joints[:, 0], mask[:, 0])
    out[:, 0] = pelvis
    relative = joints - joints[:, :1]
    for j in range(1, joints.shape[1]):
        out[:, j] = pelvis + interpolate_series(relative[:, j], mask[:, j])
    return out


def build_rows(data: PedestrianData, wanted: tuple[str, ...] | list[str] = ROWS) -> tuple[dict[str, Track], dict[str, str]]:
    """The rows this pedestrian has, and for each missing one the reason."""
    rows: dict[str, Track] = {}
    missing: dict[str, str] = {}
    ref = data.reference
    for name in wanted:
        if name == "kinematic":
            rows[name] = Track(ref.t, ref.joints, rot=ref.rot)
        elif name == "interpolated":
            if data.mask is None:
                missing[name] = f"no {MASK.stage}/<ped>/{MASK.name}"
            else:
                # joint positions infilled; foot orientations (for the lowest foot point) as estimated
                rows[name] = Track(ref.t, interpolate_masked(ref.joints, data.mask), rot=ref.rot)
        else:
            variant = name.removeprefix("physics_")
            if variant in data.sims:
                rows[name] = data.sims[variant]
            else:
                missing[name] = f"no {SIM.stage}/<ped>/{SIM.name.format(variant=variant)}"
    return rows, missing

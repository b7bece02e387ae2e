"""Score one pedestrian: every row against one reference on the same frames, per joint set.

Joint sets: `all` (every joint-frame the reference holds), `tracked` (those with mask = 1) and
`infilled` (mask = 0). Foot, trajectory and fall metrics are whole-body and only on `all`.
Foot points: pacerplus.body.feet.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from pacerplus.body.feet import FOOT_INDEX, foot_points_and_ground
from pacerplus.core.errors import InputError
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.stages.evaluate import metrics as M
from pacerplus.stages.evaluate.baselines import build_rows
from pacerplus.stages.evaluate.inputs import FPS, PedestrianData, Track
from pacerplus.stages.evaluate.references import (
    HIPS,
    Reference,
    common_frames,
    on_frames,
    reference_root,
    select_reference,
)


FOOT_COLUMNS = ("fs_mm", "fs_touchdown_mm", "fs_stance_mm", "fs_lift_off_mm", "fl_mm", "float_mm", "traj_m",
                "flight_share", "contact_frames")  # whole-body float columns


@dataclass(frozen=True)
class FootContext:
    terrain: HeightGrid
    contact_height: float
    fall_height: float


@dataclass(frozen=True)
class PedestrianScore:
    records: list[dict[str, Any]]  # one per (row, joint set)
    curves: dict[str, np.ndarray]  # per-frame errors for the report: t, <row>_g_mpjpe, <row>_mpjpe (m)
    reference: Reference
    missing_rows: dict[str, str]
    n_frames: int


def _reference_contact(ref: Track, feet: FootContext) -> np.ndarray:
    """[T, 4] bool: the reference's foot bodies in contact (where labelled), for Float."""
    ref_pts, ref_ground = foot_points_and_ground(ref.joints, ref.rot, feet.terrain.height_at)
    return M.foot_contact(ref_pts, ref_ground, feet.contact_height) & ref.valid[:, FOOT_INDEX]


def _whole_body(row: Track, ref_contact: np.ndarray, target_xy: np.ndarray, feet: FootContext) -> dict[str, Any]:
    pts, ground = foot_points_and_ground(row.joints, row.rot, feet.terrain.height_at)
    pelvis_h = row.joints[:, 0, 2] - feet.terrain.height_at(row.joints[:, 0, :2])
    fallen = M.fall_frames(pelvis_h, row.fall, feet.fall_height)
    return {
        "fs_mm": 1000 * M.foot_sliding(pts, ground, feet.contact_height),
        **{f"fs_{k}_mm": 1000 * v for k, v in M.foot_sliding_split(pts, ground, feet.contact_height).items()},
        "fl_mm": 1000 * M.foot_penetration(pts, ground),
        "float_mm": 1000 * M.foot_float(pts, ground, ref_contact),
        "traj_m": M.trajectory_error(row.joints[:, 0, :2], target_xy),
        **M.gait_timing(pts, ground, contact_height=feet.contact_height),
        "fall_frames": int(fallen.sum()),
        "fell": bool(fallen.any()),
    }


def _root_known(ref: Reference, ref_track: Track) -> np.ndarray:
    """[T, 1] bool: frames where the reference's root is known (Pelvis, or both hips labelled)."""
    if ref.root == "mid_hips":
        return ref_track.valid[:, list(HIPS)].all(axis=1, keepdims=True)
    return ref_track.valid[:, :1]


def _joint_errors(row: Track, ref: Reference, ref_track: Track, select: np.ndarray, pa: tuple[np.ndarray, np.ndarray]) -> dict[str, float]:
    pred_root = reference_root(row.joints, ref.root)
    ref_root = reference_root(ref_track.joints, ref.root)
    rel_select = select & _root_known(ref, ref_track)
    return {
        "mpjpe_mm": 1000 * M.mpjpe(row.joints, ref_track.joints, rel_select, pred_root, ref_root),
        "g_mpjpe_mm": 1000 * M.g_mpjpe(row.joints, ref_track.joints, select),
        "pa_mpjpe_mm": 1000 * M.mean_where(pa[0], select & pa[1]),
        "vel_mm": 1000 * M.velocity_error(row.joints, ref_track.joints, select),
        "accel_mm": 1000 * M.accel_error(row.joints, ref_track.joints, select),
        "jitter_mm": 1000 * M.jitter(row.joints, select),
    }


def score_pedestrian(
    data: PedestrianData,
    rows_wanted: tuple[str, ...] | list[str],
    feet: FootContext,
    prefer_reference: str = "auto",
) -> PedestrianScore:
    """Metrics of every available row of one pedestrian on their common frames."""
    reference = select_reference(data, prefer_reference)
    rows, missing = build_rows(data, rows_wanted)
    origin = float(data.reference.t[0])
    keys = common_frames([data.reference, *rows.values()], origin)
    ref_track = on_frames(reference.track, keys, origin)
    if not ref_track.valid.any():
        rt, ot = reference.track.t, data.reference.t
        raise InputError(
            f"pedestrian {data.pedestrian}: the {reference.kind} reference ({rt[0]:.3f}..{rt[-1]:.3f} s) shares no "
            f"30 Hz frame with the rows ({ot[0]:.3f}..{ot[-1]:.3f} s): different time bases?"
        )
    rows = {name: on_frames(tr, keys, origin) for name, tr in rows.items()}
    mask = on_frames(Track(data.reference.t, data.reference.joints, data.mask), keys, origin).valid if data.mask is not None else None
    target_xy = on_frames(data.reference, keys, origin).joints[:, 0, :2]
    selects = {"all": ref_track.valid}
    if mask is not None:
        selects["tracked"] = ref_track.valid & mask
        selects["infilled"] = ref_track.valid & ~mask
    records: list[dict[str, Any]] = []
    curves: dict[str, np.ndarray] = {"t": ref_track.t}
    ref_contact = _reference_contact(ref_track, feet)
    for name, row in rows.items():
        whole = _whole_body(row, ref_contact, target_xy, feet)
        pa = M.pa_errors(row.joints, ref_track.joints, ref_track.valid)  # aligned once, averaged per set
        for joint_set, select in selects.items():
            rec: dict[str, Any] = {
                "pedestrian": data.pedestrian,
                "row": name,
                "joints": joint_set,
                "reference": reference.kind,
                "reference_joints": reference.joints_label,
                "fps": FPS,
                "n_frames": int(len(keys)),
                "n_joint_frames": int(select.sum()),
                **_joint_errors(row, reference, ref_track, select, pa),
            }
            if joint_set == "all":
                rec.update(whole)
            else:
                rec.update({k: float("nan") for k in FOOT_COLUMNS})
                rec.update({"fall_frames": -1, "fell": None})
            records.append(rec)
        curves[f"{name}_g_mpjpe"] = M.per_frame_error(row.joints, ref_track.joints, ref_track.valid)
        curves[f"{name}_mpjpe"] = M.per_frame_error(
            row.joints,
            ref_track.joints,
            ref_track.valid & _root_known(reference, ref_track),
            relative=True,
            pred_root=reference_root(row.joints, reference.root),
            ref_root=reference_root(ref_track.joints, reference.root),
        )
    return PedestrianScore(records, curves, reference, missing, int(len(keys)))

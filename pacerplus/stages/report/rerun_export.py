"""Optional 3D inspection: a run's segments as one rerun (rerun-sdk) recording, one timeline.

Per segment (entity `<segment>/...`): the terrain height grid as a mesh (static), LiDAR points
(from the log, world frame minus the segment's origin shift, subsampled), the pedestrians'
tracked boxes, and per pedestrian the reference, simulated (masked, full) and ground-truth
skeletons as bone line strips. Timeline `time` = the shared time base (s).
Open with `rerun FILE.rrd`. Needs the optional dependency `rerun-sdk` (extra `viz`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pacerplus.core.artefacts import read_npz, read_parquet
from pacerplus.core.catalogue import (
    HEIGHTGRID,
    REFERENCE,
    SEGMENT,
    SIM,
    TRACKS,
    ground_truth_clip_path,
    read_ground_truth_joints,
    read_segment,
)
from pacerplus.core.errors import InputError
from pacerplus.core.names import is_path_component, name_of
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.motion.clip import MotionClip
from pacerplus.body.skeleton import SKELETON

COLOURS = {
    "reference": (150, 150, 150),
    "sim_masked": (214, 39, 40),
    "sim_full": (31, 119, 180),
    "ground_truth": (44, 160, 44),
}
BONES = [(int(p), j) for j, p in enumerate(SKELETON.parents) if p >= 0]


def bone_strips(joints: np.ndarray) -> np.ndarray:
    """[23, 2, 3] parent -> child segments of one frame's joints [24, 3]."""
    return np.stack([[joints[p], joints[j]] for p, j in BONES])


def terrain_mesh(terrain: HeightGrid, max_side: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """Vertices [N, 3] at (decimated) cell centres and triangles [M, 3] of the height grid."""
    xs, ys = terrain.cell_centres()
    step = max(1, int(np.ceil(max(len(xs), len(ys)) / max_side)))
    ix, iy = np.arange(0, len(xs), step), np.arange(0, len(ys), step)
    gx, gy = np.meshgrid(xs[ix], ys[iy])
    verts = np.stack([gx, gy, terrain.heights[np.ix_(iy, ix)]], axis=-1).reshape(-1, 3)
    ny, nx = len(iy), len(ix)
    a = (np.arange(ny - 1)[:, None] * nx + np.arange(nx - 1)[None, :]).ravel()
    tris = np.concatenate([np.stack([a, a + 1, a + nx], 1), np.stack([a + 1, a + nx + 1, a + nx], 1)])
    return verts, tris.astype(np.uint32)


def _log_skeletons(rr, rec, path: str, t: np.ndarray, joints: np.ndarray, colour: tuple[int, int, int]) -> None:
    for k in range(len(t)):
        rec.set_time("time", duration=float(t[k]))
        rec.log(path, rr.LineStrips3D(bone_strips(joints[k]), colors=[colour], radii=0.01))


def _log_lidar(rr, rec, log_dir: Path, segment: str, seg_dir: Path, max_points: int) -> int:
    from pacerplus.io.waymo.reader import SegmentReader, iter_point_clouds

    reader = SegmentReader(log_dir, segment)
    if not reader.has("lidar"):
        return 0
    shift = origin_shift(seg_dir)
    frames = 0
    for ts, clouds in iter_point_clouds(reader, world=True):
        pts = np.concatenate([c for c in clouds.values() if len(c)] or [np.zeros((0, 3))]) - shift
        if len(pts) > max_points:
            pts = pts[:: int(np.ceil(len(pts) / max_points))]
        rec.set_time("time", duration=ts * 1e-6)
        rec.log(f"{segment}/lidar", rr.Points3D(pts, radii=0.02, colors=[(120, 120, 200)]))
        frames += 1
    return frames


def origin_shift(seg_dir: Path) -> np.ndarray:
    """[3] ingest's origin shift (log world frame -> run frame); 0 without segment.json."""
    shift = read_segment(seg_dir).get("origin_shift") if SEGMENT.path(seg_dir).exists() else None
    return np.asarray(shift or [0.0, 0.0, 0.0], float)


def _log_boxes(rr, rec, segment: str, seg_dir: Path) -> None:
    path = TRACKS.path(seg_dir)
    if not path.exists():
        return
    cols = ["t", "laser_object_id", "center_x", "center_y", "center_z", "length", "width", "height", "heading"]
    tracks = read_parquet(path, columns=cols).to_pydict()
    by_t: dict[float, list[int]] = {}
    for i, t in enumerate(tracks["t"]):
        by_t.setdefault(t, []).append(i)
    for t, rows in sorted(by_t.items()):
        rec.set_time("time", duration=float(t))
        centres = [[tracks[c][i] for c in ("center_x", "center_y", "center_z")] for i in rows]
        sizes = [[tracks[c][i] for c in ("length", "width", "height")] for i in rows]
        rots = [rr.RotationAxisAngle(axis=[0, 0, 1], radians=float(tracks["heading"][i])) for i in rows]
        rec.log(f"{segment}/boxes", rr.Boxes3D(centers=centres, sizes=sizes, rotation_axis_angles=rots,
                                               labels=[tracks["laser_object_id"][i] for i in rows]))


def export_rerun(run_dir: Path, log_dir: Path | None, out: Path, max_points: int = 20000) -> dict[str, int]:
    """Write `out` (.rrd) for every segment of the run; returns counts of what was logged."""
    try:
        import rerun as rr
    except ImportError as exc:
        raise InputError("rerun export needs the optional package rerun-sdk (pip install 'pacerplus[viz]')") from exc
    segments = sorted(p.parent.name for p in run_dir.glob(f"*/{REFERENCE.stage}"))
    if not segments:
        raise InputError(f"{run_dir}: no <segment>/{REFERENCE.stage} folder to export")
    rec = rr.RecordingStream("pacerplus", recording_id=f"pacerplus-{run_dir.name}")
    rec.save(str(out))
    counts = {"segments": len(segments), "pedestrians": 0, "lidar_frames": 0}
    for segment in segments:
        seg_dir = run_dir / segment
        grid = HEIGHTGRID.path(seg_dir)
        if grid.exists():
            verts, tris = terrain_mesh(HeightGrid.load(grid))
            rec.log(f"{segment}/terrain", rr.Mesh3D(vertex_positions=verts, triangle_indices=tris,
                                                    albedo_factor=(170, 160, 140)), static=True)
        if log_dir is not None and SEGMENT.path(seg_dir).exists():
            counts["lidar_frames"] += _log_lidar(rr, rec, log_dir, name_of(segment, "segment"), seg_dir, max_points)
        _log_boxes(rr, rec, segment, seg_dir)
        for ref_path in sorted(seg_dir.glob(f"{REFERENCE.stage}/*/{REFERENCE.name}")):
            ped = ref_path.parent.name  # the pedestrian's folder: the entity name
            if not is_path_component(ped):
                continue  # not a folder the pipeline wrote
            clip = MotionClip.load(ref_path)
            _log_skeletons(rr, rec, f"{segment}/{ped}/reference", clip.times, clip.joint_positions(), COLOURS["reference"])
            for variant in ("masked", "full"):
                sim_path = SIM.path(seg_dir, name_of(ped, "pedestrian"), variant=variant)
                if sim_path.exists():
                    sim, _ = read_npz(sim_path)
                    _log_skeletons(rr, rec, f"{segment}/{ped}/sim_{variant}", sim["t"], sim["joint_pos"], COLOURS[f"sim_{variant}"])
            gt_path = None if log_dir is None else ground_truth_clip_path(log_dir, segment, name_of(ped, "pedestrian"))
            if gt_path is not None and gt_path.exists():
                gt, gt_joints = read_ground_truth_joints(gt_path)
                gt_joints = gt_joints - origin_shift(seg_dir)
                _log_skeletons(rr, rec, f"{segment}/{ped}/ground_truth", gt.times, gt_joints, COLOURS["ground_truth"])
            counts["pedestrians"] += 1
    rec.flush()
    rec.disconnect()
    return counts

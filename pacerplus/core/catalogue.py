"""Every artefact the pipeline writes: its stage, file name, schema, and its typed reader.

This module is the one place an artefact's file name is written down
(`tests/test_architecture.py` greps the package for others). A path is
RUN/<segment folder>/<stage>[/<pedestrian folder>]/<name>; names may hold `{variant}`.
Stages reach files through `StageContext.path(ARTEFACT)`, the Snakemake rules through
`Artefact.pattern()`, commands through `Artefact.path(segment_dir, ...)`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pacerplus.core.artefacts import read_json, read_npz
from pacerplus.core.errors import InputError
from pacerplus.core.names import path_component

if TYPE_CHECKING:  # the ground floor's own types; imported where read
    import numpy as np

    from pacerplus.core.heightgrid import HeightGrid
    from pacerplus.motion.clip import MotionClip


@dataclass(frozen=True)
class Artefact:
    stage: str  # the stage that writes it
    name: str  # file name under the stage's (pedestrian's) folder; may hold {variant}
    per_pedestrian: bool
    schema: str | None = None  # data_schemas/<schema> for JSON and metadata, where one exists
    doc: str = ""  # what it holds, one line

    def path(self, segment_dir: Path, pedestrian: str | None = None, **fields: str) -> Path:
        """RUN/<segment>/<stage>[/<pedestrian>]/<name>; `pedestrian` is the original id (encoded here)."""
        base = segment_dir / self.stage
        if self.per_pedestrian:
            if pedestrian is None:
                raise ValueError(f"{self.stage}/{self.name} is per pedestrian: give the pedestrian")
            base = base / path_component(pedestrian, "pedestrian id")
        return base / self.name.format(**fields)

    def pattern(self, **fields: str) -> str:
        """The Snakemake pattern, relative to RUN: {segment}/<stage>[/{pedestrian}]/<name>."""
        middle = "/{pedestrian}" if self.per_pedestrian else ""
        return f"{{segment}}/{self.stage}{middle}/{self.name.format(**fields)}"


# ingest
SEGMENT = Artefact("ingest", "segment.json", False, "artefacts/ingest_segment.schema.json",
                   "the segment's frames, pedestrians (ids -> folders) and what was refused or left out")
TRACK = Artefact("ingest", "track.json", True, "artefacts/ingest_pedestrian.schema.json", "one pedestrian's checked track")
FRAMES = Artefact("ingest", "frames.parquet", False, "artefacts/ingest_tables.columns.json",
                  "one row per log frame (vehicle_pose): times and which sensors have data")
EGO_POSES = Artefact("ingest", "ego_poses.parquet", False, "artefacts/ingest_tables.columns.json",
                     "the ego vehicle's world pose per frame")
TRACKS = Artefact("ingest", "tracks.parquet", False, "artefacts/ingest_tables.columns.json",
                  "pedestrian 3D boxes per frame, world and vehicle frame")
BOXES2D = Artefact("ingest", "boxes2d.parquet", False, "artefacts/ingest_tables.columns.json",
                   "pedestrian 2D boxes per frame and camera (camera_box or projected)")
HKP_CAMERA = Artefact("ingest", "hkp_camera.parquet", False, "artefacts/ingest_tables.columns.json",
                      "the log's labelled camera keypoints")
HKP_LIDAR = Artefact("ingest", "hkp_lidar.parquet", False, "artefacts/ingest_tables.columns.json",
                     "the log's labelled LiDAR keypoints, world and vehicle frame")
CAMERAS = Artefact("ingest", "cameras.json", False, "artefacts/ingest_cameras.schema.json",
                   "camera calibrations (intrinsics, extrinsics, image size)")
LIDAR = Artefact("ingest", "lidar.json", False, "artefacts/ingest_lidar.schema.json",
                 "LiDAR calibrations and points per frame")
# terrain
HEIGHTGRID = Artefact("terrain", "heightgrid.npz", False, "artefacts/terrain_heightgrid.schema.json",
                      "the terrain height grid (pacerplus.core.heightgrid)")
TERRAIN_JSON = Artefact("terrain", "terrain.json", False, "artefacts/terrain.schema.json",
                        "how the terrain was built: source, grid, settings, point and ground counts")
TERRAIN_PLY = Artefact("terrain", "terrain.ply", False, None, "the height grid as a triangle mesh")
HEIGHT_PNG = Artefact("terrain", "height.png", False, None, "the height grid as a colour image")
PEDESTRIAN_POINTS = Artefact("terrain", "pedestrian_points.npz", False, "artefacts/pedestrian_points.schema.json",
                             "the LiDAR returns inside each pedestrian's 3D box, per frame (world frame)")
# keypoints
KEYPOINTS = Artefact("keypoints", "keypoints.npz", True, "artefacts/keypoints.schema.json",
                     "per-frame 2D keypoints and confidences")
KEYPOINT_OVERLAY = Artefact("keypoints", "overlay_{frame:04d}.png", True, None,
                            "the keypoints drawn on the crop of log frame `frame` (an int)")
# pose3d
REFERENCE = Artefact("pose3d", "reference.npz", True, "artefacts/motion_clip.schema.json",
                     "the kinematic reference motion (pacerplus.motion.clip.MotionClip)")
# masks
MASK = Artefact("masks", "mask.npz", True, "artefacts/mask.schema.json", "per-frame, per-joint trust mask (0 / 1)")
MASK_PNG = Artefact("masks", "mask.png", True, None, "confidence and mask heat maps (joints x time)")
# simulate
SIM = Artefact("simulate", "{variant}/sim.npz", True, "artefacts/sim.schema.json",
               "the simulated motion of one variant, its PD targets and physics metadata")
# evaluate
METRICS = Artefact("evaluate", "metrics.parquet", False, None,
                   "one row per pedestrian, row (variant) and joint set; millimetres as the columns name")
EVAL_TABLE_MD = Artefact("evaluate", "table.md", False, None, "the main and tracked / infilled tables (Markdown)")
EVAL_TABLE_CSV = Artefact("evaluate", "table.csv", False, None, "the tables' aggregated numbers (CSV)")
EVAL_TABLE_TEX = Artefact("evaluate", "table.tex", False, None, "the tables (LaTeX, booktabs)")
EVAL_TABLES = Artefact("evaluate", "tables.json", False, "artefacts/evaluate_tables.schema.json",
                       "the tables as captions, headers and formatted cells (the report renders it)")
EVAL_SUMMARY = Artefact("evaluate", "evaluate.json", False, "artefacts/evaluate.schema.json",
                        "what was scored against what; rows and pedestrians left out and why")
EVAL_CURVES = Artefact("evaluate", "curves.npz", True, None, "per-frame G-MPJPE and MPJPE of every row (m)")
# report
REPORT = Artefact("report", "index.html", False, None, "the HTML report")
REPORT_JSON = Artefact("report", "report.json", False, "artefacts/report.schema.json",
                       "provenance and the list of what the report wrote")
REPORT_TABLE_MD = Artefact("report", "table.md", False, None, "evaluate's table.md, copied beside the page")
REPORT_TABLE_CSV = Artefact("report", "table.csv", False, None, "evaluate's table.csv, copied beside the page")
REPORT_TABLE_TEX = Artefact("report", "table.tex", False, None, "evaluate's table.tex, copied beside the page")
REPORT_TERRAIN_PNG = Artefact("report", "assets/terrain.png", False, None, "terrain height map with the trajectories")
REPORT_MASK_PNG = Artefact("report", "assets/{folder}_mask.png", False, None,
                           "a pedestrian's mask heat map (`folder`: the pedestrian's folder name)")
REPORT_CONFIDENCE_PNG = Artefact("report", "assets/{folder}_confidence.png", False, None,
                                 "a pedestrian's confidence curves per body part")
REPORT_ERRORS_PNG = Artefact("report", "assets/{folder}_errors.png", False, None, "a pedestrian's errors over time")
REPORT_VIDEO = Artefact("report", "assets/{folder}_side_by_side.mp4", False, None,
                        "camera crop | reference | simulation, side by side")
REPORT_EDIT_VIDEO = Artefact("report", "assets/edits/{edit}/{folder}_original_vs_edited.mp4", False, None,
                             "an animate edit's original | edited video of a pedestrian, copied beside the page")

ARTEFACTS: tuple[Artefact, ...] = tuple(v for v in list(globals().values()) if isinstance(v, Artefact))


def read_segment(segment_dir: Path) -> dict[str, Any]:
    """ingest's segment.json."""
    return read_json(SEGMENT.path(segment_dir))


def find_segment_dir(run_dir: Path, segment: str | None) -> Path:
    """RUN/<segment> of a run (`segment`: its name; None: the only one), or one InputError line."""
    if not run_dir.is_dir():
        raise InputError(f"{run_dir}: run folder not found")
    found = sorted(p.parent.parent for p in run_dir.glob(f"*/{SEGMENT.stage}/{SEGMENT.name}"))
    if not found:
        raise InputError(f"{run_dir}: no segment in the run (no <segment>/{SEGMENT.stage}/{SEGMENT.name}; run the pipeline first)")
    names = {d: read_segment(d)["segment"] for d in found}
    if segment is None:
        if len(found) > 1:
            raise InputError(f"{run_dir}: {len(found)} segments ({', '.join(sorted(names.values()))}): pick one with --segment")
        return found[0]
    seg_dir = run_dir / path_component(segment, "segment")
    if seg_dir not in names:
        raise InputError(f"{run_dir}: no segment {segment!r} (segments: {', '.join(sorted(names.values()))})")
    return seg_dir


def read_reference(segment_dir: Path, pedestrian: str) -> "MotionClip":
    """pose3d's reference motion, checked by MotionClip.load."""
    from pacerplus.motion.clip import MotionClip

    return MotionClip.load(REFERENCE.path(segment_dir, pedestrian))


def read_reference_conf(segment_dir: Path, pedestrian: str) -> "np.ndarray | None":
    """pose3d's per-frame joint confidences [T, 24] beside the reference motion (None without them)."""
    import numpy as np

    arrays, _ = read_npz(REFERENCE.path(segment_dir, pedestrian))
    return np.asarray(arrays["conf"], dtype=float) if "conf" in arrays else None


@dataclass(frozen=True)
class PedestrianPointSet:
    """One pedestrian's LiDAR returns from terrain's pedestrian_points.npz."""

    frame_index: "np.ndarray"  # [N] int: the log frame of each return
    timestamp_micros: "np.ndarray"  # [N] int
    xyz: "np.ndarray"  # [N, 3] world frame minus the origin shift (m)


def read_pedestrian_points(segment_dir: Path, pedestrian: str) -> PedestrianPointSet | None:
    """The returns on `pedestrian` (None where terrain wrote no pedestrian_points.npz; empty arrays
    where it has none for this pedestrian)."""
    import numpy as np

    path = PEDESTRIAN_POINTS.path(segment_dir)
    if not path.exists():
        return None
    arrays, meta = read_npz(path)
    ids = list(meta.get("pedestrians", []))
    keep = arrays["pedestrian"] == (ids.index(pedestrian) if pedestrian in ids else -1)
    return PedestrianPointSet(arrays["frame_index"][keep].astype(np.int64), arrays["timestamp_micros"][keep],
                              arrays["xyz"][keep].astype(np.float64))


def read_heightgrid(segment_dir: Path) -> "HeightGrid":
    """terrain's height grid."""
    from pacerplus.core.heightgrid import HeightGrid

    return HeightGrid.load(HEIGHTGRID.path(segment_dir))


@dataclass(frozen=True)
class Mask:
    """masks' mask.npz, checked."""

    mask: "np.ndarray"  # [T, 24] bool, 1 = tracked joint
    t: "np.ndarray"  # [T] frame times (s)
    meta: dict[str, Any]


def read_mask(segment_dir: Path, pedestrian: str, num_frames: int | None = None) -> Mask:
    """masks' mask.npz: 'mask' [T, 24] and 't' [T]; with `num_frames`, T must be that (the reference's)."""
    import numpy as np

    from pacerplus.core.errors import InputError

    path = MASK.path(segment_dir, pedestrian)
    arrays, meta = read_npz(path)
    if "mask" not in arrays or "t" not in arrays:
        raise InputError(f"{path}: expected arrays 'mask' [T,24] and 't' [T]")
    mask = np.asarray(arrays["mask"], dtype=bool)
    if mask.ndim != 2 or mask.shape != (len(arrays["t"]), 24):
        raise InputError(f"{path}: 'mask' has shape {mask.shape}, expected [T,24] matching 't'")
    if num_frames is not None and mask.shape[0] != num_frames:
        raise InputError(f"{path}: 'mask' has shape {mask.shape}, expected [{num_frames}, 24] like the reference")
    return Mask(mask, np.asarray(arrays["t"], dtype=float), meta)


def read_sim_motion(path: Path) -> "MotionClip":
    """simulate's sim.npz (or `pacerplus track`'s) as a MotionClip: qpos [T,76] -> root_pos, local_quat
    at 30 Hz, t0 = t[0]. Fall frames stay in the clip; meta holds `timestamps` (t, s), `fall_frames`,
    `pedestrian`, `variant`, `source` and the simulation's `software_version`."""
    import numpy as np

    from pacerplus.body.humanoid import QPOS_SIZE, frame_from_qpos
    from pacerplus.core.errors import InputError
    from pacerplus.motion.clip import DEFAULT_FPS as SIM_FPS, MotionClip  # sim.npz is at 30 Hz (its schema)

    arrays, meta = read_npz(path)
    missing = [k for k in ("qpos", "t", "fall") if k not in arrays]
    if missing:
        raise InputError(f"{path}: not a simulated motion (sim.npz): missing array(s) {', '.join(map(repr, missing))}")
    qpos, t, fall = (np.asarray(arrays[k]) for k in ("qpos", "t", "fall"))
    T = len(t)
    if T < 1 or t.ndim != 1 or qpos.shape != (T, QPOS_SIZE) or fall.shape != (T,):
        raise InputError(f"{path}: sim.npz arrays qpos {qpos.shape}, t {t.shape}, fall {fall.shape}: "
                         f"expected [T,{QPOS_SIZE}], [T], [T] with T >= 1")
    qpos, t = qpos.astype(float), t.astype(float)
    if not (np.isfinite(qpos).all() and np.isfinite(t).all()):
        raise InputError(f"{path}: sim.npz 'qpos' or 't' holds non-finite values")
    if np.any(np.linalg.norm(qpos[:, 3:7], axis=1) < 1e-9):
        raise InputError(f"{path}: sim.npz 'qpos' has a zero root quaternion")
    fps = float(meta.get("fps", SIM_FPS))
    if abs(fps - SIM_FPS) > 1e-9:
        raise InputError(f"{path}: sim.npz fps {fps} (expected {SIM_FPS:g})")
    if T > 1 and np.abs(np.diff(t) - 1.0 / SIM_FPS).max() > 1e-5:  # float64 at epoch seconds: ~1e-7
        raise InputError(f"{path}: sim.npz 't' is not a uniform {SIM_FPS:g} Hz time base")
    root_pos, local_quat = frame_from_qpos(qpos)
    info = {
        "source": str(path),
        "timestamps": [float(x) for x in t],
        "fall_frames": [int(k) for k in np.flatnonzero(fall.astype(bool))],
        "pedestrian": meta.get("pedestrian"),
        "variant": meta.get("variant"),
        "software_version": meta.get("software_version"),
    }
    return MotionClip(root_pos, local_quat, fps=SIM_FPS, t0=float(t[0]), meta=info)


# The log's ground truth (synthetic logs, written by pacerplus.synth; docs/INTERFACES.md,
# "Synthetic logs"): read by evaluate (the reference) and report (trajectories, rerun export).
def ground_truth_clip_path(log_dir: Path, segment: str, pedestrian: str) -> Path:
    """LOG/ground_truth/<segment>/pedestrians/<pedestrian folder>.npz: a MotionClip in the log's frame."""
    return Path(log_dir) / "ground_truth" / segment / "pedestrians" / f"{path_component(pedestrian, 'pedestrian id')}.npz"


def read_ground_truth_joints(path: Path) -> "tuple[MotionClip, np.ndarray]":
    """A ground-truth clip and its true world joints [T, 24, 3]: the file's stored `joint_pos` where the
    pedestrian has a body of its own (metadata `body_file`: limbs unlike the skeleton's, so FK of the
    rotations on the skeleton would be off), else FK on the skeleton (the stored copy is float32)."""
    import numpy as np

    from pacerplus.motion.clip import MotionClip

    clip = MotionClip.load(path)
    arrays, meta = read_npz(path)
    if meta.get("body_file"):
        return clip, arrays["joint_pos"].astype(np.float64)
    return clip, clip.joint_positions()


def ground_truth_terrain_path(log_dir: Path, segment: str) -> Path:
    """LOG/ground_truth/<segment>/terrain.npz: the scene's height grid in the log's frame."""
    return Path(log_dir) / "ground_truth" / segment / "terrain.npz"


# Snakemake's own files of each job under RUN (not stage artefacts): its log and its benchmark
# (wall s, peak memory, CPU s: what pacerplus.pipeline.eta's cost table was measured from).
JOB_FILE_SUFFIX = {"logs": ".log", "benchmarks": ".tsv"}


def job_file(kind: str, stage: str, per_pedestrian: bool) -> str:
    """The pattern, relative to RUN, of a job's `kind` file ("logs" or "benchmarks"):
    <kind>/{segment}/<stage>[/{pedestrian}]<suffix>."""
    middle = f"{stage}/{{pedestrian}}" if per_pedestrian else stage
    return f"{kind}/{{segment}}/{middle}{JOB_FILE_SUFFIX[kind]}"


# `pacerplus keypoints IMAGE --out DIR` (one picture, not a run): the files it writes in DIR.
IMAGE_KEYPOINTS = "keypoints.json"  # joints and landmarks in pixels (artefacts/keypoints_image.schema.json)
IMAGE_OVERLAY = "overlay.png"  # the skeleton drawn on the picture

# `pacerplus animate SPEC` on a run (pacerplus.animate, docs/animate.md): its edits go to
# RUN/<segment>/<ANIMATE_FOLDER>/<spec name>/, beside the stages' folders; the report stage shows them.
ANIMATE_FOLDER = "animate"
ANIMATE_SUMMARY = "animate.json"  # every pedestrian's metrics; an edited run pedestrian's also under `original`
ANIMATE_SPEC = "spec.yaml"  # the spec that was run
ANIMATE_REPORT = "report.md"  # the edited run pedestrians, original / edited (Markdown)
ANIMATE_COMPARE_VIDEO = "original_vs_edited.mp4"  # in <pedestrian folder>/: the run's simulation | the edited one

# `pacerplus track MOTION --out DIR` (one motion file, not a run): the files it writes in DIR.
TRACK_SIM = "sim.npz"  # the simulated motion, SIM's layout and schema (read_sim_motion reads it)
TRACK_METRICS = "metrics.json"  # the metrics against the input, the retargeting and the settings used
TRACK_METRICS_SCHEMA = "artefacts/track_metrics.schema.json"
TRACK_VIDEO = "side_by_side.mp4"  # input | simulation
TRACK_BVH = "sim.bvh"  # the simulated motion as BVH (our skeleton, metres, z up)

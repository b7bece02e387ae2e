"""Ground truth beside the log: per-pedestrian motion, per-joint visibility, terrain, scene.json.

Layout (docs/INTERFACES.md, "Synthetic logs"): DIR/ground_truth/<segment>/pedestrians/<ped>.npz,
visibility/<ped>.npz, terrain.npz, scene.json, and where the bodies vary bodies/<ped>.json.

Where a pedestrian has its own body (Scenario.bodies), its clip's rotations are those of that
body, and the true joint positions are the clip file's `joint_pos` array (FK on the body, which
`MotionClip.joint_positions()` cannot do: it uses the mean skeleton): read them with `truth_joints`.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from pacerplus.core.artefacts import read_npz, write_json, write_npz
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.motion.clip import SCHEMA as CLIP_SCHEMA
from pacerplus.motion.clip import MotionClip
from pacerplus.body.skeleton import SKELETON
from pacerplus.synth.bodies import Body
from pacerplus.synth.spec import Scenario

SCENE_SCHEMA = "artefacts/synth_scene.schema.json"
VISIBILITY_SCHEMA = "artefacts/synth_visibility.schema.json"


def truth_dir(out_dir: Path, segment: str) -> Path:
    return Path(out_dir) / "ground_truth" / segment


def scene_record(scenario: Scenario, segment: str, stamps: np.ndarray, prov: dict[str, Any], preset: str) -> dict[str, Any]:
    rec = json.loads(json.dumps(asdict(scenario)))  # tuples -> lists
    rec.update(segment=segment, preset=preset, frame_timestamps_micros=[int(s) for s in stamps], log_hz=10, motion_fps=30.0,
               camera_names=[c.name for c in scenario.cameras], pedestrian_ids=[p.ped_id for p in scenario.pedestrians],
               world_frame="scene frame: road along +x, z up, road surface z = 0", provenance=prov)
    return rec


def truth_joints(root: Path, ped: str) -> tuple[np.ndarray, np.ndarray]:
    """Times [T] (s) and true world joint positions [T, 24, 3] (float64) of a ground-truth pedestrian
    (`root` = truth_dir(...)): the clip file's `joint_pos`, right for bodies of their own too."""
    arrays, meta = read_npz(Path(root) / "pedestrians" / f"{ped}.npz")
    n = int(meta["num_frames"])
    return float(meta["t0"]) + np.arange(n) / float(meta["fps"]), arrays["joint_pos"].astype(np.float64)


def _save_clip(path: Path, clip: MotionClip, prov: dict[str, Any], joints: np.ndarray | None, body: Body | None) -> None:
    if body is None:
        clip.save(path, provenance=prov)
        return
    from pacerplus.core.config import validate

    meta = {**clip.to_meta(prov), "body_file": f"bodies/{path.stem}.json",
            "joint_pos_note": "FK on the pedestrian's own body (bodies/<ped>.json); the rotations are that body's"}
    validate(meta, CLIP_SCHEMA, str(path))
    write_npz(path, meta=meta, root_pos=clip.root_pos, local_quat=clip.local_quat,
              joint_pos=np.asarray(joints, np.float32))


def write_ground_truth(out_dir: Path, segment: str, scenario: Scenario, clips: list[MotionClip], visible: np.ndarray,
                       stamps: np.ndarray, grid: HeightGrid, prov: dict[str, Any], preset: str = "custom",
                       bodies: list[Body | None] | None = None, joints: list[np.ndarray] | None = None) -> Path:
    """Write every ground-truth artefact of a segment; returns its folder.

    `bodies` (None entries = mean skeleton) and their world joint positions `joints` [T, 24, 3]:
    each own body's record goes to bodies/<ped>.json and its joints into the clip file."""
    root = truth_dir(out_dir, segment)
    cam_names = np.array([c.name for c in scenario.cameras])
    bodies = bodies or [None] * len(clips)
    for i, (ped, clip) in enumerate(zip(scenario.pedestrians, clips)):
        clip.meta.update(pedestrian_id=ped.ped_id, segment=segment, frame="world")
        body = bodies[i]
        _save_clip(root / "pedestrians" / f"{ped.ped_id}.npz", clip, prov, None if joints is None else joints[i], body)
        if body is not None:
            write_json(root / "bodies" / f"{ped.ped_id}.json",
                       {**prov, "kind": "synth_body", "pedestrian_id": ped.ped_id, "segment": segment, **body.record()})
        meta = {**prov, "kind": "synth_visibility", "pedestrian_id": ped.ped_id, "segment": segment,
                "joint_names": list(SKELETON.names), "camera_names": cam_names.tolist(), "log_hz": 10}
        from pacerplus.core.config import validate

        validate(meta, VISIBILITY_SCHEMA, str(root / "visibility" / f"{ped.ped_id}.npz"))
        write_npz(root / "visibility" / f"{ped.ped_id}.npz", meta=meta, visible=visible[i],
                  timestamp_micros=stamps.astype(np.int64), camera_names=cam_names)
    grid.save(root / "terrain.npz", provenance={**prov, "kind": "heightgrid", "segment": segment})
    write_json(root / "scene.json", scene_record(scenario, segment, stamps, prov, preset), schema=SCENE_SCHEMA)
    return root

"""Ground truth beside the log: per-pedestrian motion, per-joint visibility, terrain, scene.json.

Layout (docs/INTERFACES.md, "Synthetic logs"): DIR/ground_truth/<segment>/pedestrians/<ped>.npz,
visibility/<ped>.npz, terrain.npz, scene.json.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from pacerplus.core.artefacts import write_json, write_npz
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.motion.clip import MotionClip
from pacerplus.body.skeleton import SKELETON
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


def write_ground_truth(out_dir: Path, segment: str, scenario: Scenario, clips: list[MotionClip], visible: np.ndarray,
                       stamps: np.ndarray, grid: HeightGrid, prov: dict[str, Any], preset: str = "custom") -> Path:
    """Write every ground-truth artefact of a segment; returns its folder."""
    root = truth_dir(out_dir, segment)
    cam_names = np.array([c.name for c in scenario.cameras])
    for i, (ped, clip) in enumerate(zip(scenario.pedestrians, clips)):
        clip.meta.update(pedestrian_id=ped.ped_id, segment=segment, frame="world")
        clip.save(root / "pedestrians" / f"{ped.ped_id}.npz", provenance=prov)
        meta = {**prov, "kind": "synth_visibility", "pedestrian_id": ped.ped_id, "segment": segment,
                "joint_names": list(SKELETON.names), "camera_names": cam_names.tolist(), "log_hz": 10}
        from pacerplus.core.config import validate

        validate(meta, VISIBILITY_SCHEMA, str(root / "visibility" / f"{ped.ped_id}.npz"))
        write_npz(root / "visibility" / f"{ped.ped_id}.npz", meta=meta, visible=visible[i],
                  timestamp_micros=stamps.astype(np.int64), camera_names=cam_names)
    grid.save(root / "terrain.npz", provenance={**prov, "kind": "heightgrid", "segment": segment})
    write_json(root / "scene.json", scene_record(scenario, segment, stamps, prov, preset), schema=SCENE_SCHEMA)
    return root

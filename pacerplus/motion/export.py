"""A simulated pedestrian's motion out to the tools people use: BVH (+ a JSON sidecar), AMASS-style
.npz or an animated glTF binary (.glb), in the run's world frame at 30 Hz, with the log's timestamps.

`export_motion(clip, fmt, out_dir, info)` writes one pedestrian; the file names come from the
pedestrian id through `pacerplus.core.names.path_component` (ids are data, never path syntax):
`<id>.<variant>.bvh` + `<id>.<variant>.json`, `<id>.<variant>.npz`, `<id>.<variant>.glb`.
What each file holds: docs/export.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pacerplus import __version__
from pacerplus.core.artefacts import write_json
from pacerplus.core.errors import InputError
from pacerplus.core.names import path_component
from pacerplus.motion.clip import MotionClip

FORMATS: dict[str, str] = {"bvh": ".bvh", "amass": ".npz", "glb": ".glb"}  # format -> extension
SIDECAR = ".json"  # beside a BVH, which has no place for timestamps
KIND = "pacerplus_motion_export"


@dataclass(frozen=True)
class ExportInfo:
    """Where an exported motion came from (goes into the sidecar, the .npz arrays, the glTF extras)."""

    segment: str
    pedestrian: str
    variant: str
    source: Path  # the sim.npz
    origin_shift: tuple[float, float, float] = (0.0, 0.0, 0.0)  # segment.json: world = Waymo world - shift
    extra: dict[str, Any] = field(default_factory=dict)


def output_paths(out_dir: Path, pedestrian: str, variant: str, fmt: str) -> list[Path]:
    """The files `export_motion` writes for one pedestrian: the motion file first, then its sidecar (BVH)."""
    if fmt not in FORMATS:
        raise InputError(f"unknown export format {fmt!r} (expected one of {', '.join(FORMATS)})")
    stem = f"{path_component(pedestrian, 'pedestrian id')}.{path_component(variant, 'variant')}"
    main = Path(out_dir) / f"{stem}{FORMATS[fmt]}"
    return [main, Path(out_dir) / f"{stem}{SIDECAR}"] if fmt == "bvh" else [main]


def timestamps(clip: MotionClip) -> np.ndarray:
    """[T] the frames' log times (s): the sim.npz 't' kept by `read_sim_motion`, else t0 + k / fps."""
    t = clip.meta.get("timestamps")
    return np.asarray(t, float) if t is not None and len(t) == clip.num_frames else clip.times


def fall_frames(clip: MotionClip) -> list[int]:
    return [int(k) for k in clip.meta.get("fall_frames", [])]


def record(clip: MotionClip, info: ExportInfo, fmt: str, file: Path) -> dict[str, Any]:
    """What the sidecar (and the glTF scene's extras) say about one exported motion."""
    return {
        "kind": KIND,
        "format": fmt,
        "file": file.name,
        "segment": info.segment,
        "pedestrian": info.pedestrian,
        "variant": info.variant,
        "fps": float(clip.fps),
        "num_frames": clip.num_frames,
        "t0": float(clip.t0),
        "timestamps": [float(x) for x in timestamps(clip)],
        "fall_frames": fall_frames(clip),
        "source": str(info.source),
        "software_version": __version__,
        "simulated_by": clip.meta.get("software_version"),
        "frame": "run world frame (segment world_frame minus origin_shift): x, y horizontal, z up; metres",
        "origin_shift": [float(v) for v in info.origin_shift],
        **info.extra,
    }


def export_motion(clip: MotionClip, fmt: str, out_dir: Path, info: ExportInfo) -> list[Path]:
    """Write one pedestrian's motion as `fmt` into `out_dir` (atomically); returns the paths written."""
    paths = output_paths(out_dir, info.pedestrian, info.variant, fmt)
    main = paths[0]
    rec = record(clip, info, fmt, main)
    if fmt == "bvh":
        from pacerplus.motion.bvh import write_bvh

        write_bvh(clip, main)
        write_json(paths[1], rec)
    elif fmt == "amass":
        from pacerplus.motion.amass import write_amass

        extra = {
            "timestamps": timestamps(clip),
            "t0": np.array(float(clip.t0)),
            "fall": np.isin(np.arange(clip.num_frames), fall_frames(clip)),
            "segment": np.array(info.segment),
            "pedestrian": np.array(info.pedestrian),
            "variant": np.array(info.variant),
            "source": np.array(str(info.source)),
            "software_version": np.array(__version__),
            "origin_shift": np.asarray(info.origin_shift, float),
        }
        write_amass(clip, main, up="z", extra=extra)
    else:
        from pacerplus.motion.gltf import write_glb

        write_glb(clip, main, name=f"{info.pedestrian} ({info.variant})", extras=rec)
    return paths

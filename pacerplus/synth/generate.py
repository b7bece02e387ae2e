"""Generate one synthetic segment: pose the scene per log frame, render, scan, label, write."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from pacerplus.core.artefacts import provenance
from pacerplus.body.skeleton import SKELETON
from pacerplus.io.waymo import writer as ww
from pacerplus.io.waymo.schema import TYPE_PEDESTRIAN
from pacerplus.synth import ego as ego_motion
from pacerplus.synth import labels as lab
from pacerplus.synth.lidar import TopLidar
from pacerplus.synth.motion import pedestrian_motions
from pacerplus.synth.pedestrians import PosedClip, pose_pedestrian
from pacerplus.synth.render import CameraRenderer, encode_jpeg
from pacerplus.synth.scene import Scene, build_scene
from pacerplus.synth.sensors import CAMERA_IDS, TOP_LASER, intrinsic, vehicle_from_camera
from pacerplus.synth.spec import Scenario
from pacerplus.synth.terrain import height_grid, terrain_height
from pacerplus.synth.truth import write_ground_truth

log = logging.getLogger(__name__)

LOG_HZ = 10
T0_MICROS = 1_700_000_000_000_000  # first frame's timestamp (fixed, so output is reproducible)


@dataclass
class Timings:
    """Wall and CPU seconds spent per component (for the benchmark)."""

    seconds: dict[str, float] = field(default_factory=dict)
    cpu_seconds: dict[str, float] = field(default_factory=dict)
    frames: int = 0

    def add(self, key: str, since: tuple[float, float]) -> None:
        """Add the wall and CPU time elapsed since `since` (a `clock()` reading) to `key`."""
        wall, cpu = clock()
        self.seconds[key] = self.seconds.get(key, 0.0) + wall - since[0]
        self.cpu_seconds[key] = self.cpu_seconds.get(key, 0.0) + cpu - since[1]


def clock() -> tuple[float, float]:
    """(wall, process CPU) seconds."""
    return time.perf_counter(), time.process_time()


def log_timestamps(duration: float) -> np.ndarray:
    n = int(round(duration * LOG_HZ))
    return T0_MICROS + np.arange(n, dtype=np.int64) * (1_000_000 // LOG_HZ)


def generate_segment(scenario: Scenario, segment: str, out_dir: Path, seed: int,
                     progress: Callable[[int, int], None] | None = None, preset: str = "custom") -> Timings:
    """Write `segment`'s Waymo v2 components under out_dir and its ground truth beside them."""
    timings = Timings()
    tic = clock()
    stamps = log_timestamps(scenario.duration)
    t_log = (stamps - T0_MICROS) * 1e-6
    t0 = T0_MICROS * 1e-6
    ground = lambda x, y: terrain_height(scenario.terrain, x, y)  # noqa: E731
    clips, posed, bodies = pedestrian_motions(scenario, float(t_log[-1]), t0, ground)
    scene = build_scene(scenario, [p.skeleton for p in posed])
    poses = ego_motion.world_from_vehicle(scenario.ego, t_log)
    ego_vel = ego_motion.velocity_world(scenario.ego, t_log)
    lidar = TopLidar(scenario.lidar, seed=(int(seed), scenario.name))
    cams = scenario.cameras
    intr = {c.name: intrinsic(c, scenario.width, scenario.height) for c in cams}
    extr = {c.name: vehicle_from_camera(c) for c in cams}
    renderer = CameraRenderer(scene, scenario.width, scenario.height)
    visible = np.zeros((len(clips), len(stamps), len(cams), SKELETON.num_joints), bool)
    timings.add("setup", tic)
    prov = provenance({"synth": {"preset": preset, "scenario": scenario.name, "width": scenario.width,
                                 "height": scenario.height}}, seed)
    state: dict = {}  # carried from frame to frame: the pedestrians' previous 3D boxes
    with ww.SegmentWriter(out_dir, segment) as w, _closing(renderer):
        for c in cams:
            w.add("camera_calibration", ww.camera_calibration_row(CAMERA_IDS[c.name], intr[c.name], extr[c.name],
                                                                 scenario.width, scenario.height))
        w.add("lidar_calibration", ww.lidar_calibration_row(TOP_LASER, lidar.extrinsic, scenario.lidar.inclination_min,
                                                            scenario.lidar.inclination_max, lidar.inclinations))
        for k, ts in enumerate(stamps):
            _frame(scene, scenario, posed, k, int(ts), poses[k], ego_vel[k], renderer, lidar, intr, extr, visible, w, timings,
                   state)
            timings.frames += 1
            if progress is not None:
                progress(k + 1, len(stamps))
        for folder in ("camera_box", "camera_hkp", "lidar_hkp", "lidar_box", "camera_to_lidar_box_association"):
            w.declare(folder)
    tic = clock()
    grid = height_grid(scenario.terrain, scenario.grid_extent, scenario.grid_cell)
    write_ground_truth(out_dir, segment, scenario, clips, visible, stamps, grid, prov, preset,
                       bodies=bodies, joints=[p.positions for p in posed])
    timings.add("ground_truth", tic)
    return timings


@contextmanager
def _closing(renderer: CameraRenderer) -> Iterator[CameraRenderer]:
    try:
        yield renderer
    finally:
        renderer.close()


def _frame(scene: Scene, scenario: Scenario, posed: list[PosedClip], k: int, ts: int, wfv: np.ndarray,
           vel: np.ndarray, renderer: CameraRenderer, lidar: TopLidar, intr: dict, extr: dict,
           visible: np.ndarray, w: ww.SegmentWriter, timings: Timings, state: dict) -> None:
    tic = clock()
    t = (ts - T0_MICROS) * 1e-6
    frames = [p.frame_at(p.clip.t0 + t) for p in posed]
    for i, p in enumerate(posed):
        pose_pedestrian(scene.data, scene.ped_mocap[i], p, frames[i])
    scene.set_ego_pose(wfv)
    mujoco.mj_forward(scene.model, scene.data)
    w.add("vehicle_pose", ww.vehicle_pose_row(ts, wfv))
    vfw = np.linalg.inv(wfv)
    timings.add("pose", tic)

    boxes = [lab.pedestrian_box(scene.model, scene.data, scene.ped_geoms(i), p.rotations[frames[i]][0])
             for i, p in enumerate(posed)]
    last_boxes = state.get("boxes")
    state["boxes"] = boxes
    view_key = np.ascontiguousarray(wfv).tobytes()
    for c_idx, cam in enumerate(scenario.cameras):
        tic = clock()
        in_view = any(lab.box_in_view(b.corners(), wfv, extr[cam.name], intr[cam.name], scenario.width,
                                      scenario.height) for b in boxes)
        # only the pedestrians move: while the ego stands, re-render just where each one is or was
        moved = [lab.pixel_window([b.corners(), prev.corners()], wfv, extr[cam.name], intr[cam.name], scenario.width,
                                  scenario.height) for b, prev in zip(boxes, last_boxes or boxes)]
        rgb = renderer.render_rgb_reusing(cam.name, view_key, [m for m in moved if m is not None])
        window = lab.pixel_window([b.corners() for b in boxes], wfv, extr[cam.name], intr[cam.name], scenario.width,
                                  scenario.height) if in_view else None
        pix = renderer.segment_pixels(scene.geom_owner >= 0, window) if window is not None else None
        timings.add("render", tic)
        tic = clock()
        w.add("camera_image", ww.camera_image_row(ts, CAMERA_IDS[cam.name], encode_jpeg(rgb), wfv, linear_velocity=vel))
        timings.add("jpeg", tic)
        if pix is None:  # no pedestrian can be in this image: nothing visible, no boxes
            continue
        tic = clock()
        owner, joint = scene.geom_owner[pix.geom], scene.geom_joint[pix.geom]
        eye = (wfv @ extr[cam.name])[:3, 3]
        for i, p in enumerate(posed):
            mine = owner == i
            if not mine.any():
                continue
            rows, cols = pix.rows[mine], pix.cols[mine]
            r0, c0 = int(rows.min()), int(cols.min())
            seg_joint = np.full((int(rows.max()) - r0 + 1, int(cols.max()) - c0 + 1), -1, dtype=np.int64)
            seg_joint[rows - r0, cols - c0] = joint[mine]
            crop = dict(image_shape=pix.shape, offset=(r0, c0))
            jp, jr = p.positions[frames[i]], p.rotations[frames[i]]
            uv, front = lab.project_world(jp, wfv, extr[cam.name], intr[cam.name])
            visible[i, k, c_idx] = lab.point_visibility(uv, front, np.arange(SKELETON.num_joints), seg_joint, **crop)
            box = lab.pixel_box(rows, cols)
            if box is None:
                continue
            ped_id = scene.ped_ids[i]
            obj = f"{ped_id}-{cam.name}"
            w.add("camera_box", ww.camera_box_row(ts, CAMERA_IDS[cam.name], obj, box[0], box[1], TYPE_PEDESTRIAN))
            w.add("camera_to_lidar_box_association", ww.association_row(ts, CAMERA_IDS[cam.name], obj, ped_id))
            kp, kj, kn = lab.keypoints_world(jp, jr, head_scale(p))
            kuv, kfront = lab.project_world(kp, wfv, extr[cam.name], intr[cam.name])
            occluded = ~(lab.point_visibility(kuv, kfront, kj, seg_joint, **crop) & lab.facing(kp, kn, eye))
            inside = kfront & (kuv[:, 0] >= 0) & (kuv[:, 0] < scenario.width) & (kuv[:, 1] >= 0) & (kuv[:, 1] < scenario.height)
            if inside.any():
                xyz_cam = lab.camera_points(kp, wfv, extr[cam.name])
                w.add("camera_hkp", ww.camera_hkp_row(ts, CAMERA_IDS[cam.name], obj, lab.KEYPOINT_TYPES[inside],
                                                      kuv[inside], occluded[inside], xyz_cam[inside], occluded[inside]))
        timings.add("labels", tic)

    tic = clock()
    scan = lidar.scan(scene, wfv, [b.corners() for b in boxes])
    w.add("lidar", ww.lidar_row(ts, TOP_LASER, scan.range_image))
    timings.add("lidar", tic)

    tic = clock()
    hit_owner = np.where(scan.geom >= 0, scene.geom_owner[np.maximum(scan.geom, 0)], -99)
    origin = (wfv @ lidar.extrinsic)[:3, 3]
    for i, p in enumerate(posed):
        f = frames[i]
        jp, jr = p.positions[f], p.rotations[f]
        box3 = boxes[i]
        fm, fp = max(f - 1, 0), min(f + 1, len(p.positions) - 1)
        dt = max(fp - fm, 1) / p.clip.fps
        v_world = (p.positions[fp, 0] - p.positions[fm, 0]) / dt
        acc_world = (p.positions[fp, 0] - 2 * p.positions[f, 0] + p.positions[fm, 0]) / (dt / 2) ** 2 if fp - fm == 2 else np.zeros(3)
        centre_v = vfw[:3, :3] @ box3.centre + vfw[:3, 3]
        heading_v = float(np.arctan2(np.sin(box3.heading - _yaw(wfv)), np.cos(box3.heading - _yaw(wfv))))
        n_pts = int((hit_owner == i).sum())
        ped_id = scene.ped_ids[i]
        w.add("lidar_box", ww.lidar_box_row(ts, ped_id, centre_v, box3.size, heading_v, TYPE_PEDESTRIAN,
                                            speed=vfw[:3, :3] @ v_world, acceleration=vfw[:3, :3] @ acc_world,
                                            num_lidar_points=n_pts))
        kp, kj, _ = lab.keypoints_world(jp, jr, head_scale(p))
        occ = ~_lidar_sees(scene, origin, kp, kj, i)
        w.add("lidar_hkp", ww.lidar_hkp_row(ts, ped_id, lab.KEYPOINT_TYPES, kp @ vfw[:3, :3].T + vfw[:3, 3], occ))
    timings.add("labels", tic)


def head_scale(posed: PosedClip) -> float:
    """The pedestrian's head size relative to the mean skeleton's (1 for the mean skeleton)."""
    head = SKELETON.index("Head")
    return float(posed.skeleton.geoms[head]["sphere"]) / float(SKELETON.geoms[head]["sphere"])


def _yaw(m: np.ndarray) -> float:
    return float(np.arctan2(m[1, 0], m[0, 0]))


def _lidar_sees(scene: Scene, origin: np.ndarray, points: np.ndarray, joints: np.ndarray, ped: int) -> np.ndarray:
    """[K] bool: the LiDAR ray towards each keypoint first hits a shape of that keypoint's body part."""
    d = points - origin
    dist = np.linalg.norm(d, axis=1)
    dirs = d / dist[:, None]
    n = len(points)
    geom = np.full(n, -1, dtype=np.int32)
    hit = np.full(n, -1.0)
    groups = np.array([1, 1, 1, 0, 0, 0], np.uint8)  # terrain, props, pedestrians (no decals)
    mujoco.mj_multiRay(scene.model, scene.data, origin, dirs.ravel(), groups, 1, -1, geom, hit, None, n, 200.0)
    ok = np.zeros(n, bool)
    for i in range(n):
        g = geom[i]
        if g >= 0 and scene.geom_owner[g] == ped:
            ok[i] = scene.geom_joint[g] in lab.NEIGHBOURS[int(joints[i])]
    return ok


def generate_preset(preset: str, seed: int, out_dir: str | Path, width: int | None = None, height: int | None = None,
                    only: list[str] | None = None,
                    progress: Callable[[str, int, int], None] | None = None) -> list[tuple[str, Timings]]:
    """Generate every scenario of a preset under out_dir; returns (segment, timings) per scenario."""
    from pacerplus.core.errors import InputError
    from pacerplus.synth.presets import preset_scenarios, segment_name

    scenarios = preset_scenarios(preset, seed, width, height)
    if only:
        unknown = sorted(set(only) - {s.name for s in scenarios})
        if unknown:
            raise InputError(f"--only {','.join(unknown)}: not in preset {preset!r} "
                             f"(scenarios: {', '.join(s.name for s in scenarios)})")
        scenarios = [s for s in scenarios if s.name in only]
    results = []
    for sc in scenarios:
        segment = segment_name(preset, sc, seed)
        cb = (lambda done, total, seg=segment: progress(seg, done, total)) if progress else None
        results.append((segment, generate_segment(sc, segment, Path(out_dir), seed, progress=cb, preset=preset)))
    return results

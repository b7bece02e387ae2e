"""The log's camera for `pacerplus animate`'s scene video: a run's (ingest's cameras.json and ego poses; the
log's camera_image under the bodies when `scene.run.log` names the log) or a synth preset's (its camera
specs and the ego's drive). Rendered with MuJoCo as that pinhole camera (lens distortion ignored): a
symmetric frustum wide enough for the log's principal point, cropped so the principal point lands where
the log has it. docs/animate.md.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import mujoco
import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from pacerplus.core.errors import InputError
from pacerplus.core.heightgrid import HeightGrid

ImageLoader = Callable[[], tuple[np.ndarray, list[bytes]]]  # -> (times [N] s, JPEG bytes per time)


@dataclass(frozen=True)
class LogCamera:
    """One camera of the log: its calibration and the vehicle's pose over time (the scene's time base)."""

    name: str
    intrinsic: np.ndarray  # [4+]: f_u, f_v, c_u, c_v in px of the log image (distortion ignored)
    vehicle_from_camera: np.ndarray  # [4, 4]: the Waymo camera frame (x forward, y left, z up) in the vehicle frame
    width: int  # px of the log image
    height: int
    times: np.ndarray  # [F] s, sorted
    world_from_vehicle: np.ndarray  # [F, 4, 4]
    images: ImageLoader | None = None  # the log's pictures of this camera (None: none to draw over)

    def output_size(self, width: int) -> tuple[int, int]:
        """(w, h) of a video `width` px wide with the log image's aspect (both even)."""
        w = width - width % 2
        h = int(round(self.height * w / self.width / 2)) * 2
        return w, max(h, 2)

    def scaled_intrinsic(self, width: int) -> np.ndarray:
        """[4] f_u, f_v, c_u, c_v in px of the `width`-px video."""
        return np.asarray(self.intrinsic[:4], float) * (self.output_size(width)[0] / self.width)

    def poses_at(self, t: np.ndarray) -> np.ndarray:
        """[N, 4, 4] world_from_vehicle at times t (linear / slerp between the log's poses, held outside)."""
        t = np.clip(np.atleast_1d(np.asarray(t, float)), self.times[0], self.times[-1])
        out = np.tile(np.eye(4), (len(t), 1, 1))
        if len(self.times) == 1:
            out[:] = self.world_from_vehicle[0]
            return out
        for i in range(3):
            out[:, i, 3] = np.interp(t, self.times, self.world_from_vehicle[:, i, 3])
        out[:, :3, :3] = Slerp(self.times, Rotation.from_matrix(self.world_from_vehicle[:, :3, :3]))(t).as_matrix()
        return out

    def project(self, points_world: np.ndarray, world_from_vehicle: np.ndarray, width: int) -> np.ndarray:
        """[N, 2] pixels of world points in the `width`-px video (the log's projection, scaled)."""
        from pacerplus.stages.keypoints.facing import project

        return project(np.asarray(points_world, float), world_from_vehicle, self.vehicle_from_camera,
                       self.scaled_intrinsic(width))


def run_camera(seg_dir: Path, log_dir: Path | None, segment: str, name: str, where: str) -> LogCamera:
    """Camera `name` of a run's segment: ingest's cameras.json and ego_poses.parquet; with `log_dir`, its images."""
    from pacerplus.core.artefacts import read_json, read_parquet
    from pacerplus.core.catalogue import CAMERAS, EGO_POSES

    for art in (CAMERAS, EGO_POSES):
        if not art.path(seg_dir).is_file():
            raise InputError(f"{where}: camera {name!r}: {art.path(seg_dir)} not found (the run's ingest stage writes it)")
    cams = {c["name"]: c for c in read_json(CAMERAS.path(seg_dir))["cameras"]}
    if name not in cams:
        raise InputError(f"{where}: the log has no camera {name!r}; cameras: {', '.join(cams)}")
    c = cams[name]
    ego = read_parquet(EGO_POSES.path(seg_dir), columns=["t", "world_from_vehicle"]).to_pydict()
    order = np.argsort(ego["t"])
    times = np.asarray(ego["t"], float)[order]
    poses = np.asarray(ego["world_from_vehicle"], float).reshape(-1, 4, 4)[order]
    images = None
    if log_dir is not None:
        if not Path(log_dir).is_dir():
            raise InputError(f"{where}: log folder {log_dir} not found")
        images = lambda: log_images(Path(log_dir), segment, int(c["camera_name"]), seg_dir)  # noqa: E731
    return LogCamera(name, np.asarray(c["intrinsic_vector"], float), np.asarray(c["vehicle_from_camera"], float),
                     int(c["width"]), int(c["height"]), times, poses, images)


def log_images(log_dir: Path, segment: str, camera: int, seg_dir: Path) -> tuple[np.ndarray, list[bytes]]:
    """(times s, JPEG bytes) of one camera from the log's camera_image (times as ingest's frames: micros / 1e6)."""
    from pacerplus.io.waymo.reader import SegmentReader
    from pacerplus.io.waymo.schema import CAMERA, component

    reader = SegmentReader(log_dir, segment)
    if not reader.has("camera_image"):
        return np.zeros(0), []
    col = component("camera_image").col("image")
    times, jpegs = [], []
    for ts, rows in reader.iter_frames("camera_image", columns=[CAMERA, col]):
        names = rows.column(CAMERA).to_pylist()
        if camera in names:
            times.append(ts / 1e6)
            jpegs.append(rows.column(col)[names.index(camera)].as_py())
    order = np.argsort(times)
    return np.asarray(times, float)[order], [jpegs[i] for i in order]


def preset_camera(scenario, name: str, where: str) -> LogCamera:
    """Camera `name` of a synth scenario (pacerplus.synth.sensors), the ego's drive sampled at 30 Hz; no images."""
    from pacerplus.synth.ego import world_from_vehicle
    from pacerplus.synth.sensors import intrinsic, vehicle_from_camera

    cams = {c.name: c for c in scenario.cameras}
    if name not in cams:
        raise InputError(f"{where}: the scenario {scenario.name!r} has no camera {name!r}; cameras: {', '.join(cams)}")
    c = cams[name]
    times = np.arange(int(round(scenario.duration * 30)) + 1) / 30.0
    return LogCamera(name, intrinsic(c, scenario.width, scenario.height), vehicle_from_camera(c), scenario.width,
                     scenario.height, times, world_from_vehicle(scenario.ego, times))


# Columns: the MuJoCo camera axes (right, up, back) in the Waymo camera frame (x forward, y left, z up).
WAYMO_FROM_MUJOCO_CAM = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
HIDDEN_Z = -1000.0  # m: where a pedestrian outside its time span is put (out of every view)


class LogCameraRenderer:
    """Every pedestrian, the terrain and props seen by a LogCamera: `render` gives the frame and which
    pixels show a body; with a log image, the bodies' pixels are drawn over it (the rest is the image)."""

    def __init__(self, cam: LogCamera, n_peds: int, terrain: HeightGrid | None, props: tuple, width: int) -> None:
        from pacerplus.animate.video import scene_spec
        from pacerplus.body.humanoid import humanoid_index

        self.cam, self.width = cam, width
        self.w, self.h = cam.output_size(width)
        fu, fv, cu, cv = cam.scaled_intrinsic(width)
        self.stretch = fu / fv  # non-square pixels: the canvas (square pixels, focal f_v) is resized by this across
        half_w = int(np.ceil(max(cu, self.w - cu) / self.stretch)) + 1
        half_h = int(np.ceil(max(cv, self.h - cv))) + 1
        self.canvas = (2 * half_w, 2 * half_h)
        spec = scene_spec(n_peds, terrain, props, *self.canvas)
        body = spec.worldbody.add_body(name="logcam", mocap=True)
        body.add_camera(name="logcam", fovy=float(np.degrees(2 * np.arctan(half_h / fv))))
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.index = [humanoid_index(self.model, f"p{i}/") for i in range(n_peds)]
        bodies = np.concatenate([ix.body_ids for ix in self.index]) if n_peds else np.zeros(0, int)
        self.body_geom = np.isin(self.model.geom_bodyid, bodies)
        self.mocap = int(self.model.body_mocapid[self.model.body("logcam").id])
        self.cam_id = self.model.camera("logcam").id
        self.renderer = mujoco.Renderer(self.model, height=self.canvas[1], width=self.canvas[0])
        cw = int(round(self.canvas[0] * self.stretch))
        self.crop = (int(round(cw / 2 - cu)), int(round(self.canvas[1] / 2 - cv)))

    def _fit(self, img: np.ndarray) -> np.ndarray:
        if abs(self.stretch - 1) > 1e-6:
            img = cv2.resize(img, (int(round(img.shape[1] * self.stretch)), img.shape[0]), interpolation=cv2.INTER_NEAREST)
        x0, y0 = self.crop
        return img[y0:y0 + self.h, x0:x0 + self.w]

    def render(self, qpos: list[np.ndarray | None], world_from_vehicle: np.ndarray,
               image: np.ndarray | None = None, mask: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """([h, w, 3] uint8 frame, [h, w] bool body pixels): pedestrian i at qpos[i] (None: not drawn),
        the camera where the vehicle is at `world_from_vehicle`; `image` ([h, w, 3] RGB): drawn under the bodies.
        Without an image and `mask` false the body pixels are not found (one render pass, not two): None."""
        from pacerplus.body.humanoid import QPOS_SIZE

        for ix, q in zip(self.index, qpos):
            q = np.asarray(q, float)[:QPOS_SIZE].copy() if q is not None else np.r_[0.0, 0.0, HIDDEN_Z, 1.0, np.zeros(QPOS_SIZE - 4)]
            self.data.qpos[ix.qpos_slice] = q
        world_cam = world_from_vehicle @ self.cam.vehicle_from_camera
        self.data.mocap_pos[self.mocap] = world_cam[:3, 3]
        x, y, z, w = Rotation.from_matrix(world_cam[:3, :3] @ WAYMO_FROM_MUJOCO_CAM).as_quat()
        self.data.mocap_quat[self.mocap] = [w, x, y, z]
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)
        self.renderer.update_scene(self.data, camera=self.cam_id)
        rgb = self._fit(self.renderer.render().copy())
        if image is None and not mask:
            return np.ascontiguousarray(rgb), None
        self.renderer.enable_segmentation_rendering()
        try:
            seg = self._fit(self.renderer.render().copy())
        finally:
            self.renderer.disable_segmentation_rendering()
        ids, types = seg[..., 0], seg[..., 1]
        is_geom = (types == int(mujoco.mjtObj.mjOBJ_GEOM)) & (ids >= 0)
        body = np.zeros(ids.shape, bool)
        body[is_geom] = self.body_geom[ids[is_geom]]
        if image is not None:
            rgb = np.where(body[..., None], rgb, image)
        return np.ascontiguousarray(rgb), body

    def close(self) -> None:
        self.renderer.close()


def decode(jpeg: bytes, size: tuple[int, int]) -> np.ndarray:
    """A log JPEG as [h, w, 3] RGB at `size` (w, h); grey where it does not decode."""
    bgr = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        return np.full((size[1], size[0], 3), 40, np.uint8)
    return cv2.cvtColor(cv2.resize(bgr, size, interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2RGB)

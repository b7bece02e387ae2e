"""Offscreen camera rendering (RGB + per-pixel geom segmentation) with mujoco.Renderer."""

from __future__ import annotations

import cv2
import mujoco
import numpy as np

from pacerplus.synth.scene import Scene

NO_GEOM = -1


class CameraRenderer:
    """Renders a scene's cameras; one OpenGL context for all of them (same size)."""

    def __init__(self, scene: Scene, width: int, height: int) -> None:
        self.scene = scene
        self.renderer = mujoco.Renderer(scene.model, height=height, width=width)
        self.option = mujoco.MjvOption()
        for group in range(6):
            self.option.geomgroup[group] = 1

    def render(self, camera: str, segmentation: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """RGB [H, W, 3] uint8 and geom id per pixel [H, W] int (NO_GEOM where there is sky).

        With `segmentation` False the second pass is skipped and every pixel is NO_GEOM.
        """
        r = self.renderer
        r.update_scene(self.scene.data, camera=self.scene.camera_ids[camera], scene_option=self.option)
        rgb = r.render().copy()
        if not segmentation:
            return rgb, np.full(rgb.shape[:2], NO_GEOM, dtype=np.int32)
        r.enable_segmentation_rendering()
        try:
            seg = r.render()
        finally:
            r.disable_segmentation_rendering()
        geom = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], NO_GEOM).astype(np.int32)
        return rgb, geom

    def close(self) -> None:
        self.renderer.close()


def encode_jpeg(rgb: np.ndarray, quality: int = 92) -> bytes:
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return buf.tobytes()

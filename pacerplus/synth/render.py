"""Offscreen camera rendering (RGB + per-pixel geom segmentation) with mujoco.Renderer.

The segmentation pass renders MuJoCo's id colours (segid + 1 packed in R, G, B) as a plain RGB
image and decodes only what the caller needs: the pixels of chosen geoms (sparse, for labels) or,
for tests and tools, a dense geom-id image.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import mujoco
import numpy as np

from pacerplus.synth.scene import Scene

NO_GEOM = -1
_SEG_FLAGS = (mujoco.mjtRndFlag.mjRND_SEGMENT, mujoco.mjtRndFlag.mjRND_IDCOLOR)


@dataclass(frozen=True)
class GeomPixels:
    """Pixels (row-major order) that show one of the chosen geoms: row, column and geom id each."""

    rows: np.ndarray  # [N] int
    cols: np.ndarray  # [N] int
    geom: np.ndarray  # [N] int: model geom id
    shape: tuple[int, int]  # image (H, W)

    def dense(self) -> np.ndarray:
        """[H, W] int32 geom id image (NO_GEOM where none of the chosen geoms is seen)."""
        out = np.full(self.shape, NO_GEOM, dtype=np.int32)
        out[self.rows, self.cols] = self.geom
        return out


class CameraRenderer:
    """Renders a scene's cameras; one OpenGL context for all of them (same size)."""

    def __init__(self, scene: Scene, width: int, height: int) -> None:
        self.scene = scene
        self.renderer = mujoco.Renderer(scene.model, height=height, width=width)
        self.option = mujoco.MjvOption()
        for group in range(6):
            self.option.geomgroup[group] = 1

    def render_rgb(self, camera: str) -> np.ndarray:
        """RGB [H, W, 3] uint8 of a camera (also prepares `segment_pixels` for the same view)."""
        self.renderer.update_scene(self.scene.data, camera=self.scene.camera_ids[camera], scene_option=self.option)
        return self.renderer.render()

    def segment_pixels(self, keep: np.ndarray) -> GeomPixels:
        """The pixels of the last `render_rgb` view whose front-most geom g has keep[g] (bool [ngeom])."""
        code = self._segid_lut(keep)[self._segment_ids()]
        rows, cols = np.nonzero(code >= 0)
        return GeomPixels(rows=rows, cols=cols, geom=code[rows, cols].astype(np.int64), shape=code.shape)

    def render(self, camera: str, segmentation: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """RGB [H, W, 3] uint8 and geom id per pixel [H, W] int (NO_GEOM where there is sky).

        With `segmentation` False the second pass is skipped and every pixel is NO_GEOM.
        """
        rgb = self.render_rgb(camera)
        if not segmentation:
            return rgb, np.full(rgb.shape[:2], NO_GEOM, dtype=np.int32)
        every = np.ones(self.scene.model.ngeom, bool)
        return rgb, self._segid_lut(every)[self._segment_ids()].astype(np.int32)

    def _segment_ids(self) -> np.ndarray:
        """[H, W] segid + 1 of the front-most scene geom per pixel (0 = none), from an id-colour render."""
        flags = self.renderer.scene.flags
        saved = flags.copy()
        for f in _SEG_FLAGS:
            flags[f] = True
        try:
            img = self.renderer.render()
        finally:
            np.copyto(flags, saved)
        if self.renderer.scene.ngeom + 1 < 1 << 16:  # blue is 0: read red + 256 green as one uint16
            return np.ascontiguousarray(img[..., :2]).view(np.uint16)[..., 0]
        img = img.astype(np.int32)
        return img[..., 0] | (img[..., 1] << 8) | (img[..., 2] << 16)

    def _segid_lut(self, keep: np.ndarray) -> np.ndarray:
        """[scene ngeom + 1] model geom id (or NO_GEOM) per segid + 1, for model geoms with keep[g]."""
        scn = self.renderer.scene
        lut = np.full(scn.ngeom + 1, NO_GEOM, dtype=np.int32)
        geom_type = int(mujoco.mjtObj.mjOBJ_GEOM)
        for g in scn.geoms[: scn.ngeom]:
            if g.segid >= 0 and g.objtype == geom_type and keep[g.objid]:
                lut[g.segid + 1] = g.objid
        return lut

    def close(self) -> None:
        self.renderer.close()


def encode_jpeg(rgb: np.ndarray, quality: int = 92) -> bytes:
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return buf.tobytes()

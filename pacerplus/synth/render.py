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
        self._last: dict[str, tuple[bytes, np.ndarray]] = {}  # camera -> (view key, its last RGB image)

    def render_rgb(self, camera: str) -> np.ndarray:
        """RGB [H, W, 3] uint8 of a camera (also prepares `segment_pixels` for the same view)."""
        self.renderer.update_scene(self.scene.data, camera=self.scene.camera_ids[camera], scene_option=self.option)
        return self.renderer.render()

    def render_rgb_reusing(self, camera: str, view_key: bytes, windows: list[tuple[int, int, int, int]]) -> np.ndarray:
        """RGB [H, W, 3] of a camera, like `render_rgb`; when `view_key` (e.g. the ego pose) is that of the
        camera's previous image, only `windows` (row0, row1, col0, col1) are rendered again and pasted
        into a copy of it. The windows must hold every pixel that can have changed since (the moving
        things now and at the previous image); window pixels match a full render to 1-2 levels of 255."""
        self.renderer.update_scene(self.scene.data, camera=self.scene.camera_ids[camera], scene_option=self.option)
        last = self._last.get(camera)
        if last is None or last[0] != view_key:
            img = self.renderer.render()
        else:
            img = last[1].copy()
            for r0, r1, c0, c1 in windows:
                img[r0:r1, c0:c1] = self._render_window(r0, r1, c0, c1)
        self._last[camera] = (view_key, img)
        return img

    def segment_pixels(self, keep: np.ndarray, roi: tuple[int, int, int, int] | None = None) -> GeomPixels:
        """The pixels of the last `render_rgb` view whose front-most geom g has keep[g] (bool [ngeom]).

        roi (row0, row1, col0, col1), half-open image bounds: only that window is rasterised (an
        off-centre sub-frustum of the same camera, pixel for pixel the same as the full image there);
        pixels outside it are not reported, so it must hold every pixel the caller needs.
        """
        h, w = self.renderer.height, self.renderer.width
        r0, r1, c0, c1 = roi if roi is not None else (0, h, 0, w)
        code = self._segid_lut(keep)[self._segment_ids((r0, r1, c0, c1))]
        rows, cols = np.nonzero(code >= 0)
        return GeomPixels(rows=rows + r0, cols=cols + c0, geom=code[rows, cols].astype(np.int64), shape=(h, w))

    def render(self, camera: str, segmentation: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """RGB [H, W, 3] uint8 and geom id per pixel [H, W] int (NO_GEOM where there is sky).

        With `segmentation` False the second pass is skipped and every pixel is NO_GEOM.
        """
        rgb = self.render_rgb(camera)
        if not segmentation:
            return rgb, np.full(rgb.shape[:2], NO_GEOM, dtype=np.int32)
        every = np.ones(self.scene.model.ngeom, bool)
        return rgb, self._segid_lut(every)[self._segment_ids()].astype(np.int32)

    def _segment_ids(self, roi: tuple[int, int, int, int] | None = None) -> np.ndarray:
        """[h, w] segid + 1 of the front-most scene geom per pixel (0 = none) of the image or its window
        `roi`, from an id-colour render."""
        r = self.renderer
        scn = r.scene
        saved = scn.flags.copy()
        for f in _SEG_FLAGS:
            scn.flags[f] = True
        try:
            if roi is None or tuple(roi) == (0, r.height, 0, r.width):
                img = r.render()
            else:
                img = self._render_window(*roi)
        finally:
            np.copyto(scn.flags, saved)
        if scn.ngeom + 1 < 1 << 16:  # blue is 0: read red + 256 green as one uint16
            return np.ascontiguousarray(img[..., :2]).view(np.uint16)[..., 0]
        img = img.astype(np.int32)
        return img[..., 0] | (img[..., 1] << 8) | (img[..., 2] << 16)

    def _render_window(self, r0: int, r1: int, c0: int, c1: int) -> np.ndarray:
        """RGB [r1 - r0, c1 - c0, 3] of an image window: the camera's frustum cut to the window's
        pixels, rendered into a viewport of the window's size (uses mujoco.Renderer's MjrContext)."""
        r = self.renderer
        h, w = r.height, r.width
        saved = []
        for cam in r.scene.camera:  # both stereo slots, as mjv_updateScene filled them
            saved.append((cam.frustum_center, cam.frustum_width, cam.frustum_bottom, cam.frustum_top))
            bottom, top = cam.frustum_bottom, cam.frustum_top
            half = cam.frustum_width if cam.frustum_width > 0 else 0.5 * (w / h) * (top - bottom)
            left, right = cam.frustum_center - half + (c0 / w) * 2 * half, cam.frustum_center - half + (c1 / w) * 2 * half
            cam.frustum_center, cam.frustum_width = 0.5 * (left + right), 0.5 * (right - left)
            cam.frustum_top = bottom + ((h - r0) / h) * (top - bottom)
            cam.frustum_bottom = bottom + ((h - r1) / h) * (top - bottom)
        try:
            rect = mujoco.MjrRect(0, 0, c1 - c0, r1 - r0)
            mujoco.mjr_render(rect, r.scene, r._mjr_context)
            img = np.empty((r1 - r0, c1 - c0, 3), np.uint8)
            mujoco.mjr_readPixels(img, None, rect, r._mjr_context)
        finally:
            for cam, (centre, width, bottom, top) in zip(r.scene.camera, saved):
                cam.frustum_center, cam.frustum_width, cam.frustum_bottom, cam.frustum_top = centre, width, bottom, top
        return np.flipud(img)  # OpenGL rows run bottom-up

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

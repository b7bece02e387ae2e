"""A regular height grid over the world xy plane: the terrain shared by every stage.

`heights[iy, ix]` is the ground height (m, world z) at the cell centre
(origin_x + (ix + 0.5) * cell, origin_y + (iy + 0.5) * cell). Stored as .npz with a schema
(`data_schemas/artefacts/heightgrid.schema.json`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pacerplus.core.artefacts import read_npz, write_npz
from pacerplus.core.errors import InputError


@dataclass(frozen=True)
class HeightGrid:
    origin: tuple[float, float]  # world xy of the grid's lower-left corner (m)
    cell: float  # cell size (m)
    heights: np.ndarray  # [ny, nx] float, world z (m)
    observed: np.ndarray | None = None  # [ny, nx] bool: a LiDAR return fell in the cell
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int]:
        return self.heights.shape  # type: ignore[return-value]

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, x_max, y_min, y_max) of the grid's area."""
        ny, nx = self.shape
        x0, y0 = self.origin
        return x0, x0 + nx * self.cell, y0, y0 + ny * self.cell

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        ny, nx = self.shape
        xs = self.origin[0] + (np.arange(nx) + 0.5) * self.cell
        ys = self.origin[1] + (np.arange(ny) + 0.5) * self.cell
        return xs, ys

    def height_at(self, xy: np.ndarray) -> np.ndarray:
        """Bilinear height at world xy points [..., 2]; clamped to the grid's border."""
        from scipy.interpolate import RegularGridInterpolator  # lazy: keeps CLI start-up short

        xy = np.asarray(xy, dtype=float)
        xs, ys = self.cell_centres()
        pts = np.stack(
            [np.clip(xy[..., 1], ys[0], ys[-1]), np.clip(xy[..., 0], xs[0], xs[-1])], axis=-1
        )
        interp = RegularGridInterpolator((ys, xs), self.heights, method="linear")
        return interp(pts.reshape(-1, 2)).reshape(xy.shape[:-1])

    def save(self, path: str | Path, provenance: dict[str, Any] | None = None) -> Path:
        meta = {**self.meta, **(provenance or {}), "origin": list(self.origin), "cell": self.cell}
        arrays: dict[str, np.ndarray] = {"heights": self.heights.astype(np.float32)}
        if self.observed is not None:
            arrays["observed"] = self.observed.astype(bool)
        return write_npz(path, meta=meta, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> "HeightGrid":
        arrays, meta = read_npz(path)
        if "heights" not in arrays or "origin" not in meta or "cell" not in meta:
            raise InputError(f"{path}: not a height grid (needs 'heights', meta 'origin' and 'cell')")
        return cls(
            origin=(float(meta["origin"][0]), float(meta["origin"][1])),
            cell=float(meta["cell"]),
            heights=arrays["heights"].astype(np.float64),
            observed=arrays.get("observed"),
            meta={k: v for k, v in meta.items() if k not in ("origin", "cell")},
        )

    @classmethod
    def flat(cls, centre_xy: tuple[float, float], size: float, cell: float, z: float = 0.0) -> "HeightGrid":
        n = max(2, int(np.ceil(size / cell)))
        origin = (centre_xy[0] - n * cell / 2, centre_xy[1] - n * cell / 2)
        return cls(origin=origin, cell=cell, heights=np.full((n, n), float(z)))

"""The report's matplotlib figures, each a pure function of arrays -> Figure (Agg backend)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from pacerplus.core.heightgrid import HeightGrid  # noqa: E402

ROW_COLOURS = {
    "kinematic": "#7f7f7f",
    "interpolated": "#ff7f0e",
    "physics_full": "#1f77b4",
    "physics_masked": "#d62728",
    "ground_truth": "#2ca02c",
}


TIME_LABEL = "time (s) from the pedestrian's first frame"
MIN_HEIGHT_SPAN = 0.1  # m: the terrain colour scale spans at least this much (flat ground stays one colour)


def relative(t: np.ndarray) -> np.ndarray:
    """Times from the first one (the shared time base is in Unix seconds: unreadable on an axis)."""
    t = np.asarray(t, float)
    return t - t[0] if len(t) else t


def _extent(t: np.ndarray, n: int) -> list[float]:
    t = np.asarray(t, float)
    dt = (t[1] - t[0]) if len(t) > 1 else 1 / 30
    return [float(t[0]) - dt / 2, float(t[-1]) + dt / 2, n - 0.5, -0.5]


def joints_time_heatmap(values: np.ndarray, t: np.ndarray, names: tuple[str, ...], title: str, cmap: str, label: str) -> Figure:
    """Joints (rows) x time (columns) image of `values [T, 24]` in [0, 1]."""
    fig, ax = plt.subplots(figsize=(8, 4.2), layout="constrained")
    im = ax.imshow(np.asarray(values, float).T, aspect="auto", interpolation="nearest", cmap=cmap, vmin=0, vmax=1,
                   extent=_extent(relative(t), len(names)))
    ax.set_yticks(range(len(names)), names, fontsize=6)
    ax.set_xlabel(TIME_LABEL)
    ax.set_title(title, fontsize=10)
    fig.colorbar(im, ax=ax, label=label, fraction=0.03)
    return fig


def confidence_curves(conf: np.ndarray, t: np.ndarray, parts: dict[str, np.ndarray], mask: np.ndarray | None = None) -> Figure:
    """Mean confidence per body part over time, with the tracked fraction of the mask dashed."""
    fig, ax = plt.subplots(figsize=(8, 2.8), layout="constrained")
    t = relative(t)
    for i, (part, idx) in enumerate(parts.items()):
        colour = f"C{i}"
        ax.plot(t, np.nanmean(conf[:, idx], axis=1), color=colour, label=f"{part} confidence")
        if mask is not None:
            ax.plot(t, mask[:, idx].mean(axis=1), color=colour, ls="--", lw=0.8, label=f"{part} tracked share")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel(TIME_LABEL)
    ax.set_ylabel("confidence / share")
    ax.legend(fontsize=6, ncols=4, loc="lower left")
    ax.set_title("Per-part confidence (solid) and share of joints tracked by the mask (dashed)", fontsize=10)
    return fig


def error_curves(t: np.ndarray, curves: dict[str, dict[str, np.ndarray]], reference: str) -> Figure:
    """G-MPJPE and MPJPE (mm) over time per row; `curves[row] = {"g_mpjpe": [T], "mpjpe": [T]}` in m."""
    fig, axes = plt.subplots(1, 2, figsize=(9, 2.8), layout="constrained", sharex=True)
    t = relative(t)
    for key, ax, title in (("g_mpjpe", axes[0], "G-MPJPE"), ("mpjpe", axes[1], "MPJPE")):
        for row, c in curves.items():
            # dots too: a sparse reference (10 Hz labels) leaves NaN gaps a line alone would hide
            ax.plot(t, 1000 * np.asarray(c[key], float), color=ROW_COLOURS.get(row), label=row, lw=1.0, marker=".", ms=3)
        ax.set_title(f"{title} vs {reference} (mm, 30 Hz)", fontsize=9)
        ax.set_xlabel(TIME_LABEL, fontsize=8)
    axes[0].set_ylabel("mm")
    axes[0].legend(fontsize=6)
    return fig


def terrain_map(terrain: HeightGrid, trajectories: dict[str, dict[str, np.ndarray]]) -> Figure:
    """The height grid with every pedestrian's trajectories (`trajectories[ped][row] = xy [T, 2]`)."""
    fig, ax = plt.subplots(figsize=(7, 6), layout="constrained")
    x0, x1, y0, y1 = terrain.extent
    lo, hi = float(np.min(terrain.heights)), float(np.max(terrain.heights))
    if hi - lo < MIN_HEIGHT_SPAN:
        mid = 0.5 * (lo + hi)
        lo, hi = mid - MIN_HEIGHT_SPAN / 2, mid + MIN_HEIGHT_SPAN / 2
    im = ax.imshow(terrain.heights, origin="lower", extent=[x0, x1, y0, y1], cmap="viridis", vmin=lo, vmax=hi)
    fig.colorbar(im, ax=ax, label="ground height (m)", fraction=0.04)
    labelled: set[str] = set()
    for ped, rows in trajectories.items():
        for row, xy in rows.items():
            xy = np.asarray(xy, float)
            if len(xy) == 0:
                continue
            ax.plot(xy[:, 0], xy[:, 1], color=ROW_COLOURS.get(row), lw=1.0, label=None if row in labelled else row)
            labelled.add(row)
        first = next(iter(rows.values()), None)
        if first is not None and len(first):
            ax.annotate(ped, tuple(np.asarray(first, float)[0]), fontsize=7)
    paths = [np.asarray(xy, float) for rows in trajectories.values() for xy in rows.values() if len(xy)]
    if paths:  # zoom on the pedestrians, 3 m around their paths (within the grid)
        pts = np.concatenate(paths)
        ax.set_xlim(max(x0, pts[:, 0].min() - 3), min(x1, pts[:, 0].max() + 3))
        ax.set_ylim(max(y0, pts[:, 1].min() - 3), min(y1, pts[:, 1].max() + 3))
    ax.set_xlabel("x (m, world)")
    ax.set_ylabel("y (m, world)")
    ax.set_aspect("equal")
    ax.set_title("Terrain height with pedestrian trajectories", fontsize=10)
    if labelled:
        ax.legend(fontsize=7)
    return fig


def close(fig: Figure) -> None:
    plt.close(fig)

"""A street layout along world +x: road with markings, curbs, sidewalks, crossings, ramps, bumps.

Road: |y| < ROAD_HALF at z = 0. Curb stones then sidewalks at CURB_HEIGHT on both sides,
facades beyond. Pure functions returning TerrainPiece / Prop tuples for a scenario.
"""

from __future__ import annotations

import numpy as np

from pacerplus.synth.looks import CAR
from pacerplus.synth.spec import Prop, TerrainPiece

ROAD_HALF = 5.4  # two 3.5 m lanes plus a parking strip on each side
CURB_WIDTH = 0.2
SIDEWALK_OUTER = ROAD_HALF + 4.0
PARKED_Y = 4.0  # |y| of parked cars' centres
MARK_H = 0.003


def _flat(name: str, x: tuple[float, float], y: tuple[float, float], h: float, material: str) -> TerrainPiece:
    return TerrainPiece(name=name, x=x, y=y, profile=((x[0], h),), material=material)


def _sidewalk_side(side: int, x: tuple[float, float], curb: float, gaps: list[tuple[float, float]],
                   slope: tuple[float, float, float] | None) -> list[TerrainPiece]:
    """One side's curb stones and sidewalk (side = +1 left, -1 right), with curb-ramp gaps."""
    tag = "L" if side > 0 else "R"
    y_curb = tuple(sorted((side * ROAD_HALF, side * (ROAD_HALF + CURB_WIDTH))))
    y_walk = tuple(sorted((side * (ROAD_HALF + CURB_WIDTH), side * SIDEWALK_OUTER)))
    edges = [x[0]]
    for a, b in sorted(gaps):
        edges += [a, b]
    edges.append(x[1])
    pieces: list[TerrainPiece] = []
    for k in range(0, len(edges), 2):
        a, b = edges[k], edges[k + 1]
        if b - a < 1e-6:
            continue
        pieces.append(_flat(f"curb{tag}{k}", (a, b), y_curb, curb, "curb"))
        if slope is not None:
            x_up, length, rise = slope
            segs = [(a, min(b, x_up), curb), (max(a, x_up + length), b, curb + rise)]
            for i, (sa, sb, h) in enumerate(segs):
                if sb - sa > 1e-6:
                    pieces.append(_flat(f"walk{tag}{k}_{i}", (sa, sb), y_walk, h, "sidewalk"))
            ra, rb = max(a, x_up), min(b, x_up + length)
            if rb - ra > 1e-6:
                prof = ((x_up, curb), (x_up + length, curb + rise))
                pieces.append(TerrainPiece(f"slope{tag}{k}", (ra, rb), y_walk, prof, "x", "ramp"))
        else:
            pieces.append(_flat(f"walk{tag}{k}", (a, b), y_walk, curb, "sidewalk"))
    for i, (a, b) in enumerate(gaps):  # curb ramp: road level at the kerb line up to the sidewalk
        y0, y1 = side * ROAD_HALF, side * (ROAD_HALF + 1.2)
        prof = ((min(y0, y1), 0.0 if side > 0 else curb), (max(y0, y1), curb if side > 0 else 0.0))
        pieces.append(TerrainPiece(f"ramp{tag}{i}", (a, b), tuple(sorted((y0, y1))), prof, "y", "ramp"))
        y_rest = tuple(sorted((side * (ROAD_HALF + 1.2), side * SIDEWALK_OUTER)))
        pieces.append(_flat(f"walk{tag}gap{i}", (a, b), y_rest, curb, "sidewalk"))
    return pieces


def street_terrain(x: tuple[float, float], curb: float = 0.15, crossing_x: float | None = None,
                   bump_x: float | None = None, slope: tuple[float, float, float] | None = None,
                   slope_side: int = -1) -> tuple[TerrainPiece, ...]:
    """Terrain pieces for a street over x range `x`.

    crossing_x: a zebra crossing with curb ramps on both sides; bump_x: a speed bump across the
    road; slope: (x start, length, rise) of a ramp up the sidewalk on `slope_side` (+1 left, -1 right).
    """
    gaps = [(crossing_x - 1.5, crossing_x + 1.5)] if crossing_x is not None else []
    pieces = (_sidewalk_side(+1, x, curb, gaps, slope if slope_side > 0 else None)
              + _sidewalk_side(-1, x, curb, gaps, slope if slope_side < 0 else None))
    for i, xs in enumerate(np.arange(x[0] + 1.0, x[1] - 3.0, 9.0)):  # dashed centre line
        pieces.append(_flat(f"dash{i}", (float(xs), float(xs) + 3.0), (-0.06, 0.06), MARK_H, "marking"))
    for side, tag in ((1, "L"), (-1, "R")):
        y = tuple(sorted((side * 3.62, side * 3.5)))  # lane edge
        pieces.append(_flat(f"edge{tag}", x, y, MARK_H, "marking"))
    if crossing_x is not None:
        for i, yc in enumerate(np.arange(-ROAD_HALF + 0.5, ROAD_HALF - 0.2, 1.0)):
            pieces.append(_flat(f"zebra{i}", (crossing_x - 1.5, crossing_x + 1.5),
                                (float(yc) - 0.25, float(yc) + 0.25), MARK_H, "marking"))
    if bump_x is not None:
        prof = ((bump_x - 0.45, 0.0), (bump_x - 0.25, 0.05), (bump_x, 0.07), (bump_x + 0.25, 0.05), (bump_x + 0.45, 0.0))
        pieces.append(TerrainPiece("bump", (bump_x - 0.45, bump_x + 0.45), (-ROAD_HALF, ROAD_HALF), prof, "x", "curb"))
    return tuple(pieces)


def street_props(x: tuple[float, float], seed: int, parked: tuple[tuple[float, int], ...] = (),
                 extra: tuple[Prop, ...] = ()) -> tuple[Prop, ...]:
    """Facades, trees, poles and bins along the street, plus parked cars at (x, side)."""
    rng = np.random.default_rng(seed)
    props: list[Prop] = []
    for side in (1, -1):
        xs = x[0] - 4.0
        while xs < x[1] + 4.0:
            length = float(rng.uniform(8.0, 14.0))
            props.append(Prop("building", xs + length / 2, side * (SIDEWALK_OUTER + 2.0), 0.0,
                              (length - 0.6, 4.0, float(rng.uniform(6.0, 14.0)))))
            xs += length
        for xt in np.arange(x[0] + 3.0, x[1], 11.0):
            props.append(Prop("tree", float(xt + rng.uniform(-1, 1)), side * (SIDEWALK_OUTER - 0.8)))
        for xp in np.arange(x[0] + 7.0, x[1], 17.0):
            props.append(Prop("pole", float(xp), side * (ROAD_HALF + 0.6), 0.0, colour=(0.1, 0.3, 0.7)))
    for xc, side in parked:
        colour = CAR[int(rng.integers(len(CAR)))]
        props.append(Prop("car", float(xc), side * PARKED_Y, 0.0, colour=colour))
    return tuple(props) + tuple(extra)

"""Static occluders built from primitive shapes: parked cars, poles, bins, trees, building facades."""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from pacerplus.core.errors import InputError
from pacerplus.synth.spec import Prop

PROP_GROUP = 1
DEFAULT_SIZE = {"car": (4.5, 1.85, 1.45), "pole": (0.12, 0.12, 3.5), "bin": (0.6, 0.6, 1.0),
                "tree": (2.4, 2.4, 5.0), "building": (12.0, 4.0, 9.0)}


def _quat_z(yaw: float) -> list[float]:
    x, y, z, w = Rotation.from_euler("z", yaw).as_quat()
    return [w, x, y, z]


def _size(prop: Prop) -> tuple[float, float, float]:
    return tuple(s if s > 0 else d for s, d in zip(prop.size, DEFAULT_SIZE[prop.kind]))  # type: ignore[return-value]


def add_prop(spec: mujoco.MjSpec, prop: Prop, index: int, materials: dict[str, str]) -> str:
    """Add one prop as a static body; returns its body name (prefix of its geom names)."""
    if prop.kind not in DEFAULT_SIZE:
        raise InputError(f"prop {index}: unknown kind {prop.kind!r} (expected one of {sorted(DEFAULT_SIZE)})")
    name = f"prop/{prop.kind}{index}"
    body = spec.worldbody.add_body(name=name, pos=[prop.x, prop.y, 0.0], quat=_quat_z(prop.yaw))
    lx, ly, lz = _size(prop)
    rgba = [*prop.colour, 1.0]

    def geom(part: str, **kw) -> None:
        body.add_geom(name=f"{name}/{part}", group=PROP_GROUP, **kw)

    box, cyl, sph = mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_SPHERE
    if prop.kind == "car":
        clear, wheel_r = 0.18, 0.33
        body_h = 0.55 * lz - clear
        geom("body", type=box, size=[lx / 2, ly / 2, body_h / 2], pos=[0, 0, clear + body_h / 2], rgba=rgba)
        cab_h = lz - clear - body_h
        geom("cabin", type=box, size=[0.27 * lx, 0.46 * ly, cab_h / 2], pos=[-0.05 * lx, 0, lz - cab_h / 2],
             rgba=[0.15, 0.18, 0.22, 1.0])
        geom("roof", type=box, size=[0.22 * lx, 0.44 * ly, 0.02], pos=[-0.05 * lx, 0, lz - 0.01], rgba=rgba)
        for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
            geom(f"wheel{i}", type=cyl, size=[wheel_r, 0.11, 0], pos=[sx * 0.32 * lx, sy * 0.44 * ly, wheel_r],
                 quat=[0.7071068, 0.7071068, 0, 0], rgba=[0.05, 0.05, 0.05, 1.0])
        for i, sy in enumerate((1, -1)):
            geom(f"lamp{i}", type=box, size=[0.02, 0.12, 0.05], pos=[lx / 2, sy * 0.33 * ly, clear + 0.75 * body_h],
                 rgba=[0.95, 0.95, 0.85, 1.0])
    elif prop.kind == "pole":
        geom("shaft", type=cyl, size=[lx / 2, lz / 2, 0], pos=[0, 0, lz / 2], rgba=[0.35, 0.37, 0.38, 1.0])
        geom("sign", type=box, size=[0.02, 0.3, 0.3], pos=[0, 0, lz - 0.4], rgba=rgba)
    elif prop.kind == "bin":
        geom("can", type=cyl, size=[lx / 2, lz / 2, 0], pos=[0, 0, lz / 2], rgba=rgba)
        geom("lid", type=cyl, size=[lx / 2 + 0.03, 0.03, 0], pos=[0, 0, lz + 0.03], rgba=[0.1, 0.1, 0.1, 1.0])
    elif prop.kind == "tree":
        geom("trunk", type=cyl, size=[0.15, lz * 0.3, 0], pos=[0, 0, lz * 0.3], rgba=[0.35, 0.24, 0.14, 1.0])
        geom("crown", type=sph, size=[lx / 2, 0, 0], pos=[0, 0, lz - lx / 2], rgba=[0.22, 0.42, 0.18, 1.0])
    elif prop.kind == "building":
        geom("wall", type=box, size=[lx / 2, ly / 2, lz / 2], pos=[0, 0, lz / 2], material=materials["facade"])
    return name


def add_props(spec: mujoco.MjSpec, props: tuple[Prop, ...], materials: dict[str, str]) -> list[str]:
    return [add_prop(spec, p, i, materials) for i, p in enumerate(props)]


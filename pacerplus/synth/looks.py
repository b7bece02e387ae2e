"""Textures, materials, sky and light of the street scene, and pedestrian clothing palettes."""

from __future__ import annotations

import mujoco
import numpy as np

# name -> (builtin, rgb1, rgb2, mark, markrgb, random, texrepeat, reflectance)
_MATERIALS: dict[str, tuple[str, tuple, tuple, str, tuple, float, tuple[float, float]]] = {
    "asphalt": ("flat", (0.22, 0.22, 0.23), (0.22, 0.22, 0.23), "random", (0.34, 0.34, 0.35), 0.35, (0.5, 0.5)),
    "sidewalk": ("checker", (0.62, 0.60, 0.57), (0.55, 0.53, 0.50), "edge", (0.42, 0.41, 0.40), 0.0, (1.0, 1.0)),
    "curb": ("flat", (0.72, 0.72, 0.70), (0.72, 0.72, 0.70), "random", (0.60, 0.60, 0.58), 0.2, (2.0, 2.0)),
    "ramp": ("flat", (0.58, 0.50, 0.44), (0.58, 0.50, 0.44), "random", (0.45, 0.40, 0.36), 0.25, (2.0, 2.0)),
    "marking": ("flat", (0.90, 0.90, 0.86), (0.90, 0.90, 0.86), "none", (0, 0, 0), 0.0, (1.0, 1.0)),
    "facade": ("checker", (0.55, 0.42, 0.35), (0.30, 0.34, 0.40), "edge", (0.25, 0.22, 0.20), 0.0, (0.8, 0.6)),
    "grass": ("flat", (0.25, 0.40, 0.18), (0.25, 0.40, 0.18), "random", (0.32, 0.50, 0.22), 0.4, (2.0, 2.0)),
}

# Clothing palettes (RGB in [0, 1]).
SKIN = ((0.96, 0.80, 0.69), (0.87, 0.67, 0.52), (0.72, 0.52, 0.38), (0.55, 0.38, 0.26), (0.36, 0.24, 0.16))
SHIRT = ((0.80, 0.12, 0.12), (0.15, 0.35, 0.75), (0.95, 0.85, 0.20), (0.20, 0.60, 0.30), (0.95, 0.95, 0.95),
         (0.55, 0.25, 0.60), (0.95, 0.50, 0.10), (0.10, 0.55, 0.60))
TROUSERS = ((0.12, 0.14, 0.25), (0.20, 0.20, 0.20), (0.45, 0.38, 0.28), (0.25, 0.30, 0.45), (0.08, 0.08, 0.08))
SHOES = ((0.05, 0.05, 0.05), (0.90, 0.90, 0.90), (0.40, 0.22, 0.10), (0.60, 0.10, 0.10))
HAIR = ((0.08, 0.06, 0.05), (0.30, 0.18, 0.08), (0.60, 0.45, 0.25), (0.50, 0.50, 0.50))
CAR = ((0.75, 0.08, 0.08), (0.10, 0.20, 0.55), (0.85, 0.85, 0.85), (0.12, 0.12, 0.12), (0.45, 0.47, 0.50),
       (0.90, 0.75, 0.15), (0.15, 0.40, 0.25))


# Extra colours for textured clothing (`Scenario.textured_clothing`): muted, dark and pastel ones.
SHIRT_MORE = ((0.30, 0.30, 0.32), (0.55, 0.55, 0.52), (0.70, 0.62, 0.50), (0.18, 0.22, 0.16), (0.85, 0.70, 0.72),
              (0.60, 0.75, 0.85), (0.40, 0.15, 0.18), (0.05, 0.05, 0.07), (0.78, 0.80, 0.55), (0.50, 0.35, 0.25))
TROUSERS_MORE = ((0.30, 0.40, 0.60), (0.55, 0.52, 0.45), (0.35, 0.30, 0.22), (0.60, 0.60, 0.62), (0.25, 0.32, 0.20),
                 (0.45, 0.10, 0.12), (0.80, 0.78, 0.72))
# Patterns (MuJoCo builtin texture, mark): plaid-like checks, a shaded gradient, speckled cloth,
# seams on a plain cloth, a plain cloth
PATTERNS = {"check": ("checker", "none"), "gradient": ("gradient", "none"), "speckle": ("flat", "random"),
            "seams": ("flat", "edge"), "plain": ("flat", "none")}


def clothing(palette_seed: int, varied: bool = False) -> dict:
    """Skin, shirt, trousers, shoes, hair colours chosen by a seed (deterministic).

    With `varied`, also from wider palettes with a per-person brightness / tint change, and
    a second colour, a pattern and a pattern scale for the shirt and the trousers (the plain
    palette's picks come first from the same stream, so they are unchanged)."""
    rng = np.random.default_rng(palette_seed)
    pick = lambda options: tuple(float(c) for c in options[rng.integers(len(options))])  # noqa: E731
    out = {"skin": pick(SKIN), "shirt": pick(SHIRT), "trousers": pick(TROUSERS),
           "shoes": pick(SHOES), "hair": pick(HAIR), "sleeves": "long" if rng.random() < 0.5 else "short"}
    if not varied:
        return out
    tint = lambda c: tuple(float(v) for v in np.clip(np.asarray(c) * rng.uniform(0.75, 1.15) + rng.normal(0, 0.04, 3), 0, 1))  # noqa: E731
    for part, more, base in (("shirt", SHIRT_MORE, SHIRT), ("trousers", TROUSERS_MORE, TROUSERS)):
        colour = pick(base + more)
        second = pick(base + more) if rng.random() < 0.5 else tuple(float(v) for v in np.asarray(colour) * 0.6)
        out[part], out[f"{part}2"] = tint(colour), tint(second)
        out[f"{part}_pattern"] = list(PATTERNS)[rng.integers(len(PATTERNS))]
        out[f"{part}_repeat"] = float(rng.uniform(2.0, 8.0))
        out[f"{part}_random"] = float(rng.uniform(0.05, 0.3))
    out["skin"], out["shoes"], out["hair"] = tint(out["skin"]), tint(out["shoes"]), tint(out["hair"])
    return out


def add_clothing_materials(spec: mujoco.MjSpec, prefix: str, palette: dict) -> dict[str, str]:
    """Per-person shirt and trousers materials with `palette`'s pattern textures (from
    `clothing(..., varied=True)`); returns part -> material name."""
    names = {}
    for part in ("shirt", "trousers"):
        builtin, mark = PATTERNS[palette[f"{part}_pattern"]]
        rgb1, rgb2 = list(palette[part]), list(palette[f"{part}2"])
        markrgb = list(np.clip(np.asarray(rgb1) * 0.7 + 0.1, 0, 1))
        tex = spec.add_texture(name=f"{prefix}/tex_{part}", type=mujoco.mjtTexture.mjTEXTURE_CUBE,
                               builtin=getattr(mujoco.mjtBuiltin, f"mjBUILTIN_{builtin.upper()}"),
                               mark=getattr(mujoco.mjtMark, f"mjMARK_{mark.upper()}"), rgb1=rgb1,
                               rgb2=rgb2 if builtin != "flat" else rgb1, markrgb=markrgb,
                               random=palette[f"{part}_random"] if mark == "random" else 0.0, width=64, height=64)
        rep = palette[f"{part}_repeat"]
        mat = spec.add_material(name=f"{prefix}/mat_{part}", texrepeat=[rep, rep], texuniform=False)
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
        names[part] = mat.name
    return names


def add_materials(spec: mujoco.MjSpec) -> dict[str, str]:
    """Add the street materials (textured) to the spec; returns material key -> material name."""
    names = {}
    for key, (builtin, rgb1, rgb2, mark, markrgb, rnd, rep) in _MATERIALS.items():
        tex = spec.add_texture(name=f"tex_{key}", type=mujoco.mjtTexture.mjTEXTURE_2D,
                               builtin=getattr(mujoco.mjtBuiltin, f"mjBUILTIN_{builtin.upper()}"),
                               mark=getattr(mujoco.mjtMark, f"mjMARK_{mark.upper()}"),
                               rgb1=list(rgb1), rgb2=list(rgb2), markrgb=list(markrgb), random=rnd,
                               width=256, height=256)
        mat = spec.add_material(name=f"mat_{key}", texrepeat=list(rep), texuniform=True)
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
        names[key] = mat.name
    return names


def add_sky_and_light(spec: mujoco.MjSpec) -> None:
    """A gradient sky box, a sun-like directional light and soft ambient light."""
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT, rgb1=[0.62, 0.76, 0.92],
                     rgb2=[0.95, 0.95, 0.97], width=256, height=256)
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.25, 0.25, 0.25]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    sun = spec.worldbody.add_light(name="sun", pos=[0.0, 0.0, 50.0], dir=[0.35, 0.25, -0.9],
                                   diffuse=[0.75, 0.73, 0.68], specular=[0.1, 0.1, 0.1],
                                   castshadow=False)
    sun.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL

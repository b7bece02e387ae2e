"""Which BVH joint is which of our 24: built-in name maps for the common rigs, and the choice among them.

A joint name is compared by its key: lower case, without a namespace (`mixamorig:`, `Model_`-style
prefixes every joint shares, `Bip01 `) and without separators (space, `_`, `.`, `-`), so
`mixamorig:LeftUpLeg`, `Bip01 L Thigh`, `thigh.L` and `thigh_l` become `leftupleg`, `lthigh`,
`thighl`, `thighl`. A map lists, per joint of ours, the keys that name it, best first. Our Pelvis
is the joint a map names so, else the ROOT. Joints a map does not name are dropped (their
rotations still reach their children); joints of ours the file lacks keep the rest pose.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import yaml

from pacerplus.body.skeleton import SKELETON
from pacerplus.core.errors import InputError


def _sided(table: dict[str, tuple[str, ...]]) -> dict[str, tuple[str, ...]]:
    """Expand '{s}' / '{side}' templates: {s} -> l/r, {side} -> left/right, {S} -> L_/R_ joint names."""
    out: dict[str, tuple[str, ...]] = {}
    for joint, keys in table.items():
        if "{S}" not in joint:
            out[joint] = keys
            continue
        for s, side, S in (("l", "left", "L_"), ("r", "right", "R_")):
            out[joint.replace("{S}", S)] = tuple(k.replace("{side}", side).replace("{s}", s) for k in keys)
    return out


# our joint -> BVH name keys, best first
OURS_MAP = {n: (re.sub(r"[\s_.\-]", "", n.lower()),) for n in SKELETON.names}

# CMU conversions: cgspeed / Bruce Hahne (MotionBuilder-friendly: Hips, LHipJoint, LeftUpLeg,
# LowerBack, Spine, Spine1, Neck, Neck1, LeftFingerBase ...) and the ASF-named ones (root,
# lhipjoint, lfemur, ltibia, lowerback, upperback, thorax, lowerneck, lclavicle, lhumerus ...)
CMU_MAP = _sided({
    "Pelvis": ("hips", "hip", "pelvis"),
    "{S}Hip": ("{side}upleg", "{s}femur"), "{S}Knee": ("{side}leg", "{s}tibia"),
    "{S}Ankle": ("{side}foot", "{s}foot"), "{S}Toe": ("{side}toebase", "{s}toes"),
    "Torso": ("lowerback",), "Spine": ("spine", "upperback"), "Chest": ("spine1", "thorax"),
    "Neck": ("neck", "lowerneck"), "Head": ("head",),
    "{S}Thorax": ("{side}shoulder", "{s}clavicle"), "{S}Shoulder": ("{side}arm", "{s}humerus"),
    "{S}Elbow": ("{side}forearm", "{s}radius"), "{S}Wrist": ("{side}hand", "{s}wrist"),
    "{S}Hand": ("{side}handindex1", "{s}hand", "{side}fingerbase"),
})

# Mixamo (mixamorig:Hips, Spine, Spine1, Spine2, LeftHandMiddle1 ...), also LAFAN1, most game rigs
# and the classic Biovision layout (Hips, Chest, LeftCollar, LeftUpArm, LeftLowArm, LeftUpLeg, LeftLowLeg)
MIXAMO_MAP = _sided({
    "Pelvis": ("hips", "pelvis"),
    "{S}Hip": ("{side}upleg", "{side}thigh"), "{S}Knee": ("{side}leg", "{side}lowleg", "{side}shin"),
    "{S}Ankle": ("{side}foot",), "{S}Toe": ("{side}toebase", "{side}toe"),
    "Torso": ("spine",), "Spine": ("spine1",), "Chest": ("spine2", "chest"),
    "Neck": ("neck",), "Head": ("head",),
    "{S}Thorax": ("{side}shoulder", "{side}collar"), "{S}Shoulder": ("{side}arm", "{side}uparm"),
    "{S}Elbow": ("{side}forearm", "{side}lowarm"), "{S}Wrist": ("{side}hand",),
    "{S}Hand": ("{side}handmiddle1", "{side}handindex1", "{side}handring1"),
})

# Truebones and other 3ds Max Biped exports: Bip01, Bip01 Pelvis, Bip01 Spine .. Spine2,
# Bip01 L Thigh / Calf / Foot / Toe0, Bip01 L Clavicle / UpperArm / Forearm / Hand / Finger2
TRUEBONES_MAP = _sided({
    "Pelvis": ("pelvis", "hips"),
    "{S}Hip": ("{s}thigh",), "{S}Knee": ("{s}calf",), "{S}Ankle": ("{s}foot",), "{S}Toe": ("{s}toe0", "{s}toe"),
    "Torso": ("spine",), "Spine": ("spine1",), "Chest": ("spine2",), "Neck": ("neck",), "Head": ("head",),
    "{S}Thorax": ("{s}clavicle",), "{S}Shoulder": ("{s}upperarm",), "{S}Elbow": ("{s}forearm",),
    "{S}Wrist": ("{s}hand",), "{S}Hand": ("{s}finger2", "{s}finger1", "{s}finger0"),
})

# Blender exports: Rigify's metarig (spine, spine.001 .. spine.006, thigh.L, shin.L, upper_arm.L ...),
# Unreal-style (pelvis, spine_01, thigh_l, calf_l, ball_l, upperarm_l, lowerarm_l ...) and the
# Unity / VRM humanoid names (UpperLeg.L, LowerLeg.L, UpperArm.L, LowerArm.L ...)
BLENDER_MAP = _sided({
    "Pelvis": ("pelvis", "hips"),
    "{S}Hip": ("thigh{s}", "upperleg{s}"), "{S}Knee": ("shin{s}", "calf{s}", "lowerleg{s}"),
    "{S}Ankle": ("foot{s}",), "{S}Toe": ("toe{s}", "ball{s}", "toes{s}"),
    "Torso": ("spine001", "spine01", "spine"), "Spine": ("spine002", "spine02", "chest"),
    "Chest": ("spine003", "spine03", "upperchest"), "Neck": ("spine004", "neck01", "neck"),
    "Head": ("spine006", "head"),
    "{S}Thorax": ("shoulder{s}", "clavicle{s}"), "{S}Shoulder": ("upperarm{s}",),
    "{S}Elbow": ("forearm{s}", "lowerarm{s}"), "{S}Wrist": ("hand{s}",),
    "{S}Hand": ("fmiddle01{s}", "middle01{s}", "middleproximal{s}", "findex01{s}"),
})

# cgspeed's Daz-friendly CMU release and Daz / Poser figures (hip, abdomen, chest, lCollar, lShldr, lThigh, lShin ...)
DAZ_MAP = _sided({
    "Pelvis": ("hip", "pelvis"),
    "{S}Hip": ("{s}thigh", "{s}thighbend"), "{S}Knee": ("{s}shin",), "{S}Ankle": ("{s}foot",), "{S}Toe": ("{s}toe",),
    "Torso": ("abdomen", "abdomenlower"), "Spine": ("abdomen2", "abdomenupper"), "Chest": ("chest", "chestlower"),
    "Neck": ("neck", "necklower"), "Head": ("head",),
    "{S}Thorax": ("{s}collar",), "{S}Shoulder": ("{s}shldr", "{s}shldrbend"), "{S}Elbow": ("{s}forearm", "{s}forearmbend"),
    "{S}Wrist": ("{s}hand",), "{S}Hand": ("{s}mid1", "{s}index1"),
})

NAME_MAPS: dict[str, dict[str, tuple[str, ...]]] = {
    "ours": OURS_MAP, "mixamo": MIXAMO_MAP, "cmu": CMU_MAP, "truebones": TRUEBONES_MAP,
    "blender": BLENDER_MAP, "daz": DAZ_MAP,
}

_PREFIX = re.compile(r"^(mixamorig\d*[_:]?|bip0*1[\s_]*|bip[\s_]+)", re.IGNORECASE)


def name_keys(names: list[str]) -> list[str]:
    """The comparison key of each joint name (see the module docstring)."""
    stripped = [_PREFIX.sub("", n.rsplit(":", 1)[-1]) or n for n in names]
    common = _common_prefix([s for s in stripped if s])
    if common:
        stripped = [s[len(common):] if len(s) > len(common) else s for s in stripped]
    return [re.sub(r"[\s_.\-]", "", s.lower()) for s in stripped]


def _common_prefix(names: list[str]) -> str:
    """The longest prefix ending in '_' or ' ' that every name has (`Model_`, `Character1_`)."""
    if len(names) < 2:
        return ""
    p = names[0]
    for n in names[1:]:
        while not n.startswith(p):
            p = p[:-1]
    cut = max(p.rfind("_"), p.rfind(" "))
    return p[: cut + 1] if cut >= 0 else ""


@dataclass
class JointMap:
    """Our joint index -> BVH joint index, with what was left over on each side."""

    name: str  # the map used ('cmu', ..., 'user')
    joints: dict[int, int]  # ours -> bvh
    dropped: list[str]  # BVH joints not on our skeleton
    filled: list[str]  # our joints the file does not have (rest pose)

    def bvh(self, ours: str) -> int | None:
        return self.joints.get(SKELETON.index(ours))


def _apply(table: dict[str, tuple[str, ...]], keys: list[str]) -> dict[int, int]:
    first: dict[str, int] = {}
    for i, k in enumerate(keys):
        first.setdefault(k, i)
    pelvis = next((first[k] for k in table.get("Pelvis", ()) if k in first), 0)
    out = {0: pelvis}
    taken = {pelvis}
    for joint, cands in table.items():
        if joint == "Pelvis" or joint not in SKELETON.names:
            continue
        b = next((first[k] for k in cands if k in first and first[k] not in taken), None)
        if b is not None:
            out[SKELETON.index(joint)] = b
            taken.add(b)
    return out


def _user_table(name_map: dict[str, str | None], source: str) -> dict[str, tuple[str, ...]]:
    table: dict[str, list[str]] = {}
    for bvh_name, ours in name_map.items():
        if ours in (None, ""):
            continue
        if ours not in SKELETON.names:
            raise InputError(f"{source}: name map: {ours!r} (for {bvh_name!r}) is not one of our joints {list(SKELETON.names)}")
        table.setdefault(str(ours), []).append(name_keys([str(bvh_name)])[0])
    return {k: tuple(v) for k, v in table.items()}


def read_name_map(path: str | Path) -> dict[str, str | None]:
    """A user name map from a YAML or JSON file: {BVH joint name: our joint name (or null to drop)}."""
    path = Path(path)
    try:
        data = json.loads(path.read_text()) if path.suffix.lower() == ".json" else yaml.safe_load(path.read_text())
    except (OSError, ValueError, yaml.YAMLError) as exc:
        raise InputError(f"{path}: cannot read the name map ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: a name map is a mapping {{BVH joint name: our joint name}}")
    return data


def resolve_map(joint_names: list[str], name_map: str | dict | None, source: str) -> JointMap:
    """The BVH -> ours assignment: `name_map` a built-in map's name, a {BVH name: ours} dict, or
    None (every built-in map is tried; the one naming the most joints wins, ties in NAME_MAPS order)."""
    keys = name_keys(joint_names)
    if isinstance(name_map, dict):
        cands = {"user": _user_table(name_map, source)}
    elif isinstance(name_map, str):
        if name_map not in NAME_MAPS:
            raise InputError(f"{source}: unknown name map {name_map!r}; expected one of {', '.join(NAME_MAPS)} or a YAML/JSON file")
        cands = {name_map: NAME_MAPS[name_map]}
    else:
        cands = NAME_MAPS
    best_name, best = "", {}
    for name, table in cands.items():
        got = _apply(table, keys)
        if len(got) > len(best):
            best_name, best = name, got
    if len(best) < 6:
        shown = ", ".join(joint_names[:12]) + (", ..." if len(joint_names) > 12 else "")
        raise InputError(f"{source}: only {len(best)} of the BVH joints ({shown}) match our skeleton's names; "
                         f"pass a name map (one of {', '.join(NAME_MAPS)} or a YAML/JSON file)")
    used = set(best.values())
    dropped = [n for i, n in enumerate(joint_names) if i not in used]
    filled = [n for j, n in enumerate(SKELETON.names) if j not in best]
    return JointMap(best_name, dict(sorted(best.items())), dropped, filled)

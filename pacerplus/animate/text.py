"""`pacerplus animate --text "..."`: a small plain-language grammar mapped onto the scenario spec.

    text     := clause (";" clause)*
    clause   := who action* [walk] [hand] [window]      (in any order after `who`)
    who      := ID                                      a pedestrian of the scene (`from: ID`)
              | "a new pedestrian" | "new pedestrian"   a new one; needs `walk`
    walk     := "walks from (X, Y) to (X, Y)" ["at V m/s"]
    hand     := "with the (left|right) (hand|arm)"      one-handed gestures (default: right)
    window   := "from A s to B s" | "from A to B s"     default: the whole clip (a new pedestrian's
                                                        path time + 1 s; a scene pedestrian needs one)
    action   := one of ACTIONS' phrases

Words outside the grammar and FILLER are refused in one line listing what is known. An action the
grammar does not know can go to an adapter (`MotionAdapter`: phrase -> motion file), the place a
text-to-motion model could plug in; none is shipped. docs/animate.md, "Text".
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pacerplus.core.errors import InputError

# phrase -> gesture of the library (one-handed ones get _left / _right from `hand`)
ACTIONS: dict[str, str] = {
    "waves": "wave", "waving": "wave", "talks on the phone": "phone_call", "talking on the phone": "phone_call",
    "is on the phone": "phone_call", "on the phone": "phone_call", "points": "point", "pointing": "point",
    "carries a bag": "carry_bag", "carrying a bag": "carry_bag", "looks around": "look_around",
    "looking around": "look_around", "checks the phone": "check_phone", "checking the phone": "check_phone",
    "checks their phone": "check_phone", "with hands in pockets": "hands_in_pockets", "hands in pockets": "hands_in_pockets",
}
ONE_HANDED = ("wave", "phone_call", "point", "carry_bag")
FILLER = {"and", "while", "then", "also", "the", "a", "an"}
DEFAULT_SPEED = 1.3  # m/s: a new pedestrian's walk without "at V m/s" (procedural's cruise default)
END_HOLD = 1.0  # s of standing at a new path's end (procedural's end_hold)

NUM = r"-?\d+(?:\.\d+)?"
POINT = rf"\(\s*({NUM})\s*,\s*({NUM})\s*\)"
WALK = re.compile(rf"\bwalks?\s+from\s+{POINT}\s+to\s+{POINT}(?:\s+at\s+({NUM})\s*m/s)?")
WINDOW = re.compile(rf"\bfrom\s+({NUM})\s*s?\s+to\s+({NUM})\s*s\b")
HAND = re.compile(r"\bwith\s+the\s+(left|right)\s+(?:hand|arm)\b")
NEW = re.compile(r"^(?:a\s+)?new\s+pedestrian\b")
WHO = re.compile(r"^([A-Za-z0-9_.\-]+)\b")

MotionAdapter = Callable[[str, float], Path | None]  # (unknown action phrase, seconds) -> a motion file, or None


def known() -> str:
    return ("actions: " + ", ".join(repr(a) for a in ACTIONS) + "; 'walks from (X, Y) to (X, Y) at V m/s'; "
            "'with the left|right hand'; 'from A s to B s'; who: a pedestrian id or 'a new pedestrian'")


def _clause(text: str, i: int, adapter: MotionAdapter | None) -> dict[str, Any]:
    where = f"--text clause {i + 1} ({text.strip()!r})"
    rest = " " + text.strip() + " "
    low = rest.lower()
    ped: dict[str, Any] = {}
    m = NEW.match(low.strip())
    if m:
        rest = rest.strip()[m.end():]
    else:
        m = WHO.match(rest.strip())
        if m is None:
            raise InputError(f"{where}: expected a pedestrian id or 'a new pedestrian' first; {known()}")
        ped["from"] = m.group(1)
        rest = rest.strip()[m.end():]
    rest = " " + rest.lower() + " "
    walk = WALK.search(rest)
    if walk:
        if "from" in ped:
            raise InputError(f"{where}: {ped['from']} walks its own path; only 'a new pedestrian walks from (X, Y) to (X, Y)'")
        x0, y0, x1, y1 = (float(v) for v in walk.groups()[:4])
        speed = float(walk.group(5)) if walk.group(5) else DEFAULT_SPEED
        ped.update(path=[[x0, y0], [x1, y1]], speed=speed,
                   duration=round(math.hypot(x1 - x0, y1 - y0) / max(speed, 1e-6) + END_HOLD, 2))
        rest = rest[:walk.start()] + " " + rest[walk.end():]
    elif "from" not in ped:
        raise InputError(f"{where}: a new pedestrian needs 'walks from (X, Y) to (X, Y)'")
    window = WINDOW.search(rest)
    if window:
        a, b = float(window.group(1)), float(window.group(2))
        if b <= a:
            raise InputError(f"{where}: the window ends ({b:g} s) before it starts ({a:g} s)")
        rest = rest[:window.start()] + " " + rest[window.end():]
    hand = HAND.search(rest)
    side = hand.group(1) if hand else None
    if hand:
        rest = rest[:hand.start()] + " " + rest[hand.end():]
    found_at: list[tuple[int, str]] = []  # (position, gesture): the actions in the text's order
    for phrase in sorted(ACTIONS, key=len, reverse=True):  # longest first: "talks on the phone" before "on the phone"
        for hit in re.finditer(rf"\b{re.escape(phrase)}\b", rest):
            found_at.append((hit.start(), ACTIONS[phrase]))
            rest = rest[:hit.start()] + " " * len(phrase) + rest[hit.end():]
    gestures = [g for _, g in sorted(found_at)]
    words = [w for w in re.findall(r"[^\s,]+", rest) if w not in FILLER]
    files: list[Path] = []
    if words and adapter is not None:
        found = adapter(" ".join(words), (b - a) if window else float(ped.get("duration", 0.0)))
        if found is not None:
            files.append(found)
            words = []
    if words:
        raise InputError(f"{where}: unknown word {words[0]!r}; {known()}")
    if side and not any(g in ONE_HANDED for g in gestures):
        raise InputError(f"{where}: 'with the {side} hand' needs a one-handed action ({', '.join(ONE_HANDED)})")
    if (gestures or files) and not window:
        if "from" in ped:
            raise InputError(f"{where}: give the window ('from A s to B s') for {ped['from']}'s content")
        a, b = 0.0, float(ped["duration"])
    content = [{"motion": f"{g}_{side or 'right'}" if g in ONE_HANDED else g, "start": a, "duration": round(b - a, 4)}
               for g in dict.fromkeys(gestures)]
    content += [{"motion": str(f), "start": a, "duration": round(b - a, 4)} for f in files]
    if content:
        ped["content"] = content
    return ped


def text_to_spec(text: str, scene: dict[str, Any], adapter: MotionAdapter | None = None) -> dict[str, Any]:
    """The spec mapping (data_schemas/animate.schema.json) the text describes, in `scene`."""
    clauses = [c for c in re.split(r"[;\n]", text) if c.strip()]
    if not clauses:
        raise InputError(f"--text: empty; {known()}")
    peds = [_clause(c, i, adapter) for i, c in enumerate(clauses)]
    for i, p in enumerate(peds):
        if "path" in p:
            p["id"] = f"new_{i}"
    return {"scene": scene, "pedestrians": peds}


def scene_option(value: str) -> dict[str, Any]:
    """--scene: `flat`, `preset:NAME[:SCENARIO]` or `run:DIR[:SEGMENT]` as the spec's scene mapping."""
    kind, _, rest = value.partition(":")
    if kind == "flat" and not rest:
        return {"flat": True}
    if kind == "preset" and rest:
        name, _, scenario = rest.partition(":")
        return {"preset": {"name": name, **({"scenario": scenario} if scenario else {})}}
    if kind == "run" and rest:
        d, _, seg = rest.partition(":")
        return {"run": {"dir": d, **({"segment": seg} if seg else {})}}
    raise InputError(f"--scene {value!r}: expected flat, preset:NAME[:SCENARIO] or run:DIR[:SEGMENT]")

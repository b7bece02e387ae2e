"""Log ids and names as path components: data, never command text or path syntax.

Segment names (a log's file names) and pedestrian ids (a log's `laser_object_id`) become folder
names under RUN and Snakemake wildcards. `path_component` maps a name to a component that is safe
in a path and in a shell word: ASCII letters, digits, `_`, `-` and `.` (a `.` not first) stand for
themselves; every other character is written as `~` and the two hex digits of each of its UTF-8
bytes (`~` itself becomes `~7e`, so the mapping is one to one). Ordinary ids map to themselves:
`ped_legs` -> `ped_legs`, `a/b` -> `a~2fb`, `p$(id)` -> `p~24~28id~29`. `name_of` reverses it.

A name that cannot name a folder is refused with `UnsafeName`: an empty name, one made only of
dots (`.`, `..`), one with control characters, or one whose component would be over
`MAX_COMPONENT` characters.
"""

from __future__ import annotations

import re
import unicodedata

from pacerplus.core.errors import InputError

MAX_COMPONENT = 160  # characters; leaves room under the usual 255-byte file name limit for suffixes
_KEEP = re.compile(r"[A-Za-z0-9_\-.]")
_COMPONENT = re.compile(r"(?:[A-Za-z0-9_\-]|~[0-9a-f]{2})(?:[A-Za-z0-9_\-.]|~[0-9a-f]{2})*")


class UnsafeName(InputError):
    """A log name or id that cannot be mapped to a path component."""


def check_name(name: str, what: str = "name") -> None:
    """Raise `UnsafeName` (naming `what` and the name) when `name` cannot name a folder."""
    shown = repr(name)
    if not name:
        raise UnsafeName(f"{what} {shown}: empty")
    if set(name) == {"."}:
        raise UnsafeName(f"{what} {shown}: only dots (would name a parent or the same folder)")
    if any(unicodedata.category(c) == "Cc" for c in name):
        raise UnsafeName(f"{what} {shown}: contains control characters")
    if len(path_component_unchecked(name)) > MAX_COMPONENT:
        raise UnsafeName(f"{what} {shown[:40]}...: longer than {MAX_COMPONENT} characters as a folder name")


def path_component_unchecked(name: str) -> str:
    out = []
    for i, c in enumerate(name):
        if _KEEP.fullmatch(c) and not (c == "." and i == 0):
            out.append(c)
        else:
            out.extend(f"~{b:02x}" for b in c.encode("utf-8"))
    return "".join(out)


def path_component(name: str, what: str = "name") -> str:
    """The folder name (and wildcard value) standing for `name`; `UnsafeName` when there is none."""
    check_name(name, what)
    return path_component_unchecked(name)


def is_path_component(text: str) -> bool:
    """True when `text` is what `path_component` gives for some name."""
    return bool(_COMPONENT.fullmatch(text)) and len(text) <= MAX_COMPONENT


def name_of(component: str, what: str = "name") -> str:
    """The name a component stands for (the inverse of `path_component`)."""
    if not is_path_component(component):
        raise UnsafeName(f"{what} folder {component!r}: not an encoded name (letters, digits, _ - . and ~XX only)")
    raw = bytearray()
    i = 0
    while i < len(component):
        if component[i] == "~":
            raw.append(int(component[i + 1:i + 3], 16))
            i += 3
        else:
            raw.extend(component[i].encode("ascii"))
            i += 1
    try:
        name = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise UnsafeName(f"{what} folder {component!r}: its ~XX bytes are not UTF-8") from exc
    if path_component_unchecked(name) != component:
        raise UnsafeName(f"{what} folder {component!r}: not in canonical form (expected {path_component_unchecked(name)!r})")
    return name

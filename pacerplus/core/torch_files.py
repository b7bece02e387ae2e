"""Torch checkpoints and fitted models on disk (policy and lifter training): atomic writes, one-line errors.

torch is imported where a function runs, so importing this module costs nothing at run time.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from pacerplus.core.artefacts import atomic_path
from pacerplus.core.errors import InputError


def save_torch(path: Path, obj: Any) -> None:
    """`torch.save` through a temporary file, so a killed run never leaves half a file."""
    import torch

    with atomic_path(path) as tmp:
        torch.save(obj, tmp)


def load_torch(path: Path) -> Any:
    """`torch.load` on the CPU; a damaged file of any kind is one InputError line."""
    import torch

    try:
        return torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # noqa: BLE001 - a damaged file of any kind is one line
        raise InputError(f"{path}: not a readable torch file ({type(exc).__name__}: {exc})".splitlines()[0]) from exc


def load_fitted(path: Path, fmt: str, what: str, build: Callable[[dict[str, Any]], Any]) -> tuple[Any, dict[str, Any], dict[str, Any]]:
    """A fitted model file {meta, state_dict, ...}: its module (`build(meta)`, weights loaded, eval mode), its
    metadata and the whole saved dict; a file of another format is refused naming `what` it should be."""
    saved = load_torch(path)
    meta = saved.get("meta", {}) if isinstance(saved, dict) else {}
    if meta.get("format") != fmt:
        raise InputError(f"{path}: not a pacerplus {what} model (format {meta.get('format')!r})")
    net = build(meta)
    net.load_state_dict(saved["state_dict"])
    net.eval()
    return net, meta, saved

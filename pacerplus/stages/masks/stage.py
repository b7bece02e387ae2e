"""The masks stage's work: read pose3d's confidences, compute the mask by the rules of the package
docstring (`compute_mask`, pure), write MASK and MASK_PNG."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from pacerplus.body.skeleton import SKELETON, body_parts as skeleton_body_parts
from pacerplus.core.artefacts import provenance, read_npz, save_figure, write_npz
from pacerplus.core.catalogue import MASK, MASK_PNG, REFERENCE
from pacerplus.core.config import load_yaml_file, validate
from pacerplus.core.errors import InputError
from pacerplus.core.settings import to_section
from pacerplus.core.stage import StageContext
from pacerplus.stages.masks.settings import MaskEdit, MasksSettings

N_JOINTS = 24


def joint_names() -> tuple[str, ...]:
    """The 24 joint names in skeleton (depth-first) order."""
    return tuple(SKELETON.names)


def body_parts() -> dict[str, tuple[str, ...]]:
    """Body-part presets of docs/CONVENTIONS.md ('Body parts used by masks and reports'): the body's table."""
    return skeleton_body_parts()


def parse_edit(item: Any, source: str) -> MaskEdit:
    """One edit from a mapping (an edits file's entry); InputError naming `source` if malformed."""
    if not isinstance(item, dict):
        raise InputError(f"{source}: each edit must be a mapping, got {type(item).__name__}")
    part, action = item.get("part"), item.get("action")
    valid_parts = set(body_parts()) | set(joint_names())
    if part not in valid_parts:
        raise InputError(f"{source}: edit part '{part}' is not one of {sorted(valid_parts)}")
    if action not in ("force", "drop"):
        raise InputError(f"{source}: edit action '{action}' must be 'force' or 'drop'")
    start, end = item.get("start"), item.get("end")
    if start is not None and end is not None and float(end) < float(start):
        raise InputError(f"{source}: edit end {end} is before start {start}")
    return MaskEdit(part, action, None if start is None else float(start), None if end is None else float(end))


def check_edits(edits: tuple[MaskEdit, ...], source: str) -> tuple[MaskEdit, ...]:
    """`edits` (typed, from the config) checked like an edits file's: InputError naming `source`."""
    return tuple(parse_edit(vars(e), source) for e in edits)


def load_edits_file(path: str | Path) -> tuple[MaskEdit, ...]:
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: mask edit file not found")
    data = load_yaml_file(path, "mask edit file") or []
    if isinstance(data, dict):
        data = data.get("edits", [])
    if not isinstance(data, list):
        raise InputError(f"{path}: expected a list of edits (or a mapping with 'edits')")
    return tuple(parse_edit(e, str(path)) for e in data)


def hysteresis(conf: np.ndarray, on: float, off: float) -> np.ndarray:
    """Per-joint trusted state [T, J]: enters at conf >= on, leaves at conf < off."""
    state = np.zeros(conf.shape[1], dtype=bool)
    out = np.zeros(conf.shape, dtype=bool)
    for k in range(conf.shape[0]):
        state = np.where(state, conf[k] >= off, conf[k] >= on)
        out[k] = state
    return out


def runs(column: np.ndarray) -> list[tuple[int, int, bool]]:
    """Runs of equal values in a 1-D bool array as (start, stop, value)."""
    if column.size == 0:
        return []
    edges = np.flatnonzero(np.diff(column.astype(np.int8))) + 1
    starts = np.concatenate([[0], edges])
    stops = np.concatenate([edges, [column.size]])
    return [(int(a), int(b), bool(column[a])) for a, b in zip(starts, stops)]


def apply_run_lengths(mask: np.ndarray, min_run: int, fill_gap: int) -> np.ndarray:
    """Fill interior untrusted gaps shorter than `fill_gap`, then drop trusted runs shorter than `min_run`."""
    out = mask.copy()
    for j in range(out.shape[1]):
        col = out[:, j]
        segs = runs(col)
        for i, (a, b, value) in enumerate(segs):
            interior = 0 < i < len(segs) - 1
            if not value and interior and b - a < fill_gap:
                col[a:b] = True
        for a, b, value in runs(col):
            if value and b - a < min_run:
                col[a:b] = False
    return out


def apply_edits(mask: np.ndarray, t_rel: np.ndarray, edits: tuple[MaskEdit, ...]) -> np.ndarray:
    """Force / drop body parts over time windows (seconds from the first frame)."""
    out = mask.copy()
    names = joint_names()
    parts = body_parts()
    for e in edits:
        joints = parts.get(e.part, (e.part,))
        cols = [names.index(n) for n in joints]
        lo = -np.inf if e.start is None else e.start - 1e-9
        hi = np.inf if e.end is None else e.end + 1e-9
        rows = (t_rel >= lo) & (t_rel <= hi)
        out[np.ix_(rows, cols)] = e.action == "force"
    return out


def compute_mask(conf: np.ndarray, t: np.ndarray, cfg: MasksSettings, edits: tuple[MaskEdit, ...] = ()) -> np.ndarray:
    """The [T, 24] bool mask from confidences [T, 24] by the module's rules."""
    conf = np.nan_to_num(np.asarray(conf, dtype=float), nan=0.0)
    trusted = hysteresis(conf, cfg.threshold_on, cfg.threshold_off)
    whole = trusted.mean(axis=1) >= cfg.whole_body_fraction - 1e-9
    trusted[whole] = True
    trusted = apply_run_lengths(trusted, cfg.min_run_frames, cfg.fill_gap_frames)
    never_seen = ~(conf >= cfg.threshold_on).any(axis=0)
    trusted[:, never_seen] = False
    t_rel = np.asarray(t, dtype=float) - (float(t[0]) if len(t) else 0.0)
    return apply_edits(trusted, t_rel, edits)


def read_reference_conf(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """conf [T, 24] and t [T] from a pose3d reference.npz."""
    arrays, meta = read_npz(path)
    if "conf" not in arrays:
        raise InputError(f"{path}: missing array 'conf' (expected [T, 24] joint confidences)")
    conf = arrays["conf"]
    if conf.ndim != 2 or conf.shape[1] != N_JOINTS:
        raise InputError(f"{path}: 'conf' has shape {conf.shape}, expected [T, {N_JOINTS}]")
    fps = float(meta.get("fps", 30.0))
    t0 = float(meta.get("t0", 0.0))
    if "root_pos" in arrays and len(arrays["root_pos"]) != len(conf):
        raise InputError(f"{path}: 'conf' has {len(conf)} frames but 'root_pos' has {len(arrays['root_pos'])}")
    t = t0 + np.arange(len(conf)) / fps
    return conf, t


def heat_map_figure(conf: np.ndarray, mask: np.ndarray, t: np.ndarray, title: str) -> Any:
    """Two heat maps (joints x time): confidence, and the mask that results."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = joint_names()
    fig, axes = plt.subplots(2, 1, figsize=(10, 7), sharex=True, constrained_layout=True)
    extent = (float(t[0]), float(t[-1]) if len(t) > 1 else float(t[0]) + 1 / 30, N_JOINTS - 0.5, -0.5)
    for ax, data, label, cmap in ((axes[0], conf, "confidence", "viridis"), (axes[1], mask, "mask (1 = tracked)", "Greys")):
        im = ax.imshow(np.asarray(data, float).T, aspect="auto", interpolation="nearest", cmap=cmap,
                       vmin=0, vmax=1, extent=extent)
        ax.set_yticks(range(N_JOINTS), names, fontsize=6)
        ax.set_title(f"{title}: {label}", fontsize=9)
        fig.colorbar(im, ax=ax, fraction=0.02)
    axes[1].set_xlabel("t (s)")
    return fig


def run(ctx: StageContext) -> None:
    s = ctx.settings(MasksSettings)
    edits = check_edits(s.edits, "config masks.edits") + (load_edits_file(s.edits_file) if s.edits_file else ())
    ref_path = ctx.path(REFERENCE)
    conf, t = read_reference_conf(ref_path)
    mask = compute_mask(conf, t, s, edits)
    out = ctx.path(MASK)
    meta = {
        **provenance(ctx.config, ctx.seed),
        "pedestrian": ctx.pedestrian,
        "fps": 30.0,
        "t0": float(t[0]) if len(t) else 0.0,
        "joint_names": list(joint_names()),
        "rules": to_section(s),
        "n_edits": len(edits),
        "tracked_fraction": float(mask.mean()) if mask.size else 0.0,
        "source": str(ref_path.relative_to(ctx.run_dir)) if ref_path.is_relative_to(ctx.run_dir) else str(ref_path),
    }
    validate(meta, MASK.schema, str(out))
    write_npz(out, meta=meta, mask=mask.astype(bool), t=t.astype(np.float64))
    fig = heat_map_figure(conf, mask, t, f"pedestrian {ctx.pedestrian}")
    save_figure(ctx.path(MASK_PNG), fig)
    import matplotlib.pyplot as plt

    plt.close(fig)

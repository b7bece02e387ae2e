"""`pacerplus train lifter`: fit the lifter on synthetic windows, evaluate it on held-out motions, export ONNX.

OUT gets: `bank_train.npz` / `bank_held_out.npz` (the motions at 30 Hz, built once), `checkpoint.pt`
(every `train.checkpoint_every` steps: a killed run resumes from it and ends where an unbroken one
does), `model.pt` (weights + metadata), `curves.csv` / `curves.png` (held-out figures every
`train.eval_every` steps), `eval.json` (the final held-out figures), `lifter.onnx` and
`summary.json`. Deterministic: the weights come from `torch.manual_seed(seed)`, batch s (and its
dropout) from (seed, s) alone.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pacerplus.core.artefacts import atomic_path, write_csv, write_json
from pacerplus.core.errors import InputError
from pacerplus.core.torch_files import load_torch, save_torch
from pacerplus.lifter.config import LifterConfig
from pacerplus.lifter.data import Batch, MotionBank, build_bank, sample_windows
from pacerplus.lifter.net import FORMAT, LifterNet, fk_matrices, sixd_to_matrix

CURVE_FIELDS = ("step", "lr", "train_loss", "mpjpe_mm", "mpjpe_occluded_mm", "rot_deg", "rot_occluded_deg",
                "mean_pose_mm", "wall_s", "cpu_s")
STD_FLOOR = 1e-3


@dataclass
class TrainResult:
    out: Path
    steps_run: int
    summary: dict[str, Any]


def fingerprint(cfg: LifterConfig) -> str:
    """Hash of everything that shapes the weights but the step count (a longer run resumes a shorter one)."""
    body = cfg.to_dict()
    body["train"] = {k: v for k, v in body["train"].items() if k not in ("steps", "eval_every", "checkpoint_every", "threads")}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()[:16]


def _bank(cfg: LifterConfig, path: Path, seed: int, count: int, log: Callable[[str], None]) -> MotionBank:
    key = hashlib.sha256(json.dumps([cfg.corpus(), seed, count], sort_keys=True).encode()).hexdigest()[:16]
    if path.exists():
        with np.load(path) as z:
            ok = "key" in z.files and str(z["key"]) == key
        if ok:
            return MotionBank.load(path)
    t0 = time.process_time()
    bank = build_bank(cfg.corpus(), seed, count)
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, root=bank.root, rot=bank.rot, starts=bank.starts, lengths=bank.lengths, key=key)
    log(f"motions: {count} clip(s) of seed {seed}, {len(bank.root) / 30.0:.0f} s at 30 Hz, built in {time.process_time() - t0:.0f} CPU s")
    return bank


def _lr(cfg: LifterConfig, step: int) -> float:
    n = max(cfg.train.steps - 1, 1)
    return cfg.train.lr * (cfg.train.lr_final / cfg.train.lr) ** (min(step, n) / n)


def _tensors(b: Batch) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    return torch.from_numpy(b.x), torch.from_numpy(b.pos), torch.from_numpy(b.rot)


def losses(net: LifterNet, cfg: LifterConfig, x: torch.Tensor, pos: torch.Tensor, rot: torch.Tensor) -> dict[str, torch.Tensor]:
    """The weighted loss and its parts for one batch."""
    p_pos, p6 = net(x)
    p_rot = sixd_to_matrix(p6)
    l_pos = (p_pos - pos).norm(dim=-1).mean()
    l_rot = ((p_rot - rot) ** 2).sum((-1, -2)).mean()
    out = {"position": l_pos, "rotation": l_rot}
    total = cfg.loss.position * l_pos + cfg.loss.rotation * l_rot
    if cfg.loss.fk > 0:
        l_fk = (fk_matrices(p_rot) - fk_matrices(rot)).norm(dim=-1).mean()
        out["fk"] = l_fk
        total = total + cfg.loss.fk * l_fk
    out["total"] = total
    return out


def rotation_error_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Geodesic angle (degrees) between rotation matrices [..., 3, 3]."""
    tr = np.einsum("...ij,...ij->...", a, b)
    return np.degrees(np.arccos(np.clip((tr - 1.0) / 2.0, -1.0, 1.0)))


def predict(net: LifterNet, x: np.ndarray, size: int = 2048) -> tuple[np.ndarray, np.ndarray]:
    """(positions [N, 24, 3], rotation matrices [N, 24, 3, 3]) in eval mode."""
    net.eval()
    ps, rs = [], []
    with torch.no_grad():
        for i in range(0, len(x), size):
            p, r6 = net(torch.from_numpy(np.ascontiguousarray(x[i:i + size], np.float32)))
            ps.append(p.numpy())
            rs.append(sixd_to_matrix(r6).numpy())
    return np.concatenate(ps), np.concatenate(rs)


def mpjpe_mm(pred: np.ndarray, true: np.ndarray) -> float:
    """Mean joint position error (mm) over the 23 joints below the pelvis (root-relative)."""
    return float(np.linalg.norm(pred[:, 1:] - true[:, 1:], axis=-1).mean() * 1000.0)


def evaluate(net: LifterNet, sets: dict[str, Batch], mean_pose: np.ndarray) -> dict[str, float]:
    out: dict[str, float] = {}
    for name, b in sets.items():
        p, r = predict(net, b.x)
        suffix = "" if name == "clean" else f"_{name}"
        out[f"mpjpe{suffix}_mm"] = mpjpe_mm(p, b.pos)
        out[f"rot{suffix}_deg"] = float(rotation_error_deg(r, b.rot).mean())
        if name == "clean":
            out["mean_pose_mm"] = mpjpe_mm(np.broadcast_to(mean_pose, b.pos.shape), b.pos)
    return out


def held_out_sets(cfg: LifterConfig, bank: MotionBank, n: int | None = None) -> dict[str, Batch]:
    """Fixed held-out windows: `clean` (noise only) and `occluded` (the training distribution)."""
    n = int(n or cfg.train.eval_windows)
    return {"clean": sample_windows(bank, cfg, np.random.default_rng([cfg.motions.held_out_seed, 1]), n, occlusion=False),
            "occluded": sample_windows(bank, cfg, np.random.default_rng([cfg.motions.held_out_seed, 2]), n, occlusion=True)}


def model_meta(cfg: LifterConfig, fp: str, steps: int) -> dict[str, Any]:
    return {"format": FORMAT, "window": cfg.window, "hidden": cfg.net.hidden, "blocks": cfg.net.blocks,
            "dropout": cfg.net.dropout, "fingerprint": fp, "steps": steps, "config": cfg.to_dict()}


def write_curves(out: Path, curves: list[dict[str, float]]) -> None:
    write_csv(out / "curves.csv", list(CURVE_FIELDS), curves)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4), dpi=100)
    st = [r["step"] for r in curves]
    ax.plot(st, [r["mpjpe_mm"] for r in curves], label="held out, noise only")
    ax.plot(st, [r["mpjpe_occluded_mm"] for r in curves], label="held out, occlusion")
    ax.plot(st, [r["mean_pose_mm"] for r in curves], ":", label="mean pose")
    ax.set_xlabel("step")
    ax.set_ylabel("MPJPE (mm)")
    ax.set_title("lifter")
    ax.legend()
    fig.tight_layout()
    with atomic_path(out / "curves.png") as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def train(cfg: LifterConfig, out: Path, log: Callable[[str], None] = lambda m: None,
          on_step: Callable[[int, int], None] | None = None) -> TrainResult:
    """Train (or resume training) the lifter into `out`; export `out/lifter.onnx` at the end."""
    cpu0 = time.process_time()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(cfg.train.threads)
    fp = fingerprint(cfg)
    bank = _bank(cfg, out / "bank_train.npz", cfg.motions.seed, cfg.motions.clips, log)
    held = _bank(cfg, out / "bank_held_out.npz", cfg.motions.held_out_seed, cfg.motions.held_out, log)
    sets = held_out_sets(cfg, held)
    scale = sample_windows(bank, cfg, np.random.default_rng([cfg.seed, 2**31 - 1]), 4096)
    mean_pose = scale.pos.mean(0)
    torch.manual_seed(cfg.seed)
    net = LifterNet(cfg.window, cfg.net.hidden, cfg.net.blocks, cfg.net.dropout)
    xs = torch.from_numpy(scale.x).reshape(len(scale.x), -1)
    net.set_input_scale(xs.mean(0), xs.std(0).clamp_min(STD_FLOOR))
    opt = torch.optim.Adam(net.parameters(), lr=cfg.train.lr, weight_decay=cfg.train.weight_decay)
    curves: list[dict[str, float]] = []
    step = 0
    ckpt_path = out / "checkpoint.pt"
    prior_wall = prior_cpu = 0.0
    if ckpt_path.exists():
        ckpt = load_torch(ckpt_path)
        if ckpt.get("fingerprint") != fp:
            raise InputError(f"{out}: holds a lifter run of another config (fingerprint {ckpt.get('fingerprint')}, this one {fp}); use a new --out")
        net.load_state_dict(ckpt["model"])
        opt.load_state_dict(ckpt["optim"])
        curves, step = list(ckpt["curves"]), int(ckpt["step"])
        prior_wall, prior_cpu = float(ckpt.get("wall_s", 0.0)), float(ckpt.get("cpu_s", 0.0))
        log(f"resumed at step {step} from {ckpt_path}")
    start_step = step
    t_wall, t_cpu = time.time(), time.process_time()
    running, count = 0.0, 0
    total_steps = cfg.train.steps

    def elapsed() -> tuple[float, float]:
        return prior_wall + time.time() - t_wall, prior_cpu + time.process_time() - t_cpu

    def checkpoint() -> None:
        w, c = elapsed()
        save_torch(ckpt_path, {"fingerprint": fp, "step": step, "model": net.state_dict(), "optim": opt.state_dict(),
                               "curves": curves, "wall_s": w, "cpu_s": c})

    while step < total_steps:
        lr = _lr(cfg, step)
        for g in opt.param_groups:
            g["lr"] = lr
        b = sample_windows(bank, cfg, np.random.default_rng([cfg.seed, step]), cfg.train.batch_size)
        torch.manual_seed(cfg.seed * 1_000_003 + step)
        net.train()
        loss = losses(net, cfg, *_tensors(b))["total"]
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        running += float(loss.detach())
        count += 1
        step += 1
        if step % cfg.train.eval_every == 0 or step == total_steps:
            w, c = elapsed()
            row = {"step": step, "lr": lr, "train_loss": running / max(count, 1), **evaluate(net, sets, mean_pose),
                   "wall_s": w, "cpu_s": c}
            curves.append(row)
            running, count = 0.0, 0
            write_curves(out, curves)
            log(f"step {step}/{total_steps}: train loss {row['train_loss']:.4f}; held out MPJPE {row['mpjpe_mm']:.1f} mm "
                f"(occluded {row['mpjpe_occluded_mm']:.1f}, mean pose {row['mean_pose_mm']:.1f}), rotations "
                f"{row['rot_deg']:.1f} deg, lr {lr:.1e}")
        if step % cfg.train.checkpoint_every == 0 or step == total_steps:
            checkpoint()
        if on_step:
            on_step(step, total_steps)

    meta = model_meta(cfg, fp, step)
    save_torch(out / "model.pt", {"meta": meta, "state_dict": net.state_dict(), "mean_pose": mean_pose})
    final = evaluate(net, sets, mean_pose)
    write_json(out / "eval.json", {"held_out_clips": cfg.motions.held_out, "held_out_seed": cfg.motions.held_out_seed,
                                   "windows_per_set": cfg.train.eval_windows, **final})
    from pacerplus.lifter.export import export

    rep = export(out / "model.pt", out / "lifter.onnx")
    wall, cpu = elapsed()
    summary = {"fingerprint": fp, "steps": step, "steps_this_call": step - start_step, "batch_size": cfg.train.batch_size,
               "windows_seen": step * cfg.train.batch_size, "parameters": rep["parameters"], "onnx": rep,
               "train_wall_s": wall, "train_cpu_s": cpu, "cpu_s_this_call": time.process_time() - cpu0,
               "threads": cfg.train.threads, "motions_s": {"train": len(bank.root) / 30.0, "held_out": len(held.root) / 30.0},
               "final": final}
    write_json(out / "summary.json", summary)
    return TrainResult(out, step - start_step, summary)

"""Behaviour cloning: an MLP regressed on the teacher's labels (`pacerplus train fit`).

MODEL_DIR gets: `checkpoint.pt` (after every epoch: a killed fit resumes from it), `model.pt`
(weights + metadata, what `export` reads), `normalizer.npz` (the ObsNormalizer fitted on the
training rows; also folded into the network), `curves.csv` / `curves.png` (losses per epoch),
`split.json` (items trained on / held out) and `summary.json`.

Loss: MSE on the actions standardised per dimension (std floor `ACTION_STD_FLOOR` rad); the
curves also give the held-out RMSE in rad. Deterministic: the initial weights come from
`torch.manual_seed(seed)`, epoch e's batch order from numpy's generator seeded (seed, e), so a
resumed fit ends where an unbroken one does.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pacerplus.core.artefacts import atomic_path, write_csv, write_json
from pacerplus.core.errors import InputError
from pacerplus.core.torch_files import load_torch, save_torch
from pacerplus.policy.fitdata import FitData, layout_hash, load_fit_data
from pacerplus.policy.net import PolicyMLP
from pacerplus.stages.simulate.policy.observations import OBS_DIM, ObsNormalizer, layout_signature

ACTION_STD_FLOOR = 1e-3  # rad: hinges the teacher never moves off the nominal keep a finite scale
FORMAT = "pacerplus-policy-model"
CURVE_FIELDS = ("epoch", "lr", "train_loss", "val_loss", "train_rmse_rad", "val_rmse_rad", "wall_s")


@dataclass
class FitResult:
    model_dir: Path
    epochs_run: int  # this call (0: the checkpoint was already complete)
    curves: list[dict[str, float]]
    summary: dict[str, Any]


def fit_fingerprint(fit_cfg: dict[str, Any], data: FitData) -> str:
    body = {"fit": fit_cfg, "train": data.train_items, "val": data.val_items, "rows": [len(data.train.action), len(data.val.action)],
            "layout": layout_hash()}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()[:16]


def _lr(cfg: dict[str, Any], epoch: int) -> float:
    """Exponential decay from `lr` (first epoch) to `lr_final` (last)."""
    n = max(int(cfg["epochs"]) - 1, 1)
    return float(cfg["lr"]) * (float(cfg["lr_final"]) / float(cfg["lr"])) ** (epoch / n)


def _batches(n: int, size: int, rng: np.random.Generator) -> list[np.ndarray]:
    order = rng.permutation(n)
    return [order[i:i + size] for i in range(0, n, size)]


def _evaluate(net: PolicyMLP, obs: torch.Tensor, act: torch.Tensor, size: int = 4096) -> tuple[float, float]:
    """(standardised MSE, RMSE in rad) over all rows."""
    if len(obs) == 0:
        return float("nan"), float("nan")
    se_n = se_r = 0.0
    with torch.no_grad():
        for i in range(0, len(obs), size):
            pred_n = net.normalized(obs[i:i + size])
            target_n = (act[i:i + size] - net.act_mean) / net.act_std
            se_n += float(((pred_n - target_n) ** 2).sum())
            se_r += float((((pred_n * net.act_std + net.act_mean) - act[i:i + size]) ** 2).sum())
    count = act.numel()
    return se_n / count, float(np.sqrt(se_r / count))


def write_curves(model_dir: Path, curves: list[dict[str, float]]) -> None:
    write_csv(model_dir / "curves.csv", CURVE_FIELDS, curves)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4), dpi=100)
    ep = [r["epoch"] for r in curves]
    ax.plot(ep, [r["train_loss"] for r in curves], label="train")
    ax.plot(ep, [r["val_loss"] for r in curves], label="held out")
    ax.set_yscale("log")
    ax.set_xlabel("epoch")
    ax.set_ylabel("MSE (standardised actions)")
    ax.set_title("behaviour cloning")
    ax.legend()
    fig.tight_layout()
    with atomic_path(model_dir / "curves.png") as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def fit(fit_cfg: dict[str, Any], data_dir: Path | Sequence[Path], model_dir: Path, cache_dir: Path | None = None,
        on_epoch: Callable[[dict[str, float]], None] | None = None, on_data: Callable[[FitData], None] | None = None) -> FitResult:
    """Fit (or resume fitting) the policy on the shards under `data_dir` into `model_dir`."""
    t_start = time.process_time()
    model_dir = Path(model_dir)
    cache_dir = Path(cache_dir) if cache_dir is not None else model_dir.parent / "obs_cache"
    torch.set_num_threads(int(fit_cfg["threads"]))
    seed = int(fit_cfg["seed"])
    data = load_fit_data(_data_arg(data_dir), cache_dir, float(fit_cfg["val_fraction"]), seed, bool(fit_cfg["use_fallback_rows"]))
    if on_data:
        on_data(data)
    n = len(data.train.action)
    if n == 0:
        raise InputError(f"{data_dir}: no usable training rows (every item held out or every label failed)")
    fp = fit_fingerprint(fit_cfg, data)
    norm = ObsNormalizer(OBS_DIM)
    for i in range(0, n, 8192):
        norm.update(data.train.obs[i:i + 8192])
    act_mean = data.train.action.mean(axis=0)
    act_std = np.maximum(data.train.action.std(axis=0), ACTION_STD_FLOOR)
    torch.manual_seed(seed)
    hidden = [int(h) for h in fit_cfg["hidden"]]
    net = PolicyMLP(OBS_DIM, data.train.action.shape[1], hidden, str(fit_cfg["activation"]), norm.clip)
    net.set_scales(norm.mean, norm.std, act_mean, act_std)
    opt = torch.optim.Adam(net.parameters(), lr=float(fit_cfg["lr"]), weight_decay=float(fit_cfg["weight_decay"]))
    curves: list[dict[str, float]] = []
    start_epoch = 0
    ckpt_path = model_dir / "checkpoint.pt"
    if ckpt_path.exists():
        ckpt = load_torch(ckpt_path)
        if ckpt.get("fingerprint") != fp:
            raise InputError(f"{model_dir}: holds a fit of another config or dataset (fingerprint {ckpt.get('fingerprint')}, "
                             f"this one {fp}); use a new --out")
        net.load_state_dict(ckpt["model"])
        opt.load_state_dict(ckpt["optim"])
        curves, start_epoch = list(ckpt["curves"]), int(ckpt["epoch"])
    obs_t, act_t = torch.from_numpy(data.train.obs), torch.from_numpy(data.train.action)
    vobs_t, vact_t = torch.from_numpy(data.val.obs), torch.from_numpy(data.val.action)
    epochs, bs = int(fit_cfg["epochs"]), int(fit_cfg["batch_size"])
    for epoch in range(start_epoch, epochs):
        t0 = time.time()
        lr = _lr(fit_cfg, epoch)
        for g in opt.param_groups:
            g["lr"] = lr
        net.train()
        total = 0.0
        for idx in _batches(n, bs, np.random.default_rng([seed, epoch])):
            it = torch.from_numpy(idx)
            pred = net.normalized(obs_t[it])
            target = (act_t[it] - net.act_mean) / net.act_std
            loss = torch.mean((pred - target) ** 2)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += loss.item() * len(idx)
        net.eval()
        _, train_rmse = _evaluate(net, obs_t, act_t)
        val_loss, val_rmse = _evaluate(net, vobs_t, vact_t)
        row = {"epoch": epoch + 1, "lr": lr, "train_loss": total / n, "val_loss": val_loss, "train_rmse_rad": train_rmse,
               "val_rmse_rad": val_rmse, "wall_s": time.time() - t0}
        curves.append(row)
        save_torch(ckpt_path, {"fingerprint": fp, "epoch": epoch + 1, "model": net.state_dict(), "optim": opt.state_dict(),
                               "curves": curves})
        write_curves(model_dir, curves)
        if on_epoch:
            on_epoch(row)
    meta = {"format": FORMAT, "obs_dim": OBS_DIM, "act_dim": int(data.train.action.shape[1]), "hidden": hidden,
            "activation": str(fit_cfg["activation"]), "obs_clip": norm.clip, "layout": layout_signature(), "fingerprint": fp,
            "fit": fit_cfg, "epochs": len(curves), "teacher_section": _teacher_section(data_dir)}
    save_torch(model_dir / "model.pt", {"meta": meta, "state_dict": net.state_dict()})
    norm.save(model_dir / "normalizer.npz")
    write_json(model_dir / "split.json", {"seed": seed, "val_fraction": float(fit_cfg["val_fraction"]),
                                          "train_items": data.train_items, "held_out_items": data.val_items})
    last = curves[-1] if curves else {}
    summary = {
        "data": str(data_dir) if isinstance(data_dir, (str, Path)) else [str(d) for d in data_dir],
        "shards": len(data.train_items) + len(data.val_items), "train_items": len(data.train_items),
        "held_out_items": data.val_items, "sim_s": data.sim_s, "hours_of_motion": data.sim_s / 3600.0,
        "rows": {"train": n, "held_out": int(len(data.val.action)), **data.counts},
        "train_rows_clean": int((~data.train.branch).sum()), "train_rows_branch": int(data.train.branch.sum()),
        "epochs": len(curves), "steps": int(len(curves) * np.ceil(n / bs)), "batch_size": bs, "hidden": hidden,
        "parameters": int(sum(p.numel() for p in net.parameters())), "cached_shards": data.cached,
        "final": {k: last.get(k) for k in ("train_loss", "val_loss", "train_rmse_rad", "val_rmse_rad")},
        "best_val_loss": min((r["val_loss"] for r in curves if np.isfinite(r["val_loss"])), default=None),
        "fit_wall_s": float(sum(r["wall_s"] for r in curves)), "cpu_s_this_call": time.process_time() - t_start,
        "threads": int(fit_cfg["threads"]), "fingerprint": fp,
    }
    write_json(model_dir / "summary.json", summary)
    return FitResult(model_dir, max(0, epochs - start_epoch), curves, summary)


def _data_arg(data_dir: Path | Sequence[Path]) -> Path | list[Path]:
    """One dataset folder, or several (DAgger's rounds)."""
    return Path(data_dir) if isinstance(data_dir, (str, Path)) else [Path(d) for d in data_dir]


def _teacher_section(data_dir: Path | Sequence[Path]) -> dict[str, Any]:
    from pacerplus.policy.fitdata import shard_files, teacher_section_of
    from pacerplus.policy.shards import read_meta

    s = teacher_section_of(read_meta(shard_files(_data_arg(data_dir))[0]))
    return {k: s.get(k) for k in ("controller", "timestep", "integrator", "gain_scale", "velocity_feedforward", "target_ramp",
                                  "armature", "leg_armature")}

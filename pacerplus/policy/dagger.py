"""DAgger for the tracking policy (`pacerplus train dagger`): label the states the student visits.

Round 0 labels states ON the reference (the kinematic reference state at frame k,
`runner.reference_state`, plus small Gaussian noise on the hinge angles and the velocities) every
`every` control steps with `Labeller.label`, so no clean-path search is needed, and fits a first
student on them. Round r >= 1 rolls the student of round r - 1 out on the training references
(`runner.simulate_policy`: the simulate stage's `controller: policy` rollout, its fall handling and
resets included), labels the states it drove every `every` steps (not the fall-recovery frames:
those are the plain controller's; with `first_fall_only` only up to the first fall), adds them as
shards and refits on the shards of every round so far. After each fit the model is exported to
ONNX and rolled out on the training references and on held-out ones (another corpus seed, never
labelled): falls per simulated second and the mean tracking error go to OUT/dagger.csv / .png.

Layout of OUT (every piece a file; a killed run resumes at the first missing one):

    OUT/dagger.json                  the config it was started with (another one is refused; `rounds` may grow)
    OUT/round_RR/shards/<item>.npz   teacher-shard format (`shards.py`): no clean path, the labelled states as branch rows
    OUT/round_RR/model/              `fit.fit`'s MODEL_DIR (checkpoint, model.pt, curves, summary) on rounds 0..RR
    OUT/round_RR/policy.onnx         its export
    OUT/round_RR/eval.json           the student's rollouts: falls, simulated s, tracking error, CPU s
    OUT/obs_cache/                   the fit's observation rows per shard
    OUT/dagger.csv, OUT/dagger.png   one row per round
"""

from __future__ import annotations

import copy
import hashlib
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from pacerplus.core.artefacts import atomic_path, read_json, write_csv, write_json
from pacerplus.core.config import deep_merge, validate
from pacerplus.core.settings import from_section
from pacerplus.policy.collect import TRAIN_SCHEMA, teacher_section
from pacerplus.policy.corpus import CorpusItem, build_reference, corpus_items
from pacerplus.stages.simulate.policy.observations import body_state
from pacerplus.policy.shards import pin_config, read_meta, shard_ids, shard_path, write_shard
from pacerplus.policy.teacher import LabelConfig, Labeller, Teacher, build_teacher

CSV_FIELDS = ("round", "labelled_items", "new_rows", "new_rows_ok", "rows", "train_falls_per_s", "held_out_falls_per_s",
              "train_track_err_m", "held_out_track_err_m", "train_sim_s", "held_out_sim_s", "label_cpu_s",
              "cpu_s_per_label", "rollout_cpu_s", "fit_cpu_s", "eval_cpu_s", "cpu_s")
LABEL_KEY = 100000  # Labeller keys of DAgger labels: key = LABEL_KEY + round (collect's branches use keys < 100000)


def round_dir(out: Path, r: int) -> Path:
    return Path(out) / f"round_{r:02d}"


def fit_section(cfg: dict[str, Any]) -> dict[str, Any]:
    """The fit config DAgger's refits use: the `fit` section with `dagger.fit` merged over it (validated)."""
    merged = deep_merge(cfg["fit"], cfg["dagger"].get("fit") or {})
    whole = copy.deepcopy(cfg)
    whole["fit"] = merged
    validate(whole, TRAIN_SCHEMA, "dagger.fit merged over fit")
    return merged


def fingerprint(cfg: dict[str, Any]) -> str:
    """Hash of everything that shapes a round's shards and models (not `dagger.rounds`: more rounds may follow)."""
    body = {"dagger": {k: v for k, v in cfg["dagger"].items() if k != "rounds"},
            "collect": {k: cfg["collect"][k] for k in ("seed", "simulate", "corpus", "label")}, "fit": fit_section(cfg)}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()[:16]


def check_out_dir(out: Path, cfg: dict[str, Any]) -> None:
    """Record the config in OUT/dagger.json, or refuse a folder started with another one."""
    pin_config(Path(out) / "dagger.json", fingerprint(cfg),
               {"dagger": cfg["dagger"], "collect": cfg["collect"], "fit": fit_section(cfg)}, "a DAgger run of another config")


def label_config(collect_cfg: dict[str, Any]) -> LabelConfig:
    lab = collect_cfg["label"]
    return LabelConfig(int(lab["window"]), int(lab["beam"]), int(lab["samples"]), lab.get("lookahead_steps"))


# ---------------------------------------------------------------------------------------------- states to label


def noisy_reference_state(teacher: Teacher, k: int, noise: dict[str, Any], rng: np.random.Generator) -> np.ndarray:
    """`runner.reference_state` at frame k with Gaussian noise on the hinge angles (`hinge` rad), hinge rates
    (`hinge_vel` rad/s) and root velocity (`root_vel` m/s and rad/s); feet lifted out of the ground again."""
    from pacerplus.stages.simulate.runner import reference_state

    sim = teacher.main.sim
    m = sim.model
    state = reference_state(sim, teacher.target, k, teacher.terrain)
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, state, kind)
    d.qpos[7:] += rng.standard_normal(m.nq - 7) * float(noise["hinge"])
    d.qvel[6:] += rng.standard_normal(m.nv - 6) * float(noise["hinge_vel"])
    d.qvel[:6] += rng.standard_normal(6) * float(noise["root_vel"])
    mujoco.mj_forward(m, d)
    depth = min([c.dist for c in d.contact[: d.ncon]], default=0.0)
    if depth < 0:
        d.qpos[2] += -depth + 0.002
        mujoco.mj_forward(m, d)
    out = np.empty_like(state)
    mujoco.mj_getState(m, d, out, kind)
    return out


@dataclass
class Rollout:
    """The student's run over one reference (the simulate stage's policy rollout)."""

    states: np.ndarray  # [T, nstate]
    ctrl: np.ndarray  # [T, 69]
    fall: np.ndarray  # [T] bool: fall-recovery frames (not the student's)
    falls: list[dict]
    sim_s: float
    track_err_m: float  # mean world-frame joint position error over tracked joints, student-driven frames
    cpu_s: float


def rollout(teacher: Teacher, net: Any) -> Rollout:
    """`controller: policy` on the teacher's target, in its main setting (`runner.simulate_policy`)."""
    from pacerplus.stages.simulate.policy.actions import action_lead
    from pacerplus.stages.simulate.policy.controller import PolicyController
    from pacerplus.stages.simulate.controllers import build_controller
    from pacerplus.stages.simulate.runner import simulate_policy
    from pacerplus.stages.simulate.settings import SimulateSettings

    t0 = time.process_time()
    s = from_section(SimulateSettings, teacher.section, "simulate")
    sim, target, k0 = teacher.main.sim, teacher.target, teacher.start_frame
    policy = PolicyController(sim, teacher.terrain, action_lead(sim, {"velocity_feedforward": s.velocity_feedforward}), None, net)
    res = simulate_policy(sim, target, policy, build_controller(s, name="pd"), teacher.main.cfg, teacher.terrain, k0, s.reset_delay)
    T = target.num_frames
    frames = np.arange(k0 + 1, T)
    frames = frames[~res.fall[frames]]
    err = float("nan")
    if len(frames):
        pos = body_state(sim, res.states[frames], mujoco.MjData(sim.model)).body_pos
        w = target.mask[frames].astype(float)
        dist = np.linalg.norm(pos - target.joint_pos[frames], axis=-1)
        err = float((dist * w).sum() / max(w.sum(), 1.0)) if w.sum() > 0 else float("nan")
    return Rollout(res.states, res.ctrl, res.fall, res.falls, max((T - 1 - k0) / target.fps, 1e-9), err, time.process_time() - t0)


def student_frames(ro: Rollout, k0: int, every: int, first_fall_only: bool) -> np.ndarray:
    """Frames whose state the student drove into (not fall recovery), every `every` steps from the start or a reset,
    each with reference frames left to label from; with `first_fall_only` only those before the first fall."""
    T = len(ro.fall)
    out, run = [], 0
    for k in range(k0, T - 1):
        if ro.fall[k]:
            if first_fall_only:
                break
            run = 0
            continue
        if run % every == 0:
            out.append(k)
        run += 1
    return np.array(out, int)


# ---------------------------------------------------------------------------------------------- one shard


def label_item(item: CorpusItem, r: int, cfg: dict[str, Any], section: dict[str, Any], net: Any | None) -> tuple[dict, dict]:
    """Arrays and metadata of round r's shard of `item`: states on the noisy reference (r = 0, `net` None) or the
    states the student `net` visits, each labelled by `Labeller.label`."""
    dg = cfg["dagger"]
    ref = build_reference(item)
    teacher = build_teacher(ref, section)
    target, k0, T = teacher.target, teacher.start_frame, teacher.target.num_frames
    every = int(dg["every"])
    t0 = time.process_time()
    ro = None
    if net is None:
        frames = np.arange(k0, T - 1, every)
        rng = np.random.default_rng([int(item.seed), 3])
        states = np.array([noisy_reference_state(teacher, int(k), dg["noise"], rng) for k in frames]).reshape(len(frames), -1)
        executed = None
    else:
        ro = rollout(teacher, net)
        frames = student_frames(ro, k0, every, bool(dg["first_fall_only"]))
        states, executed = ro.states[frames], ro.ctrl[frames]
    t1 = time.process_time()
    labeller = Labeller(teacher, label_config(cfg["collect"]), item.seed)
    labels, ok = [], []
    try:
        for x, k in zip(states, frames):
            got = labeller.label(x, int(k), key=LABEL_KEY + r)
            labels.append(got.ctrl)
            ok.append(got.ok)
    finally:
        labeller.close()
    t2 = time.process_time()
    sim = teacher.main.sim
    nu, ns, M = int(sim.model.nu), int(sim.nstate), len(frames)
    label = np.array(labels, float).reshape(M, nu)
    arrays = {
        "ref_root_pos": ref.clip.root_pos, "ref_local_quat": ref.clip.local_quat, "ref_mask": ref.mask,
        "clean_state": np.zeros((0, ns)), "clean_ctrl": np.zeros((0, nu)), "clean_setting": np.zeros(0, np.int8),
        "clean_fall": np.zeros(0, bool),
        "branch_state": np.asarray(states, float).reshape(M, ns), "branch_label": label,
        "branch_exec": label.copy() if executed is None else np.asarray(executed, float), "branch_executed": np.zeros(M, bool),
        "branch_label_ok": np.array(ok, bool), "branch_frame": frames.astype(np.int32),
        "branch_id": np.arange(M, dtype=np.int32), "branch_step": np.zeros(M, np.int16),
    }
    sim_s = max((T - 1 - k0) / target.fps, 1e-9)
    meta = {
        "item": item.to_dict(), "num_frames": int(T), "start_frame": int(k0), "fps": float(target.fps), "nstate": ns, "nu": nu,
        "physics_timestep": sim.timestep, "state_spec": "mjSTATE_FULLPHYSICS",
        "collect": {k: v for k, v in cfg["collect"].items() if k != "items"}, "teacher_section": section,
        "falls": ro.falls if ro is not None else [], "windows": [],
        "dagger": {"round": r, "kind": "reference" if net is None else "student", "every": every,
                   "noise": dg["noise"] if net is None else None, "fingerprint": fingerprint(cfg),
                   "student_falls": None if ro is None else len(ro.falls),
                   "student_track_err_m": None if ro is None else ro.track_err_m},
        "cost": {"sim_s": sim_s, "clean_cpu_s": 0.0, "branch_cpu_s": t2 - t1, "rollout_cpu_s": t1 - t0, "labels": M,
                 "labels_ok": int(np.sum(ok)), "clean_rows": 0, "branch_rows": M},
    }
    return arrays, meta


# ---------------------------------------------------------------------------------------------- rounds


def evaluate(items: list[CorpusItem], section: dict[str, Any], net: Any) -> dict[str, Any]:
    """The student's rollouts on `items`: falls per simulated s, mean tracking error, CPU s."""
    t0 = time.process_time()
    per = []
    for it in items:
        ro = rollout(build_teacher(build_reference(it), section), net)
        per.append({"item": it.item_id, "sim_s": ro.sim_s, "falls": len(ro.falls), "track_err_m": ro.track_err_m, "cpu_s": ro.cpu_s})
    sim = sum(p["sim_s"] for p in per)
    errs = [(p["track_err_m"], p["sim_s"]) for p in per if np.isfinite(p["track_err_m"])]
    return {"items": per, "sim_s": sim, "falls": sum(p["falls"] for p in per),
            "falls_per_s": sum(p["falls"] for p in per) / sim if sim > 0 else float("nan"),
            "track_err_m": sum(e * w for e, w in errs) / sum(w for _, w in errs) if errs else float("nan"),
            "cpu_s": time.process_time() - t0}


@dataclass
class DaggerReport:
    rows: list[dict[str, Any]]  # one per finished round (the CSV's)
    done: dict[str, int]  # pieces made by this call: shards, fits, exports, evals
    csv: Path  # OUT/dagger.csv
    png: Path  # OUT/dagger.png
    model: Path  # the last round's policy.onnx


def dagger(cfg: dict[str, Any], out: Path, rounds: int | None = None,
           log: Callable[[str], None] = lambda s: None) -> DaggerReport:
    """Run (or resume) rounds 0..rounds of DAgger into `out` (default: `dagger.rounds`)."""
    from pacerplus.policy.export import export
    from pacerplus.policy.fit import fit
    from pacerplus.stages.simulate.policy.runtime import OnnxPolicy

    out = Path(out)
    dg = cfg["dagger"]
    n_rounds = int(dg["rounds"] if rounds is None else rounds)
    check_out_dir(out, cfg)
    fit_cfg = fit_section(cfg)
    section = teacher_section(cfg["collect"])
    corpus, seed = cfg["collect"]["corpus"], int(cfg["collect"]["seed"])
    train = corpus_items(corpus, seed, int(dg["items"]))
    held = corpus_items(corpus, int(dg["held_out_seed"]), int(dg["held_out"]))
    done = {"shards": 0, "fits": 0, "exports": 0, "evals": 0}
    rows: list[dict[str, Any]] = []
    net = None
    for r in range(n_rounds + 1):
        rd = round_dir(out, r)
        for stale in (rd / "shards").glob(".*.tmp"):
            stale.unlink(missing_ok=True)
        have = shard_ids(rd)
        todo = [it for it in train if it.item_id not in have]
        if todo and r > 0 and net is None:
            net = OnnxPolicy(round_dir(out, r - 1) / "policy.onnx")
        t_round, todo_s, done_s = time.time(), sum(it.window[1] for it in todo), 0.0
        for n, it in enumerate(todo, 1):
            arrays, meta = label_item(it, r, cfg, section, None if r == 0 else net)
            write_shard(shard_path(rd, it.item_id), arrays, meta)
            done["shards"] += 1
            c = meta["cost"]
            done_s += it.window[1]
            eta = (time.time() - t_round) / max(done_s, 1e-9) * (todo_s - done_s)
            log(f"[round {r}] {n}/{len(todo)} {it.item_id}: {c['sim_s']:.1f} s, {c['labels']} labels ({c['labels_ok']} ok), "
                + (f"student falls {meta['dagger']['student_falls']}, " if r else "")
                + f"{c['branch_cpu_s']:.1f} CPU s labelling ({c['branch_cpu_s'] / max(c['labels'], 1):.3f} per label); "
                f"round's labels ETA {eta / 60:.1f} min")
        model_dir = rd / "model"
        if not (model_dir / "model.pt").is_file():
            log(f"[round {r}] fit on rounds 0..{r}")
            fit(fit_cfg, [round_dir(out, i) for i in range(r + 1)], model_dir, out / "obs_cache")
            done["fits"] += 1
        onnx = rd / "policy.onnx"
        if not onnx.is_file():
            export(model_dir, onnx)
            done["exports"] += 1
        net = OnnxPolicy(onnx)
        ev_path = rd / "eval.json"
        if not ev_path.is_file():
            log(f"[round {r}] rolling the student out on {len(train)} training + {len(held)} held-out references")
            write_json(ev_path, {"round": r, "train": evaluate(train, section, net), "held_out": evaluate(held, section, net)})
            done["evals"] += 1
        rows.append(round_row(out, r))
        write_table(out, rows)
        log(row_line(rows[-1]))
    return DaggerReport(rows, done, out / "dagger.csv", out / "dagger.png", round_dir(out, n_rounds) / "policy.onnx")


def round_row(out: Path, r: int) -> dict[str, Any]:
    """Round r's CSV row, from its files."""
    rd = round_dir(out, r)
    metas = [read_meta(shard_path(rd, i)) for i in sorted(shard_ids(rd))]
    ev = read_json(rd / "eval.json")
    summ = read_json(rd / "model" / "summary.json")
    labels = sum(m["cost"]["labels"] for m in metas)
    label_cpu = sum(m["cost"]["branch_cpu_s"] for m in metas)
    rollout_cpu = sum(m["cost"].get("rollout_cpu_s", 0.0) for m in metas)
    fit_cpu = float(summ.get("cpu_s_this_call", 0.0))
    eval_cpu = float(ev["train"]["cpu_s"] + ev["held_out"]["cpu_s"])
    return {"round": r, "labelled_items": len(metas), "new_rows": labels, "new_rows_ok": sum(m["cost"]["labels_ok"] for m in metas),
            "rows": int(summ["rows"]["train"]), "train_falls_per_s": ev["train"]["falls_per_s"],
            "held_out_falls_per_s": ev["held_out"]["falls_per_s"], "train_track_err_m": ev["train"]["track_err_m"],
            "held_out_track_err_m": ev["held_out"]["track_err_m"], "train_sim_s": ev["train"]["sim_s"],
            "held_out_sim_s": ev["held_out"]["sim_s"], "label_cpu_s": label_cpu, "cpu_s_per_label": label_cpu / max(labels, 1),
            "rollout_cpu_s": rollout_cpu, "fit_cpu_s": fit_cpu, "eval_cpu_s": eval_cpu,
            "cpu_s": label_cpu + rollout_cpu + fit_cpu + eval_cpu}


def row_line(row: dict[str, Any]) -> str:
    return (f"round {row['round']}: {row['new_rows']} new rows ({row['new_rows_ok']} labels ok), {row['rows']} training rows; "
            f"student falls per simulated s {row['train_falls_per_s']:.3f} on training refs, {row['held_out_falls_per_s']:.3f} "
            f"held out; tracking error {row['train_track_err_m']:.3f} / {row['held_out_track_err_m']:.3f} m; "
            f"{row['cpu_s']:.0f} CPU s ({row['cpu_s_per_label']:.3f} per label)")


def write_table(out: Path, rows: list[dict[str, Any]]) -> None:
    """OUT/dagger.csv and OUT/dagger.png (falls per simulated s and tracking error per round)."""
    out = Path(out)
    write_csv(out / "dagger.csv", CSV_FIELDS, rows)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.5), dpi=100)
    rr = [row["round"] for row in rows]
    for ax, key, label in ((a, "falls_per_s", "falls per simulated s"), (b, "track_err_m", "mean tracking error (m)")):
        ax.plot(rr, [row[f"train_{key}"] for row in rows], "o-", label="training refs")
        ax.plot(rr, [row[f"held_out_{key}"] for row in rows], "s--", label="held-out refs")
        ax.set_xlabel("round")
        ax.set_ylabel(label)
        ax.set_xticks(rr)
        ax.legend()
    fig.suptitle("DAgger: the student alone (controller: policy)")
    fig.tight_layout()
    with atomic_path(out / "dagger.png") as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)

"""`pacerplus train collect|fit|export`: the tracking policy's teacher dataset, behaviour cloning, ONNX export.

    pacerplus train collect --config FILE --out DIR [--items N] [--workers W]
    pacerplus train fit --config FILE --data DIR --out MODEL_DIR [--cache DIR]
    pacerplus train export --model MODEL_DIR --out FILE.onnx
    pacerplus train dagger --config FILE --out DIR [--rounds N]
    pacerplus train lifter [--config FILE] --out DIR

Sub-commands of issue 24; docs/stages/policy.md describes each. `lifter` (issue 28): the 2D -> 3D
pose lifter, docs/lifter.md.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from pacerplus.core.errors import UsageError

NAME = "train"
HELP = "train the tracking policy (collect the teacher dataset, fit, export to ONNX, DAgger rounds) or the 2D -> 3D pose lifter"


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="train_command", metavar="STEP", required=True)
    c = sub.add_parser("collect", help="run the beam-search teacher on the reference corpus; write resumable shards",
                       description="Run the beam-search teacher on the reference corpus and write one shard per item "
                                   "(skipping items already written: a rerun resumes, a larger --items grows the set).")
    c.add_argument("--config", type=Path, default=None, help="training config merged over the shipped train/default (`pacerplus config show train/default`)")
    c.add_argument("--out", type=Path, required=True, help="dataset folder (DIR/shards/<item>.npz, DIR/collect.json)")
    c.add_argument("--items", type=int, default=None, help="corpus items to cover (default: the config's collect.items)")
    c.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    c.set_defaults(_train=run_collect)
    f = sub.add_parser("fit", help="behaviour cloning: fit the MLP on the teacher shards (resumes from its checkpoint)",
                       description="Fit the policy MLP on the teacher shards (observation rows cached per shard; whole items "
                                   "held out; a checkpoint per epoch, so a rerun of a killed fit resumes).")
    f.add_argument("--config", type=Path, default=None, help="training config merged over the shipped train/default (`pacerplus config show train/default`)")
    f.add_argument("--data", type=Path, required=True, help="dataset folder written by `train collect`")
    f.add_argument("--out", type=Path, required=True, help="model folder (checkpoint, model.pt, curves, summary)")
    f.add_argument("--cache", type=Path, default=None, help="observation cache folder (default: obs_cache beside --out)")
    f.set_defaults(_train=run_fit)
    e = sub.add_parser("export", help="export a fitted model to ONNX (normaliser folded in) and check it against torch",
                       description="Export MODEL_DIR/model.pt to one ONNX file for onnxruntime (the observation normaliser "
                                   "folded into the graph, the layout signature in its metadata).")
    e.add_argument("--model", type=Path, required=True, help="model folder written by `train fit`")
    e.add_argument("--out", type=Path, required=True, help="the .onnx file to write")
    e.set_defaults(_train=run_export)
    d = sub.add_parser("dagger", help="DAgger rounds: label reference states, then the states the student visits; refit, export",
                       description="Round 0 labels noisy reference states with the short teacher search and fits a student; "
                                   "rounds 1..N roll the student out on the training references, label the states it visits, "
                                   "refit on every round's shards and export ONNX. Each piece is a file under --out: a rerun "
                                   "resumes at the first missing one. Per round: DIR/dagger.csv and DIR/dagger.png.")
    d.add_argument("--config", type=Path, default=None, help="training config merged over the shipped train/default (`pacerplus config show train/default`)")
    d.add_argument("--out", type=Path, required=True, help="run folder (DIR/round_RR/{shards,model,policy.onnx,eval.json})")
    d.add_argument("--rounds", type=int, default=None, help="DAgger rounds after round 0 (default: the config's dagger.rounds)")
    d.set_defaults(_train=run_dagger)
    lf = sub.add_parser("lifter", help="train the 2D -> 3D pose lifter on the motion library through random cameras; export ONNX",
                        description="Train the temporal lifter (a window of normalised 2D keypoints with confidences -> the "
                                    "centre frame's root-relative joints and rotations) on projections of the motion library "
                                    "through random cameras with keypoint noise and occlusion; evaluate on held-out motions; "
                                    "export DIR/lifter.onnx. Checkpoints under DIR: a rerun resumes. docs/lifter.md.")
    lf.add_argument("--config", type=Path, default=None, help="lifter config merged over the shipped train/lifter (`pacerplus config show train/lifter`)")
    lf.add_argument("--out", type=Path, required=True, help="run folder (checkpoint.pt, model.pt, curves, eval.json, lifter.onnx, summary.json)")
    lf.set_defaults(_train=run_lifter)


def run(args: argparse.Namespace) -> int:
    return int(args._train(args) or 0)


def run_collect(args: argparse.Namespace) -> int:
    from pacerplus.policy.collect import collect, dataset_totals, load_train_config

    if args.items is not None and args.items < 0:
        raise UsageError(f"--items must be >= 0, got {args.items}")
    if args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    cfg = load_train_config(args.config)["collect"]
    with _Progress() as progress:
        summary = collect(cfg, args.out, items=args.items, workers=args.workers, on_start=progress.start, on_done=progress.done)
    tot = summary.totals()
    print(f"collect: {len(summary.costs)} item(s) written, {summary.skipped} already there, under {args.out}"
          + (f"; {len(summary.failed)} failed (retried by the next run): {summary.failed[0]}" if summary.failed else ""))
    if summary.costs:
        print(_cost_line(tot))
    all_tot = dataset_totals(args.out)
    print(f"dataset: {all_tot['shards']} shards, {all_tot['sim_s']:.0f} simulated s, {all_tot['clean_rows']} clean-path rows, "
          f"{all_tot['branch_rows']} branch rows")
    return 1 if summary.failed else 0


def run_fit(args: argparse.Namespace) -> int:
    from pacerplus.policy.collect import load_train_config
    from pacerplus.policy.fit import fit

    cfg = load_train_config(args.config)["fit"]

    def on_data(d) -> None:
        print(f"fit: {len(d.train_items)} training item(s) ({len(d.train.action)} rows: {int((~d.train.branch).sum())} clean, "
              f"{int(d.train.branch.sum())} branch), {len(d.val_items)} held out ({len(d.val.action)} rows), "
              f"{d.sim_s:.0f} simulated s; dropped {d.counts['dropped_label_failed']} failed labels, "
              f"{d.counts['dropped_fall_recovery']} fall-recovery rows; {d.cached} shard(s) from the cache", file=sys.stderr, flush=True)

    def on_epoch(r: dict) -> None:
        print(f"epoch {r['epoch']}/{cfg['epochs']}: train {r['train_loss']:.4f}, held out {r['val_loss']:.4f} "
              f"(RMSE {r['val_rmse_rad']:.4f} rad), lr {r['lr']:.2e}, {r['wall_s']:.1f} s", file=sys.stderr, flush=True)

    res = fit(cfg, args.data, args.out, args.cache, on_epoch=on_epoch, on_data=on_data)
    fin = res.summary["final"]
    print(f"fit: {res.summary['epochs']} epochs ({res.epochs_run} this run) on {res.summary['rows']['train']} rows; "
          f"final train {fin['train_loss']:.4f}, held out {fin['val_loss']:.4f} (RMSE {fin['val_rmse_rad']:.4f} rad); "
          f"model, curves and summary under {args.out}")
    return 0


def run_export(args: argparse.Namespace) -> int:
    from pacerplus.policy.export import export

    rep = export(args.model, args.out)
    print(f"export: {rep['path']} ({rep['bytes'] / 1e6:.2f} MB, {rep['parameters']} parameters, normaliser folded in); "
          f"onnxruntime vs torch max |diff| {rep['max_abs_diff']:.2e}")
    return 0


def run_dagger(args: argparse.Namespace) -> int:
    from pacerplus.policy.collect import load_train_config
    from pacerplus.policy.dagger import dagger

    if args.rounds is not None and args.rounds < 0:
        raise UsageError(f"--rounds must be >= 0, got {args.rounds}")
    cfg = load_train_config(args.config)
    t0 = time.time()

    def log(msg: str) -> None:
        print(f"[{_hms(time.time() - t0)}] {msg}", file=sys.stderr, flush=True)

    rep = dagger(cfg, args.out, rounds=args.rounds, log=log)
    made = rep.done
    if not any(made.values()):
        print(f"dagger: nothing to do, {len(rep.rows)} round(s) already complete under {args.out}")
    else:
        print(f"dagger: {made['shards']} shard(s), {made['fits']} fit(s), {made['exports']} export(s), {made['evals']} "
              f"evaluation(s) made under {args.out}")
    from pacerplus.policy.dagger import row_line

    for row in rep.rows:
        print(row_line(row))
    print(f"curves: {rep.csv}, {rep.png}; last model: {rep.model}")
    return 0


def run_lifter(args: argparse.Namespace) -> int:
    from pacerplus.lifter.config import load_lifter_config
    from pacerplus.lifter.train import train

    cfg = load_lifter_config(args.config)
    t0 = time.time()
    first: list[tuple[float, int]] = []

    def log(msg: str) -> None:
        print(f"[{_hms(time.time() - t0)}] {msg}", file=sys.stderr, flush=True)

    def on_step(step: int, total: int) -> None:
        if not first:
            first.append((time.time(), step))
            return
        t1, s1 = first[0]
        if step % max(cfg.train.eval_every // 4, 1) == 0 and step > s1:
            eta = (time.time() - t1) / (step - s1) * (total - step)
            log(f"step {step}/{total} ({100.0 * step / total:.0f} %), ETA {_hms(eta)}")

    res = train(cfg, args.out, log=log, on_step=on_step)
    s = res.summary
    fin = s["final"]
    print(f"lifter: {s['steps']} steps ({res.steps_run} this run), {s['train_cpu_s']:.0f} CPU s; held out MPJPE "
          f"{fin['mpjpe_mm']:.1f} mm (occluded {fin['mpjpe_occluded_mm']:.1f}; mean pose {fin['mean_pose_mm']:.1f}), "
          f"rotations {fin['rot_deg']:.1f} deg; {s['onnx']['path']} ({s['onnx']['bytes'] / 1e6:.2f} MB, onnxruntime vs torch "
          f"{s['onnx']['max_abs_diff']:.1e})")
    return 0


def _cost_line(tot: dict) -> str:
    sim = max(tot["sim_s"], 1e-9)
    per_label = tot["branch_cpu_s"] / max(tot["labels"], 1)
    return (f"cost: clean path {tot['clean_cpu_s'] / sim:.2f} CPU s per simulated s; branches {tot['branch_cpu_s'] / sim:.2f} "
            f"CPU s per simulated s ({per_label:.3f} CPU s per labelled state, {tot['labels']} labels); "
            f"{tot['sim_s']:.0f} simulated s, {tot['falls']} teacher falls")


class _Progress:
    """A rich progress bar (ETA by simulated seconds) on a terminal; one line per item otherwise."""

    def __enter__(self) -> "_Progress":
        self.tty = sys.stderr.isatty()
        self.bar = None
        self.task = None
        self.total_s = self.done_s = 0.0
        self.n = self.count = 0
        self.t0 = time.time()
        self.tot = {"sim_s": 0.0, "clean_cpu_s": 0.0, "branch_cpu_s": 0.0, "labels": 0, "falls": 0}
        return self

    def start(self, todo: list) -> None:
        self.total_s = sum(it.window[1] for it in todo)
        self.count = len(todo)
        self.t0 = time.time()
        if self.tty and todo:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

            self.bar = Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.percentage:>3.0f}% of simulated s"),
                                TimeElapsedColumn(), TimeRemainingColumn(), TextColumn("{task.fields[info]}"), transient=False)
            self.bar.__enter__()
            self.task = self.bar.add_task(f"collect {len(todo)} items", total=self.total_s, info="")
        else:
            print(f"collect: {len(todo)} item(s) to do, {self.total_s:.0f} s of reference", file=sys.stderr, flush=True)

    def done(self, item, cost) -> None:
        self.n += 1
        self.done_s += item.window[1]
        if isinstance(cost, str):  # the item raised: no shard, retried by the next run
            msg = f"[{self.n}/{self.count}] failed: {cost}"
            if self.bar is not None:
                self.bar.console.print(msg)
                self.bar.update(self.task, advance=item.window[1])
            else:
                print(msg, file=sys.stderr, flush=True)
            return
        for k in self.tot:
            self.tot[k] += getattr(cost, k)
        sim = max(self.tot["sim_s"], 1e-9)
        info = f"clean {self.tot['clean_cpu_s'] / sim:.1f} + branches {self.tot['branch_cpu_s'] / sim:.1f} CPU s/s"
        if self.bar is not None:
            self.bar.update(self.task, advance=item.window[1], info=info)
            return
        elapsed = time.time() - self.t0
        eta = elapsed / max(self.done_s, 1e-9) * (self.total_s - self.done_s)
        print(f"[{self.n}/{self.count}] {item.item_id}: {cost.sim_s:.1f} s, clean {cost.clean_cpu_s / max(cost.sim_s, 1e-9):.1f} "
              f"+ branches {cost.branch_cpu_s / max(cost.sim_s, 1e-9):.1f} CPU s/s, {cost.clean_rows} + {cost.branch_rows} rows, "
              f"{cost.falls} falls | {info} | elapsed {_hms(elapsed)}, ETA {_hms(eta)}", file=sys.stderr, flush=True)

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)


def _hms(s: float) -> str:
    s = int(max(s, 0))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"

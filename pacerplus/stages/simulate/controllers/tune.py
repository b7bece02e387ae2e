"""Tune the balance-feedback gains by the cross-entropy method on closed-loop survival.

Each candidate gain vector drives the humanoid (BalancePD alone, no search) along procedural
walks; the score is the time it stays up (pelvis above `fall_height` + 0.1 m) minus a small
trajectory-error term. The whole population is simulated as one batched `mujoco.rollout`.

    python -m pacerplus.stages.simulate.controllers.tune --generations 8 --population 48
"""

from __future__ import annotations

import argparse

import numpy as np

from pacerplus.motion.clip import MotionClip
from pacerplus.motion.procedural import PedestrianSpec, Style, generate
from pacerplus.stages.simulate.controllers.balance import BalanceGains, BalancePD
from pacerplus.stages.simulate.model import build_sim_model
from pacerplus.stages.simulate.runner import reference_state
from pacerplus.stages.simulate.search import BeamSearch, SearchConfig
from pacerplus.stages.simulate.target import build_target


def training_clips(duration: float) -> list[MotionClip]:
    s = Style()
    return [
        generate(PedestrianSpec(path=[(0, 0), (40, 0)], speed=1.3, duration=duration, style=s)),
        generate(PedestrianSpec(path=[(0, 0), (3, 0), (3, 20)], speed=1.3, duration=duration, style=s)),
        generate(PedestrianSpec(path=[(0, 0), (80, 0)], speed=2.2, duration=duration, style=s)),
    ]


def survival(gains: np.ndarray, clip: MotionClip, fall_height: float = 0.5) -> np.ndarray:
    """[P] score of each gain vector [P, 24] on one clip (seconds upright minus 0.5 x mean xy error)."""
    P = gains.shape[0]
    target = build_target(clip, np.ones((clip.num_frames, 24), bool))
    sim = build_sim_model(None, 1 / 120)
    search = BeamSearch(sim, target, BalancePD(), SearchConfig(), None, np.random.default_rng(0))
    ctrl = BalancePD.population(gains)
    x = np.repeat(reference_state(sim, target, 0, None)[None], P, axis=0)
    alive = np.ones(P, bool)
    up_frames = np.zeros(P)
    err = np.zeros(P)
    try:
        for k in range(target.num_frames - 1):
            u = ctrl.act(search.observe(x), search.goal(k))
            x, _ = search.step(x, u)
            h = x[:, 3] - 0.0
            alive &= h > fall_height + 0.1
            up_frames += alive
            err += alive * np.linalg.norm(x[:, 1:3] - target.root_pos[k + 1, :2], axis=1)
    finally:
        search.close()
    return up_frames / target.fps - 0.5 * err / np.maximum(up_frames, 1)


def cem(generations: int, population: int, elite: int, duration: float, seed: int, sigma0: float = 0.8) -> np.ndarray:
    rng = np.random.default_rng(seed)
    clips = training_clips(duration)
    mean = np.zeros(24)
    std = np.full(24, sigma0)
    best, best_score = mean.copy(), -np.inf
    for gen in range(generations):
        pop = mean[None] + std[None] * rng.standard_normal((population, 24))
        pop[0] = mean
        score = np.mean([survival(pop, c) for c in clips], axis=0)
        order = np.argsort(-score, kind="stable")
        if score[order[0]] > best_score:
            best, best_score = pop[order[0]].copy(), float(score[order[0]])
        el = pop[order[:elite]]
        mean = el.mean(axis=0)
        std = 0.7 * std + 0.3 * el.std(axis=0) + 0.02
        print(f"gen {gen}: best {score[order[0]]:.2f} mean-elite {score[order[:elite]].mean():.2f} (overall best {best_score:.2f})", flush=True)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--generations", type=int, default=8)
    ap.add_argument("--population", type=int, default=48)
    ap.add_argument("--elite", type=int, default=8)
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    best = cem(args.generations, args.population, args.elite, args.duration, args.seed)
    g = BalanceGains.from_vector(best)
    print("TUNED_SAGITTAL =", tuple(tuple(round(float(v), 3) for v in row) for row in g.sagittal))
    print("TUNED_LATERAL =", tuple(tuple(round(float(v), 3) for v in row) for row in g.lateral))


if __name__ == "__main__":
    main()

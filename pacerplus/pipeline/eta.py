"""The run's time to go, from a table of measured CPU cost per stage and the pedestrians' durations.

A job's cost is ``per_job + per_second * seconds`` CPU s, where `seconds` is the pedestrian's
duration (segment.json ``pedestrian_info`` last_t - first_t) for a per-pedestrian job, the sum of
its segment's pedestrians' durations for evaluate and report, and the segment's duration for ingest
and terrain. simulate's cost is scaled by its settings: the search budget (beam x samples x
(segment_steps + lookahead_steps)) against the one measured, the number of variants, and the
policy and guarded controllers' own (far lower) rates.

Where the numbers come from: the Snakemake benchmark files (RUN/benchmarks/**/*.tsv, the
``cpu_time`` column) of `make demo` (the demo preset, seed 0: one 7.9 s segment, pedestrians of
7.9 s, default config: controller speed, search beam 8 / samples 16 / segment_steps 3 /
lookahead_steps 15, variants masked + full) on the 2-core development machine, December 2026:

    ingest 2.5 CPU s, ingest_pedestrian 1.0, terrain 9.1, keypoints 7.0 / 7.4, pose3d 9.6 / 9.7,
    masks 4.5 / 4.6; simulate (one job = both variants, fallback searches included) ped_legs 477.5
    CPU s (60 per simulated second), ped_wave 1055.2 (134), ped_curb 780.8 (99): the table's 90 is
    within 1.5x of all three (the search backtracks far more on some references than on others);
    evaluate 3.0 and report 7.0 CPU s on the tiny preset (one 1.9 s pedestrian): their per-job
    parts; on the demo (3 x 7.9 s) evaluate 6.8 and report 75.0 CPU s (0.2 and 2.9 per second);
    the policy controller: 0.03-0.07 CPU s per simulated s (models/policy/ model card).

Wall time: each stage's jobs share ``cores`` (a stage's left-over CPU s over min(cores, its jobs),
never less than its longest job), stages one after the other, times `speed`: the measured wall /
predicted CPU s of the jobs finished so far (a loaded machine runs slower than the table).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class StageCost:
    per_job: float  # CPU s of one job whatever its length (interpreter start, imports, models)
    per_second: float  # CPU s per second of motion (see the module docstring for which seconds)


# Measured on the demo (module docstring); the per-job part from the shortest jobs.
STAGE_COST: dict[str, StageCost] = {
    "ingest": StageCost(2.0, 0.07),  # per segment-second
    "ingest_pedestrian": StageCost(1.0, 0.0),
    "terrain": StageCost(2.0, 0.9),  # per segment-second (the LiDAR sweeps)
    "keypoints": StageCost(2.0, 0.65),
    "pose3d": StageCost(3.0, 0.85),
    "masks": StageCost(2.0, 0.32),
    "simulate": StageCost(3.0, 90.0),  # the search, both variants; scaled by simulate_scale()
    "evaluate": StageCost(3.0, 0.5),  # per second of all the segment's pedestrians
    "report": StageCost(7.0, 3.0),  # per second of all the segment's pedestrians (videos)
}
SEGMENT_SECONDS = ("ingest", "terrain")  # jobs whose seconds are the segment's duration
ALL_PEDESTRIANS = ("evaluate", "report")  # segment jobs whose seconds are all its pedestrians'

MEASURED_SEARCH = 8 * 16 * (3 + 15)  # beam x samples x (segment_steps + lookahead_steps) of the table
MEASURED_VARIANTS = 2
POLICY_PER_SECOND = 0.14  # CPU s per simulated second under controller: policy (the network alone, 2 variants)
# ... under controller: guarded (2 variants): the demo's simulate jobs took 14.2-14.8 CPU s per 7.9 s
# pedestrian with the shipped policy (December 2026); clean references cost more (1.5-2.7 per variant)
GUARDED_PER_SECOND = 1.5


def simulate_scale(simulate: Mapping[str, Any]) -> float:
    """simulate's cost per second relative to the table's, from its config section."""
    variants = len(simulate["variants"]) / MEASURED_VARIANTS
    if simulate["controller"] in ("policy", "guarded"):
        rate = POLICY_PER_SECOND if simulate["controller"] == "policy" else GUARDED_PER_SECOND
        return variants * rate / STAGE_COST["simulate"].per_second
    s = simulate["search"]
    return variants * s["beam"] * s["samples"] * (s["segment_steps"] + s["lookahead_steps"]) / MEASURED_SEARCH


def job_cost(rule: str, seconds: float, config: Mapping[str, Any] | None = None) -> float:
    """Predicted CPU s of one job of `rule` over `seconds` of motion."""
    cost = STAGE_COST.get(rule, StageCost(2.0, 0.0))
    rate = cost.per_second
    if rule == "simulate" and config is not None:
        rate *= simulate_scale(config["simulate"])
    return cost.per_job + rate * max(seconds, 0.0)


def pedestrian_seconds(info: Mapping[str, Any]) -> float:
    """A pedestrian's duration from segment.json's pedestrian_info entry (first_t, last_t in s)."""
    return max(float(info["last_t"]) - float(info["first_t"]), 0.0)


def eta_seconds(jobs: Iterable[tuple[str, float]], cores: int, speed: float = 1.0) -> float:
    """Wall seconds to finish `jobs` ((rule, CPU s still to spend) each) on `cores`: per rule, its
    CPU s over min(cores, its jobs) but at least its longest job; rules one after the other."""
    left: dict[str, list[float]] = defaultdict(list)
    for rule, cpu in jobs:
        left[rule].append(max(cpu, 0.0))
    wall = 0.0
    for costs in left.values():
        wall += max(sum(costs) / min(max(cores, 1), len(costs)), max(costs))
    return wall * speed


def observed_speed(finished: Iterable[tuple[float, float]]) -> float:
    """Measured wall / predicted CPU s over finished jobs ((wall, predicted) each), within 0.5-4;
    1 before any job finished."""
    pairs = list(finished)
    predicted = sum(p for _, p in pairs)
    if not pairs or predicted <= 0:
        return 1.0
    return min(max(sum(w for w, _ in pairs) / predicted, 0.5), 4.0)


def format_seconds(s: float) -> str:
    s = int(round(s))
    return f"{s // 60}m{s % 60:02d}s" if s >= 60 else f"{s}s"

"""The run's ETA (pacerplus.pipeline.eta): measured CPU s per stage and pedestrian-second, scaled by
the pedestrians' durations and the simulate settings; right within 2x on the demo."""

from __future__ import annotations

import json

import pytest

from pacerplus.core.config import load_config
from pacerplus.pipeline.eta import (eta_seconds, format_seconds, job_cost, observed_speed, pedestrian_seconds,
                                    simulate_scale)
from pacerplus.pipeline.snakemake_driver import EventFollower, planned_work, remaining_work

DEMO_SECONDS = 7.9  # each demo pedestrian (segment.json pedestrian_info: last_t - first_t)
# `make demo`'s simulate jobs (RUN/benchmarks/<segment>/simulate/<pedestrian>.tsv, cpu_time), the
# default config, December 2026: the figures the table was measured from.
DEMO_SIMULATE_CPU_S = {"ped_legs": 477.54, "ped_wave": 1055.24}


def test_a_demo_simulate_job_is_predicted_within_2x():
    config = load_config(None)
    predicted = job_cost("simulate", DEMO_SECONDS, config)
    for ped, measured in DEMO_SIMULATE_CPU_S.items():
        assert 0.5 <= predicted / measured <= 2.0, (ped, predicted, measured)


def test_the_eta_at_the_start_of_the_demos_simulate_stage_is_within_2x():
    """The old ETA said 1m08s when these two jobs started side by side on 2 cores; the longer ran
    1055 CPU s (37 minutes of wall time on the loaded machine: `speed` covers that part)."""
    config = load_config(None)
    eta = eta_seconds([("simulate", job_cost("simulate", DEMO_SECONDS, config)) for _ in DEMO_SIMULATE_CPU_S], cores=2)
    measured = max(DEMO_SIMULATE_CPU_S.values())  # the two jobs in parallel: the longer one
    assert 0.5 <= eta / measured <= 2.0, format_seconds(eta)
    assert eta / 68.0 > 5  # not the old 1m08s


def test_simulate_cost_follows_the_search_budget_variants_and_controller():
    sim = load_config(None)["simulate"]
    assert simulate_scale(sim) == pytest.approx(1.0)  # the table's own setting
    twice = dict(sim, search=dict(sim["search"], beam=2 * sim["search"]["beam"]))
    assert simulate_scale(twice) == pytest.approx(2.0)
    assert simulate_scale(dict(sim, variants=["masked"])) == pytest.approx(0.5)
    assert simulate_scale(dict(sim, controller="policy")) < 0.01
    # guarded: the demo's 14.2-14.8 CPU s per 7.9 s pedestrian (3 s per job + 1.5 per s), not the full search's 90 per s
    assert simulate_scale(dict(sim, controller="guarded")) == pytest.approx(1.5 / 90.0)


def test_eta_shares_the_cores_but_never_beats_the_longest_job():
    assert eta_seconds([("simulate", 100.0), ("simulate", 100.0)], cores=2) == pytest.approx(100.0)
    assert eta_seconds([("simulate", 100.0), ("simulate", 100.0)], cores=1) == pytest.approx(200.0)
    assert eta_seconds([("simulate", 300.0), ("simulate", 10.0)], cores=2) == pytest.approx(300.0)
    assert eta_seconds([("masks", 10.0), ("simulate", 100.0)], cores=4, speed=2.0) == pytest.approx(220.0)
    assert eta_seconds([], cores=2) == 0.0


def test_observed_speed_is_measured_over_predicted_within_bounds():
    assert observed_speed([]) == 1.0
    assert observed_speed([(30.0, 10.0), (10.0, 10.0)]) == pytest.approx(2.0)
    assert observed_speed([(1000.0, 1.0)]) == 4.0 and observed_speed([(0.1, 10.0)]) == 0.5


def test_the_plan_scales_with_each_pedestrians_duration(tmp_path):
    seg = tmp_path / "s" / "ingest"
    seg.mkdir(parents=True)
    info = {"pedestrians": ["a", "b"], "duration_s": 10.0,
            "pedestrian_info": {"a": {"first_t": 100.0, "last_t": 102.0}, "b": {"first_t": 100.0, "last_t": 110.0}}}
    (seg / "segment.json").write_text(json.dumps(info))
    assert pedestrian_seconds(info["pedestrian_info"]["b"]) == 10.0
    assert planned_work(tmp_path, ["t"], "simulate") is None  # segment t's pedestrians not known yet
    config = load_config(None)
    plan = {(j.rule, j.pedestrian): j.cpu_s for j in planned_work(tmp_path, ["s"], "report", config=config)}
    assert plan[("simulate", "b")] == pytest.approx(job_cost("simulate", 10.0, config))
    assert plan[("simulate", "a")] == pytest.approx(job_cost("simulate", 2.0, config))
    assert plan[("report", None)] == pytest.approx(job_cost("report", 12.0))
    assert plan[("terrain", None)] == pytest.approx(job_cost("terrain", 10.0))


def test_remaining_work_leaves_out_finished_jobs_and_counts_time_spent(tmp_path):
    seg = tmp_path / "s" / "ingest"
    seg.mkdir(parents=True)
    (seg / "segment.json").write_text(json.dumps({"pedestrians": ["a"], "duration_s": 4.0,
                                                  "pedestrian_info": {"a": {"first_t": 0.0, "last_t": 4.0}}}))
    plan = planned_work(tmp_path, ["s"], "simulate")
    f = EventFollower(tmp_path)
    for jobid, rule in enumerate(("ingest", "terrain", "ingest_pedestrian", "keypoints", "pose3d", "masks")):
        wildcards = {"segment": "s"} if rule in ("ingest", "terrain") else {"segment": "s", "pedestrian": "a"}
        f.feed({"event": "job_info", "jobid": jobid, "rule_name": rule, "wildcards": wildcards, "time": 0.0})
        f.feed({"event": "job_finished", "job_id": jobid, "time": 1.0})
    f.feed({"event": "job_info", "jobid": 9, "rule_name": "simulate", "wildcards": {"segment": "s", "pedestrian": "a"},
            "time": 100.0})
    ((rule, cpu),) = remaining_work(plan, f, now=110.0)
    assert rule == "simulate" and cpu == pytest.approx(job_cost("simulate", 4.0) - 10.0)

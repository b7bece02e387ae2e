"""Limits refused up front: schema maxima with their reason, no YAML aliases, threads capped to the
machine, and the search's memory checked against the machine before a job starts."""

from __future__ import annotations

import logging
from dataclasses import replace
import resource
from pathlib import Path

import pytest

from pacerplus.core.config import load_config, load_yaml_file
from pacerplus.core.errors import ConfigError, EnvironmentProblem
from pacerplus.core.resources import job_threads, machine_cores
from pacerplus.pipeline.snakemake_driver import RunOptions, check_inputs
from pacerplus.io.waymo.testing import write_test_log
from pacerplus.core.settings import from_section
from pacerplus.stages.simulate import budget
from pacerplus.stages.simulate.settings import SimulateSettings


def _config(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "user.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("key, value, limit", [("beam", 1_000_000_000, 64), ("samples", 1_000_000_000, 512),
                                               ("lookahead_steps", 10_000, 90)])
def test_search_sizes_over_the_maximum_are_refused_with_the_reason(tmp_path, key, value, limit) -> None:
    path = _config(tmp_path, f"simulate:\n  search: {{{key}: {value}}}\n")
    with pytest.raises(ConfigError) as err:
        load_config(path)
    msg = str(err.value)
    assert f"simulate.search.{key}" in msg and f"maximum of {limit}" in msg and "(" in msg.split(str(limit), 1)[1], msg
    assert str(path) in msg and "\n" not in msg


@pytest.mark.parametrize("section", ["run", "simulate", "keypoints", "pose3d"])
def test_thread_counts_have_a_maximum(tmp_path, section) -> None:
    with pytest.raises(ConfigError, match=rf"{section}\.threads': 100000 is greater than the maximum of 256"):
        load_config(_config(tmp_path, f"{section}: {{threads: 100000}}\n"))


def test_threads_above_the_machines_cores_are_lowered_to_them(tmp_path, caplog) -> None:
    config = load_config(_config(tmp_path, "run: {threads: 256}\nsimulate: {threads: 0}\nkeypoints: {threads: 1}\n"))
    with caplog.at_level(logging.WARNING):
        assert job_threads(config, "simulate") == machine_cores()  # 0 = run.threads, capped
    assert "run.threads = 256" in caplog.text
    assert job_threads(config, "keypoints") == 1


def test_yaml_aliases_are_refused_before_they_expand(tmp_path) -> None:
    # The 'billion laughs': 9^7 strings from 300 bytes once expanded (3.2 GB of memory before the fix).
    lines = ['a: &a ["x","x","x","x","x","x","x","x","x"]']
    for prev, name in zip("abcdef", "bcdefg"):
        lines.append(f"{name}: &{name} [" + ",".join([f"*{prev}"] * 9) + "]")
    path = _config(tmp_path, "\n".join(lines) + "\n")
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    with pytest.raises(ConfigError, match=r"user.yaml: line 2: YAML aliases \(\*a\) are not allowed"):
        load_config(path)
    assert resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before < 50_000  # kB: nothing was expanded


def test_an_oversized_config_file_is_refused(tmp_path) -> None:
    path = _config(tmp_path, "run:\n  pedestrians: [" + ",".join(["p"] * 600_000) + "]\n")
    with pytest.raises(ConfigError, match="more than a config file's limit"):
        load_yaml_file(path)


def test_the_search_memory_estimate_grows_with_the_budget_and_is_checked(monkeypatch) -> None:
    config = load_config()
    s = from_section(SimulateSettings, config["simulate"], "simulate")
    small = budget.search_bytes(s)
    assert 20e6 < small < 300e6  # ~84 MiB for the default 8 x 16 search over 60 s
    big = replace(s, search=replace(s.search, beam=64, samples=512))
    assert budget.search_bytes(big) > 30 * small
    budget.check(config)  # the default fits any machine this runs on
    monkeypatch.setattr(budget, "available_memory", lambda: int(small))  # a machine with ~84 MiB free
    with pytest.raises(EnvironmentProblem, match=r"simulate.search: beam 8 x samples 16 needs ~0.1 GiB per job, more than half"):
        budget.check(config)


def test_the_run_checks_the_search_memory_before_any_job(tmp_path, monkeypatch) -> None:
    write_test_log(tmp_path / "log", n_frames=3, n_pedestrians=1)
    monkeypatch.setattr(budget, "available_memory", lambda: 10 << 20)
    opts = RunOptions(log=tmp_path / "log", out=tmp_path / "run")
    with pytest.raises(EnvironmentProblem, match="lower simulate.search.samples"):
        check_inputs(opts)
    assert not (tmp_path / "run").exists()
    check_inputs(RunOptions(log=tmp_path / "log", out=tmp_path / "run", until="masks"))  # no simulate: no check

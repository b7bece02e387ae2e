"""`pacerplus run --profile slurm` for real: a one-node SLURM cluster on this machine
(scripts/slurm_local.sh), the tiny synthetic log end to end with snakemake-executor-plugin-slurm,
every stage an sbatch job, artefacts byte-identical to the local profile's run.

Slow (installs Debian slurm-wlm + munge on first use, starts munged/slurmctld/slurmd, ~5 min):
`pytest -m slow tests/test_io_slurm.py`. Needs root, apt-get (or the packages already installed)
and the `cluster` extra (`pip install -e '.[cluster]'`).
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from pacerplus.core.config import load_config
from pacerplus.core.paths import PROFILES_DIR
from pacerplus.pipeline.snakemake_driver import EventFollower
from pacerplus.synth.generate import generate_preset
from run_artefacts import run_artefacts

REPO = Path(__file__).resolve().parents[1]
SLURM_LOCAL = REPO / "scripts" / "slurm_local.sh"
CHAIN = ("ingest", "ingest_pedestrian", "terrain", "keypoints", "pose3d", "masks", "simulate", "evaluate", "report")
# A cheap search and short report videos: the chain is the point here, not the result's quality.
CHEAP = {"simulate": {"search": {"beam": 1, "samples": 2, "lookahead_steps": 2, "max_retries": 0}, "fallback": []},
         "report": {"max_video_seconds": 0.5, "panel_width": 96, "panel_height": 128}}


def test_a_failed_slurm_job_names_the_rules_log_not_the_plugins():
    """The SLURM plugin lists its own job log after the rule's; the one-line error comes from the rule's."""
    run = Path("/nonexistent-run")
    f = EventFollower(run)
    f.feed({"event": "job_info", "jobid": 7, "rule_name": "keypoints", "wildcards": {"segment": "s", "pedestrian": "p1"},
            "log": ["logs/s/keypoints/p1.log"]})
    f.feed({"event": "job_error", "jobid": 7, "rule_name": "keypoints", "rule_msg": "SLURM-job '8' failed",
            "log": ["logs/s/keypoints/p1.log", "/r/.snakemake/slurm_logs/rule_keypoints/s_p1/8.log"]})
    (fail,) = f.failures()
    assert fail.rule == "keypoints" and fail.pedestrian == "p1"
    assert fail.log == run / "logs/s/keypoints/p1.log"


def _skip_reason() -> str | None:
    if importlib.util.find_spec("snakemake_executor_plugin_slurm") is None:
        return "snakemake-executor-plugin-slurm not installed (pip install -e '.[cluster]')"
    if os.geteuid() != 0:
        return "not root: scripts/slurm_local.sh installs packages and starts the SLURM daemons"
    have_slurm = all(shutil.which(c) for c in ("slurmctld", "slurmd", "sbatch", "munged"))
    if not have_slurm and shutil.which("apt-get") is None:
        return "slurm-wlm / munge not installed and no apt-get to install them"
    return None


@pytest.fixture(scope="module")
def slurm_cluster():
    """The local cluster, up for this module; stopped afterwards unless it was already running."""
    reason = _skip_reason()
    if reason:
        pytest.skip(reason)
    was_up = subprocess.run(["bash", str(SLURM_LOCAL), "status"], capture_output=True).returncode == 0
    started = subprocess.run(["bash", str(SLURM_LOCAL), "start"], capture_output=True, text=True, timeout=1200)
    assert started.returncode == 0, started.stderr + started.stdout
    yield started.stdout.strip()
    if not was_up:
        subprocess.run(["bash", str(SLURM_LOCAL), "stop"], capture_output=True, timeout=120)


def _start(log: Path, out: Path, config: Path, *extra: str) -> tuple[subprocess.Popen, Path]:
    """`pacerplus run` in the background; its stderr goes to OUT.stderr (read once it ended)."""
    err = out.with_suffix(".stderr")
    with open(err, "w") as f:
        proc = subprocess.Popen([sys.executable, "-m", "pacerplus", "run", str(log), "--out", str(out), "--cores", "2",
                                 "--config", str(config), *extra], stdout=subprocess.DEVNULL, stderr=f,
                                start_new_session=True)
    return proc, err


def _slurm_jobs(run_dir: Path) -> dict[str, str]:
    """SLURM job id -> rule, from Snakemake's log of the run."""
    text = (run_dir / "logs" / "snakemake.log").read_text()
    return {m.group(1): m.group(2) for m in re.finditer(r"SLURM jobid (\d+) \(log: \S*/slurm_logs/rule_(\w+)/", text)}


@pytest.mark.slow
@pytest.mark.timeout(3000)
def test_tiny_log_through_slurm_equals_the_local_run(slurm_cluster, tmp_path):
    log = tmp_path / "log"
    ((seg, _),) = generate_preset("tiny", 0, log)
    config = tmp_path / "config.yaml"  # frozen: both runs use the same settings even if default.yaml changes
    config.write_text(yaml.safe_dump(load_config(None, CHEAP)))

    # Both runs at once: others edit the stages in this working tree, and runs minutes apart could
    # see different code. The local run is done in about a minute, the SLURM run in about five.
    slurm = _start(log, tmp_path / "slurm", config, "--profile", "slurm")
    local = _start(log, tmp_path / "local", config)
    try:
        for proc, err in (local, slurm):
            assert proc.wait(timeout=1500) == 0, err.read_text()
    finally:  # a failed or timed-out run: end the other one too (driver, Snakemake, its jobs)
        for proc, _ in (local, slurm):
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()

    run_dir = tmp_path / "slurm"
    assert str(PROFILES_DIR / "slurm") in (run_dir / "logs" / "snakemake.log").read_text()
    jobs = _slurm_jobs(run_dir)
    assert sorted(set(jobs.values())) == sorted(CHAIN), jobs  # every stage ran as a SLURM job
    # ... and SLURM itself saw each one finish (finished jobs stay listed MinJobAge = 600 s).
    listed = subprocess.run(["squeue", "--states=all", "--noheader", "--jobs", ",".join(jobs), "--format=%i|%T|%k"],
                            capture_output=True, text=True, timeout=60)
    assert listed.returncode == 0, listed.stderr
    states = {i: (state, comment) for i, state, comment in (ln.split("|", 2) for ln in listed.stdout.split())}
    assert set(states) == set(jobs), listed.stdout
    for job_id, rule in jobs.items():
        state, comment = states[job_id]
        assert state == "COMPLETED" and comment.startswith(f"rule_{rule}_wildcards_{seg}"), (job_id, rule, states)

    want, got = run_artefacts(tmp_path / "local"), run_artefacts(run_dir)
    assert f"{seg}/report/index.html" in want and f"{seg}/evaluate/metrics.parquet" in want
    assert any(k.startswith(f"{seg}/simulate/") for k in want)
    assert sorted(got) == sorted(want)
    differ = [k for k in want if want[k] != got[k]]
    assert not differ, " ".join(differ)

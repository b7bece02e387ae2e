# Shared set-up of the pacerplus workflow: config, stage availability, segments, pedestrians.
import importlib.util
import shlex
import sys
from pathlib import Path

from pacerplus.core.artefacts import read_json
from pacerplus.core.config import config_hash, load_config
from pacerplus.pipeline.registry import STAGES
from pacerplus.core.names import name_of, path_component
from pacerplus.core.resources import job_threads
from pacerplus.io.waymo.reader import list_segments
from pacerplus.io.waymo.schema import COMPONENTS

LOG = Path(config["log"]).resolve()
RUN = Path(config.get("run") or ".").resolve()
CONFIG_FILE = str(config.get("config_file") or "")
PY = str(config.get("python") or sys.executable)
SETTINGS = load_config(CONFIG_FILE or None)

# Wildcards are names from the log encoded as path components (pacerplus.core.names): data, never
# command text; every value reaches the shell quoted (`:q`).
wildcard_constraints:
    segment="[A-Za-z0-9_~-][A-Za-z0-9_.~-]*",
    pedestrian="[A-Za-z0-9_~-][A-Za-z0-9_.~-]*",


def _stage_exists(name):
    return importlib.util.find_spec(f"pacerplus.stages.{name}") is not None


# Stages run in order; the chain stops before the first stage whose module has not landed.
AVAILABLE = []
for _name in STAGES:
    if not _stage_exists(_name):
        break
    AVAILABLE.append(_name)

UNTIL = str(config.get("until") or AVAILABLE[-1])
if UNTIL not in STAGES:
    raise ValueError(f"until={UNTIL}: not a stage (stages: {', '.join(STAGES)})")
if UNTIL not in AVAILABLE:
    raise ValueError(f"until={UNTIL}: stage module pacerplus.stages.{UNTIL} (or one before it) is not available; "
                     f"available: {', '.join(AVAILABLE)}")

SKIP_SEGMENTS = {s for s in str(config.get("skip_segments") or "").split(",") if s}
# Segment folder names (complete segments with a usable name; the driver reports the others).
SEGMENTS = [path_component(s) for s in list_segments(LOG) if path_component(s) not in SKIP_SEGMENTS]
ONLY = [p for p in str(config.get("pedestrians") or "").split(",") if p] or list(SETTINGS["run"]["pedestrians"])
EXCLUDE = {tuple(x.split(":", 1)) for x in str(config.get("exclude") or "").split(",") if ":" in x}


def wanted(stage):
    return STAGES.index(stage) <= STAGES.index(UNTIL)


def settings_hash(stage):
    """Rerun a stage's jobs when its config section (or the run section) changes."""
    return config_hash({"run": SETTINGS["run"], stage: SETTINGS.get(stage)})


def _braces(text):
    """`text` as a literal inside a Snakemake shell template (braces doubled)."""
    return text.replace("{", "{{").replace("}", "}}")


def stage_cmd(stage, per_pedestrian=False):
    """The shell command of a stage job: one program, every value quoted (Snakemake fills the
    wildcards with `:q`); the stage itself clears temporary files a killed job left."""
    args = [PY, "-m", "pacerplus", "stage", stage, "--log", str(LOG), "--run", str(RUN)]
    if CONFIG_FILE:
        args += ["--config", CONFIG_FILE]
    cmd = _braces(" ".join(shlex.quote(a) for a in args)) + " --segment {wildcards.segment:q}"
    if per_pedestrian:
        cmd += " --pedestrian {wildcards.pedestrian:q}"
    return f"{cmd} > {{log:q}} 2>&1"


def log_files(segment, folders):
    """The log's component files of a segment folder (inputs, so a changed log reruns what depends on it)."""
    name = name_of(segment, "segment")
    return [str(LOG / f / f"{name}.parquet") for f in folders if (LOG / f / f"{name}.parquet").exists()]


def pedestrians(segment):
    """Pedestrian folder names of a segment folder: ingest's list of ids (a checkpoint), filtered by
    --pedestrians / run.pedestrians (ids), encoded (ingest lists only ids that can be)."""
    seg_json = checkpoints.ingest.get(segment=segment).output.segment
    ids = read_json(seg_json)["pedestrians"]
    if ONLY:
        ids = [p for p in ids if p in ONLY]
    folders = [path_component(p) for p in ids]
    return [p for p in folders if (segment, p) not in EXCLUDE]


def per_pedestrian(pattern):
    """Input function: `pattern` (with {segment}, {pedestrian}) for every pedestrian of the segment."""
    def inputs(wildcards):
        return [pattern.format(segment=wildcards.segment, pedestrian=p) for p in pedestrians(wildcards.segment)]
    return inputs


# Main artefact(s) of each stage, the "done" files the rules declare.
SEGMENT_OUTPUT = {
    "ingest": "{segment}/ingest/segment.json",
    "terrain": "{segment}/terrain/heightgrid.npz",
    "evaluate": "{segment}/evaluate/metrics.parquet",
    "report": "{segment}/report/index.html",
}
SIM_VARIANTS = list(SETTINGS["simulate"].get("variants", ["masked", "full"]))
PEDESTRIAN_OUTPUT = {
    "ingest": ["{segment}/ingest/{pedestrian}/track.json"],
    "keypoints": ["{segment}/keypoints/{pedestrian}/keypoints.npz"],
    "pose3d": ["{segment}/pose3d/{pedestrian}/reference.npz"],
    "masks": ["{segment}/masks/{pedestrian}/mask.npz"],
    "simulate": [f"{{segment}}/simulate/{{pedestrian}}/{v}/sim.npz" for v in SIM_VARIANTS],
}


def final_targets(wildcards):
    """What `rule all` asks for: the outputs of the --until stage for every segment (and pedestrian)."""
    targets = []
    for seg in SEGMENTS:
        if UNTIL in SEGMENT_OUTPUT and UNTIL != "ingest":
            targets.append(SEGMENT_OUTPUT[UNTIL].format(segment=seg))
            continue
        targets.append(SEGMENT_OUTPUT["ingest"].format(segment=seg))
        last_ped = UNTIL if UNTIL in PEDESTRIAN_OUTPUT else "ingest"
        for ped in pedestrians(seg):
            targets += [p.format(segment=seg, pedestrian=ped) for p in PEDESTRIAN_OUTPUT[last_ped]]
        if UNTIL == "terrain" or (wanted("terrain") and "terrain" in AVAILABLE and UNTIL != "ingest"):
            targets.append(SEGMENT_OUTPUT["terrain"].format(segment=seg))
    return targets


def threads_for(stage):
    """Threads a stage's job uses: its section's `threads` knob when set (> 0), else run.threads,
    at most this machine's cores."""
    return job_threads(SETTINGS, stage)

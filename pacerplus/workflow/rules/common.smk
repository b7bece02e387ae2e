# Shared set-up of the pacerplus workflow: config, segments, pedestrians, and what a rule is made of.
import shlex
import string
import sys
from pathlib import Path

from pacerplus.core.catalogue import SEGMENT, job_file, read_segment
from pacerplus.core.config import config_hash, load_config
from pacerplus.core.names import name_of, path_component
from pacerplus.core.resources import job_threads
from pacerplus.core.settings import from_section
from pacerplus.io.waymo.reader import component_path, list_segments
from pacerplus.io.waymo.schema import COMPONENTS
from pacerplus.pipeline.registry import STAGES, declaration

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

UNTIL = str(config.get("until") or STAGES[-1])
if UNTIL not in STAGES:
    raise ValueError(f"until={UNTIL}: not a stage (stages: {', '.join(STAGES)})")

SKIP_SEGMENTS = {s for s in str(config.get("skip_segments") or "").split(",") if s}
# Segment folder names (complete segments with a usable name; the driver reports the others).
SEGMENTS = [path_component(s) for s in list_segments(LOG) if path_component(s) not in SKIP_SEGMENTS]
ONLY = [p for p in str(config.get("pedestrians") or "").split(",") if p] or list(SETTINGS["run"]["pedestrians"])
EXCLUDE = {tuple(x.split(":", 1)) for x in str(config.get("exclude") or "").split(",") if ":" in x}
DECLARATIONS = {name: declaration(name) for name in STAGES}
# The simulate variants: the fields of SIM's {variant} pattern.
VARIANTS = list(from_section(DECLARATIONS["simulate"].settings, SETTINGS["simulate"], "simulate").variants)

# The log components each stage reads (inputs, so a changed log reruns what depends on it).
LOG_INPUTS = {
    "ingest": [c for c in COMPONENTS if c not in ("camera_image", "lidar", "lidar_pose")],
    "terrain": ["lidar", "lidar_calibration", "lidar_pose", "vehicle_pose", "lidar_box"],
    "keypoints": ["camera_image"],
}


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


def log_files(stage):
    """Input function: the log's component files `stage` reads for the job's segment (those present)."""
    def inputs(wildcards):
        name = name_of(wildcards.segment, "segment")
        return [str(p) for p in (component_path(LOG, name, f) for f in LOG_INPUTS.get(stage, ())) if p.exists()]
    return inputs


def pedestrians(segment):
    """Pedestrian folder names of a segment folder: ingest's list of ids (a checkpoint), filtered by
    --pedestrians / run.pedestrians (ids), encoded (ingest lists only ids that can be)."""
    checkpoints.ingest.get(segment=segment)
    ids = read_segment(RUN / segment)["pedestrians"]
    if ONLY:
        ids = [p for p in ids if p in ONLY]
    folders = [path_component(p) for p in ids]
    return [p for p in folders if (segment, p) not in EXCLUDE]


def per_pedestrian(pattern):
    """Input function: `pattern` (with {segment}, {pedestrian}) for every pedestrian of the segment."""
    def inputs(wildcards):
        return [pattern.format(segment=wildcards.segment, pedestrian=p) for p in pedestrians(wildcards.segment)]
    return inputs


def patterns(artefact):
    """An artefact's Snakemake patterns: one, or one per simulate variant for a `{variant}` name;
    none for names with other fields (per-frame overlays, per-pedestrian report assets: by-products)."""
    fields = {f for _, f, _, _ in string.Formatter().parse(artefact.name) if f}
    if not fields:
        return [artefact.pattern()]
    if fields == {"variant"}:
        return [artefact.pattern(variant=v) for v in VARIANTS]
    return []


# A rule's outputs: its declaration's first artefact (the job's done file) and the ones another
# stage reads, of the job's own granularity (a segment job's per-pedestrian files are by-products).
READ = {a for d in DECLARATIONS.values() for a in d.reads}


def output_artefacts(decl, per_pedestrian_job):
    own = [a for a in decl.writes if a.per_pedestrian == per_pedestrian_job and patterns(a)]
    return own[:1] + [a for a in own[1:] if a in READ]


def outputs(decl, per_pedestrian_job):
    return [p for a in output_artefacts(decl, per_pedestrian_job) for p in patterns(a)]


# The artefacts some rule declares as output: only those can be another rule's inputs. ingest has two
# rules: the segment checkpoint and the per-pedestrian check job.
PRODUCED = {a for d in DECLARATIONS.values() for a in output_artefacts(d, d.per_pedestrian)}
PRODUCED |= set(output_artefacts(DECLARATIONS["ingest"], True))


def inputs(decl):
    """A rule's inputs: the artefacts its declaration reads (every pedestrian's, for a segment job
    reading per-pedestrian artefacts) and the log components it reads."""
    items = []
    for a in decl.reads:
        if a not in PRODUCED:
            continue
        for p in patterns(a):
            items.append(per_pedestrian(p) if a.per_pedestrian and not decl.per_pedestrian else p)
    return items + [log_files(decl.name)]


def threads_for(stage):
    """Threads a stage's job uses: its section's `threads` knob when set (> 0), else run.threads, at
    most this machine's cores, for a stage declared `uses_threads`; else 1."""
    return job_threads(SETTINGS, stage) if DECLARATIONS[stage].uses_threads else 1


def final_targets(wildcards):
    """What `rule all` asks for: the outputs of the --until stage for every segment (and pedestrian)."""
    decl = DECLARATIONS[UNTIL]
    targets = []
    for seg in SEGMENTS:
        if UNTIL != "ingest" and not decl.per_pedestrian:
            targets += [p.format(segment=seg) for p in patterns(decl.writes[0])]
            continue
        targets += [p.format(segment=seg) for p in patterns(SEGMENT)]
        last = decl if decl.per_pedestrian else DECLARATIONS["ingest"]
        done = [a for a in last.writes if a.per_pedestrian][:1]
        for ped in pedestrians(seg):
            targets += [p.format(segment=seg, pedestrian=ped) for a in done for p in patterns(a)]
        if UNTIL != "ingest":
            targets += [p.format(segment=seg) for p in patterns(DECLARATIONS["terrain"].writes[0])]
    return targets

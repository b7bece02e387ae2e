# The stages' rules, built from their declarations (pacerplus.pipeline.registry.declaration: STAGE in
# pacerplus/stages/<name>/__init__.py): inputs = the artefacts a stage reads (+ the log components it
# reads), outputs = its done file and what later stages read, resources and threads from the
# declaration. Every rule is defined; `rule all` (the Snakefile) asks only for the --until stage's.

# ingest: one job per segment, a checkpoint (its segment.json lists the pedestrians the other rules
# fan out over), then one light job per pedestrian that checks its track (a bad pedestrian fails alone).
checkpoint ingest:
    input:
        *inputs(DECLARATIONS["ingest"]),
    output:
        *outputs(DECLARATIONS["ingest"], False),
    params:
        settings=settings_hash("ingest"),
    log:
        job_file("logs", "ingest", False),
    benchmark:
        job_file("benchmarks", "ingest", False),
    threads: threads_for("ingest")
    resources:
        mem_mb=DECLARATIONS["ingest"].mem_mb,
    shell:
        stage_cmd("ingest")


rule ingest_pedestrian:
    input:
        SEGMENT.pattern(),
    output:
        *outputs(DECLARATIONS["ingest"], True),
    params:
        settings=settings_hash("ingest"),
    log:
        job_file("logs", "ingest", True),
    benchmark:
        job_file("benchmarks", "ingest", True),
    threads: 1
    resources:
        mem_mb=DECLARATIONS["ingest"].mem_mb,
    shell:
        stage_cmd("ingest", per_pedestrian=True)


# Each rule's shell command, by rule name. Snakemake evaluates a `shell:` expression twice: when the
# rule is defined (here, in the loop) and when its job runs, in a function whose argument `rule` is
# the rule's name, after the loop has moved on; so the command is looked up by that name.
STAGE_SHELL = {d.name: stage_cmd(d.name, per_pedestrian=d.per_pedestrian) for d in DECLARATIONS.values()}

for _decl in DECLARATIONS.values():
    if _decl.name == "ingest":
        continue

    rule:
        name: _decl.name
        input:
            *inputs(_decl),
        output:
            *outputs(_decl, _decl.per_pedestrian),
        params:
            settings=settings_hash(_decl.name),
        log:
            job_file("logs", _decl.name, _decl.per_pedestrian),
        benchmark:
            job_file("benchmarks", _decl.name, _decl.per_pedestrian),
        threads: threads_for(_decl.name)
        resources:
            mem_mb=_decl.mem_mb,
        shell:
            STAGE_SHELL[vars().get("rule", _decl.name)]

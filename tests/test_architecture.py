"""The structure the code promises (docs/INTERFACES.md): floors, stage independence, one catalogue."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from pacerplus.core import catalogue
from pacerplus.core.paths import PACKAGE_DIR, WORKFLOW_DIR
from pacerplus.pipeline.registry import STAGES

REPO_DIR = Path(__file__).resolve().parents[1]  # the checkout (file names in messages)

GROUND = ("core", "body", "motion", "io")  # the ground floor: knows no stage and no pipeline
# a file name: a stem, then an artefact extension (a bare ".npz" is a format, e.g. of a user's motion file)
ARTEFACT_LITERAL = re.compile(r"[\w{}~-][\w{}./~-]*\.(npz|parquet|json|png|html|ply|mp4|csv|rrd|md|tsv)$")


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
    return names


def _modules(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*.py"))


@pytest.mark.parametrize("floor", GROUND)
def test_ground_floor_knows_no_stage_and_no_pipeline(floor: str) -> None:
    bad = [f"{p.relative_to(REPO_DIR)}: {m}" for p in _modules(PACKAGE_DIR / floor) for m in _imports(p)
           if m.startswith(("pacerplus.stages", "pacerplus.pipeline", "pacerplus.policy", "pacerplus.synth"))]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("stage", STAGES)
def test_no_stage_imports_another(stage: str) -> None:
    folder = PACKAGE_DIR / "stages" / stage
    assert folder.is_dir(), f"stage {stage} is not a package (stages/<name>/)"
    bad = [f"{p.relative_to(REPO_DIR)}: {m}" for p in _modules(folder) for m in _imports(p)
           if m.startswith("pacerplus.stages.") and m.split(".")[2] != stage]
    assert not bad, "\n".join(bad)


def _string_literals(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(), str(path))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            out.append((node.lineno, node.value))
        elif isinstance(node, ast.JoinedStr):  # f-strings: their literal parts
            out += [(node.lineno, v.value) for v in node.values if isinstance(v, ast.Constant)]
    return out


def test_no_artefact_file_name_outside_the_catalogue() -> None:
    """Stages, the pipeline and the workflow name artefacts only through pacerplus.core.catalogue."""
    files = _modules(PACKAGE_DIR / "stages") + _modules(PACKAGE_DIR / "pipeline")
    bad = []
    for path in files:
        for line, text in _string_literals(path):
            last = text.strip().split("/")[-1]
            if " " not in last and ARTEFACT_LITERAL.fullmatch(last) and "schema" not in last:
                bad.append(f"{path.relative_to(REPO_DIR)}:{line}: {text!r}")
    for smk in sorted(WORKFLOW_DIR.rglob("*.smk")) + [WORKFLOW_DIR / "Snakefile"]:
        for i, row in enumerate(smk.read_text().splitlines(), 1):
            code = row.split("#", 1)[0]
            bad += [f"{smk.relative_to(REPO_DIR)}:{i}: {m}" for m in re.findall(r"[\"']([^\"']*\.(?:npz|parquet|json|png|html|ply|md|tsv))[\"']", code)]
    assert not bad, "artefact names outside pacerplus/core/catalogue.py:\n" + "\n".join(bad)


def test_catalogue_names_are_unique_per_stage() -> None:
    keys = [(a.stage, a.name) for a in catalogue.ARTEFACTS]
    assert len(keys) == len(set(keys))
    assert {a.stage for a in catalogue.ARTEFACTS} <= set(STAGES)


def test_stages_do_not_import_the_training_code() -> None:
    """pacerplus.policy (training) stands above the stages; what simulate runs of the policy is its own."""
    bad = [f"{p.relative_to(REPO_DIR)}: {m}" for p in _modules(PACKAGE_DIR / "stages") for m in _imports(p)
           if m.startswith("pacerplus.policy") or m.startswith("pacerplus.pipeline")]
    assert not bad, "\n".join(bad)

"""Names and ids from a log are data: none runs a command or writes outside RUN, each odd one is
mapped to a folder or refused alone, and the good pedestrians' artefacts are those of a clean run."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from pacerplus.core.names import UnsafeName, name_of, path_component
from pacerplus.io.waymo.testing import write_test_log
from run_artefacts import artefact_paths

# Shell and path syntax that once reached the Snakemake shell command unquoted.
INJECT = ("p$(id>INJECTED)", "p;cd ..;echo X > INJECTED;#", "a/b", "{}")
REFUSED = ("", "..", "x\x01y")
SAFE = tuple(f"ped_{i:02d}" for i in range(len(INJECT)))
TWINS = tuple(f"twin_{i:02d}" for i in range(len(REFUSED)))


def _run(log: Path, out: Path, until: str = "masks") -> subprocess.CompletedProcess:
    config = out.parent / "relaxed.yaml"
    config.write_text("terrain: {min_ground_points_per_pedestrian: 0}\n")
    return subprocess.run([sys.executable, "-m", "pacerplus", "run", str(log), "--out", str(out), "--until", until,
                           "--cores", "2", "--config", str(config)], capture_output=True, text=True, timeout=600,
                          cwd=out.parent)


def _failed(stderr: str) -> set[str]:
    """Pedestrian folders of the failed jobs a run printed."""
    return {ln.split("pedestrian=")[1].split(")")[0] for ln in stderr.splitlines() if "FAILED" in ln and "pedestrian=" in ln}


def _files(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*") if p.is_file()}


@pytest.mark.parametrize("name", ["ped_legs", "a/b", "p$(id)", "{}", "~", ".x", "a.b", "ü", "p;cd ..;#"])
def test_path_component_round_trips_and_is_shell_and_path_safe(name: str) -> None:
    comp = path_component(name)
    assert name_of(comp) == name
    assert all(c.isascii() and (c.isalnum() or c in "_-.~") for c in comp) and not comp.startswith(".")


def test_ordinary_ids_map_to_themselves_and_the_mapping_is_one_to_one() -> None:
    assert path_component("ped_legs") == "ped_legs"
    assert path_component("Rm6j8gQ3Aw_Ht4RRhTIsbA") == "Rm6j8gQ3Aw_Ht4RRhTIsbA"  # a Waymo-style object id
    assert path_component("~7e") != path_component("~")  # '~' itself is encoded
    assert len({path_component(n) for n in ["a/b", "a~2fb", "a_b", "a-b"]}) == 4


@pytest.mark.parametrize("name", ["", ".", "..", "...", "a\x00b", "tab\there", "x" * 200])
def test_names_that_cannot_name_a_folder_are_refused(name: str) -> None:
    with pytest.raises(UnsafeName):
        path_component(name)


@pytest.mark.parametrize("folder", ["..", "a/b", "~zz", "~2fb~", "A~41", ".x", ""])
def test_only_canonical_folder_names_decode(folder: str) -> None:
    with pytest.raises(UnsafeName):
        name_of(folder)


def test_hostile_ids_run_nothing_write_nothing_outside_run_and_leave_the_good_pedestrians_alone(tmp_path: Path) -> None:
    hostile_log, clean_log = tmp_path / "hostile_log", tmp_path / "clean_log"
    # Pedestrian p enters at frame p, 3 p + 8 m ahead: the first five are seen long and large enough
    # (the fifth, 20 m ahead, is past the test LiDAR's ground: the terrain check is relaxed).
    kw = dict(n_frames=12, image_size=(320, 240), seed=3)
    write_test_log(hostile_log, pedestrian_ids=("ped_ok", *INJECT, *REFUSED), **kw)
    write_test_log(clean_log, pedestrian_ids=("ped_ok", *SAFE, *TWINS), **kw)
    work = tmp_path / "work"
    work.mkdir()
    before = _files(tmp_path)
    hostile = _run(hostile_log, work / "run", until="keypoints")
    clean = _run(clean_log, work / "clean", until="keypoints")
    # The test log's pictures are not people: some pedestrians fail keypoints in both runs alike.
    failed = _failed(clean.stderr)
    renamed = dict(zip((*INJECT, *REFUSED), (*SAFE, *TWINS)))
    assert {renamed.get(name_of(f), name_of(f)) for f in _failed(hostile.stderr)} == failed - set(TWINS), hostile.stderr
    # Refused ids fail alone, one line each naming the id; the rest of the run goes on.
    assert hostile.returncode == 1, hostile.stderr
    errors = [ln for ln in hostile.stderr.splitlines() if ln.startswith("pacerplus run: error: segment")]
    assert len(errors) == len(REFUSED), hostile.stderr
    for pid in REFUSED:
        assert sum(repr(pid) in ln for ln in errors) == 1, (pid, errors)
    # No command ran, nothing was written outside the two run folders.
    assert not list(tmp_path.rglob("INJECTED")) and not list(Path.cwd().glob("INJECTED"))
    after = {f for f in _files(tmp_path) - before if not f.startswith(("work/run/", "work/clean/")) and f != "work/relaxed.yaml"}
    assert after == set(), sorted(after)[:10]
    run_dir, clean_dir = work / "run", work / "clean"
    seg = "test_segment_0000"
    # Encodable ids ran under their encoded folders, with the same arrays as their safe twins.
    for pid, twin in zip(INJECT, SAFE):
        folder = path_component(pid)
        for stage, name in (("ingest", "track.json"), ("keypoints", "keypoints.npz")):
            got, want = run_dir / seg / stage / folder / name, clean_dir / seg / stage / twin / name
            assert got.exists() == want.exists(), got
        track = (run_dir / seg / "ingest" / folder / "track.json").read_text()
        assert json.loads(track)["pedestrian"] == pid  # the original id is kept in the artefact
    # The good pedestrian's artefacts are byte-identical to those of the clean run.
    ok_files = [p.relative_to(clean_dir) for p in artefact_paths(clean_dir) if "ped_ok" in p.parts]
    assert len(ok_files) >= 3, ok_files  # ingest track.json, keypoints.npz and overlays
    for rel in ok_files:
        assert (run_dir / rel).read_bytes() == (clean_dir / rel).read_bytes(), rel


def test_hostile_segment_names_are_mapped_or_refused_alone(tmp_path: Path) -> None:
    log = tmp_path / "log"
    for seg in ("$(id>INJECTED)", "s;cd ..;echo X > INJECTED;#", "good"):
        write_test_log(log, segment=seg, n_frames=4, n_pedestrians=1, seed=1)
    write_test_log(tmp_path / "dots", segment="..", n_frames=4, n_pedestrians=1, seed=1)
    for comp in (tmp_path / "dots").iterdir():  # a segment file named '...parquet': the segment '..'
        (comp / "...parquet").rename(log / comp.name / "...parquet")
    work = tmp_path / "work"
    work.mkdir()
    proc = _run(log, work / "run", until="ingest")
    assert proc.returncode == 1, proc.stderr
    refused = [ln for ln in proc.stderr.splitlines() if ln.startswith("pacerplus run: error: segment")]
    assert len(refused) == 1 and "'..'" in refused[0] and "only dots" in refused[0], proc.stderr
    assert not list(tmp_path.rglob("INJECTED"))
    outside = {p.name for p in work.iterdir()} | {p.name for p in tmp_path.iterdir()}
    assert outside == {"run", "log", "dots", "work", "relaxed.yaml"}, outside
    for seg in ("$(id>INJECTED)", "s;cd ..;echo X > INJECTED;#", "good"):
        assert (work / "run" / path_component(seg) / "ingest" / "segment.json").exists(), seg

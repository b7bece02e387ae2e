"""`inspect`, `run` and `convert v1-to-v2` on Waymo v1 TFRecord input (files the tests write)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from pacerplus.io.waymo.reader import list_segments
from pacerplus.io.waymo_v1.detect import V2_CACHE
from pacerplus.io.waymo_v1.testing import write_test_tfrecord
from pacerplus.io.waymo_v1.tfrecord import iter_records
from pacerplus.pipeline.cli import main

SEG = "v1_cli_segment"


@pytest.fixture(scope="module")
def v1_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("v1") / f"{SEG}.tfrecord"
    write_test_tfrecord(path, segment=SEG, n_frames=8, n_pedestrians=2, cameras=(1, 2), lidar_pose=True)
    return path


def _cli(capsys, *args):
    rc = main([*map(str, args)])
    out, err = capsys.readouterr()
    return rc, out, err


def test_inspect_v1_prints_the_summary_of_its_v2_conversion(v1_file, tmp_path, capsys):
    rc, out, err = _cli(capsys, "convert", "v1-to-v2", v1_file, tmp_path / "v2")
    assert rc == 0, err
    assert out.splitlines() == [out.splitlines()[0], f"wrote 1 segment(s) under {tmp_path / 'v2'}"]
    assert out.startswith(f"{SEG}: 8 frames, ") and "MB/s" in out and "frames/s" in out
    for flags in ((), ("--json",), ("--check",)):
        rc1, out1, err1 = _cli(capsys, "inspect", v1_file, *flags)
        rc2, out2, err2 = _cli(capsys, "inspect", tmp_path / "v2", *flags)
        assert (rc1, rc2) == (0, 0), err1 + err2
        assert out1 == out2 and SEG in out1
        assert "Waymo v1 TFRecord" in err1 and err2 == ""
    (summary,) = json.loads(_cli(capsys, "inspect", v1_file, "--json")[1])
    assert summary["frames"] == 8 and summary["has_lidar"] and summary["optional_components"]["lidar_pose"]
    assert [p["id"] for p in summary["pedestrians"]] == ["ped_00", "ped_01"]


def test_inspect_a_folder_of_segments(tmp_path, capsys):
    for seg, seed in (("seg_a", 0), ("seg_b", 1)):
        write_test_tfrecord(tmp_path / f"{seg}.tfrecord", segment=seg, n_frames=3, seed=seed)
    rc, out, err = _cli(capsys, "inspect", tmp_path, "--json")
    assert rc == 0, err
    assert [s["segment"] for s in json.loads(out)] == ["seg_a", "seg_b"]


def test_convert_refuses_a_non_empty_out_without_force(v1_file, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    rc, _, err = _cli(capsys, "convert", "v1-to-v2", v1_file, out)
    assert rc == 3 and "folder is not empty (pass --force" in err
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
    rc, _, err = _cli(capsys, "convert", "v1-to-v2", v1_file, out, "--force")
    assert rc == 0, err
    assert (out / "keep.txt").read_text() == "mine" and list_segments(out) == [SEG]


@pytest.mark.parametrize("make, expect", [
    (lambda p, src: None, "not found (expected a Waymo v1 TFRecord file or a folder of them)"),
    (lambda p, src: p.mkdir(), "holds no *.tfrecord file"),
    (lambda p, src: p.write_bytes(src.read_bytes()[:-10]), "truncated record"),
])
def test_convert_bad_input_is_one_line(v1_file, tmp_path, capsys, make, expect):
    bad = tmp_path / "in.tfrecord"
    make(bad, v1_file)
    rc, _, err = _cli(capsys, "convert", "v1-to-v2", bad, tmp_path / "out")
    assert rc == 3 and expect in err and err.count("\n") == 1, err
    assert not list((tmp_path / "out").rglob("*.parquet")) if (tmp_path / "out").exists() else True


def test_bad_crc_from_the_shell_is_one_line_with_the_offset(v1_file, tmp_path):
    """No traceback: a corrupt record is one line naming its byte offset, exit 3 (inspect, convert, run)."""
    offsets = [off for off, _ in iter_records(v1_file)]
    raw = bytearray(v1_file.read_bytes())
    raw[offsets[3] + 100] ^= 0x10
    bad = tmp_path / "bad.tfrecord"
    bad.write_bytes(bytes(raw))
    for args in (["inspect", bad], ["convert", "v1-to-v2", bad, tmp_path / "out"], ["run", bad, "--out", tmp_path / "run"]):
        proc = subprocess.run([sys.executable, "-m", "pacerplus", *map(str, args)], capture_output=True, text=True,
                              timeout=120)
        errors = [ln for ln in proc.stderr.splitlines() if "error" in ln]
        assert proc.returncode == 3, proc.stderr
        assert errors == [f"pacerplus {args[0]}: error: {bad}: record 3 at byte offset {offsets[3]}: bad CRC of the "
                          f"record data ({offsets[4] - offsets[3] - 16} bytes): the record is corrupt"], proc.stderr
        assert "Traceback" not in proc.stderr
    assert not list((tmp_path / "run" / V2_CACHE).rglob("*.parquet"))


def test_run_dry_run_converts_into_the_run_folder_once(v1_file, tmp_path):
    run_dir = tmp_path / "run"
    args = [sys.executable, "-m", "pacerplus", "run", str(v1_file), "--out", str(run_dir), "--until", "ingest",
            "--dry-run"]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr
    assert f"v1 input: converted {SEG}: 8 frames" in proc.stdout
    assert list_segments(run_dir / V2_CACHE) == [SEG]
    mtimes = {p: p.stat().st_mtime_ns for p in (run_dir / V2_CACHE).rglob("*.parquet")}
    proc = subprocess.run(args, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr
    assert f"v1 input: {SEG}: up to date in {run_dir / V2_CACHE}" in proc.stdout
    assert {p: p.stat().st_mtime_ns for p in (run_dir / V2_CACHE).rglob("*.parquet")} == mtimes


@pytest.mark.slow
def test_run_on_v1_gives_the_artefacts_of_its_v2_conversion(v1_file, tmp_path):
    """`run X.tfrecord` ingests exactly what `run` on the converted v2 log ingests; a rerun does nothing."""
    main(["convert", "v1-to-v2", str(v1_file), str(tmp_path / "v2")])
    runs = {}
    for name, log in (("v1", v1_file), ("v2", tmp_path / "v2")):
        runs[name] = tmp_path / f"run_{name}"
        proc = subprocess.run([sys.executable, "-m", "pacerplus", "run", str(log), "--out", str(runs[name]),
                               "--until", "ingest", "--cores", "1"], capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr
    tables = sorted(p.relative_to(runs["v2"]) for p in (runs["v2"] / SEG / "ingest").rglob("*.parquet"))
    assert tables
    for rel in tables:
        import pyarrow.parquet as pq

        assert pq.read_table(runs["v1"] / rel).equals(pq.read_table(runs["v2"] / rel)), rel
    mtimes = {p: p.stat().st_mtime_ns for p in runs["v1"].rglob("*.parquet")}
    proc = subprocess.run([sys.executable, "-m", "pacerplus", "run", str(v1_file), "--out", str(runs["v1"]),
                           "--until", "ingest", "--cores", "1"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "up to date" in proc.stdout and "started ingest" not in proc.stderr
    assert {p: p.stat().st_mtime_ns for p in runs["v1"].rglob("*.parquet")} == mtimes

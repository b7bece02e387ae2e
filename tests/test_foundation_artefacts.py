"""Artefact writers: atomic, deterministic, provenance-stamped; HeightGrid round-trips."""

from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from pacerplus.core import artefacts
from pacerplus.core.config import load_config
from pacerplus.core.errors import InputError
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.core.paths import SKELETON_YAML


def test_npz_is_byte_identical_across_writes(tmp_path: Path) -> None:
    a = np.arange(12.0).reshape(3, 4)
    p1 = artefacts.write_npz(tmp_path / "a.npz", meta={"k": 1}, x=a)
    p2 = artefacts.write_npz(tmp_path / "b.npz", meta={"k": 1}, x=a)
    assert p1.read_bytes() == p2.read_bytes()
    arrays, meta = artefacts.read_npz(p1)
    np.testing.assert_array_equal(arrays["x"], a)
    assert meta == {"k": 1}


def test_failed_write_leaves_no_file(tmp_path: Path) -> None:
    target = tmp_path / "out.bin"
    with pytest.raises(RuntimeError):
        with artefacts.atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("killed")
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []


def test_existing_file_survives_failed_rewrite(tmp_path: Path) -> None:
    target = artefacts.write_bytes(tmp_path / "keep.txt", b"good")
    with pytest.raises(RuntimeError):
        with artefacts.atomic_path(target) as tmp:
            tmp.write_bytes(b"bad")
            raise RuntimeError("killed")
    assert target.read_bytes() == b"good"


def test_parquet_round_trip_keeps_provenance(tmp_path: Path) -> None:
    prov = artefacts.provenance(load_config())
    assert set(prov) == {"software_version", "config_hash", "seed"}
    table = pa.table({"a": [1, 2, 3]})
    artefacts.write_parquet(tmp_path / "t.parquet", table, meta=prov)
    back = artefacts.read_parquet(tmp_path / "t.parquet")
    assert back.column("a").to_pylist() == [1, 2, 3]
    assert artefacts.parquet_meta(back) == prov


def test_unreadable_parquet_names_the_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.parquet"
    bad.write_bytes(b"PAR1 not really")
    with pytest.raises(InputError, match="bad.parquet"):
        artefacts.read_parquet(bad)


def test_heightgrid_round_trip_and_bilinear(tmp_path: Path) -> None:
    ys, xs = np.mgrid[0:20, 0:30]
    grid = HeightGrid(origin=(1.0, -2.0), cell=0.1, heights=0.05 * xs + 0.0 * ys)
    grid.save(tmp_path / "g.npz", provenance={"seed": 0})
    back = HeightGrid.load(tmp_path / "g.npz")
    assert back.origin == (1.0, -2.0) and back.cell == pytest.approx(0.1)
    # slope 0.05 m per cell = 0.5 m/m along x; cell centre ix -> x = 1.0 + (ix + 0.5) * 0.1
    x = 1.0 + (10 + 0.5) * 0.1 + 0.03
    assert back.height_at(np.array([x, -1.0])) == pytest.approx(0.5 + 0.015, abs=1e-5)


# sha256 of the project's shared reference skeleton (shared/reference/smpl24_skeleton.yaml), pinned
# here so that the check runs everywhere without a folder outside the repository
SHARED_SKELETON_SHA256 = "d90cb7091c02537c164acd596f2090bdbf346ad2e518cec1d49f1b90367f8c57"


def test_packaged_skeleton_matches_shared_reference() -> None:
    import hashlib

    assert hashlib.sha256(SKELETON_YAML.read_bytes()).hexdigest() == SHARED_SKELETON_SHA256


def test_artefacts_get_ordinary_file_permissions(tmp_path: Path) -> None:
    import os
    import stat

    path = artefacts.write_bytes(tmp_path / "perm.txt", b"x")
    mode = stat.S_IMODE(path.stat().st_mode)
    umask = os.umask(0)
    os.umask(umask)
    assert mode == 0o666 & ~umask

"""pipeline.damage.segment_damage: the run summary's one line on what was skipped as damaged."""

from __future__ import annotations

import pyarrow as pa
import pyarrow.parquet as pq

from pacerplus.core.config import load_config
from pacerplus.pipeline.damage import segment_damage
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage
from pacerplus.io.waymo.testing import write_test_log

SEG = "seg_dmg"


def _run(root, damaged):
    write_test_log(root / "log", segment=SEG, n_frames=8, n_pedestrians=2, image_size=(320, 240), seed=3,
                   damaged_images=damaged)
    if damaged:  # and ped_01's 3rd box 1 km off, ped_00's 6th box at no frame
        path = root / "log" / "lidar_box" / f"{SEG}.parquet"
        table = pq.read_table(path)
        ids = table.column("key.laser_object_id").to_pylist()
        for pid, k, col, fn in (("ped_01", 2, "[LiDARBoxComponent].box.center.x", lambda x: x + 1000.0),
                                ("ped_00", 5, "key.frame_timestamp_micros", lambda t: t + 1)):
            values = table.column(col).to_pylist()
            i = [j for j, p in enumerate(ids) if p == pid][k]
            values[i] = fn(values[i])
            table = table.set_column(table.schema.get_field_index(col), col, pa.array(values, table.schema.field(col).type))
        pq.write_table(table, path)
    config = load_config(overrides={"keypoints": {"min_box_height": 8, "overlays": 0, "threads": 1}})
    run_stage(StageContext("ingest", config, root / "log", root / "run", SEG))
    run_stage(StageContext("keypoints", config, root / "log", root / "run", SEG, pedestrian="ped_00"))
    return root / "run" / SEG


def test_segment_damage_line(tmp_path):
    assert segment_damage(_run(tmp_path / "clean", None)) is None
    seg = _run(tmp_path / "damaged", {2: "corrupt", 4: "empty"})
    assert segment_damage(seg) == (
        f"{SEG}: skipped as damaged: 2 camera frame(s) of 1 pedestrian(s) (empty 1, decoder_warning 1); "
        "1 implausible box(es) (range 1); 1 label row(s) at no frame (lidar_box 1)")

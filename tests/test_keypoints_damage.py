"""Damaged camera images: each bad frame is skipped and counted, the others give the same keypoints;
a pedestrian fails (one line naming it and the counts, exit 3) only when too few good frames remain."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pacerplus.core.artefacts import read_npz
from pacerplus.pipeline.cli import main
from pacerplus.core.config import load_config, validate
from pacerplus.core.errors import EXIT_INPUT, InputError
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage
from pacerplus.io.waymo.images import decode_checked
from pacerplus.io.waymo.testing import damage_image, write_test_log

SEG = "seg_kp_damage"
KP = {"keypoints": {"min_box_height": 8, "overlays": 0, "threads": 1}}
# Frame -> damage; ped_00 is seen in frames 0-6, so 4 of 7 stay good.
DAMAGE = {2: "corrupt", 4: "empty", 6: "tiny"}


def _keypoints(root: Path, ped: str, damaged: dict[int, str] | None, **kp) -> tuple[dict, dict]:
    write_test_log(root / "log", segment=SEG, n_frames=8, n_pedestrians=1, image_size=(320, 240), seed=3,
                   damaged_images=damaged)
    config = load_config(overrides={"keypoints": {**KP["keypoints"], **kp}})
    run_stage(StageContext("ingest", config, root / "log", root / "run", SEG))
    run_stage(StageContext("keypoints", config, root / "log", root / "run", SEG, pedestrian=ped))
    return read_npz(root / "run" / SEG / "keypoints" / ped / "keypoints.npz")


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    return _keypoints(tmp_path_factory.mktemp("clean"), "ped_00", None)


def test_each_damage_is_recognised():
    import cv2

    jpeg = cv2.imencode(".jpg", np.full((64, 96, 3), 90, np.uint8))[1].tobytes()
    assert decode_checked(jpeg, (96, 64)).problem is None
    want = {"corrupt": "decoder_warning", "truncated": "undecodable", "garbage": "undecodable", "empty": "empty",
            "tiny": "wrong_size"}
    assert {k: decode_checked(damage_image(jpeg, k), (96, 64)).problem for k in want} == want
    assert decode_checked(jpeg, (320, 240)).detail == "96x64 image, calibration says 320x240"
    # A PNG whose colour profile libpng warns about is fine: such notes say nothing about the pixels.
    import struct
    import zlib

    png = cv2.imencode(".png", np.full((64, 96, 3), 90, np.uint8))[1].tobytes()
    data = b"x\x00\x00" + zlib.compress(b"not a profile")
    iccp = struct.pack(">I", len(data)) + b"iCCP" + data + struct.pack(">I", zlib.crc32(b"iCCP" + data))
    assert decode_checked(png[:33] + iccp + png[33:], (96, 64)).problem is None


def test_bad_frames_are_skipped_and_counted(clean, tmp_path):
    arrays, meta = _keypoints(tmp_path, "ped_00", DAMAGE)
    validate(meta, "artefacts/keypoints.schema.json", "keypoints.npz")
    clean_arrays, clean_meta = clean
    seen = clean_meta["frames_seen"]
    assert clean_meta["frames_with_box"] == seen == 7  # one of the 8 track frames has no usable box
    assert (clean_arrays["camera"][list(DAMAGE)] >= 0).all()  # every damaged frame was seen in the clean log
    assert meta["frames_with_box"] == seen and meta["frames_seen"] == seen - len(DAMAGE)
    assert meta["frames_bad_image"] == {"missing": 0, "empty": 1, "undecodable": 0, "decoder_warning": 1,
                                        "wrong_size": 1}
    bad = np.isin(arrays["frame_index"], list(DAMAGE))
    assert (arrays["camera"][bad] == -1).all() and (arrays["conf"][bad] == 0).all()
    assert np.isnan(arrays["uv"][bad]).all()
    # The good frames: the very same keypoints as from the undamaged log.
    for key in ("camera", "uv", "conf", "box", "landmarks_uv", "landmarks_conf", "joints3d"):
        np.testing.assert_array_equal(arrays[key][~bad], clean_arrays[key][~bad], err_msg=key)


def test_too_few_good_frames_fail_the_pedestrian_with_one_line(tmp_path):
    with pytest.raises(InputError) as info:
        _keypoints(tmp_path, "ped_00", DAMAGE, min_good_share=0.6)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.endswith(
        f"camera_image/{SEG}.parquet: pedestrian ped_00: only 4 of 7 camera frames have a good image "
        "(bad: empty 1, decoder_warning 1, wrong_size 1; first at key.frame_timestamp_micros=1600000000200000, "
        "camera FRONT: decoder warning: Corrupt JPEG data: premature end of data segment), fewer than "
        "keypoints.min_good_share=0.6; left out of keypoints and later stages")


def test_every_frame_bad_exits_3_from_the_stage_command(tmp_path, capsys):
    root = tmp_path
    write_test_log(root / "log", segment=SEG, n_frames=6, n_pedestrians=1, image_size=(320, 240), seed=3,
                   damaged_images={k: "garbage" for k in range(6)})
    config = load_config(overrides=KP)
    run_stage(StageContext("ingest", config, root / "log", root / "run", SEG))
    rc = main(["stage", "keypoints", "--log", str(root / "log"), "--run", str(root / "run"), "--segment", SEG,
               "--pedestrian", "ped_00"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == EXIT_INPUT
    assert "pedestrian ped_00: only 0 of 6 camera frames have a good image (bad: undecodable 6;" in err[-1]
    assert not (root / "run" / SEG / "keypoints" / "ped_00" / "keypoints.npz").exists()


def test_a_pedestrian_outside_the_damaged_frames_is_byte_identical(tmp_path):
    """ped_01 appears from frame 1 on: damage in frame 0 leaves its keypoints.npz as it was."""
    from pacerplus.stages.report.stage import _skipped_frames

    config = load_config(overrides=KP)
    out = {}
    for name, damaged in (("clean", None), ("damaged", {0: "corrupt"})):
        root = tmp_path / name
        write_test_log(root / "log", segment=SEG, n_frames=6, n_pedestrians=2, image_size=(320, 240), seed=3,
                       damaged_images=damaged)
        run_stage(StageContext("ingest", config, root / "log", root / "run", SEG))
        for ped in ("ped_00", "ped_01"):
            run_stage(StageContext("keypoints", config, root / "log", root / "run", SEG, pedestrian=ped))
        out[name] = root / "run" / SEG / "keypoints"
    assert (out["damaged"] / "ped_01" / "keypoints.npz").read_bytes() == (out["clean"] / "ped_01" / "keypoints.npz").read_bytes()
    _, meta = read_npz(out["damaged"] / "ped_00" / "keypoints.npz")
    assert meta["frames_bad_image"]["decoder_warning"] == 1
    # ... and the report's pedestrian section says so.
    assert _skipped_frames(out["damaged"] / "ped_00" / "keypoints.npz") == (
        f"Keypoints: 1 of {meta['frames_with_box']} camera frames skipped for bad images (decoder_warning 1).")
    assert _skipped_frames(out["clean"] / "ped_00" / "keypoints.npz") == ""

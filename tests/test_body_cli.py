"""`pacerplus motion generate|convert|show` end to end on small files."""

import numpy as np

from pacerplus.pipeline.cli import main
from pacerplus.motion.clip import MotionClip
from pacerplus.body.skeleton import SKELETON

SPEC = """path: [[0, 0], [2, 0]]
speed: 1.2
seed: 5
duration: 1.0
gestures:
  - {name: wave_right, t0: 0.2, t1: 1.0}
"""


def test_generate_convert_roundtrip(tmp_path):
    (tmp_path / "spec.yaml").write_text(SPEC)
    assert main(["motion", "generate", str(tmp_path / "spec.yaml"), "-o", str(tmp_path / "g.npz")]) == 0
    clip = MotionClip.load(tmp_path / "g.npz")
    assert clip.num_frames == 31 and clip.meta["seed"] == 5 and clip.meta["gestures"] == ["wave_right"]
    jp = clip.joint_positions()
    assert jp[18, SKELETON.index("R_Hand"), 2] > jp[18, SKELETON.index("Head"), 2]  # waving at t = 0.6 s
    assert main(["motion", "convert", str(tmp_path / "g.npz"), "-o", str(tmp_path / "g.bvh")]) == 0
    assert main(["motion", "convert", str(tmp_path / "g.bvh"), "-o", str(tmp_path / "b.npz")]) == 0
    back = MotionClip.load(tmp_path / "b.npz")
    assert np.abs(back.joint_positions() - jp).max() < 1e-6
    assert main(["motion", "convert", str(tmp_path / "g.npz"), "-o", str(tmp_path / "a.npz"), "--amass"]) == 0
    with np.load(tmp_path / "a.npz") as z:
        assert z["poses"].shape == (31, 72)
    assert main(["motion", "convert", str(tmp_path / "a.npz"), "-o", str(tmp_path / "c.npz")]) == 0
    assert np.abs(MotionClip.load(tmp_path / "c.npz").joint_positions() - jp).max() < 1e-6


def test_bad_input_is_one_line_exit_3(tmp_path, capsys):
    (tmp_path / "spec.yaml").write_text("speed: 1.0\n")
    assert main(["motion", "generate", str(tmp_path / "spec.yaml"), "-o", str(tmp_path / "g.npz")]) == 3
    err = capsys.readouterr().err
    assert "spec.yaml" in err and "path" in err
    assert main(["motion", "convert", str(tmp_path / "missing.bvh"), "-o", str(tmp_path / "x.npz")]) == 3


def test_show_renders_png_and_mp4(tmp_path):
    import imageio.v2 as imageio

    (tmp_path / "spec.yaml").write_text(SPEC.replace("duration: 1.0", "duration: 0.3"))
    main(["motion", "generate", str(tmp_path / "spec.yaml"), "-o", str(tmp_path / "g.npz")])
    png = tmp_path / "sheet.png"
    assert main(["motion", "show", str(tmp_path / "g.npz"), "-o", str(png), "--frames", "4", "--width", "320", "--height", "240"]) == 0
    img = imageio.imread(png)
    assert img.shape == (120, 640, 3)
    person = np.any(np.abs(img.astype(int) - img[5, 5].astype(int)).sum(-1) > 60)
    assert person and img.std() > 10
    mp4 = tmp_path / "clip.mp4"
    assert main(["motion", "show", str(tmp_path / "g.npz"), "-o", str(mp4), "--width", "160", "--height", "120"]) == 0
    frames = [f for f in imageio.get_reader(mp4)]  # (list() trips over the reader's infinite length hint)
    assert len(frames) == 10 and frames[0].shape == (120, 160, 3)

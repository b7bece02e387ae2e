"""Convert BlazePose landmark .tflite models to ONNX and check that both agree numerically.

Runs inside the throwaway venv made by scripts/convert_blazepose.sh (tensorflow-cpu, tf2onnx,
onnxruntime); never in the project venv. For each variant it:
  1. converts `pose_landmark_<variant>.tflite` with `tf2onnx.convert --tflite` (opset pinned),
  2. converts a second time and checks the two ONNX files are byte-identical (reproducible),
  3. runs tflite (tf.lite.Interpreter) and ONNX (onnxruntime) on the same fixed-seed inputs and
     fails if any output differs by more than the tolerance,
  4. writes pacerplus/models/blazepose_<variant>.onnx and replaces its own block of NOTICE (source,
     version, licence, sha256), leaving the other models' blocks as they are.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

OPSET = 13
# Tolerance per output: absolute (in the output's units) + relative to its largest magnitude.
# The outputs the pipeline uses (landmarks in crop px, pose flag, world landmarks in metres,
# heatmaps) are held tight; the unused segmentation logits (Identity_2, magnitudes ~1e3 on noise
# inputs) get a looser relative bound.
TOLERANCE = {
    "Identity": (0.05, 1e-3),
    "Identity_1": (1e-3, 1e-3),
    "Identity_3": (1e-2, 1e-3),
    "Identity_4": (1e-3, 1e-3),
    "Identity_2": (0.05, 1e-2),
}


NOTICE_TITLE = "Models in this folder"
VARIANT_ENTRY = re.compile(r"blazepose_[a-z]+\.onnx$")  # an entry line: "blazepose_full.onnx"


def landmark_block_end(lines: list[str]) -> int:
    """Index of the first line after this script's block of NOTICE: the title and the landmark
    models' paragraph up to its first blank line, then entries ("blazepose_<variant>.onnx",
    indented lines, a blank line); the next line of any other kind starts another model's block."""
    i = 0
    while i < len(lines) and lines[i].strip():  # the title
        i += 1
    i += 1
    while i < len(lines) and lines[i].strip():  # the landmark paragraph
        i += 1
    i += 1
    while i < len(lines) and (VARIANT_ENTRY.match(lines[i]) or lines[i].startswith("  ") or not lines[i].strip()):
        i += 1
    return min(i, len(lines))


def write_notice(notice: Path, block: list[str]) -> None:
    """Replace this script's block of NOTICE (at its top) by `block`, keeping every other line."""
    lines = notice.read_text().splitlines() if notice.exists() else []
    rest = lines[landmark_block_end(lines):] if lines[:1] == [NOTICE_TITLE] else lines
    if block and block[-1] and rest:
        block = block + [""]
    notice.write_text("\n".join(block + rest) + "\n")


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def convert(tflite: Path, onnx_out: Path) -> None:
    cmd = [sys.executable, "-m", "tf2onnx.convert", "--tflite", str(tflite),
           "--output", str(onnx_out), "--opset", str(OPSET)]
    # tf2onnx names constants in set order: a fixed hash seed makes the output byte-stable.
    env = {**os.environ, "PYTHONHASHSEED": "0", "CUDA_VISIBLE_DEVICES": ""}
    res = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if res.returncode != 0:
        raise SystemExit(f"tf2onnx failed on {tflite}:\n{res.stderr[-4000:]}")


def canonical_names(src: Path, dst: Path) -> None:
    """Rename internal tensors in node order and sort initializers: tf2onnx numbers its
    constants in a run-dependent order, so this makes two conversions byte-identical."""
    import onnx

    model = onnx.load(str(src))
    graph = model.graph
    keep = {v.name for v in graph.input} | {v.name for v in graph.output}
    rename: dict[str, str] = {}
    for node in graph.node:
        for name in [*node.input, *node.output]:
            if name and name not in keep and name not in rename:
                rename[name] = f"t{len(rename)}"
    for i, node in enumerate(graph.node):
        node.name = f"n{i}_{node.op_type}"
        node.input[:] = [rename.get(n, n) for n in node.input]
        node.output[:] = [rename.get(n, n) for n in node.output]
    inits = sorted(graph.initializer, key=lambda t: rename.get(t.name, t.name))
    for t in inits:
        t.name = rename.get(t.name, t.name)
    del graph.initializer[:]
    graph.initializer.extend(inits)
    infos = sorted(graph.value_info, key=lambda v: rename.get(v.name, v.name))
    for v in infos:
        v.name = rename.get(v.name, v.name)
    del graph.value_info[:]
    graph.value_info.extend(infos)
    graph.doc_string = "converted from tflite by scripts/convert_blazepose.py"
    onnx.checker.check_model(model)
    onnx.save(model, str(dst))


def test_inputs(seed: int = 0, n_random: int = 3) -> list[np.ndarray]:
    """Fixed inputs [1,256,256,3] in [0,1]: seeded noise, a smooth gradient, a blob 'figure'."""
    rng = np.random.default_rng(seed)
    inputs = [rng.random((1, 256, 256, 3), dtype=np.float32) for _ in range(n_random)]
    yy, xx = np.mgrid[0:256, 0:256].astype(np.float32) / 255.0
    inputs.append(np.stack([xx, yy, 0.5 * (xx + yy)], -1)[None].astype(np.float32))
    blob = np.full((256, 256, 3), 0.8, np.float32)
    blob[40:230, 100:156] = (0.2, 0.3, 0.6)  # torso + legs
    blob[20:60, 110:146] = (0.9, 0.7, 0.6)  # head
    inputs.append(blob[None])
    return inputs


def run_tflite(tflite: Path, x: np.ndarray) -> dict[str, np.ndarray]:
    import tensorflow as tf

    interp = tf.lite.Interpreter(model_path=str(tflite))
    interp.allocate_tensors()
    interp.set_tensor(interp.get_input_details()[0]["index"], x)
    interp.invoke()
    return {d["name"]: interp.get_tensor(d["index"]).copy() for d in interp.get_output_details()}


def run_onnx(onnx_path: Path, x: np.ndarray) -> dict[str, np.ndarray]:
    import onnxruntime as ort

    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    sess = ort.InferenceSession(str(onnx_path), opts, providers=["CPUExecutionProvider"])
    name = sess.get_inputs()[0].name
    outs = sess.run(None, {name: x})
    return {o.name: v for o, v in zip(sess.get_outputs(), outs)}


def compare(tflite: Path, onnx_path: Path) -> list[str]:
    """Max abs difference per output over the fixed inputs; raises if over the tolerance."""
    lines = []
    worst: dict[str, float] = {}
    for x in test_inputs():
        ref = run_tflite(tflite, x)
        got = run_onnx(onnx_path, x)
        for name, r in ref.items():
            match = [k for k in got if k == name or k.split(":")[0] == name]
            if not match:
                raise SystemExit(f"{onnx_path}: output '{name}' missing (has {sorted(got)})")
            g = got[match[0]].reshape(r.shape)
            diff = float(np.max(np.abs(g - r))) if r.size else 0.0
            scale = float(np.max(np.abs(r))) if r.size else 0.0
            abs_tol, rel_tol = TOLERANCE.get(name, (0.05, 1e-3))
            tol = abs_tol + rel_tol * scale
            if diff > tol:
                raise SystemExit(f"{onnx_path}: output '{name}' differs from tflite by {diff:.4g} (> {tol:.4g})")
            worst[name] = max(worst.get(name, 0.0), diff)
    for name, d in sorted(worst.items()):
        lines.append(f"    {name}: max |onnx - tflite| = {d:.3g} (tolerance {TOLERANCE.get(name, (0.05, 1e-3))})")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--npm-dir", type=Path, required=True)
    ap.add_argument("--wheel-model", type=Path, required=True)
    ap.add_argument("--out-dir", type=Path, required=True)
    ap.add_argument("--variants", nargs="+", default=["lite", "full"])
    ap.add_argument("--npm-version", required=True)
    ap.add_argument("--wheel-version", required=True)
    args = ap.parse_args()

    import tensorflow as tf
    import tf2onnx

    wheel_sha = sha256(args.wheel_model)
    npm_full = args.npm_dir / "pose_landmark_full.tflite"
    if sha256(npm_full) != wheel_sha:
        print(f"note: npm full model differs from the wheel's ({sha256(npm_full)} vs {wheel_sha})")

    args.out_dir.mkdir(parents=True, exist_ok=True)
    notice = [
        NOTICE_TITLE,
        "=====================",
        "",
        "blazepose_<variant>.onnx: MediaPipe BlazePose GHUM 3D pose landmark models, converted",
        "from TensorFlow Lite to ONNX by scripts/convert_blazepose.sh (tf2onnx "
        f"{tf2onnx.__version__}, tensorflow {tf.__version__}, opset {OPSET}).",
        "Copyright Google LLC. Licence: Apache License 2.0 (https://www.apache.org/licenses/LICENSE-2.0).",
        "Model card: 'BlazePose GHUM 3D' (MediaPipe). Only the landmark model is converted;",
        "person boxes come from the log's labels.",
        f"Sources: npm package @mediapipe/pose@{args.npm_version} (pose_landmark_<variant>.tflite);",
        f"the full model is also cross-checked against the PyPI wheel mediapipe=={args.wheel_version}",
        "(mediapipe/modules/pose_landmark/pose_landmark_full.tflite).",
        "Tensors: input 'input_1' [1,256,256,3] RGB in [0,1]; outputs include 'Identity' [1,195]",
        "(39 x (x, y, z, visibility logit, presence logit), crop pixels) and 'Identity_4' [1,117]",
        "(39 x 3 world metres, hip-centred). Landmarks 0..32 are the body landmarks.",
        "",
    ]
    for variant in args.variants:
        src = args.npm_dir / f"pose_landmark_{variant}.tflite"
        if variant == "full":
            src = args.wheel_model
        if not src.exists():
            raise SystemExit(f"{src}: tflite model not found")
        with tempfile.TemporaryDirectory() as tmp:
            a, b = Path(tmp) / "a.onnx", Path(tmp) / "b.onnx"
            for out in (a, b):
                raw = Path(tmp) / "raw.onnx"
                convert(src, raw)
                canonical_names(raw, out)
            if a.read_bytes() != b.read_bytes():
                raise SystemExit(f"{src}: two conversions gave different ONNX bytes")
            print(f"{variant}: converted {src.name} (reproducible); checking against tflite")
            for line in compare(src, a):
                print(line)
            dst = args.out_dir / f"blazepose_{variant}.onnx"
            shutil.copyfile(a, dst)
        notice += [
            f"blazepose_{variant}.onnx",
            f"  source: {src.name} from "
            + (f"mediapipe=={args.wheel_version} (PyPI)" if variant == "full" else f"@mediapipe/pose@{args.npm_version} (npm)"),
            f"  source sha256: {sha256(src)}",
            f"  onnx sha256:   {sha256(dst)}",
            "",
        ]
        print(f"{variant}: wrote {dst} sha256 {sha256(dst)}")
    write_notice(args.out_dir / "NOTICE", notice)
    print(f"updated {args.out_dir / 'NOTICE'}")


if __name__ == "__main__":
    main()

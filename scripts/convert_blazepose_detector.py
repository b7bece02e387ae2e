"""Convert MediaPipe's BlazePose person detector (pose_detection.tflite) to ONNX and check it.

Runs inside the throwaway venv of scripts/convert_blazepose_detector.sh (tensorflow-cpu, tf2onnx,
onnxruntime); never in the project venv. The tflite file stores 38 of its weight tensors sparse
(DENSIFY ops), which tf2onnx cannot read (its interpreter query crashes on them), so:
  1. the sparse weights are densified: the tflite interpreter (no delegates, all tensors kept) runs
     once and each DENSIFY op's output is written back as its input's dense buffer; the DENSIFY ops
     are dropped (the flatbuffer is edited with tensorflow's own schema_py_generated),
  2. the dense model is checked against the original with the tflite interpreter,
  3. it is converted with tf2onnx (opset pinned) twice, names made canonical, bytes compared,
  4. tflite (original file) and ONNX (onnxruntime) run on the same fixed-seed inputs; any output
     over the tolerance fails the script,
  5. pacerplus/models/blazepose_detector.onnx is written and its block in NOTICE replaced.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from convert_blazepose import OPSET, canonical_names, convert, run_onnx, sha256  # noqa: E402

# Tolerance per output (absolute + relative to its largest magnitude): 'Identity' [1,2254,12] are box
# and keypoint offsets in input pixels, 'Identity_1' [1,2254,1] score logits.
TOLERANCE = {"Identity": (0.05, 1e-3), "Identity_1": (0.02, 1e-3)}
NOTICE_BEGIN = "blazepose_detector.onnx: MediaPipe BlazePose person detector"
NOTICE_END = "(end of blazepose_detector.onnx)"


def interpreter(path: Path, keep_all: bool = False):
    import tensorflow as tf

    return tf.lite.Interpreter(
        model_path=str(path), experimental_preserve_all_tensors=keep_all,
        experimental_op_resolver_type=tf.lite.experimental.OpResolverType.BUILTIN_WITHOUT_DEFAULT_DELEGATES)


def densify(src: Path, dst: Path) -> int:
    """Write `src` with every sparse constant made dense and its DENSIFY op removed; returns how many."""
    import flatbuffers
    from tensorflow.lite.python import schema_py_generated as schema

    model = schema.ModelT.InitFromObj(schema.Model.GetRootAsModel(src.read_bytes(), 0))
    graph = model.subgraphs[0]

    def is_densify(op) -> bool:
        code = model.operatorCodes[op.opcodeIndex]
        return max(code.builtinCode, code.deprecatedBuiltinCode) == schema.BuiltinOperator.DENSIFY

    ops = [op for op in graph.operators if is_densify(op)]
    interp = interpreter(src, keep_all=True)
    interp.allocate_tensors()
    interp.invoke()  # DENSIFY outputs do not depend on the input
    remap = {}
    for op in ops:
        sparse_in, dense_out = int(op.inputs[0]), int(op.outputs[0])
        values = interp.get_tensor(dense_out)
        tensor = graph.tensors[sparse_in]
        if tuple(values.shape) != tuple(tensor.shape):
            raise SystemExit(f"{src}: densified tensor {tensor.name!r} has shape {values.shape}, expected {tensor.shape}")
        model.buffers[tensor.buffer].data = np.frombuffer(values.tobytes(), np.uint8)
        tensor.sparsity = None
        remap[dense_out] = sparse_in
    graph.operators = [op for op in graph.operators if not is_densify(op)]
    for op in graph.operators:
        op.inputs = np.array([remap.get(int(i), int(i)) for i in op.inputs], dtype=np.int32)
    builder = flatbuffers.Builder(1 << 22)
    builder.Finish(model.Pack(builder), file_identifier=b"TFL3")
    dst.write_bytes(builder.Output())
    return len(ops)


def test_inputs(seed: int = 0) -> list[np.ndarray]:
    """Fixed inputs [1,224,224,3] in [-1,1]: seeded noise, a gradient, a blob figure on a street-grey ground."""
    rng = np.random.default_rng(seed)
    inputs = [rng.uniform(-1, 1, (1, 224, 224, 3)).astype(np.float32) for _ in range(3)]
    yy, xx = np.mgrid[0:224, 0:224].astype(np.float32) / 223.0
    inputs.append((np.stack([xx, yy, 0.5 * (xx + yy)], -1)[None] * 2 - 1).astype(np.float32))
    img = np.full((224, 224, 3), 0.1, np.float32)
    img[40:200, 95:130] = (-0.6, -0.4, 0.2)  # body
    img[20:45, 100:125] = (0.8, 0.4, 0.2)  # head
    inputs.append(img[None])
    return inputs


def run_tflite(path: Path, x: np.ndarray) -> dict[str, np.ndarray]:
    interp = interpreter(path)
    interp.allocate_tensors()
    interp.set_tensor(interp.get_input_details()[0]["index"], x)
    interp.invoke()
    return {d["name"]: interp.get_tensor(d["index"]).copy() for d in interp.get_output_details()}


def compare(reference: Path, candidate: Path, runner) -> dict[str, float]:
    """Max |candidate - reference| per output over the fixed inputs; SystemExit over the tolerance."""
    worst: dict[str, float] = {}
    for x in test_inputs():
        ref, got = run_tflite(reference, x), runner(candidate, x)
        for name, r in ref.items():
            key = next((k for k in got if k == name or k.split(":")[0] == name), None)
            if key is None:
                raise SystemExit(f"{candidate}: output '{name}' missing (has {sorted(got)})")
            diff = float(np.max(np.abs(got[key].reshape(r.shape) - r)))
            abs_tol, rel_tol = TOLERANCE[name]
            tol = abs_tol + rel_tol * float(np.max(np.abs(r)))
            if diff > tol:
                raise SystemExit(f"{candidate}: output '{name}' differs from {reference.name} by {diff:.4g} (> {tol:.4g})")
            worst[name] = max(worst.get(name, 0.0), diff)
    return worst


def notice_block(src: Path, dst: Path, wheel_version: str, n_sparse: int) -> list[str]:
    import tensorflow as tf
    import tf2onnx

    return [
        f"{NOTICE_BEGIN} (pose detection), converted",
        "from TensorFlow Lite to ONNX by scripts/convert_blazepose_detector.sh (sparse weights densified,",
        f"{n_sparse} DENSIFY ops removed; tf2onnx {tf2onnx.__version__}, tensorflow {tf.__version__}, opset {OPSET}).",
        "Copyright Google LLC. Licence: Apache License 2.0 (https://www.apache.org/licenses/LICENSE-2.0).",
        f"Source: mediapipe/modules/pose_detection/pose_detection.tflite from the PyPI wheel mediapipe=={wheel_version}.",
        "Tensors: input 'input_1' [1,224,224,3] RGB in [-1,1] (letterboxed); outputs 'Identity' [1,2254,12]",
        "(per SSD anchor: face box cx, cy, w, h and 4 keypoints x, y, input pixels from the anchor centre)",
        "and 'Identity_1' [1,2254,1] (score logits). Decoding: pacerplus/video/anchors.py.",
        f"  source sha256: {sha256(src)}",
        f"  onnx sha256:   {sha256(dst)}",
        NOTICE_END,
        "",
    ]


def write_notice(notice: Path, block: list[str]) -> None:
    """Replace (or append) the detector's block in NOTICE, leaving every other line as it is."""
    lines = notice.read_text().splitlines() if notice.exists() else []
    if NOTICE_END in lines:
        start = next(i for i, line in enumerate(lines) if line.startswith(NOTICE_BEGIN))
        end = lines.index(NOTICE_END) + 1
        if end < len(lines) and not lines[end]:
            end += 1
        lines[start:end] = block
    else:
        if lines and lines[-1]:
            lines.append("")
        lines += block
    notice.write_text("\n".join(lines).rstrip("\n") + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--tflite", type=Path, required=True)
    ap.add_argument("--out-dir", type=Path, required=True)
    ap.add_argument("--wheel-version", required=True)
    args = ap.parse_args()
    if not args.tflite.exists():
        raise SystemExit(f"{args.tflite}: tflite model not found")
    dst = args.out_dir / "blazepose_detector.onnx"
    with tempfile.TemporaryDirectory() as tmp:
        dense = Path(tmp) / "dense.tflite"
        n_sparse = densify(args.tflite, dense)
        for name, d in sorted(compare(args.tflite, dense, run_tflite).items()):
            print(f"    densified tflite {name}: max |dense - original| = {d:.3g}")
        a, b = Path(tmp) / "a.onnx", Path(tmp) / "b.onnx"
        for out in (a, b):
            raw = Path(tmp) / "raw.onnx"
            convert(dense, raw)
            canonical_names(raw, out)
        if a.read_bytes() != b.read_bytes():
            raise SystemExit(f"{args.tflite}: two conversions gave different ONNX bytes")
        print(f"detector: converted {args.tflite.name} ({n_sparse} sparse tensors densified, reproducible)")
        for name, d in sorted(compare(args.tflite, a, run_onnx).items()):
            print(f"    {name}: max |onnx - tflite| = {d:.3g} (tolerance {TOLERANCE[name]})")
        args.out_dir.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(a, dst)
    write_notice(args.out_dir / "NOTICE", notice_block(args.tflite, dst, args.wheel_version, n_sparse))
    print(f"detector: wrote {dst} sha256 {sha256(dst)}; NOTICE updated")


if __name__ == "__main__":
    main()

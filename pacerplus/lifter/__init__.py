"""The 2D -> 3D pose lifter (issue 28 item 5; docs/lifter.md): a temporal network that maps a window
of 2D keypoints with confidences to the centre frame's 24-joint pose, trained on the motion library
seen through random virtual cameras.

`geometry` (frames, input normalisation, 6D rotations), `config` (the typed training config),
`data` (motion bank, synthetic windows), `net` (torch model), `train`, `export` (ONNX), `runtime`
(onnxruntime wrapper `Lifter`, `lift_keypoints`; no torch), `targets` (pose3d-facing world vectors).
"""

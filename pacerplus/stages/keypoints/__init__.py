"""The keypoints stage: per pedestrian, 2D keypoints with per-joint confidence from an ONNX model."""

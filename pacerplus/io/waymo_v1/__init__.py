"""Waymo Open Dataset v1 (perception, TFRecord of `Frame` messages): read without TensorFlow, convert to v2.

`tfrecord` frames and checks the records, `frame_pb2` (generated from frame.proto) parses them,
`decode` turns frames into v2 component rows, `convert` writes a v2 log from v1 files, `detect`
tells the two formats apart and gives the v2 path the pipeline reads; `encode` writes v1 files
from v2 logs (tests, benchmarks).
"""

"""Small valid Waymo v1 TFRecord files for tests: `write_test_log`'s v2 segment written as v1."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from pacerplus.io.waymo.testing import TestLog, write_test_log
from pacerplus.io.waymo_v1.encode import write_v1_segment


def write_test_tfrecord(path: str | Path, **log_args: Any) -> TestLog:
    """Write `write_test_log(**log_args)`'s segment as the v1 file `path`; the TestLog's root is gone after."""
    with tempfile.TemporaryDirectory(prefix="pacerplus-v1-test-") as tmp:
        log = write_test_log(tmp, **log_args)
        write_v1_segment(tmp, log.segment, path)
    return log

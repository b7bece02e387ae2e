"""The pose3d stage: per pedestrian, a 30 Hz world-frame reference motion from 3D keypoints.

`camera` turns model-frame landmarks into world vectors, `ik` fits the skeleton's rotations,
`placement` puts the root on the box track with the feet on the ground, `stage` runs it.
"""

from pacerplus.stages.pose3d.stage import run

PER_PEDESTRIAN = True

__all__ = ["PER_PEDESTRIAN", "run"]

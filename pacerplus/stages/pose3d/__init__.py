"""The pose3d stage: per pedestrian, a 30 Hz world-frame reference motion from 3D keypoints
(docs/stages/pose3d.md). `camera` turns model-frame landmarks into world vectors, `ik` fits the
skeleton's rotations, `placement` puts the root on the box track with the feet on the ground,
`stage` runs it."""

from pacerplus.core.catalogue import CAMERAS, EGO_POSES, HEIGHTGRID, KEYPOINTS, REFERENCE, TRACKS
from pacerplus.core.stage import StageDeclaration
from pacerplus.stages.pose3d.settings import Pose3DSettings

STAGE = StageDeclaration(
    name="pose3d",
    per_pedestrian=True,
    settings=Pose3DSettings,
    reads=(KEYPOINTS, HEIGHTGRID, TRACKS, EGO_POSES, CAMERAS),
    writes=(REFERENCE,),
    run="pacerplus.stages.pose3d.stage:run",
    mem_mb=1500,
    uses_threads=True,
)

"""The pose3d stage: per pedestrian, a 30 Hz world-frame reference motion from 3D keypoints
(docs/stages/pose3d.md). `camera` turns model-frame landmarks into world vectors, `ik` fits the
skeleton's rotations (over every camera view and the LiDAR returns on the body: `surface`), `placement`
puts the root on the box track with the feet on the ground, `confidence` is the LiDAR confidence
rule, `stage` runs it."""

from pacerplus.core.catalogue import CAMERAS, EGO_POSES, HEIGHTGRID, KEYPOINTS, PEDESTRIAN_POINTS, REFERENCE, TRACKS
from pacerplus.core.stage import StageDeclaration
from pacerplus.stages.pose3d.settings import Pose3DSettings

STAGE = StageDeclaration(
    name="pose3d",
    per_pedestrian=True,
    settings=Pose3DSettings,
    reads=(KEYPOINTS, HEIGHTGRID, PEDESTRIAN_POINTS, TRACKS, EGO_POSES, CAMERAS),
    writes=(REFERENCE,),
    run="pacerplus.stages.pose3d.stage:run",
    mem_mb=1500,
    uses_threads=True,
)

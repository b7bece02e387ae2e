"""The `masks` stage: a [T, 24] trust mask at 30 Hz per pedestrian from pose3d's per-joint confidences.

Rules, in this order (knobs in the `masks` config section, `settings.MasksSettings`):
1. Hysteresis per joint: trusted from confidence >= `threshold_on` until it drops below
   `threshold_off` (NaN confidence = 0).
2. Whole body: frames with at least `whole_body_fraction` of the joints trusted trust every joint.
3. Run lengths: untrusted gaps shorter than `fill_gap_frames` between trusted runs are filled,
   then trusted runs shorter than `min_run_frames` dropped.
4. Joints never seen (confidence never reaches `threshold_on`) get 0 everywhere.
5. Edits (`edits`, then the YAML list in `edits_file`), each ``{part: lower|upper|left_arm|
   right_arm|whole|<joint name>, action: force|drop, start: s, end: s}`` (seconds from the clip's
   first frame, null = open end): `force` sets the part to 1, `drop` to 0; later edits win.

Writes MASK (`mask [T,24] bool`, `t [T]`, metadata with provenance and the rules used) and
MASK_PNG (confidence and mask heat maps, joints x time). docs/stages/masks.md.
"""

from pacerplus.core.catalogue import MASK, MASK_PNG, REFERENCE
from pacerplus.core.stage import StageDeclaration
from pacerplus.stages.masks.settings import MaskEdit, MasksSettings

STAGE = StageDeclaration(
    name="masks",
    per_pedestrian=True,
    settings=MasksSettings,
    reads=(REFERENCE,),
    writes=(MASK, MASK_PNG),
    run="pacerplus.stages.masks.stage:run",
    mem_mb=500,
)

__all__ = ["STAGE", "MaskEdit", "MasksSettings"]

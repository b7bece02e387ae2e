"""The `simulate` stage: per pedestrian, a MuJoCo humanoid tracks the (masked) reference on the terrain.

Variants (config `simulate.variants`):
- `masked` (ours): tracks joints with mask = 1 plus the root trajectory; mask-0 joints follow the
  infill prior (`prior.py`) only through their PD targets and a small cost weight;
- `full`: tracks the whole reference (mask all ones), no infill.
The configured controller (a plug-in of `controllers/`) runs inside the beam search (`search.py`,
`runner.simulate`), or, for `policy`, drives alone (`runner.simulate_policy`). Writes SIM per
variant (docs/INTERFACES.md) with the physics timestep and the controller / search settings in its
metadata. docs/stages/simulate.md.

Physics honesty: every frame outside `reset_frames` (metadata; their full physics states in the
`reset_state` array) follows from the one before by plain MuJoCo steps under that frame's `ctrl`
(the PD targets, held over the frame; with `target_ramp` they move on within it); `external_force`
is the largest |xfrc_applied| / |qfrc_applied| read on the live stepping data (the stage refuses
anything but 0). tests/test_simulate_replay.py replays a result that way.
"""

from pacerplus.core.catalogue import HEIGHTGRID, MASK, REFERENCE, SIM
from pacerplus.core.stage import StageDeclaration
from pacerplus.stages.simulate.settings import SimulateSettings

STAGE = StageDeclaration(
    name="simulate",
    per_pedestrian=True,
    settings=SimulateSettings,
    reads=(REFERENCE, MASK, HEIGHTGRID),
    writes=(SIM,),
    run="pacerplus.stages.simulate.stage:run",
    preflight="pacerplus.stages.simulate.budget:check",
    mem_mb=2000,
    uses_threads=True,
)

__all__ = ["STAGE", "SimulateSettings"]

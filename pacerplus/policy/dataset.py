"""Training rows from teacher shards: observations and actions built from the stored raw physics.

`shard_rows(path, section)` rebuilds the item's target from the shard's reference arrays and
returns, for every labelled row (clean path and branches), the observation, the action (the
label as an offset from the nominal targets) and what the row is. Rows that are not teacher
labels (fall recovery) are left out; `label_ok` and `setting` let a fit weight or drop the rest.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from pacerplus.stages.simulate.policy.actions import action_from_ctrl, action_lead, nominal_ctrl
from pacerplus.policy.corpus import reference_from_arrays
from pacerplus.stages.simulate.policy.observations import body_state, observe, reference_frames, terrain_ground
from pacerplus.policy.shards import read_shard
from pacerplus.policy.teacher import build_teacher


@dataclass
class Rows:
    obs: np.ndarray  # [N, OBS_DIM] float32, unnormalised
    action: np.ndarray  # [N, 69] float32
    branch: np.ndarray  # [N] bool: a branch row (else the clean path)
    label_ok: np.ndarray  # [N] bool: the label's search got through (clean rows: True)
    setting: np.ndarray  # [N] int8: which setting's search gave the label (0 = main)
    frame: np.ndarray  # [N] reference frame
    item_id: str = ""


def shard_rows(path: Path, section: dict[str, Any]) -> Rows:
    """The labelled rows of one shard (`section`: the teacher's simulate section, `collect.teacher_section`)."""
    a, meta = read_shard(path)
    ref = reference_from_arrays(a["ref_root_pos"], a["ref_local_quat"], a["ref_mask"], meta["item"]["terrain"])
    teacher = build_teacher(ref, section)
    sim, target = teacher.main.sim, teacher.target
    lead = action_lead(sim, section)
    k0 = int(meta["start_frame"])
    keep = ~a["clean_fall"].astype(bool)
    n_clean = len(a["clean_ctrl"])
    states = np.concatenate([a["clean_state"][:n_clean][keep], a["branch_state"]])
    labels = np.concatenate([a["clean_ctrl"][keep], a["branch_label"]])
    frames = np.concatenate([k0 + np.flatnonzero(keep), a["branch_frame"]]).astype(int)
    nominal = nominal_ctrl(target, frames, lead)
    obs = observe(body_state(sim, states, mujoco.MjData(sim.model)), reference_frames(target, frames, nominal),
                  terrain_ground(teacher.terrain)) if len(states) else np.zeros((0, 0))
    nb = len(a["branch_label"])
    return Rows(obs.astype(np.float32), action_from_ctrl(labels, nominal).astype(np.float32),
                np.r_[np.zeros(int(keep.sum()), bool), np.ones(nb, bool)],
                np.r_[np.ones(int(keep.sum()), bool), a["branch_label_ok"].astype(bool)],
                np.r_[a["clean_setting"][keep], np.zeros(nb, np.int8)].astype(np.int8), frames, str(meta["item"]["item_id"]))

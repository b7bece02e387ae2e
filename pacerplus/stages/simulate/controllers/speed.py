"""Controller `speed`: reference PD with pace feedback, realised only through hinge targets (SIMBICON-like).

The feedback machinery: eight signals in the reference heading frame (pelvis tilt forward / left
against the reference's, tilt rate, root position error and root velocity error, forward / left)
map through a gain matrix onto six target corrections: the stance hip, the swing hip and the stance
ankle, pitch (y hinge) and roll (x hinge) each, weighted by the goal's reference foot contacts
(stance = 1, swing = 0). No force is applied to any body: only the PD targets change. The tuned
gains come from a cross-entropy search of closed-loop survival on procedural walks (git history);
`speed` uses their velocity column alone.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pacerplus.core.rotations import up_axis, yaw_of
from pacerplus.body.skeleton import SKELETON
from pacerplus.stages.simulate.interface import Goal, Observation, pd_targets

# rows: stance hip, swing hip, stance ankle; columns: tilt, tilt rate, position error, velocity error
TUNED_SAGITTAL = ((-0.065, 0.743, -0.573, -0.359), (-0.222, -0.625, 1.66, 0.583), (-0.811, 1.201, -0.818, 0.598))
TUNED_LATERAL = ((0.295, -1.203, 0.09, 0.707), (0.125, 1.269, 0.345, 1.403), (0.674, -0.018, 0.753, 0.671))


OUTPUTS = ("stance_hip", "swing_hip", "stance_ankle")  # the gain rows: which targets a correction moves


def _hinge(joint: str, axis: int) -> int:
    return 3 * (SKELETON.index(joint) - 1) + axis


@dataclass(frozen=True)
class BalanceGains:
    sagittal: tuple = field(default=TUNED_SAGITTAL)  # [3 outputs, 4 signals] onto the y (pitch) hinges
    lateral: tuple = field(default=TUNED_LATERAL)  # [3 outputs, 4 signals] onto the x (roll) hinges
    limit: float = 0.6  # clip of every correction (rad)

    def only(self, signals: tuple[int, ...], scale: float = 1.0, outputs: tuple[str, ...] = OUTPUTS) -> "BalanceGains":
        """These gains with every signal column but `signals` (0 tilt, 1 tilt rate, 2 position error,
        3 velocity error) and every output row but `outputs` (names in OUTPUTS) zeroed, the rest
        multiplied by `scale`."""
        unknown = set(outputs) - set(OUTPUTS)
        if unknown:
            raise ValueError(f"unknown feedback outputs {sorted(unknown)}; known: {list(OUTPUTS)}")
        keep = np.isin(np.arange(4), signals)[None] * np.isin(OUTPUTS, outputs)[:, None] * scale
        sag, lat = np.asarray(self.sagittal) * keep, np.asarray(self.lateral) * keep
        return BalanceGains(tuple(map(tuple, sag)), tuple(map(tuple, lat)), self.limit)


class TunedFeedback:
    """The reference PD plus the gains' corrections (not a controller of its own: `SpeedPD` builds on it)."""

    def __init__(self, gains: BalanceGains | None = None):
        self.g = gains or BalanceGains()
        self._sag = np.asarray(self.g.sagittal, float)
        self._lat = np.asarray(self.g.lateral, float)

    def signals(self, obs: Observation, goal: Goal) -> tuple[np.ndarray, np.ndarray]:
        """Sagittal and lateral signals [B, 4] each: tilt, tilt rate, position error, velocity error."""
        yaw = yaw_of(goal.root_quat)
        c, s = np.cos(yaw), np.sin(yaw)
        d_up = up_axis(obs.qpos[:, 3:7]) - up_axis(goal.root_quat[None])
        w = obs.qvel[:, 3:6]  # pelvis angular velocity (local frame)
        dp = obs.qpos[:, :2] - goal.root_pos[None, :2]
        dv = obs.qvel[:, :2] - goal.root_vel[None, :2]
        sag = np.stack([c * d_up[:, 0] + s * d_up[:, 1], w[:, 1], c * dp[:, 0] + s * dp[:, 1], c * dv[:, 0] + s * dv[:, 1]], axis=1)
        lat = np.stack([-s * d_up[:, 0] + c * d_up[:, 1], -w[:, 0], -s * dp[:, 0] + c * dp[:, 1], -s * dv[:, 0] + c * dv[:, 1]], axis=1)
        return sag, lat

    def act(self, obs: Observation, goal: Goal) -> np.ndarray:
        return pd_targets(obs, goal, self.corrections(obs, goal))

    def corrections(self, obs: Observation, goal: Goal) -> np.ndarray:
        """[B, 69] the feedback's changes to the nominal hinge targets."""
        out = np.zeros((obs.batch, goal.hinge_ref.shape[0]))
        sag, lat = self.signals(obs, goal)
        lim = self.g.limit
        pitch = np.clip(_apply(self._sag, sag), -lim, lim)  # [B, 3]
        roll = np.clip(_apply(self._lat, lat), -lim, lim)
        contact = np.clip(goal.foot_contact, 0.0, 1.0)
        for i, side in enumerate(("L", "R")):
            stance = contact[i]
            swing = 1.0 - stance
            hip_y, hip_x = _hinge(f"{side}_Hip", 1), _hinge(f"{side}_Hip", 0)
            ank_y, ank_x = _hinge(f"{side}_Ankle", 1), _hinge(f"{side}_Ankle", 0)
            out[:, hip_y] += stance * pitch[:, 0] + swing * pitch[:, 1]
            out[:, hip_x] += stance * roll[:, 0] + swing * roll[:, 1]
            out[:, ank_y] += stance * pitch[:, 2]
            out[:, ank_x] += stance * roll[:, 2]
        return out


class SpeedPD(TunedFeedback):
    """Reference PD with pace feedback for running, faded in with the reference's speed (0 up to
    `speeds[0]`, full from `speeds[1]`, m/s). Two terms, in the reference heading frame:

    - foot placement: the tuned gains' velocity-error column, x `scale`, on the `outputs` rows
      (default the swing hip alone, as in Raibert's and SIMBICON's speed control), fed the velocity
      error plus `position_rate` (1/s) x the root position error, so a lag is made up, not held;
    - push-off: `stance_ankle_position` (rad per m) x the forward position error on the stance
      ankle's pitch hinge (a body behind its reference pushes off harder).

    On the 2.5 m/s run the plain PD inside the search falls behind by ~0.3-0.7 m/s (late-stance
    braking). Velocity feedback alone held the pace but not the place (the lag settled at
    0.25-0.55 m, seed to seed); with the position terms it stays near 0.1 m. Velocity feedback on
    the stance hip and ankle held it too but slid the planted foot (FS 17.6 vs 9.3 mm/frame). At
    walking speeds it is the plain PD, exactly: there the instantaneous pelvis velocity swings
    within each stride and the feedback tripled the foot sliding.
    """

    name = "speed"
    VELOCITY = 3  # signal column of the velocity error
    POSITION = 2  # signal column of the position error
    STANCE_ANKLE = OUTPUTS.index("stance_ankle")

    def __init__(self, scale: float = 4.0, speeds: tuple[float, float] = (1.8, 2.2), outputs: tuple[str, ...] = ("swing_hip",),
                 position_rate: float = 0.0, stance_ankle_position: float = 0.0):
        super().__init__(BalanceGains().only((self.VELOCITY,), scale, outputs))
        self.speeds = speeds
        self.position_rate = float(position_rate)
        self._sag[self.STANCE_ANKLE, self.POSITION] = float(stance_ankle_position)

    def signals(self, obs: Observation, goal: Goal) -> tuple[np.ndarray, np.ndarray]:
        """The feedback signals with `position_rate` x the position error added to the velocity error."""
        sag, lat = super().signals(obs, goal)
        if self.position_rate:
            sag[:, self.VELOCITY] += self.position_rate * sag[:, self.POSITION]
            lat[:, self.VELOCITY] += self.position_rate * lat[:, self.POSITION]
        return sag, lat

    def weight(self, goal: Goal) -> float:
        """0..1 share of the feedback at this goal's reference speed."""
        v = float(np.linalg.norm(goal.root_vel[:2]))
        lo, hi = self.speeds
        return float(np.clip((v - lo) / max(hi - lo, 1e-9), 0.0, 1.0))

    def act(self, obs: Observation, goal: Goal) -> np.ndarray:
        w = self.weight(goal)
        return pd_targets(obs, goal, None if w == 0.0 else w * self.corrections(obs, goal))


def _apply(gain: np.ndarray, signal: np.ndarray) -> np.ndarray:
    """[B, 3] corrections from signals [B, 4] and gains [3, 4] (shared) or [B, 3, 4] (per row)."""
    if gain.ndim == 2:
        return signal @ gain.T
    return np.einsum("bi,bji->bj", signal, gain)

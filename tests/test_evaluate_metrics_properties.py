"""Metric definitions at their edges (FS counts horizontal displacement only; contact exactly at the
contact height) and invariances that hold for any motion (hypothesis)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from pacerplus.stages.evaluate import metrics as m


def _planted(T: int, dz: np.ndarray, dxy: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    """[T, 1, 3] one foot point at ground level + dz[t], moving dxy per frame horizontally."""
    pts = np.zeros((T, 1, 3))
    pts[:, 0, 0] = dxy[0] * np.arange(T)
    pts[:, 0, 1] = dxy[1] * np.arange(T)
    pts[:, 0, 2] = dz
    return pts


def test_fs_ignores_a_planted_foot_moving_vertically() -> None:
    """A foot rocking up and down by 15 mm inside the 20 mm contact band, in place: no sliding."""
    dz = np.array([0.0, 0.015, 0.0, 0.015, 0.005, 0.0, 0.012, 0.0])
    assert m.foot_sliding(_planted(8, dz), np.zeros((8, 1))) == 0.0


def test_fs_is_the_horizontal_step_only_while_the_foot_moves_vertically_too() -> None:
    """3 mm + 4 mm per frame horizontally (5 mm) while bobbing 15 mm: FS is 5 mm/frame, not the 3D step."""
    dz = np.tile([0.0, 0.015], 5)
    fs = m.foot_sliding(_planted(10, dz, (0.003, 0.004)), np.zeros((10, 1)))
    assert fs == pytest.approx(0.005, abs=1e-12)


def test_contact_exactly_at_the_contact_height_counts_just_above_does_not() -> None:
    ground = np.zeros((4, 1))  # (on raised terrain z - ground rounds: 1.02 - 1.0 > 0.02)
    at = _planted(4, np.full(4, m.CONTACT_HEIGHT), (0.01, 0.0))
    assert m.foot_sliding(at, ground) == pytest.approx(0.01)
    above = _planted(4, np.full(4, np.nextafter(m.CONTACT_HEIGHT, 1.0)), (0.01, 0.0))
    assert np.isnan(m.foot_sliding(above, ground))  # no contact step: NaN, not 0
    raised = _planted(4, 1.25 + np.full(4, 0.019), (0.01, 0.0))
    assert m.foot_sliding(raised, ground + 1.25) == pytest.approx(0.01)  # measured from the terrain, not z = 0


def test_fs_counts_only_steps_with_contact_at_both_frames() -> None:
    dz = np.array([0.0, 0.0, 0.05, 0.0, 0.0])  # lifted at frame 2: steps 1-2 and 2-3 are not contact steps
    fs = m.foot_sliding(_planted(5, dz, (0.01, 0.0)), np.zeros((5, 1)))
    assert fs == pytest.approx(0.01)
    pts = _planted(5, dz)
    pts[3:, 0, 0] = 0.5  # the foot lands 50 cm further on: that is a step, not a slide
    assert m.foot_sliding(pts, np.zeros((5, 1))) == 0.0


def test_fall_frames_at_exactly_the_fall_height_is_not_a_fall() -> None:
    h = np.array([0.9, m.FALL_HEIGHT, np.nextafter(m.FALL_HEIGHT, 0.0), 0.9])
    assert m.fall_frames(h).tolist() == [False, False, True, False]
    assert m.fall_frames(h, declared=np.array([1, 0, 0, 0], bool)).tolist() == [True, False, True, False]


# -- invariances, for any motion -------------------------------------------------------------------

FINITE = st.floats(-2.0, 2.0, width=32)
MOTION = arrays(np.float64, st.tuples(st.integers(4, 12), st.just(24), st.just(3)), elements=FINITE)
VEC = arrays(np.float64, (3,), elements=FINITE)


@settings(max_examples=40, deadline=None, database=None)
@given(MOTION, MOTION, VEC)
def test_errors_under_a_common_translation(pred: np.ndarray, ref: np.ndarray, shift: np.ndarray) -> None:
    n = min(len(pred), len(ref))
    pred, ref = pred[:n], ref[:n]
    for f in (m.g_mpjpe, m.mpjpe, m.velocity_error, m.accel_error):
        assert f(pred + shift, ref + shift) == pytest.approx(f(pred, ref), abs=1e-9)
    # moving only the prediction: root-relative errors and differences do not see it, G-MPJPE does
    assert m.mpjpe(pred + shift, pred) == pytest.approx(0.0, abs=1e-9)
    assert m.velocity_error(pred + shift, pred) == pytest.approx(0.0, abs=1e-9)
    assert m.g_mpjpe(pred + shift, pred) == pytest.approx(float(np.linalg.norm(shift)), abs=1e-9)


@settings(max_examples=40, deadline=None, database=None)
@given(MOTION, VEC)
def test_jitter_and_accel_ignore_a_constant_velocity_drift(pred: np.ndarray, velocity: np.ndarray) -> None:
    drift = pred + np.arange(len(pred))[:, None, None] * velocity
    assert m.jitter(drift) == pytest.approx(m.jitter(pred), abs=1e-9)
    assert m.accel_error(drift, pred) == pytest.approx(0.0, abs=1e-9)
    assert m.velocity_error(drift, pred) == pytest.approx(float(np.linalg.norm(velocity)), abs=1e-9)


@settings(max_examples=25, deadline=None, database=None)
@given(st.integers(0, 10_000), st.floats(0.5, 2.0), VEC)
def test_pa_mpjpe_ignores_any_similarity_of_the_prediction(seed: int, scale: float, shift: np.ndarray) -> None:
    rng = np.random.default_rng(seed)
    ref = rng.normal(scale=0.4, size=(3, 24, 3))
    pred = ref + rng.normal(scale=0.02, size=ref.shape)  # a shape error PA must keep
    rot = Rotation.from_rotvec(rng.normal(size=3))
    moved = scale * rot.apply(pred.reshape(-1, 3)).reshape(pred.shape) + shift
    assert m.pa_mpjpe(moved, ref) == pytest.approx(m.pa_mpjpe(pred, ref), rel=1e-6, abs=1e-9)
    assert m.pa_mpjpe(pred, ref) > 0.0


# dyadic values (multiples of 1/1024 m, lifts of 1/8 m): sums are exact, so no foot crosses the contact
# band by rounding alone
DYADIC = st.integers(-64, 64).map(lambda i: i / 1024)


@settings(max_examples=40, deadline=None, database=None)
@given(arrays(np.float64, st.tuples(st.integers(3, 10), st.just(4), st.just(3)), elements=DYADIC),
       st.integers(-40, 40).map(lambda i: i / 8), st.tuples(DYADIC, DYADIC))
def test_foot_metrics_move_with_the_terrain(feet: np.ndarray, lift: float, shift_xy: tuple[float, float]) -> None:
    """Raising terrain and feet together, or sliding both sideways, changes no foot metric."""
    ground = np.zeros(feet.shape[:2])
    moved = feet + np.array([shift_xy[0], shift_xy[1], lift])
    np.testing.assert_array_equal(m.foot_contact(feet, ground), m.foot_contact(moved, ground + lift))
    for f in (m.foot_sliding, m.foot_penetration):
        a, b = f(feet, ground), f(moved, ground + lift)
        assert (np.isnan(a) and np.isnan(b)) or b == pytest.approx(a, abs=1e-9)

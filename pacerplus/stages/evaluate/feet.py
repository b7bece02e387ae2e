"""Re-export of the ground floor's foot geometry (pacerplus.body.feet) until evaluate imports it from there."""

from pacerplus.body.feet import FOOT_INDEX, FOOT_JOINTS, foot_boxes, foot_points, foot_points_and_ground

__all__ = ["FOOT_INDEX", "FOOT_JOINTS", "foot_boxes", "foot_points", "foot_points_and_ground"]

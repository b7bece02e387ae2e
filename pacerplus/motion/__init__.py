"""Motion clips on the 24-joint skeleton: the clip type, loaders, writers and generators."""

from pacerplus.motion.clip import MotionClip

__all__ = ["MotionClip"]

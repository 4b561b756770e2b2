"""Pinhole camera model shared by the renderer and the vision pipeline."""

from wheatnav.camera.model import CameraModel, Pose2D

__all__ = ["CameraModel", "Pose2D"]

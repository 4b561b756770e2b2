"""wheatnav.vision: standing-wheat segmentation (HSV cut planes, vertical stalks) and crop observation."""

from wheatnav.vision.observe import (
    STAGE_NAMES,
    CropObservation,
    column_extents,
    fit_edge,
    observation_from_mask,
    observe,
    segment,
)
from wheatnav.vision.profile import (
    ColourParams,
    GeometryParams,
    LineParams,
    Profile,
    ProfileError,
    RegionParams,
    load_profile,
    profile_from_dict,
    profile_to_dict,
)
from wheatnav.vision.tracker import TrackerParams, VisionTracker

__all__ = [
    "STAGE_NAMES", "CropObservation", "column_extents", "fit_edge", "observation_from_mask",
    "observe", "segment", "ColourParams", "GeometryParams", "LineParams", "Profile", "ProfileError",
    "RegionParams", "load_profile", "profile_from_dict", "profile_to_dict", "TrackerParams",
    "VisionTracker",
]

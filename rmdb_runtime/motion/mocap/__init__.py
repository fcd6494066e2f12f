"""Motion-capture input: BVH, Kinect CSV and C3D readers, skeleton maps, registration.

Thesis 3.3.2, 4.1.4, appendix A: readers for BVH, Kinect skeleton CSV
and C3D into one `MarkerSequence`, skeleton mappings onto the robot's marker set, resampling and
gap handling, and the top-view rigid registration of appendix A."""

from .marker_sequence import MarkerSequence
from .load import load_capture, load_directory, parse_source

__all__ = ["MarkerSequence", "load_capture", "load_directory", "parse_source"]

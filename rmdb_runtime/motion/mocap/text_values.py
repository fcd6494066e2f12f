"""Number parsing shared by the text capture readers (BVH, Kinect CSV)."""

from __future__ import annotations


def first_non_number(parts: list[str]) -> str | None:
    """The first field that does not parse as a float (for the error message), or None."""
    for p in parts:
        try:
            float(p)
        except ValueError:
            return p
    return None

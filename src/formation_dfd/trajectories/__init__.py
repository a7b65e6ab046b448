"""Reference trajectories of the leader (paper Sec. IV): constant-speed planar polylines."""

from formation_dfd.trajectories.path import (
    FULL_SEARCH_MAX_SEGMENTS,
    PROJECTION_HALF_WINDOW,
    PlanarPath,
    circle,
    circle_chord_error,
    lead_in_arc,
    project_onto_path,
    reference,
    reference_point,
    square,
    waypoints,
)

__all__ = [
    "FULL_SEARCH_MAX_SEGMENTS",
    "PROJECTION_HALF_WINDOW",
    "PlanarPath",
    "circle",
    "circle_chord_error",
    "lead_in_arc",
    "project_onto_path",
    "reference",
    "reference_point",
    "square",
    "waypoints",
]

"""3D-printing toolpaths: G-code → placed, timed Cartesian path → joint reference; contour error.

======================  ==========================================================================
module                  job
======================  ==========================================================================
``printing.gcode``      read G-code into a :class:`Toolpath` (bed frame, metres) and a report
``printing.placement``  place the bed frame in the robot frame; check reachability by line
``printing.timing``     time the path (feedrates, acceleration, junction speeds) →
                        :class:`TimedPath`; :func:`joint_reference` → (t, q_d) by inverse
                        kinematics
``printing.contour``    distance from actual tip positions to the commanded polyline
``printing.job``        a file + selection → placed, timed :class:`PrintJob` with its exact
                        joint reference and start state; contour statistics per layer
======================  ==========================================================================
"""

from cyltrack.printing.contour import ContourError, contour_error
from cyltrack.printing.gcode import (
    GcodeError,
    GcodeReport,
    GcodeWarning,
    MachineLimits,
    Toolpath,
    arc_centre_from_radius,
    arc_points,
    parse_gcode,
    read_gcode,
)
from cyltrack.printing.job import (
    PrintJob,
    Selection,
    ToolpathReference,
    contour_rows,
    contour_statistics,
    parse_layers,
    parse_window,
    prepare_job,
)
from cyltrack.printing.placement import (
    Placement,
    UnreachablePathError,
    check_path_reachable,
    default_placement,
    place,
)
from cyltrack.printing.timing import Profile, TimedPath, joint_reference, time_parameterise

__all__ = [
    "ContourError",
    "GcodeError",
    "GcodeReport",
    "GcodeWarning",
    "MachineLimits",
    "Placement",
    "PrintJob",
    "Profile",
    "Selection",
    "TimedPath",
    "Toolpath",
    "ToolpathReference",
    "UnreachablePathError",
    "arc_centre_from_radius",
    "arc_points",
    "check_path_reachable",
    "contour_error",
    "contour_rows",
    "contour_statistics",
    "default_placement",
    "joint_reference",
    "parse_gcode",
    "parse_layers",
    "parse_window",
    "place",
    "prepare_job",
    "read_gcode",
    "time_parameterise",
]

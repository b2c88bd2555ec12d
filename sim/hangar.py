"""The hangar geofence: the virtual hall the airship flies in (DESIGN.md §5).

NED, m: the floor is z = 0 (the start pose hovers 5 m above it at z = -5), the
walls stand at |x|, |y| = ``HANGAR_HALF_WIDTH_M`` and the ceiling at z =
-``HANGAR_HEIGHT_M``, 5 m beyond the farthest waypoint a task may ask for
(``sim.tasks.MAX_WAYPOINT_M``), so every box of a valid task lies inside. A
flight whose centre of volume leaves it ends there (``TaskRun.left_hangar_s``).
"""

from __future__ import annotations

from typing import Any

HANGAR_HALF_WIDTH_M = 55.0  #: m, walls at x, y = ±55
HANGAR_HEIGHT_M = 55.0  #: m, ceiling at z = -55 (floor at z = 0)


def inside_hangar(x: Any, y: Any, z: Any) -> Any:
    """True while (x, y, z) (NED, m) is inside the hangar's walls, floor and ceiling;
    floats give a bool, arrays an array of them."""
    return (
        (abs(x) <= HANGAR_HALF_WIDTH_M)
        & (abs(y) <= HANGAR_HALF_WIDTH_M)
        & (-HANGAR_HEIGHT_M <= z)
        & (z <= 0.0)
    )

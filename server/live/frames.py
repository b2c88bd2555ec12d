"""The ONE conversion from the simulator's NED frames to the viser scene (DESIGN.md §2).

The simulator works in NED (x north/forward of the start pose, y east, z
down) with body axes x forward, y right, z down (FRD) and 3-2-1 Euler angles
(ψ, θ, φ), Eq. (5.13). The viser scene is Z-up: scene = (x, −y, −z) of NED,
i.e. a rotation by π about the x axis, C = diag(1, −1, −1). Scene meshes are
modelled in the body's FLU axes (x forward, y left, z up) = C · FRD, so a
body rotation R (FRD → NED) appears in the scene as C R C. For a unit
quaternion (w, x, y, z) that conjugation is (w, x, −y, −z).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from sim.flight_data import euler_to_quaternion
from sim.hangar import HANGAR_HALF_WIDTH_M

Quaternion = tuple[float, float, float, float]


def _c(x: float, y: float, z: float) -> tuple[float, float, float]:
    """C = diag(1, −1, −1): NED → scene, and body FRD → FLU."""
    return (x, -y, -z)


def ned_to_scene_position(x: float, y: float, z: float) -> npt.NDArray[np.float64]:
    """NED position, m → scene (Z-up) position, m."""
    return np.array(_c(x, y, z), dtype=np.float64)


def frd_to_flu(v: tuple[float, float, float]) -> tuple[float, float, float]:
    """A body vector in FRD (the simulator's body axes) → the scene body's FLU axes."""
    return _c(*v)


def frd_rotation_to_flu(wxyz: Quaternion) -> Quaternion:
    """A rotation about body FRD axes (w, x, y, z) → the same rotation in FLU, C R C."""
    w, x, y, z = wxyz
    return (w, x, -y, -z)


def ned_to_scene_pose(
    x: float, y: float, z: float, phi: float, theta: float, psi: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """NED pose (m, rad; 3-2-1 Euler) → scene (position m, wxyz of the FLU body)."""
    qx, qy, qz, w = euler_to_quaternion(phi, theta, psi)  # body → NED, Eq. (5.13)
    return ned_to_scene_position(x, y, z), np.array(
        frd_rotation_to_flu((w, qx, qy, qz)), dtype=np.float64
    )


#: hangar floor size, m: the geofence's (``sim.hangar``; the motion-capture area is
#: 16 ft × 16 ft, Ch. 5.2, the virtual hangar is larger so every waypoint a task may name
#: fits); drawn by the viser scene and by the recordings' /scene
HANGAR_SIZE_M = 2 * HANGAR_HALF_WIDTH_M

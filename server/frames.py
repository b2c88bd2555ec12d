"""The ONE conversion from the simulator's NED frames to the viser scene (DESIGN.md §2).

The simulator works in NED (x north/forward of the start pose, y east, z
down) with body axes x forward, y right, z down and 3-2-1 Euler angles
(ψ, θ, φ), Eq. (5.13). The viser scene is Z-up: scene = (x, −y, −z) of NED,
i.e. a rotation by π about the x axis, C = diag(1, −1, −1). Scene meshes are
modelled in the body's FLU axes (x forward, y left, z up) = C · FRD, so a
body rotation R (FRD → NED) appears in the scene as C R C. For a unit
quaternion (w, x, y, z) that conjugation is (w, x, −y, −z).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from server.recording.writer import euler_to_quaternion


def ned_to_scene_position(x: float, y: float, z: float) -> npt.NDArray[np.float64]:
    """NED position, m → scene (Z-up) position, m."""
    return np.array([x, -y, -z], dtype=np.float64)


def ned_to_scene_pose(
    x: float, y: float, z: float, phi: float, theta: float, psi: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """NED pose (m, rad; 3-2-1 Euler) → scene (position m, wxyz of the FLU body)."""
    qx, qy, qz, w = euler_to_quaternion(phi, theta, psi)  # body → NED, Eq. (5.13)
    return ned_to_scene_position(x, y, z), np.array([w, qx, -qy, -qz], dtype=np.float64)


#: hangar floor size, m (the motion-capture area is 16 ft × 16 ft, Ch. 5.2,
#: the virtual hangar is larger so the waypoints of Ch. 6.1.2 fit); drawn by the viser
#: scene and by the recordings' /scene
HANGAR_SIZE_M = 30.0

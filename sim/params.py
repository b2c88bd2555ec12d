"""AirshipParams: every number of the MAE Blimp model, in one frozen dataclass.

The values of Table 5.1 (Daskiran 2016, Ch. 5.2) are taken exactly; every
other value is chosen plausibly for an indoor RC blimp and its reason is
written next to it. Derived quantities (weight, the centre-of-mass offset that
gives the rest pitch theta_e, the 6x6 rigid-body mass matrix) are properties,
computed here and nowhere else.

Frames (DESIGN.md §2): inertial NED; body x forward, y right, z down. Unlike
the dissertation, whose body-frame origin is the envelope's nose tip (Fig. 5.2),
the body origin here is the centre of buoyancy (CB): buoyancy then has no
moment, and ``rho_CM`` is the small CB → CM vector of Eqs. (5.12), (5.14).
The inertia of Table 5.1 is taken about this origin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from sim.rc import STICK_CENTRE_US, STICK_MAX_US, STICK_MIN_US


@dataclass(frozen=True)
class AirshipParams:
    """MAE Blimp parameters (SI units; body frame origin at the centre of buoyancy).

    Table 5.1 values: ``c_u … c_r``, ``I_xx … I_xz``, ``theta_e``.
    """

    # --- Table 5.1 (exact) -------------------------------------------------
    c_u: float = 2.00  # kg/m, Table 5.1: surge drag, A_X = -c_u u |U_A|, Eq. (5.7)
    c_v: float = 11.28  # kg/m, Table 5.1: sway drag, Eq. (5.7)
    c_w: float = 10.75  # kg/m, Table 5.1: heave drag, Eq. (5.7)
    c_p: float = 0.19  # N m s, Table 5.1: roll damping, M_X = -c_p p, Eq. (5.8)
    c_q: float = 0.29  # N m s, Table 5.1: pitch damping, Eq. (5.8)
    c_r: float = 1.41  # N m s, Table 5.1: yaw damping, Eq. (5.8)
    I_xx: float = 1.41  # kg m^2, Table 5.1
    I_yy: float = 10.33  # kg m^2, Table 5.1
    I_zz: float = 9.08  # kg m^2, Table 5.1
    I_xz: float = 1.64  # kg m^2, Table 5.1 (product of inertia, enters as -I_xz)
    theta_e: float = math.radians(1.15)  # rad, Table 5.1: rest pitch (nose up)

    # --- mass, gravity, buoyancy --------------------------------------------
    m: float = 7.0  # kg: helium, envelope, gondola of a ~6.7 m^3 envelope (5 m x 1.6 m
    #               ellipsoid lifts ~6.9 kg); with it an ellipsoid gives I_yy ~ 9.5 kg m^2,
    #               close to Table 5.1
    g: float = 9.81  # m/s^2, standard gravity
    buoyancy_excess_N: float = 0.0  # N: buoyancy minus weight; > 0 rises. Default neutral,
    #                                 as in the natural-response tests of Ch. 5.2.2
    z_CM: float = 0.10  # m: CM below CB (gondola + batteries hang under the envelope);
    #                     gives a 7.7 s free pitch period and a 2.4 s roll period

    # --- geometry (body frame, origin at CB) --------------------------------
    length_m: float = 5.0  # m: envelope length (fits the 16 ft x 16 ft x 14 ft test area
    #                        diagonally, Ch. 5.2.2)
    diameter_m: float = 1.6  # m: envelope maximum diameter
    x_M: float = 0.30  # m: main (twin ducted) thrusters slightly ahead of CB, on the gondola
    z_M: float = 0.90  # m: below CB: hull radius 0.8 m + gondola
    x_T: float = -2.30  # m: tail thruster in the lower fin, near the stern (Fig. 5.2)
    z_T: float = 0.50  # m: lower fin, below the hull axis

    # --- wind (inertial NED, constant; Eq. 5.11) -----------------------------
    W_x: float = 0.0  # m/s, indoor: still air by default
    W_y: float = 0.0  # m/s
    W_z: float = 0.0  # m/s

    # --- main thrusters (twin, Ch. 5.2.1) -----------------------------------
    tau_M: float = 0.35  # s: first-order lag of motor + propeller (Fig. 5.8 trial-and-error
    #                      fit; small ducted fans spin up in a few tenths of a second)
    #: steady total thrust of both main thrusters (N) at the PWM points of
    #: ``main_table_us`` (Fig. 5.7 look-up table: dead below ~1100 µs, then convex).
    main_table_us: tuple[float, ...] = (
        1000.0,
        1100.0,
        1250.0,
        1400.0,
        1550.0,
        1700.0,
        1850.0,
        2000.0,
    )
    main_table_N: tuple[float, ...] = (0.0, 0.0, 0.04, 0.12, 0.24, 0.40, 0.58, 0.78)
    #                                    ~2 x 40 gf at full throttle: small indoor ducted fans

    # --- tilt servo ----------------------------------------------------------
    mu_min: float = math.radians(-90.0)  # rad: thrust straight down (mu < 0 pushes down)
    mu_max: float = math.radians(135.0)  # rad: the ducts cannot tilt a full 180° (Ch. 6.1.2):
    #                                      backward thrust always has an upward part
    mu_rate_max: float = math.radians(150.0)  # rad/s: hobby servo slowed by the tilt linkage
    tau_mu: float = 0.10  # s: servo position loop, below the rate limit

    # --- tail thruster (bidirectional, one ESC, Fig. 5.9) -------------------
    tau_T: float = 0.25  # s: first-order lag of the tail motor
    tau_T_brake: float = 0.05  # s: ESC braking when the direction reverses (Ch. 1.1)
    T_T_stopped_N: float = 0.002  # N: below this the tail motor counts as stopped
    tail_stop_s: float = 0.15  # s: the momentary full stop before the motor reverses (Ch. 1.1)
    #: rudder PWM (µs) → steady tail thrust (N). Rudder right (> 1500 µs) pushes the stern
    #: left (T_T < 0) so the nose yaws right (r > 0); the two sides differ (Fig. 5.9).
    tail_table_us: tuple[float, ...] = (
        1000.0,
        1150.0,
        1300.0,
        1440.0,
        1500.0,
        1560.0,
        1700.0,
        1850.0,
        2000.0,
    )
    tail_table_N: tuple[float, ...] = (0.18, 0.13, 0.06, 0.0, 0.0, 0.0, -0.08, -0.16, -0.22)

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            values = value if isinstance(value, tuple) else (value,)
            for v in values:
                if not math.isfinite(v):
                    raise ValueError(f"AirshipParams.{f.name} must be finite, got {v!r}")
        positive = (
            "m",
            "g",
            "I_xx",
            "I_yy",
            "I_zz",
            "tau_M",
            "tau_mu",
            "tau_T",
            "tau_T_brake",
            "mu_rate_max",
            "length_m",
            "diameter_m",
        )
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ValueError(f"AirshipParams.{name} must be > 0, got {getattr(self, name)}")
        for name in ("c_u", "c_v", "c_w", "c_p", "c_q", "c_r", "tail_stop_s", "T_T_stopped_N"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"AirshipParams.{name} must be >= 0, got {getattr(self, name)}")
        if self.z_CM <= 0.0:
            raise ValueError("AirshipParams.z_CM must be > 0 (CM below CB: a stable pendulum)")
        if not self.mu_min < 0.0 < self.mu_max:
            raise ValueError("AirshipParams: need mu_min < 0 < mu_max")
        self._check_table("main", self.main_table_us, self.main_table_N)
        self._check_table("tail", self.tail_table_us, self.tail_table_N)
        if min(self.main_table_N) != 0.0 or self.main_table_us[0] != STICK_MIN_US:
            raise ValueError(
                f"AirshipParams.main_table: {STICK_MIN_US} µs must give 0 N (throttle low)"
            )
        if any(b < a for a, b in zip(self.main_table_N[:-1], self.main_table_N[1:], strict=True)):
            raise ValueError("AirshipParams.main_table_N must be non-decreasing")
        if any(b > a for a, b in zip(self.tail_table_N[:-1], self.tail_table_N[1:], strict=True)):
            raise ValueError("AirshipParams.tail_table_N must be non-increasing")
        if STICK_CENTRE_US not in self.tail_table_us or self.tail_at_centre_N != 0.0:
            raise ValueError(
                f"AirshipParams.tail_table: {STICK_CENTRE_US} µs must give 0 N (rudder centred)"
            )
        if np.linalg.eigvalsh(self.inertia).min() <= self.m * self.z_CM**2:
            raise ValueError("AirshipParams: inertia not positive definite about the CM")

    @staticmethod
    def _check_table(name: str, us: tuple[float, ...], newton: tuple[float, ...]) -> None:
        if len(us) != len(newton) or len(us) < 2:
            raise ValueError(f"AirshipParams.{name}_table: µs and N need the same length >= 2")
        if any(b <= a for a, b in zip(us[:-1], us[1:], strict=True)):
            raise ValueError(f"AirshipParams.{name}_table_us must be strictly increasing")
        if us[0] != STICK_MIN_US or us[-1] != STICK_MAX_US:
            raise ValueError(
                f"AirshipParams.{name}_table_us must span the stick range "
                f"{STICK_MIN_US}..{STICK_MAX_US} µs"
            )

    # --- derived quantities ------------------------------------------------
    @property
    def tail_at_centre_N(self) -> float:
        """Tail thrust at the centred rudder (``STICK_CENTRE_US``); 0 by construction."""
        return float(np.interp(STICK_CENTRE_US, self.tail_table_us, self.tail_table_N))

    @property
    def weight_N(self) -> float:
        """W = m g (N)."""
        return self.m * self.g

    @property
    def buoyancy_N(self) -> float:
        """B = W + buoyancy excess (N), acting at the body origin (CB)."""
        return self.weight_N + self.buoyancy_excess_N

    @property
    def x_CM(self) -> float:
        """CM position along body x (m) that makes the rest pitch theta_e.

        At rest (phi = 0, no thrust) only the weight, at rho_CM = (x_CM, 0, z_CM),
        has a moment about the CB: M_Y = z_CM (-W sin theta) - x_CM W cos theta
        = 0, hence x_CM = -z_CM tan(theta_e): nose up needs the CM slightly aft.
        """
        return -self.z_CM * math.tan(self.theta_e)

    @property
    def rho_CM(self) -> tuple[float, float, float]:
        """CB → CM vector in the body frame (m), Eqs. (5.12), (5.14)."""
        return (self.x_CM, 0.0, self.z_CM)

    @property
    def rho_M(self) -> tuple[float, float, float]:
        """CB → main thrusters (m), Eq. (5.17)."""
        return (self.x_M, 0.0, self.z_M)

    @property
    def rho_T(self) -> tuple[float, float, float]:
        """CB → tail thruster (m), Eq. (5.17)."""
        return (self.x_T, 0.0, self.z_T)

    @property
    def wind(self) -> tuple[float, float, float]:
        """W in the inertial NED frame (m/s), Eq. (5.11)."""
        return (self.W_x, self.W_y, self.W_z)

    @property
    def inertia(self) -> np.ndarray:
        """I_B about the body origin (kg m^2), aircraft sign convention for I_xz."""
        return np.array(
            [[self.I_xx, 0.0, -self.I_xz], [0.0, self.I_yy, 0.0], [-self.I_xz, 0.0, self.I_zz]]
        )

    @property
    def mass_matrix(self) -> np.ndarray:
        """6x6 rigid-body mass matrix of Eqs. (5.12), (5.14) without added mass.

        [[m I, -m S×(rho)], [m S×(rho), I_B]] acting on (dU_A/dt, domega/dt), with
        S×(a) b = a × b (the dissertation's S is its transpose: S(a) b = b × a).
        """
        x, y, z = self.rho_CM
        cross = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
        M = np.zeros((6, 6))
        M[:3, :3] = self.m * np.eye(3)
        M[:3, 3:] = -self.m * cross
        M[3:, :3] = self.m * cross
        M[3:, 3:] = self.inertia
        return M

    @property
    def max_main_thrust_N(self) -> float:
        """Largest steady main thrust (N), at 2000 µs."""
        return max(self.main_table_N)

    @property
    def tail_thrust_range_N(self) -> tuple[float, float]:
        """(most negative, most positive) steady tail thrust (N)."""
        return (min(self.tail_table_N), max(self.tail_table_N))

"""The driveline reduced to two inertias on one compliance: what an anti-jerk controller is designed on.

Pettersson and Nielsen ("Gear shifting by engine control", IEEE TCST 8(3), 2000; "Active damping
of driveline resonances ...", 2003) design engine-based driveline damping on a two-inertia
model: the engine side and the vehicle side, joined by the driveline's compliance, with the
shuffle (surge) mode between them.  Here it is derived from the plant's parameter set, referred
to the wheels (G = overall ratio of the gear):

    J_1 = G^2 (I_p + I_t + I_g + n_s m_spring R^2)   engine side
    J_2 = I_c + 2 I_w                                vehicle side (I_c = M r_tyre^2)
    1/k = 1/(G^2 k_td) + 1/(G^2 k_ts) + 1/(2 k_ds) + 1/(2 k_tyre)   springs in series
    mu  = J_1 J_2 / (J_1 + J_2),  w_n = sqrt(k / mu)                 the shuffle mode

No ROS import; nothing here reads the kernel's packed parameters, only the parameter file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..model.parameters import Parameters


@dataclass(frozen=True)
class TwoInertiaDriveline:
    """The reduced model of one gear (all referred to the wheels, SI units)."""

    gear: int
    overall_ratio: float  # G
    engine_side_inertia_kg_m2: float  # J_1
    vehicle_side_inertia_kg_m2: float  # J_2
    pump_inertia_at_wheels_kg_m2: float  # G^2 I_p: what the engine's own acceleration takes
    stiffness_nm_per_rad: float  # k

    @property
    def reduced_inertia_kg_m2(self) -> float:
        """mu = J_1 J_2 / (J_1 + J_2)."""
        j1, j2 = self.engine_side_inertia_kg_m2, self.vehicle_side_inertia_kg_m2
        return j1 * j2 / (j1 + j2)

    @property
    def shuffle_rad_per_s(self) -> float:
        """w_n = sqrt(k / mu), undamped."""
        return math.sqrt(self.stiffness_nm_per_rad / self.reduced_inertia_kg_m2)

    @property
    def shuffle_hz(self) -> float:
        return self.shuffle_rad_per_s / (2.0 * math.pi)

    def twist_feedback_gain(self, damping_ratio: float) -> float:
        """K [N*m per rad/s of twist speed] so that T_e = -K (w_e / G - w_wheels) alone gives the
        shuffle mode the damping ratio ``damping_ratio``.

        In the two-inertia model, mu dw' = (mu / J_1) G T_e - k dth - c dw, so the feedback adds
        c_fb = G K J_2 / (J_1 + J_2).  The driveline's own damping c is left out (it only helps),
        so K = 2 zeta sqrt(k mu) (J_1 + J_2) / (G J_2)."""
        j1, j2 = self.engine_side_inertia_kg_m2, self.vehicle_side_inertia_kg_m2
        critical = 2.0 * math.sqrt(self.stiffness_nm_per_rad * self.reduced_inertia_kg_m2)
        return damping_ratio * critical * (j1 + j2) / (self.overall_ratio * j2)

    @property
    def inertia_compensation(self) -> float:
        """T_e / T_damper in steady acceleration: (J_1 + J_2) / (J_1 + J_2 - G^2 I_p).

        The engine's own inertia takes part of its torque while the car accelerates; engine torque
        = demand times this factor makes the damper carry the demand itself."""
        total = self.engine_side_inertia_kg_m2 + self.vehicle_side_inertia_kg_m2
        return total / (total - self.pump_inertia_at_wheels_kg_m2)


def two_inertia_driveline(params: Parameters, gear: int) -> TwoInertiaDriveline:
    """The reduction above for ``gear`` (ValueError for neutral or an unknown gear)."""
    ratio = params.overall_ratio(gear)
    if ratio == 0.0:
        raise ValueError("neutral has no driveline to damp")
    v = params.values
    driveline = params.driveline
    g2 = ratio * ratio
    springs = v["arc_spring.count"] * v["arc_spring.mass_kg"] * v["arc_spring.radius_m"] ** 2
    engine_side = g2 * (driveline.inertia_to_gearbox_kg_m2() + springs)
    vehicle_side = driveline.inertia_after_gearbox_kg_m2()
    damper = (v["conventional.stiffness_nm_per_rad"] if v["damper.model"] == "conventional"
              else params.torsional_rate_nm_per_rad)  # k_td = n_s R^2 k_spring
    compliance = 1.0 / (g2 * damper) + driveline.shaft_compliance_at_wheels(ratio)
    return TwoInertiaDriveline(gear, ratio, engine_side, vehicle_side, g2 * driveline.pump_inertia_kg_m2,
                               1.0 / compliance)

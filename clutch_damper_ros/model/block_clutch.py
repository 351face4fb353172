"""The friction clutch after the damper: a dual-mass flywheel's, on the secondary flywheel
(no ROS import; doc/model.md s8, doc/dmf.md).

The stage list (model/stages.py) puts it between the damper's output inertia, the dense
block's body 0 (the secondary, J_0), and body 1 (the disc, J_1), with no link between them.
Its capacity is model/clutch.py's (ClutchCharacteristic), and so are its stick and slip:

* **Locked**, the kernel joins the two bodies in its step (kernel/driveline.py: the block's
  rows 0 and 1 summed, dv_1 = dv_0), so the clutch's torque is the constraint's,

      T_lock = (J_1 T_0 - J_0 T_1) / (J_0 + J_1),

  T_0 the damper's torque on its output, T_1 the links' on the disc (the input shaft), checked at
  every grid point in the kernel and at the start of every tick; above the static capacity the
  clutch slips from that point, in T_lock's direction.
* **Slipping**, T_c = d T_cap(e, |s|) (s = w_0 - w_1, d its sign) acts from body 0 on body 1,
  held over a grid step as every input is; the engine (the pump) is the kernel's as always.
* **Lock**: where a slipping step takes s through 0 (or within the lock tolerance), the step is
  taken again to the crossing on the slip's line, the two bodies are joined with their momentum
  (J_0 w_0 + J_1 w_1) / (J_0 + J_1), the speed left between them is heat, and the rest of the
  step is taken locked.
* **Heat**: T_c (dtheta_0 - dtheta_1) each slipping step, exact for the held torque and the
  trapezoidal step (for which the bodies' kinetic energy changes by exactly the torque's work),
  booked as ``clutch_heat_j``.

The recorded clutch columns: the crank (the pump) angle and speed, s, T_c or T_lock, locked,
the heat so far.
"""

from __future__ import annotations

import numpy as np

from .clutch import Clutch, ClutchCharacteristic
from .kernel.control import block_clutch_lock_torque
from .layout import N_PARAMS, P_CLUTCH_CAPACITY, P_CLUTCH_LOCKED, P_CLUTCH_TORQUE


class BlockClutch(Clutch):
    """The clutch after the damper of one Simulation (body 0 of the block to body 1)."""

    def __init__(self, sim, engagement: float = 1.0):
        self._first = sim.elements + 1  # body 0's place in q and v
        super().__init__(sim, engagement)

    # --- the state as the outputs see it ---------------------------------------------------
    @property
    def engine_speed(self) -> float:
        return float(self.sim.v[0])

    @property
    def engine_angle(self) -> float:
        return float(self.sim.q[0])

    @property
    def slip_speed(self) -> float:
        return 0.0 if self.locked else self._slip_now()

    def _slip_now(self) -> float:
        v = self.sim.v
        return float(v[self._first] - v[self._first + 1])

    def lock_torque(self, engine_torque: float) -> float:
        """T_lock at the present state (the engine's torque reaches it through the damper)."""
        ws = self.sim.workspace
        return float(block_clutch_lock_torque(self.sim.packed, ws[5], ws[3], ws[-1]))

    def reload(self, packed: np.ndarray) -> None:
        params = self.sim.params
        self.curve = ClutchCharacteristic.of(params)
        self.j0, self.j1 = float(packed[N_PARAMS]), float(packed[N_PARAMS + 1])
        self.tolerance = float(params["clutch.lock_tolerance_rad_per_s"])
        self.midpoint = params["integrator.friction_step"] == "midpoint"
        self.locked_packed = packed.copy()
        self.locked_packed[P_CLUTCH_LOCKED] = 1.0
        self.locked_packed[P_CLUTCH_TORQUE] = 0.0
        self.slipping_packed = packed.copy()
        self.slipping_packed[P_CLUTCH_LOCKED] = 0.0
        self.slipping_packed[P_CLUTCH_CAPACITY] = 0.0
        self._apply_mode()

    # --- modes ------------------------------------------------------------------------------
    def _crank_phases(self, p: np.ndarray) -> None:
        pass  # the crank is the pump: the kernel's phases hold

    def slip_from(self, engine_speed: float) -> None:
        """Slipping from now, the engine, the damper and the secondary at ``engine_speed`` (a
        launch's start: the coils unstrained, turning with it), the disc where it is."""
        sim = self.sim
        sim.v[0] = engine_speed
        sim.v[1:self._first] = 0.0  # the coils' speeds relative to the secondary
        sim.v[self._first] = engine_speed
        self._unlock(1.0 if engine_speed >= float(sim.v[self._first + 1]) else -1.0, record=False)

    def _unlock(self, direction: float, record: bool = True) -> None:
        self.locked = False
        self.previous_slip = None
        self.direction = direction
        self.sim.packed[:] = self.slipping_packed
        self.sim.forget_history()
        if record:
            self.log.unlocks.append(self.sim.time_s)

    def _engine_torque_over(self, h: float, engine_torque: float) -> float:
        return engine_torque  # the kernel adds the firing harmonics at the pump, which is the crank

    def _own_state(self):
        return None

    def _set_own_state(self, kept) -> None:
        pass

    def _join(self) -> None:
        v, a = self.sim.v, self._first
        w_0, w_1 = float(v[a]), float(v[a + 1])
        joined = (self.j0 * w_0 + self.j1 * w_1) / (self.j0 + self.j1)
        self.heat_j += 0.5 * self.j0 * self.j1 / (self.j0 + self.j1) * (w_0 - w_1) ** 2
        v[a] = v[a + 1] = joined

    # --- stepping ---------------------------------------------------------------------------
    def _fill_slipping_row(self, buf, row: int, engine_torque: float) -> None:
        buf.clutch[row] = (self.engine_angle, self.engine_speed, self.slip_speed, self.torque_nm, 0.0, self.heat_j)

    def _slip_part(self, t_c: float, t_engine: float, h: float, buf, every: int, record_last: bool) -> None:
        """The kernel's step of h with T_c from body 0 on body 1; its heat."""
        sim, a = self.sim, self._first
        sim.packed[P_CLUTCH_TORQUE] = t_c
        sim.engine_torque_nm = t_engine
        th_0, th_1 = float(sim.q[a]), float(sim.q[a + 1])
        rows0 = buf.rows
        record = every > 0 and sim.step_count % every == 0  # the grid step's start row
        sim.advance_part(h, buf, record=record, record_last=record_last, t_start=sim.step_count * sim.time_step_s)
        self.torque_nm = t_c
        heat_before = self.heat_j
        self.heat_j += t_c * ((float(sim.q[a]) - th_0) - (float(sim.q[a + 1]) - th_1))
        for row in range(rows0, buf.rows):  # the step's start row, and its end if record_last
            start = row == rows0 and record
            buf.clutch[row] = (buf.q[row, 0], buf.v[row, 0], buf.v[row, a] - buf.v[row, a + 1], t_c, 0.0,
                               heat_before if start else self.heat_j)


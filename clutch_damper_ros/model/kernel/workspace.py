"""The kernel's scratch arrays, allocated once per Simulation (not per call or per step).

Rows are named so that the step's code reads ``seg[SG_KAPPA, j]`` rather than a bare index:

* ``seg`` (N_SEG_ROWS, J + 1 + C): per spring segment j (joining chain nodes j and j + 1; node 0
  is the end next to element 1, node J + 1 the one next to element J); the outer chain's first,
  then each of the C nested chains' J_c + 1 (kernel/nested.py; J counts all chains' elements).
* ``elem`` (N_EL_ROWS, J): per coil element.
* ``system`` (N_SY_ROWS, J + 1): the bordered tridiagonal system over pump + the outer
  spring's elements; a nested chain's rows in its own elements' columns (kernel/nested.py).
* ``vec`` (N_VC_ROWS, n): right-hand side and solutions over the whole state (n = J + 1 + N,
  N the driveline's bodies, layout.py), and the block's link torques, body torques and rows.
* ``saved`` (N_SV_ROWS, 2 n + J + LEDGER_SIZE): packed copies of (q, v, z, ledger) for the
  step-size control (control.py): the step's start, the whole step, and the half step (step
  doubling); the last three accepted points, oldest first (divided differences).
* ``scalars`` (N_EV): the evaluation's scalar results (EV_* below), then the error estimate's
  weights (set once per call of ``advance``: it allocates nothing).
* ``drive`` (2 + LEVELS + 2, S, S), S >= N: the driveline's stiffness and damping, then the inverse of
  its constant system matrix for each subdivision level (the step size halves per level), a
  scratch matrix, and DR_KEY: what they were made for (driveline.driveline_matrices makes them
  again only when that changed, not at every call: a node tick is one call).
"""

from __future__ import annotations

import math

import numpy as np

from ..layout import LINK_WIDTH, N_LEDGER, NESTED_MAX, P_BLOCK_LINKS, P_BLOCK_SIZE, P_NESTED_COUNT

# per segment (consistent formulation: tangential force on the node after it, elastic part,
# compression at the step's start, outward push on each node, tangent stiffness and damping,
# their share of the system matrix; the paper's chain: segment force, its half-step value)
(SG_FORCE, SG_TANG, SG_TANG_MID, SG_TANG_EL, SG_COMP, SG_T_ELEM, SG_T_BAR, SG_T_CMP, SG_RADIAL, SG_KAPPA, SG_C_TAN,
 SG_K_SEG, SG_MID, SG_RADIAL_RATE, N_SEG_ROWS) = range(15)
# SG_RADIAL_RATE: d/dt of SG_RADIAL along the state's velocities (its elastic part; friction_step: midpoint)
# per element: cos(gamma/2), N_i, f_i, g(v) and dg/d|v|, E = exp(-|v| h / g), the pass's line
# for the friction (velocity, force, slope), the end velocity, the force the solve applied, the
# new bristle state
(EL_CH, EL_N, EL_FR, EL_G, EL_DG, EL_E, EL_U_LIN, EL_U_END, EL_F_LIN, EL_F_APPLIED, EL_DF_LIN, EL_Z_NEW,
 EL_LOAD, EL_N_RATE, EL_N_STEP, N_EL_ROWS) = range(16)
# EL_LOAD: an outer coil's radial load from the nested coils inside it (kernel/nested.py); EL_N_RATE: dN_i/dt
# from the segments' rates; EL_N_STEP: the N_i the step's friction uses (step.step_rates)
SY_LO, SY_DI, SY_UP, SY_BCOL, SY_BROW, SY_CP, SY_Y, SY_W, N_SY_ROWS = range(9)
# VC_FORCE: each body's torque from the links (kernel/driveline.link_torques), VC_LINK: each
# link's torque, VC_BLOCK_RHS: the block's rows of the step's right-hand side, VC_Q0: its angles
# at the step's start
VC_RHS, VC_DV, VC_DV_POS, VC_FORCE, VC_LINK, VC_BLOCK_RHS, VC_Q0, N_VC_ROWS = range(8)
SV_START, SV_WHOLE, SV_HALF, SV_OLDER, SV_OLD, SV_LAST, N_SV_ROWS = range(7)

# scalars of one evaluation of the state (step.evaluate_state, step.step_rates)
# (the driveline's link torques: vec[VC_LINK], driveline.link_torques)
(EV_T_PUMP, EV_T_TURB, EV_TE, EV_TE_STEP, EV_T_COUPLE, EV_K_COUPLE, EV_C_COUPLE, EV_WINDUP, EV_WINDUP_RATE,
 EV_DRIVE, EV_T_ROAD, EV_SUM_F,
 EV_P_VISC, EV_P_REDIR, EV_P_HEAT, EV_P_DRIVE, EV_KINETIC, EV_POTENTIAL, EV_BRISTLE,
 EV_LIFTED_FIRST, EV_LIFTED_LAST, EV_EXTRA, EV_PLATE_ERROR, EV_WEIGHTS) = range(24)
# EV_PLATE_ERROR: the last substep's error at the friction control plate, N*m (control.substep)
# from EV_WEIGHTS on, the error estimate's weights (estimate.error_weights): element displacement
# and velocity, then each body's angle (pump, the block's bodies), then each body's speed, then
# each nested spring's element displacement and velocity


def n_weights(bodies: int) -> int:
    return 2 + 2 * (1 + bodies) + 2 * NESTED_MAX  # elements, bodies' angles and speeds, nested springs' elements

# ledger array: the N_LEDGER values, then the trapezoid's memory of the last point's powers and
# the step that led there, then the friction control plate's offset (the wind-up at the middle
# of its clearance, powertrain.drag_plate): state, kept here so that a refused substep, which
# restores the ledger, restores it too
LEDGER_SIZE = N_LEDGER + 7
LG_READY, LG_VISC, LG_REDIR, LG_HEAT, LG_DRIVE, LG_H, LG_PLATE = range(N_LEDGER, N_LEDGER + 7)

# subdivision levels: level L steps h / 2^L; the control refines to MAX_LEVEL at most
MAX_LEVEL = 12
LEVELS = MAX_LEVEL + 2
DR_K, DR_C, DR_INV = 0, 1, 2
DR_KEY = DR_INV + LEVELS + 1


def new_ledger() -> np.ndarray:
    return np.zeros(LEDGER_SIZE)


def saved_width(elements: int, bodies: int) -> int:
    return 2 * (elements + 1 + bodies) + elements + LEDGER_SIZE


def new_workspace(elements: int, packed: np.ndarray) -> tuple:
    """(seg, elem, system, vec, saved, scalars, drive, shape) for J = ``elements`` and the
    driveline block of the parameter vector ``packed`` (layout.py).  ``shape``: (a tuple of the
    block's bodies, one of its links); numba types a tuple by its length, so the kernel is
    compiled for the block's size and its loops over bodies and links have constant trip counts
    (``block_shape``)."""
    J = elements
    chains = 1 + int(packed[P_NESTED_COUNT])
    bodies, links = int(packed[P_BLOCK_SIZE]), int(packed[P_BLOCK_LINKS])
    n = J + 1 + bodies
    key_slots = 6 + 2 * bodies + LINK_WIDTH * links  # DR_KEY: made, the inputs, the block's entries
    side = max(bodies, math.isqrt(key_slots - 1) + 1)
    return (np.zeros((N_SEG_ROWS, J + chains)), np.zeros((N_EL_ROWS, max(J, 1))), np.zeros((N_SY_ROWS, J + 1)),
            np.zeros((N_VC_ROWS, max(n, links))), np.zeros((N_SV_ROWS, saved_width(J, bodies))),
            np.zeros(EV_WEIGHTS + n_weights(bodies)), np.zeros((DR_KEY + 1, side, side)),
            (tuple(range(bodies)), tuple(range(links))))

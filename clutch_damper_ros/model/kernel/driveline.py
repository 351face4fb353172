"""The driveline block (doc/model.md s4): turbine, gearbox, both wheels and the vehicle."""

from __future__ import annotations

from numba import njit

from ..layout import (P_C_DRIVE_SHAFT, P_C_TURBINE_SHAFT, P_C_TYRE, P_I_GEARBOX, P_I_TURBINE, P_I_VEHICLE, P_I_WHEEL,
                      P_K_DRIVE_SHAFT, P_K_TURBINE_SHAFT, P_K_TYRE)
from .linear_solve import invert_small
from .workspace import DR_C, DR_INV, DR_K, DR_KEY

FAST = {"contract", "arcp", "nsz"}  # no reassoc (runs must repeat bit for bit), no nnan/ninf (finite checks)
# _nrt=False: no allocation, no reference counting (kernel/step.py)
KEYED = (P_I_TURBINE, P_I_GEARBOX, P_I_WHEEL, P_I_VEHICLE, P_K_TURBINE_SHAFT, P_C_TURBINE_SHAFT, P_K_DRIVE_SHAFT,
         P_C_DRIVE_SHAFT, P_K_TYRE, P_C_TYRE)  # the parameters the matrices are made of


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def _made_for(drive, p, ratio, on_bench, h, levels):
    """Whether ``drive`` already holds the matrices of these inputs; if not, records them as
    what it is about to hold."""
    key = drive[DR_KEY]  # 25 slots: made, then the four inputs, then the KEYED parameters
    wanted = (ratio, 1.0 if on_bench else 0.0, h, float(levels))
    same = key[0, 0] == 1.0
    for i in range(4):
        same = same and key[(1 + i) // 5, (1 + i) % 5] == wanted[i]
    for i in range(len(KEYED)):
        same = same and key[(5 + i) // 5, (5 + i) % 5] == p[KEYED[i]]
    if not same:
        key[0, 0] = 1.0
        for i in range(4):
            key[(1 + i) // 5, (1 + i) % 5] = wanted[i]
        for i in range(len(KEYED)):
            key[(5 + i) // 5, (5 + i) % 5] = p[KEYED[i]]
    return same


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def driveline_matrices(p, ratio, on_bench, drive, h, levels):
    """Fill ``drive``: the stiffness and damping of (t, g, l, r, c), then for each subdivision
    level L the inverse of M + h_L^2/4 K + h_L/2 C with h_L = h / 2^L (the constant part of the
    step's matrix; identity rows on the bench, where pump and turbine are prescribed).  Nothing
    is done if they are there already for these inputs (DR_KEY)."""
    if _made_for(drive, p, ratio, on_bench, h, levels):
        return
    kd_mat = drive[DR_K]
    cd_mat = drive[DR_C]
    for a in range(5):
        for b in range(5):
            kd_mat[a, b] = 0.0
            cd_mat[a, b] = 0.0
    links = ((0, 1, p[P_K_TURBINE_SHAFT], p[P_C_TURBINE_SHAFT]), (2, 4, p[P_K_TYRE], p[P_C_TYRE]),
             (3, 4, p[P_K_TYRE], p[P_C_TYRE]))
    for a, b, stiff, damp in links:
        for which, coef in ((DR_K, stiff), (DR_C, damp)):
            mat = drive[which]
            mat[a, a] += coef
            mat[b, b] += coef
            mat[a, b] -= coef
            mat[b, a] -= coef
    if ratio != 0.0:
        for wheel in (2, 3):
            for which, coef in ((DR_K, p[P_K_DRIVE_SHAFT]), (DR_C, p[P_C_DRIVE_SHAFT])):
                mat = drive[which]
                mat[1, 1] += coef / (ratio * ratio)
                mat[1, wheel] -= coef / ratio
                mat[wheel, 1] -= coef / ratio
                mat[wheel, wheel] += coef
    masses = (p[P_I_TURBINE], p[P_I_GEARBOX], p[P_I_WHEEL], p[P_I_WHEEL], p[P_I_VEHICLE])
    scale = 1.0
    for level in range(levels):
        hl = h * scale
        a4 = 0.25 * hl * hl
        a2 = 0.5 * hl
        dmat = drive[DR_INV + levels]  # scratch: the slot after the last level
        for a in range(5):
            for b in range(5):
                dmat[a, b] = a4 * kd_mat[a, b] + a2 * cd_mat[a, b]
            dmat[a, a] += masses[a]
        if on_bench:
            for a in range(5):
                for b in range(5):
                    dmat[a, b] = 1.0 if a == b else 0.0
        invert_small(dmat, 5, drive[DR_INV + level])
        scale *= 0.5

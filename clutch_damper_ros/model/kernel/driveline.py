"""The driveline's dense block (doc/model.md s4): the bodies after the damper and the shafts
between them, as the stage list made them (model/stages.py; layout.pack_block)."""

from __future__ import annotations

from numba import njit

from ..layout import (LINK_C, LINK_DOWN, LINK_GEARED, LINK_K, LINK_UP, LINK_WIDTH, N_PARAMS, P_BLOCK_GEARBOX,
                      P_BLOCK_LINKS, P_BLOCK_SIZE, P_CLUTCH_IN_BLOCK, P_CLUTCH_LOCKED, P_CLUTCH_TORQUE)
from .linear_solve import invert_small
from .workspace import DR_C, DR_INV, DR_K, DR_KEY, VC_FORCE, VC_LINK

FAST = {"contract", "arcp", "nsz"}  # no reassoc (runs must repeat bit for bit), no nnan/ninf (finite checks)
# _nrt=False: no allocation, no reference counting (kernel/step.py)


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def block_layout(p):
    """(bodies, links, where the inertias start, where the roles start, where the links start)
    in the parameter vector."""
    nb = int(p[P_BLOCK_SIZE])
    return nb, int(p[P_BLOCK_LINKS]), N_PARAMS, N_PARAMS + nb, N_PARAMS + 2 * nb


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def block_shape(shape):
    """(bodies, links) of the workspace's ``shape``: compile-time constants (workspace.py)."""
    return len(shape[0]), len(shape[1])


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def role_of(p, body, nb):
    """The role (stages.ROLE_*) of a body of the block of ``nb`` bodies (block_shape: a constant
    of the compiled kernel, so the roles' place is too)."""
    return int(p[N_PARAMS + nb + body])


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def _made_for(drive, p, ratio, on_bench, h, levels):
    """Whether ``drive`` already holds the matrices of these inputs; if not, records them as
    what it is about to hold."""
    key = drive[DR_KEY]  # slots: made, the five inputs, then the block's entries of p
    width = key.shape[1]
    nb, nl, start, _, links = block_layout(p)
    entries = links + LINK_WIDTH * nl - start
    wanted = (ratio, 1.0 if on_bench else 0.0, h, float(levels), 1.0 if clutch_joins(p) else 0.0)
    same = key[0, 0] == 1.0
    for i in range(5):
        same = same and key[(1 + i) // width, (1 + i) % width] == wanted[i]
    for i in range(entries):
        same = same and key[(6 + i) // width, (6 + i) % width] == p[start + i]
    if not same:
        key[0, 0] = 1.0
        for i in range(5):
            key[(1 + i) // width, (1 + i) % width] = wanted[i]
        for i in range(entries):
            key[(6 + i) // width, (6 + i) % width] = p[start + i]
    return same


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def clutch_joins(p):
    """Whether a clutch after the damper is locked: bodies 0 and 1 move as one (layout.py)."""
    return p[P_CLUTCH_IN_BLOCK] != 0.0 and p[P_CLUTCH_LOCKED] != 0.0


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def driveline_matrices(p, ratio, on_bench, drive, h, levels):
    """Fill ``drive``: the block's stiffness and damping, then for each subdivision level L the
    inverse of M + h_L^2/4 K + h_L/2 C with h_L = h / 2^L (the constant part of the step's
    matrix; identity rows on the bench, where pump and turbine are prescribed).  A locked
    clutch after the damper joins bodies 0 and 1: their rows are summed into row 0 and row 1
    says dv_1 = dv_0 (the clutch's torque is the constraint's, never a number), so the inverse
    kept is G = D'^-1 P, with P r = (r_0 + r_1, 0, r_2 ...): the step's solve is unchanged, and
    because P e_0 = e_0 its Sherman-Morrison update on body 0 (linear_solve) still holds.  A
    geared link (drive shafts) couples the gearbox at 1/G; in neutral (G = 0) it carries nothing.  Nothing
    is done if they are there already for these inputs (DR_KEY)."""
    if _made_for(drive, p, ratio, on_bench, h, levels):
        return
    nb, nl, masses, _, links = block_layout(p)
    kd_mat = drive[DR_K]
    cd_mat = drive[DR_C]
    for a in range(nb):
        for b in range(nb):
            kd_mat[a, b] = 0.0
            cd_mat[a, b] = 0.0
    for link in range(nl):
        base = links + LINK_WIDTH * link
        a, b = int(p[base + LINK_UP]), int(p[base + LINK_DOWN])
        geared = p[base + LINK_GEARED] != 0.0
        if geared and ratio == 0.0:
            continue
        for which, coef in ((DR_K, p[base + LINK_K]), (DR_C, p[base + LINK_C])):
            mat = drive[which]
            if geared:
                mat[a, a] += coef / (ratio * ratio)
                mat[a, b] -= coef / ratio
                mat[b, a] -= coef / ratio
            else:
                mat[a, a] += coef
                mat[a, b] -= coef
                mat[b, a] -= coef
            mat[b, b] += coef
    scale = 1.0
    for level in range(levels):
        hl = h * scale
        a4 = 0.25 * hl * hl
        a2 = 0.5 * hl
        dmat = drive[DR_INV + levels]  # scratch: the slot after the last level
        for a in range(nb):
            for b in range(nb):
                dmat[a, b] = a4 * kd_mat[a, b] + a2 * cd_mat[a, b]
            dmat[a, a] += p[masses + a]
        joined = clutch_joins(p) and not on_bench
        if on_bench:
            for a in range(nb):
                for b in range(nb):
                    dmat[a, b] = 1.0 if a == b else 0.0
        elif joined:
            m1 = p[masses + 1]
            for b in range(nb):
                dmat[0, b] += dmat[1, b]
                dmat[1, b] = 0.0
            dmat[1, 0] = -m1
            dmat[1, 1] = m1
        inv = drive[DR_INV + level]
        invert_small(dmat, nb, inv)
        if joined:  # G = D'^-1 P, whose rows 0 and 1 are equal in exact arithmetic: made equal in
            for a in range(nb):  # floating point too, so that the disc's speed stays the secondary's to the bit
                inv[a, 1] = inv[a, 0]
            for b in range(nb):
                inv[1, b] = inv[0, b]
        scale *= 0.5


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def link_torques(q, v, first, ratio, diff_offset, p, vec, shape):
    """Each link's torque (doc/model.md s4), T = k (th_up - th_down) + c (w_up - w_down), the
    upstream end of a geared link at th_g / G + phi (phi the differential's offset fixed at the
    last engagement, so that a change of G never steps the drive shafts' wind-up; nothing in
    neutral), into vec[VC_LINK]; each body's torque from them into vec[VC_FORCE], the gearbox's
    reaction to the geared links divided by G once; a slipping clutch after the damper's torque
    from body 0 to body 1.  Returns the links' spring energy, J, and
    viscous dissipation rate, W.  ``first``: the block's first body in q and v; ``shape``: the
    workspace's (block_shape)."""
    nb, nl = block_shape(shape)
    links = N_PARAMS + 2 * nb  # block_layout's, at a place the compiled kernel knows
    force = vec[VC_FORCE]
    torque = vec[VC_LINK]
    for a in range(nb):
        force[a] = 0.0
    gearbox = int(p[P_BLOCK_GEARBOX])
    geared_on = ratio != 0.0 and gearbox >= 0
    diff_angle = q[first + gearbox] / ratio + diff_offset if geared_on else 0.0  # the differential's
    diff_speed = v[first + gearbox] / ratio if geared_on else 0.0
    geared_sum = 0.0
    energy = 0.0
    heat = 0.0
    for link in range(nl):
        base = links + LINK_WIDTH * link
        up, down = int(p[base + LINK_UP]), int(p[base + LINK_DOWN])
        k, c = p[base + LINK_K], p[base + LINK_C]
        geared = p[base + LINK_GEARED] != 0.0
        if geared:
            if not geared_on:
                torque[link] = 0.0
                continue
            angle, speed = diff_angle, diff_speed
        else:
            angle, speed = q[first + up], v[first + up]
        d = angle - q[first + down]
        r = speed - v[first + down]
        t = k * d + c * r
        torque[link] = t
        energy += 0.5 * k * d * d
        heat += c * r * r
        if geared:
            geared_sum += t
        else:
            force[up] -= t
        force[down] += t
    if geared_on:
        force[gearbox] = force[gearbox] - geared_sum / ratio
    if p[P_CLUTCH_IN_BLOCK] != 0.0 and p[P_CLUTCH_LOCKED] == 0.0:
        force[0] -= p[P_CLUTCH_TORQUE]
        force[1] += p[P_CLUTCH_TORQUE]
    return energy, heat

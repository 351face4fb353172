"""Step-size control: each grid step of the run is covered by substeps the error estimate allows
(the estimates themselves: kernel/estimate.py).

The grid step H (``integrator.time_step_s``) is where inputs change and outputs are recorded;
it is also the longest substep.  A substep of level L has h = H / 2^L.  Its local error e, in
torque-equivalent units (``error_weights``), is compared with ``absolute_tolerance_nm`` +
``relative_tolerance`` x the larger of |damper torque| and |engine torque| (``torque_scale``);
with e <= 1 it is kept, otherwise it is done again at level L + 1.  Two estimates
(``integrator.error_estimate``):

* ``divided_differences`` (the default): no extra solve.  From the velocities at the last three
  accepted points and after the substep, the trapezoid's local error h^3/12 x (third
  derivative) of every angle and speed; for the bristle states, the difference between the
  state the step keeps (v held at its end value: first order) and the one along the
  trapezoid's path, the velocity going linearly from start to end with a reversal located
  (friction.bristle_along_ramp: second order; ``integrator.bristle_estimate: ramp``, or
  ``second_difference``, the estimate before, for old bags).  After a substep with e <
  ``COARSEN_DIFFERENCES`` (``integrator.coarsening: margin``), or whose estimate at twice the
  step, each term grown by its order, stays below ``COARSEN_BY_ORDER`` (``by_order``), the next
  may be twice as long where the grid of that level allows.  Where the history does not lead to
  the present state (the run's start, a state set from outside, an input that changed at the
  grid point: its jump is exact there and differences across it would refuse good steps) the
  substep is estimated by step doubling instead, whose three points start a new history.
* ``step_doubling``: the whole step h and two halves from the same state; the halves are kept
  and their difference from the whole step is e (not divided by 2^p - 1: at a stick/slip kink
  the step is first order).  After e < ``COARSEN`` the next may double.  Three solves for every
  two substeps kept.

In the consistent formulation a substep whose history crosses zero wind-up is kept at
``KINK_LEVEL`` or finer whatever its estimate, and so is the rest of its grid step (a
set-valued end seat no step resolves; counted).

The level is remembered from step to step (and from call to call, in ``stats``, with the
history in ``saved``), so a run is the same however it is cut into calls, and the same inputs
give the same substeps, bit for bit.

With ``integrator.error_control`` false every grid step is one fixed step (the scheme of
step.py as it is): what the linearisation in ``linear.py`` needs, and the old behaviour.
"""

from __future__ import annotations

import math

from numba import njit

from ..layout import (
    IN_DIFF_OFFSET, IN_ENGINE_TORQUE, IN_EXTRA_RESISTANCE, IN_GEARBOX_TORQUE, IN_OVERALL_RATIO, IN_WHEEL_TORQUE,
    N_LEDGER, B_ON, P_ABSOLUTE_TOLERANCE_NM, P_BRISTLE_STIFFNESS, P_DISCRETE, P_ERROR_CONTROL, P_PULSE_COUNT,
    P_RADIUS, P_RELATIVE_TOLERANCE, P_SPRINGS, S_AT_FLOOR, S_LEVEL, S_LIFTED_FIRST_END, S_LIFTED_LAST_END,
    S_MAX_ERROR, S_MAX_ITERATIONS, S_MAX_SUBSTEPS_PER_STEP, S_MIN_STEP, S_MIN_TIME, S_MIN_TORQUE, S_PEAK_TIME,
    S_PEAK_TORQUE, S_REFUSED, S_SECOND_PASSES, S_SOLVES, S_STEPS, S_SUBSTEPS, ESTIMATE_DIVIDED_DIFFERENCES,
    LINK_C, LINK_DOWN, LINK_K, LINK_UP, LINK_WIDTH, L_PLATE_HEAT, N_PARAMS, P_BLOCK_LINKS, P_BLOCK_SIZE, P_CLUTCH_CAPACITY, P_CLUTCH_DISC_SHARE, P_CLUTCH_IN_BLOCK, P_ERROR_ESTIMATE,
    P_HOLD_GRID_STEP_AT_KINK, P_NESTED_ELEMENTS, P_COARSEN_BY_ORDER, P_TOLERANCE_OF_ENGINE, S_DOUBLED, S_H_LAST, S_H_OLDER, S_HIST_EXTRA,
    S_HIST_GEAR, S_HIST_RATIO, S_HIST_TE, S_HIST_WHEEL, S_HISTORY, S_AT_KINK, P_CONSISTENT, P_PLATE_ON,
)
from ..powertrain import drag_plate, engine_pulsation_torque, plate_torque
from .driveline import driveline_matrices
from .estimate import (
    crosses_zero_windup, difference_estimate, error_estimate, error_weights, excitation_estimate, torque_scale,
)
from .step import STATUS_CLUTCH_SLIPS, STATUS_DIVERGED, STATUS_OK, book_point, evaluate_state, solve_and_update, step_rates
from .workspace import (
    DR_INV, EL_FR, EL_N, EV_LIFTED_FIRST, EV_LIFTED_LAST, EV_PLATE_ERROR, EV_T_PUMP, EV_T_TURB, EV_WEIGHTS, LEVELS,
    LG_PLATE, MAX_LEVEL, VC_FORCE, SV_HALF, SV_LAST, SV_OLD, SV_OLDER, SV_START, SV_WHOLE,
)

FAST = {"contract", "arcp", "nsz"}  # no reassoc (runs must repeat bit for bit), no nnan/ninf (finite checks)
# _nrt=False: no allocation, no reference counting (kernel/step.py).  inline="always": what runs on
# every substep is inlined into its caller (numba IR), so its arrays are not passed as arguments
# (the paper run -13 % at J = 10); evaluate_state, solve_and_update, chord_pass and solve_bordered
# stay calls: inlining them too took the first compile from 36 s to 600 s

COARSEN = 0.1  # step doubling: a step this far inside its tolerance may double (second order: e grows 8-fold)
# divided differences: the bristle term (a first-order state against a second-order one) grows
# 4-fold when the step doubles, and a refused substep costs a whole solve
COARSEN_DIFFERENCES = 0.02
# integrator.coarsening: by_order: the next substep may double where the estimate at twice the step
# (each term grown by its order, estimate.difference_estimate) stays below this: e < 0.0375 where
# the trapezoid's terms set it, e < 0.075 where a bristle does.  0.8 (e < 0.1 and 0.2) took 10-12 %
# fewer substeps on the paper run, but left 28 of 32 grid loops within 0.5 % (30 at 0.3) and the
# paper run 0.208 N*m from Radau (0.164; doc/integrator.md, "Coarsening by order")
COARSEN_BY_ORDER = 0.3
# The consistent chain's ends change flange edges where the wind-up crosses 0 (doc/model.md s6.1).
# With the coils held compressed by friction, the pump-side torque jumps there between the two
# edges' branches (0 and about -20 N*m in the drive cycle's coast), and the wind-up stays at 0
# while the torque lies between them.  No stepping here converges on it: over 31-34 s of the
# coast fixed 1/32 ms steps give a mean of -19.6 N*m, 1/128 ms -17.9, the controlled step -17.2
# at the default tolerance and -13.1 at 1/10 of it (doc/integrator.md, "Where it does not
# converge", doc/scripts/measure_coast.py); refining every substep there took 256 per ms.
# Substeps whose history crosses 0 are kept at this level (H / 4, the old fixed step) or finer
# whatever their estimate, and (integrator.hold_at_zero_windup: grid_step) so are the later
# substeps of their grid step, the jump's transient being the same contact's: the same chatter
# in 189 334 substeps over the 34 s against 1 040 733 refined.
KINK_LEVEL = 2


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def save_state(saved, row, q, v, z, ledger):
    n = q.shape[0]
    J = z.shape[0]
    out = saved[row]
    for i in range(n):
        out[i] = q[i]
        out[n + i] = v[i]
    for i in range(J):
        out[2 * n + i] = z[i]
    for i in range(ledger.shape[0]):
        out[2 * n + J + i] = ledger[i]


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def load_state(saved, row, q, v, z, ledger):
    n = q.shape[0]
    J = z.shape[0]
    src = saved[row]
    for i in range(n):
        q[i] = src[i]
        v[i] = src[n + i]
    for i in range(J):
        z[i] = src[2 * n + i]
    for i in range(ledger.shape[0]):
        ledger[i] = src[2 * n + J + i]


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def history_holds(stats, q, v, z, saved, te, extra, ratio, t_gear_extra, t_wheel_extra):
    """Whether the last three accepted points lead to this state with these inputs: nothing set
    the state from outside (a reset, a held flange) and no input changed at the grid point (an
    input's jump is exact there, and differences across it would refuse good steps)."""
    if stats[S_HISTORY] < 3.0:
        return False
    if (te != stats[S_HIST_TE] or extra != stats[S_HIST_EXTRA] or ratio != stats[S_HIST_RATIO]
            or t_gear_extra != stats[S_HIST_GEAR] or t_wheel_extra != stats[S_HIST_WHEEL]):
        return False
    n = q.shape[0]
    J = z.shape[0]
    last = saved[SV_LAST]
    for i in range(n):
        if q[i] != last[i] or v[i] != last[n + i]:
            return False
    for i in range(J):
        if z[i] != last[2 * n + i]:
            return False
    return True


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def push_history(stats, saved, q, v, z, h):
    """The state after an accepted substep of size h becomes the newest history point."""
    n = q.shape[0]
    J = z.shape[0]
    for i in range(2 * n + J):  # the state only: the history needs no ledger
        saved[SV_OLDER, i] = saved[SV_OLD, i]
        saved[SV_OLD, i] = saved[SV_LAST, i]
    last = saved[SV_LAST]
    for i in range(n):
        last[i] = q[i]
        last[n + i] = v[i]
    for i in range(J):
        last[2 * n + i] = z[i]
    stats[S_H_OLDER] = stats[S_H_LAST]
    stats[S_H_LAST] = h
    stats[S_HISTORY] = min(stats[S_HISTORY] + 1.0, 3.0)


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def start_history(stats, saved, q, v, z, ledger, half, te, extra, ratio, t_gear_extra, t_wheel_extra):
    """After an accepted doubling: its start, middle (SV_HALF) and end are the history."""
    for i in range(saved.shape[1]):
        saved[SV_OLDER, i] = saved[SV_START, i]
        saved[SV_OLD, i] = saved[SV_HALF, i]
    save_state(saved, SV_LAST, q, v, z, ledger)
    stats[S_H_OLDER] = half
    stats[S_H_LAST] = half
    stats[S_HISTORY] = 3.0
    stats[S_HIST_TE], stats[S_HIST_EXTRA], stats[S_HIST_RATIO] = te, extra, ratio
    stats[S_HIST_GEAR], stats[S_HIST_WHEEL] = t_gear_extra, t_wheel_extra


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def note_torque(stats, ev, t):
    """The run's extreme damper torques, at accepted states only."""
    if ev[EV_T_PUMP] > stats[S_PEAK_TORQUE]:
        stats[S_PEAK_TORQUE] = ev[EV_T_PUMP]
        stats[S_PEAK_TIME] = t
    if ev[EV_T_PUMP] < stats[S_MIN_TORQUE]:
        stats[S_MIN_TORQUE] = ev[EV_T_PUMP]
        stats[S_MIN_TIME] = t


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def note_solves(stats, solves, second):
    stats[S_SOLVES] += solves
    stats[S_SECOND_PASSES] += second
    if solves > stats[S_MAX_ITERATIONS]:
        stats[S_MAX_ITERATIONS] = solves


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def substep(q, v, z, ledger, stats, t, h, level, held, p, bench, ws):
    """One step of size h = H / 2^level from the evaluated state at time t (step.py), its
    solves counted.  ``held``: the inputs held over it (T_e, extra resistance, G, differential
    offset, synchroniser torques on gearbox and wheels)."""
    seg, elem, system, vec, saved, ev, drive, shape = ws
    te, extra, ratio, offset, t_gear_extra, t_wheel_extra = held
    step_rates(q, v, h, p, bench, elem, ev)
    it = z.shape[0] + 1
    plate_on = p[P_PLATE_ON] != 0.0
    windup0 = q[0] - q[it]
    t_plate0, k_plate0 = 0.0, 0.0
    if plate_on:  # what the step applies at the plate: its torque and tangent at the start
        t_plate0, k_plate0, _ = plate_torque(windup0, v[0] - v[it], ledger[LG_PLATE], p)
    status, solves, second = solve_and_update(q, v, z, ledger, t, h, drive[DR_INV + level], t_gear_extra,
                                              t_wheel_extra, ratio, p, bench, seg, elem, system, vec, drive, ev, shape)
    note_solves(stats, solves, second)
    if plate_on and status == STATUS_OK:  # the plate slid where the step pushed it beyond T_p
        windup1 = q[0] - q[it]
        ledger[LG_PLATE], heat = drag_plate(windup1, ledger[LG_PLATE], p)
        ledger[L_PLATE_HEAT] += heat
        # the step's line through the start against the plate's torque at the end: where it crossed
        # a kink (into the clearance's end, beyond T_p, a reversal while sliding) they part, and
        # that torque is the step's error there (the error control refines it)
        t_plate1 = plate_torque(windup1, v[0] - v[it], ledger[LG_PLATE], p)[0]
        ev[EV_PLATE_ERROR] = abs(t_plate0 + k_plate0 * (windup1 - windup0) - t_plate1)
    return status


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def evaluate(q, v, z, ledger, held, p, bench, ws):
    """The forces at the present state (step.evaluate_state)."""
    seg, elem, system, vec, saved, ev, drive, shape = ws
    te, extra, ratio, offset, t_gear_extra, t_wheel_extra = held
    evaluate_state(q, v, z, te, extra, ratio, offset, ledger[LG_PLATE], p, bench, seg, elem, ev, vec, shape)


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def evaluate_and_book(q, v, z, ledger, stats, t, h_before, after_a_step, held, p, bench, ws):
    """An accepted point at time t: its forces, the ledger's trapezoid over the h_before that
    led here (if ``after_a_step``), the run's extreme torques."""
    ev = ws[5]
    evaluate(q, v, z, ledger, held, p, bench, ws)
    book_point(ledger, ev, h_before, after_a_step, bench[B_ON] != 0.0)
    note_torque(stats, ev, t)


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def count_kept(stats, kept, h_each, err, at_kink):
    """Statistics of ``kept`` substeps of h_each whose estimate was err (in tolerances)."""
    stats[S_STEPS] += kept
    stats[S_SUBSTEPS] += kept
    stats[S_MIN_STEP] = h_each if stats[S_MIN_STEP] == 0.0 else min(stats[S_MIN_STEP], h_each)
    if at_kink:
        stats[S_AT_KINK] += kept
    elif err > 1.0:
        stats[S_AT_FLOOR] += 1
    if math.isfinite(err) and not at_kink:
        stats[S_MAX_ERROR] = max(stats[S_MAX_ERROR], err)


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def back_to_kink_level(level, pos, units, at_kink):
    """After a substep kept at zero wind-up: back up to KINK_LEVEL as the grid allows."""
    while at_kink and level > KINK_LEVEL and pos % (2 * (units >> level)) == 0:
        level -= 1
    return level


@njit(cache=True, error_model="numpy", fastmath=FAST, inline="always", _nrt=False)
def difference_substep(q, v, z, ledger, stats, t, pos, units, unit, level, tol, kinked, kinks, pulsing, held,
                       weights, bristle_weight, p, bench, ws):
    """One substep at ``level``, its error from the divided differences of the last ones.
    Returns (status, substeps kept (0: refused, state back at the start), the next level, the
    kept substep's size, kinked)."""
    seg, elem, system, vec, saved, ev, drive, shape = ws
    lifted_first, lifted_last = ev[EV_LIFTED_FIRST], ev[EV_LIFTED_LAST]
    span = units >> level
    hl = span * unit
    st = substep(q, v, z, ledger, stats, t, hl, level, held, p, bench, ws)
    err = math.inf
    doubled = math.inf  # the estimate at twice hl (integrator.coarsening: by_order)
    if st == STATUS_OK:
        err, doubled = difference_estimate(q, v, z, saved, stats[S_H_OLDER], stats[S_H_LAST], hl, weights, elem,
                                           bristle_weight, p)
        if pulsing:  # of second order in h (sinc^2)
            excitation = excitation_estimate(p, abs(saved[SV_START, q.shape[0]]), hl)
            err = max(err, excitation)
            doubled = max(doubled, 4.0 * excitation)
        if p[P_PLATE_ON] != 0.0:  # the plate's stick/slip is decided at the step's end: first order
            err = max(err, ev[EV_PLATE_ERROR])
            doubled = max(doubled, 4.0 * ev[EV_PLATE_ERROR])
        err /= tol
        doubled /= tol
    if not math.isfinite(err) and level >= MAX_LEVEL + 1:
        load_state(saved, SV_START, q, v, z, ledger)
        return STATUS_DIVERGED, 0, level, hl, kinked
    at_kink = (kinks and level >= KINK_LEVEL and err > 1.0 and math.isfinite(err)
               and (kinked or crosses_zero_windup(saved, (SV_OLDER, SV_OLD, SV_LAST), q, z.shape[0])))
    if not (err <= 1.0 or level >= MAX_LEVEL + 1 or at_kink):
        stats[S_REFUSED] += 1
        load_state(saved, SV_START, q, v, z, ledger)
        return STATUS_OK, 0, level + 1, hl, kinked
    count_kept(stats, 1, hl, err, at_kink)
    stats[S_LIFTED_FIRST_END] += hl * lifted_first
    stats[S_LIFTED_LAST_END] += hl * lifted_last
    push_history(stats, saved, q, v, z, hl)
    pos += span
    coarser = doubled < COARSEN_BY_ORDER if p[P_COARSEN_BY_ORDER] != 0.0 else err < COARSEN_DIFFERENCES
    if level > 0 and coarser and pos % (2 * span) == 0:
        level -= 1
    return STATUS_OK, 1, back_to_kink_level(level, pos, units, at_kink), hl, kinked or at_kink


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def doubling_substep(q, v, z, ledger, stats, t, pos, units, unit, level, tol, kinked, kinks, have_whole,
                     by_differences, held, weights, bristle_weight, p, bench, ws):
    """The whole step at ``level`` - 1 and its two halves from the same state, the halves kept
    if within the tolerance (the whole one is kept in SV_WHOLE from a refused pair: its half).
    Returns (status, substeps kept (0: refused, state back at the start), the next level, the
    last kept substep's size, kinked, have_whole)."""
    seg, elem, system, vec, saved, ev, drive, shape = ws
    lifted_first, lifted_last = ev[EV_LIFTED_FIRST], ev[EV_LIFTED_LAST]
    whole_level = max(level - 1, 0)
    span = units >> whole_level
    hl = span * unit
    half = 0.5 * hl
    whole_ok = True
    if not have_whole:  # the whole step, kept aside for the estimate
        whole_ok = substep(q, v, z, ledger, stats, t, hl, whole_level, held, p, bench, ws) == STATUS_OK
        save_state(saved, SV_WHOLE, q, v, z, ledger)
        load_state(saved, SV_START, q, v, z, ledger)
    # the two halves, in place
    st1 = substep(q, v, z, ledger, stats, t, half, whole_level + 1, held, p, bench, ws)
    save_state(saved, SV_HALF, q, v, z, ledger)  # the next level's whole step, if this one is refused
    st2 = st1
    mid_pump = mid_first = mid_last = 0.0
    plate_error = ev[EV_PLATE_ERROR]
    if st1 == STATUS_OK:
        evaluate(q, v, z, ledger, held, p, bench, ws)
        book_point(ledger, ev, half, True, bench[B_ON] != 0.0)
        mid_pump = ev[EV_T_PUMP]
        mid_first, mid_last = ev[EV_LIFTED_FIRST], ev[EV_LIFTED_LAST]
        st2 = substep(q, v, z, ledger, stats, t + half, half, whole_level + 1, held, p, bench, ws)
        plate_error = max(plate_error, ev[EV_PLATE_ERROR])
    halves_ok = st1 == STATUS_OK and st2 == STATUS_OK
    err = error_estimate(q, v, z, saved[SV_WHOLE], weights, elem, bristle_weight, p) / tol if halves_ok and whole_ok \
        else math.inf
    if p[P_PLATE_ON] != 0.0:
        err = max(err, plate_error / tol)
    if not math.isfinite(err) and whole_level >= MAX_LEVEL and not halves_ok:
        load_state(saved, SV_START, q, v, z, ledger)
        return STATUS_DIVERGED, 0, level, half, kinked, have_whole
    at_kink = (kinks and whole_level + 1 >= KINK_LEVEL and err > 1.0 and math.isfinite(err)
               and (kinked or crosses_zero_windup(saved, (SV_START, SV_HALF), q, z.shape[0])))
    if not (err <= 1.0 or whole_level >= MAX_LEVEL or at_kink):
        stats[S_REFUSED] += 1
        load_state(saved, SV_START, q, v, z, ledger)
        for i in range(saved.shape[1]):
            saved[SV_WHOLE, i] = saved[SV_HALF, i]
        return STATUS_OK, 0, whole_level + 2, half, kinked, st1 == STATUS_OK
    count_kept(stats, 2, half, err, at_kink)
    stats[S_DOUBLED] += 2
    stats[S_LIFTED_FIRST_END] += half * (lifted_first + mid_first)
    stats[S_LIFTED_LAST_END] += half * (lifted_last + mid_last)
    if mid_pump > stats[S_PEAK_TORQUE]:
        stats[S_PEAK_TORQUE] = mid_pump
        stats[S_PEAK_TIME] = t + half
    if mid_pump < stats[S_MIN_TORQUE]:
        stats[S_MIN_TORQUE] = mid_pump
        stats[S_MIN_TIME] = t + half
    te, extra, ratio, offset, t_gear_extra, t_wheel_extra = held
    if by_differences:  # start, middle and end: the next substeps' history
        start_history(stats, saved, q, v, z, ledger, half, te, extra, ratio, t_gear_extra, t_wheel_extra)
    pos += span
    level = whole_level + 1  # the halves' level
    if whole_level > 0 and err < COARSEN and pos % (2 * span) == 0:
        level -= 1
    return STATUS_OK, 2, back_to_kink_level(level, pos, units, at_kink), half, kinked or at_kink, False


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def controlled_grid_step(q, v, z, ledger, stats, t0, h, level, held, tol_of, by_differences, kinks,
                         kink_holds_grid_step, pulsing, weights, bristle_weight, p, bench, ws):
    """The grid step [t0, t0 + h] in the substeps the tolerance allows (the module's docstring),
    from the evaluated state at t0; ``tol_of``: (rtol, atol, relative to the engine torque too);
    ``kink_holds_grid_step``: a crossing of zero wind-up holds the rest of the grid step at
    KINK_LEVEL (``integrator.hold_at_zero_windup``), not only the crossing substep.
    Returns (status, the level to go on with, the last substep's size, substeps kept)."""
    saved, ev = ws[4], ws[5]
    te, extra, ratio, offset, t_gear_extra, t_wheel_extra = held
    rtol, atol, of_engine = tol_of
    units = 1 << (MAX_LEVEL + 1)  # a grid step in units of the finest half step
    unit = h / units
    pos = 0
    substeps = 0
    h_last = h
    have_whole = False
    kinked = False  # a substep of this grid step crossed zero wind-up
    while pos < units:
        t = t0 + pos * unit
        tol = atol + rtol * torque_scale(ev, te, of_engine)
        save_state(saved, SV_START, q, v, z, ledger)
        by_history = by_differences and history_holds(stats, q, v, z, saved, te, extra, ratio, t_gear_extra,
                                                      t_wheel_extra)
        if by_history:
            span = units >> level
            status, kept, level, h_kept, kinked = difference_substep(
                q, v, z, ledger, stats, t, pos, units, unit, level, tol, kinked, kinks, pulsing, held, weights,
                bristle_weight, p, bench, ws)
        else:
            span = units >> max(level - 1, 0)
            status, kept, level, h_kept, kinked, have_whole = doubling_substep(
                q, v, z, ledger, stats, t, pos, units, unit, level, tol, kinked, kinks, have_whole, by_differences,
                held, weights, bristle_weight, p, bench, ws)
        if status != STATUS_OK:
            return status, level, h_last, substeps
        kinked = kinked and kink_holds_grid_step
        if kept == 0:  # refused: the start again, finer
            # a single substep's solve leaves the start's evaluation as it was (step.py writes the
            # step's own rows only); the doubling evaluated its middle
            if not by_history:
                evaluate(q, v, z, ledger, held, p, bench, ws)
            continue
        pos += span
        substeps += kept
        if pos < units:  # inside the grid step: the next substep's start
            evaluate_and_book(q, v, z, ledger, stats, t + span * unit, h_kept, True, held, p, bench, ws)
        else:  # the grid point's own evaluation books it (advance)
            h_last = h_kept
    return STATUS_OK, level, h_last, substeps


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def row_is_finite(q, v, normal, torque, row):
    """Whether a recorded row's state, normal forces and torques are all finite (what the node
    may publish): one sum is non-finite if any term is."""
    total = 0.0
    for a in (q, v, normal, torque):
        for i in range(a.shape[1]):
            total += a[row, i]
    return math.isfinite(total)


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def record_row(row, t, q, v, z, ledger, te, h, p, pulsing, elem, ev, rec_t, rec_q, rec_v, rec_z, rec_normal,
               rec_friction, rec_torque, rec_ledger):
    """The evaluated state at time t into the record arrays' ``row``."""
    J = z.shape[0]
    rec_t[row] = t
    # loops, not slices: a slice's assignment may copy into a temporary, which needs the runtime
    for i in range(q.shape[0]):
        rec_q[row, i] = q[i]
        rec_v[row, i] = v[i]
    for i in range(J):
        rec_z[row, i] = z[i]
        rec_normal[row, i] = elem[EL_N, i]
        rec_friction[row, i] = elem[EL_FR, i]
    rec_torque[row, 0] = ev[EV_T_PUMP]
    rec_torque[row, 1] = ev[EV_T_TURB]
    rec_torque[row, 2] = te + engine_pulsation_torque(q[0], v[0], h, p) if pulsing else te
    for i in range(N_LEDGER):
        rec_ledger[row, i] = ledger[i]


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def advance(q, v, z, step_offset, n_steps, h, p, inputs, bench, record_every, record_last,
            rec_t, rec_q, rec_v, rec_z, rec_normal, rec_friction, rec_torque, rec_ledger, rec_start,
            ledger, stats, torque_per_step, resistance_per_step, seg, elem, system, vec, saved, ev, drive, shape):
    """Integrate ``n_steps`` grid steps of size h from the time step_offset h.

    Inputs are held over a call, except that a non-empty ``torque_per_step`` /
    ``resistance_per_step`` gives the engine torque T_e / the extra road resistance of grid
    step s (index s, the last entry past its end): an input profile.

    q, v (J + 1 + N) and z (J) are updated in place (layout.py); seg ... shape are the workspace
    (workspace.py).  The state at the start of every grid step whose global index
    (step_offset + s) is a multiple of ``record_every`` (0: none) is written to the record
    arrays from row ``rec_start``; the final state too if ``record_last``.  rec_torque columns:
    damper torque pump side, turbine side, engine torque (N*m).
    Returns (rows written, status, grid steps taken); on divergence the state is left at the
    last finite substep.  With a locked clutch (P_CLUTCH_CAPACITY > 0) a grid point after the
    first where it cannot hold ends the call there, unrecorded (STATUS_CLUTCH_SLIPS).
    """
    J = z.shape[0]
    ws = (seg, elem, system, vec, saved, ev, drive, shape)
    te, extra = inputs[IN_ENGINE_TORQUE], inputs[IN_EXTRA_RESISTANCE]
    ratio = inputs[IN_OVERALL_RATIO]
    on_bench = bench[B_ON] != 0.0
    controlled = p[P_ERROR_CONTROL] != 0.0
    pulsing = p[P_PULSE_COUNT] > 0.0 and not on_bench
    tol_of = (p[P_RELATIVE_TOLERANCE], p[P_ABSOLUTE_TOLERANCE_NM], p[P_TOLERANCE_OF_ENGINE] != 0.0)
    driveline_matrices(p, ratio, on_bench, drive, h, LEVELS if controlled else 1)
    weights = ev[EV_WEIGHTS:]  # element displacement and velocity, the bodies' angles and speeds (workspace.py)
    error_weights(p, ratio, J - int(p[P_NESTED_ELEMENTS]), weights)  # the outer spring's J: its k = (J + 1) k_spring
    bristle_weight = p[P_SPRINGS] * p[P_RADIUS] * p[P_BRISTLE_STIFFNESS]
    level = int(stats[S_LEVEL]) if controlled else 0  # the kept substep's: h / 2^level
    by_differences = p[P_ERROR_ESTIMATE] == ESTIMATE_DIVIDED_DIFFERENCES
    kinks = p[P_CONSISTENT] != 0.0 and p[P_DISCRETE] != 0.0 and J > 0
    kink_holds_grid_step = p[P_HOLD_GRID_STEP_AT_KINK] != 0.0
    h_last = h  # the substep that led to the grid point
    capacity = p[P_CLUTCH_CAPACITY]
    disc_share = p[P_CLUTCH_DISC_SHARE]
    in_block = p[P_CLUTCH_IN_BLOCK] != 0.0

    rows = 0
    status = STATUS_OK
    until_record = (record_every - step_offset % record_every) % record_every if record_every > 0 else -1
    n_torque, n_resistance = torque_per_step.shape[0], resistance_per_step.shape[0]
    for s in range(n_steps + 1):
        t0 = (step_offset + s) * h  # from the global step index: the same instant however the run is cut
        if n_torque > 0:
            te = torque_per_step[min(s, n_torque - 1)]
        if n_resistance > 0:
            extra = resistance_per_step[min(s, n_resistance - 1)]
        held = (te, extra, ratio, inputs[IN_DIFF_OFFSET], inputs[IN_GEARBOX_TORQUE], inputs[IN_WHEEL_TORQUE])
        # the grid point: evaluate, book, record
        evaluate_and_book(q, v, z, ledger, stats, t0, h_last, s > 0, held, p, bench, ws)
        if capacity > 0.0 and s > 0:
            if in_block:
                t_lock = block_clutch_lock_torque(p, ev, vec, shape)
            else:
                t_engine = te + engine_pulsation_torque(q[0], v[0], h, p) if pulsing else te
                t_lock = disc_share * t_engine + (1.0 - disc_share) * ev[EV_T_PUMP]
            if abs(t_lock) > capacity:
                status = STATUS_CLUTCH_SLIPS
                break
        due = until_record == 0
        if record_every > 0:
            until_record = record_every - 1 if due else until_record - 1
        if ((s < n_steps and due) or (s == n_steps and record_last)) and rec_start + rows < rec_t.shape[0]:
            record_row(rec_start + rows, t0, q, v, z, ledger, te, h, p, pulsing, elem, ev, rec_t, rec_q, rec_v,
                       rec_z, rec_normal, rec_friction, rec_torque, rec_ledger)
            rows += 1
        if s == n_steps:
            break
        # the grid step
        if controlled:
            status, level, h_last, substeps = controlled_grid_step(
                q, v, z, ledger, stats, t0, h, level, held, tol_of, by_differences, kinks, kink_holds_grid_step,
                pulsing, weights, bristle_weight, p, bench, ws)
        else:
            stats[S_LIFTED_FIRST_END] += h * ev[EV_LIFTED_FIRST]
            stats[S_LIFTED_LAST_END] += h * ev[EV_LIFTED_LAST]
            status = substep(q, v, z, ledger, stats, t0, h, 0, held, p, bench, ws)
            substeps = 1
            if status == STATUS_OK:
                count_kept(stats, 1, h, 0.0, False)
        if status != STATUS_OK:
            break
        stats[S_MAX_SUBSTEPS_PER_STEP] = max(stats[S_MAX_SUBSTEPS_PER_STEP], substeps)
    stats[S_LEVEL] = level
    return rows, status, s


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def block_clutch_lock_torque(p, ev, vec, shape):
    """What keeps a clutch after the damper locked at the evaluated state (layout.py):
    (J_1 T_0 - J_0 T_1) / (J_0 + J_1), T_0 the damper's torque on its output and the links' on
    body 0, T_1 the links' on body 1 (the disc)."""
    force = vec[VC_FORCE]
    j0, j1 = p[N_PARAMS], p[N_PARAMS + 1]
    return (j1 * (ev[EV_T_TURB] + force[0]) - j0 * force[1]) / (j0 + j1)


@njit(cache=True, error_model="numpy", fastmath=FAST, _nrt=False)
def fill_locked_clutch(rec_q, rec_v, rec_torque, rec_clutch, start, stop, p, slip_angle, heat):
    """The clutch columns of recorded rows with the clutch locked: crank angle and speed, slip 0,
    the torque that keeps it locked, locked, the heat so far.  Before the damper (model/clutch.py)
    T_lock = J_d/J T_e + J_e/J T_pump; after it (model/block_clutch.py) block_clutch_lock_torque's,
    the links' torque on the disc from the row's angles and speeds (no link reaches body 0)."""
    disc_share = p[P_CLUTCH_DISC_SHARE]
    in_block = p[P_CLUTCH_IN_BLOCK] != 0.0
    nb, nl = int(p[P_BLOCK_SIZE]), int(p[P_BLOCK_LINKS])
    first = rec_q.shape[1] - nb  # body 0's column
    links = N_PARAMS + 2 * nb
    j0, j1 = p[N_PARAMS], p[N_PARAMS + 1]  # the block has the gearbox, wheels and vehicle: nb > 1
    for row in range(start, stop):
        rec_clutch[row, 0] = rec_q[row, 0] + slip_angle
        rec_clutch[row, 1] = rec_v[row, 0]
        rec_clutch[row, 2] = 0.0
        if in_block:
            f_1 = 0.0
            for link in range(nl):
                base = links + LINK_WIDTH * link
                up, down = int(p[base + LINK_UP]), int(p[base + LINK_DOWN])
                if up == 1 or down == 1:  # the input shaft: never geared (the disc is not the gearbox)
                    t = (p[base + LINK_K] * (rec_q[row, first + up] - rec_q[row, first + down])
                         + p[base + LINK_C] * (rec_v[row, first + up] - rec_v[row, first + down]))
                    f_1 += t if down == 1 else -t
            rec_clutch[row, 3] = (j1 * rec_torque[row, 1] - j0 * f_1) / (j0 + j1)
        else:
            rec_clutch[row, 3] = disc_share * rec_torque[row, 2] + (1.0 - disc_share) * rec_torque[row, 0]
        rec_clutch[row, 4] = 1.0
        rec_clutch[row, 5] = heat

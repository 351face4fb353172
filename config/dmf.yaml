# clutch_damper_ros: the dual-mass flywheel installation (doc/dmf.md), a ROS parameter file read by
# the node (--ros-args --params-file) and by `clutch-damper --config config/dmf.yaml` alike. SI units.
#
# The same engine, gearbox and car as config/default.yaml (a 2.0 l turbo four of 320 N*m in a
# 1400 kg car); in place of the single-mass flywheel and the clutch-disc damper, a dual-mass
# flywheel: the engine with the primary flywheel, two arc springs of 160 deg in the primary's
# grease channel, the secondary flywheel with the clutch on it, the disc rigid on the input
# shaft. Two stages (the inner one lumped); the clutch between the secondary and the disc
# (model/block_clutch.py), so that a launch slips it there.
# Values are plausible, from the sources named beside them, not a measured DMF; ASSUMED where
# no source is named. Keys not about the DMF are the default's (see config/default.yaml).
clutch_damper:
  ros__parameters:
    # --- node: the ROS node (damper_node); the command line ignores these ---------------------
    publish_rate_hz: 1000.0             # outputs per second of simulated time
    real_time_factor: 1.0               # simulated s per wall s; 0 = as fast as possible (publishes /clock)
    tick_budget_fraction: 1.0           # a tick may compute for this share of its wall period; /diagnostics warns
                                        # when one takes longer (the error control's substeps cost time)
    command_timeout_s: 0.5              # a command older than this is stale
    stale_command_policy: zero          # zero: ramp a stale command to 0 over command_timeout_s | hold
    scenario: none                      # none | paper_step | tip_in_tip_out | hysteresis | profile: drive the inputs
                                        # from inside (profile: from the file profile.path)
    profile:
      path: ""                          # a profile file (CSV or YAML; doc/profiles.md) or the name of one in
                                        # config/profiles: paper_tip_in | tip_in_tip_out | launch_1_2_3
    max_engine_torque_nm: 400.0         # |engine_torque_cmd| beyond this is clamped and counted
    max_resistance_torque_nm: 5000.0    # |resistance_torque_cmd| beyond this is clamped and counted
    max_command_rate_hz: 2000.0         # messages per second and topic beyond this are a flood: dropped, counted
    shift_time_s: 0.3                   # gear_cmd: torque cut + synchroniser for at least this long (doc/node.md)
    realtime_priority: 50               # > 0: in real time (real_time_factor > 0) the simulation thread runs SCHED_FIFO
                                        # at this priority, as ros2_control's controller manager does by default
                                        # (needs root or CAP_SYS_NICE; refused -> a warning, normal scheduling); 0: off
    lockstep: false                     # true: after each period the node waits for one command (doc/closed-loop.md)
    lockstep_period_ticks: 1            # ticks per released period: 1 = a 1 ms controller task, 10 = 10 ms
    lockstep_timeout_s: 1.0             # wall time without a command before /diagnostics says WARN (it keeps waiting)
    stop_after_s: 0.0                   # end the run at this simulated time; 0 = run until stopped
    # --- node: the recorder (node and `clutch-damper simulate --record`; doc/recording.md) ----
    record:
      enabled: false                    # the node records every run when true (`make run` turns it on)
      path: bags                        # each run: a new bag folder <path>/clutch_damper_<UTC date-time>
      max_bag_size_bytes: 0             # start a new .mcap file beyond this size; 0 = never (rosbag2 max_bag_size)
      max_bag_duration_s: 0.0           # ... or beyond this much bag time; 0 = never (rosbag2 max_bag_duration)
      flush_interval_s: 1.0             # s of wall time and of bag time: a chunk reaches the disk at least this often,
                                        # so a crash loses at most this much of the bag, however fast the run
      chunk_size_bytes: 786432          # ... or at this size, uncompressed (the mcap library's default chunk size,
                                        # which rosbag2's MCAP storage uses)
    # --- node: the Rerun view (doc/rerun.md) ---------------------------------------------------
    rerun: "off"                        # off | spawn (a viewer window) | save (.rrd beside the bag) | serve (gRPC on
                                        # loopback) | save+spawn | save+serve;  `make run` uses save
    rerun_grpc_port: 9876               # serve / spawn: the viewer connects to rerun+http://127.0.0.1:<port>/proxy
    rerun_live_rate_hz: 100.0           # serve: rows per simulated second sent to viewers (the bag and a saved .rrd
                                        # keep every tick); a software-rendered web viewer ingests ~250 rows/s (doc/rerun.md)
    rerun_server_memory_limit: 64MiB    # serve: what the gRPC server keeps for viewers that connect late; beyond it
                                        # the oldest data goes (at 100 Hz about 20 min of history; Rerun's own default 1GiB)
    # --- plant: the physical system, what a measured damper and vehicle give --------------------
    damper:
      model: discrete                   # discrete (doc/model.md s1-3) | conventional (s4)
    arc_spring:
      count: 2                          # n_s, two arc springs in the primary's channel (LuK, Valeo DMF guides)
      formulation: consistent           # consistent (doc/model.md s6: both directions, unilateral ends)
      elements: 36                      # J, one element per coil turn: 36 turns of 7.8 mm pitch on the 279 mm arc
      radius_m: 0.10                    # R, the channel's mean radius (a 240 mm clutch on the secondary); ASSUMED
      arc_angle_rad: 2.7925             # 160 deg per spring, in the 150-170 deg of the DMF guides
      mass_kg: 0.40                     # per spring: 36 turns of 4.5 mm wire on a 28 mm coil, steel; ASSUMED
      rate_n_per_m: 14610.0             # k_spring, straight rate: n_s R^2 k = 292.2 N*m/rad = 5.10 N*m/deg, the first
                                        # stage of the Zhang et al. 2025 DMF (Shock and Vibration; INSTALLATIONS.md)
      damping_ns_per_m: 2.0             # c_spring, coil material + grease; as config/default.yaml, ASSUMED
      springs: [outer, inner]           # the springs from the outside in (model/nested_springs.py): the outer one
                                        # (arc_spring.*) and the inner spring nested in it, each a chain of coils
      inner:                            # the second stage: nested inside the outer coils, shorter by its free angle
        elements: 30                    # J_c, one per coil turn: 30 turns on the 134 deg it spans; ASSUMED
        free_angle_rad: 0.5236          # phi, 30 deg: it carries load beyond 30 deg of wind-up (153 N*m on the
                                        # first stage); ASSUMED
        mass_kg: 0.13                   # per spring: 30 turns of 3.5 mm wire on an 18 mm coil, steel; ASSUMED
        rate_n_per_m: 28360.0           # k_spring,c: n_s R^2 k = 567.2 N*m/rad = 9.90 N*m/deg, so that both stages
                                        # give 15.0 N*m/deg, the second stage of Zhang et al. 2025 (INSTALLATIONS.md)
        damping_ns_per_m: 2.0           # c_spring,c, coil material + grease; as the outer spring's, ASSUMED
    friction:                           # extended Dahl model, doc/model.md s2 / paper Eq. 5
      static_coefficient: 0.07          # mu_s, greased steel on steel 0.05-0.10 (Bhushan, Tribology)
      kinetic_coefficient: 0.07         # mu_k = mu_s: flat Stribeck curve by default (doc/model-implementation.md)
      stribeck_velocity_m_per_s: 0.01   # V_c; typical lubricated Stribeck velocity (Armstrong-Helouvry 1994)
      stiffness_per_m: 100000.0         # K_s; bristle deflection mu_s/K_s ~ 1 um
      damping_s_per_m: 0.01             # K_d; small, so that K_d*|v| << mu at sliding speeds
    conventional:                       # doc/model.md s4: a lumped spring of the same rate (damper.model: conventional)
      stiffness_nm_per_rad: 292.2       # k_td = n_s R^2 k_spring
      damping_nms_per_rad: 2.0          # c_td; as config/default.yaml
    inner_damper:                       # a lumped second stage (a rate beyond a free angle): off, the inner springs
                                        # are their own chains of coils here (arc_spring.inner)
      enabled: false                    # true: a lumped stage engages beyond engage_angle_rad
      engage_angle_rad: 0.5236          # the free angle, 30 deg: 153 N*m on the first stage; ASSUMED
      stiffness_nm_per_rad: 567.2       # 9.90 N*m/deg, so that both stages give 15.0 N*m/deg, the second stage of
                                        # Zhang et al. 2025 (INSTALLATIONS.md): 320 N*m at 41 deg
      damping_nms_per_rad: 0.5          # N*m*s/rad, the stage's own damping; as config/default.yaml, ASSUMED
    end_stop:                           # the arc springs go solid
      enabled: true                     # a DMF's springs reach their block length at high torque
      angle_rad: 0.96                   # 55 deg: 34 % of the 160 deg arc, a coil's travel to solid; ASSUMED
      stiffness_nm_per_rad: 50000.0     # N*m/rad, the coils solid; as config/default.yaml, ASSUMED
    control_plate:                      # the friction control plate (doc/dmf.md): no extra friction within a clearance,
                                        # friction beyond it, to damp the start's resonance passage without stiffening
                                        # idle (LuK and Valeo DMF guides, INSTALLATIONS.md)
      enabled: true                     # true: friction beyond a clearance from where it was last dragged
      friction_torque_nm: 15.0          # T_p, N*m, while it slides; ASSUMED
      clearance_rad: 0.1396             # alpha, rad: 8 deg of free travel, more than idle's twist swing (doc/dmf.md); ASSUMED
      stiffness_nm_per_rad: 5000.0      # k_p, N*m/rad, its drive tabs until it slides: T_p / k_p = 0.17 deg; ASSUMED
    clutch:                             # the friction clutch's characteristic (model/clutch.py, doc/model.md s8);
                                        # where it sits: its stage in driveline.stages
      engagement: [0.0, 0.1, 0.5, 1.0]  # command, 0 open ... 1 closed (pedal travel inverted)
      clamp_load_n: [0.0, 0.0, 2500.0, 8000.0]  # N, diaphragm spring load at each engagement: free travel to
                                        # 0.1, 8 kN closed, typical of a 240 mm clutch (LuK); ASSUMED
      slip_speed_rad_per_s: [0.0, 100.0]  # rad/s, where friction_coefficient is given (linear between)
      friction_coefficient: [0.27, 0.30]  # mu_c, organic facings 0.25-0.35 (INSTALLATIONS.md), rising with
                                        # slip: no judder
      static_peak: 1.0                  # locked capacity / sliding capacity at zero slip (Modelica's peak)
      effective_radius_m: 0.1013        # r_eff = 2/3 (r_o^3 - r_i^3)/(r_o^2 - r_i^2), r_o 120 mm, r_i 80 mm
      faces: 2                          # single dry plate; capacity closed 0.27 x 8 kN x 0.1013 m x 2 = 437.6 N*m
      lock_tolerance_rad_per_s: 1.0e-3  # rad/s, a slip this small at a step's end locks (the crossing located)
    vehicle:
      mass_kg: 1400.0                   # I_c = M r^2 at the wheels
      tyre_radius_m: 0.30               # rolling radius, 195/65 R15
    driveline:                          # the stages from the crank to the road, in order (model/stages.py, doc/dmf.md)
      stages: [engine, primary_flywheel, damper, secondary_flywheel, clutch, disc, input_shaft, gearbox, final_drive, drive_shafts, wheels, tyres, vehicle]  # in order
      engine:
        kind: engine                    # the crank; the engine's torque acts here (first stage)
        inertia_kg_m2: 0.05             # crank train of a 2.0 l four; ASSUMED
      primary_flywheel:
        kind: inertia                   # rigid on the crank, with the ring gear and the spring channel
        inertia_kg_m2: 0.075            # DMF primary; ASSUMED, so that primary : secondary = 1.0, within the
                                        # 0.7-1.1 recommended for start-up (Shock and Vibration 2019, INSTALLATIONS.md)
      damper:
        kind: damper                    # the arc springs: arc_spring.*, friction.* (the primary's grease channel)
      secondary_flywheel:
        kind: inertia                   # the flange that pushes the springs' ends, the friction face, the clutch
        inertia_kg_m2: 0.075            # secondary with clutch cover and pressure plate; ASSUMED
      clutch:
        kind: clutch                    # capacity from clutch.*, on the secondary (model/block_clutch.py)
      disc:
        kind: inertia                   # clutch disc without a damper (rigid), hub and the input shaft's share
        inertia_kg_m2: 0.01             # ASSUMED
      input_shaft:
        kind: shaft                     # hub to gearbox (as config/default.yaml)
        stiffness_nm_per_rad: 8000.0    # k_ts, input shaft
        damping_nms_per_rad: 1.0        # c_ts
      gearbox:
        kind: gearbox                   # ratios: gears.*
        inertia_kg_m2: 0.03             # gearbox, referred to its input
      final_drive:
        kind: differential              # gears.final_drive_ratio; the rest per side
        sides: 2                        # two driven wheels
      drive_shafts:
        kind: shaft                     # differential to each wheel, at the overall ratio G
        stiffness_nm_per_rad: 10000.0   # k_ds, each half shaft
        damping_nms_per_rad: 91.4663    # c_ds, as calibrated for config/default.yaml (the same car)
      wheels:
        kind: wheel                     # one per side
        inertia_kg_m2: 1.2              # each driven wheel: rim, tyre, brake disc
      tyres:
        kind: shaft                     # each wheel to the road (the vehicle)
        stiffness_nm_per_rad: 10000.0   # k_tyre, torsional/longitudinal compliance, each
        damping_nms_per_rad: 800.0      # c_tyre = C_x r^2 / v: slip stiffness 1e5 N at 40 km/h
      vehicle:
        kind: vehicle                   # vehicle.*, road.*
    gears:
      ratios: [3.583, 1.947, 1.290, 0.971, 0.795]   # forward, gearbox only
      reverse_ratio: -3.416             # gearbox only; negative: the output turns the other way
      final_drive_ratio: 5.158          # 3rd overall = 1.290 * 5.158 = 6.654 (paper s4.2)
    road:                               # all zero in the paper scenario
      rolling_resistance_coefficient: 0.0   # typ. 0.010-0.015
      drag_area_m2: 0.0                 # C_d * A, typ. 0.65
      air_density_kg_per_m3: 1.2        # kg/m^3, air at 20 C, sea level
      grade_rad: 0.0                    # rad, road slope, + uphill
      gravity_m_per_s2: 9.81            # m/s^2, standard gravity
    engine:                             # firing-order pulsation on top of the commanded torque (doc/vibration.md)
                                        #; off in the paper scenario
      pulsation: false                  # true: T_e = command + sum A_k cos(n_k theta_p + phi_k), theta_p the crank angle
      orders: [2.0]                     # per crank revolution; 2 = a four-cylinder four-stroke's firing order
      amplitudes_nm: [60.0]             # plausible, not from a measured engine: part load, 60 % of the paper's 100 N*m;
                                        # a four-cylinder's 2nd-order gas torque is of the order of its mean torque
      phases_rad: [0.0]                 # rad, phi_k of each order at theta_p = 0
      # the engine's own torque (model/engine.py, doc/model.md s7), per 1 ms tick from the crank speed
      model: torque_source              # torque_source: the command is the torque (as in the paper) | combustion
      drag_nm: 10.0                     # N*m, motoring drag's constant part: FMEP ~0.6 bar x 2.0 l / 4 pi
                                        # (Heywood, Internal Combustion Engine Fundamentals, ch. 13); ASSUMED
      drag_nms_per_rad: 0.02            # N*m*s/rad: +12.6 N*m at 6000 rpm (FMEP ~1.4 bar there); ASSUMED
      full_load_speed_rpm: [0.0, 1000.0, 1750.0, 4500.0, 6000.0, 6500.0]  # rpm, the full-load curve's speeds
      full_load_torque_nm: [120.0, 200.0, 320.0, 320.0, 260.0, 200.0]     # N*m: a 2.0 l turbo four of 320 N*m
                                        # (issue 36's engine), plausible shape, not a measured one; ASSUMED
      idle_speed_rpm: 800.0             # rpm, the idle governor's target
      governor_kp_nms_per_rad: 2.0      # N*m per rad/s: with ~0.22 kg*m^2 in neutral, ~0.1 s; ASSUMED
      governor_ki_nm_per_rad: 10.0      # N*m per rad of integrated speed error (Ti = kp / ki = 0.2 s); ASSUMED
      governor_max_torque_nm: 60.0      # N*m, the idle controller's torque reserve (air and ignition at idle),
                                        # not the full load: a clutch let in fast at idle stalls; ASSUMED
      starter_torque_nm: 60.0           # N*m at the crank at standstill (pinion torque x ring-gear ratio ~12); ASSUMED
      starter_free_speed_rpm: 300.0     # rpm, where the starter's linear torque-speed line reaches 0
      firing_speed_rpm: 200.0           # rpm, fuel and ignition from this crank speed on
      starter_cutout_rpm: 500.0         # rpm, the starter disengages once the running engine passes this
      stall_speed_rpm: 300.0            # rpm, a running engine below this (starter out) stalls
    # --- integrator: how the model is solved, not what it is ------------------------------------
    integrator:
      time_step_s: 0.001                # the grid step: inputs change and outputs are recorded on it, and no
                                        # substep is longer (doc/integrator.md); one per 1 ms publish tick
      error_control: true               # false: fixed steps of time_step_s (the linearisation in `modes` uses them)
      error_estimate: divided_differences  # of each substep's local error: divided_differences (of the last
                                        # substeps' velocities, no extra solve) or step_doubling (doc/integrator.md)
      relative_tolerance: 1.0e-3        # local error per step, relative to a torque (relative_to), ...
      absolute_tolerance_nm: 0.01       # ... plus this, in N*m of torque-equivalent error (doc/integrator.md)
      relative_to: damper_or_engine_torque  # the torque rtol is of: the larger of the damper's and the engine's
                                        # now, or (damper_torque) the damper's alone (doc/integrator.md)
      hold_at_zero_windup: grid_step    # where the consistent chain's wind-up crosses 0, what is kept at 0.25 ms
                                        # whatever its estimate: the rest of the grid step or the substep alone
      bristle_estimate: ramp            # the bristle states' error in divided_differences: the kept state against
                                        # the one along the velocity's ramp (ramp), or h^2/2 z'' x 4 (second_difference)
      friction_passes: 2                # solves per step at most for the friction: another pass, linearised at the
                                        # new end velocity, where a coil reverses or breaks away (4: fixed steps of
                                        # 0.25 ms at 6000 rpm stay within 0.2 %, doc/integrator.md) ...
      friction_tolerance: 1.0e-3        # ... unless the last pass already has f within this x mu_s |N|
      friction_step: midpoint           # a sliding coil's friction over a step: N_i at the step's start and g at its
                                        # end velocity (end), or both at the step's middle (midpoint; doc/integrator.md);
                                        # the clutch's mu_c at the step's start slip (end) or its mean slip (midpoint)
      coarsening: margin                # when the next substep may be twice as long (divided_differences): after an
                                        # estimate below 0.02 tolerances (margin), or when each term grown by its order
                                        # (x8 the trapezoid's, x4 the bristles') stays below 0.3 (by_order)
    # --- scenarios: the built-in experiments' inputs ---------------------------------------------
    paper_step:                         # paper s4.2 / doc/model.md s5 experiment 1
      initial_vehicle_speed_m_per_s: 11.1111111  # 40 km/h
      gear: 3                           # paper s4.2: 3rd gear
      step_time_s: 0.05                 # s, when the engine torque steps
      engine_torque_before_nm: 0.0      # N*m, before the step
      engine_torque_after_nm: 100.0     # N*m, after the step (paper s4.2)
      duration_s: 0.6                   # s, the run's length
    tip_out:                            # after paper_step's tip-in, a tip-out into coast (doc/model.md s6)
      time_s: 0.35                      # the tip-in's transient has settled by then
      engine_torque_nm: -50.0           # engine braking, as in issue 14's tip-out
      duration_s: 0.7                   # s, the run's length, tip-in and tip-out
    engine_start:                       # neutral, from rest: starter, first firings, the governor to idle
      key_on_s: 0.1                     # s, when the start is requested (engine.model combustion is implied)
      duration_s: 2.0                   # s, the run's length
    idle:                               # neutral, idling at engine.idle_speed_rpm under the governor
      duration_s: 2.0                   # s, the run's length (engine.pulsation: true for the firing pulses)
    launch:                             # standstill in 1st, the engine idling, clutch open: pedal and clutch ramps
      gear: 1                           # the launch gear (1st)
      start_s: 0.2                      # s, when both ramps begin
      clutch_delay_s: 0.0               # s, the engagement's ramp begins this much after the pedal's: a racing
                                        # start revs the engine first (0: together)
      clutch_time_s: 1.5                # s, the engagement's ramp from 0 to 1
      pedal: 0.5                        # of full load, where the pedal ramp ends
      pedal_time_s: 0.5                 # s, the pedal's ramp from 0
      duration_s: 2.0                   # s, the run's length
    stall:                              # the launch's start with too fast a release and no pedal
      clutch_time_s: 0.1                # s, the engagement's ramp from 0 to 1
      duration_s: 1.5                   # s, the run's length
    bench:                              # doc/model.md s5 experiment 2, test bench
      engine_speed_rad_per_s: 209.44    # 2000 rpm, held on both sides
      amplitude_rad: 0.15               # half stroke of the prescribed wind-up
      mean_windup_rad: 0.15             # stroke from 0 to 0.3 rad, as in the paper's Fig. 9
      frequency_hz: 2.0                 # Hz, of the prescribed wind-up (paper Fig. 9)
      cycles: 3                         # the last one is evaluated

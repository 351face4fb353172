# The dual-mass flywheel's design (doc/dmf.md): the first stage's rate, the inner spring's free
# angle, the friction control plate's torque and clearance and the grease channel's friction
# coefficient, 3 x 2 x 3 x 3 x 2 = 108 designs with config/dmf.yaml. Each design runs the three
# load cases a DMF is sized for: the engine start in neutral (its peak twist), a racing start in
# 1st (the springs' peak load: the engine revved at full pedal, the clutch dumped 0.2 s later over
# 0.1 s) and idle in 3rd at 800 rpm and 50 N*m (the gearbox input's 2nd-order speed amplitude:
# isolation). Feasible: the coils never solid, neither at the start nor at the launch. The Pareto
# front: the speed fluctuation at idle against the launch's peak (a soft spring isolates, a stiff one stays off the stop).
#   clutch-damper sweep dmf_design --out out/dmf_design
study:
  name: dmf_design
  description: the DMF's start-up twist, launch peak and idle isolation against its stages, plate and channel friction
  config: ../dmf.yaml
  scenario: engine_start
  axes:
    arc_spring.rate_n_per_m: {start: 9000.0, stop: 24000.0, num: 3}   # n_s R^2 k 180 .. 480 N*m/rad (3.1 .. 8.4 N*m/deg)
    arc_spring.inner.free_angle_rad: [0.35, 0.5236]                    # the inner spring's free angle 20, 30 deg
    control_plate.friction_torque_nm: [5.0, 15.0, 30.0]                # the plate's T_p
    control_plate.clearance_rad: [0.0698, 0.1396, 0.2094]              # its clearance, 4, 8, 12 deg
    friction.static_coefficient: [0.05, 0.10]                          # greased steel on steel
  tie:
    friction.kinetic_coefficient: friction.static_coefficient          # the flat Stribeck curve of config/dmf.yaml
  metrics: [max_windup_rad, end_stop_margin_rad, peak_damper_torque_nm, friction_heat_j, plate_heat_j,
            lowest_engine_speed_rpm, energy_residual_relative]
  also:
    launch:                                                            # the racing start of config/studies/dmf_launch.yaml
      scenario: launch
      duration_s: 1.0
      set: {launch.pedal: 1.0, launch.pedal_time_s: 0.1, launch.clutch_delay_s: 0.2, launch.clutch_time_s: 0.1}
      metrics: [peak_damper_torque_nm, end_stop_margin_rad, energy_residual_relative]
    idle:                                                              # doc/dmf.md's isolation table at 800 rpm
      isolation: {gear: 3, engine_speed_rpm: 800.0, mean_torque_nm: 50.0}
      metrics: [gearbox_speed_amplitude_rpm, gearbox_to_engine_speed_ratio]
  design:
    minimise: [idle.gearbox_speed_amplitude_rpm, launch.peak_damper_torque_nm]  # isolation against the launch load
    constraints:
      end_stop_margin_rad: {min: 0.0}
      launch.end_stop_margin_rad: {min: 0.0}

# The dual-mass flywheel's start-up (doc/dmf.md): the first stage's rate, the second stage's free
# angle, the friction control plate's torque and clearance and the grease channel's friction
# coefficient, 3 x 2 x 3 x 3 x 2 = 108 engine starts in neutral with config/dmf.yaml. Feasible:
# the coils never solid (end_stop_margin_rad >= 0). The softest first stage isolates idle best
# (doc/dmf.md), so it is minimised with the start's peak twist.
# Not here: isolation at idle and the launch's peak as metrics (a case runs one scenario).
#   clutch-damper sweep dmf_design --out out/dmf_design
study:
  name: dmf_design
  description: the DMF's start-up against its first-stage rate, free angle and channel friction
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
  design:
    minimise: [arc_spring.rate_n_per_m, max_windup_rad]
    constraints:
      end_stop_margin_rad: {min: 0.0}

# The dual-mass flywheel's launch peak (doc/dmf.md): a racing start in 1st (the engine revved at
# full pedal, the clutch dumped 0.2 s later over 0.1 s) with config/dmf.yaml, against the first
# stage's rate, the second stage's free angle, the friction control plate's torque and the
# clutch's clamp load, 3 x 2 x 2 x 3 = 36 launches. The peak damper torque is the load the springs
# are sized for; the end-stop margin says whether they go solid. dmf_design's engine start runs
# one scenario per case, so the launch is a study of its own.
#   clutch-damper sweep dmf_launch --out out/dmf_launch
study:
  name: dmf_launch
  description: the DMF's racing-start peak against its first-stage rate, free angle, plate and clutch
  config: ../dmf.yaml
  scenario: launch
  duration_s: 1.0
  set:
    launch.pedal: 1.0                                                  # full load
    launch.pedal_time_s: 0.1                                           # s
    launch.clutch_delay_s: 0.2                                         # s: the engine revs first
    launch.clutch_time_s: 0.1                                          # s: the clutch dumped
  axes:
    arc_spring.rate_n_per_m: {start: 9000.0, stop: 24000.0, num: 3}   # n_s R^2 k 180 .. 480 N*m/rad
    arc_spring.inner.free_angle_rad: [0.35, 0.5236]                    # the inner spring's free angle 20, 30 deg
    control_plate.friction_torque_nm: [5.0, 30.0]                      # the plate's T_p
    clutch.clamp_load_n: [[0.0, 0.0, 2500.0, 8000.0], [0.0, 0.0, 3200.0, 10240.0], [0.0, 0.0, 4000.0, 12800.0]]
                                                                       # closed 1.37, 1.75, 2.19 x the engine's 320 N*m
  metrics: [peak_damper_torque_nm, peak_time_s, max_windup_rad, end_stop_margin_rad, clutch_energy_j,
            lowest_engine_speed_rpm, energy_residual_relative]

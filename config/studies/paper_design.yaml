# The paper's design question (s1): "deliver the maximum torque within the limited range of
# angular displacement and have a stiffness as low as possible". 10 damper rates x 10 friction
# coefficients x 10 engine torque steps = 1000 runs of the paper's tip-in (doc/model.md s5).
# Feasible: the peak damper torque within a 300 N*m capacity and the wind-up within the end
# stop (end_stop.angle_rad, 0.45 rad). Per torque step: the lowest feasible damper rate.
#   clutch-damper sweep paper_design --out out/paper_design
study:
  name: paper_design
  scenario: paper_step
  duration_s: 0.4                     # the overshoot is over by 0.25 s (doc/showcase.md)
  axes:
    arc_spring.rate_n_per_m: {start: 12000.0, stop: 39000.0, num: 10}   # k_td 194 .. 1680 N*m/rad
    friction.static_coefficient: {start: 0.0, stop: 0.18, num: 10}
    paper_step.engine_torque_after_nm: {start: 40.0, stop: 220.0, num: 10}
  tie:
    friction.kinetic_coefficient: friction.static_coefficient   # mu_k = mu_s: the default's flat Stribeck curve
  metrics: [peak_damper_torque_nm, peak_time_s, max_windup_rad, end_stop_margin_rad, settling_time_s,
            max_normal_force_n, friction_heat_j, far_end_compression_ratio, energy_residual_relative]
  design:
    minimise: [arc_spring.rate_n_per_m, peak_damper_torque_nm]
    constraints:
      peak_damper_torque_nm: {max: 300.0}
      end_stop_margin_rad: {min: 0.0}
    group_by: paper_step.engine_torque_after_nm

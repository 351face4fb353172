# Where the spring compresses unevenly (paper s4.3: displacements "not linear because of the
# friction", the terminal coil "partly inactive"). On the test bench (doc/model.md s5, experiment 2;
# the stroke 0 -> 0.3 rad at 2 Hz), friction coefficient x engine speed; the metrics
# far_end_compression_ratio and far_end_share say, at the peak torque, how much the segment at
# the unloaded end is compressed against the loaded end's and against the mean (1: linear).
#   clutch-damper sweep uneven_compression --out out/uneven_compression
study:
  name: uneven_compression
  scenario: bench_hysteresis
  axes:
    friction.static_coefficient: [0.0, 0.03, 0.07, 0.1, 0.15, 0.2]
    bench.engine_speed_rad_per_s: {start: 104.72, stop: 628.32, num: 6}   # 1000 .. 6000 rpm
  tie:
    friction.kinetic_coefficient: friction.static_coefficient            # mu_k = mu_s, as the default
  metrics: [far_end_compression_ratio, far_end_share, peak_damper_torque_nm, loop_area_j,
            equivalent_stiffness_nm_per_rad, loop_shape_ratio, max_normal_force_n, friction_heat_j,
            energy_residual_relative]

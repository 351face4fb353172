# Robustness of the driveline controllers over the spread of dampers and vehicles production
# builds (issue 22): each case's plant in closed loop (in process, 1 ms) with the controllers of
# the nominal plant: the anti-jerk law and the one designed from the linearised plant
# (design-controller, designed once on the nominal plant for the profiles' gears), on the tip-in
# and on the tip-in with a 3 -> 4 shift (studies/loops.py).  The ranges:
#   arc-spring rate +-15 %, spring mass +-10 %, vehicle mass +-20 %, tyre stiffness +-20 %: the
#     issue's ranges (no source of our own for them);
#   friction coefficient 0.05-0.12 (mu_k = mu_s): greased steel on steel is 0.05-0.10
#     (Bhushan, Tribology, as config/default.yaml cites), and 0.12 for a worn or dry guide.
#   clutch-damper sweep robustness --out out/robustness
study:
  name: robustness
  closed_loop:
    controllers: [open_loop, anti_jerk, designed]   # the open loop: what the shift step is compared with
    profiles: [tip_in, tip_in_shift]
    period_ticks: 1
  samples:
    method: latin_hypercube
    count: 500
    seed: 1
    parameters:
      arc_spring.rate_n_per_m: {low: 23800.0, high: 32200.0}     # 28 000 +-15 %
      friction.static_coefficient: {low: 0.05, high: 0.12}
      arc_spring.mass_kg: {low: 0.108, high: 0.132}               # 0.12 +-10 %
      vehicle.mass_kg: {low: 1120.0, high: 1680.0}                # 1400 +-20 %
      driveline.tyres.stiffness_nm_per_rad: {low: 8000.0, high: 12000.0}     # 10 000 +-20 %
  tie:
    friction.kinetic_coefficient: friction.static_coefficient

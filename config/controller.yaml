# driveline_controller: the anti-jerk controller that closes the loop around damper_node
# (doc/closed-loop.md).  Its gains are not here: they are derived from the plant's parameter
# set (plant_parameters_file) and the design damping ratio, in clutch_damper_ros/control/, or
# (designed) read from the gain schedule that clutch-damper design-controller wrote.
driveline_controller:
  ros__parameters:
    controller: anti_jerk               # open_loop | feedback | shaping | anti_jerk | designed (control/controllers.py)
    period_ticks: 1                     # the controller task runs every N plant ticks (1 ms each); set the
                                        # plant's lockstep_period_ticks to the same N
    damping_ratio: 0.7071               # design damping ratio of the shuffle mode: 1/sqrt(2), the textbook
                                        # optimum of a second-order mode (no tuning to a test)
    plant_parameters_file: ""           # the plant's parameter set the gains come from; "" = config/default.yaml
    schedule_file: ""                   # designed: the gain schedule (schedule.json of clutch-damper design-controller)
    demand:
      source: profile                   # profile (built in) | topic (driver_demand, std_msgs/Float64, N*m)
      profile: tip_in                   # tip_in: paper_step.* (0 -> 100 N*m at 0.05 s, 40 km/h, 3rd) | tip_in_shift
      shift_time_s: 0.4                 # tip_in_shift: shift at this simulated time [s] ...
      shift_gear: 4                     # ... to this gear, demand held
    command: combined                   # combined: one stamped powertrain_cmd (sensor_msgs/JointState) per period |
                                        # separate: engine_torque_cmd (+ gear_cmd when the gear changes)

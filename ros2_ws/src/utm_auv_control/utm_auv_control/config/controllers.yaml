# Default parameters of the three controller nodes, written by scripts/param_files.py from
# their declarations (each loop's controller PARAMETERS, loop_runtime's COMMON_SPECS and the
# loop's own, controller_node.NODE_PARAMETERS); tests/test_config_files.py keeps them in
# step. Each key ends with its unit; each comment: description, unit, range (enforced at
# start and on every set).
#   ros2 run utm_auv_control heading_controller --ros-args --params-file <this file>
#   python3 scripts/heading_controller.py --ros-args --params-file <this file>
#   ros2 param set /auv/heading_controller kp_rad_per_rad 1.2        (takes effect at once)
/**/speed_controller:
  ros__parameters:
    kp_rad_s_per_m_s: 500.0                       # proportional gain: shaft speed per surge speed error (rad/s)/(m/s) [0, 10000] (run time)
    ki_rad_s_per_m: 20.0                          # integral gain: shaft speed per integrated surge speed error (rad/s)/m [0, 10000] (run time)
    feedforward: true                             # add n_ff = u_setpoint / feedforward_coefficient_m_per_rad to the command (run time)
    feedforward_coefficient_m_per_rad: 0.012      # straight-run steady-state speed per shaft speed, u = c * n m/rad [0.0001, 1] (run time)
    max_rpm: 1500.0                               # shaft speed command limit (symmetric); the command itself is in rad/s rpm [1, 3000] (run time)
    control_period_s: 0.2                         # time between updates (the node decimates its input samples to it) s [0.001, 10] (run time)
    max_dt_s: 1.0                                 # longest gap between input stamps still integrated; longer gaps (stale inputs) integrate nothing s [0.001, 60] (run time)
    sync_slop_s: 0.025                            # largest stamp difference between paired inputs (0 = exact) s [0, 1] (run time)
    lockstep: false                               # pair each sample with the setpoint of the same stamp (run time)
    input_timeout_s: 1.0                          # an input with no valid sample for this long is stale: the loop flies its safe output until every input is fresh again s [0.05, 60] (run time)
    frozen_timeout_s: 2.0                         # an input whose value has not changed at all for this long is frozen, hence stale (0 = no frozen check) s [0, 60] (run time)
    saturation_warn_time_s: 5.0                   # output saturated for longer than this is a WARN diagnostic s [0.1, 3600] (run time)
    diagnostics_period_s: 1.0                     # time between /diagnostics reports (node clock) s [0.05, 60] (run time)
    best_effort_inputs: false                     # subscribe sensors and setpoints BEST_EFFORT (across a lossy link: no waiting for repairs; read at start) (run time)
    safe_output_rad_s: 104.71975511965977         # propeller command while the DVL is stale (keeps way on so the fins still steer; 1000 rpm); within +-max_rpm rad/s [-314.159, 314.159] (run time)
    topic_namespace: ""                           # prefix for all topics; empty = the node namespace
    trusted_sources: ["sensors/*=plant", "setpoint/*=mission", "safety/stage=mission"]  # the only publishers whose inputs are used, 'topic=node[|node]' ('*' at the end: every topic with that prefix; node names relative to the node's namespace unless they start with '/'; a topic without an entry takes any publisher); others are reported as an ERROR on /diagnostics and ignored

/**/heading_controller:
  ros__parameters:
    kp_rad_per_rad: 1.5                           # proportional gain: rudder per heading error rad/rad [0, 100] (run time)
    ki_rad_per_rad_per_s: 0.02                    # integral gain: rudder per integrated heading error rad/(rad s) [0, 100] (run time)
    kd_rad_per_rad_s: 10.0                        # yaw-rate damping gain: rudder per gyro yaw rate rad/(rad/s) [0, 1000] (run time)
    integral_band_rad: 0.05235987755982989        # the integrator only runs while |heading error| <= integral_band (pi: always) rad [0, 3.14159] (run time)
    turn_latch_band_rad: 0.17453292519943295      # a heading error within this of +-pi latches the direction of the turn until |error| < pi - 2 turn_latch_band (0: no latch) rad [0, 0.785398] (run time)
    heading_filter_time_s: 2.0                    # complementary filter of compass and gyro: the compass corrects the gyro-propagated heading within this time (0: the compass as it comes) s [0, 60] (run time)
    rate_filter_time_s: 0.3                       # low-pass time constant of the gyro yaw rate (0: none) s [0, 10] (run time)
    output_deadband_rad: 0.003490658503988659     # the rudder command moves only when the demand leaves +-this of it (0: none) rad [0, 0.0872665] (run time)
    max_rudder_rad: 0.3490658503988659            # rudder command limit (symmetric) rad [0.001, 1.5708] (run time)
    law: "pid"                                    # control law: 'pid' (kp, ki, ...) or 'sliding_mode' (smc_*, sliding_mode.py); chosen at start
    smc_k: [1.3904810514874952, 0.0]              # sliding mode: equivalent-control gains on (yaw rate r, heading deviation psi - psi_d) rad/(rad/s), rad/rad [-1000, 1000] (run time)
    smc_surface: [-8.154896505717778, -1.6309793011435558]  # sliding mode: the surface sigma = s . (yaw rate r, heading deviation psi - psi_d), s . b = 1 (scripts/design_loops.py) s^2, s [-1000, 1000] (run time)
    smc_switching_gain_rad: 0.2                   # sliding mode: the switching term eta sat(sigma / phi), eta rad [0, 1] (run time)
    smc_boundary_layer_rad_times_s: 0.14189519919948934  # sliding mode: the boundary layer phi of sat(sigma / phi) rad s [1e-6, 100] (run time)
    smc_max_error_rad: 0.3490658503988659         # sliding mode: the heading deviation in the surface is clipped to +-this (bounds the turn rate the surface asks for) rad [0.01, 3.14159] (run time)
    control_period_s: 0.1                         # time between updates (the node decimates its input samples to it) s [0.001, 10] (run time)
    max_dt_s: 1.0                                 # longest gap between input stamps still integrated; longer gaps (stale inputs) integrate nothing s [0.001, 60] (run time)
    sync_slop_s: 0.025                            # largest stamp difference between paired inputs (0 = exact) s [0, 1] (run time)
    lockstep: false                               # pair each sample with the setpoint of the same stamp (run time)
    input_timeout_s: 1.0                          # an input with no valid sample for this long is stale: the loop flies its safe output until every input is fresh again s [0.05, 60] (run time)
    frozen_timeout_s: 2.0                         # an input whose value has not changed at all for this long is frozen, hence stale (0 = no frozen check) s [0, 60] (run time)
    saturation_warn_time_s: 5.0                   # output saturated for longer than this is a WARN diagnostic s [0.1, 3600] (run time)
    diagnostics_period_s: 1.0                     # time between /diagnostics reports (node clock) s [0.05, 60] (run time)
    best_effort_inputs: false                     # subscribe sensors and setpoints BEST_EFFORT (across a lossy link: no waiting for repairs; read at start) (run time)
    safe_output_rad: 0.0                          # rudder command while the compass or gyro is stale (0 = neutral); within +-max_rudder_rad rad [-1.5708, 1.5708] (run time)
    topic_namespace: ""                           # prefix for all topics; empty = the node namespace
    trusted_sources: ["sensors/*=plant", "setpoint/*=mission", "safety/stage=mission"]  # the only publishers whose inputs are used, 'topic=node[|node]' ('*' at the end: every topic with that prefix; node names relative to the node's namespace unless they start with '/'; a topic without an entry takes any publisher); others are reported as an ERROR on /diagnostics and ignored

/**/depth_controller:
  ros__parameters:
    kp_rad_per_m: 0.09                            # outer loop proportional gain: pitch command per depth error rad/m [0, 10] (run time)
    ki_rad_per_m_per_s: 0.002                     # outer loop integral gain: pitch command per integrated depth error rad/(m s) [0, 10] (run time)
    integral_band_m: 0.3                          # the outer integrator only runs while |depth error| <= integral_band (1000: always) m [0, 1000] (run time)
    max_pitch_rad: 0.2617993877991494             # pitch command limit (symmetric) rad [0.001, 0.785398] (run time)
    k_theta_rad_per_rad: 2.0                      # inner loop gain: stern plane per pitch error rad/rad [0, 100] (run time)
    k_q_rad_per_rad_s: 2.0                        # inner loop damping gain: stern plane per gyro pitch rate rad/(rad/s) [0, 1000] (run time)
    depth_filter_time_s: 0.5                      # low-pass time constant of the pressure depth (0: none) s [0, 60] (run time)
    pitch_filter_time_s: 1.0                      # complementary filter of inclinometer and gyro: the inclinometer corrects the gyro-propagated pitch within this time (0: the inclinometer as it comes) s [0, 60] (run time)
    rate_filter_time_s: 0.3                       # low-pass time constant of the gyro pitch rate (0: none) s [0, 10] (run time)
    output_deadband_rad: 0.003490658503988659     # the stern plane command moves only when the demand leaves +-this of it (0: none) rad [0, 0.0872665] (run time)
    max_stern_plane_rad: 0.3490658503988659       # stern plane command limit (symmetric) rad [0.001, 1.5708] (run time)
    law: "pid"                                    # control law: 'pid' (kp, ki, ...) or 'sliding_mode' (smc_*, sliding_mode.py); chosen at start
    smc_k: [1.0021332362691593, -0.4432850483749301, 0.0]  # sliding mode: equivalent-control gains on (pitch rate q, pitch theta, depth deviation z - z_d) rad/(rad/s), rad/rad, rad/m [-1000, 1000] (run time)
    smc_surface: [-5.607675618953621, -4.21897980865329, 0.5263352802570153]  # sliding mode: the surface sigma = s . (pitch rate q, pitch theta, depth deviation z - z_d), s . b = 1 (scripts/design_loops.py) s^2, s, s^2/m [-1000, 1000] (run time)
    smc_switching_gain_rad: 0.2                   # sliding mode: the switching term eta sat(sigma / phi), eta rad [0, 1] (run time)
    smc_boundary_layer_rad_times_s: 0.26316764012850763  # sliding mode: the boundary layer phi of sat(sigma / phi) rad s [1e-6, 100] (run time)
    control_period_s: 0.1                         # time between updates (the node decimates its input samples to it) s [0.001, 10] (run time)
    max_dt_s: 1.0                                 # longest gap between input stamps still integrated; longer gaps (stale inputs) integrate nothing s [0.001, 60] (run time)
    sync_slop_s: 0.025                            # largest stamp difference between paired inputs (0 = exact) s [0, 1] (run time)
    lockstep: false                               # pair each sample with the setpoint of the same stamp (run time)
    input_timeout_s: 1.0                          # an input with no valid sample for this long is stale: the loop flies its safe output until every input is fresh again s [0.05, 60] (run time)
    frozen_timeout_s: 2.0                         # an input whose value has not changed at all for this long is frozen, hence stale (0 = no frozen check) s [0, 60] (run time)
    saturation_warn_time_s: 5.0                   # output saturated for longer than this is a WARN diagnostic s [0.1, 3600] (run time)
    diagnostics_period_s: 1.0                     # time between /diagnostics reports (node clock) s [0.05, 60] (run time)
    best_effort_inputs: false                     # subscribe sensors and setpoints BEST_EFFORT (across a lossy link: no waiting for repairs; read at start) (run time)
    water_density_kg_m3: 1025.0                   # density of the water column above the vehicle kg/m^3 [990, 1050] (run time)
    atmospheric_pressure_pa: 101325.0             # atmospheric pressure at the surface Pa [80000, 110000] (run time)
    gravity_m_s2: 9.81                            # local gravity m/s^2 [9.7, 9.9] (run time)
    safe_output_rad: -0.08726646259971647         # stern plane command while pressure, inclinometer or gyro is stale: negative = nose up, so the vehicle rises (-5 deg); within +-max_stern_plane_rad rad [-1.5708, 1.5708] (run time)
    max_depth_m: 100.0                            # depth setpoints deeper than this are refused (the supervisor envelope: keep it equal to the mission node's max_depth_m) m [0, 1000] (run time)
    topic_namespace: ""                           # prefix for all topics; empty = the node namespace
    trusted_sources: ["sensors/*=plant", "setpoint/*=mission", "safety/stage=mission"]  # the only publishers whose inputs are used, 'topic=node[|node]' ('*' at the end: every topic with that prefix; node names relative to the node's namespace unless they start with '/'; a topic without an entry takes any publisher); others are reported as an ERROR on /diagnostics and ignored

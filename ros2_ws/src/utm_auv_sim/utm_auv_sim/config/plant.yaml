# Default parameters of the plant node, written by `python3 -m utm_auv_sim.plant_config`
# from its declarations (utm_auv_sim/plant_config.py PARAMETERS; tests/test_config_files.py
# keeps the two in step). Each comment: description, unit, range (enforced at start and
# on every set). Nested keys are ROS's dotted names (safe_commands.rudder). Use with
#   ros2 run utm_auv_sim plant --ros-args --params-file <this file>
#   python3 scripts/plant.py --ros-args --params-file <this file>
/**/plant:
  ros__parameters:
    vehicle_file: ""                              # vehicle YAML; empty = the package default (NPS AUV II)
    mss_head_signs: false                         # reproduce the two sign regressions of the newest MSS file
    integration_rate_hz: 100.0                    # model integration rate (RK4 step = 1/rate; a whole number of nanoseconds per step) Hz [1, 1000]
    time_mode: "realtime"                         # 'realtime' (wall clock, no /clock), 'sim' (publishes /clock at every model step, runs real_time_factor x wall clock) or 'lockstep' (publishes /clock at every sensor instant, as fast as the graph computes)
    lockstep_commands:
      propeller_hz: 10.0                          # lockstep: rate at which the plant awaits propeller commands, stamped with the instant (the controller's trigger rate, dividing the integration rate; 0 = not awaited) Hz [0, 1000]
      rudder_hz: 10.0                             # lockstep: rate at which the plant awaits rudder commands, stamped with the instant (the controller's trigger rate, dividing the integration rate; 0 = not awaited) Hz [0, 1000]
      stern_plane_hz: 10.0                        # lockstep: rate at which the plant awaits stern_plane commands, stamped with the instant (the controller's trigger rate, dividing the integration rate; 0 = not awaited) Hz [0, 1000]
      bow_planes_hz: 0.0                          # lockstep: rate at which the plant awaits bow_planes commands, stamped with the instant (the controller's trigger rate, dividing the integration rate; 0 = not awaited) Hz [0, 1000]
    lockstep_timeout_s: 5.0                       # lockstep: wall time to wait for a due command before reporting an error and going on with the last command (settable at run time) s [0.01, 3600] (run time)
    recorder_ack_topic: ""                        # lockstep: the bag recorder's acknowledgement topic (rosgraph_msgs/Clock); the plant passes instant t only once the recorder has acknowledged t - recorder_max_lag_s; '' = the recorder is not in the barrier
    recorder_max_lag_s: 1.0                       # lockstep: sim time the recorder may be behind the plant s [0.001, 60]
    real_time_factor: 10.0                        # sim time per wall time in time_mode 'sim' (settable at run time there) [0.001, 1000] (run time)
    wait_for_subscribers:
      all: 0                                      # do not start the clock until every topic has at least this many subscribers [0, 1000]
      sensors:
        compass: 0                                # do not start the clock until sensors/compass has this many subscribers [0, 1000]
        gyro: 0                                   # do not start the clock until sensors/gyro has this many subscribers [0, 1000]
        inclinometer: 0                           # do not start the clock until sensors/inclinometer has this many subscribers [0, 1000]
        pressure: 0                               # do not start the clock until sensors/pressure has this many subscribers [0, 1000]
        dvl: 0                                    # do not start the clock until sensors/dvl has this many subscribers [0, 1000]
        propeller: 0                              # do not start the clock until sensors/propeller has this many subscribers [0, 1000]
      ground_truth:
        odometry: 0                               # do not start the clock until ground_truth/odometry has this many subscribers [0, 1000]
        fins: 0                                   # do not start the clock until ground_truth/fins has this many subscribers [0, 1000]
    duration_s: 0.0                               # stop after this much simulated time (0 = run until stopped) s [0, 1e9]
    compass_rate_hz: 10.0                         # compass output rate (must divide the integration rate) Hz [0.001, 1000]
    gyro_rate_hz: 10.0                            # rate gyro output rate Hz [0.001, 1000]
    inclinometer_rate_hz: 10.0                    # inclinometer output rate Hz [0.001, 1000]
    pressure_rate_hz: 10.0                        # pressure sensor output rate Hz [0.001, 1000]
    dvl_rate_hz: 10.0                             # DVL output rate Hz [0.001, 1000]
    propeller_rate_hz: 10.0                       # propeller speed counter output rate Hz [0.001, 1000]
    ground_truth_rate_hz: 10.0                    # ground-truth odometry and fin angle rate Hz [0.001, 1000]
    environment_file: ""                          # sensor errors and ocean current YAML; '' = the package default (config/environment.yaml), 'ideal' = config/ideal.yaml
    seed: 0                                       # seed of every random process (sensor errors, random current) [0, 9223372036854775807]
    command_timeout_s: 2.0                        # plant time without commands on a controlled channel before its safe value is applied (0 = never) s [0, 3600]
    safe_commands:
      rudder_rad: 0.0                             # rudder angle applied when its commands stop (within the vehicle's fin limit) rad [-1.5708, 1.5708]
      stern_plane_rad: 0.0                        # stern plane angle applied when its commands stop (within the vehicle's fin limit) rad [-1.5708, 1.5708]
      propeller_rad_s: 0.0                        # shaft speed applied when its commands stop (within the vehicle's propeller limit) rad/s [-1000, 1000]
    faults_file: ""                               # YAML with a 'faults' list (e.g. the mission file); '' = none
    wait_for_commands_s: 0.0                      # realtime/sim: before the clock starts, wait up to this long (wall time) until every controlled channel has a matched command publisher; lockstep: the first instant waits up to this long (at least lockstep_timeout_s) for its commands, while the matches complete s [0, 3600]
    command_sources: ["cmd/propeller=speed_controller", "cmd/rudder=heading_controller", "cmd/stern_plane=depth_controller", "cmd/bow_planes=depth_controller"]  # the only publishers whose commands are used, 'topic=node[|node]' (node names relative to the plant's namespace unless they start with '/'; a topic without an entry takes any publisher); others are reported as an ERROR on /diagnostics and ignored
    max_command_rate_hz: 50.0                     # commands per publisher and channel beyond this average rate on the plant clock (burst 100: a lagging controller catching up) are dropped and reported Hz [0.01, 1e6]
    command_max_age_s: 2.0                        # time_mode 'realtime': commands stamped more than this before the plant clock are refused; in every mode a command stamped after the plant clock (lockstep: more than this after the instant being computed) is refused ('sim' only warns about lagging commands: its lag is the machine falling behind) s [0.001, 3600]
    best_effort_commands: false                   # subscribe the commands BEST_EFFORT (controllers across a lossy link; not with lockstep)
    initial_speed_m_s: 1.0                        # initial surge speed (> 0: the surge model needs u > 0) m/s [0.001, 3]
    initial_depth_m: 10.0                         # initial depth, positive down m [0, 11000]
    initial_heading_rad: 0.0                      # initial heading, clockwise from north rad [-6.28319, 6.28319]
    initial_shaft_speed_rad_s: -1.0               # initial propeller speed; < 0 = the speed that holds initial_speed_m_s (within the vehicle's propeller limit) rad/s [-1, 1000]
    water_density_kg_m3: 1025.0                   # water density for the pressure sensor kg/m^3 [500, 2000]
    atmospheric_pressure_pa: 101325.0             # atmospheric pressure at the surface Pa [0, 1e6]
    sea_floor_depth_m: 60.0                       # depth of the flat sea floor m [0, 11000]
    dvl_min_altitude_m: 0.5                       # DVL minimum bottom-track altitude m [0, 1000]
    dvl_max_altitude_m: 90.0                      # DVL maximum bottom-track altitude (>= dvl_min_altitude_m) m [0.001, 10000]
    magnetic_declination_rad: 0.0                 # magnetic declination, east positive rad [-3.14159, 3.14159]
    pressure_offset_m: [0.0, 0.0, 0.0]            # pressure port position, body FRD (x, y, z) m [-100, 100]
    dvl_offset_m: [0.0, 0.0, 0.0]                 # DVL position, body FRD (x, y, z) m [-100, 100]
    topic_namespace: ""                           # prefix for all topics; empty = the node namespace
    world_frame: "map"                            # frame of ground-truth odometry (ENU)
    base_frame: "base_link"                       # vehicle body frame (FLU)
    summary_file: ""                              # when the run ends (duration_s reached, or stopped by a signal): write its summary there as JSON (schema utm_auv.plant_summary v1, see plant_node.py); '' = none
